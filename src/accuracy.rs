//! The accuracy a resolution buys, known before a run: chan's own measured
//! convergence of the flow rate in a straight channel (the periodic plates in
//! 2D, the periodic square duct in 3D), read from the validation's records
//! of those convergence studies (`docs/validation/runs`, embedded when chan
//! is built, so a new record changes what `chan check` says), and fitted by
//! e(n) = C·n⁻ᵖ over the particles across n.
//!
//! It is the error of the straight channel of the case's narrowest section
//! at the case's resolution, with the walls and smoothing those studies used
//! (no-slip, smoothing 1.0); a channel whose sections change adds the steps'
//! own errors, and a rectangular section converges differently from a
//! square (a 2:1 duct at 10 across its short side was +5.3% in Q where the
//! square duct's fit says about +9%).

use crate::case::{Case, Section, ViscosityModel, WallModel};
use std::sync::OnceLock;

/// One measured point: particles across and the flow rate's relative error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    pub across: f64,
    pub error: f64,
}

/// A convergence study and its power-law fit e = C·n⁻ᵖ.
#[derive(Debug, Clone, PartialEq)]
pub struct Convergence {
    /// What was measured ("periodic square duct").
    pub what: &'static str,
    /// Ordered by particles across.
    pub points: Vec<Point>,
    pub c: f64,
    pub p: f64,
}

/// The records each study is read from, its coarser spacings and its own:
/// each run's report and its flow-rate series.
macro_rules! record {
    ($dir:literal) => {
        (
            include_str!(concat!("../docs/validation/runs/", $dir, "/report.json")),
            include_str!(concat!("../docs/validation/runs/", $dir, "/flowrate.csv")),
        )
    };
}
const PLATES: [(&str, &str); 3] = [
    record!("plates2d_periodic/dp_1"),
    record!("plates2d_periodic/dp_2"),
    record!("plates2d_periodic"),
];
const DUCT: [(&str, &str); 3] = [
    record!("duct3d_periodic/dp_1"),
    record!("duct3d_periodic/dp_2"),
    record!("duct3d_periodic"),
];

/// The comparison the studies' reports give for the flow rate.
const QUANTITY: &str = "flow rate Q, mean over stations";

/// The measured point of one record: its narrowest section over its
/// spacing, and the flow rate's error against the exact solution, judged
/// as the validation page judges it: over the steady test's window where
/// the run stopped steady, over its second half where it went to its end
/// time (the report's last output interval would read wherever a slow
/// oscillation happened to be then).
fn point((report, flowrate): (&str, &str)) -> Result<Point, String> {
    let r: serde_json::Value = serde_json::from_str(report).map_err(|e| e.to_string())?;
    let dp = r["case"]["dp"].as_f64().ok_or("no dp")?;
    let s = &r["case"]["sections"][0];
    let narrowest = match (s["Gap"].as_f64(), &s["Rect"]) {
        (Some(gap), _) => gap,
        (None, rect) => {
            let (w, h) = (rect["width"].as_f64(), rect["height"].as_f64());
            w.zip(h).map(|(w, h)| w.min(h)).ok_or("no section")?
        }
    };
    let c = r["comparisons"]
        .as_array()
        .and_then(|cs| cs.iter().find(|c| c["name"] == QUANTITY))
        .ok_or_else(|| format!("no `{QUANTITY}`"))?;
    let error = if r["outcome"]["kind"] == "end_time" {
        let exact = c["analytic"].as_f64().ok_or("no analytic flow rate")?;
        use crate::timemean::{second_half_of, series_rows};
        let stations: Vec<f64> = r["final_flow_rates"]["stations"]
            .as_array()
            .ok_or("no stations")?
            .iter()
            .filter_map(|x| x.as_f64())
            .collect();
        let rows = series_rows(flowrate, stations.len());
        let half = second_half_of(&stations, &rows).ok_or("no second half in flowrate.csv")?;
        let mean = half.iter().map(|h| h.mean).sum::<f64>() / half.len() as f64;
        mean / exact - 1.0
    } else {
        c["rel_error"].as_f64().ok_or("no error")?
    };
    Ok(Point {
        across: narrowest / dp,
        error,
    })
}

impl Convergence {
    /// The least-squares line through (ln n, ln e): every point has the same
    /// sign (SPH's straight channels carry too much flow at every spacing
    /// measured).
    pub fn fit(what: &'static str, mut points: Vec<Point>) -> Option<Convergence> {
        points.sort_by(|a, b| a.across.total_cmp(&b.across));
        let sign = points.first()?.error.signum();
        if points.len() < 2
            || points
                .iter()
                .any(|p| p.error.signum() != sign || p.error == 0.0)
        {
            return None;
        }
        let xy: Vec<(f64, f64)> = points
            .iter()
            .map(|p| (p.across.ln(), (p.error * sign).ln()))
            .collect();
        let n = xy.len() as f64;
        let (mx, my) = (
            xy.iter().map(|q| q.0).sum::<f64>() / n,
            xy.iter().map(|q| q.1).sum::<f64>() / n,
        );
        let sxx: f64 = xy.iter().map(|q| (q.0 - mx).powi(2)).sum();
        let sxy: f64 = xy.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
        let slope = sxy / sxx;
        Some(Convergence {
            what,
            c: sign * (my - slope * mx).exp(),
            p: -slope,
            points,
        })
    }

    /// The fitted error at n particles across.
    pub fn at(&self, across: f64) -> f64 {
        self.c * across.powf(-self.p)
    }

    /// The study for a case of `dim` dimensions: the plates in 2D, the
    /// square duct in 3D.
    pub fn for_dim(dim: usize) -> &'static Convergence {
        static STUDIES: OnceLock<[Convergence; 2]> = OnceLock::new();
        let studies = STUDIES.get_or_init(|| {
            let read = |what, records: [(&str, &str); 3]| {
                let points = records
                    .iter()
                    .map(|r| point(*r).unwrap_or_else(|e| panic!("{what}'s record: {e}")))
                    .collect();
                Convergence::fit(what, points)
                    .unwrap_or_else(|| panic!("{what}: no power law through its record"))
            };
            [
                read("periodic plates", PLATES),
                read("periodic square duct", DUCT),
            ]
        });
        &studies[usize::from(dim == 3)]
    }

    /// "+3.89% at 15 across, +1.76% at 22, +0.76% at 33".
    pub fn measured_text(&self) -> String {
        self.points
            .iter()
            .enumerate()
            .map(|(k, p)| {
                format!(
                    "{:+.2}% at {:.0}{}",
                    100.0 * p.error,
                    p.across,
                    if k == 0 { " across" } else { "" }
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The flow-rate error to expect for `case` at its resolution, and the study
/// it comes from; None where the case's walls, smoothing or viscous term
/// are not the studies' (no measurement covers them).
pub fn expected(case: &Case) -> Option<(f64, &'static Convergence)> {
    let measured = case.physics.wall == WallModel::NoSlip
        && (case.particles.smoothing - 1.0).abs() < 1e-9
        && case.physics.viscosity == ViscosityModel::Laminar;
    if !measured {
        return None;
    }
    let study = Convergence::for_dim(case.dim);
    let across = case.narrowest_section() / case.particles.spacing;
    Some((study.at(across), study))
}

/// The sentence `chan check` prints: "≈ +3.2% in Q at 17 across (chan's
/// periodic square duct: +3.89% at 15 across, ...; e ∝ n^-2.06)", with
/// what it does not cover, or why there is none.
pub fn expected_text(case: &Case) -> String {
    let Some((e, study)) = expected(case) else {
        return "not measured for these walls, smoothing and viscous term (chan's convergence \
                studies use no-slip walls, smoothing 1.0 and `viscosity laminar`)"
            .to_string();
    };
    let rectangle = case.dim == 3
        && case
            .channel
            .segments
            .iter()
            .any(|s| matches!(s.section, Section::Rect { width, height } if width != height));
    let mut caveats = Vec::new();
    if rectangle {
        caveats.push("a rectangle converges differently");
    }
    if case.channel.segments.len() > 1 {
        caveats.push("the steps add their own error");
    }
    format!(
        "≈ {:+.1}% in Q at {:.0} across (chan's {}: {}; e ∝ n^-{:.2}){}",
        100.0 * e,
        case.narrowest_section() / case.particles.spacing,
        study.what,
        study.measured_text(),
        study.p,
        if caveats.is_empty() {
            String::new()
        } else {
            format!("; {}", caveats.join(", "))
        }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_goes_through_the_records_it_is_made_of() {
        for dim in [2, 3] {
            let s = Convergence::for_dim(dim);
            assert_eq!(s.points.len(), 3);
            assert!(s.p > 0.5 && s.p < 3.0, "{s:?}");
            for p in &s.points {
                let fit = s.at(p.across);
                // Three points, two parameters: the residual is what the
                // power law leaves (the plates' offset, issue 21).
                assert!((fit / p.error - 1.0).abs() < 0.1, "{dim}D: {p:?} → {fit}");
            }
        }
        // The square duct: about second order, as the validation page says.
        let duct = Convergence::for_dim(3);
        assert!((duct.p - 2.0).abs() < 0.2, "{duct:?}");
    }

    #[test]
    fn a_power_law_is_refitted_exactly() {
        let pts = [10.0, 20.0, 40.0]
            .map(|n: f64| Point {
                across: n,
                error: 0.9 * n.powf(-2.0),
            })
            .to_vec();
        let c = Convergence::fit("test", pts).unwrap();
        assert!(
            (c.p - 2.0).abs() < 1e-12 && (c.c - 0.9).abs() < 1e-12,
            "{c:?}"
        );
        let mixed = vec![
            Point {
                across: 10.0,
                error: 0.01,
            },
            Point {
                across: 20.0,
                error: -0.01,
            },
        ];
        assert!(Convergence::fit("mixed", mixed).is_none());
    }
}
