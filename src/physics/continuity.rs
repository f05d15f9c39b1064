//! Continuity (eq. 4); its density diffusion term is in `diffusion`.

use super::real::Real;

/// One neighbour's contribution to dρᵢ/dt / ρᵢ: (mⱼ/ρⱼ) vᵢⱼ·∇ᵢWᵢⱼ.
#[inline]
pub fn rate<T: Real>(volume_j: T, vij_dot_grad: T) -> T {
    volume_j * vij_dot_grad
}
