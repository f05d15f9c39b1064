//! The quantities the manifest's targets name, measured from the runs'
//! reports, each with its reference and error.

use super::manifest::Quantity;
use super::{EntryRuns, Run};
use crate::app::sweep::Point;
use crate::case::XBoundary;
use crate::geometry::Kind;
use crate::report::{Comparison, Report};
use crate::timemean::{second_half_of, series_rows, HalfMean};
use serde::{Deserialize, Serialize};

/// A measured quantity against its reference.
#[derive(Debug, Clone)]
pub struct Measured {
    pub value: f64,
    pub reference: Option<f64>,
    /// What the reference is: "eq. (15b)", "inflow V·A", ...
    pub reference_is: String,
    /// The error the target bounds, a fraction: (value − ref)/|ref|, or the
    /// value itself for spreads and linearity deviations.
    pub error: Option<f64>,
    pub unit: String,
    /// The standard deviation of the samples the value is the mean of,
    /// where it is a time mean of station samples.
    pub sd: Option<f64>,
}

fn comparison(r: &Report, pred: impl Fn(&str) -> bool) -> Option<&Comparison> {
    r.comparisons.iter().find(|c| pred(&c.name))
}

/// The index of station `x` in the report's flow rates.
fn station(r: &Report, x: f64) -> Option<usize> {
    r.final_flow_rates
        .as_ref()?
        .stations
        .iter()
        .position(|s| (s - x).abs() < 1e-9)
}

/// The stations' flow rates the targets are judged on: each station's time
/// mean over the run's steady window, with the samples' standard deviation.
/// A run that stopped steady found its window itself (its steady test's
/// last one: the report's values). A run that went to its end time did not:
/// its steady window is its second half, where the settling rule
/// (validate/starts.rs) and the page's drift column show it settled.
#[derive(Debug, Clone, PartialEq)]
pub struct StationMeans {
    pub stations: Vec<f64>,
    pub values: Vec<f64>,
    /// Per station; None in records written before the report kept it.
    pub sd: Option<Vec<f64>>,
    /// The window, s: from, to.
    pub window: (f64, f64),
    /// Whether the window is the run's second half (else the report's).
    pub second_half: bool,
}

pub fn station_means(run: &Run) -> Option<StationMeans> {
    let r = run.report.as_ref()?;
    let f = r.final_flow_rates.as_ref()?;
    if r.outcome == crate::run::Outcome::EndTime {
        if let Some((h, t_end)) =
            series(run).and_then(|(x, rows)| Some((second_half_of(&x, &rows)?, rows.last()?[0])))
        {
            return Some(StationMeans {
                stations: h.iter().map(|h| h.x).collect(),
                values: h.iter().map(|h| h.mean).collect(),
                sd: Some(h.iter().map(|h| h.sd).collect()),
                window: (0.5 * t_end, t_end),
                second_half: true,
            });
        }
    }
    Some(StationMeans {
        stations: f.stations.clone(),
        values: f.values.clone(),
        sd: f.std.clone(),
        window: (f.time - f.window, f.time),
        second_half: false,
    })
}

/// (max − min)/mean over the stations.
fn spread(q: &[f64]) -> Option<f64> {
    let mean = q.iter().sum::<f64>() / q.len() as f64;
    let (lo, hi) = q
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    (q.len() >= 2 && mean != 0.0).then(|| (hi - lo) / mean.abs())
}

/// The reference label a comparison's name carries, "(inflow u·A)".
fn label(name: &str, fallback: &str) -> String {
    match (name.rfind('('), name.ends_with(')')) {
        (Some(i), true) => name[i + 1..name.len() - 1].to_string(),
        _ => fallback.to_string(),
    }
}

/// The analytic reference's name, by dimension.
fn exact_name(r: &Report) -> &'static str {
    if r.case.dim == 2 {
        "plane Poiseuille"
    } else {
        "eq. (15b)"
    }
}

/// Q/A at station x for the run: the station's flow rate over the built
/// section there, and its reference the same way.
fn mean_velocity(run: &Run, r: &Report, x: f64) -> Option<Measured> {
    let k = station(r, x)?;
    let means = station_means(run)?;
    let q = means.values[k];
    let reg = run.job.set.domain.region_at(x)?;
    let area = if r.case.dim == 2 {
        reg.y.1 - reg.y.0
    } else {
        (reg.y.1 - reg.y.0) * (reg.z.1 - reg.z.0)
    };
    let qc = r
        .comparisons
        .iter()
        .filter(|c| c.name.starts_with("flow rate Q at x = "))
        .nth(k)?;
    let reference = qc.analytic.map(|a| a / area);
    Some(Measured {
        value: q / area,
        reference,
        reference_is: label(&qc.name, "reference"),
        error: reference.map(|v| (q / area - v) / v.abs()),
        unit: "m/s".into(),
        sd: means.sd.map(|sd| sd[k] / area),
    })
}

/// Measure `q` (at station `at`) over the entry's runs; None when the runs
/// are missing or the report has no such value.
pub fn measure(e: &EntryRuns, q: Quantity, at: Option<f64>) -> Option<Measured> {
    if matches!(q, Quantity::FRe) {
        return f_re(e).map(|(c, exact, _)| Measured {
            value: c,
            reference: Some(exact),
            reference_is: "exact f·Re".into(),
            error: Some((c - exact) / exact),
            unit: String::new(),
            sd: None,
        });
    }
    if matches!(q, Quantity::Linearity) {
        return linearity(e).map(|dev| Measured {
            value: dev,
            reference: Some(0.0),
            reference_is: "Q ∝ g".into(),
            error: Some(dev),
            unit: String::new(),
            sd: None,
        });
    }
    let run = e.baseline()?;
    measure_run(run, q, at)
}

/// The continuum reference's mean flow rate of a case, solved once per
/// case as run (the page asks for it more than once; a solve takes tens of
/// seconds); None for what it does not cover (3D).
fn continuum(case: &crate::case::Case) -> Option<crate::reference::Converged> {
    use std::collections::HashMap;
    use std::sync::Mutex;
    static SOLVED: Mutex<Option<HashMap<String, crate::reference::Converged>>> = Mutex::new(None);
    let key = serde_json::to_string(case).ok()?;
    if let Some(c) = SOLVED
        .lock()
        .unwrap()
        .get_or_insert_with(HashMap::new)
        .get(&key)
    {
        return Some(*c);
    }
    let c = crate::reference::compute(case).ok()?.mean();
    SOLVED.lock().unwrap().as_mut().unwrap().insert(key, c);
    Some(c)
}

/// A quantity of a single run (not the sweep ones).
pub fn measure_run(run: &Run, q: Quantity, at: Option<f64>) -> Option<Measured> {
    let r = run.report.as_ref()?;
    let from = |c: &Comparison, reference_is: String| Measured {
        value: c.measured,
        reference: c.analytic,
        reference_is,
        error: c.rel_error,
        unit: c.unit.clone(),
        sd: None,
    };
    match q {
        Quantity::FlowRate => {
            let c = comparison(r, |n| {
                n.starts_with("flow rate Q")
                    && !n.contains(" at x = ")
                    && !n.contains("lubrication")
            })
            .filter(|c| c.analytic.is_some())?;
            // An end-time run: the second half's mean over the stations, and
            // the standard deviation of that mean's samples.
            let half = (r.outcome == crate::run::Outcome::EndTime)
                .then(|| {
                    let (_, rows) = series(run)?;
                    let mean_rows: Vec<Vec<f64>> = rows
                        .iter()
                        .map(|row| {
                            let q = &row[1..];
                            vec![row[0], q.iter().sum::<f64>() / q.len() as f64]
                        })
                        .collect();
                    second_half_of(&[0.0], &mean_rows)?.first().copied()
                })
                .flatten();
            let reference_is = label(&c.name, exact_name(r));
            Some(match (half, c.analytic) {
                (Some(h), Some(exact)) => Measured {
                    value: h.mean,
                    reference: Some(exact),
                    reference_is,
                    error: Some((h.mean - exact) / exact.abs()),
                    unit: c.unit.clone(),
                    sd: Some(h.sd),
                },
                // A steady stop: the report's window, and beside it the
                // stations' standard deviations over it, averaged (an upper
                // bound on their mean's: equal where they move together).
                _ => Measured {
                    sd: station_means(run)
                        .and_then(|m| m.sd)
                        .filter(|sd| !sd.is_empty())
                        .map(|sd| sd.iter().sum::<f64>() / sd.len() as f64),
                    ..from(c, reference_is)
                },
            })
        }
        // Computed here rather than read from the report, so that runs
        // written before the estimate took the built sections compare alike.
        Quantity::Lubrication => {
            let m = station_means(run).filter(|m| !m.values.is_empty())?;
            let mean = m.values.iter().sum::<f64>() / m.values.len() as f64;
            let reference =
                crate::analytic::lubrication(&run.job.set.domain.as_built(&run.job.case)).0;
            Some(Measured {
                value: mean,
                reference: Some(reference),
                reference_is: "lubrication estimate, sections as built".into(),
                error: Some((mean - reference) / reference.abs()),
                unit: if r.case.dim == 2 { "m²/s" } else { "m³/s" }.into(),
                sd: None,
            })
        }
        Quantity::Continuum => {
            let m = station_means(run).filter(|m| !m.values.is_empty())?;
            let mean = m.values.iter().sum::<f64>() / m.values.len() as f64;
            let c = continuum(&run.job.case)?;
            Some(Measured {
                value: mean,
                reference: Some(c.value),
                reference_is: format!(
                    "chan's continuum reference: Stokes flow as built, finite elements, ±{:.1e} \
                     relative by their mesh convergence (`chan reference`)",
                    c.error / c.value.abs()
                ),
                error: Some((mean - c.value) / c.value.abs()),
                unit: if r.case.dim == 2 { "m²/s" } else { "m³/s" }.into(),
                sd: None,
            })
        }
        Quantity::StationFlowRate => {
            let k = station(r, at?)?;
            let m = station_means(run)?;
            let q = m.values[k];
            let (reference, reference_is) = station_reference(run)?;
            Some(Measured {
                value: q,
                reference: Some(reference),
                reference_is,
                error: Some((q - reference) / reference.abs()),
                unit: if r.case.dim == 2 { "m²/s" } else { "m³/s" }.into(),
                sd: m.sd.map(|sd| sd[k]),
            })
        }
        Quantity::MeanVelocity => mean_velocity(run, r, at?),
        Quantity::StationSpread => {
            let m = station_means(run)?;
            let value = spread(&m.values)?;
            Some(Measured {
                value,
                reference: Some(0.0),
                reference_is: match one_particle(r, &m) {
                    Some((f, w)) => format!(
                        "equal Q at every station; one particle's volume over the {} s window \
                         is {:.2}% of Q",
                        crate::io::format::num(w),
                        100.0 * f
                    ),
                    None => "equal Q at every station".into(),
                },
                error: Some(value),
                unit: String::new(),
                sd: None,
            })
        }
        Quantity::WallShear => {
            let c = comparison(r, |n| n.starts_with("wall shear rate"))?;
            // A run that went to its end time is judged on its second half,
            // as its flow rates are: the mean of its output intervals'
            // rates there, with their standard deviation.
            let half = (r.outcome == crate::run::Outcome::EndTime)
                .then(|| shear_second_half(run))
                .flatten();
            let judged = |reference: Option<f64>, reference_is: String| match half {
                Some(h) => Measured {
                    value: h.mean,
                    reference,
                    reference_is,
                    error: reference.map(|r| (h.mean - r) / r.abs()),
                    unit: c.unit.clone(),
                    sd: Some(h.sd),
                },
                None => Measured {
                    value: c.measured,
                    reference,
                    reference_is,
                    error: reference.map(|r| (c.measured - r) / r.abs()),
                    unit: c.unit.clone(),
                    sd: None,
                },
            };
            if c.analytic.is_some() {
                let name = if r.case.dim == 2 {
                    "plane Poiseuille"
                } else {
                    "the derivative of eq. (15a)"
                };
                return Some(judged(c.analytic, name.into()));
            }
            // An inlet channel of one section: the developed value for the
            // inflow, 6·(Q/H)/H between plates.
            let case = &run.job.case;
            let inlet = matches!(case.x_boundary, XBoundary::InletOutlet { .. });
            let reg = run.job.set.domain.segments.first()?;
            let q_in = r
                .comparisons
                .iter()
                .find(|c| c.name.starts_with("flow rate Q at x = "))?
                .analytic?;
            (inlet && r.case.dim == 2 && run.job.set.domain.segments.len() == 1).then(|| {
                let h = reg.y.1 - reg.y.0;
                judged(
                    Some(6.0 * q_in / (h * h)),
                    "developed plane Poiseuille of the inflow".into(),
                )
            })
        }
        Quantity::FRe | Quantity::Linearity => None,
    }
}

/// The finest spread between stations a window can resolve: one
/// particle's volume (dp^dim) over the volume the mean flow rate carries
/// through a station in the window, and that window. Less than a
/// particle's mass gathering between two stations over the window moves
/// their time means apart by up to that much, however steady the flow.
fn one_particle(r: &Report, m: &StationMeans) -> Option<(f64, f64)> {
    let q = m.values.iter().sum::<f64>() / m.values.len() as f64;
    let window = m.window.1 - m.window.0;
    (window > 0.0 && q.abs() > 0.0).then(|| {
        (
            r.case.dp.powi(r.case.dim as i32) / (q.abs() * window),
            window,
        )
    })
}

/// The sweep's points, measured as `chan run` measures them.
pub fn points(e: &EntryRuns) -> Vec<Point> {
    e.points
        .iter()
        .filter_map(|(v, run)| {
            let r = run.report.as_ref()?;
            Some(crate::app::sweep::point(
                *v,
                &run.job.case,
                &run.job.set.domain,
                r,
            ))
        })
        .collect()
}

/// (fit, exact, points) of f = C/Re over the sweep; needs every point.
pub fn f_re(e: &EntryRuns) -> Option<(f64, f64, Vec<Point>)> {
    let pts = points(e);
    if pts.len() < e.points.len() || pts.len() < 2 {
        return None;
    }
    let c = crate::app::sweep::fit_f_re(&pts)?;
    let case = &e.points.first()?.1.job.case;
    let exact = crate::analytic::f_re(&case.channel.segments.first()?.section);
    Some((c, exact, pts))
}

/// The largest |(Q/g) / (Q₀/g₀) − 1| over the stations and the points
/// after the first: how far the flow rate is from linear in the force.
pub fn linearity(e: &EntryRuns) -> Option<f64> {
    let (v0, r0) = e.points.first()?;
    let q0 = station_means(r0)?.values;
    let mut worst: Option<f64> = None;
    for (v, run) in e.points.iter().skip(1) {
        let q = station_means(run)?.values;
        for (a, b) in q0.iter().zip(&q) {
            let dev = (b / v) / (a / v0) - 1.0;
            worst = Some(worst.map_or(dev, |w: f64| if dev.abs() > w.abs() { dev } else { w }));
        }
    }
    worst
}

/// The flow rate every station should carry, and what it is: the report's
/// reference (analytic, or the inflow), except that a periodic channel of
/// several segments gets the lubrication estimate computed here.
pub fn station_reference(run: &Run) -> Option<(f64, String)> {
    let r = run.report.as_ref()?;
    let case = &run.job.case;
    if case.is_periodic() && case.channel.segments.len() > 1 {
        let q = crate::analytic::lubrication(&run.job.set.domain.as_built(case)).0;
        return Some((q, "lubrication estimate, sections as built".into()));
    }
    let c = r
        .comparisons
        .iter()
        .find(|c| c.name.starts_with("flow rate Q at x = "))?;
    Some((c.analytic?, label(&c.name, "reference")))
}

/// The run's stations and its `flowrate.csv` rows (t, then Q at each).
pub fn series(run: &Run) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let r = run.report.as_ref()?;
    let stations = r.final_flow_rates.as_ref()?.stations.clone();
    let text = std::fs::read_to_string(run.source.join("flowrate.csv")).ok()?;
    let rows = series_rows(&text, stations.len());
    Some((stations, rows))
}

/// The first shear probe's rate over the second half of the run, from its
/// `shear.csv` (None for records written before the run kept one).
fn shear_second_half(run: &Run) -> Option<HalfMean> {
    let text = std::fs::read_to_string(run.source.join(crate::run::SHEAR_CSV)).ok()?;
    let stations = text.lines().next()?.split(',').count().checked_sub(1)?;
    let rows = series_rows(&text, stations);
    second_half_of(&vec![0.0; stations], &rows)?
        .first()
        .copied()
}

/// Per station, Q over the second half of the run, from its
/// `flowrate.csv`: the steady window of a run that went to its end time
/// ([`station_means`]), and beside a steady-stopped run's window how much a
/// longer one differs.
pub fn second_half(run: &Run) -> Option<Vec<HalfMean>> {
    let (stations, rows) = series(run)?;
    second_half_of(&stations, &rows)
}

/// The fluid's x-velocity on one cross-section of a 3D run: the mean u of
/// the fluid particles within one spacing of x in the run's last VTK frame,
/// binned on the section's lattice (cell j·nz + l at y index j, z index l).
/// Figure 13's map; kept in the runs' record, since the frame is not.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Slab {
    pub x: f64,
    /// The frame's time.
    pub time: f64,
    pub ny: usize,
    pub nz: usize,
    /// None where no particle fell in the cell.
    pub u: Vec<Option<f64>>,
}

/// The run's cross-section at `x` from the last frame in its work
/// directory; None where the run wrote no frame or x is outside the channel.
pub fn slab(run: &Run, x: f64) -> Result<Option<Slab>, String> {
    let pvd = run.job.out.join(format!("{}.pvd", run.job.case.name));
    let frames = crate::io::vtk::read_pvd(&pvd).map_err(|e| e.to_string())?;
    let Some((time, file)) = frames.last() else {
        return Ok(None);
    };
    // A frame has positions, velocity and kind (no masses): read just those.
    let path = run.job.out.join(file);
    let frame = crate::io::vtk::read_points(&path).map_err(|e| e.to_string())?;
    let (Some(vel), Some(kind)) = (frame.array("velocity"), frame.array("kind")) else {
        return Err(format!("{}: no velocity or kind array", path.display()));
    };
    let vel: Vec<f64> = vel.data.cast_into().ok_or("velocity is not numbers")?;
    let kind: Vec<u8> = kind.data.cast_into().ok_or("kind is not bytes")?;
    if vel.len() != 3 * frame.points.len() || kind.len() != frame.points.len() {
        return Err(format!(
            "{}: arrays do not match the points",
            path.display()
        ));
    }
    let domain = &run.job.set.domain;
    let Some(reg) = domain.region_at(x) else {
        return Ok(None);
    };
    let dp = domain.dp;
    let (ny, nz) = reg.across();
    let mut sum = vec![0.0; ny * nz];
    let mut count = vec![0usize; ny * nz];
    for (k, &p) in frame.points.iter().enumerate() {
        if Kind::from_u8(kind[k]) != Some(Kind::Fluid) || (domain.wrap_x(p[0]) - x).abs() > dp {
            continue;
        }
        let j = ((p[1] - reg.y.0) / dp).floor();
        let l = ((p[2] - reg.z.0) / dp).floor();
        if j < 0.0 || l < 0.0 || j as usize >= ny || l as usize >= nz {
            continue;
        }
        let c = j as usize * nz + l as usize;
        sum[c] += vel[3 * k];
        count[c] += 1;
    }
    let u = sum
        .iter()
        .zip(&count)
        .map(|(s, &n)| (n > 0).then(|| s / n as f64))
        .collect();
    Ok(Some(Slab {
        x,
        time: *time,
        ny,
        nz,
        u,
    }))
}
