//! The validation manifest (`examples/paper.toml`): which example stands
//! for each of the paper's cases, at what spacing it runs, and what the
//! paper reports for it, as data the document quotes and compares with.

use serde::Deserialize;
use std::path::Path;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The paper, as cited in the document.
    pub paper: String,
    /// The paper's hardware, for its GPU times.
    pub paper_hardware: String,
    #[serde(rename = "case")]
    pub cases: Vec<Entry>,
}

/// One of the paper's cases (or one of its sweeps).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    /// Names the run directory and the figures.
    pub name: String,
    /// The example file, relative to the manifest.
    pub example: String,
    pub title: String,
    /// Where in the paper: "Table 1, Poiseuille; Figure 2".
    pub source: String,
    /// The paper's particle count (tables 1 and 3), end time and GPU time.
    pub paper_np: Option<u64>,
    pub paper_end_time: Option<f64>,
    pub paper_gpu_minutes: Option<f64>,
    /// Run at this spacing instead of the example's, and why.
    pub spacing: Option<f64>,
    pub spacing_why: Option<String>,
    /// Stop at this simulated time instead of the example's end, and why.
    pub end_time: Option<f64>,
    pub end_why: Option<String>,
    /// Not run by `chan validate`, and why (the document says so).
    pub skip: Option<String>,
    /// Body forces to sweep when the example has no sweep of its own.
    #[serde(default)]
    pub sweep_force: Vec<f64>,
    /// Run `sweep_force`'s points each from the example's own start, not
    /// chained (`sweep ... independent`).
    #[serde(default)]
    pub sweep_independent: bool,
    /// Run each force point to the same distance moved: its end time times
    /// the first force over its own.
    #[serde(default)]
    pub sweep_same_distance: bool,
    /// Further spacings for a convergence study (the entry's own is one more).
    #[serde(default)]
    pub convergence: Vec<f64>,
    /// x of each cross-section colour map of u (Figures 13, 20, 23), m: one
    /// number or a list.
    #[serde(default, deserialize_with = "one_or_many")]
    pub cross_section: Vec<f64>,
    /// The same case run from another start too, compared on the page
    /// (`starts`).
    pub other_start: Option<OtherStart>,
    /// The paper's numbers for this case.
    #[serde(default)]
    pub paper_value: Vec<PaperValue>,
    #[serde(default)]
    pub target: Vec<Target>,
    /// Why the result is what it is, where a number alone would mislead.
    pub discussion: Option<String>,
}

/// A second run of an entry's case from another start: its stations' means
/// and the time each start takes to settle, against the entry's own run.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OtherStart {
    pub initial: Start,
    /// Its own end time, s (default: the entry's).
    pub end_time: Option<f64>,
    /// Why it runs and for how long.
    pub why: String,
}

/// A start a comparison can use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Start {
    Rest,
    Developed,
}

impl Start {
    pub fn initial(self) -> crate::case::Initial {
        match self {
            Start::Rest => crate::case::Initial::Rest,
            Start::Developed => crate::case::Initial::Developed,
        }
    }
    /// The run directory's name under the entry's.
    pub fn dir(self) -> &'static str {
        match self {
            Start::Rest => "from_rest",
            Start::Developed => "from_developed",
        }
    }
}

/// A number the paper prints, with where it prints it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperValue {
    pub quantity: Quantity,
    /// Station, m (for station quantities).
    pub at: Option<f64>,
    pub value: f64,
    pub unit: String,
    pub source: String,
}

/// A target: the measured quantity's error within `within` (a fraction).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Target {
    pub quantity: Quantity,
    pub at: Option<f64>,
    /// None: shown, with no target.
    pub within: Option<f64>,
    /// The paper's own error for it, as a fraction, where it gives one.
    pub paper_error: Option<f64>,
}

/// The quantities the document knows how to measure from the reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Q against its analytic value (mean over the stations).
    FlowRate,
    /// Q at one station against the inflow (inlet cases).
    StationFlowRate,
    /// Mean velocity Q/A at one station.
    MeanVelocity,
    /// (max − min)/mean of Q over the stations.
    StationSpread,
    /// |du/dn| at the walls against the analytic value.
    WallShear,
    /// C of the least-squares fit f = C/Re over a sweep.
    FRe,
    /// Q(g)/g against the first point's, over a force sweep.
    Linearity,
    /// Q against the lubrication estimate (a series of developed sections).
    Lubrication,
    /// Q against chan's continuum reference (`chan reference`, 2D).
    Continuum,
}

impl Quantity {
    /// The quantity's name in a figure's legend.
    pub fn label(self) -> &'static str {
        match self {
            Quantity::FlowRate => "flow rate",
            Quantity::StationFlowRate => "station flow rate",
            Quantity::MeanVelocity => "mean velocity",
            Quantity::StationSpread => "station spread",
            Quantity::WallShear => "wall velocity derivative",
            Quantity::FRe => "f·Re",
            Quantity::Linearity => "linearity",
            Quantity::Lubrication => "against lubrication",
            Quantity::Continuum => "against the continuum reference",
        }
    }
}

impl Manifest {
    pub fn load(path: &Path) -> Result<Manifest, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let m: Manifest = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut seen = std::collections::HashSet::new();
        for e in &m.cases {
            if !seen.insert(&e.name) {
                return Err(format!("{}: entry `{}` twice", path.display(), e.name));
            }
        }
        Ok(m)
    }
}

/// One value or a list of them, in a manifest or a record.
#[derive(Deserialize)]
#[serde(untagged)]
pub(super) enum OneOrMany<T> {
    One(T),
    Many(Vec<T>),
}

impl<T> OneOrMany<T> {
    pub(super) fn into_vec(self) -> Vec<T> {
        match self {
            OneOrMany::One(x) => vec![x],
            OneOrMany::Many(v) => v,
        }
    }
}

/// A number or a list of numbers.
fn one_or_many<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    Ok(OneOrMany::deserialize(d)?.into_vec())
}
