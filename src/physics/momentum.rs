//! Momentum (eq. 5): the pressure term. (Viscosity is in `viscosity`; the body
//! force is added once per particle.)

/// Coefficient s of −mⱼ (Pᵢ + Pⱼ)/(ρᵢρⱼ) ∇ᵢWᵢⱼ = s · rᵢⱼ, given ∇ᵢWᵢⱼ = F rᵢⱼ.
#[inline]
pub fn pressure(m_j: f64, p_i: f64, p_j: f64, rho_i: f64, rho_j: f64, grad_f: f64) -> f64 {
    -m_j * (p_i + p_j) / (rho_i * rho_j) * grad_f
}

/// The same coefficient with the per-particle quotients precomputed:
/// (Pᵢ + Pⱼ)/(ρᵢρⱼ) = (Pᵢ/ρᵢ)/ρⱼ + (Pⱼ/ρⱼ)/ρᵢ, so a pair costs no division.
#[inline]
pub fn pressure_split(
    m_j: f64,
    p_over_rho_i: f64,
    p_over_rho_j: f64,
    inv_rho_i: f64,
    inv_rho_j: f64,
    grad_f: f64,
) -> f64 {
    -m_j * (p_over_rho_i * inv_rho_j + p_over_rho_j * inv_rho_i) * grad_f
}

#[cfg(test)]
mod tests {
    #[test]
    fn split_form_equals_the_direct_one() {
        let (m, pi, pj, ri, rj, f) = (2e-7, 3.1, -0.4, 1000.2, 999.7, -1.3e12);
        let direct = super::pressure(m, pi, pj, ri, rj, f);
        let split = super::pressure_split(m, pi / ri, pj / rj, 1.0 / ri, 1.0 / rj, f);
        assert!((direct - split).abs() <= 1e-12 * direct.abs());
    }
}
