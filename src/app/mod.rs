//! What drives the stages: running built cases ([`batch`]), sweeps, the
//! summary `chan check` prints, and the one pipeline from a file to a runnable case.

pub mod batch;
pub mod pipeline;
pub mod summary;
pub mod sweep;
