//! The SPH engine: the backend contract (state, step, failures), run parameters,
//! and the backends that advance it (CPU with rayon in `cpu`; the GPU in `crate::gpu`).

pub mod cpu;
pub mod grid;
pub mod params;

pub use params::Params;

use crate::geometry::{Domain, Kind, ParticleSet};
use std::fmt;

/// Particle state in structure-of-arrays form. Densities are carried as the
/// deviation ρ − ρ0 (see `physics::eos`); positions in f64 so that a 1e-9 m
/// step in a 1e-3 m domain is not lost.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct State {
    pub pos: Vec<[f64; 3]>,
    pub vel: Vec<[f64; 3]>,
    pub drho: Vec<f64>,
    pub mass: Vec<f64>,
    pub kind: Vec<Kind>,
    pub id: Vec<u32>,
    /// Pressure, Pa (derived; filled by the backend for outputs).
    pub pressure: Vec<f64>,
    pub time: f64,
    pub step: u64,
}

impl State {
    pub fn from_particles(set: &ParticleSet) -> Self {
        let rho0 = set.domain.rho0;
        State {
            pos: set.pos.clone(),
            vel: set.vel.clone(),
            drho: set.density.iter().map(|r| r - rho0).collect(),
            mass: set.mass.clone(),
            kind: set.kind.clone(),
            id: set.id.clone(),
            pressure: vec![0.0; set.len()],
            time: 0.0,
            step: 0,
        }
    }
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

/// Particles created, converted and removed by the buffers.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Exchange {
    /// New inlet buffer particles.
    pub created: u64,
    /// Inlet buffer → fluid.
    pub entered: u64,
    /// Fluid → outlet buffer.
    pub left: u64,
    /// Outlet buffer particles past the buffer's end.
    pub removed: u64,
}

/// Everything a backend's next step depends on, for a checkpoint: a
/// backend restored from it takes the steps it would have taken (bit for
/// bit on the CPU). Besides the particles, the integrator's memory and the
/// neighbour lists' reference positions: the sums run in list order, and
/// lists rebuilt from other positions would hold (and sum) other pairs.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EngineCheckpoint {
    /// The particles in the backend's (cell-sorted) order.
    pub state: State,
    /// Verlet: velocity and density deviation of the previous step, and
    /// the steps since the last full (non-leapfrog) step.
    pub vel_prev: Vec<[f64; 3]>,
    pub drho_prev: Vec<f64>,
    pub verlet_count: u64,
    /// The positions the neighbour lists were built from (same order);
    /// None when a re-sort is due before the next step.
    pub list_pos: Option<Vec<[f64; 3]>>,
    /// The bound on the distance moved since the lists were built, m.
    pub moved: f64,
    /// No-slip walls: the velocity each wall particle last showed the
    /// viscous term, and its mirror point across the wall surface.
    pub wall_v: Vec<[f64; 3]>,
    pub mirror: Vec<[f64; 3]>,
    /// Inlet/outlet: the id of the next particle created and the counts.
    pub next_id: Option<u32>,
    pub exchange: Option<Exchange>,
}

/// A fluid particle's density may leave ρ0 by this fraction before the run is
/// stopped as blown up (both backends).
pub const DENSITY_LIMIT: f64 = 0.05;
/// A fluid particle this many spacings outside every fluid box has gone
/// through a wall (both backends).
pub const WALL_MARGIN_SPACINGS: f64 = 0.5;

/// Why a step did not complete.
#[derive(Debug, Clone, PartialEq)]
pub enum StepError {
    /// The solution is no longer physical (the state is the last good step).
    Failure(Failure),
    /// The device failed (a GPU lost, out of memory, a mapping refused).
    Device(String),
}

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StepError::Failure(e) => e.fmt(f),
            StepError::Device(e) => write!(f, "the device failed: {e}"),
        }
    }
}

impl From<Failure> for StepError {
    fn from(f: Failure) -> Self {
        StepError::Failure(f)
    }
}

/// Why a run stopped early because the solution is no longer physical.
#[derive(Debug, Clone, PartialEq)]
pub enum FailureReason {
    NotFinite,
    /// ρ/ρ0 − 1 outside ±[`DENSITY_LIMIT`].
    Density(f64),
    /// A fluid particle went through the wall surface (by more than
    /// [`WALL_MARGIN_SPACINGS`] dp).
    InsideWall,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    pub reason: FailureReason,
    pub time: f64,
    pub step: u64,
    pub id: u32,
    pub pos: [f64; 3],
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match &self.reason {
            FailureReason::NotFinite => "a non-finite value (NaN or infinity)".to_string(),
            FailureReason::Density(d) => {
                format!(
                    "a density {:+.2}% off the reference (limit ±{}%)",
                    d * 100.0,
                    crate::io::format::num(DENSITY_LIMIT * 100.0)
                )
            }
            FailureReason::InsideWall => "a fluid particle inside a wall".to_string(),
        };
        write!(
            f,
            "the simulation blew up at t = {:.6e} s, step {}: {what}, particle {} at ({:.6e}, {:.6e}, {:.6e}) m",
            self.time, self.step, self.id, self.pos[0], self.pos[1], self.pos[2]
        )
    }
}

/// What a step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// The step size used, s.
    pub dt: f64,
}

/// The rates of one evaluation, per particle (`id` says which): for
/// comparing backends.
#[derive(Debug, Clone)]
pub struct Rates {
    pub id: Vec<u32>,
    pub acc: Vec<[f64; 3]>,
    pub ddrho: Vec<f64>,
    /// Shifting acceleration xyz and Σⱼ mⱼWᵢⱼ (0 where shifting is off).
    pub shift: Vec<[f64; 4]>,
}

/// A backend advances the state; the time loop, probes and outputs are the
/// same for all backends.
pub trait Backend {
    /// The device it runs on, for the log and the report.
    fn describe(&self) -> String;
    /// Advance one step. On failure the state is left at the last good step.
    fn step(&mut self) -> Result<StepInfo, StepError>;
    /// The current state, with pressures filled in (the GPU backend
    /// downloads it: ask for `time` and `steps` where they are enough).
    fn state(&mut self) -> &State;
    /// Simulated time, s.
    fn time(&self) -> f64;
    /// Steps taken.
    fn steps(&self) -> u64;
    /// How the GPU finds neighbours ("neighbour lists" or "cell walk"), for
    /// benchmarks; None on the CPU (always lists).
    fn neighbours(&self) -> Option<&'static str> {
        None
    }
    /// Probe every this many steps (1: every step). A backend that has to
    /// download the state to probe it asks for fewer samples.
    fn probe_stride(&self) -> u64 {
        1
    }
    /// What the inlet/outlet buffers created, converted and removed.
    fn exchange(&self) -> Option<Exchange> {
        None
    }
    /// Whether [`Backend::checkpoint`] and [`Backend::restore`] work.
    fn checkpoints(&self) -> bool {
        false
    }
    /// Everything the next step depends on, or why this backend cannot
    /// write a checkpoint.
    fn checkpoint(&mut self) -> Result<EngineCheckpoint, String> {
        Err(format!("{} cannot write checkpoints", self.describe()))
    }
    /// Continue from a checkpoint of this case (its particles' count and
    /// kinds are the caller's to have checked), or why not.
    fn restore(&mut self, c: EngineCheckpoint) -> Result<(), String> {
        let _ = c;
        Err(format!(
            "{} cannot resume from a checkpoint",
            self.describe()
        ))
    }
}

/// The first (lowest id) particle of `s` that is no longer physical, if any:
/// a non-finite value, a fluid (or DBC wall) density off by more than 5%, or
/// fluid through a wall. Every backend names its failures with this.
pub fn first_failure(s: &State, params: &Params, domain: &Domain) -> Option<Failure> {
    use rayon::prelude::*;
    let rho0 = params.rho0();
    let margin = params.wall_margin();
    // Buffers and no-slip walls hold densities extrapolated from the
    // fluid's (an impulsive start's pressure wave, linearly continued,
    // can pass 5% there); the fluid's own check catches what matters.
    let noslip = params.wall == crate::case::WallModel::NoSlip;
    let derived = |k: Kind| {
        matches!(k, Kind::InletBuffer | Kind::OutletBuffer) || (noslip && k == Kind::Wall)
    };
    let bad = (0..s.len())
        .into_par_iter()
        .filter_map(|i| {
            let p = s.pos[i];
            let v = s.vel[i];
            let finite = p.iter().chain(v.iter()).all(|x| x.is_finite()) && s.drho[i].is_finite();
            let reason = if !finite {
                FailureReason::NotFinite
            } else if (s.drho[i] / rho0).abs() > DENSITY_LIMIT && !derived(s.kind[i]) {
                FailureReason::Density(s.drho[i] / rho0)
            } else if s.kind[i] == Kind::Fluid && inside_wall(domain, p, margin) {
                FailureReason::InsideWall
            } else {
                return None;
            };
            Some((s.id[i], reason, p))
        })
        .min_by_key(|(id, _, _)| *id);
    bad.map(|(id, reason, pos)| Failure {
        reason,
        time: s.time,
        step: s.step,
        id,
        pos,
    })
}

/// Whether a mobile particle at `p` has gone through a wall: outside every
/// fluid box of the domain by more than `margin`.
pub fn inside_wall(domain: &Domain, p: [f64; 3], margin: f64) -> bool {
    let x = domain.wrap_x(p[0]);
    !domain.regions().any(|r| {
        x >= r.x.0 - margin
            && x <= r.x.1 + margin
            && p[1] >= r.y.0 - margin
            && p[1] <= r.y.1 + margin
            && (domain.dim == 2 || (p[2] >= r.z.0 - margin && p[2] <= r.z.1 + margin))
    })
}

/// The point of the fluid region's surface nearest to `p` (a wall particle
/// outside it): the closest point of the nearest fluid box.
pub fn nearest_surface(domain: &Domain, p: [f64; 3]) -> [f64; 3] {
    let mut best = (f64::INFINITY, p);
    for r in domain.regions() {
        let q = [
            p[0].clamp(r.x.0, r.x.1),
            p[1].clamp(r.y.0, r.y.1),
            if domain.dim == 2 {
                p[2]
            } else {
                p[2].clamp(r.z.0, r.z.1)
            },
        ];
        let d2: f64 = (0..3).map(|a| (p[a] - q[a]).powi(2)).sum();
        if d2 < best.0 {
            best = (d2, q);
        }
    }
    best.1
}
