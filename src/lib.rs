//! chan: compile micro-channel flow cases to particle sets and run them with
//! weakly-compressible SPH. Data flows one way:
//! text → [`syntax`] → [`check`] → [`case::Case`] → [`geometry`] → [`engine`] →
//! [`run`] → outputs ([`vtk`], [`report`]).

// Vector components are indexed by axis (0..dim) throughout the numerics.
#![allow(clippy::needless_range_loop)]
// Diagnostics are returned by value; they are rare and not on a hot path.
#![allow(clippy::result_large_err)]

pub mod analytic;
pub mod batch;
pub mod case;
pub mod check;
pub mod diagnostic;
pub mod engine;
pub mod estimate;
pub mod format;
pub mod geometry;
pub mod gpu;
pub mod outdir;
pub mod output;
pub mod overrides;
pub mod physics;
pub mod plausible;
pub mod plot;
pub mod probes;
pub mod provenance;
pub mod report;
pub mod run;
pub mod signals;
pub mod summary;
pub mod sweep;
pub mod syntax;
pub mod units;
pub mod validate;
pub mod vtk;
