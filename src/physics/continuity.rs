//! Continuity (eq. 4); its density diffusion term is in `diffusion`.

use super::momentum::GradientMoments;
use super::real::{F64x4, Real};

/// One neighbour's contribution to dρᵢ/dt / ρᵢ: (mⱼ/ρⱼ) vᵢⱼ·∇ᵢWᵢⱼ.
#[inline]
pub fn rate<T: Real>(volume_j: T, vij_dot_grad: T) -> T {
    volume_j * vij_dot_grad
}

/// Continuity made exact for a linear velocity in any packing
/// (`continuity corrected`): −∇·v from the velocity moment
/// T = Σ Vⱼ F vᵢⱼ rᵢⱼᵀ and the pressure correction's second moment M.
///
/// For v = A x the plain sum Σ `rate` is −tr(A M), not −tr(A) = −∇·v: where
/// the rows are pressed along one direction (a jet decelerating into a
/// wide section strains the packing so) the plain form reads a divergence
/// where there is none, a volume source that grows with the distance the
/// fluid has moved, and the flow rate drifts from station to station.
/// T = −A M, so tr(T M⁻¹) = −tr(A) whatever M is.
///
/// Generic over the lane type, as `GradientMoments` is.
#[derive(Debug, Clone, Copy, Default)]
pub struct VelocityMoments<T = f64> {
    /// T[a][b] = Σ Vⱼ F (vᵢⱼ)ₐ (rᵢⱼ)_b.
    t: [[T; 3]; 3],
}

impl<T: Real> VelocityMoments<T> {
    /// One neighbour: its volume, kernel gradient factor F (0 in a lane
    /// that is no pair, which then adds zeros), vᵢⱼ and rᵢⱼ.
    #[inline(always)]
    pub fn add<const D: usize>(&mut self, volume_j: T, grad_f: T, vij: [T; 3], d: [T; 3]) {
        let w = volume_j * grad_f;
        for a in 0..D {
            let wa = w * vij[a];
            for b in 0..D {
                self.t[a][b] = self.t[a][b] + wa * d[b];
            }
        }
    }
}

impl VelocityMoments<F64x4> {
    /// Lane l's moment.
    pub fn lane(&self, l: usize) -> VelocityMoments {
        VelocityMoments {
            t: self.t.map(|row| row.map(|v| v.0[l])),
        }
    }
}

impl VelocityMoments {
    /// The corrected sum tr(T M⁻¹) (in place of Σ `rate`), or None where
    /// M is ill-conditioned (neighbours on too few sides).
    pub fn rate(&self, m: &GradientMoments, dim: usize) -> Option<f64> {
        // M symmetric: tr(T M⁻¹) = Σₐ (M⁻¹ Tₐ)ₐ with Tₐ the row a of T.
        let x = m.correct_rows(self.t, dim)?;
        Some((0..dim).map(|a| x[a][a]).sum())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::kernel::Kernel;

    /// A linear velocity field (with a uniform part, which no term may
    /// see) on a lattice whose rows are pressed along x by 12% and slide
    /// past each other: the plain sum reads −tr(A M), off by the second
    /// moment; the corrected one is −∇·v to rounding, in 2D and 3D, for a
    /// divergent field and for a divergence-free one (a strain and a
    /// shear, the decelerating jet's field).
    #[test]
    fn corrected_continuity_is_exact_for_a_linear_velocity() {
        for dim in [2usize, 3] {
            let dp = 1e-5;
            let h = (dim as f64).sqrt() * dp;
            let kern = Kernel::new(h, dim);
            let fields: [[[f64; 3]; 3]; 2] = [
                [[0.3, 0.1, -0.2], [0.05, -0.7, 0.4], [0.2, 0.3, 0.9]],
                // ∂u/∂x = −∂v/∂y (−∂w/∂z = 0): divergence-free.
                [[-0.5, 0.2, 0.1], [0.3, 0.5, 0.0], [0.1, -0.2, 0.0]],
            ];
            for a in fields {
                let div: f64 = (0..dim).map(|c| a[c][c]).sum();
                let v = |x: [f64; 3]| {
                    let mut out = [1e-3, -2e-3, 5e-4];
                    for r in 0..dim {
                        for c in 0..dim {
                            out[r] += a[r][c] * x[c] * 1e2;
                        }
                    }
                    out
                };
                for (press, slide) in [(1.0, 0.0), (0.88, 0.37)] {
                    // Each particle's volume is the pressed lattice's.
                    let vol = press * dp.powi(dim as i32);
                    let (mut plain, mut sizes, mut terms) = (0.0f64, 0.0f64, 0usize);
                    let mut m = GradientMoments::default();
                    let mut t = VelocityMoments::default();
                    let nz = if dim == 3 { 4 } else { 0 };
                    let vi = v([0.0; 3]);
                    for k in -4i32..=4 {
                        for l in -nz..=nz {
                            let off = (slide * k as f64 + 0.61 * slide * l as f64).rem_euclid(1.0);
                            let off = if k == 0 && l == 0 { 0.0 } else { off };
                            for i in -7i32..=7 {
                                let xj =
                                    [(i as f64 + off) * press * dp, k as f64 * dp, l as f64 * dp];
                                let d = [-xj[0], -xj[1], -xj[2]];
                                let r2: f64 = d.iter().map(|x| x * x).sum();
                                if r2 == 0.0 {
                                    continue;
                                }
                                let f = kern.grad_factor(r2.sqrt());
                                let vj = v(xj);
                                let vij = [vi[0] - vj[0], vi[1] - vj[1], vi[2] - vj[2]];
                                let vd: f64 = (0..dim).map(|c| vij[c] * d[c]).sum();
                                plain += rate(vol, vd * f);
                                sizes += rate(vol, vd * f).abs();
                                terms += 1;
                                if dim == 2 {
                                    m.add::<2>(vol, f, d);
                                    t.add::<2>(vol, f, vij, d);
                                } else {
                                    m.add::<3>(vol, f, d);
                                    t.add::<3>(vol, f, vij, d);
                                }
                            }
                        }
                    }
                    let fixed = t.rate(&m, dim).expect("well conditioned");
                    let exact = -div * 1e2;
                    // √n·ε·Σ|terms|, for the sums and again for M⁻¹; the
                    // scale of A (its largest entry) where ∇·v = 0.
                    let scale = 1e2;
                    let tol = 4.0 * (terms as f64).sqrt() * f64::EPSILON * sizes.max(scale);
                    assert!(
                        (fixed - exact).abs() < tol,
                        "{dim}D press {press} slide {slide}: {fixed} against {exact} (tolerance {tol:e})"
                    );
                    assert!(tol < 1e-9 * scale, "{dim}D: the test cannot tell");
                    if press < 1.0 {
                        // The pressed lattice's plain sum is off by 2.8e-4
                        // (3D, divergent) to 5e-3 (2D, divergent) of A's
                        // scale, 1.7e-3 for the divergence-free field.
                        assert!(
                            (plain - exact).abs() > 1e-4 * scale,
                            "{dim}D: plain {plain} against {exact}"
                        );
                    }
                }
            }
        }
    }
}
