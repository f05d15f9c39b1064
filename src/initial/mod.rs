//! The run's initial state: the stage between geometry and the engine. It
//! takes the case, the particle set geometry built (at rest, at ρ0) and the
//! case's equation of state, and writes the velocities and densities the run
//! starts from (`initial` in the case):
//!
//! - `rest`: nothing (the set as built; the paper's start and the default);
//! - `developed`: the lubrication estimate of the channel (`developed`);
//! - `from "DIR" [scale K]`: another run's last frame, checked against the
//!   built set (`warm`).
//!
//! `app::pipeline::build` calls [`apply`], so `chan compile`, `run`, sweeps
//! and `validate` all start from the same state.

mod developed;
mod warm;

pub use developed::{estimate, Estimate};
pub use warm::last_frame;

use crate::case::{Case, Initial, Span};
use crate::geometry::ParticleSet;
use crate::physics::eos::Eos;

/// A start that cannot be made: the message and how to fix it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct InitialError {
    pub message: String,
    /// Where in the case text; None (the start may come from `--from`).
    pub span: Option<Span>,
    pub help: String,
}

impl InitialError {
    fn new(message: impl Into<String>, help: impl Into<String>) -> Self {
        InitialError {
            message: message.into(),
            span: None,
            help: help.into(),
        }
    }
}

/// A warning for a start that will not begin where it seems to (a warm
/// start whose run packed its particles otherwise: `warm::packing_change`).
pub fn start_warning(case: &Case) -> Option<String> {
    match &case.initial {
        Initial::From { dir, .. } => warm::packing_change(dir, case.relaxes_density()),
        _ => None,
    }
}

/// Writes the case's initial state into the built set. `rest` leaves it as
/// built, bit for bit.
pub fn apply(case: &Case, set: &mut ParticleSet, eos: &Eos) -> Result<(), InitialError> {
    match &case.initial {
        Initial::Rest => Ok(()),
        Initial::Developed => {
            developed::apply(case, set, eos);
            Ok(())
        }
        Initial::From { dir, scale } => warm::apply(set, dir, *scale, eos),
    }
}
