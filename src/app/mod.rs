//! What drives the stages: running built cases ([`batch`]), a sweep's points
//! side by side or chained ([`chain`]), sweeps' summaries, the
//! summary `chan check` prints, and the one pipeline from a file to a runnable case.

pub mod batch;
pub mod chain;
pub mod pipeline;
pub mod summary;
pub mod sweep;
