//! The language: text → pest tree ([`syntax`]) → checked case ([`check`]),
//! with units, diagnostics and `--set` overrides.

pub mod check;
pub mod diagnostic;
pub mod overrides;
pub mod syntax;
pub mod units;
