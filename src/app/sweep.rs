//! Sweeps: the case run once per value of one parameter, and the f–Re fit
//! over the points (the paper's Figures 3 and 15).

use crate::case::{Case, SweepParam};
use crate::geometry::Domain;
use crate::io::atomic::write_atomic;
use crate::report::Report;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// One point of a sweep, as measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Point {
    pub value: f64,
    /// Final flow rate, mean over the stations.
    pub flow_rate: Option<f64>,
    pub mean_velocity: Option<f64>,
    pub re: Option<f64>,
    /// f = 2 g D_h / V̄² (body-force driven cases).
    pub f: Option<f64>,
    pub time: f64,
    pub steps: u64,
    pub wall_seconds: f64,
    /// The state the point's run started from (its report's words; rest in
    /// sweeps written before it was recorded).
    #[serde(default = "rest")]
    pub start: String,
}

fn rest() -> String {
    "rest".into()
}

/// Measure a point from its report: V̄ over the built section of a
/// single-segment channel.
pub fn point(value: f64, case: &Case, domain: &Domain, r: &Report) -> Point {
    let q = r
        .final_flow_rates
        .as_ref()
        .map(|f| &f.values)
        .filter(|v| !v.is_empty())
        .map(|v| v.iter().sum::<f64>() / v.len() as f64);
    let single = domain.segments.len() == 1;
    let seg = &domain.segments[0];
    let (w, h) = (seg.y.1 - seg.y.0, seg.z.1 - seg.z.0);
    let (area, dh) = if case.dim == 2 {
        (w, 2.0 * w)
    } else {
        (w * h, 2.0 * w * h / (w + h))
    };
    let v = q.filter(|_| single).map(|q| q / area);
    let re = v.map(|v| v * dh / case.fluid.viscosity);
    let f = v
        .filter(|_| case.body_force != 0.0 && case.is_periodic())
        .map(|v| 2.0 * case.body_force * dh / (v * v));
    Point {
        value,
        flow_rate: q,
        mean_velocity: v,
        re,
        f,
        time: r.simulated_time,
        steps: r.steps,
        wall_seconds: r.wall_seconds,
        start: r.case.initial.clone(),
    }
}

/// Least-squares fit of f = C/Re: C = Σ(fᵢ/Reᵢ)/Σ(1/Reᵢ²).
pub fn fit_f_re(points: &[Point]) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    for p in points {
        if let (Some(f), Some(re)) = (p.f, p.re) {
            num += f / re;
            den += 1.0 / (re * re);
        }
    }
    (den > 0.0).then(|| num / den)
}

/// Everything in `sweep.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    pub case: String,
    pub param: String,
    pub points: Vec<Point>,
    pub f_re_fit: Option<f64>,
    pub f_re_exact: Option<f64>,
}

/// sweep.json, sweep.csv and sweep.md in `dir`.
pub fn write_summary(
    dir: &Path,
    case: &Case,
    param: SweepParam,
    points: &[Point],
) -> std::io::Result<Option<f64>> {
    let fit = fit_f_re(points);
    let exact = (case.channel.segments.len() == 1 && case.is_periodic())
        .then(|| crate::analytic::f_re(&case.channel.segments[0].section));
    let name = param.name();
    let summary = Summary {
        case: case.name.clone(),
        param: name.into(),
        points: points.to_vec(),
        f_re_fit: fit,
        f_re_exact: exact,
    };
    let json = serde_json::to_string_pretty(&summary).map_err(std::io::Error::other)?;
    write_atomic(&dir.join("sweep.json"), json.as_bytes())?;
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:e}"));
    let mut csv = format!("{name},Q,V_mean,Re,f,t_s,steps,wall_s\n");
    for p in points {
        let _ = writeln!(
            csv,
            "{:e},{},{},{},{},{:e},{},{:.3}",
            p.value,
            opt(p.flow_rate),
            opt(p.mean_velocity),
            opt(p.re),
            opt(p.f),
            p.time,
            p.steps,
            p.wall_seconds
        );
    }
    write_atomic(&dir.join("sweep.csv"), csv.as_bytes())?;
    let mut md = format!("# Sweep of `{name}`: {}\n\n| {name} | Q | V̄ | Re | f | f·Re | t (s) | started from |\n|---:|---:|---:|---:|---:|---:|---:|---|\n", case.name);
    for p in points {
        let fre = match (p.f, p.re) {
            (Some(f), Some(re)) => format!("{:.3}", f * re),
            _ => String::new(),
        };
        let _ = writeln!(
            md,
            "| {:e} | {} | {} | {} | {} | {fre} | {} | {} |",
            p.value,
            opt(p.flow_rate),
            opt(p.mean_velocity),
            opt(p.re),
            opt(p.f),
            crate::io::format::num(p.time),
            p.start.replace('|', "\\|")
        );
    }
    match (fit, exact) {
        (Some(c), Some(e)) => {
            let _ = writeln!(
                md,
                "\nLeast-squares fit: f = {c:.3}/Re (exact {e:.3}, {:+.2}%).",
                (c / e - 1.0) * 100.0
            );
        }
        (Some(c), None) => {
            let _ = writeln!(md, "\nLeast-squares fit: f = {c:.3}/Re.");
        }
        _ => {}
    }
    write_atomic(&dir.join("sweep.md"), md.as_bytes())?;
    Ok(fit)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(re: f64, f: f64) -> Point {
        Point {
            value: 0.0,
            flow_rate: None,
            mean_velocity: None,
            re: Some(re),
            f: Some(f),
            time: 0.0,
            steps: 0,
            wall_seconds: 0.0,
            start: "rest".into(),
        }
    }

    #[test]
    fn fit_recovers_the_constant() {
        let pts: Vec<Point> = [0.1, 0.3, 1.0, 3.0]
            .iter()
            .map(|&re| p(re, 96.0 / re))
            .collect();
        assert!((fit_f_re(&pts).unwrap() - 96.0).abs() < 1e-9);
        // Noise on one point moves the fit, weighted towards small Re.
        let mut noisy = pts.clone();
        noisy[3].f = Some(100.0 / 3.0);
        let c = fit_f_re(&noisy).unwrap();
        assert!(c > 96.0 && c < 96.5, "{c}");
    }
}
