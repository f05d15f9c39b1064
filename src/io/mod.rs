//! Files and text a person or a program reads: VTK frames, atomic writes,
//! the output directory, provenance and the one number formatter.

pub mod atomic;
pub mod format;
pub mod outdir;
pub mod provenance;
pub mod vtk;
