//! Wendland C2 kernel (the paper's "quintic Wendland", eq. 7), support 2h.

use super::real::Real;
use std::f64::consts::PI;

/// The neighbour grid's cells are 2h + SKIN·h: the skin lets particles move
/// SKIN·h/2 before the lists must be rebuilt.
pub const SKIN: f64 = 0.1;

/// The neighbour grid's cell size for smoothing length h.
pub fn cell_size(h: f64) -> f64 {
    2.0 * h + SKIN * h
}

/// The kernel for one smoothing length and dimension, with its constants
/// precomputed (it is evaluated for every pair, every step).
#[derive(Debug, Clone, Copy)]
pub struct Kernel {
    pub h: f64,
    /// α_D: 7/(4πh²) in 2D, 21/(16πh³) in 3D.
    pub alpha: f64,
    inv_h: f64,
    /// -5 α_D / h²: the gradient is `grad_factor(q) · r_ij`.
    grad_c: f64,
}

impl Kernel {
    pub fn new(h: f64, dim: usize) -> Self {
        let alpha = if dim == 2 {
            7.0 / (4.0 * PI * h * h)
        } else {
            21.0 / (16.0 * PI * h * h * h)
        };
        Kernel {
            h,
            alpha,
            inv_h: 1.0 / h,
            grad_c: -5.0 * alpha / (h * h),
        }
    }

    /// Support radius 2h.
    pub fn support(&self) -> f64 {
        2.0 * self.h
    }

    /// W(r) = α (1 − q/2)⁴ (2q + 1), q = r/h ≤ 2.
    #[inline]
    pub fn w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        self.w_inside(r)
    }

    /// r lies inside the support (the test `w` and `grad_factor` make).
    #[inline(always)]
    pub fn inside(&self, r: f64) -> bool {
        r * self.inv_h < 2.0
    }

    /// `w` for r inside the support, without the test: the packed pair
    /// loops evaluate it for lanes whose pairs may lie outside, and mask
    /// those lanes' terms out (a branch per lane would mispredict).
    #[inline(always)]
    pub fn w_inside<T: Real>(&self, r: T) -> T {
        let q = r * T::splat(self.inv_h);
        let t = T::splat(1.0) - T::splat(0.5) * q;
        let t2 = t * t;
        T::splat(self.alpha) * t2 * t2 * (T::splat(2.0) * q + T::splat(1.0))
    }

    /// F such that ∇ᵢWᵢⱼ = F · rᵢⱼ (rᵢⱼ = rᵢ − rⱼ):
    /// dW/dr = −5α q (1 − q/2)³ / h, so F = −5α (1 − q/2)³ / h².
    #[inline]
    pub fn grad_factor(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        self.grad_factor_inside(r)
    }

    /// `grad_factor` for r inside the support, without the test (as
    /// `w_inside`).
    #[inline(always)]
    pub fn grad_factor_inside<T: Real>(&self, r: T) -> T {
        let q = r * T::splat(self.inv_h);
        let t = T::splat(1.0) - T::splat(0.5) * q;
        T::splat(self.grad_c) * t * t * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫W dV over the support by the midpoint rule in polar/spherical shells.
    fn integral(k: &Kernel, dim: usize) -> f64 {
        let n = 200_000;
        let dr = k.support() / n as f64;
        (0..n)
            .map(|i| {
                let r = (i as f64 + 0.5) * dr;
                let shell = if dim == 2 {
                    2.0 * PI * r
                } else {
                    4.0 * PI * r * r
                };
                k.w(r) * shell * dr
            })
            .sum()
    }

    #[test]
    fn normalised_in_2d_and_3d() {
        for h in [1e-5, 2.83e-5, 1.0] {
            for dim in [2, 3] {
                let k = Kernel::new(h, dim);
                let i = integral(&k, dim);
                assert!((i - 1.0).abs() < 1e-6, "dim {dim} h {h}: ∫W = {i}");
            }
        }
    }

    #[test]
    fn support_is_2h() {
        let k = Kernel::new(3e-5, 3);
        assert!(k.w(2.0 * k.h * (1.0 - 1e-9)) > 0.0);
        assert_eq!(k.w(2.0 * k.h), 0.0);
        assert_eq!(k.w(2.5 * k.h), 0.0);
        assert_eq!(k.grad_factor(2.0 * k.h), 0.0);
        assert!(k.grad_factor(1.999 * k.h) < 0.0);
    }

    #[test]
    fn gradient_matches_finite_difference_and_is_antisymmetric() {
        let k = Kernel::new(2e-5, 2);
        for q in [0.1, 0.5, 1.0, 1.5, 1.9] {
            let r = q * k.h;
            let e = 1e-6 * k.h;
            let fd = (k.w(r + e) - k.w(r - e)) / (2.0 * e);
            // ∇W·r̂ = F r.
            let analytic = k.grad_factor(r) * r;
            assert!(
                (fd - analytic).abs() < 1e-6 * analytic.abs(),
                "q {q}: {fd} vs {analytic}"
            );
        }
        // ∇ᵢWᵢⱼ = F(|rᵢⱼ|) rᵢⱼ = −∇ⱼWⱼᵢ since rⱼᵢ = −rᵢⱼ and F depends on |r| only.
        let rij: [f64; 2] = [1.3e-5, -0.7e-5];
        let r = (rij[0] * rij[0] + rij[1] * rij[1]).sqrt();
        let gi = [k.grad_factor(r) * rij[0], k.grad_factor(r) * rij[1]];
        let gj = [k.grad_factor(r) * -rij[0], k.grad_factor(r) * -rij[1]];
        assert_eq!(gi[0], -gj[0]);
        assert_eq!(gi[1], -gj[1]);
    }
}
