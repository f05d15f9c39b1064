//! chan: compile micro-channel flow cases to particle sets and run them with
//! weakly-compressible SPH. Data flows one way:
//! text → [`lang`] (syntax, check) → [`case::Case`] → [`geometry`] → [`initial`] → [`engine`]
//! (CPU, [`gpu`]) → [`run`] → outputs ([`io`], [`report`]); [`app`] drives it.

// Vector components are indexed by axis (0..dim) throughout the numerics.
#![allow(clippy::needless_range_loop)]
// Diagnostics are returned by value; they are rare and not on a hot path.
#![allow(clippy::result_large_err)]

pub mod accuracy;
pub mod analytic;
pub mod app;
pub mod case;
pub mod engine;
pub mod estimate;
pub mod geometry;
pub mod gpu;
pub mod initial;
pub mod io;
pub mod lang;
pub mod numerics;
pub mod physics;
pub mod reference;
pub mod report;
pub mod run;
pub mod timemean;
pub mod validate;
