//! Continuity (eq. 4); its density diffusion term is in `diffusion`.

/// One neighbour's contribution to dρᵢ/dt / ρᵢ: (mⱼ/ρⱼ) vᵢⱼ·∇ᵢWᵢⱼ.
#[inline]
pub fn rate(volume_j: f64, vij_dot_grad: f64) -> f64 {
    volume_j * vij_dot_grad
}
