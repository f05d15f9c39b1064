//! The SPH formulas of the paper's eqs. (4)–(11), each in its own small module,
//! written once for the CPU backend (the GPU backend mirrors them in WGSL and
//! is tested against these).

pub mod boundary;
pub mod cholesky;
pub mod continuity;
pub mod diffusion;
pub mod eos;
pub mod kernel;
pub mod momentum;
pub mod real;
pub mod shifting;
pub mod timestep;
pub mod viscosity;
