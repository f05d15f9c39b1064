//! One case from two starts (the manifest's `other_start`): the stations'
//! means over each run's second half with their standard deviations, the
//! difference between the starts, their profiles against each other (the
//! second halves' means where both runs kept the series, else the last
//! ones), and the simulated time each start takes to settle.
//!
//! The settling rule: the series is cut into consecutive windows of W from
//! t = 0; a run has settled at the end of the last window in which some
//! station's mean lies outside the band b around that station's mean over
//! the second half of the longer of the two runs (the same reference for
//! both: a short run's own second half may not be steady yet). Station
//! samples scatter by 1–2% (the packing's columns passing a station), so W
//! is long enough for a window's mean to be well inside b once the flow is
//! steady.

use super::manifest::OtherStart;
use super::measure::series;
use super::Run;

/// A mean over a run's second half and its standard deviation.
pub type Mean = (f64, f64);

/// The comparison of the entry's run (`own`) with its other start.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Per station: x, then (mean, standard deviation) over the second
    /// half of the entry's run and of the other start's.
    pub stations: Vec<(f64, Mean, Mean)>,
    /// Simulated time to settle (the rule above): the entry's run, the
    /// other start's. None where the run never settled.
    pub settled: (Option<f64>, Option<f64>),
    /// Each run's simulated time.
    pub simulated: (f64, f64),
    /// Over the profiles both runs write: the largest difference between
    /// them, as a fraction of the entry's run's u_max; true where they are
    /// the second halves' means (both runs' profile series kept), false
    /// where only the last profiles could be compared.
    pub profiles: Option<(f64, bool)>,
}

impl Comparison {
    /// The largest |difference| of the second-half means between the
    /// starts, as a fraction of the entry's run's mean.
    pub fn worst_station(&self) -> Option<f64> {
        self.stations
            .iter()
            .map(|(_, a, b)| ((b.0 - a.0) / a.0).abs())
            .reduce(f64::max)
    }
}

/// The comparison, when both runs have a report and a flow-rate series.
pub fn compare(own: &Run, other: &Run, rule: &OtherStart) -> Option<Comparison> {
    let a = second_half(own)?;
    let b = second_half(other)?;
    if a.len() != b.len() {
        return None;
    }
    let stations = a
        .iter()
        .zip(&b)
        .map(|(p, q)| (p.0, (p.1, p.2), (q.1, q.2)))
        .collect();
    let (ra, rb) = (own.report.as_ref()?, other.report.as_ref()?);
    let longer = if rb.simulated_time > ra.simulated_time {
        &b
    } else {
        &a
    };
    let reference: Vec<f64> = longer.iter().map(|r| r.1).collect();
    Some(Comparison {
        stations,
        settled: (
            settling_time(own, &reference, rule.window, rule.band),
            settling_time(other, &reference, rule.window, rule.band),
        ),
        simulated: (ra.simulated_time, rb.simulated_time),
        profiles: series_difference(own, other)
            .map(|d| (d, true))
            .or_else(|| {
                profile_difference(ra, rb, own.job.case.particles.spacing).map(|d| (d, false))
            }),
    })
}

/// Per station over the run's second half: (x, mean, standard deviation).
fn second_half(run: &Run) -> Option<Vec<(f64, f64, f64)>> {
    super::measure::second_half(run).map(|rows| rows.into_iter().map(|r| (r.0, r.1, r.2)).collect())
}

/// The settling rule over the run's `flowrate.csv`, about the stations'
/// reference means.
pub fn settling_time(run: &Run, means: &[f64], window: f64, band: f64) -> Option<f64> {
    let (stations, rows) = series(run)?;
    if means.len() != stations.len() {
        return None;
    }
    let t_end = rows.last()?[0];
    let windows = (t_end / window).floor() as usize;
    let mut settled = Some(0.0);
    for k in 0..windows {
        let (lo, hi) = (k as f64 * window, (k + 1) as f64 * window);
        let inside: Vec<&Vec<f64>> = rows.iter().filter(|r| r[0] > lo && r[0] <= hi).collect();
        if inside.is_empty() {
            continue;
        }
        let off = (0..stations.len()).any(|s| {
            let m = inside.iter().map(|r| r[s + 1]).sum::<f64>() / inside.len() as f64;
            ((m - means[s]) / means[s]).abs() > band
        });
        if off {
            // The last window may still be off: then it has not settled.
            settled = (k + 1 < windows).then_some(hi);
        }
    }
    settled
}

/// One profile against another on the same bins (a bin's coordinate is
/// its particles' mean: the same bin where they are within half a
/// spacing): the largest |difference| over the first's u_max.
fn difference(ca: &[f64], ua: &[f64], cb: &[f64], ub: &[f64], dp: f64) -> Option<f64> {
    let same = ca.len() == cb.len()
        && ua.len() == ub.len()
        && ca.iter().zip(cb).all(|(x, y)| (x - y).abs() < 0.5 * dp);
    let umax = ua.iter().fold(0.0f64, |m, u| m.max(u.abs()));
    if !same || umax == 0.0 {
        return None;
    }
    let d = ua
        .iter()
        .zip(ub)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f64, f64::max);
    Some(d / umax)
}

/// The largest difference between the two runs' last profiles over the
/// first run's u_max.
fn profile_difference(
    a: &crate::report::Report,
    b: &crate::report::Report,
    dp: f64,
) -> Option<f64> {
    let mut worst: Option<f64> = None;
    for (pa, pb) in a.final_profiles.iter().zip(&b.final_profiles) {
        if pa.x != pb.x {
            return None;
        }
        let d = difference(&pa.coord, &pa.u, &pb.coord, &pb.u, dp)?;
        worst = Some(worst.map_or(d, |w| w.max(d)));
    }
    worst
}

/// u across a profile at each recorded time: (t, u per bin).
type Columns = Vec<(f64, Vec<f64>)>;

/// A profile series: the coordinates, and u at each recorded time.
fn profile_series(path: &std::path::Path) -> Option<(Vec<f64>, Columns)> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let times: Vec<f64> = lines
        .next()?
        .split(',')
        .skip(1)
        .map(|h| {
            h.trim()
                .strip_prefix("u_at_t=")?
                .strip_suffix('s')?
                .parse()
                .ok()
        })
        .collect::<Option<_>>()?;
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.trim().parse().ok())
                .collect::<Option<Vec<f64>>>()
        })
        .collect::<Option<_>>()?;
    let coord = rows.iter().map(|r| r[0]).collect();
    let columns = times
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            (
                t,
                rows.iter()
                    .map(|r| r.get(k + 1).copied().unwrap_or(f64::NAN))
                    .collect(),
            )
        })
        .collect();
    Some((coord, columns))
}

/// u over a series' second half, bin by bin.
fn second_half_profile(columns: &[(f64, Vec<f64>)]) -> Option<Vec<f64>> {
    let end = columns.last()?.0;
    let late: Vec<&Vec<f64>> = columns
        .iter()
        .filter(|c| c.0 >= 0.5 * end)
        .map(|c| &c.1)
        .collect();
    let n = late.first()?.len();
    Some(
        (0..n)
            .map(|i| late.iter().map(|u| u[i]).sum::<f64>() / late.len() as f64)
            .collect(),
    )
}

/// The largest difference between the two runs' second-half mean
/// profiles over the entry's run's u_max, where both kept their series for
/// every probe (same bins: within half a spacing).
fn series_difference(own: &Run, other: &Run) -> Option<f64> {
    let dp = own.job.case.particles.spacing;
    let a = super::record::profile_files(&own.source, &own.job.case.name);
    let b = super::record::profile_files(&other.source, &other.job.case.name);
    if a.is_empty() || a.len() != b.len() {
        return None;
    }
    let mut worst = 0.0f64;
    for (pa, pb) in a.iter().zip(&b) {
        let ((ca, sa), (cb, sb)) = (profile_series(pa)?, profile_series(pb)?);
        let (ua, ub) = (second_half_profile(&sa)?, second_half_profile(&sb)?);
        worst = worst.max(difference(&ca, &ua, &cb, &ub, dp)?);
    }
    Some(worst)
}
