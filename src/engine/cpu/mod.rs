//! The CPU backend: every stage of a step parallel over particles with rayon.
//!
//! Each particle sums over its neighbours in a fixed order (the cell-sorted
//! order), and the only reductions are max/min, so the result is
//! bit-identical for the same input whatever the number of threads.

use super::grid::Grid;
use super::{
    first_failure, nearest_surface, Backend, Exchange, Failure, Params, Rates, State, StepError,
    StepInfo,
};
use crate::case::{Integrator, ViscosityModel, WallModel};
use crate::geometry::{Domain, Kind};
use crate::physics::{
    boundary::MirrorFit, continuity, diffusion, momentum, shifting, timestep, viscosity,
};
use rayon::prelude::*;

pub struct CpuBackend {
    params: Params,
    domain: Domain,
    pool: rayon::ThreadPool,
    threads: usize,
    state: State,
    grid: Grid,
    /// Rates of the last evaluation.
    acc: Vec<[f64; 3]>,
    ddrho: Vec<f64>,
    /// Shifting acceleration (transport velocity) of the last evaluation.
    shift: Vec<[f64; 3]>,
    /// Σⱼ mⱼWᵢⱼ of the last evaluation (fluid, shifting on).
    wsum: Vec<f64>,
    /// Where the shift's mean streamwise part is removed (shifting on).
    slabs: Option<shifting::Slabs>,
    /// Velocity a wall particle shows the viscous term (no-slip model).
    wall_v: Vec<[f64; 3]>,
    /// A wall particle's mirror image across the wall surface (no-slip).
    mirror: Vec<[f64; 3]>,
    /// Symplectic: the state at the start of the step.
    pos0: Vec<[f64; 3]>,
    vel0: Vec<[f64; 3]>,
    drho0: Vec<f64>,
    /// Verlet: velocity and density of the previous step.
    vel_prev: Vec<[f64; 3]>,
    drho_prev: Vec<f64>,
    verlet_count: usize,
    /// Cells are 2h + skin; particles are re-sorted, and the neighbour lists
    /// rebuilt, once they may have moved skin/2 since the last sort.
    skin: f64,
    moved: f64,
    /// Neighbours within 2h + skin of each particle (CSR: `nbr_start[i]..
    /// nbr_start[i+1]` in `nbr`), in sorted order, self excluded. The motion
    /// in these flows is ~1e-9 m a step, so a list lasts thousands of steps.
    nbr_start: Vec<u32>,
    nbr: Vec<u32>,
    /// Wall particles with fluid within 2h + skin: only these act on the
    /// fluid (with 2h = 2.83 dp the outer of 4 layers never do).
    active_wall: Vec<bool>,
    /// Fluid particles within 2h + skin of each wall particle's mirror point
    /// (no-slip) and of each buffer particle's mirror across its plane.
    mirror_start: Vec<u32>,
    mirror_nbr: Vec<u32>,
    /// Inlet/outlet buffers, when the case has them.
    buffers: Option<Buffers>,
    /// A role change created or removed particles: re-sort before the next step.
    dirty: bool,
    /// Pressures in `state` are from before the last step: `state()`
    /// refreshes them once (the time loop asks for the state several times a
    /// step).
    pressure_stale: bool,
}

/// Inlet/outlet buffer zones: where the planes are and what crossed them.
#[derive(Debug, Clone)]
struct Buffers {
    inlet_x: f64,
    /// Depth of the inlet buffer (its layers × dp): a particle entering the
    /// fluid is replaced this far upstream, one lattice spacing behind the
    /// rearmost buffer particle.
    inlet_depth: f64,
    velocity: f64,
    outlet_x: f64,
    outlet_end: f64,
    pressure: f64,
    next_id: u32,
    counts: Exchange,
}

/// The mirror image of a buffer particle across its plane.
#[inline]
fn plane_mirror(p: [f64; 3], plane: f64) -> [f64; 3] {
    [2.0 * plane - p[0], p[1], p[2]]
}

fn is_buffer(k: Kind) -> bool {
    matches!(k, Kind::InletBuffer | Kind::OutletBuffer)
}

/// What a neighbour contributes, gathered once per evaluation.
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
    noslip: bool,
    /// Background pressure of the transport velocity (0 = off).
    pb: f64,
}

impl Interaction<'_> {
    /// Continuity and momentum for particle i over its neighbours; D is the
    /// dimension, so the 2D loop does no z arithmetic.
    #[inline]
    fn particle<const D: usize>(
        &self,
        i: usize,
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
        let fluid_i = !pi.wall;
        let xi = self.pos[i];
        let kernel = self.kernel;
        let h = kernel.h;
        let r2max = kernel.support() * kernel.support();
        let mut a = [0.0f64; 3];
        let mut visc = [0.0f64; 3];
        let mut lap_norm = 0.0f64;
        let mut dr = 0.0f64;
        let mut diff = 0.0f64;
        let mut mu_max = 0.0f64;
        let mut sh = [0.0f64; 3];
        let mut mw = 0.0f64;
        let p_over_i = pi.p * pi.inv_rho;
        let list = &self.nbr[self.nbr_start[i] as usize..self.nbr_start[i + 1] as usize];
        {
            for &j in list {
                let j = j as usize;
                let d = self.grid.separation(xi, self.pos[j]);
                let mut r2 = 0.0;
                for c in 0..D {
                    r2 += d[c] * d[c];
                }
                if r2 >= r2max {
                    continue;
                }
                let pj = &self.props[j];
                // Wall–wall pairs do nothing (walls are at rest).
                if !fluid_i && pj.wall {
                    continue;
                }
                let f = kernel.grad_factor(r2.sqrt());
                // The prescribed wall velocity (0) in continuity.
                let mut vij_d = 0.0;
                for c in 0..D {
                    vij_d += (pi.v[c] - pj.v[c]) * d[c];
                }
                dr += continuity::rate(pj.vol, vij_d * f);
                if !fluid_i {
                    continue;
                }
                if self.pb > 0.0 {
                    let ws = shifting::pair(pi.vol, pj.vol, f);
                    for c in 0..D {
                        sh[c] += ws * d[c];
                    }
                    mw += pj.m * kernel.w(r2.sqrt());
                }
                let r2e = r2 + self.eta2;
                let rho_sum = pi.rho + pj.rho;
                let inv_den = 1.0 / (rho_sum * r2e);
                let inv_r2e = inv_den * rho_sum;
                // Fluid–fluid pairs only: walls and buffers hold extrapolated
                // densities that the fluid's term must not leak into.
                if self.dhc > 0.0 && !pj.wall && !pj.buffer {
                    let psi = diffusion::psi(pi.drho - pj.drho, pi.grad, pj.grad, d);
                    diff += diffusion::rate(self.dhc, psi, f * r2, r2e, pj.vol);
                }
                let sp = momentum::pressure_split(
                    pj.m,
                    p_over_i,
                    pj.p * pj.inv_rho,
                    pi.inv_rho,
                    pj.inv_rho,
                    f,
                );
                let mut vv = [0.0f64; 3];
                let mut vv_d = 0.0;
                for c in 0..D {
                    vv[c] = pi.v[c] - pj.vv[c];
                    vv_d += vv[c] * d[c];
                }
                match self.viscous {
                    ViscosityModel::Laminar => {
                        let k = viscosity::laminar(pj.m, self.nu, f * r2, inv_den);
                        lap_norm += viscosity::laplacian_norm(pj.vol, f, r2, inv_r2e);
                        for c in 0..D {
                            a[c] += sp * d[c];
                            visc[c] += k * vv[c];
                        }
                    }
                    ViscosityModel::Artificial { alpha } => {
                        let sv = viscosity::artificial(
                            pj.m, alpha, self.c0, h, vv_d, r2e, pi.rho, pj.rho, f,
                        );
                        for c in 0..D {
                            a[c] += (sp + sv) * d[c];
                        }
                    }
                }
                mu_max = mu_max.max((h * vv_d * inv_r2e).abs());
            }
        }
        *ddrho_i = pi.rho * dr + diff;
        if !fluid_i {
            *acc_i = [0.0; 3];
            return Limits {
                force: 0.0,
                mu: mu_max,
            };
        }
        let scale = viscosity::renormalisation(lap_norm, D);
        for c in 0..3 {
            a[c] += self.g[c] + visc[c] * scale;
        }
        *acc_i = a;
        if self.pb > 0.0 {
            *shift_i = shifting::acceleration(self.pb, pi.m, sh);
            *sum_i = mw;
        }
        Limits {
            force: (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt(),
            mu: mu_max,
        }
    }
}

/// One step's relaxation of the fluid densities toward the summation
/// density of the last evaluation, before the step is checked.
struct Relaxation<'a> {
    on: bool,
    a: f64,
    rho0: f64,
    lattice: f64,
    wsum: &'a [f64],
}

impl<'a> Relaxation<'a> {
    fn new(p: &Params, wsum: &'a [f64], dt: f64) -> Self {
        Relaxation {
            on: p.shifting,
            a: shifting::rate(dt, p.eos.c0, p.h()),
            rho0: p.rho0(),
            lattice: p.lattice_sum,
            wsum,
        }
    }

    fn apply(&self, pool: &rayon::ThreadPool, s: &mut State) {
        if !self.on {
            return;
        }
        pool.install(|| {
            s.drho
                .par_iter_mut()
                .zip(s.kind.par_iter())
                .zip(self.wsum.par_iter())
                .for_each(|((d, &k), &mw)| {
                    if k == Kind::Fluid {
                        *d = shifting::relax(*d, mw, self.lattice, self.rho0, self.a);
                    }
                });
        });
    }
}

/// Maximum over the rates, for the time step.
#[derive(Clone, Copy, Default)]
struct Limits {
    force: f64,
    mu: f64,
}

impl CpuBackend {
    /// `threads` = 0 uses every core. Panics where the thread pool cannot
    /// be built; [`CpuBackend::try_new`] says why instead.
    pub fn new(params: Params, domain: Domain, state: State, threads: usize) -> Self {
        Self::try_new(params, domain, state, threads).unwrap_or_else(|e| panic!("{e}"))
    }

    /// As [`CpuBackend::new`], or why its thread pool cannot be built (the
    /// OS refusing that many threads).
    pub fn try_new(
        params: Params,
        domain: Domain,
        state: State,
        threads: usize,
    ) -> Result<Self, String> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| {
                format!("cannot start {threads} CPU threads ({e}); ask for fewer with --threads")
            })?;
        let threads = pool.current_num_threads();
        let skin = params.skin();
        let grid = Grid::for_run(&params, &domain);
        let slabs = params.slabs(&grid);
        let n = state.len();
        let mirror = state
            .pos
            .iter()
            .zip(&state.kind)
            .map(|(&p, &k)| {
                if k == Kind::Wall {
                    let s = nearest_surface(&domain, p);
                    [2.0 * s[0] - p[0], 2.0 * s[1] - p[1], 2.0 * s[2] - p[2]]
                } else {
                    p
                }
            })
            .collect();
        let mut b = CpuBackend {
            mirror,
            params,
            domain,
            pool,
            threads,
            vel_prev: state.vel.clone(),
            drho_prev: state.drho.clone(),
            state,
            grid,
            acc: vec![[0.0; 3]; n],
            ddrho: vec![0.0; n],
            shift: vec![[0.0; 3]; n],
            wsum: vec![0.0; n],
            slabs,
            wall_v: vec![[0.0; 3]; n],
            pos0: Vec::new(),
            vel0: Vec::new(),
            drho0: Vec::new(),
            verlet_count: 0,
            skin,
            moved: 0.0,
            nbr_start: Vec::new(),
            nbr: Vec::new(),
            active_wall: Vec::new(),
            mirror_start: Vec::new(),
            mirror_nbr: Vec::new(),
            buffers: None,
            dirty: false,
            pressure_stale: true,
        };
        if let (Some(inlet_x), Some(outlet_x), Some(ib), Some(ob)) = (
            b.domain.inlet_x,
            b.domain.outlet_x,
            b.domain.inlet_buffer.as_ref(),
            b.domain.outlet_buffer.as_ref(),
        ) {
            b.buffers = Some(Buffers {
                inlet_x,
                inlet_depth: inlet_x - ib.x.0,
                velocity: b.params.inflow.unwrap_or(0.0),
                outlet_x,
                outlet_end: ob.x.1,
                pressure: b.params.outlet_pressure,
                next_id: b.state.id.iter().max().map_or(0, |m| m + 1),
                counts: Exchange::default(),
            });
        }
        b.sort();
        Ok(b)
    }

    /// Particles created, converted and removed so far (inlet/outlet cases).
    pub fn exchange(&self) -> Option<Exchange> {
        self.buffers.as_ref().map(|b| b.counts)
    }

    /// Role changes at the planes, after a step: inlet buffer → fluid (and a
    /// new buffer particle upstream), fluid → outlet buffer, outlet buffer
    /// past its end → removed.
    fn cross_planes(&mut self) {
        let Some(buf) = self.buffers.as_mut() else {
            return;
        };
        let s = &mut self.state;
        let mut remove = Vec::new();
        let mut created: Vec<[f64; 3]> = Vec::new();
        for i in 0..s.len() {
            let x = s.pos[i][0];
            match s.kind[i] {
                Kind::InletBuffer if x >= buf.inlet_x => {
                    s.kind[i] = Kind::Fluid;
                    buf.counts.entered += 1;
                    let mut p = s.pos[i];
                    p[0] -= buf.inlet_depth;
                    created.push(p);
                }
                Kind::Fluid if x >= buf.outlet_x => {
                    s.kind[i] = Kind::OutletBuffer;
                    buf.counts.left += 1;
                    self.dirty = true;
                }
                Kind::OutletBuffer if x >= buf.outlet_end => remove.push(i),
                _ => {}
            }
        }
        if !created.is_empty() {
            self.dirty = true;
        }
        if !remove.is_empty() {
            buf.counts.removed += remove.len() as u64;
            let mut keep = Vec::with_capacity(s.len() - remove.len());
            let mut r = remove.iter().peekable();
            for i in 0..s.len() {
                if r.peek() == Some(&&i) {
                    r.next();
                } else {
                    keep.push(i as u32);
                }
            }
            self.permute(&keep);
            self.dirty = true;
        }
        let buf = self.buffers.as_mut().unwrap();
        let m0 = self.params.particle_mass;
        let s = &mut self.state;
        for p in created {
            s.pos.push(p);
            s.vel.push([buf.velocity, 0.0, 0.0]);
            s.drho.push(0.0);
            s.mass.push(m0);
            s.kind.push(Kind::InletBuffer);
            s.id.push(buf.next_id);
            s.pressure.push(0.0);
            self.vel_prev.push([buf.velocity, 0.0, 0.0]);
            self.drho_prev.push(0.0);
            self.wall_v.push([0.0; 3]);
            self.mirror.push(p);
            buf.next_id += 1;
            buf.counts.created += 1;
        }
        let n = s.len();
        self.acc.resize(n, [0.0; 3]);
        self.shift.resize(n, [0.0; 3]);
        self.wsum.resize(n, 0.0);
        self.ddrho.resize(n, 0.0);
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The rates at the current state (for comparing backends), by particle.
    pub fn evaluate_rates(&mut self) -> Rates {
        if self.dirty {
            self.dirty = false;
            self.sort();
        }
        self.rates();
        self.pressure_stale = true;
        Rates {
            id: self.state.id.clone(),
            acc: self.acc.clone(),
            ddrho: self.ddrho.clone(),
            shift: self
                .shift
                .iter()
                .zip(&self.wsum)
                .map(|(a, &w)| [a[0], a[1], a[2], w])
                .collect(),
        }
    }

    /// Re-sort every per-particle array by cell.
    fn sort(&mut self) {
        if let Some((x0, x1)) = self.domain.periodic_x {
            let l = x1 - x0;
            for p in &mut self.state.pos {
                if p[0] < x0 || p[0] >= x1 {
                    p[0] = x0 + (p[0] - x0).rem_euclid(l);
                }
            }
        }
        let order = self.grid.sort(&self.state.pos);
        let identity = order.iter().enumerate().all(|(k, &i)| k == i as usize);
        self.moved = 0.0;
        if !identity {
            self.permute(&order);
        }
        self.build_lists();
    }

    /// Neighbour lists from the (freshly sorted) cell grid.
    fn build_lists(&mut self) {
        let r = 2.0 * self.params.h() + self.skin;
        let r2 = r * r;
        let grid = &self.grid;
        let pos = &self.state.pos;
        let kind = &self.state.kind;
        let near = |p: [f64; 3], skip: usize, fluid_only: bool| -> Vec<u32> {
            let mut v = Vec::new();
            grid.for_each_range(p, |range| {
                for j in range {
                    if j == skip || (fluid_only && kind[j] == Kind::Wall) {
                        continue;
                    }
                    let d = grid.separation(p, pos[j]);
                    if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < r2 {
                        v.push(j as u32);
                    }
                }
            });
            v
        };
        let (start, list) = self.pool.install(|| {
            csr((0..pos.len())
                .into_par_iter()
                .map(|i| near(pos[i], i, false))
                .collect())
        });
        self.active_wall = (0..pos.len())
            .map(|w| {
                kind[w] == Kind::Wall
                    && list[start[w] as usize..start[w + 1] as usize]
                        .iter()
                        .any(|&j| kind[j as usize] != Kind::Wall)
            })
            .collect();
        self.nbr_start = start;
        self.nbr = list;
        let noslip = self.params.wall == WallModel::NoSlip;
        let planes = self.buffers.as_ref().map(|b| (b.inlet_x, b.outlet_x));
        if noslip || planes.is_some() {
            let mirror = &self.mirror;
            let active = &self.active_wall;
            let (start, list) = self.pool.install(|| {
                csr((0..pos.len())
                    .into_par_iter()
                    .map(|w| match (kind[w], planes) {
                        (Kind::Wall, _) if noslip && active[w] => near(mirror[w], usize::MAX, true),
                        (Kind::InletBuffer, Some((xi, _))) => {
                            near(plane_mirror(pos[w], xi), usize::MAX, true)
                        }
                        (Kind::OutletBuffer, Some((_, xo))) => {
                            near(plane_mirror(pos[w], xo), usize::MAX, true)
                        }
                        _ => Vec::new(),
                    })
                    .collect())
            });
            self.mirror_start = start;
            self.mirror_nbr = list;
        }
    }

    /// Reorder every per-particle array.
    fn permute(&mut self, order: &[u32]) {
        fn gather<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[u32]) {
            let sorted: Vec<T> = order.par_iter().map(|&i| v[i as usize]).collect();
            *v = sorted;
        }
        let s = &mut self.state;
        gather(&mut s.pos, order);
        gather(&mut s.vel, order);
        gather(&mut s.drho, order);
        gather(&mut s.mass, order);
        gather(&mut s.kind, order);
        gather(&mut s.id, order);
        gather(&mut s.pressure, order);
        gather(&mut self.vel_prev, order);
        gather(&mut self.drho_prev, order);
        gather(&mut self.wall_v, order);
        gather(&mut self.mirror, order);
    }

    /// Pressures, wall extrapolation, then continuity and momentum for every
    /// particle, at the current state. Returns the time-step limits.
    fn rates(&mut self) -> Limits {
        let prm = &self.params;
        let eos = prm.eos;
        let noslip = prm.wall == WallModel::NoSlip;
        let s = &mut self.state;
        // 1. Pressure from the EOS (fluid; DBC walls too).
        s.pressure
            .par_iter_mut()
            .zip(s.drho.par_iter())
            .zip(s.kind.par_iter())
            .for_each(|((p, &d), &k)| {
                if k == Kind::Fluid || (k == Kind::Wall && !noslip) {
                    *p = eos.pressure(d);
                }
            });
        // 2a. Buffers: the inlet imposes the velocity and continues the fluid's
        //     pressure field linearly (fitted at its mirror point across the
        //     plane), so the fluid next to the plane feels the full pressure
        //     gradient (zero gradient halved it there; the density spike at
        //     the wall corners was 0.58% of ρ0 with it, 0.54% linear); the
        //     outlet imposes the pressure and takes the kernel-weighted mean
        //     velocity of the fluid around its mirror point (a linear fit
        //     there overshot at the wall corners, the outlet particles next to
        //     the wall ran backwards into the fluid and a run blew up at
        //     t = 0.78 s).
        if let Some(buf) = &self.buffers {
            let grid = &self.grid;
            let kernel = prm.kernel;
            let dim = prm.dim;
            let rho0 = eos.rho0;
            let r2max = kernel.support() * kernel.support();
            let (pos, vel, drho, mass, kind, pressure) =
                (&s.pos, &s.vel, &s.drho, &s.mass, &s.kind, &s.pressure);
            let (mstart, mlist) = (&self.mirror_start, &self.mirror_nbr);
            let out: Vec<(usize, f64, [f64; 3])> = self.pool.install(|| {
                (0..pos.len())
                    .into_par_iter()
                    .filter(|&b| is_buffer(kind[b]))
                    .map(|b| {
                        let inlet = kind[b] == Kind::InletBuffer;
                        let m =
                            plane_mirror(pos[b], if inlet { buf.inlet_x } else { buf.outlet_x });
                        let mut fit = MirrorFit::default();
                        for &f in &mlist[mstart[b] as usize..mstart[b + 1] as usize] {
                            let f = f as usize;
                            if kind[f] != Kind::Fluid {
                                continue;
                            }
                            let d = grid.separation(pos[f], m);
                            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                            if r2 < r2max {
                                let vol = mass[f] / (rho0 + drho[f]);
                                fit.add(kernel.w(r2.sqrt()) * vol, d, pressure[f], vel[f]);
                            }
                        }
                        // The fluid's pressure field continued linearly to the buffer particle.
                        let off = grid.separation(pos[b], m);
                        if inlet {
                            (b, fit.finish(dim, off).0, [buf.velocity, 0.0, 0.0])
                        } else {
                            (b, buf.pressure, fit.mean_velocity())
                        }
                    })
                    .collect()
            });
            for (b, p, v) in out {
                s.pressure[b] = p;
                s.drho[b] = eos.drho(p);
                s.vel[b] = v;
            }
        }
        // 2b. No-slip walls: pressure and velocity extrapolated from the fluid.
        if noslip {
            let grid = &self.grid;
            let kernel = prm.kernel;
            let dim = prm.dim;
            let rho0 = eos.rho0;
            let r2max = kernel.support() * kernel.support();
            let (pos, vel, drho, mass, pressure) = (&s.pos, &s.vel, &s.drho, &s.mass, &s.pressure);
            let mirror = &self.mirror;
            let (mstart, mlist) = (&self.mirror_start, &self.mirror_nbr);
            let active = &self.active_wall;
            let wall: Vec<(usize, f64, [f64; 3])> = self.pool.install(|| {
                (0..pos.len())
                    .into_par_iter()
                    .filter(|&w| active[w])
                    .map(|w| {
                        let m = mirror[w];
                        let mut fit = MirrorFit::default();
                        {
                            let range = mstart[w] as usize..mstart[w + 1] as usize;
                            for &f in &mlist[range] {
                                let f = f as usize;
                                let d = grid.separation(pos[f], m);
                                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                                if r2 >= r2max {
                                    continue;
                                }
                                let vol = mass[f] / (rho0 + drho[f]);
                                fit.add(kernel.w(r2.sqrt()) * vol, d, pressure[f], vel[f]);
                            }
                        }
                        let off = grid.separation(pos[w], m);
                        let (p, v) = fit.finish(dim, off);
                        (w, p, v)
                    })
                    .collect()
            });
            for (w, p, v) in wall {
                s.pressure[w] = p;
                s.drho[w] = eos.drho(p);
                self.wall_v[w] = v;
            }
        }
        // 3. Density gradients for the diffusion term (fluid over fluid).
        let grad_drho: Vec<[f64; 3]> = if prm.delta > 0.0 {
            let (grid, kernel, dim, rho0) = (&self.grid, prm.kernel, prm.dim, eos.rho0);
            let (pos, drho, mass, kind) = (&s.pos, &s.drho, &s.mass, &s.kind);
            let (start, list) = (&self.nbr_start, &self.nbr);
            let r2max = kernel.support() * kernel.support();
            self.pool.install(|| {
                (0..pos.len())
                    .into_par_iter()
                    .map(|i| {
                        if kind[i] != Kind::Fluid {
                            return [0.0; 3];
                        }
                        let mut g = diffusion::GradientSum::default();
                        for &j in &list[start[i] as usize..start[i + 1] as usize] {
                            let j = j as usize;
                            if kind[j] != Kind::Fluid {
                                continue;
                            }
                            let d = grid.separation(pos[i], pos[j]);
                            let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                            if r2 >= r2max {
                                continue;
                            }
                            let f = kernel.grad_factor(r2.sqrt());
                            let vol = mass[j] / (rho0 + drho[j]);
                            g.add([f * d[0], f * d[1], f * d[2]], d, drho[j] - drho[i], vol);
                        }
                        g.finish(dim)
                    })
                    .collect()
            })
        } else {
            Vec::new()
        };
        // 4. Continuity and momentum, with the per-particle quantities every
        //    neighbour needs gathered once (one division each, not per pair).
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
            noslip,
            pb: prm.background_pressure(),
        };
        let acc = &mut self.acc;
        let ddrho = &mut self.ddrho;
        let shift = &mut self.shift;
        let wsum = &mut self.wsum;
        let dim = prm.dim;
        let lim = self.pool.install(|| {
            acc.par_iter_mut()
                .zip(ddrho.par_iter_mut())
                .zip(shift.par_iter_mut())
                .zip(wsum.par_iter_mut())
                .enumerate()
                .map(|(i, (((acc_i, ddrho_i), shift_i), sum_i))| {
                    if dim == 2 {
                        cx.particle::<2>(i, acc_i, ddrho_i, shift_i, sum_i)
                    } else {
                        cx.particle::<3>(i, acc_i, ddrho_i, shift_i, sum_i)
                    }
                })
                .reduce(Limits::default, |x, y| Limits {
                    force: x.force.max(y.force),
                    mu: x.mu.max(y.mu),
                })
        });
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
        lim
    }

    fn dt(&self, lim: Limits) -> f64 {
        let p = &self.params;
        let verlet = match p.integrator {
            Integrator::Verlet { full_step_every } => Some(full_step_every),
            Integrator::Symplectic => None,
        };
        let visc = timestep::viscous_limit(p.h(), p.nu, verlet);
        timestep::dt(p.cfl, p.h(), p.eos.c0, visc, lim.force, lim.mu)
    }

    /// The first (lowest id) particle that is no longer physical, if any.
    fn check(&self) -> Option<Failure> {
        self.pool
            .install(|| first_failure(&self.state, &self.params, &self.domain))
    }

    fn symplectic(&mut self) -> Result<f64, Failure> {
        let lim = self.rates();
        let dt = self.dt(lim);
        let dbc = self.params.wall == WallModel::Dbc;
        self.pos0.clone_from(&self.state.pos);
        self.vel0.clone_from(&self.state.vel);
        self.drho0.clone_from(&self.state.drho);
        // Predictor: half a step with the rates at n.
        let half = 0.5 * dt;
        {
            let s = &mut self.state;
            let (acc, ddrho) = (&self.acc, &self.ddrho);
            self.pool.install(|| {
                s.pos
                    .par_iter_mut()
                    .zip(s.vel.par_iter_mut())
                    .zip(s.drho.par_iter_mut())
                    .zip(s.kind.par_iter())
                    .enumerate()
                    .for_each(|(i, (((p, v), d), &k))| {
                        if k == Kind::Wall {
                            if dbc {
                                *d += half * ddrho[i];
                            }
                            return;
                        }
                        if is_buffer(k) {
                            // Prescribed motion; density set by the extrapolation.
                            for c in 0..3 {
                                p[c] += half * v[c];
                            }
                            return;
                        }
                        *d += half * ddrho[i];
                        for c in 0..3 {
                            p[c] += half * v[c];
                            v[c] += half * acc[i][c];
                        }
                    });
            });
        }
        // Corrector with the rates at n + ½.
        self.rates();
        let rho0 = self.params.rho0();
        let vmax = {
            let s = &mut self.state;
            let (acc, ddrho, vel0, drho0, shift) =
                (&self.acc, &self.ddrho, &self.vel0, &self.drho0, &self.shift);
            self.pool.install(|| {
                s.pos
                    .par_iter_mut()
                    .zip(s.vel.par_iter_mut())
                    .zip(s.drho.par_iter_mut())
                    .zip(s.kind.par_iter())
                    .enumerate()
                    .map(|(i, (((p, v), d), &k))| {
                        let wall = k == Kind::Wall;
                        if is_buffer(k) {
                            for c in 0..3 {
                                p[c] += half * v[c];
                            }
                            return v.iter().fold(0.0f64, |m, x| m.max(x.abs())) * 3f64.sqrt();
                        }
                        if !wall || dbc {
                            // ρ^{n+1} = ρ^n (2 − ε)/(2 + ε), ε = −(dρ/dt / ρ)^{n+½} dt,
                            // written for the deviation to avoid cancellation.
                            let rho_half = rho0 + *d;
                            let eps = -ddrho[i] / rho_half * dt;
                            let rho_n = rho0 + drho0[i];
                            *d = drho0[i] - rho_n * 2.0 * eps / (2.0 + eps);
                        }
                        if wall {
                            return 0.0;
                        }
                        let mut vm = 0.0f64;
                        for c in 0..3 {
                            v[c] = vel0[i][c] + dt * acc[i][c];
                            p[c] += half * v[c] + half * dt * shift[i][c];
                            vm = vm
                                .max(v[c].abs() + (half * shift[i][c]).abs())
                                .max(vel0[i][c].abs());
                        }
                        vm * 3f64.sqrt()
                    })
                    .reduce(|| 0.0, f64::max)
            })
        };
        self.moved += vmax * dt;
        self.state.time += dt;
        self.state.step += 1;
        Relaxation::new(&self.params, &self.wsum, dt).apply(&self.pool, &mut self.state);
        if let Some(f) = self.check() {
            std::mem::swap(&mut self.state.pos, &mut self.pos0);
            std::mem::swap(&mut self.state.vel, &mut self.vel0);
            std::mem::swap(&mut self.state.drho, &mut self.drho0);
            self.state.time -= dt;
            self.state.step -= 1;
            return Err(f);
        }
        Ok(dt)
    }

    fn verlet(&mut self, full_every: usize) -> Result<f64, Failure> {
        let lim = self.rates();
        let dt = self.dt(lim);
        let dbc = self.params.wall == WallModel::Dbc;
        self.verlet_count += 1;
        let full = self.verlet_count >= full_every;
        if full {
            self.verlet_count = 0;
        }
        let s = &self.state;
        let (acc, ddrho, vel_prev, drho_prev, shift) = (
            &self.acc,
            &self.ddrho,
            &self.vel_prev,
            &self.drho_prev,
            &self.shift,
        );
        // New state into fresh arrays, so a failed step leaves the old one.
        let next: Vec<([f64; 3], [f64; 3], f64, f64)> = self.pool.install(|| {
            (0..s.len())
                .into_par_iter()
                .map(|i| {
                    let (p, v, d) = (s.pos[i], s.vel[i], s.drho[i]);
                    let wall = s.kind[i] == Kind::Wall;
                    if is_buffer(s.kind[i]) {
                        let np = [p[0] + dt * v[0], p[1] + dt * v[1], p[2] + dt * v[2]];
                        return (
                            np,
                            v,
                            d,
                            v.iter().fold(0.0f64, |m, x| m.max(x.abs())) * 3f64.sqrt(),
                        );
                    }
                    let (base_v, base_d, k) = if full {
                        (v, d, dt)
                    } else {
                        (vel_prev[i], drho_prev[i], 2.0 * dt)
                    };
                    let nd = if !wall || dbc {
                        base_d + k * ddrho[i]
                    } else {
                        d
                    };
                    if wall {
                        return (p, v, nd, 0.0);
                    }
                    let mut np = p;
                    let mut nv = v;
                    let mut vm = 0.0f64;
                    for c in 0..3 {
                        np[c] = p[c] + dt * v[c] + 0.5 * dt * dt * (acc[i][c] + shift[i][c]);
                        nv[c] = base_v[c] + k * acc[i][c];
                        vm = vm
                            .max(nv[c].abs())
                            .max(v[c].abs() + (0.5 * dt * (acc[i][c] + shift[i][c])).abs());
                    }
                    (np, nv, nd, vm * 3f64.sqrt())
                })
                .collect()
        });
        let mut trial = self.state.clone();
        let mut vmax = 0.0f64;
        for (i, (p, v, d, vm)) in next.into_iter().enumerate() {
            trial.pos[i] = p;
            trial.vel[i] = v;
            trial.drho[i] = d;
            vmax = vmax.max(vm);
        }
        trial.time += dt;
        trial.step += 1;
        Relaxation::new(&self.params, &self.wsum, dt).apply(&self.pool, &mut trial);
        let old = std::mem::replace(&mut self.state, trial);
        if let Some(f) = self.check() {
            self.state = old;
            return Err(f);
        }
        self.vel_prev = old.vel;
        self.drho_prev = old.drho;
        self.moved += vmax * dt;
        Ok(dt)
    }
}

impl Backend for CpuBackend {
    fn describe(&self) -> String {
        format!("CPU, {} thread(s)", self.threads)
    }

    fn step(&mut self) -> Result<StepInfo, StepError> {
        // Whatever happens (also a failed step, restored), rates() overwrote them.
        self.pressure_stale = true;
        if self.dirty || self.moved > 0.5 * self.skin {
            self.dirty = false;
            self.sort();
        }
        let dt = match self.params.integrator {
            Integrator::Symplectic => self.symplectic()?,
            Integrator::Verlet { full_step_every } => self.verlet(full_step_every)?,
        };
        self.cross_planes();
        Ok(StepInfo { dt })
    }

    fn exchange(&self) -> Option<Exchange> {
        CpuBackend::exchange(self)
    }

    fn time(&self) -> f64 {
        self.state.time
    }

    fn steps(&self) -> u64 {
        self.state.step
    }

    fn state(&mut self) -> &State {
        if !self.pressure_stale {
            return &self.state;
        }
        self.pressure_stale = false;
        let eos = self.params.eos;
        let noslip = self.params.wall == WallModel::NoSlip;
        let s = &mut self.state;
        for i in 0..s.len() {
            if s.kind[i] == Kind::Fluid || (s.kind[i] == Kind::Wall && !noslip) {
                s.pressure[i] = eos.pressure(s.drho[i]);
            }
        }
        &self.state
    }
}

/// Compressed rows from per-particle lists.
fn csr(lists: Vec<Vec<u32>>) -> (Vec<u32>, Vec<u32>) {
    let mut start = Vec::with_capacity(lists.len() + 1);
    let mut total = 0u32;
    start.push(0);
    for l in &lists {
        total += l.len() as u32;
        start.push(total);
    }
    let mut flat = Vec::with_capacity(total as usize);
    for l in lists {
        flat.extend_from_slice(&l);
    }
    (start, flat)
}
