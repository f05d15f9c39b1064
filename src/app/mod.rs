//! What drives the stages: running built cases ([`batch`]), sweeps, the
//! summary `chan check` prints, and the signals that stop a run.

pub mod batch;
pub mod signals;
pub mod summary;
pub mod sweep;
