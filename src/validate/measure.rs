//! The quantities the manifest's targets name, measured from the runs'
//! reports, each with its reference and error.

use super::manifest::Quantity;
use super::{EntryRuns, Run};
use crate::app::sweep::Point;
use crate::case::XBoundary;
use crate::geometry::Kind;
use crate::report::{Comparison, Report};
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
    let q = r.final_flow_rates.as_ref()?.values[k];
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
    Some(Measured {
        value: q / area,
        reference: qc.analytic.map(|a| a / area),
        reference_is: label(&qc.name, "reference"),
        error: qc.rel_error,
        unit: "m/s".into(),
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
        });
    }
    if matches!(q, Quantity::Linearity) {
        return linearity(e).map(|dev| Measured {
            value: dev,
            reference: Some(0.0),
            reference_is: "Q ∝ g".into(),
            error: Some(dev),
            unit: String::new(),
        });
    }
    let run = e.baseline()?;
    measure_run(run, q, at)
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
    };
    match q {
        Quantity::FlowRate => comparison(r, |n| {
            n.starts_with("flow rate Q") && !n.contains(" at x = ") && !n.contains("lubrication")
        })
        .filter(|c| c.analytic.is_some())
        .map(|c| from(c, label(&c.name, exact_name(r)))),
        // Computed here rather than read from the report, so that runs
        // written before the estimate took the built sections compare alike.
        Quantity::Lubrication => {
            let q = r
                .final_flow_rates
                .as_ref()
                .map(|f| &f.values)
                .filter(|v| !v.is_empty())?;
            let mean = q.iter().sum::<f64>() / q.len() as f64;
            let reference =
                crate::analytic::lubrication(&run.job.set.domain.as_built(&run.job.case)).0;
            Some(Measured {
                value: mean,
                reference: Some(reference),
                reference_is: "lubrication estimate, sections as built".into(),
                error: Some((mean - reference) / reference.abs()),
                unit: if r.case.dim == 2 { "m²/s" } else { "m³/s" }.into(),
            })
        }
        Quantity::StationFlowRate => {
            let k = station(r, at?)?;
            let q = r.final_flow_rates.as_ref()?.values[k];
            let (reference, reference_is) = station_reference(run)?;
            Some(Measured {
                value: q,
                reference: Some(reference),
                reference_is,
                error: Some((q - reference) / reference.abs()),
                unit: if r.case.dim == 2 { "m²/s" } else { "m³/s" }.into(),
            })
        }
        Quantity::MeanVelocity => mean_velocity(run, r, at?),
        Quantity::StationSpread => {
            comparison(r, |n| n.starts_with("spread of Q")).map(|c| Measured {
                value: c.measured,
                reference: Some(0.0),
                reference_is: match one_particle(r) {
                    Some((f, w)) => format!(
                        "equal Q at every station; one particle's volume over the {} s window \
                         is {:.2}% of Q",
                        crate::io::format::num(w),
                        100.0 * f
                    ),
                    None => "equal Q at every station".into(),
                },
                error: Some(c.measured),
                unit: String::new(),
            })
        }
        Quantity::WallShear => {
            let c = comparison(r, |n| n.starts_with("wall shear rate"))?;
            if c.analytic.is_some() {
                let name = if r.case.dim == 2 {
                    "plane Poiseuille"
                } else {
                    "the derivative of eq. (15a)"
                };
                return Some(from(c, name.into()));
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
                let reference = 6.0 * q_in / (h * h);
                Measured {
                    value: c.measured,
                    reference: Some(reference),
                    reference_is: "developed plane Poiseuille of the inflow".into(),
                    error: Some((c.measured - reference) / reference),
                    unit: c.unit.clone(),
                }
            })
        }
        Quantity::FRe | Quantity::Linearity => None,
    }
}

/// The finest spread between stations a window can resolve: one
/// particle's volume (dp^dim) over the volume the mean flow rate carries
/// through a station in the final window, and that window. Less than a
/// particle's mass gathering between two stations over the window moves
/// their time means apart by up to that much, however steady the flow.
fn one_particle(r: &Report) -> Option<(f64, f64)> {
    let f = r.final_flow_rates.as_ref()?;
    let q = f.values.iter().sum::<f64>() / f.values.len() as f64;
    (f.window > 0.0 && q.abs() > 0.0).then(|| {
        (
            r.case.dp.powi(r.case.dim as i32) / (q.abs() * f.window),
            f.window,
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
    let (v0, r0) = e.points.first().map(|(v, r)| (*v, r.report.as_ref()))?;
    let q0 = &r0?.final_flow_rates.as_ref()?.values;
    let mut worst: Option<f64> = None;
    for (v, run) in e.points.iter().skip(1) {
        let q = &run.report.as_ref()?.final_flow_rates.as_ref()?.values;
        for (a, b) in q0.iter().zip(q) {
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
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').map(|v| v.trim().parse().ok()).collect())
        .filter(|row: &Vec<f64>| row.len() == stations.len() + 1)
        .collect();
    Some((stations, rows))
}

/// One station's Q over the second half of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfMean {
    pub x: f64,
    pub mean: f64,
    /// Standard deviation of the samples.
    pub sd: f64,
    pub samples: usize,
    /// The largest |sample / mean − 1|: how far the flow scatters there.
    pub worst: f64,
}

/// Per station, Q over the second half of the run, from its
/// `flowrate.csv`. The report's values are the last averaging window's;
/// these show how much that window can differ from a longer one.
pub fn second_half(run: &Run) -> Option<Vec<HalfMean>> {
    let (stations, rows) = series(run)?;
    let t_end = rows.last()?[0];
    let late: Vec<&Vec<f64>> = rows.iter().filter(|row| row[0] >= 0.5 * t_end).collect();
    if late.len() < 2 {
        return None;
    }
    let n = late.len() as f64;
    Some(
        stations
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let mean = late.iter().map(|row| row[k + 1]).sum::<f64>() / n;
                let var = late
                    .iter()
                    .map(|row| (row[k + 1] - mean).powi(2))
                    .sum::<f64>()
                    / n;
                let worst = late
                    .iter()
                    .map(|row| (row[k + 1] / mean - 1.0).abs())
                    .fold(0.0, f64::max);
                HalfMean {
                    x,
                    mean,
                    sd: var.sqrt(),
                    samples: late.len(),
                    worst,
                }
            })
            .collect(),
    )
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
