//! Momentum (eq. 5): the pressure term. (Viscosity is in `viscosity`; the body
//! force is added once per particle.)

use super::cholesky;
use super::real::{F64x4, Real};

/// Coefficient s of −mⱼ (Pᵢ + Pⱼ)/(ρᵢρⱼ) ∇ᵢWᵢⱼ = s · rᵢⱼ, given ∇ᵢWᵢⱼ = F rᵢⱼ.
#[inline]
pub fn pressure(m_j: f64, p_i: f64, p_j: f64, rho_i: f64, rho_j: f64, grad_f: f64) -> f64 {
    -m_j * (p_i + p_j) / (rho_i * rho_j) * grad_f
}

/// The same coefficient with the per-particle quotients precomputed:
/// (Pᵢ + Pⱼ)/(ρᵢρⱼ) = (Pᵢ/ρᵢ)/ρⱼ + (Pⱼ/ρⱼ)/ρᵢ, so a pair costs no division.
#[inline]
pub fn pressure_split<T: Real>(
    m_j: T,
    p_over_rho_i: T,
    p_over_rho_j: T,
    inv_rho_i: T,
    inv_rho_j: T,
    grad_f: T,
) -> T {
    -m_j * (p_over_rho_i * inv_rho_j + p_over_rho_j * inv_rho_i) * grad_f
}

/// Coefficient s of −Vⱼ (Pⱼ − Pᵢ)/ρᵢ ∇ᵢWᵢⱼ = s · rᵢⱼ: the pressure term of
/// `pressure corrected`, summed and then divided by the second moment
/// (`GradientMoments`).
///
/// It sees pressure differences only. The symmetric term's sum is this one
/// plus −(2Pᵢ/ρᵢ) Σ Vⱼ ∇ᵢWᵢⱼ, which vanishes only where the volumes are
/// uniform and the packing regular; in a weakly compressible pressure-driven
/// flow the volumes follow the pressure (Vⱼ ∝ 1/ρⱼ), so the absolute
/// pressure itself pushes the fluid. Measured on the 2D developing plates at
/// 20 across: raising the outlet pressure by 0.004 Pa (0.2% of ρ0c²) made
/// the developed gradient 1.07% steeper for the same flow with the
/// symmetric term (corrected by M), and changed nothing with this one.
#[inline]
pub fn pressure_difference<T: Real>(volume_j: T, p_i: T, p_j: T, inv_rho_i: T, grad_f: T) -> T {
    -volume_j * (p_j - p_i) * inv_rho_i * grad_f
}

/// The pressure term made exact for a linear pressure in any packing
/// (`pressure corrected`; Bonet & Lok's kernel gradient correction). For
/// p = G·x the sum Σ s rᵢⱼ of `pressure_difference` is −M G/ρ with the
/// neighbours' second moment M = −Σ Vⱼ F rᵢⱼ rᵢⱼᵀ, which is the identity only
/// in the continuum limit: on the paper's lattice (h = √2·dp) it is 0.992 I
/// in 2D and 0.997 I in 3D, at every resolution, so a pressure-driven flow
/// needs a gradient 0.8% (2D) steeper than the one that drives it, where a
/// force-driven one needs none. Solving M x = the sum removes it.
///
/// Generic over the lane type, as `viscosity::LaplacianMoments` is.
#[derive(Debug, Clone, Copy, Default)]
pub struct GradientMoments<T = f64> {
    /// M's upper triangle.
    m: [[T; 3]; 3],
}

impl<T: Real> GradientMoments<T> {
    /// One neighbour: its volume, kernel gradient factor F (0 in a lane
    /// that is no pair, which then adds zeros) and separation d.
    #[inline(always)]
    pub fn add<const D: usize>(&mut self, volume_j: T, grad_f: T, d: [T; 3]) {
        let w = -volume_j * grad_f;
        for a in 0..D {
            let wa = w * d[a];
            for b in a..D {
                self.m[a][b] = self.m[a][b] + wa * d[b];
            }
        }
    }
}

impl GradientMoments<F64x4> {
    /// Lane l's moment.
    pub fn lane(&self, l: usize) -> GradientMoments {
        GradientMoments {
            m: self.m.map(|row| row.map(|v| v.0[l])),
        }
    }
}

impl GradientMoments {
    /// The pressure acceleration `sum` (Σ s rᵢⱼ) with M⁻¹ applied, or None
    /// where M is ill-conditioned (neighbours on too few sides).
    pub fn correct(&self, sum: [f64; 3], dim: usize) -> Option<[f64; 3]> {
        self.correct_rows([sum], dim).map(|[x]| x)
    }

    /// `correct` for each of K vectors, M factored once.
    pub fn correct_rows<const K: usize>(
        &self,
        rows: [[f64; 3]; K],
        dim: usize,
    ) -> Option<[[f64; 3]; K]> {
        let l = cholesky::factor(&self.m, dim, 1e-8)?;
        Some(rows.map(|b| cholesky::solve(&l, &b, dim)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::kernel::Kernel;

    /// A linear pressure on a lattice whose rows slide past each other, with
    /// a 10 Pa offset, the volumes uniform or following the pressure as a
    /// weakly compressible fluid's do: the symmetric form's gradient is off
    /// by the second moment (0.992 on the 2D lattice) and, where the volumes
    /// vary, also by the offset even after M⁻¹; the corrected one (the
    /// difference form with M⁻¹) is exact, in 2D and 3D.
    #[test]
    fn corrected_gradient_is_exact_for_a_linear_pressure() {
        for dim in [2usize, 3] {
            let dp = 1e-5;
            let h = (dim as f64).sqrt() * dp;
            let kern = Kernel::new(h, dim);
            let rho0 = 1000.0;
            let m = rho0 * dp.powi(dim as i32);
            let grad = [3.0e4, -1.5e4, 0.7e4];
            let p = |x: [f64; 3]| 10.0 + (0..dim).map(|c| grad[c] * x[c]).sum::<f64>();
            // ρ = ρ0 (1 + p/K): uniform (K = ∞) or 1% per Pa.
            for k_eos in [f64::INFINITY, 100.0] {
                let rho = |x: [f64; 3]| rho0 * (1.0 + p(x) / k_eos);
                for slide in [0.0, 0.37] {
                    let (mut sym, mut sum) = ([0.0f64; 3], [0.0f64; 3]);
                    let mut mom = GradientMoments::default();
                    let (mut sizes, mut terms) = ([0.0f64; 3], 0usize);
                    let nz = if dim == 3 { 4 } else { 0 };
                    let (p_i, rho_i) = (p([0.0; 3]), rho([0.0; 3]));
                    for k in -4i32..=4 {
                        for l in -nz..=nz {
                            let off = (slide * k as f64 + 0.61 * slide * l as f64).rem_euclid(1.0);
                            let off = if k == 0 && l == 0 { 0.0 } else { off };
                            for i in -6i32..=6 {
                                // d = x_i − x_j with particle i at the origin.
                                let xj = [(i as f64 + off) * dp, k as f64 * dp, l as f64 * dp];
                                let d = [-xj[0], -xj[1], -xj[2]];
                                let r2: f64 = d.iter().map(|v| v * v).sum();
                                if r2 == 0.0 {
                                    continue;
                                }
                                let f = kern.grad_factor(r2.sqrt());
                                let (p_j, rho_j) = (p(xj), rho(xj));
                                let vol = m / rho_j;
                                let s = pressure(m, p_i, p_j, rho_i, rho_j, f);
                                let sd = pressure_difference(vol, p_i, p_j, 1.0 / rho_i, f);
                                for c in 0..3 {
                                    sym[c] += s * d[c];
                                    sum[c] += sd * d[c];
                                    sizes[c] += (sd * d[c]).abs();
                                }
                                terms += 1;
                                if dim == 2 {
                                    mom.add::<2>(vol, f, d);
                                } else {
                                    mom.add::<3>(vol, f, d);
                                }
                            }
                        }
                    }
                    let fixed = mom.correct(sum, dim).expect("well conditioned");
                    let sym_fixed = mom.correct(sym, dim).expect("well conditioned");
                    let exact_x = -grad[0] / rho_i;
                    let plain_x = sym[0] / exact_x;
                    assert!((plain_x - 1.0).abs() > 1e-3, "{dim}D plain {plain_x}");
                    let sym_err = (sym_fixed[0] / exact_x - 1.0).abs();
                    if k_eos.is_finite() {
                        // −(2Pᵢ/ρᵢ) Σ Vⱼ∇ᵢWᵢⱼ with Vⱼ ∝ 1/ρⱼ is 2Pᵢ/(K + Pᵢ) of
                        // the gradient after M⁻¹: 18% here.
                        let expect = 2.0 * p_i / (k_eos + p_i);
                        assert!(
                            (sym_err / expect - 1.0).abs() < 1e-3,
                            "{dim}D: the symmetric form off by {sym_err:e}, not {expect:e}"
                        );
                    }
                    // The sum's rounding: √n·ε·Σ|terms| (a random walk of n
                    // roundings), twice over for M⁻¹ (|M⁻¹| ≈ 1.01) and the solve.
                    for c in 0..dim {
                        let exact = -grad[c] / rho_i;
                        let tol = 2.0 * (terms as f64).sqrt() * f64::EPSILON * sizes[c];
                        assert!(
                            (fixed[c] - exact).abs() < tol,
                            "{dim}D K {k_eos} slide {slide}: {} against {exact} (tolerance {tol:e})",
                            fixed[c]
                        );
                        assert!(tol < 1e-6 * exact.abs(), "{dim}D: the test cannot tell");
                    }
                }
            }
        }
    }

    #[test]
    fn split_form_equals_the_direct_one() {
        let (m, pi, pj, ri, rj, f) = (2e-7, 3.1, -0.4, 1000.2, 999.7, -1.3e12);
        let direct = super::pressure(m, pi, pj, ri, rj, f);
        let split = super::pressure_split(m, pi / ri, pj / rj, 1.0 / ri, 1.0 / rj, f);
        assert!((direct - split).abs() <= 1e-12 * direct.abs());
    }
}
