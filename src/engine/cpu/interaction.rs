//! The pair loop on the CPU (the GPU's `interaction` stage): each
//! particle's continuity and momentum over its neighbours, one named
//! physics term per pair contribution, and the removal of the shift's mean
//! streamwise part (the GPU's `slab_sum` and `slab_remove`).
//!
//! The fluid in clusters of four (module `clusters`) takes each neighbour
//! once for its four particles, one particle per packed lane
//! (`physics::real::F64x4`), each lane summing its own pairs in its own
//! list's order. A fluid particle outside a cluster takes its neighbours
//! four at a time, their terms in packed lanes and their sums one neighbour
//! after another. Both are the one-pair-at-a-time loop's results bit for
//! bit, and run an AVX2 build of themselves where the CPU has AVX2.
//!
//! A fluid particle's wall neighbours are summed in the same loop as its
//! fluid neighbours, in the cell-sorted order: a separate wall loop would
//! change the order of the sums, so the results' last bits. A DBC wall
//! particle's own density rate is its own function.

use super::buffers::is_buffer;
use super::clusters::Lanes;
use super::near::Near;
use super::{CpuBackend, Limits, CHUNK};
use crate::case::{ContinuityForm, PressureGradient, ViscosityModel, WallModel};
use crate::engine::grid::Grid;
use crate::geometry::Kind;
use crate::physics::real::{F64x4, Real};
use crate::physics::{continuity, diffusion, momentum, shifting, viscosity};
use rayon::prelude::*;

/// What a neighbour contributes, gathered once per evaluation (128 bytes;
/// aligned to 64 bytes, two cache lines a record, the 3D expansion ran 4%
/// slower side by side: measured, not understood, so left at 8).
#[derive(Clone, Copy)]
struct Props {
    v: [f64; 3],
    /// The velocity the viscous term sees: a no-slip wall's ghost velocity.
    vv: [f64; 3],
    rho: f64,
    inv_rho: f64,
    vol: f64,
    p: f64,
    m: f64,
    drho: f64,
    /// Renormalised density gradient (fluid, with density diffusion on).
    grad: [f64; 3],
    wall: bool,
    buffer: bool,
}

/// Everything the pair loop reads.
struct Interaction<'a> {
    grid: &'a Grid,
    nbr_start: &'a [u32],
    nbr: &'a [u32],
    active_wall: &'a [bool],
    pos: &'a [[f64; 3]],
    props: &'a [Props],
    kernel: crate::physics::kernel::Kernel,
    nu: f64,
    eta2: f64,
    g: [f64; 3],
    /// δ·h·c0 of the density diffusion (0 = off).
    dhc: f64,
    c0: f64,
    viscous: ViscosityModel,
    pressure: PressureGradient,
    continuity: ContinuityForm,
    noslip: bool,
    /// Background pressure of the transport velocity (0 = off).
    pb: f64,
    /// The CPU has AVX2: the packed loop runs its AVX build.
    #[cfg(target_arch = "x86_64")]
    avx2: bool,
}

impl Interaction<'_> {
    /// Whether the pressure term or continuity is corrected by the
    /// neighbours' second moment, which is then summed.
    #[inline(always)]
    fn second_moment(&self) -> bool {
        self.pressure == PressureGradient::Corrected || self.continuity == ContinuityForm::Corrected
    }

    /// The neighbours of particle i, in sorted order.
    #[inline]
    fn list(&self, i: usize) -> &[u32] {
        &self.nbr[self.nbr_start[i] as usize..self.nbr_start[i + 1] as usize]
    }

    /// The rates of particle i: a fluid particle's continuity and momentum,
    /// an active DBC wall particle's density rate; nothing for a buffer
    /// particle or another wall particle. D is the dimension, so the 2D loop
    /// does no z arithmetic.
    #[inline]
    fn particle<const D: usize>(
        &self,
        i: usize,
        near: &mut Near,
        acc_i: &mut [f64; 3],
        ddrho_i: &mut f64,
        shift_i: &mut [f64; 3],
        sum_i: &mut f64,
    ) -> Limits {
        let pi = &self.props[i];
        *shift_i = [0.0; 3];
        *sum_i = 0.0;
        if pi.buffer || (pi.wall && (self.noslip || !self.active_wall[i])) {
            *acc_i = [0.0; 3];
            *ddrho_i = 0.0;
            return Limits::default();
        }
        if pi.wall {
            *acc_i = [0.0; 3];
            *ddrho_i = self.wall_density_rate::<D>(i, near);
            return Limits::default();
        }
        self.fluid::<D>(i, near, acc_i, ddrho_i, shift_i, sum_i)
    }

    /// A DBC wall particle's density rate: continuity over its non-wall
    /// neighbours (wall–wall pairs do nothing: walls are at rest), no
    /// diffusion term.
    #[inline]
    fn wall_density_rate<const D: usize>(&self, i: usize, near: &mut Near) -> f64 {
        let pi = &self.props[i];
        let props = self.props;
        near.gather::<D>(
            self.grid,
            &self.kernel,
            self.pos,
            self.pos[i],
            self.list(i),
            |j| !props[j].wall,
        );
        near.grad_factors(&self.kernel);
        let mut dr = 0.0f64;
        for k in 0..near.len() {
            let (d, f) = (near.d[k], near.f[k]);
            let pj = &props[near.j[k] as usize];
            // The prescribed wall velocity (0) in continuity.
            let mut vij_d = 0.0;
            for c in 0..D {
                vij_d += (pi.v[c] - pj.v[c]) * d[c];
            }
            dr += continuity::rate(pj.vol, vij_d * f);
        }
        density_rate(pi.rho, dr, 0.0)
    }

    /// Continuity and momentum for fluid particle i: the packed loop
    /// compiled for AVX where the CPU has it (the same operations, so the
    /// same bits, as the baseline build of it).
    #[inline]
    fn fluid<const D: usize>(
        &self,
        i: usize,
        near: &mut Near,
        acc_i: &mut [f64; 3],
        ddrho_i: &mut f64,
        shift_i: &mut [f64; 3],
        sum_i: &mut f64,
    ) -> Limits {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU reports AVX2.
            return unsafe { self.fluid_avx2::<D>(i, near, acc_i, ddrho_i, shift_i, sum_i) };
        }
        self.fluid_packed::<D>(i, near, acc_i, ddrho_i, shift_i, sum_i)
    }

    /// `fluid_packed` compiled with AVX2 (no FMA: the same roundings).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn fluid_avx2<const D: usize>(
        &self,
        i: usize,
        near: &mut Near,
        acc_i: &mut [f64; 3],
        ddrho_i: &mut f64,
        shift_i: &mut [f64; 3],
        sum_i: &mut f64,
    ) -> Limits {
        self.fluid_packed::<D>(i, near, acc_i, ddrho_i, shift_i, sum_i)
    }

    /// Continuity and momentum for fluid particle i over its neighbours
    /// (fluid, wall and buffer ones alike, in sorted order), with the
    /// transport-velocity shift and the summation density Σⱼ mⱼWᵢⱼ when
    /// shifting is on.
    ///
    /// Four neighbours at a time: each pair's terms are computed in packed
    /// lanes by the same formulas as one pair's, then added to the sums one
    /// neighbour after another in list order, so every sum is bit for bit
    /// the one-pair-at-a-time loop's. The optional terms with a branch or a
    /// tensor of their own (the artificial viscosity, the tensor form's
    /// moments, the corrections' second and velocity moments) are taken
    /// lane by lane.
    #[inline(always)]
    fn fluid_packed<const D: usize>(
        &self,
        i: usize,
        near: &mut Near,
        acc_i: &mut [f64; 3],
        ddrho_i: &mut f64,
        shift_i: &mut [f64; 3],
        sum_i: &mut f64,
    ) -> Limits {
        let pi = &self.props[i];
        let kernel = self.kernel;
        near.gather::<D>(
            self.grid,
            &kernel,
            self.pos,
            self.pos[i],
            self.list(i),
            |_| true,
        );
        near.grad_factors(&kernel);
        if self.pb > 0.0 {
            near.weights(&kernel);
        }
        let mut sums = Sums {
            // Only the tensor form accumulates its moments (the default's
            // pair loop zeroes none of them).
            moments: (self.viscous == ViscosityModel::LaminarTensor)
                .then(viscosity::LaplacianMoments::default),
            // `pressure corrected`: the pressure term summed apart, to be
            // corrected after the loop by the second moment, which
            // `continuity corrected` applies to the velocity moment.
            second: self
                .second_moment()
                .then(momentum::GradientMoments::default),
            pressure: (self.pressure == PressureGradient::Corrected).then_some([0.0f64; 3]),
            velocity: (self.continuity == ContinuityForm::Corrected)
                .then(continuity::VelocityMoments::default),
            ..Sums::default()
        };
        let n = near.len();
        // Every field cut to the padded length, which the loop's bound then
        // covers: no bounds check inside it.
        let np = n.next_multiple_of(4);
        let g = Groups {
            j: &near.j[..np],
            d: &near.d[..np],
            r2: &near.r2[..np],
            f: &near.f[..np],
            w: if self.pb > 0.0 { &near.w[..np] } else { &[] },
        };
        let mut k0 = 0;
        while k0 + 4 <= n {
            self.pairs::<D>(pi, &g, k0, 4, &mut sums);
            k0 += 4;
        }
        if k0 < n {
            self.pairs::<D>(pi, &g, k0, n - k0, &mut sums);
        }
        let f = self.finish::<D>(pi, sums);
        *acc_i = f.acc;
        *ddrho_i = f.ddrho;
        *shift_i = f.shift;
        *sum_i = f.sum;
        f.limits
    }

    /// A fluid particle's rates from its sums over its neighbours (the
    /// one-particle loop's and a cluster's lane alike).
    #[inline(always)]
    fn finish<const D: usize>(&self, pi: &Props, sums: Sums) -> Finished {
        let Sums {
            mut a,
            visc,
            lap_norm,
            moments,
            second,
            pressure,
            velocity,
            dr,
            diff,
            mu_max,
            sh,
            mw,
        } = sums;
        let mu_max = mu_max.0.into_iter().fold(0.0f64, f64::max);
        // The plain sum where the moment is ill-conditioned.
        let dr = match (&velocity, &second) {
            (Some(t), Some(m)) => t.rate(m, D).unwrap_or(dr),
            _ => dr,
        };
        let ddrho = density_rate(pi.rho, dr, diff);
        // The tensor form where its moments are well conditioned, else
        // (a particle with few neighbours) the trace's.
        let scale = viscosity::renormalisation(lap_norm, D);
        let fixed = moments.and_then(|m| m.finish(D));
        if let (Some(m), Some(ap)) = (&second, pressure) {
            // The plain sum where the moment is ill-conditioned.
            let ap = m.correct(ap, D).unwrap_or(ap);
            for c in 0..D {
                a[c] += ap[c];
            }
        }
        for c in 0..3 {
            a[c] += self.g[c] + fixed.map_or(visc[c] * scale, |v| v[c]);
        }
        let (shift, sum) = if self.pb > 0.0 {
            (shifting::acceleration(self.pb, pi.m, sh), mw)
        } else {
            ([0.0; 3], 0.0)
        };
        Finished {
            acc: a,
            ddrho,
            shift,
            sum,
            limits: Limits {
                force: (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt(),
                mu: mu_max,
            },
        }
    }

    /// The pairs k0 .. k0 + valid (valid ≤ 4) of fluid particle i, their
    /// terms in packed lanes, added to `sums` in list order.
    #[inline(always)]
    fn pairs<const D: usize>(
        &self,
        pi: &Props,
        g: &Groups,
        k0: usize,
        valid: usize,
        sums: &mut Sums,
    ) {
        let s = F64x4::splat;
        let h = self.kernel.h;
        // Lanes past the list's end repeat its last pair (`Near` pads its
        // fields so); their terms are never added.
        let jn = Near::four(g.j, k0);
        let nd = Near::four(g.d, k0);
        let pj: [&Props; 4] = jn.map(|j| &self.props[j as usize]);
        let d = [
            F64x4::from_fn(|l| nd[l][0]),
            F64x4::from_fn(|l| nd[l][1]),
            F64x4::from_fn(|l| nd[l][2]),
        ];
        let r2 = F64x4(Near::four(g.r2, k0));
        let f = F64x4(Near::four(g.f, k0));
        let vol_j = lane(&pj, |p| p.vol);
        let m_j = lane(&pj, |p| p.m);
        let rho_j = lane(&pj, |p| p.rho);
        let inv_rho_j = lane(&pj, |p| p.inv_rho);
        // The prescribed wall velocity (0) in continuity.
        let mut vij = [s(0.0); 3];
        let mut vij_d = s(0.0);
        let mut vv = [s(0.0); 3];
        let mut vv_d = s(0.0);
        for c in 0..D {
            vij[c] = s(pi.v[c]) - lane(&pj, |p| p.v[c]);
            vij_d = vij_d + vij[c] * d[c];
            vv[c] = s(pi.v[c]) - lane(&pj, |p| p.vv[c]);
            vv_d = vv_d + vv[c] * d[c];
        }
        add_lanes(&mut sums.dr, continuity::rate(vol_j, vij_d * f), valid);
        if let Some(m) = sums.second.as_mut() {
            for l in 0..valid {
                m.add::<D>(vol_j.0[l], f.0[l], nd[l]);
            }
        }
        if let Some(t) = sums.velocity.as_mut() {
            for l in 0..valid {
                let vij_l = [vij[0].0[l], vij[1].0[l], vij[2].0[l]];
                t.add::<D>(vol_j.0[l], f.0[l], vij_l, nd[l]);
            }
        }
        if self.pb > 0.0 {
            let ws = shifting::pair(s(pi.vol), vol_j, f);
            for c in 0..D {
                add_lanes(&mut sums.sh[c], ws * d[c], valid);
            }
            let w = F64x4(Near::four(g.w, k0));
            add_lanes(&mut sums.mw, m_j * w, valid);
        }
        let r2e = r2 + s(self.eta2);
        let rho_sum = s(pi.rho) + rho_j;
        let inv_den = s(1.0) / (rho_sum * r2e);
        let inv_r2e = inv_den * rho_sum;
        if self.dhc > 0.0 {
            let grad_i = [s(pi.grad[0]), s(pi.grad[1]), s(pi.grad[2])];
            let grad_j = [
                lane(&pj, |p| p.grad[0]),
                lane(&pj, |p| p.grad[1]),
                lane(&pj, |p| p.grad[2]),
            ];
            let psi = diffusion::psi(s(pi.drho) - lane(&pj, |p| p.drho), grad_i, grad_j, d);
            let t = diffusion::rate(s(self.dhc), psi, f * r2, r2e, vol_j).0;
            for l in 0..valid {
                // Fluid–fluid pairs only: walls and buffers hold
                // extrapolated densities that the fluid's term must not
                // leak into.
                if !pj[l].wall && !pj[l].buffer {
                    sums.diff += t[l];
                }
            }
        }
        let p_j = lane(&pj, |p| p.p);
        // The pressure term of the sums below: the symmetric one, or none
        // where the corrected one is summed apart.
        let sp = match sums.pressure.as_mut() {
            Some(ap) => {
                let sd = momentum::pressure_difference(vol_j, s(pi.p), p_j, s(pi.inv_rho), f);
                for c in 0..D {
                    add_lanes(&mut ap[c], sd * d[c], valid);
                }
                s(0.0)
            }
            None => {
                let p_over_i = s(pi.p * pi.inv_rho);
                momentum::pressure_split(
                    m_j,
                    p_over_i,
                    p_j * inv_rho_j,
                    s(pi.inv_rho),
                    inv_rho_j,
                    f,
                )
            }
        };
        match self.viscous {
            ViscosityModel::Laminar | ViscosityModel::LaminarTensor => {
                let k = viscosity::laminar(m_j, s(self.nu), f * r2, inv_den);
                let ln = viscosity::laplacian_norm(vol_j, f, r2, inv_r2e);
                add_lanes(&mut sums.lap_norm, ln, valid);
                if let Some(m) = sums.moments.as_mut() {
                    for l in 0..valid {
                        let vv_l = [vv[0].0[l], vv[1].0[l], vv[2].0[l]];
                        m.add::<D>(ln.0[l], nd[l], 1.0 / r2.0[l], k.0[l], vv_l);
                    }
                }
                for c in 0..D {
                    add_lanes(&mut sums.a[c], sp * d[c], valid);
                    add_lanes(&mut sums.visc[c], k * vv[c], valid);
                }
            }
            ViscosityModel::Artificial { alpha } => {
                for l in 0..valid {
                    let sv = viscosity::artificial(
                        m_j.0[l], alpha, self.c0, h, vv_d.0[l], r2e.0[l], pi.rho, rho_j.0[l],
                        f.0[l],
                    );
                    for c in 0..D {
                        sums.a[c] += (sp.0[l] + sv) * d[c].0[l];
                    }
                }
            }
        }
        // The repeated lanes repeat a value already in the maximum.
        sums.mu_max = sums.mu_max.max((s(h) * vv_d * inv_r2e).abs());
    }
}

/// A cluster's sums over its neighbours, lane l for member l (as `Sums`).
#[derive(Clone, Copy, Default)]
struct LaneSums {
    dr: F64x4,
    diff: F64x4,
    lap_norm: F64x4,
    mw: F64x4,
    mu_max: F64x4,
    a: [F64x4; 3],
    visc: [F64x4; 3],
    sh: [F64x4; 3],
}

/// A cluster's sums for the corrections, lane l for member l (as `Sums`).
struct LaneCorrections {
    second: momentum::GradientMoments<F64x4>,
    pressure: Option<[F64x4; 3]>,
    velocity: Option<continuity::VelocityMoments<F64x4>>,
}

/// What a cluster's pass gives each of its four particles.
#[derive(Clone, Copy, Default)]
struct ClusterOut {
    acc: [[f64; 3]; 4],
    ddrho: [f64; 4],
    shift: [[f64; 3]; 4],
    sum: [f64; 4],
    force: [f64; 4],
    mu: [f64; 4],
}

impl Interaction<'_> {
    /// Continuity and momentum for a cluster's four fluid particles over
    /// the union of their lists (`clusters`): the AVX2 build where the CPU
    /// has it.
    #[inline]
    fn cluster<const D: usize>(&self, near: &mut Lanes, m: [u32; 4], list: &[u32]) -> ClusterOut {
        // The shift and the density diffusion as constants of the build:
        // without them their lane sums and the neighbour's fields they read
        // are not kept live through the loop (fewer registers spilled).
        match (self.pb > 0.0, self.dhc > 0.0) {
            (false, false) => self.cluster_in::<D, false, false>(near, m, list),
            (false, true) => self.cluster_in::<D, false, true>(near, m, list),
            (true, false) => self.cluster_in::<D, true, false>(near, m, list),
            (true, true) => self.cluster_in::<D, true, true>(near, m, list),
        }
    }

    /// `cluster` with SHIFT = (pb > 0) and DIFFUSION = (δ > 0).
    #[inline]
    fn cluster_in<const D: usize, const SHIFT: bool, const DIFFUSION: bool>(
        &self,
        near: &mut Lanes,
        m: [u32; 4],
        list: &[u32],
    ) -> ClusterOut {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU reports AVX2.
            return unsafe { self.cluster_avx2::<D, SHIFT, DIFFUSION>(near, m, list) };
        }
        self.cluster_packed::<D, SHIFT, DIFFUSION>(near, m, list)
    }

    /// `cluster_packed` compiled with AVX2 (no FMA: the same roundings).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn cluster_avx2<const D: usize, const SHIFT: bool, const DIFFUSION: bool>(
        &self,
        near: &mut Lanes,
        m: [u32; 4],
        list: &[u32],
    ) -> ClusterOut {
        self.cluster_packed::<D, SHIFT, DIFFUSION>(near, m, list)
    }

    /// `fluid_packed`'s sums with the lanes turned round: lane l is member
    /// l, each neighbour is broadcast to all four, and a lane adds only its
    /// own pairs (within its support, not itself), in the union's index
    /// order, which is its own list's. Every operation of a pair is the one
    /// `pairs` does for it, so each lane's sums are that loop's bit for bit.
    #[inline(always)]
    fn cluster_packed<const D: usize, const SHIFT: bool, const DIFFUSION: bool>(
        &self,
        near: &mut Lanes,
        m: [u32; 4],
        list: &[u32],
    ) -> ClusterOut {
        let s = F64x4::splat;
        let kernel = self.kernel;
        let h = kernel.h;
        let pi: [&Props; 4] = m.map(|i| &self.props[i as usize]);
        let v_i: [F64x4; 3] = [0, 1, 2].map(|c| lane(&pi, |p| p.v[c]));
        let rho_i = lane(&pi, |p| p.rho);
        let inv_rho_i = lane(&pi, |p| p.inv_rho);
        let vol_i = lane(&pi, |p| p.vol);
        let p_i = lane(&pi, |p| p.p);
        let p_over_i = p_i * inv_rho_i;
        let drho_i = lane(&pi, |p| p.drho);
        let grad_i: [F64x4; 3] = [0, 1, 2].map(|c| lane(&pi, |p| p.grad[c]));
        let zero = s(0.0);
        let mut sums = LaneSums::default();
        // The tensor form's moments and the corrections' second and
        // velocity moments, in lanes too: a lane that is no pair adds zeros.
        let mut moments = (self.viscous == ViscosityModel::LaminarTensor)
            .then(viscosity::LaplacianMoments::<F64x4>::default);
        // One option for all three: the default loop tests one per
        // neighbour (three cost it 2% more instructions).
        let mut cor = self.second_moment().then(|| LaneCorrections {
            second: momentum::GradientMoments::<F64x4>::default(),
            pressure: (self.pressure == PressureGradient::Corrected).then_some([zero; 3]),
            velocity: (self.continuity == ContinuityForm::Corrected)
                .then(continuity::VelocityMoments::<F64x4>::default),
        });
        near.gather::<D>(&kernel, self.pos, m, list, SHIFT, |_| true);
        // Every field cut to the gathered length, which the loop's bound
        // then covers: no bounds check inside it.
        let n = near.len();
        let (js, ds, r2s, fs, ms) = (
            &near.j[..n],
            &near.d[..n],
            &near.r2[..n],
            &near.f[..n],
            &near.mask[..n],
        );
        let wts = if SHIFT { &near.w[..n] } else { &[][..] };
        for k in 0..n {
            let (j, d, r2, f, mask) = (js[k], ds[k], r2s[k], fs[k], ms[k]);
            let pj = &self.props[j as usize];
            let vol_j = s(pj.vol);
            let m_j = s(pj.m);
            let rho_j = s(pj.rho);
            let inv_rho_j = s(pj.inv_rho);
            // The prescribed wall velocity (0) in continuity.
            let mut vij = [zero; 3];
            let mut vij_d = zero;
            let mut vv = [zero; 3];
            let mut vv_d = zero;
            for c in 0..D {
                vij[c] = v_i[c] - s(pj.v[c]);
                vij_d = vij_d + vij[c] * d[c];
                vv[c] = v_i[c] - s(pj.vv[c]);
                vv_d = vv_d + vv[c] * d[c];
            }
            sums.dr = sums.dr + continuity::rate(vol_j, vij_d * f);
            // The pressure differences' sum (`pressure corrected`), or None
            // for the symmetric term.
            let mut differences = None;
            if let Some(c) = cor.as_mut() {
                c.second.add::<D>(vol_j, f, d);
                if let Some(t) = c.velocity.as_mut() {
                    t.add::<D>(vol_j, f, vij, d);
                }
                differences = c.pressure.as_mut();
            }
            if SHIFT {
                let w = wts[k];
                let ws = shifting::pair(vol_i, vol_j, f);
                for c in 0..D {
                    sums.sh[c] = sums.sh[c] + ws * d[c];
                }
                sums.mw = sums.mw + m_j * w;
            }
            let r2e = r2 + s(self.eta2);
            let rho_sum = rho_i + rho_j;
            let inv_den = s(1.0) / (rho_sum * r2e);
            let inv_r2e = inv_den * rho_sum;
            // Fluid–fluid pairs only (as in `pairs`).
            if DIFFUSION && !pj.wall && !pj.buffer {
                let grad_j = [s(pj.grad[0]), s(pj.grad[1]), s(pj.grad[2])];
                let psi = diffusion::psi(drho_i - s(pj.drho), grad_i, grad_j, d);
                let t = diffusion::rate(s(self.dhc), psi, f * r2, r2e, vol_j);
                sums.diff = sums.diff + t;
            }
            let p_j = s(pj.p);
            let sp = match differences {
                Some(ap) => {
                    let sd = momentum::pressure_difference(vol_j, p_i, p_j, inv_rho_i, f);
                    for c in 0..D {
                        ap[c] = ap[c] + sd * d[c];
                    }
                    zero
                }
                None => momentum::pressure_split(
                    m_j,
                    p_over_i,
                    p_j * inv_rho_j,
                    inv_rho_i,
                    inv_rho_j,
                    f,
                ),
            };
            match self.viscous {
                ViscosityModel::Laminar | ViscosityModel::LaminarTensor => {
                    let k = viscosity::laminar(m_j, s(self.nu), f * r2, inv_den);
                    let ln = viscosity::laplacian_norm(vol_j, f, r2, inv_r2e);
                    sums.lap_norm = sums.lap_norm + ln;
                    if let Some(mo) = moments.as_mut() {
                        // 1/r² where the lane is a pair, 0 elsewhere (a
                        // member's own entry has r² = 0).
                        let inv_r2 = mask.keep(s(1.0) / r2);
                        mo.add::<D>(ln, d, inv_r2, k, vv);
                    }
                    for c in 0..D {
                        sums.a[c] = sums.a[c] + sp * d[c];
                        sums.visc[c] = sums.visc[c] + k * vv[c];
                    }
                }
                ViscosityModel::Artificial { alpha } => {
                    for l in mask.lanes() {
                        let sv = viscosity::artificial(
                            pj.m, alpha, self.c0, h, vv_d.0[l], r2e.0[l], pi[l].rho, pj.rho, f.0[l],
                        );
                        for c in 0..D {
                            sums.a[c].0[l] += (sp.0[l] + sv) * d[c].0[l];
                        }
                    }
                }
            }
            let mu = (s(h) * vv_d * inv_r2e).abs();
            // A masked lane's 0 changes no maximum (they are ≥ 0).
            sums.mu_max = sums.mu_max.max(mask.keep(mu));
        }
        self.finish_lanes::<D>(&pi, &sums, moments.as_ref(), cor.as_ref())
    }

    /// Each lane of a cluster finished as `fluid_packed` finishes its
    /// particle (`finish`). Not inlined: the lane-by-lane reads here made the compiler
    /// keep the loop's sums in a transposed order, shuffled at every
    /// neighbour.
    #[inline(never)]
    fn finish_lanes<const D: usize>(
        &self,
        pi: &[&Props; 4],
        sums: &LaneSums,
        moments: Option<&viscosity::LaplacianMoments<F64x4>>,
        cor: Option<&LaneCorrections>,
    ) -> ClusterOut {
        let mut out = ClusterOut::default();
        for l in 0..4 {
            let lane3 = |v: &[F64x4; 3]| [v[0].0[l], v[1].0[l], v[2].0[l]];
            let f = self.finish::<D>(
                pi[l],
                Sums {
                    a: lane3(&sums.a),
                    visc: lane3(&sums.visc),
                    lap_norm: sums.lap_norm.0[l],
                    moments: moments.map(|mo| mo.lane(l)),
                    second: cor.map(|c| c.second.lane(l)),
                    pressure: cor.and_then(|c| c.pressure.as_ref()).map(lane3),
                    velocity: cor.and_then(|c| c.velocity.as_ref()).map(|t| t.lane(l)),
                    dr: sums.dr.0[l],
                    diff: sums.diff.0[l],
                    // The lane's maximum (≥ 0) and zeros: the same fold.
                    mu_max: F64x4([sums.mu_max.0[l], 0.0, 0.0, 0.0]),
                    sh: lane3(&sums.sh),
                    mw: sums.mw.0[l],
                },
            );
            out.acc[l] = f.acc;
            out.ddrho[l] = f.ddrho;
            out.shift[l] = f.shift;
            out.sum[l] = f.sum;
            out.force[l] = f.limits.force;
            out.mu[l] = f.limits.mu;
        }
        out
    }
}

/// A fluid particle's gathered pairs, each field cut to the same padded
/// length (`w` empty with shifting off).
struct Groups<'a> {
    j: &'a [u32],
    d: &'a [[f64; 3]],
    r2: &'a [f64],
    f: &'a [f64],
    w: &'a [f64],
}

/// A fluid particle's rates (`Interaction::finish`).
struct Finished {
    acc: [f64; 3],
    ddrho: f64,
    shift: [f64; 3],
    sum: f64,
    limits: Limits,
}

/// A fluid particle's sums over its neighbours.
#[derive(Default)]
struct Sums {
    /// The pressure (and artificial viscosity) acceleration.
    a: [f64; 3],
    /// The laminar term before its renormalisation.
    visc: [f64; 3],
    lap_norm: f64,
    moments: Option<viscosity::LaplacianMoments>,
    /// The neighbours' second moment (`pressure corrected` or `continuity
    /// corrected`), the pressure differences' sum (`pressure corrected`)
    /// and the velocity moment (`continuity corrected`).
    second: Option<momentum::GradientMoments>,
    pressure: Option<[f64; 3]>,
    velocity: Option<continuity::VelocityMoments>,
    /// Continuity's sum, and the density diffusion's.
    dr: f64,
    diff: f64,
    /// |h vᵢⱼ·rᵢⱼ/(rᵢⱼ²+η²)| per lane, for the viscous time step.
    mu_max: F64x4,
    /// The shift's sum and the summation density (shifting on).
    sh: [f64; 3],
    mw: f64,
}

/// One field of four neighbours' properties, side by side.
#[inline(always)]
fn lane(pj: &[&Props; 4], g: impl Fn(&Props) -> f64) -> F64x4 {
    F64x4::from_fn(|l| g(pj[l]))
}

/// Adds the first `valid` lanes of `t` to `sum`, one after another: the
/// order a one-pair-at-a-time loop adds them in.
#[inline(always)]
fn add_lanes(sum: &mut f64, t: F64x4, valid: usize) {
    for &x in &t.0[..valid] {
        *sum += x;
    }
}

/// dρᵢ/dt = ρᵢ Σⱼ (mⱼ/ρⱼ) vᵢⱼ·∇ᵢWᵢⱼ + the diffusion term: `continuity` is
/// the sum, `diffusion` the term's sum (0 at a wall).
#[inline]
fn density_rate(rho: f64, continuity: f64, diffusion: f64) -> f64 {
    rho * continuity + diffusion
}

impl CpuBackend {
    /// Continuity and momentum for every particle, with the per-particle
    /// quantities every neighbour needs gathered once (one division each,
    /// not per pair); `grad_drho` from `gradients`. Returns the time-step
    /// limits.
    pub(super) fn interaction(&mut self, grad_drho: &[[f64; 3]]) -> Limits {
        let prm = &self.params;
        let eos = prm.eos;
        let noslip = prm.wall == WallModel::NoSlip;
        let s = &self.state;
        let props: Vec<Props> = self.pool.install(|| {
            (0..s.len())
                .into_par_iter()
                .map(|j| {
                    let rho = eos.rho0 + s.drho[j];
                    let wall = s.kind[j] == Kind::Wall;
                    Props {
                        v: s.vel[j],
                        vv: if wall && noslip {
                            self.wall_v[j]
                        } else {
                            s.vel[j]
                        },
                        rho,
                        inv_rho: 1.0 / rho,
                        vol: s.mass[j] / rho,
                        p: s.pressure[j],
                        m: s.mass[j],
                        drho: s.drho[j],
                        grad: grad_drho.get(j).copied().unwrap_or([0.0; 3]),
                        wall,
                        buffer: is_buffer(s.kind[j]),
                    }
                })
                .collect()
        });
        let cx = Interaction {
            grid: &self.grid,
            nbr_start: &self.nbr_start,
            nbr: &self.nbr,
            active_wall: &self.active_wall,
            pos: &s.pos,
            props: &props,
            kernel: prm.kernel,
            nu: prm.nu,
            eta2: prm.eta2,
            g: prm.g,
            dhc: prm.delta * prm.kernel.h * eos.c0,
            c0: eos.c0,
            viscous: prm.viscosity,
            pressure: prm.pressure,
            continuity: prm.continuity,
            noslip,
            pb: prm.background_pressure(),
            #[cfg(target_arch = "x86_64")]
            avx2: super::use_avx2(),
        };
        let dim = prm.dim;
        // The clusters' particles first, four lanes at a time; the rest
        // (walls, buffers, fluid outside a cluster) one by one below.
        let clusters = &self.clusters;
        let use_clusters = super::use_clusters();
        let n_out = if use_clusters {
            clusters.members.len()
        } else {
            0
        };
        let mut outs = vec![ClusterOut::default(); n_out];
        self.pool.install(|| {
            outs.par_chunks_mut(CHUNK).enumerate().for_each_init(
                Lanes::default,
                |near, (c, outs)| {
                    for (k, out) in outs.iter_mut().enumerate() {
                        let k = c * CHUNK + k;
                        let (m, list) = (clusters.members[k], clusters.list(k));
                        *out = if dim == 2 {
                            cx.cluster::<2>(near, m, list)
                        } else {
                            cx.cluster::<3>(near, m, list)
                        };
                    }
                },
            )
        });
        // A member that is no longer fluid (a role change since the lists)
        // takes the one-by-one path, which knows what it is now.
        let in_cluster =
            |i: usize| use_clusters && clusters.clustered[i] && !props[i].wall && !props[i].buffer;
        let acc = &mut self.acc;
        let ddrho = &mut self.ddrho;
        let shift = &mut self.shift;
        let wsum = &mut self.wsum;
        // In chunks: rayon's folders move a task's `Near` once per chunk.
        let limits = self.pool.install(|| {
            acc.par_chunks_mut(CHUNK)
                .zip(ddrho.par_chunks_mut(CHUNK))
                .zip(shift.par_chunks_mut(CHUNK))
                .zip(wsum.par_chunks_mut(CHUNK))
                .enumerate()
                .map_init(Near::default, |near, (c, (((acc, ddrho), shift), wsum))| {
                    let mut lim = Limits::default();
                    for k in 0..acc.len() {
                        let i = c * CHUNK + k;
                        if in_cluster(i) {
                            continue;
                        }
                        let (a, dd, sh, ws) =
                            (&mut acc[k], &mut ddrho[k], &mut shift[k], &mut wsum[k]);
                        let l = if dim == 2 {
                            cx.particle::<2>(i, near, a, dd, sh, ws)
                        } else {
                            cx.particle::<3>(i, near, a, dd, sh, ws)
                        };
                        lim = lim.max(l);
                    }
                    lim
                })
                .reduce(Limits::default, Limits::max)
        });
        let mut limits = limits;
        for (m, o) in clusters.members.iter().zip(&outs) {
            for (l, &i) in m.iter().enumerate() {
                let i = i as usize;
                if in_cluster(i) {
                    acc[i] = o.acc[l];
                    ddrho[i] = o.ddrho[l];
                    shift[i] = o.shift[l];
                    wsum[i] = o.sum[l];
                    limits = limits.max(Limits {
                        force: o.force[l],
                        mu: o.mu[l],
                    });
                }
            }
        }
        limits
    }

    /// Shifting on: remove the shift's mass-weighted mean streamwise part
    /// per slab along x.
    pub(super) fn slab_remove(&mut self) {
        if let Some(sl) = &self.slabs {
            let s = &self.state;
            let shift = &mut self.shift;
            self.pool.install(|| {
                sl.remove_mean(
                    |i| s.kind[i] == Kind::Fluid,
                    |i| s.pos[i][0],
                    &s.mass,
                    shift,
                )
            });
        }
    }
}
