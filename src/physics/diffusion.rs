//! Density diffusion (δ-SPH, Antuono et al. 2010): a term in the continuity
//! equation that damps density noise.
//!
//! Molteni–Colagrossi's form, δ h c0 · 2(ρᵢ − ρⱼ)(rᵢⱼ·∇ᵢWᵢⱼ)/rᵢⱼ² · Vⱼ, is
//! a Laplacian of ρ. In these flows the density carries the viscous pressure
//! drop, a linear field; its Laplacian is zero only where the kernel is full.
//! Next to an inlet or outlet plane (and a wall) it is truncated, and the
//! term becomes a source or sink of density there: measured on a 2D
//! developing channel it drained the inlet until the fluid piled up, the
//! flow at the stations fell 10% in 4 s. Antuono's correction subtracts the
//! part of ρᵢ − ρⱼ that the renormalised gradients explain,
//! ψᵢⱼ = (ρᵢ − ρⱼ) − ½(∇ρᵢ + ∇ρⱼ)·rᵢⱼ,
//! which vanishes for linear and quadratic fields (the trapezoidal rule),
//! whatever the neighbourhood, and still damps particle-scale noise. The
//! pair term is antisymmetric, so fluid–fluid pairs conserve Σ Vρ.

use super::real::Real;

/// Accumulates the renormalised density gradient of one particle,
/// ∇ρᵢ = Mᵢ⁻¹ Σⱼ (ρⱼ − ρᵢ) ∇ᵢWᵢⱼ Vⱼ with Mᵢ = Σⱼ ∇ᵢWᵢⱼ ⊗ (rⱼ − rᵢ) Vⱼ,
/// exact for a linear field in any neighbourhood that spans the dimension.
/// Generic over the number (`Real`): the CPU's clusters sum four particles'
/// gradients in packed lanes by the same operations.
#[derive(Debug, Clone, Copy)]
pub struct GradientSum<T = f64> {
    m: [[T; 3]; 3],
    g: [T; 3],
}

impl<T: Real> Default for GradientSum<T> {
    fn default() -> Self {
        let z = T::splat(0.0);
        GradientSum {
            m: [[z; 3]; 3],
            g: [z; 3],
        }
    }
}

impl<T: Real> GradientSum<T> {
    /// A neighbour j: `grad` = ∇ᵢWᵢⱼ, `rij` = rᵢ − rⱼ, `drho_j_minus_i` =
    /// ρⱼ − ρᵢ, `volume_j` = Vⱼ; the first D components only (in 2D the
    /// third's would be zeros, which `finish(2)` does not read).
    #[inline(always)]
    pub fn add<const D: usize>(
        &mut self,
        grad: [T; 3],
        rij: [T; 3],
        drho_j_minus_i: T,
        volume_j: T,
    ) {
        self.add_g::<D>(grad, drho_j_minus_i, volume_j);
        for a in 0..D {
            self.add_m_row::<D>(a, grad[a], rij, volume_j);
        }
    }

    /// `add`'s terms of the gradient sums alone (the packed loop over a
    /// cluster sums them with the matrix's first row in one pass and, in
    /// 3D, its other rows in another: six accumulators live instead of
    /// twelve; every sum is its own, so the split leaves each one's order
    /// alone).
    #[inline(always)]
    pub fn add_g<const D: usize>(&mut self, grad: [T; 3], drho_j_minus_i: T, volume_j: T) {
        for a in 0..D {
            self.g[a] = self.g[a] + grad[a] * volume_j * drho_j_minus_i;
        }
    }

    /// `add`'s terms of the matrix's row a alone (`grad_a` = ∂ᵢWᵢⱼ/∂x_a).
    #[inline(always)]
    pub fn add_m_row<const D: usize>(&mut self, a: usize, grad_a: T, rij: [T; 3], volume_j: T) {
        let ga = grad_a * volume_j;
        for b in 0..D {
            self.m[a][b] = self.m[a][b] - ga * rij[b];
        }
    }
}

impl GradientSum<super::real::F64x4> {
    /// Lane l's sums.
    pub fn lane(&self, l: usize) -> GradientSum {
        GradientSum {
            m: self.m.map(|row| row.map(|x| x.0[l])),
            g: self.g.map(|x| x.0[l]),
        }
    }
}

impl GradientSum {
    /// The gradient; zero where the neighbours do not span `dim` directions
    /// (then ψ falls back to Molteni–Colagrossi's ρᵢ − ρⱼ for this particle).
    pub fn finish(&self, dim: usize) -> [f64; 3] {
        if dim == 2 {
            let m = nalgebra::Matrix2::new(self.m[0][0], self.m[0][1], self.m[1][0], self.m[1][1]);
            return match m.try_inverse() {
                Some(inv) if m.determinant().abs() > 1e-12 * m.norm_squared() => {
                    let x = inv * nalgebra::Vector2::new(self.g[0], self.g[1]);
                    [x[0], x[1], 0.0]
                }
                _ => [0.0; 3],
            };
        }
        let m = nalgebra::Matrix3::from_fn(|a, b| self.m[a][b]);
        match m.try_inverse() {
            Some(inv) if m.determinant().abs() > 1e-12 * m.norm_squared().powf(1.5) => {
                let x = inv * nalgebra::Vector3::from(self.g);
                [x[0], x[1], x[2]]
            }
            _ => [0.0; 3],
        }
    }
}

/// ψᵢⱼ = (ρᵢ − ρⱼ) − ½(∇ρᵢ + ∇ρⱼ)·rᵢⱼ: the density difference the
/// gradients do not explain.
#[inline]
pub fn psi<T: Real>(drho_i_minus_j: T, grad_i: [T; 3], grad_j: [T; 3], rij: [T; 3]) -> T {
    let mut s = T::splat(0.0);
    for c in 0..3 {
        s = s + (grad_i[c] + grad_j[c]) * rij[c];
    }
    drho_i_minus_j - T::splat(0.5) * s
}

/// One neighbour's contribution to dρᵢ/dt:
/// δ h c0 · 2ψᵢⱼ (rᵢⱼ·∇ᵢWᵢⱼ)/(rᵢⱼ² plus η²) · Vⱼ, with rᵢⱼ·∇ᵢWᵢⱼ < 0, so a
/// denser neighbour raises ρᵢ. `dhc` is δ·h·c0.
#[inline]
pub fn rate<T: Real>(dhc: T, psi: T, rij_dot_grad: T, r2_eta2: T, volume_j: T) -> T {
    dhc * T::splat(2.0) * psi * rij_dot_grad / r2_eta2 * volume_j
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::kernel::Kernel;

    /// Sum the diffusion at the lattice particle (0, 0) for a density field
    /// given on a lattice cut off at x ≥ `cut` (a truncated neighbourhood).
    fn diffusion_at_origin(rho: impl Fn(f64, f64) -> f64, cut: i32) -> f64 {
        let dp = 1e-5;
        let h = 2f64.sqrt() * dp;
        let k = Kernel::new(h, 2);
        let eta2 = 0.01 * h * h;
        let sites: Vec<(f64, f64)> = (-6i32..=6)
            .flat_map(|i| (-6i32..=6).map(move |j| (i, j)))
            .filter(|&(i, _)| i >= cut)
            .map(|(i, j)| (i as f64 * dp, j as f64 * dp))
            .collect();
        let grad_at = |x: f64, y: f64| {
            let mut g = GradientSum::default();
            for &(xj, yj) in &sites {
                let rij = [x - xj, y - yj, 0.0];
                let r = (rij[0] * rij[0] + rij[1] * rij[1]).sqrt();
                if r > 0.0 && r < 2.0 * h {
                    let f = k.grad_factor(r);
                    g.add::<2>(
                        [f * rij[0], f * rij[1], 0.0],
                        rij,
                        rho(xj, yj) - rho(x, y),
                        dp * dp,
                    );
                }
            }
            g.finish(2)
        };
        let gi = grad_at(0.0, 0.0);
        let mut sum = 0.0;
        for &(xj, yj) in &sites {
            let rij = [-xj, -yj, 0.0];
            let r2 = xj * xj + yj * yj;
            if r2 > 0.0 && r2 < 4.0 * h * h {
                let f = k.grad_factor(r2.sqrt());
                let p = psi(rho(0.0, 0.0) - rho(xj, yj), gi, grad_at(xj, yj), rij);
                sum += rate(1.0, p, f * r2, r2 + eta2, dp * dp);
            }
        }
        sum
    }

    /// A linear field (the viscous pressure drop) makes no diffusion, also
    /// where the neighbourhood is cut off (an inlet plane), where the
    /// uncorrected term is a source; a quadratic one makes none in the bulk.
    #[test]
    fn linear_fields_do_not_diffuse_even_when_truncated() {
        let lin = |x: f64, y: f64| 3.0 * x / 1e-5 - 2.0 * y / 1e-5;
        let quad = |x: f64, y: f64| (x * x + 0.5 * x * y) / 1e-10;
        // The uncorrected term for the linear field on the cut lattice: not zero.
        let dp = 1e-5;
        let h = 2f64.sqrt() * dp;
        let k = Kernel::new(h, 2);
        let mut molteni = 0.0;
        for i in 0..=3 {
            for j in -3i32..=3 {
                let r2 = ((i * i + j * j) as f64) * dp * dp;
                if r2 > 0.0 && r2 < 4.0 * h * h {
                    let x = (i as f64 * dp, j as f64 * dp);
                    let f = k.grad_factor(r2.sqrt());
                    molteni += rate(1.0, lin(0.0, 0.0) - lin(x.0, x.1), f * r2, r2, dp * dp);
                }
            }
        }
        assert!(molteni.abs() > 1e8, "{molteni}");
        // The gradient is exact for a linear field in any neighbourhood, for a
        // quadratic one where the neighbourhood is symmetric.
        for (f, cut) in [
            (&lin as &dyn Fn(f64, f64) -> f64, -6),
            (&lin, 0),
            (&quad, -6),
        ] {
            let d = diffusion_at_origin(f, cut);
            // Zero to rounding, against the uncorrected term's size.
            assert!(
                d.abs() < 1e-12 * molteni.abs(),
                "cut {cut}: {d} vs {molteni}"
            );
        }
    }

    /// A particle denser than its neighbours loses density.
    #[test]
    fn diffusion_lowers_a_bump() {
        let bump = |x: f64, y: f64| if x == 0.0 && y == 0.0 { 1.0 } else { 0.0 };
        let d = diffusion_at_origin(bump, -6);
        assert!(d < 0.0, "diffusion must lower a bump, rate {d}");
    }

    #[test]
    fn gradient_is_exact_for_a_linear_field_in_3d() {
        let h = 1.3;
        let k = Kernel::new(h, 3);
        let mut g = GradientSum::default();
        for i in -3i32..=3 {
            for j in -3i32..=3 {
                for l in 0i32..=3 {
                    let rj = [i as f64, j as f64, l as f64];
                    let rij = [-rj[0], -rj[1], -rj[2]];
                    let r = (rj[0] * rj[0] + rj[1] * rj[1] + rj[2] * rj[2]).sqrt();
                    if r > 0.0 && r < 2.0 * h {
                        let f = k.grad_factor(r);
                        let rho = 2.0 * rj[0] - rj[1] + 0.5 * rj[2];
                        g.add::<3>([f * rij[0], f * rij[1], f * rij[2]], rij, rho, 1.0);
                    }
                }
            }
        }
        let gr = g.finish(3);
        for (a, b) in gr.iter().zip([2.0, -1.0, 0.5]) {
            assert!((a - b).abs() < 1e-12, "{gr:?}");
        }
    }
}
