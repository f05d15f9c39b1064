//! The CPU backend: every stage of a step parallel over particles with rayon.
//!
//! Each particle sums over its neighbours in a fixed order (the cell-sorted
//! order), and the only reductions are max/min, so the result is
//! bit-identical for the same input whatever the number of threads.
//!
//! A step runs the stages the GPU backend dispatches, under the same names:
//! `lists` when the particles are re-sorted (module `lists`), then per rate
//! evaluation `eos`, `buffer_fits`, `wall_fits`, `gradients` (module
//! `stages`) and `interaction` (module `interaction`); module `integrate`
//! steps with the rates, module `buffers` changes the roles at the inlet
//! and outlet planes. Every sum over neighbours starts from gathered pairs:
//! module `near`'s for one point, module `clusters`' for four fluid
//! particles side by side (the pair loop and the density gradients); module
//! `timing` keeps the wall time of each stage.

mod buffers;
mod checkpoint;
mod clusters;
mod integrate;
mod interaction;
mod lists;
mod near;
mod stages;
mod timing;

use super::grid::Grid;
use super::{
    nearest_surface, Backend, EngineCheckpoint, Exchange, Params, Rates, State, StepError, StepInfo,
};
use crate::case::Integrator;
use crate::geometry::{Domain, Kind};
use crate::physics::shifting;
use buffers::Buffers;
pub use timing::StageTimes;
use timing::Stopwatch;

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
    /// The positions at the last sort, which the lists were built from (a
    /// checkpoint rebuilds the same lists from them).
    list_pos: Vec<[f64; 3]>,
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
    /// The fluid in clusters of four for the pair loop, with the union of
    /// their lists (module `clusters`).
    clusters: clusters::Clusters,
    /// Inlet/outlet buffers, when the case has them.
    buffers: Option<Buffers>,
    /// A role change created or removed particles: re-sort before the next step.
    dirty: bool,
    /// Pressures in `state` are from before the last step: `state()`
    /// refreshes them once (the time loop asks for the state several times a
    /// step).
    pressure_stale: bool,
    /// Rate evaluations so far (benchmarks: evaluations per step). Not in
    /// a checkpoint: it changes nothing the run computes.
    evaluations: u64,
    /// Wall time by stage (benchmarks); not in a checkpoint either.
    times: StageTimes,
}

/// The pair work of one rate evaluation, from the current lists
/// ([`CpuBackend::pair_counts`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PairCounts {
    /// Fluid particles (the ones whose sums the pair loop does).
    pub fluid: u64,
    /// Their list entries (neighbours within 2h + skin at the last sort).
    pub listed: u64,
    /// Of those, the ones within the support 2h now: the pairs the loop
    /// computes, each counted from the side of the fluid particle.
    pub within: u64,
    /// Fluid particles listed around the no-slip walls' mirror points and
    /// the buffers' mirrors (the wall fits' sums).
    pub fits: u64,
    /// Fluid particles in the pair loop's clusters of four, and the
    /// entries of their clusters' lists (each tested in four lanes).
    pub clustered: u64,
    pub cluster_entries: u64,
}

/// Maximum over the rates, for the time step.
#[derive(Clone, Copy, Default)]
struct Limits {
    force: f64,
    mu: f64,
}

impl Limits {
    /// Each limit's larger (they are ≥ 0).
    fn max(self, o: Limits) -> Limits {
        Limits {
            force: self.force.max(o.force),
            mu: self.mu.max(o.mu),
        }
    }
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
            list_pos: Vec::new(),
            nbr_start: Vec::new(),
            nbr: Vec::new(),
            active_wall: Vec::new(),
            mirror_start: Vec::new(),
            mirror_nbr: Vec::new(),
            clusters: clusters::Clusters::default(),
            buffers: None,
            dirty: false,
            pressure_stale: true,
            evaluations: 0,
            times: StageTimes::default(),
        };
        b.buffers = Buffers::new(&b.domain, &b.params, &b.state);
        b.sort();
        Ok(b)
    }

    /// Particles created, converted and removed so far (inlet/outlet cases).
    pub fn exchange(&self) -> Option<Exchange> {
        self.buffers.as_ref().map(|b| b.counts)
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Rate evaluations since the backend was made.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// Wall time spent in each stage since the backend was made.
    pub fn stage_times(&self) -> &StageTimes {
        &self.times
    }

    /// What one rate evaluation's pair loops walk, at the current positions.
    pub fn pair_counts(&self) -> PairCounts {
        let s = &self.state;
        let fluid: Vec<usize> = (0..s.len()).filter(|&i| s.kind[i] == Kind::Fluid).collect();
        let mut c = PairCounts {
            fluid: fluid.len() as u64,
            listed: 0,
            within: 0,
            fits: self.mirror_nbr.len() as u64,
            clustered: 4 * self.clusters.members.len() as u64,
            cluster_entries: self.clusters.entries() as u64,
        };
        // The pair loop's own gather, so the count is what it computes.
        let mut near = near::Near::default();
        for &i in &fluid {
            let list = &self.nbr[self.nbr_start[i] as usize..self.nbr_start[i + 1] as usize];
            c.listed += list.len() as u64;
            near.gather::<3>(
                &self.grid,
                &self.params.kernel,
                &s.pos,
                s.pos[i],
                list,
                |_| true,
            );
            c.within += near.len() as u64;
        }
        c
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

    /// The rates at the current state, stage by stage (the GPU's order):
    /// pressures, the buffers' and no-slip walls' fits to the fluid, the
    /// density gradients, continuity and momentum, and the shift's mean
    /// removed. Returns the time-step limits.
    fn rates(&mut self) -> Limits {
        self.evaluations += 1;
        let mut t = Stopwatch::start();
        self.eos();
        self.times.eos += t.lap();
        self.buffer_fits();
        self.times.buffer_fits += t.lap();
        self.wall_fits();
        self.times.wall_fits += t.lap();
        let grad_drho = self.gradients();
        self.times.gradients += t.lap();
        let lim = self.interaction(&grad_drho);
        self.times.interaction += t.lap();
        self.slab_remove();
        self.times.slab_remove += t.lap();
        lim
    }
}

impl Backend for CpuBackend {
    fn describe(&self) -> String {
        format!("CPU, {} thread(s)", self.threads)
    }

    fn step(&mut self) -> Result<StepInfo, StepError> {
        // Whatever happens (also a failed step, restored), rates() overwrote them.
        self.pressure_stale = true;
        let mut t = Stopwatch::start();
        if self.dirty || self.moved > 0.5 * self.skin {
            self.dirty = false;
            self.sort();
            self.times.sorts += 1;
        }
        self.times.sort += t.lap();
        let rates = self.times.rates();
        let dt = match self.params.integrator {
            Integrator::Symplectic => self.symplectic()?,
            Integrator::Verlet { full_step_every } => self.verlet(full_step_every)?,
        };
        // What the step spent outside the rates: integration and its check.
        self.times.integrate += t.lap().saturating_sub(self.times.rates() - rates);
        self.cross_planes();
        self.times.cross_planes += t.lap();
        self.times.steps += 1;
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
        if self.pressure_stale {
            self.pressure_stale = false;
            self.eos();
        }
        &self.state
    }

    fn checkpoints(&self) -> bool {
        true
    }

    fn checkpoint(&mut self) -> Result<EngineCheckpoint, String> {
        Ok(CpuBackend::checkpoint(self))
    }

    fn restore(&mut self, c: EngineCheckpoint) -> Result<(), String> {
        CpuBackend::restore(self, c)
    }
}

/// Particles a parallel task takes at a time: a task's scratch (`Near`,
/// `Lanes`) is set up, and moved by rayon's folders, once per chunk, not
/// per particle (per particle, those moves were 4–5% of a 2D inlet/outlet
/// step).
const CHUNK: usize = 128;

/// The pair loop takes the fluid in clusters of four (module `clusters`);
/// `CHAN_NO_CLUSTERS=1` runs every particle over its own list instead (the
/// same bits, for comparing the two).
fn use_clusters() -> bool {
    static CLUSTERS: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *CLUSTERS.get_or_init(|| std::env::var_os("CHAN_NO_CLUSTERS").is_none())
}

/// Whether the neighbour sums run their AVX2 builds (the pair loop's, the
/// mirror fits'): where the CPU has AVX2 and `CHAN_NO_AVX2` is not set
/// (which runs the baseline builds, to check that the two give the same
/// bits, or to rule the builds out of a problem).
#[cfg(target_arch = "x86_64")]
fn use_avx2() -> bool {
    static AVX2: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVX2.get_or_init(|| {
        std::env::var_os("CHAN_NO_AVX2").is_none() && std::arch::is_x86_feature_detected!("avx2")
    })
}
