//! What a report holds: `report.json`'s types.

use crate::case::Section;
use crate::run::Outcome;
use serde::{Deserialize, Serialize};

/// One measured quantity and, where one exists, its analytic value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub name: String,
    pub measured: f64,
    pub analytic: Option<f64>,
    pub unit: String,
    /// (measured − analytic)/|analytic|; None without an analytic value or
    /// when it is zero.
    pub rel_error: Option<f64>,
    /// The standard deviation over the window `measured` is the time mean
    /// of, for a quantity that fluctuates (a station's flow rate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std: Option<f64>,
}

impl Comparison {
    pub(super) fn new(
        name: impl Into<String>,
        measured: f64,
        analytic: Option<f64>,
        unit: &str,
    ) -> Self {
        let rel_error = analytic
            .filter(|a| *a != 0.0 && a.is_finite())
            .map(|a| (measured - a) / a.abs());
        Comparison {
            name: name.into(),
            measured,
            analytic,
            unit: unit.into(),
            rel_error,
            std: None,
        }
    }

    /// The measured value as a person reads it: `mean ± std` where it is a
    /// time mean of a fluctuating quantity.
    pub fn measured_text(&self) -> String {
        use crate::io::format::num;
        match self.std {
            Some(sd) => format!("{} ± {}", num(self.measured), crate::io::format::sig(sd, 2)),
            None => num(self.measured),
        }
    }
}

/// The case facts a reader of the report needs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CaseSummary {
    pub name: String,
    pub dim: usize,
    /// Particle spacing dp, m.
    pub dp: f64,
    /// Smoothing length h, m.
    pub h: f64,
    /// Particles at the start: fluid + walls + buffer.
    pub particles: usize,
    pub fluid: usize,
    pub walls: usize,
    /// Inlet and outlet buffer particles at the start (0 in reports written
    /// before they were recorded).
    #[serde(default)]
    pub buffer: usize,
    /// Particles at the end (buffers create and remove them).
    #[serde(default)]
    pub particles_final: Option<usize>,
    pub periodic: bool,
    pub sections: Vec<Section>,
    pub body_force: f64,
    pub viscosity: f64,
    pub wall_model: String,
    /// Density diffusion δ; None when off (and in reports written before
    /// it was recorded, which all ran without).
    #[serde(default)]
    pub diffusion: Option<f64>,
    /// The state the run started from, in words (`initial`; reports
    /// written before it was recorded all started at rest).
    #[serde(default = "rest")]
    pub initial: String,
    /// Whether the run packed its particles (`physics { shifting }`); None
    /// in reports written before it was recorded, which all had it on with
    /// an inlet and off when periodic.
    #[serde(default)]
    pub shifting: Option<bool>,
    /// The viscous term as the case wrote it (`laminar`, `laminar tensor`,
    /// `artificial α`); None in reports written before it was recorded.
    #[serde(default)]
    pub viscous_term: Option<String>,
    /// The pressure term's form (`plain`, `corrected`); None in reports
    /// written before it was recorded.
    #[serde(default)]
    pub pressure_term: Option<String>,
    /// Continuity's form (`plain`, `corrected`); None in reports written
    /// before it was recorded.
    #[serde(default)]
    pub continuity_term: Option<String>,
}

impl CaseSummary {
    /// The viscous term, in reports old and new: those written before it
    /// was recorded ran `laminar` (every case of the validation did; the
    /// tensor form came after).
    pub fn viscous_term(&self) -> &str {
        self.viscous_term.as_deref().unwrap_or("laminar")
    }

    /// The pressure term, in reports old and new: those written before it
    /// was recorded ran `plain` (the corrected form came after).
    pub fn pressure_term(&self) -> &str {
        self.pressure_term.as_deref().unwrap_or("plain")
    }

    /// Continuity's form, in reports old and new: those written before it
    /// was recorded ran `plain` (the corrected form came after).
    pub fn continuity_term(&self) -> &str {
        self.continuity_term.as_deref().unwrap_or("plain")
    }

    /// Whether the run packed its particles, in reports old and new.
    pub fn shifted(&self) -> bool {
        self.shifting.unwrap_or(!self.periodic)
    }
}

fn rest() -> String {
    "rest".into()
}

/// The last averaged flow rate at each station.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FinalFlowRates {
    pub time: f64,
    pub stations: Vec<f64>,
    /// Per station, the time mean over the final window.
    pub values: Vec<f64>,
    /// Per station, the standard deviation of the flow rate over that
    /// window (absent in records written before it was kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub std: Option<Vec<f64>>,
    /// The final window, s (0 in records written before it was kept).
    #[serde(default)]
    pub window: f64,
    /// The filter the station flow rates were measured with
    /// (`run::probes::flow_filter`); empty in records written before the
    /// Gaussian, whose stations weighed by a hat one dp wide.
    #[serde(default)]
    pub filter: String,
}

/// The last averaged profile of a probe, with the analytic one at its bins.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FinalProfile {
    /// 1-based, as in the profile CSV and the SVG names.
    pub probe: usize,
    pub x: f64,
    pub along: String,
    pub through: Option<(String, f64)>,
    pub walls: Option<(f64, f64)>,
    pub time: f64,
    pub coord: Vec<f64>,
    pub u: Vec<f64>,
    pub u_analytic: Option<Vec<f64>>,
}

/// Everything in `report.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Report {
    pub case: CaseSummary,
    pub outcome: Outcome,
    /// The outcome in words, as in `report.md`.
    pub stopped_because: String,
    pub simulated_time: f64,
    pub steps: u64,
    pub last_dt: f64,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    pub backend: String,
    pub sound_speed: f64,
    pub sound_reason: String,
    pub comparisons: Vec<Comparison>,
    /// What the references assume, and anything that could not be compared.
    pub notes: Vec<String>,
    pub final_flow_rates: Option<FinalFlowRates>,
    pub final_profiles: Vec<FinalProfile>,
    /// SVG files written, relative to the report's directory.
    pub plots: Vec<String>,
    /// The signal that stopped an interrupted run.
    #[serde(default)]
    pub interrupted_by: Option<String>,
    /// How the run was made: chan's version, command line, backend, threads,
    /// wall-clock start and end, the input (None in reports written before
    /// it was recorded, and for reports written outside `chan run`).
    #[serde(default)]
    pub provenance: Option<crate::io::provenance::Provenance>,
}
