//! What a run measured and how it ended: the types the report, the
//! validation and the exit code read.

use serde::{Deserialize, Serialize};

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Outcome {
    /// Reached the end time.
    EndTime,
    /// Every monitored flow rate's mean over a window agreed with the
    /// window before's within the tolerance, for a whole window.
    Steady {
        tolerance: f64,
        window: f64,
    },
    Interrupted,
    BlewUp {
        message: String,
        step: u64,
        id: u32,
    },
    /// The device failed (not the physics): the last good state is kept.
    DeviceFailed {
        message: String,
        step: u64,
    },
}

impl Outcome {
    /// Ran to its end time or to steady state (not interrupted, no blow-up).
    pub fn finished(&self) -> bool {
        matches!(self, Outcome::EndTime | Outcome::Steady { .. })
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProfileSeries {
    pub x: f64,
    /// "y" or "z".
    pub along: String,
    /// The other coordinate of the line in 3D: (axis, position).
    pub through: Option<(String, f64)>,
    /// The wall positions bounding the line at its station.
    pub walls: Option<(f64, f64)>,
    /// The CSV's rows, fixed at the start: the bins the initial state fills
    /// and their coordinate then (a lattice row). Coordinates averaged
    /// later drift by ~1e-10 m, so intervals are matched by bin, not by
    /// coordinate.
    pub rows: Vec<(usize, f64)>,
    /// End of each averaging interval.
    pub times: Vec<f64>,
    pub profiles: Vec<SeriesProfile>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SeriesProfile {
    /// The bin of each point (see [`ProfileSeries::rows`]).
    pub bins: Vec<usize>,
    pub coord: Vec<f64>,
    pub u: Vec<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FlowRates {
    pub stations: Vec<f64>,
    pub times: Vec<f64>,
    /// `values[k][s]`: average over the interval ending at `times[k]`, station s.
    pub values: Vec<Vec<f64>>,
    /// Per station, the mean over the last output interval (over the run's
    /// second half where that is shorter; over the steady window when the
    /// run stopped steady): what the report compares (a single short
    /// interval carries the noise of lattice columns streaming through the
    /// stations in inlet/outlet cases).
    pub final_mean: Option<Vec<f64>>,
    /// Per station, the standard deviation of the recorded rows (each a
    /// tenth of an output interval) about `final_mean` over the same window:
    /// how much the measured flow rate fluctuates there.
    pub final_std: Option<Vec<f64>>,
    /// Length of simulated time `final_mean` averages over, s.
    pub final_window: f64,
}

impl FlowRates {
    /// Mean and standard deviation of the recorded rows with times in
    /// (t_end − window, t_end], and the span they cover. No deviation from
    /// fewer than three rows: it would say nothing about the fluctuation.
    pub(super) fn mean_over_last(&self, window: f64) -> Option<(Vec<f64>, Option<Vec<f64>>, f64)> {
        let t_end = *self.times.last()?;
        let rows: Vec<(f64, &Vec<f64>)> = self
            .times
            .iter()
            .zip(&self.values)
            .filter(|(t, _)| **t > t_end - window * (1.0 + 1e-9))
            .map(|(t, v)| (*t, v))
            .collect();
        let first = rows.first()?.0;
        let n = rows.len() as f64;
        let mean: Vec<f64> = (0..self.stations.len())
            .map(|s| rows.iter().map(|(_, v)| v[s]).sum::<f64>() / n)
            .collect();
        let std = (rows.len() >= 3).then(|| {
            (0..self.stations.len())
                .map(|s| {
                    let ss: f64 = rows.iter().map(|(_, v)| (v[s] - mean[s]).powi(2)).sum();
                    (ss / n).sqrt()
                })
                .collect()
        });
        // The span covered: from the start of the first row's interval.
        let before = self
            .times
            .iter()
            .rev()
            .find(|t| **t < first)
            .copied()
            .unwrap_or(0.0);
        Some((mean, std, t_end - before))
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct ShearResult {
    pub x: f64,
    /// |du/dn| at the low and high wall of the final profile, 1/s.
    pub rate: Option<(f64, f64)>,
}

/// Everything a run measured, for the report.
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    pub case: String,
    pub backend: String,
    pub sound_speed: f64,
    pub sound_reason: String,
    /// Particles at the start: fluid + walls + buffer.
    pub particles: usize,
    pub fluid: usize,
    pub walls: usize,
    /// Inlet and outlet buffer particles at the start.
    pub buffer: usize,
    /// Particles at the end (with buffers, particles are created and removed).
    pub particles_final: usize,
    pub steps: u64,
    pub time: f64,
    pub last_dt: f64,
    pub wall_seconds: f64,
    pub outcome: Outcome,
    /// The signal that stopped an interrupted run (SIGINT, SIGTERM, SIGHUP).
    pub signal: Option<String>,
    /// Wall-clock start and end of the run, UTC, RFC 3339.
    pub started_utc: String,
    pub finished_utc: String,
    /// When it last resumed from a checkpoint (UTC, RFC 3339): its wall
    /// time ran from `started_utc` until it stopped, then from here.
    pub resumed_utc: Option<String>,
    pub flow_rates: FlowRates,
    pub profiles: Vec<ProfileSeries>,
    pub shear: Vec<ShearResult>,
    pub frames: Vec<(f64, String)>,
    /// The packing at the start, at every output and at the end.
    pub packing: Vec<super::Packing>,
    /// Inlet/outlet cases: particles created, converted and removed, and the
    /// fluid count at the end.
    pub exchange: Option<crate::engine::Exchange>,
    pub fluid_final: usize,
    /// Inlet velocity × the inlet section as built: the flow rate every
    /// station must carry (inlet/outlet cases).
    pub inflow: Option<f64>,
}

impl RunResult {
    /// Particles in − out − change of the fluid count: exactly 0 when no
    /// particle is lost or made outside the buffers.
    pub fn mass_balance(&self) -> Option<i64> {
        self.exchange.map(|e| {
            e.entered as i64 - e.left as i64 - (self.fluid_final as i64 - self.fluid as i64)
        })
    }

    /// Particle-steps per second of wall time.
    pub fn particle_steps_per_second(&self) -> f64 {
        self.particles as f64 * self.steps as f64 / self.wall_seconds.max(1e-9)
    }
}
