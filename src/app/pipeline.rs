//! The one way from a file to a runnable case: read → check (with the
//! `--set` overrides written in) → build → runnable, and the runs a sweep
//! expands into. `chan check`, `compile`, `run` and `validate` all go
//! through it, so they accept and refuse the same cases.

use crate::case::{Case, Initial, Span, Sweep, SweepParam};
use crate::geometry::{self, GeometryError, ParticleSet};
use crate::initial::InitialError;
use crate::lang::check::{self, Checked};
use crate::lang::overrides::{self, Override};
use std::path::Path;

/// A case's text as checked: the name to show (with the overrides), the text
/// the diagnostics point into, and the checker's outcome.
pub struct Source {
    pub name: String,
    pub text: String,
    pub checked: Checked,
}

/// Check a file's bytes with the overrides written in; the case records
/// them.
pub fn check_source(path: &Path, bytes: &[u8], sets: &[Override]) -> Source {
    let name = path.display().to_string();
    let (text, checked) = check::check_bytes(bytes);
    if sets.is_empty() || std::str::from_utf8(bytes).is_err() {
        return Source {
            name,
            text,
            checked,
        };
    }
    let (text, checked) = overrides::check(&text, sets);
    let list: Vec<String> = sets.iter().map(|o| o.text()).collect();
    Source {
        name: format!("{name} with --set {}", list.join(" --set ")),
        text,
        checked,
    }
}

/// Why a checked case has no particles to run: its geometry, or the start
/// it asks for.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct BuildError {
    pub message: String,
    /// The part of the case at fault, where one is.
    pub span: Option<Span>,
    /// How to fix it.
    pub help: String,
}

impl From<GeometryError> for BuildError {
    fn from(e: GeometryError) -> Self {
        BuildError {
            message: e.message,
            span: e.span,
            help: e.help,
        }
    }
}

impl From<InitialError> for BuildError {
    fn from(e: InitialError) -> Self {
        BuildError {
            message: e.message,
            span: e.span,
            help: e.help,
        }
    }
}

/// The particles of a checked case, built and in their initial state
/// (`initial`); `for_run` also asks whether the engine can run it (the
/// neighbour grid of a periodic channel).
pub fn build(case: &Case, for_run: bool) -> Result<ParticleSet, BuildError> {
    let mut set = geometry::build(case)?;
    if for_run {
        geometry::runnable(case)?;
    }
    crate::initial::apply(case, &mut set, &crate::numerics::eos(case))?;
    Ok(set)
}

/// One run of a sweep: the value, the case at it, the directory it is
/// written to (relative to the sweep's), and what else the value changed.
pub struct SweepPoint {
    pub value: f64,
    pub case: Case,
    pub dir: String,
    pub note: Option<String>,
}

/// The runs a sweep of `param` over `values` expands into, named
/// `{base}_{param}{k}` in directories `{param}_{k}` (k from 1).
pub fn sweep_points(case: &Case, base: &str, param: SweepParam, values: &[f64]) -> Vec<SweepPoint> {
    let pname = param.name();
    values
        .iter()
        .enumerate()
        .map(|(k, &value)| {
            let (mut c, note) = geometry::sweep_point(case, param, value);
            c.name = format!("{base}_{pname}{}", k + 1);
            SweepPoint {
                value,
                case: c,
                dir: format!("{pname}_{}", k + 1),
                note,
            }
        })
        .collect()
}

/// Whether a sweep runs its points one after another, each from the last
/// frame of the one before scaled by the ratio of their values
/// ([`Case::points_chain`]).
pub fn sweep_chains(case: &Case, sweep: &Sweep) -> bool {
    case.points_chain(sweep)
}

/// The start of `next` in a chain: the last frame of `prev`, whose run went
/// to `prev_dir`, scaled by the ratio of their values; `next` keeps its own
/// start where that ratio is not finite (a previous value of 0).
pub fn chain(next: &mut SweepPoint, prev: &SweepPoint, prev_dir: &Path) {
    let scale = next.value / prev.value;
    if scale.is_finite() {
        next.case.initial = Initial::From {
            dir: prev_dir.to_path_buf(),
            scale,
        };
    }
}
