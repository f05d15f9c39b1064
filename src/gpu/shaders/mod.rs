//! The SPH step's WGSL, one file per stage, put together into one module
//! (one shared bind-group layout; WGSL lets a function be used before or
//! after it is declared, so the order is for the reader).

use super::uniforms::Uniforms;

/// Bindings, particle kinds, cells and separations, the workgroup maximum.
pub const COMMON: &str = include_str!("common.wgsl");
/// One function per formula of `src/physics`, named after its Rust twin;
/// they read nothing but their arguments and `P`.
pub const PHYSICS: &str = include_str!("physics.wgsl");
/// Re-binning, neighbour and mirror lists, and the iterators over them.
pub const LISTS: &str = include_str!("lists.wgsl");
/// EOS, buffer fits, wall fits, density gradients.
pub const FITS: &str = include_str!("fits.wgsl");
/// Continuity and momentum over the neighbours; the shift's slab means.
pub const INTERACTION: &str = include_str!("interaction.wgsl");
/// dt, the integrators, the check.
pub const INTEGRATE: &str = include_str!("integrate.wgsl");
/// Role changes at the inlet and outlet planes.
pub const PLANES: &str = include_str!("planes.wgsl");

/// The whole SPH step: the uniform block's declaration, then the stages.
pub fn sph() -> String {
    let mut s = Uniforms::wgsl();
    for part in [COMMON, PHYSICS, LISTS, FITS, INTERACTION, INTEGRATE, PLANES] {
        s.push('\n');
        s.push_str(part);
    }
    s
}
