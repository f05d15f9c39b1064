//! Continuity (eq. 4) and the optional density diffusion term.

/// One neighbour's contribution to dρᵢ/dt / ρᵢ: (mⱼ/ρⱼ) vᵢⱼ·∇ᵢWᵢⱼ.
#[inline]
pub fn rate(volume_j: f64, vij_dot_grad: f64) -> f64 {
    volume_j * vij_dot_grad
}

/// Molteni–Colagrossi density diffusion, one neighbour's contribution to
/// dρᵢ/dt: δ h c0 · 2(ρᵢ − ρⱼ) (rᵢⱼ·∇ᵢWᵢⱼ)/(rᵢⱼ² + η²) · Vⱼ, i.e. δ h c0
/// times Brookshaw's Laplacian of ρ (rᵢⱼ·∇ᵢWᵢⱼ < 0, so a denser neighbour
/// raises ρᵢ). `dhc` is δ·h·c0; the difference of deviations equals ρᵢ − ρⱼ
/// exactly.
#[inline]
pub fn diffusion(
    dhc: f64,
    drho_i_minus_j: f64,
    rij_dot_grad: f64,
    r2_eta2: f64,
    volume_j: f64,
) -> f64 {
    dhc * 2.0 * drho_i_minus_j * rij_dot_grad / r2_eta2 * volume_j
}

#[cfg(test)]
mod tests {
    use crate::physics::kernel::Kernel;

    /// A particle denser than its lattice neighbours loses density at the
    /// rate δ h c0 ∇²ρ: for ρ = ρ0 + x²/2 around it, ∇²ρ = 1 (to the
    /// lattice's accuracy, 2% on this lattice as for the viscous term).
    #[test]
    fn diffusion_smooths_a_bump_at_the_laplacian_rate() {
        let dp = 1e-5;
        let h = 2f64.sqrt() * dp;
        let k = Kernel::new(h, 2);
        let eta2 = 0.01 * h * h;
        let (mut bump, mut quad) = (0.0, 0.0);
        for i in -4i32..=4 {
            for j in -4i32..=4 {
                if (i, j) == (0, 0) {
                    continue;
                }
                let r2 = ((i * i + j * j) as f64) * dp * dp;
                let f = k.grad_factor(r2.sqrt());
                // ρᵢ − ρⱼ = +1 for every neighbour: a bump must go down.
                bump += super::diffusion(1.0, 1.0, f * r2, r2 + eta2, dp * dp);
                // ρⱼ = x²/2: ρᵢ − ρⱼ = −x²/2.
                let x = i as f64 * dp;
                quad += super::diffusion(1.0, -0.5 * x * x, f * r2, r2 + eta2, dp * dp);
            }
        }
        assert!(bump < 0.0, "diffusion must lower a bump, rate {bump}");
        assert!((quad - 1.0).abs() < 0.03, "∇²ρ estimate {quad}");
    }
}
