//! Viscous terms of the momentum equation.

use super::cholesky;
use super::real::{F64x4, Real};

/// Laminar viscosity (eq. 5, Morris/Lo–Shao form): the coefficient k of
/// mⱼ 4ν0 (rᵢⱼ·∇ᵢWᵢⱼ)/((ρᵢ+ρⱼ)(rᵢⱼ²+η²)) vᵢⱼ = k · vᵢⱼ, given
/// `inv_den` = 1/((ρᵢ+ρⱼ)(rᵢⱼ²+η²)) (the pair loop's one division).
#[inline]
pub fn laminar<T: Real>(m_j: T, nu0: T, rij_dot_grad: T, inv_den: T) -> T {
    m_j * T::splat(4.0) * nu0 * rij_dot_grad * inv_den
}

/// One neighbour's share of the laminar operator's normalisation:
/// −Vⱼ F rᵢⱼ² · rᵢⱼ²/(rᵢⱼ²+η²). Summed over the neighbours and divided by the
/// dimension it is the factor by which eq. (5) reproduces ∇²u for a
/// quadratic u; exactly 1 only in the continuum limit without η.
/// `inv_r2e` = 1/(rᵢⱼ²+η²).
#[inline]
pub fn laplacian_norm<T: Real>(volume_j: T, grad_f: T, r2: T, inv_r2e: T) -> T {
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

/// The symmetric index pairs (a, b) of a D-dimensional second-order tensor:
/// the diagonal first.
const PAIRS2: [(usize, usize); 3] = [(0, 0), (1, 1), (0, 1)];
const PAIRS3: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

/// The laminar operator made exact for quadratic fields in any packing, not
/// only in one whose second moment is isotropic. The scalar renormalisation
/// divides by the trace of N = Σ ln ê êᵀ (ln = `laplacian_norm`, ê = r/|r|);
/// where N is anisotropic it weighs the curvature along each direction by
/// that direction's share: plates whose rows slide past each other (every
/// steady shear flow) have N_yy below tr N/2, so the shear's viscous force
/// comes out weak by a fixed fraction at every resolution. Here each pair's
/// term is weighted by êᵀAê, A (symmetric) chosen so that the weighted
/// sum reproduces the trace of the Hessian exactly: with G_pq = Σ ln ŝ_p ŝ_q
/// (ŝ_p = ê_a ê_b for the index pair p) and S_c,q = Σ k v_ij,c ŝ_q, the
/// viscous acceleration is Σ_q x_q S_c,q with G x = (1 on the diagonal
/// pairs, 0 off it).
///
/// Generic over the lane type so that a cluster's four particles sum their
/// moments in packed lanes (`F64x4`), each lane by its scalar operations.
#[derive(Debug, Clone, Copy, Default)]
pub struct LaplacianMoments<T = f64> {
    g: [[T; 6]; 6],
    s: [[T; 6]; 3],
}

impl<T: Real> LaplacianMoments<T> {
    /// One neighbour: its `laplacian_norm` ln, separation d, 1/|d|², the
    /// laminar coefficient k and velocity difference vij. A lane that is no
    /// pair has ln = k = 0 and 1/|d|² = 0 (not ∞: its |d| may be 0), so it
    /// adds zeros, which change no sum's bits.
    #[inline(always)]
    pub fn add<const D: usize>(&mut self, ln: T, d: [T; 3], inv_r2: T, k: T, vij: [T; 3]) {
        let pairs: &[(usize, usize)] = if D == 2 { &PAIRS2 } else { &PAIRS3 };
        let mut sh = [T::splat(0.0); 6];
        for (q, &(a, b)) in pairs.iter().enumerate() {
            sh[q] = d[a] * d[b] * inv_r2;
        }
        let n = pairs.len();
        for p in 0..n {
            let lp = ln * sh[p];
            for q in p..n {
                self.g[p][q] = self.g[p][q] + lp * sh[q];
            }
        }
        for c in 0..D {
            let kv = k * vij[c];
            for q in 0..n {
                self.s[c][q] = self.s[c][q] + kv * sh[q];
            }
        }
    }
}

impl LaplacianMoments<F64x4> {
    /// Lane l's moments.
    pub fn lane(&self, l: usize) -> LaplacianMoments {
        LaplacianMoments {
            g: self.g.map(|row| row.map(|v| v.0[l])),
            s: self.s.map(|row| row.map(|v| v.0[l])),
        }
    }
}

impl LaplacianMoments {
    /// The viscous acceleration, or None where G is ill-conditioned (too
    /// few directions among the neighbours).
    pub fn finish(&self, dim: usize) -> Option<[f64; 3]> {
        let n = if dim == 2 { 3 } else { 6 };
        let l = cholesky::factor(&self.g, n, 1e-8)?;
        let mut b = [0.0f64; 6];
        for v in b.iter_mut().take(dim) {
            *v = 1.0;
        }
        let x = cholesky::solve(&l, &b, n);
        let mut out = [0.0f64; 3];
        for c in 0..dim {
            out[c] = (0..n).map(|q| x[q] * self.s[c][q]).sum();
        }
        Some(out)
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

    /// Rows sliding past each other (a shear flow's lattice): the scalar
    /// renormalisation's response to u = y²/2 is off 1, the tensor one's
    /// is exact, in 2D and 3D.
    #[test]
    fn tensor_laplacian_is_exact_on_a_sheared_lattice() {
        for dim in [2usize, 3] {
            let dp = 1e-5;
            let h = (dim as f64).sqrt() * dp;
            let kern = Kernel::new(h, dim);
            let eta2 = 0.01 * h * h;
            let vol = dp.powi(dim as i32);
            let (mut raw, mut norm) = (0.0, 0.0);
            let mut mom = LaplacianMoments::default();
            let nz = if dim == 3 { 4 } else { 0 };
            for k in -4i32..=4 {
                for l in -nz..=nz {
                    // Row (k, l) slid along x by a fraction of dp.
                    let off = (0.37 * k as f64 + 0.61 * l as f64).rem_euclid(1.0);
                    let off = if k == 0 && l == 0 { 0.0 } else { off };
                    for i in -6i32..=6 {
                        let d = [(i as f64 + off) * dp, k as f64 * dp, l as f64 * dp];
                        let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                        if r2 == 0.0 {
                            continue;
                        }
                        let f = kern.grad_factor(r2.sqrt());
                        // u_i − u_j for u = y²/2 (u_i = 0 at the origin).
                        let uij = -0.5 * d[1] * d[1];
                        let kc = 2.0 * vol * f * r2 / (r2 + eta2);
                        raw += kc * uij;
                        let ln = laplacian_norm(vol, f, r2, 1.0 / (r2 + eta2));
                        norm += ln;
                        if dim == 2 {
                            mom.add::<2>(ln, d, 1.0 / r2, kc, [uij, 0.0, 0.0]);
                        } else {
                            mom.add::<3>(ln, d, 1.0 / r2, kc, [uij, 0.0, 0.0]);
                        }
                    }
                }
            }
            let scalar = raw * renormalisation(norm, dim);
            let tensor = mom.finish(dim).expect("well conditioned")[0];
            assert!((scalar - 1.0).abs() > 1e-4, "{dim}D scalar {scalar}");
            assert!((tensor - 1.0).abs() < 1e-12, "{dim}D tensor {tensor}");
        }
    }
}
