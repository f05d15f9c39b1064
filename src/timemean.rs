//! Time means of a run's flow-rate series, as `flowrate.csv` holds them:
//! per station the second half's mean, the samples' standard deviation and
//! the mean's standard error by batch means. One statistic for the
//! validation page (`validate`) and for the accuracy `chan check` expects
//! from the record (`accuracy`), so both read a record the same way; it
//! names nothing else of the crate.

/// The rows of a `flowrate.csv` (t, then Q at each of `stations`), past its
/// header; a row that does not parse to that many numbers is left out.
pub fn series_rows(text: &str, stations: usize) -> Vec<Vec<f64>> {
    text.lines()
        .skip(1)
        .filter_map(|l| l.split(',').map(|v| v.trim().parse().ok()).collect())
        .filter(|row: &Vec<f64>| row.len() == stations + 1)
        .collect()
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
    /// The mean's standard error by batch means: the half cut into
    /// [`BATCHES`] consecutive batches, the spread of their means over
    /// √batches. Consecutive samples are correlated (a packing column takes
    /// many samples to pass a station), so sd/√samples would claim too
    /// much. None with fewer than two samples a batch.
    pub se: Option<f64>,
}

/// Batches of a second half for its mean's standard error: few, so that
/// each is longer than the samples' correlation.
pub const BATCHES: usize = 5;

/// Per station, Q over the second half of a `flowrate.csv`'s rows (the
/// samples at t ≥ half the last sample's time): the steady window of a run
/// that went to its end time. None with fewer than two such samples.
pub fn second_half_of(stations: &[f64], rows: &[Vec<f64>]) -> Option<Vec<HalfMean>> {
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
                let per = late.len() / BATCHES;
                let se = (per >= 2).then(|| {
                    let means: Vec<f64> = late
                        .chunks_exact(per)
                        .take(BATCHES)
                        .map(|b| b.iter().map(|row| row[k + 1]).sum::<f64>() / per as f64)
                        .collect();
                    let m = means.iter().sum::<f64>() / BATCHES as f64;
                    let var =
                        means.iter().map(|b| (b - m).powi(2)).sum::<f64>() / (BATCHES - 1) as f64;
                    (var / BATCHES as f64).sqrt()
                });
                HalfMean {
                    x,
                    mean,
                    sd: var.sqrt(),
                    samples: late.len(),
                    worst,
                    se,
                }
            })
            .collect(),
    )
}
