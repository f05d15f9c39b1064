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
//!
//! The shift must not carry fluid along the channel: a particle advances by
//! u·dt plus its shift, so a shift with a mean streamwise part over a cross
//! section is a mass flux the velocity does not show. Where the packing
//! changes along x (the inlet lattice turning into disordered fluid) it
//! did: particles ran 1–2% slower than u in a 3D expansion's narrow part,
//! and a slow 2D channel's stations read +2.4% over the inflow. So the
//! mass-weighted mean streamwise shift over each slab across the channel
//! (about dp wide, see [`Slabs`]) is removed: the shift still rearranges
//! particles within a cross section (into the voids next to the walls)
//! but moves none through it. Removing the whole streamwise component
//! instead (shifting only across the flow) fixed the flow rates too but
//! let the slow channel's count drift 0.6%.

use super::real::Real;

/// p_b / (ρ0 c0²): Adami et al.'s p_b = ρ0c0².
pub const BACKGROUND: f64 = 1.0;

/// Relaxation toward the summation density per acoustic time h/c0: 200 of
/// them to relax. At dt ≈ 0.2 h/c0 that is 0.1% a step; 0.3% a step raised
/// the density next to an inlet to 0.52% of ρ0 (summation is noisy next to
/// the inlet's rigid lattice), 0.1% keeps it at 0.45%.
pub const RELAXATION: f64 = 0.005;

/// Coefficient s of one neighbour's (Vᵢ² + Vⱼ²)∇ᵢWᵢⱼ = s · rᵢⱼ.
#[inline]
pub fn pair<T: Real>(vol_i: T, vol_j: T, grad_f: T) -> T {
    (vol_i * vol_i + vol_j * vol_j) * grad_f
}

/// The shifting acceleration −(p_b/mᵢ) Σⱼ (Vᵢ² + Vⱼ²)∇ᵢWᵢⱼ from that sum.
#[inline]
pub fn acceleration(pb: f64, m_i: f64, sum: [f64; 3]) -> [f64; 3] {
    let k = -pb / m_i;
    [k * sum[0], k * sum[1], k * sum[2]]
}

/// Slabs across the channel, about dp wide and aligned with the neighbour
/// grid's cell columns (so the GPU finds a slab's particles in a run of
/// whole columns). Slab j is centred at origin + (j + ½)·width; a particle
/// belongs to the two slabs whose centres bracket it, with hat weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Slabs {
    pub origin: f64,
    pub width: f64,
    /// Slabs per cell column.
    pub per_cell: usize,
    pub n: usize,
}

impl Slabs {
    /// Slabs over `columns` cell columns of width `cell` from `origin`.
    pub fn new(origin: f64, cell: f64, columns: usize, dp: f64) -> Self {
        let per_cell = ((cell / dp).round() as usize).max(1);
        Slabs {
            origin,
            width: cell / per_cell as f64,
            per_cell,
            n: (columns * per_cell).max(2),
        }
    }

    /// The lower of the two slabs around x, and x's weight on the upper.
    #[inline]
    pub fn at(&self, x: f64) -> (usize, f64) {
        let u = (x - self.origin) / self.width - 0.5;
        // Truncation is the floor wherever the clamp keeps it (u ≥ 0), and
        // inlines where `floor` is a call (x86-64 without SSE4.1).
        let b = (u as i64 as f64).clamp(0.0, (self.n - 2) as f64);
        (b as usize, (u - b).clamp(0.0, 1.0))
    }

    /// Removes from each fluid particle's streamwise shift the mean of its
    /// slabs (mass- and hat-weighted, blended by its hat weights), so no
    /// slab keeps a mean and Σ m·shiftₓ over the fluid is exactly 0.
    /// The sums go over fixed chunks of particles in parallel, then chunk
    /// by chunk in order, so the result does not depend on the thread count.
    pub fn remove_mean(
        &self,
        fluid: impl Fn(usize) -> bool + Sync,
        x: impl Fn(usize) -> f64 + Sync,
        m: &[f64],
        shift: &mut [[f64; 3]],
    ) {
        use rayon::prelude::*;
        const CHUNK: usize = 8192;
        // Each fluid particle's slab and weight, once (a division each);
        // None for the rest.
        let at: Vec<Option<(usize, f64)>> = (0..m.len())
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|i| fluid(i).then(|| self.at(x(i))))
            .collect();
        let sh: &[[f64; 3]] = shift;
        // Each chunk's sums over the slabs it touches (from its first one).
        let parts: Vec<(usize, Vec<[f64; 2]>)> = at
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, at)| {
                let (mut lo, mut hi) = (usize::MAX, 0);
                for &(b, _) in at.iter().flatten() {
                    lo = lo.min(b);
                    hi = hi.max(b + 1);
                }
                if lo > hi {
                    return (0, Vec::new());
                }
                let mut sum = vec![[0.0f64; 2]; hi - lo + 1];
                for (k, a) in at.iter().enumerate() {
                    let Some((b, f)) = *a else { continue };
                    let i = c * CHUNK + k;
                    for (j, w) in [(b - lo, 1.0 - f), (b + 1 - lo, f)] {
                        sum[j][0] += w * m[i] * sh[i][0];
                        sum[j][1] += w * m[i];
                    }
                }
                (lo, sum)
            })
            .collect();
        let mut sum = vec![[0.0f64; 2]; self.n];
        for (lo, part) in parts {
            for (k, s) in part.iter().enumerate() {
                sum[lo + k][0] += s[0];
                sum[lo + k][1] += s[1];
            }
        }
        let mean: Vec<f64> = sum
            .iter()
            .map(|s| if s[1] > 0.0 { s[0] / s[1] } else { 0.0 })
            .collect();
        shift
            .par_iter_mut()
            .zip(at.par_iter())
            .with_min_len(CHUNK)
            .for_each(|(s, a)| {
                if let Some((b, f)) = *a {
                    s[0] -= (1.0 - f) * mean[b] + f * mean[b + 1];
                }
            });
    }
}

/// Σⱼ m₀Wᵢⱼ over a perfect lattice of spacing dp around a particle, itself
/// excluded (as the neighbour lists exclude it).
pub fn lattice_sum(kernel: &crate::physics::kernel::Kernel, dp: f64, dim: usize, m0: f64) -> f64 {
    spaced_lattice_sum(kernel, [dp; 3], dim, m0)
}

/// [`lattice_sum`] over a lattice with its own spacing along each axis.
pub fn spaced_lattice_sum(
    kernel: &crate::physics::kernel::Kernel,
    spacing: [f64; 3],
    dim: usize,
    m0: f64,
) -> f64 {
    let reach = |s: f64| (kernel.support() / s).ceil() as i64;
    let (rx, ry, rz) = (reach(spacing[0]), reach(spacing[1]), reach(spacing[2]));
    let zs = if dim == 3 { -rz..=rz } else { 0..=0 };
    let mut sum = 0.0;
    for ix in -rx..=rx {
        for iy in -ry..=ry {
            for iz in zs.clone() {
                if (ix, iy, iz) != (0, 0, 0) {
                    let d = [
                        ix as f64 * spacing[0],
                        iy as f64 * spacing[1],
                        iz as f64 * spacing[2],
                    ];
                    sum += m0 * kernel.w((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
                }
            }
        }
    }
    sum
}

/// How much the summation density reads per unit compression of a
/// lattice along one axis: (dS/S)/(dn/n) for spacing dp/(1 + ε). A kernel
/// many spacings wide reads the number density, less the particle's own
/// term the sum leaves out: (S + W(0))/S, 1.036 at h = 4dp in 2D; a
/// narrower one reads more (1.36 at h = √2·dp, smoothing 1.0 in 2D).
pub fn compression_gain(kernel: &crate::physics::kernel::Kernel, dp: f64, dim: usize) -> f64 {
    let e = 1e-4;
    let at = |s: f64| spaced_lattice_sum(kernel, [dp * s, dp, dp], dim, 1.0);
    (at(1.0 / (1.0 + e)) - at(1.0 / (1.0 - e))) / (2.0 * e * at(1.0))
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

    #[test]
    fn a_lattice_compressed_by_eps_over_the_gain_sums_to_one_plus_eps() {
        let dp = 1e-5;
        for (h, dim) in [(1.414 * dp, 2), (1.732 * dp, 3), (2.1 * dp, 2)] {
            let k = Kernel::new(h, dim);
            let g = compression_gain(&k, dp, dim);
            let flat = lattice_sum(&k, dp, dim, 1.0);
            // The property the developed start relies on, at a compression
            // 10× the one the gain is taken at: second order off.
            let eps = 1e-3;
            let sum = spaced_lattice_sum(&k, [dp / (1.0 + eps / g), dp, dp], dim, 1.0);
            assert!(
                (sum / flat - 1.0 - eps).abs() < 1e-5,
                "h = {h}, {dim}D: gain {g}, sum {}",
                sum / flat
            );
        }
        // A kernel many spacings wide reads the number density, less the
        // particle's own term, which the sum leaves out: (S + W(0))/S.
        let wide = Kernel::new(4.0 * dp, 2);
        let g = compression_gain(&wide, dp, 2);
        let s = lattice_sum(&wide, dp, 2, 1.0);
        let own = (s + wide.w(0.0)) / s;
        assert!((g / own - 1.0).abs() < 1e-3, "{g} against {own}");
        // A support of under three spacings reads more: with smoothing 1.0
        // in 2D (h = √2·dp) the start must compress by ε/1.36, not ε.
        let g = compression_gain(&Kernel::new(1.414 * dp, 2), dp, 2);
        assert!((g - 1.363).abs() < 1e-3, "{g}");
    }

    #[test]
    fn slabs_keep_the_shift_across_and_remove_its_mean_along() {
        let dp = 1e-5;
        let sl = Slabs::new(0.0, 2.9 * dp, 10, dp);
        assert_eq!(sl.per_cell, 3);
        assert!((sl.width - 2.9 * dp / 3.0).abs() < 1e-18);
        // A particle on a slab centre belongs to it alone.
        let (b, f) = sl.at(4.5 * sl.width);
        assert_eq!(b, 4);
        assert!(f.abs() < 1e-9);
        // Particles along x, with and without walls among them.
        let n = 200;
        let x: Vec<f64> = (0..n)
            .map(|i| (i / 4) as f64 * sl.width * 0.5 + 0.3 * dp)
            .collect();
        let m = vec![2.0; n];
        let fluid: Vec<bool> = (0..n).map(|i| i % 7 != 3).collect();
        // A uniform upstream shift goes entirely; the shift across stays.
        let mut sh = vec![[-1.0, 0.25, 0.0]; n];
        sl.remove_mean(|i| fluid[i], |i| x[i], &m, &mut sh);
        for i in (0..n).filter(|&i| fluid[i]) {
            assert!(sh[i][0].abs() < 1e-12, "particle {i}: {}", sh[i][0]);
            assert_eq!(sh[i][1], 0.25);
        }
        // Any shift: no net streamwise shift is left over the fluid.
        let mut sh: Vec<[f64; 3]> = (0..n)
            .map(|i| [-1.0 + (i as f64 * 0.37).sin(), 0.0, 0.0])
            .collect();
        sl.remove_mean(|i| fluid[i], |i| x[i], &m, &mut sh);
        let total: f64 = (0..n).filter(|&i| fluid[i]).map(|i| sh[i][0]).sum();
        assert!(total.abs() < 1e-12 * n as f64, "{total}");
        assert_eq!(
            sh[3][0],
            -1.0 + (3.0f64 * 0.37).sin(),
            "a wall is left alone"
        );
    }
}
