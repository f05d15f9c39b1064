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
//! With an inlet and an outlet the run relaxes each density toward the
//! kernel summation over the packing (`physics::shifting`), and on the
//! built lattice that summation is ρ0 everywhere: written into the densities
//! alone, the start's pressure relaxed away within ~1000 steps and the flow
//! had to store the mass that carries it again, as from rest. Measured on
//! examples/expansion2d.chan at 10 across (spacing 4.9e-5 m), station flow
//! rates against the inflow: from rest −88% to −100% at 0.05 s, −2% to
//! −10% at 0.5 s, +5% to +13% at 0.8 s; so started, −2% to −7% at 0.05 s,
//! −14% to −45% at 0.5 s. So the start also lays the packing that carries
//! the pressure ([`Packing`]): every particle moves along x so that the
//! lattice is compressed by ε/G, with ε = δρ/ρ0 the start's density and G
//! the summation's gain (with smoothing 1.0: 1.36 in 2D, h = √2·dp; 1.08 in 3D), and the summation reads the
//! start's density. Then the stations read −3.6% to +0.1% at 0.05 s, within
//! ±1.7% at 0.2–0.5 s, and join the run from rest (+1% to +3% at 1.5 s, the
//! packing's slow drift both share). Compressing by ε instead (the number
//! density) overshot to +18% at 0.5 s; moving the fluid alone and not the
//! walls fell to −10%. The walls move by ξ(x) too: along a wall that changes
//! nothing, and a step's face moves by ξ there (about 0.014 dp at that
//! example's step, 0.07 dp at its inlet; the outlet plane stays put). A periodic run does not relax its densities and
//! starts on the lattice.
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
use crate::physics::kernel::Kernel;
use crate::physics::shifting;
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

/// The compression ε/G of the packing at each x, and the displacement
/// along x that lays it: ξ(x) = ∫ₓ^{x_out} ε/G ds, with ε = δρ(p(s))/ρ0
/// the start's density deviation and G the summation's gain
/// ([`shifting::compression_gain`]), so that the kernel summation over the
/// moved lattice reads the start's density and the outlet plane stays put.
struct Packing {
    lo: f64,
    dx: f64,
    /// ∫ from `lo` of ε/G, at lo + k·dx.
    cumulative: Vec<f64>,
    at_outlet: f64,
    gain: f64,
    rho0: f64,
}

impl Packing {
    const INTERVALS: usize = 20_000;

    fn new(e: &Estimate, eos: &Eos, domain: &Domain, span: (f64, f64)) -> Self {
        let kernel = Kernel::new(domain.h, domain.dim);
        let gain = shifting::compression_gain(&kernel, domain.dp, domain.dim);
        let rho0 = domain.rho0;
        let eps = |x: f64| eos.drho(e.pressure(x)) / rho0 / gain;
        let (lo, n) = (span.0, Self::INTERVALS);
        let dx = (span.1 - span.0).max(domain.dp) / n as f64;
        // The pressure is linear between the steps, so trapezoids are exact
        // but for the interval a step falls in (the EOS's curvature aside).
        let mut cumulative = vec![0.0; n + 1];
        for k in 0..n {
            let a = lo + k as f64 * dx;
            cumulative[k + 1] = cumulative[k] + 0.5 * (eps(a) + eps(a + dx)) * dx;
        }
        let mut p = Packing {
            lo,
            dx,
            cumulative,
            at_outlet: 0.0,
            gain,
            rho0,
        };
        p.at_outlet = p.integral(e.outlet.map_or(span.1, |o| o.0));
        p
    }

    fn integral(&self, x: f64) -> f64 {
        let n = Self::INTERVALS;
        let u = ((x - self.lo) / self.dx).clamp(0.0, n as f64);
        let k = (u.floor() as usize).min(n - 1);
        let c = &self.cumulative;
        c[k] + (u - k as f64) * (c[k + 1] - c[k])
    }

    /// ξ at lattice position x.
    fn displacement(&self, x: f64) -> f64 {
        self.at_outlet - self.integral(x)
    }

    /// The number density over its lattice's at a density ρ: 1 + ε/G.
    fn crowding(&self, rho: f64) -> f64 {
        1.0 + (rho - self.rho0) / self.rho0 / self.gain
    }
}

/// Writes the developed state into the built set: fluid and the outlet
/// buffer at their segment's profile, the inlet buffer at the inflow (as
/// built), walls at rest; every particle's density from the estimate's
/// pressure at its x (the outlet buffer's is the outlet's). Where the run
/// relaxes its densities toward the summation (`Case::relaxes_density`),
/// the particles move so that the packing carries that pressure (see
/// [`Packing`]), and the fluid's velocities are divided by the crowding,
/// so the particles crossing a station per second stay the inflow's.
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
    let packing = case.relaxes_density().then(|| {
        let xs = set.pos.iter().map(|p| p[0]);
        let span = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        Packing::new(&e, eos, domain, span)
    });
    set.vel
        .par_iter_mut()
        .zip(set.density.par_iter_mut())
        .zip(set.pos.par_iter_mut())
        .zip(set.kind.par_iter().zip(set.segment.par_iter()))
        .for_each(|(((v, rho), p), (&kind, &s))| {
            let u = matches!(kind, Kind::Fluid | Kind::OutletBuffer).then(|| u_at(s as usize, *p));
            if let Some(pk) = &packing {
                p[0] += pk.displacement(p[0]);
            }
            *rho = rho0 + eos.drho(e.pressure(p[0]));
            if let Some(u) = u {
                let crowding = packing.as_ref().map_or(1.0, |pk| pk.crowding(*rho));
                *v = [u / crowding, 0.0, 0.0];
            }
        });
}
