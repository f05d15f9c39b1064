//! Viscous terms of the momentum equation.

/// Laminar viscosity (eq. 5, Morris/Lo–Shao form): the coefficient k of
/// mⱼ 4ν0 (rᵢⱼ·∇ᵢWᵢⱼ)/((ρᵢ+ρⱼ)(rᵢⱼ²+η²)) vᵢⱼ = k · vᵢⱼ, given
/// `inv_den` = 1/((ρᵢ+ρⱼ)(rᵢⱼ²+η²)) (the pair loop's one division).
#[inline]
pub fn laminar(m_j: f64, nu0: f64, rij_dot_grad: f64, inv_den: f64) -> f64 {
    m_j * 4.0 * nu0 * rij_dot_grad * inv_den
}

/// One neighbour's share of the laminar operator's normalisation:
/// −Vⱼ F rᵢⱼ² · rᵢⱼ²/(rᵢⱼ²+η²). Summed over the neighbours and divided by the
/// dimension it is the factor by which eq. (5) reproduces ∇²u for a
/// quadratic u; exactly 1 only in the continuum limit without η.
/// `inv_r2e` = 1/(rᵢⱼ²+η²).
#[inline]
pub fn laplacian_norm(volume_j: f64, grad_f: f64, r2: f64, inv_r2e: f64) -> f64 {
    -volume_j * grad_f * r2 * r2 * inv_r2e
}

/// The factor that makes the laminar term exact for quadratic velocity
/// fields: dim / Σ laplacian_norm. On the paper's lattice (h = √2·dp in 2D,
/// η² = 0.01h²) eq. (5) alone gives 0.980 of the true viscous force, so an
/// unrenormalised run overshoots Poiseuille u_max by 2% at any resolution;
/// this restores first-order consistency. A particle with a truncated support
/// (no neighbours) keeps the raw operator.
#[inline]
pub fn renormalisation(norm_sum: f64, dim: usize) -> f64 {
    let k = norm_sum / dim as f64;
    if k > 0.5 {
        1.0 / k
    } else {
        1.0
    }
}

/// Monaghan artificial viscosity: the coefficient s of −mⱼ Πᵢⱼ ∇ᵢWᵢⱼ = s · rᵢⱼ,
/// Πᵢⱼ = −α c0 h μᵢⱼ / ρ̄ᵢⱼ for approaching pairs (vᵢⱼ·rᵢⱼ < 0), else 0,
/// μᵢⱼ = h vᵢⱼ·rᵢⱼ/(rᵢⱼ² + η²).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn artificial(
    m_j: f64,
    alpha: f64,
    c0: f64,
    h: f64,
    vij_dot_rij: f64,
    r2_eta2: f64,
    rho_i: f64,
    rho_j: f64,
    grad_f: f64,
) -> f64 {
    if vij_dot_rij >= 0.0 {
        return 0.0;
    }
    let mu = h * vij_dot_rij / r2_eta2;
    let pi = -alpha * c0 * mu / (0.5 * (rho_i + rho_j));
    -m_j * pi * grad_f
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::kernel::Kernel;

    /// On the 2D lattice with h = √2·dp the raw operator is 2% weak; the
    /// renormalisation makes its quadratic response exact.
    #[test]
    fn renormalised_laplacian_is_exact_on_a_lattice() {
        let dp = 1e-5;
        let h = 2f64.sqrt() * dp;
        let k = Kernel::new(h, 2);
        let eta2 = 0.01 * h * h;
        let (mut raw, mut norm) = (0.0, 0.0);
        for i in -4i32..=4 {
            for j in -4i32..=4 {
                if i == 0 && j == 0 {
                    continue;
                }
                let d = [i as f64 * dp, j as f64 * dp];
                let r2 = d[0] * d[0] + d[1] * d[1];
                let f = k.grad_factor(r2.sqrt());
                // u = y²/2 at the neighbour; ∇²u = 1. The raw Morris estimate is
                // 2 Σ V F r²/(r²+η²) (u_i − u_j).
                let uij = -0.5 * d[1] * d[1];
                raw += 2.0 * dp * dp * f * r2 / (r2 + eta2) * uij;
                norm += laplacian_norm(dp * dp, f, r2, 1.0 / (r2 + eta2));
            }
        }
        assert!((raw - 0.9802).abs() < 1e-3, "raw operator {raw}");
        let fixed = raw * renormalisation(norm, 2);
        assert!((fixed - 1.0).abs() < 1e-12, "renormalised {fixed}");
    }
}
