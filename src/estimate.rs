//! Size and cost of a run, known before anything is built: the particle
//! total (from [`geometry::plan`], the lattice rule the build uses), the
//! memory the CPU engine will need, the expected number of time steps and
//! of VTK frames, and the memory the machine has.

use crate::case::{Case, Integrator};
use crate::geometry::{KindCounts, Plan};
use crate::physics::timestep;

/// Bytes per particle of a CPU run (peak resident memory of `chan run`:
/// the particle set, the engine's state and scratch arrays, its neighbour
/// and wall-mirror lists), as `A + B·n` with n the lattice sites inside the
/// kernel support, π(2h/dp)² in 2D and 4π/3·(2h/dp)³ in 3D. Measured with
/// `/usr/bin/time -f %M chan run --backend cpu --threads 1` on periodic
/// plates (gap 0.985 mm, dp 2e-5 m, 124,440 and 497,760 particles,
/// smoothing 1.0 and 1.5) and ducts (square 0.985 mm, dp 2.98e-5 m,
/// 245,025 and 980,100 / 490,050 particles, smoothing 1.0 and 1.3), the
/// difference between the two sizes over the difference in particles:
/// 2D 619 and 772 B at n = 25.1 and 56.5, 3D 2016 and 4004 B at n = 174
/// and 383.
const BYTES_2D: (f64, f64) = (497.0, 4.87);
const BYTES_3D: (f64, f64) = (355.0, 9.54);

/// Steps above which a run gets a warning.
pub const MANY_STEPS: f64 = 1e7;
/// Frames above which a run gets a warning.
pub const MANY_FRAMES: f64 = 1000.0;

/// The memory of this machine, bytes.
#[derive(Debug, Clone)]
pub struct Memory {
    pub total: u64,
    pub available: u64,
    /// Where the figures come from, for messages: "this machine" or the
    /// fallback's reason.
    pub source: &'static str,
}

/// Assumed where /proc/meminfo cannot be read: 16 GiB.
pub const FALLBACK_MEMORY: u64 = 16 << 30;

/// MemTotal and MemAvailable from /proc/meminfo, read once per process
/// (a check of many cases, or the fuzzer, reads it once); elsewhere
/// [`FALLBACK_MEMORY`] for both.
pub fn machine_memory() -> Memory {
    static MEMORY: std::sync::OnceLock<Memory> = std::sync::OnceLock::new();
    MEMORY.get_or_init(read_memory).clone()
}

fn read_memory() -> Memory {
    let read = || -> Option<(u64, u64)> {
        let text = std::fs::read_to_string("/proc/meminfo").ok()?;
        let field = |name: &str| -> Option<u64> {
            let line = text.lines().find(|l| l.starts_with(name))?;
            let kb: u64 = line[name.len()..]
                .trim()
                .trim_end_matches("kB")
                .trim()
                .parse()
                .ok()?;
            Some(kb * 1024)
        };
        let total = field("MemTotal:")?;
        Some((total, field("MemAvailable:").unwrap_or(total)))
    };
    match read() {
        Some((total, available)) => Memory {
            total,
            available,
            source: "this machine",
        },
        None => Memory {
            total: FALLBACK_MEMORY,
            available: FALLBACK_MEMORY,
            source: "a machine without /proc/meminfo (assumed)",
        },
    }
}

/// A byte count for a person: `1.23 GB` (powers of 1000).
pub fn bytes(b: f64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut v = b;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < units.len() {
        v /= 1000.0;
        u += 1;
    }
    format!("{} {}", crate::io::format::sig(v, 3), units[u])
}

/// The volume of the kernel support of radius `support` (in dp) in lattice
/// cells, π r² or 4π/3 r³: about the neighbours a particle has (counted
/// exactly by [`crate::lang::check::plausible::neighbours`]), and the variable of the
/// memory model above.
pub fn support_cells(support: f64, dim: usize) -> f64 {
    if dim == 2 {
        std::f64::consts::PI * support * support
    } else {
        4.0 / 3.0 * std::f64::consts::PI * support.powi(3)
    }
}

/// Bytes per particle of a CPU run of this case.
pub fn bytes_per_particle(case: &Case) -> f64 {
    let (a, b) = if case.dim == 2 { BYTES_2D } else { BYTES_3D };
    a + b * support_cells(case.support() / case.particles.spacing, case.dim)
}

/// What limits the time step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepLimit {
    /// 0.125 h²/ν (or Verlet's tighter limit).
    Viscous,
    /// CFL·h/c0.
    Acoustic,
    /// CFL·√(h/|g|).
    Force,
}

/// The size and cost of running a case.
#[derive(Debug, Clone)]
pub struct Estimate {
    pub particles: KindCounts,
    /// Peak memory of a CPU run, bytes.
    pub bytes: f64,
    /// The time step at the start, s (the engine's rule with the body
    /// force and no flow yet).
    pub dt: f64,
    pub limit: StepLimit,
    /// end / dt: the steps to the end time (a steady stop may end sooner).
    pub steps: f64,
    /// VTK frames to the end time (the initial one included); None: off.
    pub frames: Option<f64>,
}

/// The time step a run starts with and what sets it: the engine's own
/// parameters and step rule, at rest (the body force is the only force).
pub fn start_step(case: &Case) -> (f64, StepLimit) {
    let (h, c0, cfl) = (
        case.smoothing_length(),
        crate::numerics::sound_speed(case).c0,
        case.time.cfl,
    );
    let verlet = match case.time.integrator {
        Integrator::Verlet { full_step_every } => Some(full_step_every),
        Integrator::Symplectic => None,
    };
    let visc = timestep::viscous_limit(h, case.fluid.viscosity, verlet);
    let g = case.body_force.abs();
    let dt = timestep::dt(cfl, h, c0, visc, g, 0.0);
    let acoustic = timestep::dt(cfl, h, c0, f64::INFINITY, 0.0, 0.0);
    let limit = if dt >= visc {
        StepLimit::Viscous
    } else if dt >= acoustic {
        StepLimit::Acoustic
    } else {
        StepLimit::Force
    };
    (dt, limit)
}

/// The estimate for a case and its plan.
pub fn estimate(case: &Case, plan: &Plan) -> Estimate {
    let particles = plan.counts;
    let total = particles.total() as f64;
    let (dt, limit) = start_step(case);
    let end = case.time.end;
    let frames = case
        .output
        .vtk_every
        .map(|every| 1.0 + (end / every * (1.0 - 1e-12)).ceil());
    Estimate {
        particles,
        bytes: total * bytes_per_particle(case),
        dt,
        limit,
        steps: (end / dt).ceil(),
        frames,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_counts_read_as_a_person_writes_them() {
        assert_eq!(bytes(512.0), "512 B");
        assert_eq!(bytes(70.4e9), "70.4 GB");
        assert_eq!(bytes(1.5e6), "1.5 MB");
    }

    #[test]
    fn this_machine_has_some_memory() {
        let m = machine_memory();
        assert!(m.total > 0 && m.available <= m.total, "{m:?}");
    }
}
