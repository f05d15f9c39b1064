//! Particle-steps per second of the CPU and GPU backends on the paper's
//! resolutions. Run: `cargo bench --bench engine` (CHAN_THREADS to change
//! from 2 threads; CHAN_BACKEND=gpu for the GPU backend on the adapter wgpu
//! finds first, CHAN_BENCH=big for a 3D duct of ≥ 2M particles).
//!
//! Cases: the 2D plates (dp = 2e-5 m) with Verlet + DBC (the configuration
//! DualSPHysics' CPU figure is for) and with the default no-slip walls, and
//! the 3D periodic square duct at dp = 2.98e-5 m (symplectic), and the 3D
//! sudden expansion with its inlet and outlet (CHAN_BENCH=expansion3d; also
//! prints the simulated time a step covers, to size the run to steady state).

use chan::engine::{cpu::CpuBackend, Backend, Params, State};
use chan::gpu::{engine::GpuBackend, Gpu};
use std::time::Instant;

fn case(
    path: &str,
    edit: &dyn Fn(&mut chan::case::Case),
) -> (chan::case::Case, chan::geometry::ParticleSet) {
    let mut c = chan::lang::check::load_case(path).expect("example checks");
    edit(&mut c);
    let set = chan::geometry::build(&c).expect("example builds");
    (c, set)
}

fn bench(
    label: &str,
    c: &chan::case::Case,
    set: &chan::geometry::ParticleSet,
    steps: usize,
    threads: usize,
) {
    let params = Params::new(c, &set.domain);
    let gpu = std::env::var("CHAN_BACKEND").is_ok_and(|b| b == "gpu");
    let mut b: Box<dyn Backend> = if gpu {
        let g = Gpu::new().expect("a GPU adapter");
        Box::new(
            GpuBackend::new(g, params, set.domain.clone(), State::from_particles(set))
                .expect("the case fits the GPU"),
        )
    } else {
        Box::new(CpuBackend::new(
            params,
            set.domain.clone(),
            State::from_particles(set),
            threads,
        ))
    };
    let device = b.describe();
    // Whether the GPU sums walk lists or cells (lists that exceed the
    // device's largest buffer are not built).
    let device = match b.neighbours() {
        Some(how) => format!("{device}, {how}"),
        None => device,
    };
    // Warm-up: the first steps sort and fault in memory.
    for _ in 0..3 {
        b.step().expect("stable");
    }
    let mut best = 0.0f64;
    let mut dt = 0.0;
    for _ in 0..3 {
        let t = Instant::now();
        for _ in 0..steps {
            dt = b.step().expect("stable").dt;
        }
        let rate = set.len() as f64 * steps as f64 / t.elapsed().as_secs_f64();
        best = best.max(rate);
    }
    println!(
        "{label}: {} particles, {device}: {best:.3e} particle-steps/s (best of 3 × {steps} steps), dt = {dt:.3e} s",
        set.len()
    );
}

fn main() {
    let threads: usize = std::env::var("CHAN_THREADS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2);
    let only = std::env::var("CHAN_BENCH").unwrap_or_default();
    use chan::case::{Integrator, WallModel};
    if only.is_empty() || only == "2d" {
        let (c, set) = case("examples/plates2d_periodic.chan", &|c| {
            c.physics.wall = WallModel::Dbc;
            c.time.integrator = Integrator::Verlet {
                full_step_every: 40,
            };
        });
        bench("2D plates, Verlet, DBC", &c, &set, 300, threads);
        let (c, set) = case("examples/plates2d_periodic.chan", &|_| {});
        bench("2D plates, symplectic, no-slip", &c, &set, 300, threads);
    }
    if only.is_empty() || only == "3d" {
        let (c, set) = case("examples/duct3d_periodic.chan", &|_| {});
        bench("3D duct, symplectic, no-slip", &c, &set, 5, threads);
    }
    if only == "big" {
        // The periodic duct made ten times longer: 2.0M particles.
        let (c, set) = case("examples/duct3d_periodic.chan", &|c| {
            c.channel.segments[0].length *= 10.0;
        });
        bench(
            "3D duct ×10 long, symplectic, no-slip",
            &c,
            &set,
            1,
            threads,
        );
    }
    if only == "expansion3d" {
        let (c, set) = case("examples/expansion3d.chan", &|_| {});
        bench("3D sudden expansion, inlet/outlet", &c, &set, 3, threads);
    }
}
