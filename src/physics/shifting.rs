//! Packing: the transport velocity (Adami, Hu & Adams 2013) and a slow
//! relaxation of the continuity density toward the kernel-summation one.
//!
//! Where a plug inflow meets a no-slip wall, the continuity density cannot
//! see the void that opens in the rows next to the wall, and nothing fills
//! it: an inlet/outlet channel drained 3.3% of its particles over ten times
//! its time to steady state. The two terms below fix it together, and
//! neither alone does (measured in the notes of issue 5):
//! - a background pressure p_b moves particles into holes. In the momentum
//!   equation it adds a spurious stress in shear (the developed profile went
//!   2.6–6.3% off Poiseuille), so it enters only the advection: particles move
//!   by ½·dt²·a_b on top of their velocity, and the velocity, the
//!   momentum and the continuity equation stay as they are;
//! - the filled packing must also register in the density, or the count
//!   still drifts (2.1%): every step each fluid particle's density moves a
//!   small fraction toward the kernel sum Σ mⱼWᵢⱼ, normalised by that sum
//!   over a perfect lattice (so a lattice is at ρ0 exactly, next to walls
//!   and buffers too, which are lattices).

/// p_b / (ρ0 c0²): Adami et al.'s p_b = ρ0c0².
pub const BACKGROUND: f64 = 1.0;

/// Relaxation toward the summation density per acoustic time h/c0: 200 of
/// them to relax. At dt ≈ 0.2 h/c0 that is 0.1% a step; 0.3% a step raised
/// the density next to an inlet to 0.52% of ρ0 (summation is noisy next to
/// the inlet's rigid lattice), 0.1% keeps it at 0.45%.
pub const RELAXATION: f64 = 0.005;

/// Coefficient s of one neighbour's (Vᵢ² + Vⱼ²)∇ᵢWᵢⱼ = s · rᵢⱼ.
#[inline]
pub fn pair(vol_i: f64, vol_j: f64, grad_f: f64) -> f64 {
    (vol_i * vol_i + vol_j * vol_j) * grad_f
}

/// The shifting acceleration −(p_b/mᵢ) Σⱼ (Vᵢ² + Vⱼ²)∇ᵢWᵢⱼ from that sum.
#[inline]
pub fn acceleration(pb: f64, m_i: f64, sum: [f64; 3]) -> [f64; 3] {
    let k = -pb / m_i;
    [k * sum[0], k * sum[1], k * sum[2]]
}

/// Σⱼ m₀Wᵢⱼ over a perfect lattice of spacing dp around a particle, itself
/// excluded (as the neighbour lists exclude it).
pub fn lattice_sum(kernel: &crate::physics::kernel::Kernel, dp: f64, dim: usize, m0: f64) -> f64 {
    let r = (kernel.support() / dp).ceil() as i64;
    let zs = if dim == 3 { -r..=r } else { 0..=0 };
    let mut sum = 0.0;
    for ix in -r..=r {
        for iy in -r..=r {
            for iz in zs.clone() {
                let n2 = ix * ix + iy * iy + iz * iz;
                if n2 > 0 {
                    sum += m0 * kernel.w((n2 as f64).sqrt() * dp);
                }
            }
        }
    }
    sum
}

/// The density deviation after one step's relaxation at rate `a` toward
/// ρ0 · Σ mⱼWᵢⱼ / (the lattice sum).
#[inline]
pub fn relax(drho: f64, mw_sum: f64, lattice: f64, rho0: f64, a: f64) -> f64 {
    drho + a * (rho0 * (mw_sum / lattice - 1.0) - drho)
}

/// The fraction relaxed in a step of dt.
#[inline]
pub fn rate(dt: f64, c0: f64, h: f64) -> f64 {
    RELAXATION * dt * c0 / h
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::kernel::Kernel;

    #[test]
    fn a_lattice_sum_is_its_density_and_a_void_pulls() {
        let dp = 1e-5;
        let k = Kernel::new(1.414 * dp, 2);
        let m0 = 1000.0 * dp * dp;
        let lat = lattice_sum(&k, dp, 2, m0);
        // On the lattice the density stays put; a neighbourhood short of
        // particles (95% of the sum) relaxes toward 5% below ρ0.
        assert!((relax(0.3, lat, lat, 1000.0, 0.1) - 0.27).abs() < 1e-12);
        assert!(relax(0.0, lat, lat, 1000.0, 0.1).abs() < 1e-9);
        let d = relax(0.0, 0.95 * lat, lat, 1000.0, 0.1);
        assert!((d + 5.0).abs() < 1e-9, "{d}");
        // The shift points away from the crowded side: a neighbour at +x
        // (rᵢⱼ = −dp x̂, F < 0) pushes toward −x.
        let v = dp * dp;
        let s = pair(v, v, k.grad_factor(dp)) * -dp;
        let a = acceleration(1.0, m0, [s, 0.0, 0.0]);
        assert!(a[0] < 0.0);
    }
}
