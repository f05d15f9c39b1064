//! Wall models.
//!
//! - DBC (dynamic boundary conditions, the paper's): wall particles evolve
//!   their density with the continuity equation like fluid, take their
//!   pressure from the EOS, and never move. Nothing beyond continuity is
//!   needed, so there is no function for it here.
//! - No-slip (generalised wall BC after Adami, Hu & Adams 2012): each wall
//!   particle w takes a pressure and a velocity extrapolated from the fluid.
//!   Adami's Shepard averages around the wall particle itself,
//!   `p_w = (Σ_f p_f W_wf + g·Σ_f ρ_f r_wf W_wf) / Σ_f W_wf`,
//!   `ṽ_w = Σ_f v_f W_wf / Σ_f W_wf`, `v̂_w = 2 v_wall − ṽ_w`,
//!   put the no-slip plane ~0.14 dp outside the wall at 20 particles across
//!   (u_max +2.8%; measured, see docs/physics.md): the deeper wall layers see
//!   only slow near-wall fluid and mirror too little of it. So the fit is
//!   taken at the wall particle's mirror image across the wall surface
//!   (the ghost-node idea of Marrone et al. 2011 / mDBC) and is first-order:
//!   a least-squares linear fit of p and v over the fluid around the mirror
//!   point (`MirrorFit`). Then v̂_w = −v(mirror), exact for a linear profile,
//!   so the velocity vanishes at the geometric wall; p_w is the fit
//!   extrapolated to the wall particle, which keeps Adami's hydrostatic term
//!   (∂p/∂n = ρg·n comes out of the fit). Where the fit is ill-conditioned
//!   (too few fluid neighbours) it falls back to the Shepard average.
//!   The prescribed wall velocity (0) is used in the continuity equation.

use super::cholesky;
use super::real::{F64x4, Real};

/// Weighted least-squares sums for a linear fit f(r) ≈ a + b·(r_m − r) of
/// pressure and velocity around a point r_m (the slope taken along
/// r_m − r, the separation the neighbours are gathered with: no negation
/// per neighbour).
///
/// Both sums are kept as rows of four, each row's four sums updated by the
/// same multiplier (`w φ_a`), so a neighbour's update is a few packed
/// operations; every entry is still its own sum in neighbour order.
#[derive(Debug, Clone, Copy, Default)]
pub struct MirrorFit {
    /// Σ w φ φᵀ, φ = (1, d): row a holds Σ w φ_a φ_b for every b
    /// (the solve reads the upper triangle).
    m: [[f64; 4]; 4],
    /// Σ w φ_a f_k: row a, column k for f = (p, u, v, w).
    rhs: [[f64; 4]; 4],
}

impl MirrorFit {
    /// Add a fluid particle at separation d = r_m − r_f with weight w = W·V.
    #[inline(always)]
    pub fn add(&mut self, w: f64, d: [f64; 3], p: f64, v: [f64; 3]) {
        self.add_fields(w, d, F64x4([p, v[0], v[1], v[2]]));
    }

    /// `add` with the neighbour's fields packed as f = (p, u, v, w).
    #[inline(always)]
    pub fn add_fields(&mut self, w: f64, d: [f64; 3], f: F64x4) {
        let phi = F64x4([1.0, d[0], d[1], d[2]]);
        for a in 0..4 {
            let wa = F64x4::splat(w * phi.0[a]);
            self.m[a] = (F64x4(self.m[a]) + wa * phi).0;
            self.rhs[a] = (F64x4(self.rhs[a]) + wa * f).0;
        }
    }

    /// The kernel-weighted mean velocity around r_m (zero order: a convex
    /// combination of the fluid's velocities, so it cannot overshoot them).
    pub fn mean_velocity(&self) -> [f64; 3] {
        let w0 = self.m[0][0];
        if w0 <= 0.0 {
            return [0.0; 3];
        }
        [
            self.rhs[0][1] / w0,
            self.rhs[0][2] / w0,
            self.rhs[0][3] / w0,
        ]
    }

    /// (p at `offset` = r − r_m, −v at r_m): the wall particle's pressure
    /// and the ghost velocity for a wall at rest. `dim` is 2 or 3.
    pub fn finish(&self, dim: usize, offset: [f64; 3]) -> (f64, [f64; 3]) {
        let w0 = self.m[0][0];
        if w0 <= 0.0 {
            return (0.0, [0.0; 3]);
        }
        // The fit has 1 + dim unknowns (no z in 2D).
        let n = dim + 1;
        let out = match cholesky::factor(&self.m, n, 1e-6) {
            Some(l) => {
                // The four fields' solves at once, field k in lane k (row a
                // of `rhs` is already (p, u, v, w)).
                let x = cholesky::solve(&l, &self.rhs.map(F64x4), n);
                // Pressure: extrapolated to the wall particle, along
                // r_m − r = −offset (a negation is exact); velocity: at the
                // mirror point.
                let p = x[0].0[0] + (1..n).map(|c| x[c].0[0] * -offset[c - 1]).sum::<f64>();
                [p, x[0].0[1], x[0].0[2], x[0].0[3]]
            }
            None => self.rhs[0].map(|r| r / w0),
        };
        (out[0], [-out[1], -out[2], -out[3]])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirror_fit_is_exact_for_linear_fields() {
        // Fluid on a lattice above y = 0, u = 3y, p = 10 − 2y; mirror point at
        // y = 1.5 of a wall particle at y = −1.5.
        let mut fit = MirrorFit::default();
        for i in -3..=3 {
            for j in 0..4 {
                let r = [i as f64, j as f64 + 0.5, 0.0];
                let d = [-r[0], 1.5 - r[1], 0.0];
                let w = 1.0 / (1.0 + d[0] * d[0] + d[1] * d[1]);
                fit.add(w, d, 10.0 - 2.0 * r[1], [3.0 * r[1], 0.0, 0.0]);
            }
        }
        let (p, v) = fit.finish(2, [0.0, -3.0, 0.0]);
        assert!((p - 13.0).abs() < 1e-9, "{p}");
        assert!((v[0] + 4.5).abs() < 1e-9, "{v:?}");
        // One neighbour: no slope can be fitted, the Shepard value is used.
        let mut one = MirrorFit::default();
        one.add(2.0, [0.1, 0.2, 0.0], 5.0, [1.0, 0.0, 0.0]);
        assert_eq!(one.finish(2, [0.0, -1.0, 0.0]), (5.0, [-1.0, 0.0, 0.0]));
    }

    #[test]
    fn mirror_fit_is_exact_for_linear_fields_in_3d_and_falls_back_on_a_line() {
        // p = 1 + 2x − y + 3z, u = (y, 2z, −x) over a lattice above z = 0.
        let p = |r: [f64; 3]| 1.0 + 2.0 * r[0] - r[1] + 3.0 * r[2];
        let v = |r: [f64; 3]| [r[1], 2.0 * r[2], -r[0]];
        let m = [0.3, -0.2, 1.5];
        let mut fit = MirrorFit::default();
        for i in -2..=2 {
            for j in -2..=2 {
                for k in 0..3 {
                    let r = [i as f64, j as f64, k as f64 + 0.5];
                    let d = [m[0] - r[0], m[1] - r[1], m[2] - r[2]];
                    let w = 1.0 / (1.0 + d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                    fit.add(w, d, p(r), v(r));
                }
            }
        }
        let off = [0.0, 0.0, -3.0];
        let (pw, vg) = fit.finish(3, off);
        let at = [m[0] + off[0], m[1] + off[1], m[2] + off[2]];
        assert!((pw - p(at)).abs() < 1e-12, "{pw} against {}", p(at));
        for c in 0..3 {
            assert!(
                (vg[c] + v(m)[c]).abs() < 1e-12,
                "{vg:?} against −{:?}",
                v(m)
            );
        }
        // Neighbours on a line along x carry no slope across it: Shepard.
        let mut line = MirrorFit::default();
        for i in -3..=3 {
            line.add(1.0, [i as f64, 0.0, 0.0], 2.0, [1.0, 0.0, 0.0]);
        }
        assert_eq!(line.finish(3, off), (2.0, [-1.0, 0.0, 0.0]));
    }
}
