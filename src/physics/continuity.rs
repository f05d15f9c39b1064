//! Continuity (eq. 4) and the optional density diffusion term.

/// One neighbour's contribution to dρᵢ/dt / ρᵢ: (mⱼ/ρⱼ) vᵢⱼ·∇ᵢWᵢⱼ.
#[inline]
pub fn rate(volume_j: f64, vij_dot_grad: f64) -> f64 {
    volume_j * vij_dot_grad
}

/// Molteni–Colagrossi density diffusion, one neighbour's contribution to
/// dρᵢ/dt: δ h c0 · 2(ρⱼ − ρᵢ) (rᵢⱼ·∇ᵢWᵢⱼ)/(rᵢⱼ² + η²) · Vⱼ.
/// `dhc` is δ·h·c0; the difference of deviations equals ρⱼ − ρᵢ exactly.
#[inline]
pub fn diffusion(
    dhc: f64,
    drho_j_minus_i: f64,
    rij_dot_grad: f64,
    r2_eta2: f64,
    volume_j: f64,
) -> f64 {
    dhc * 2.0 * drho_j_minus_i * rij_dot_grad / r2_eta2 * volume_j
}
