//! `initial developed`: the channel's lubrication estimate, as built. Each
//! segment carries the fully developed profile of its section (plane
//! Poiseuille in 2D, eq. 15a in 3D) at the estimate's flow rate, and the
//! pressure falls linearly along it, continuous at the steps: from the
//! outlet's imposed pressure upstream (inlet/outlet), or with zero mean over
//! the module (periodic: the body force less each segment's resistance, so
//! a uniform duct is at p = 0 throughout). Pressures become densities
//! through the inverse EOS. The flows near the steps are left to the run:
//! they are local and die out in a few viscous times.
//!
//! With an inlet and an outlet the start does less than the pressure
//! diffusion time τ ≈ 12μL²/(ρc²H²) suggests: such a run relaxes the
//! densities toward the kernel summation over the packing
//! (`physics::shifting`), which on the built lattice is ρ0, so the start's
//! pressure relaxes away within ~1000 steps and the flow has to rebuild it.
//! Measured on examples/expansion2d.chan at 10 across (spacing 4.9e-5 m),
//! the largest station deviation from the t = 2 s flow rates: from rest 100%
//! to t = 0.1 s, 72% at 0.2 s, 3% at 0.8 s; developed 13% at 0.01–0.05 s,
//! 56% at 0.3 s, 1% at 0.8 s. Compressing the packing along x to carry the
//! pressure (dx·ρ0/ρ, velocities × ρ0/ρ) was tried and did no better (9%,
//! then 57% at 0.2 s, 2% at 0.8 s). A periodic run does not relax its
//! densities and keeps the start.
//!
//! The flow rate with an inlet is the inflow's, and the profiles are scaled
//! so that each segment's lattice sum Σ u dp^(dim−1) is exactly that flow
//! rate: the mass the inlet buffer brings in leaves every station from the
//! first step (the analytic profile sampled at n lattice rows carries
//! 1 + 1/(2n²) of it, 1.7e-3 at 17 across). A periodic channel's flow rate
//! is the estimate's for its body force, and its profiles are the analytic
//! ones (the force, not the flux, is imposed).

use crate::analytic;
use crate::case::{Case, XBoundary};
use crate::geometry::{Domain, Kind, ParticleSet};
use crate::physics::eos::Eos;
use rayon::prelude::*;

/// The lubrication estimate of a channel as built: its flow rate and its
/// pressure along x.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// Flow rate along x (signed; per unit depth in 2D), m²/s or m³/s.
    pub q: f64,
    /// Each segment's x-range as built.
    pub ranges: Vec<(f64, f64)>,
    /// dp/dx in each segment, Pa/m.
    pub gradient: Vec<f64>,
    /// p at each segment's upstream end, Pa.
    pub p0: Vec<f64>,
    /// The outlet plane and its imposed pressure: the outlet buffer holds it.
    pub outlet: Option<(f64, f64)>,
    periodic_x: Option<(f64, f64)>,
}

impl Estimate {
    /// p at x: linear in each segment, continued upstream of the first
    /// (the inlet buffer continues the fluid's pressure so), the outlet's
    /// downstream of the outlet plane.
    pub fn pressure(&self, x: f64) -> f64 {
        let x = match self.periodic_x {
            Some((a, b)) => a + (x - a).rem_euclid(b - a),
            None => x,
        };
        if let Some((xo, po)) = self.outlet {
            if x >= xo {
                return po;
            }
        }
        let last = self.ranges.len() - 1;
        let s = self.ranges.iter().position(|r| x < r.1).unwrap_or(last);
        self.p0[s] + self.gradient[s] * (x - self.ranges[s].0)
    }
}

/// The estimate for `case` built as `domain`: the sections and segment
/// lengths the fill laid (the estimate goes as the narrow gap cubed).
pub fn estimate(case: &Case, domain: &Domain) -> Estimate {
    let ranges: Vec<(f64, f64)> = domain.segments.iter().map(|r| r.x).collect();
    let lengths: Vec<f64> = ranges.iter().map(|r| r.1 - r.0).collect();
    let mut built = domain.as_built(case);
    for (seg, l) in built.channel.segments.iter_mut().zip(&lengths) {
        seg.length = *l;
    }
    let (rho, nu, g) = (case.fluid.density, case.fluid.viscosity, case.body_force);
    let (q, _) = analytic::lubrication(&built);
    let resistance: Vec<f64> = (0..ranges.len())
        .map(|s| analytic::resistance(&domain.section(s), rho, nu))
        .collect();
    let n = ranges.len();
    match &case.x_boundary {
        XBoundary::Periodic => {
            // dp/dx = ρg − R q, with q = ρgL/ΣR·L written so that a uniform
            // channel's gradient is 0 exactly.
            let total: f64 = lengths.iter().sum();
            let rl: f64 = resistance.iter().zip(&lengths).map(|(r, l)| r * l).sum();
            let gradient: Vec<f64> = resistance
                .iter()
                .map(|r| rho * g * (1.0 - r * total / rl))
                .collect();
            let mut p0 = vec![0.0; n];
            for s in 1..n {
                p0[s] = p0[s - 1] + gradient[s - 1] * lengths[s - 1];
            }
            // Zero mean over the fluid's volume: ∫p dV / V, segment by segment.
            let area: Vec<f64> = (0..n).map(|s| domain.section(s).area()).collect();
            let volume: f64 = area.iter().zip(&lengths).map(|(a, l)| a * l).sum();
            let integral: f64 = (0..n)
                .map(|s| area[s] * lengths[s] * (p0[s] + gradient[s] * lengths[s] / 2.0))
                .sum();
            let mean = integral / volume;
            for p in &mut p0 {
                *p -= mean;
            }
            Estimate {
                // lubrication's flow rate is |q|; the force says which way.
                q: q * g.signum(),
                ranges,
                gradient,
                p0,
                outlet: None,
                periodic_x: domain.periodic_x,
            }
        }
        XBoundary::InletOutlet { outlet, .. } => {
            let gradient: Vec<f64> = resistance.iter().map(|r| rho * g - r * q).collect();
            let mut p0 = vec![0.0; n];
            let mut downstream = outlet.pressure;
            for s in (0..n).rev() {
                p0[s] = downstream - gradient[s] * lengths[s];
                downstream = p0[s];
            }
            let x_out = domain.outlet_x.unwrap_or(ranges[n - 1].1);
            Estimate {
                q,
                ranges,
                gradient,
                p0,
                outlet: Some((x_out, outlet.pressure)),
                periodic_x: None,
            }
        }
    }
}

/// u at each lattice site (row-major over rows × layers) of every segment's
/// section as built.
fn profiles(case: &Case, domain: &Domain, q: f64) -> Vec<Vec<f64>> {
    let (nu, dp, dim) = (case.fluid.viscosity, domain.dp, domain.dim);
    domain
        .segments
        .iter()
        .enumerate()
        .map(|(s, r)| {
            let section = domain.section(s);
            let mut u = Vec::new();
            for j in r.rows.0..r.rows.1 {
                for k in r.layers.0..r.layers.1 {
                    let y = (j - r.rows.0) as f64 * dp + 0.5 * dp;
                    let z = if dim == 2 {
                        0.0
                    } else {
                        (k - r.layers.0) as f64 * dp + 0.5 * dp
                    };
                    u.push(analytic::developed_u(&section, q, nu, y, z));
                }
            }
            if !case.is_periodic() {
                let flux: f64 = u.iter().sum::<f64>() * dp.powi(dim as i32 - 1);
                if flux != 0.0 {
                    let k = q / flux;
                    u.iter_mut().for_each(|v| *v *= k);
                }
            }
            u
        })
        .collect()
}

/// Writes the developed state into the built set: fluid and the outlet
/// buffer at their segment's profile, the inlet buffer at the inflow (as
/// built), walls at rest; every particle's density from the estimate's
/// pressure at its x (the outlet buffer's is the outlet's).
pub(super) fn apply(case: &Case, set: &mut ParticleSet, eos: &Eos) {
    let domain = &set.domain;
    let e = estimate(case, domain);
    let tables = profiles(case, domain, e.q);
    let rho0 = domain.rho0;
    let lattice = &domain.lattice;
    let u_at = |s: usize, p: [f64; 3]| {
        let r = &domain.segments[s];
        let [_, j, k] = lattice.nearest(p);
        let nz = r.layers.1 - r.layers.0;
        tables[s][((j - r.rows.0) * nz + (k - r.layers.0)) as usize]
    };
    set.vel
        .par_iter_mut()
        .zip(set.density.par_iter_mut())
        .zip(set.pos.par_iter())
        .zip(set.kind.par_iter().zip(set.segment.par_iter()))
        .for_each(|(((v, rho), &p), (&kind, &s))| {
            *rho = rho0 + eos.drho(e.pressure(p[0]));
            if matches!(kind, Kind::Fluid | Kind::OutletBuffer) {
                *v = [u_at(s as usize, p), 0.0, 0.0];
            }
        });
}
