//! One case from two starts (the manifest's `other_start`): the stations'
//! means over each run's second half with their standard deviations, the
//! difference between the starts beside its standard error (batch means,
//! `HalfMean::se`), their profiles against each other (the
//! second halves' means where both runs kept the series, else the last
//! ones), and the simulated time each start takes to settle.
//!
//! The settling rule: the steady flow is the second half of the longer of
//! the two runs (the same for both: a short run's own second half may not be
//! steady yet). Per station, its envelope is the largest relative deviation
//! of any of those samples from their mean: how far the steady flow itself
//! scatters (the packing's columns passing a station, 1–2% per sample). A
//! run has settled at its first sample from which every later sample of
//! every station lies within the envelope. No band or window is chosen: the
//! rule resolves to the sampling interval, and a start that is inside from
//! its first sample is said to be so.

use super::measure::{second_half, series};
use super::Run;
use crate::timemean::HalfMean;

/// A mean over a run's second half and its standard deviation.
pub type Mean = (f64, f64);

/// When a run settled: the time of its first sample from which every later
/// one lies within the steady envelope, and whether that is its first
/// sample at all (then it settled no later than that: the rule's
/// resolution).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settled {
    pub t: f64,
    pub from_first: bool,
}

/// The comparison of the entry's run (`own`) with its other start.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Per station: x, then (mean, standard deviation) over the second
    /// half of the entry's run and of the other start's.
    pub stations: Vec<(f64, Mean, Mean)>,
    /// Per station, the standard error of the difference of the two means
    /// (batch means, `HalfMean::se`), as a fraction of the entry's run's
    /// mean; None where a run has too few samples.
    pub difference_se: Vec<Option<f64>>,
    /// Simulated time to settle (the rule above): the entry's run, the
    /// other start's. None where the run never settled.
    pub settled: (Option<Settled>, Option<Settled>),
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
        self.worst().map(|(_, d)| d)
    }

    /// The station of the largest |difference| and that difference.
    fn worst(&self) -> Option<(usize, f64)> {
        self.stations
            .iter()
            .map(|(_, a, b)| ((b.0 - a.0) / a.0).abs())
            .enumerate()
            .reduce(|x, y| if y.1 > x.1 { y } else { x })
    }

    /// Twice the standard error of the largest difference: a difference
    /// below it cannot be told from zero with these runs.
    pub fn worst_resolved(&self) -> Option<f64> {
        let (k, _) = self.worst()?;
        self.difference_se
            .get(k)
            .copied()
            .flatten()
            .map(|se| 2.0 * se)
    }
}

/// The comparison, when both runs have a report and a flow-rate series.
pub fn compare(own: &Run, other: &Run) -> Option<Comparison> {
    let a = second_half(own)?;
    let b = second_half(other)?;
    if a.len() != b.len() {
        return None;
    }
    let stations = a
        .iter()
        .zip(&b)
        .map(|(p, q)| (p.x, (p.mean, p.sd), (q.mean, q.sd)))
        .collect();
    let difference_se = a
        .iter()
        .zip(&b)
        .map(|(p, q)| Some((p.se?.powi(2) + q.se?.powi(2)).sqrt() / p.mean.abs()))
        .collect();
    let (ra, rb) = (own.report.as_ref()?, other.report.as_ref()?);
    // The longer run's second half is the steady flow for both.
    let steady = if rb.simulated_time > ra.simulated_time {
        &b
    } else {
        &a
    };
    Some(Comparison {
        stations,
        difference_se,
        settled: (settling_time(own, steady), settling_time(other, steady)),
        simulated: (ra.simulated_time, rb.simulated_time),
        profiles: series_difference(own, other)
            .map(|d| (d, true))
            .or_else(|| {
                profile_difference(ra, rb, own.job.case.particles.spacing).map(|d| (d, false))
            }),
    })
}

/// The settling rule over the run's `flowrate.csv`, about the steady
/// flow's mean and envelope (`HalfMean::worst`) per station.
pub fn settling_time(run: &Run, steady: &[HalfMean]) -> Option<Settled> {
    let (stations, rows) = series(run)?;
    if steady.len() != stations.len() {
        return None;
    }
    let outside = |r: &Vec<f64>| {
        steady
            .iter()
            .enumerate()
            .any(|(s, h)| (r[s + 1] / h.mean - 1.0).abs() > h.worst)
    };
    match rows.iter().rposition(outside) {
        None => rows.first().map(|r| Settled {
            t: r[0],
            from_first: true,
        }),
        // The last sample is outside: it has not settled.
        Some(k) => rows.get(k + 1).map(|r| Settled {
            t: r[0],
            from_first: false,
        }),
    }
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
