//! The engines' throughput on the paper's cases. Run: `cargo bench --bench
//! engine` (CHAN_THREADS to change from 2 threads; CHAN_BACKEND=gpu for the
//! GPU backend on the adapter wgpu finds first; CHAN_BENCH to pick cases).
//!
//! Per case it prints the particles, the pair work of one rate evaluation
//! (pairs within the support 2h per fluid particle, counted from the fluid
//! side, and the neighbour-list entries they come from), the evaluations per
//! step, particle-steps/s, pairs/s per core (pairs within 2h × evaluations ×
//! steps over the time and the threads) and, on x86-64, the time-stamp
//! counter's cycles per pair per core (the TSC runs at the nominal clock, not
//! the boosted one), then the step's wall time by stage and the pair loop's
//! clusters of four (the fluid in them, their list entries, the share of
//! the lanes tested that are pairs). The GPU backend
//! prints particle-steps/s, evaluations per step and pairs/s (its pairs
//! counted by the CPU backend's lists for the same particles).
//!
//! Cases (CHAN_BENCH): `2d` the 2D plates at 49 across (dp = 2e-5 m) with
//! Verlet + DBC (the configuration DualSPHysics' CPU figure is for) and
//! with the default symplectic no-slip walls; `3d` the 3D periodic square
//! duct at 33 across (dp = 2.98e-5 m, the paper's) and at 15 across
//! (`duct15` that one alone);
//! `expansion3d` the 3D sudden expansion with its inlet and outlet at 10
//! across (the validation's spacing; also prints the simulated time a step
//! covers, to size a run); `big` the 33-across duct ten times longer (2M
//! particles); `case:FILE` any case file as written (e.g.
//! `case:examples/expansion2d.chan`, 200 steps a round). No CHAN_BENCH runs
//! `2d` and `3d`. CHAN_BENCH_ROUNDS sets the
//! timed rounds (default 3; the best is kept) and CHAN_BENCH_STEPS the steps
//! per round (default the case's).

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

/// The case at spacing dp, its module kept whole as validation does.
fn at_spacing(path: &str, dp: f64) -> (chan::case::Case, chan::geometry::ParticleSet) {
    let c = chan::lang::check::load_case(path).expect("example checks");
    let (c, _) = chan::geometry::at_spacing(&c, dp);
    let set = chan::geometry::build(&c).expect("example builds");
    (c, set)
}

/// The time-stamp counter, where the CPU has one.
fn cycles() -> Option<u64> {
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: RDTSC exists on every x86-64 CPU and has no side effects.
        Some(unsafe { core::arch::x86_64::_rdtsc() })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        None
    }
}

fn bench(
    label: &str,
    c: &chan::case::Case,
    set: &chan::geometry::ParticleSet,
    steps: usize,
    threads: usize,
) {
    let steps = steps_or(steps);
    let params = Params::new(c, &set.domain);
    let gpu = std::env::var("CHAN_BACKEND").is_ok_and(|b| b == "gpu");
    if gpu {
        let g = Gpu::new().expect("a GPU adapter");
        let mut b = GpuBackend::new(g, params, set.domain.clone(), State::from_particles(set))
            .expect("the case fits the GPU");
        let device = b.describe();
        // Whether the GPU sums walk lists or cells (lists that exceed the
        // device's largest buffer are not built).
        let device = match b.neighbours() {
            Some(how) => format!("{device}, {how}"),
            None => device,
        };
        let (e0, s0) = (b.evaluations(), b.steps());
        let (best, dt) = time(&mut b, set.len(), steps);
        let per_step = (b.evaluations() - e0) as f64 / (b.steps() - s0) as f64;
        // The pairs the GPU's sums compute are those inside 2h of each
        // fluid particle, whether it walks lists or cells: the CPU
        // backend's lists count them for the same particles.
        let cpu = CpuBackend::new(
            Params::new(c, &set.domain),
            set.domain.clone(),
            State::from_particles(set),
            1,
        );
        let pairs = cpu.pair_counts();
        let pair_rate = best / set.len() as f64 * pairs.within as f64 * per_step;
        println!(
            "{label}: {} particles, {device}: {best:.3e} particle-steps/s (best of {} × {steps} \
             steps), {per_step:.2} evaluations per step, {pair_rate:.3e} pairs/s (pairs within \
             2h, from the fluid side, at the start), dt = {dt:.3e} s",
            set.len(),
            rounds(),
        );
        return;
    }
    let mut b = CpuBackend::new(
        params,
        set.domain.clone(),
        State::from_particles(set),
        threads,
    );
    let device = b.describe();
    let e0 = b.evaluations();
    let (s0, t0, c0) = (b.steps(), Instant::now(), cycles());
    let (best, dt) = time(&mut b, set.len(), steps);
    let (wall, ticks) = (t0.elapsed().as_secs_f64(), cycles().zip(c0));
    let per_step = (b.evaluations() - e0) as f64 / (b.steps() - s0) as f64;
    let pairs = b.pair_counts();
    let fluid = pairs.fluid.max(1) as f64;
    let pair_rate = best / set.len() as f64 * pairs.within as f64 * per_step / threads as f64;
    // The TSC's rate over the whole timing, per pair per core.
    let cpp = ticks
        .map(|(b, a)| (b - a) as f64 / wall / pair_rate)
        .map_or(String::new(), |c| format!(", {c:.0} TSC cycles per pair"));
    println!(
        "{label}: {} particles ({} fluid), {device}: {:.1} pairs within 2h per fluid particle \
         ({:.1} listed), {:.1} wall-fit neighbours per fluid particle, {per_step:.2} evaluations \
         per step; {best:.3e} particle-steps/s (best of {} × {steps} steps), {pair_rate:.3e} \
         pairs/s per core{cpp}; dt = {dt:.3e} s",
        set.len(),
        pairs.fluid,
        pairs.within as f64 / fluid,
        pairs.listed as f64 / fluid,
        pairs.fits as f64 / fluid,
        rounds(),
    );
    println!("  time by stage: {}", b.stage_times().breakdown());
    if pairs.clustered > 0 {
        println!(
            "  clusters of four: {:.1}% of the fluid, {:.1} list entries per clustered particle \
             (lanes that are a pair: {:.0}%)",
            100.0 * pairs.clustered as f64 / fluid,
            4.0 * pairs.cluster_entries as f64 / pairs.clustered as f64,
            100.0 * pairs.within as f64 / fluid * pairs.clustered as f64
                / (4.0 * pairs.cluster_entries as f64),
        );
    }
}

/// The timed rounds per case: CHAN_BENCH_ROUNDS, default 3 (more where
/// the machine's speed wanders, since the best round is what is kept).
fn rounds() -> usize {
    std::env::var("CHAN_BENCH_ROUNDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3)
}

/// The steps per round: CHAN_BENCH_STEPS, else the case's own.
fn steps_or(steps: usize) -> usize {
    std::env::var("CHAN_BENCH_STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(steps)
}

/// Best particle-steps/s over `rounds()` × `steps` steps, after 3 warm-up
/// steps (the first sort and faulting in memory), and the last dt.
fn time(b: &mut dyn Backend, n: usize, steps: usize) -> (f64, f64) {
    for _ in 0..3 {
        b.step().expect("stable");
    }
    let mut best = 0.0f64;
    let mut dt = 0.0;
    for _ in 0..rounds() {
        let t = Instant::now();
        for _ in 0..steps {
            dt = b.step().expect("stable").dt;
        }
        best = best.max(n as f64 * steps as f64 / t.elapsed().as_secs_f64());
    }
    (best, dt)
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
        bench("2D plates 49 across, Verlet, DBC", &c, &set, 300, threads);
        let (c, set) = case("examples/plates2d_periodic.chan", &|_| {});
        bench(
            "2D plates 49 across, symplectic, no-slip",
            &c,
            &set,
            300,
            threads,
        );
    }
    if only.is_empty() || only == "3d" {
        let (c, set) = case("examples/duct3d_periodic.chan", &|_| {});
        bench(
            "3D duct 33 across, symplectic, no-slip",
            &c,
            &set,
            5,
            threads,
        );
    }
    if only.is_empty() || only == "3d" || only == "duct15" {
        let (c, set) = at_spacing("examples/duct3d_periodic.chan", 6.567e-5);
        bench(
            "3D duct 15 across, symplectic, no-slip",
            &c,
            &set,
            40,
            threads,
        );
    }
    if only == "big" {
        // The periodic duct made ten times longer: 2.0M particles.
        let (c, set) = case("examples/duct3d_periodic.chan", &|c| {
            c.channel.segments[0].length *= 10.0;
        });
        bench(
            "3D duct 33 across ×10 long, symplectic, no-slip",
            &c,
            &set,
            1,
            threads,
        );
    }
    if let Some(path) = only.strip_prefix("case:") {
        let (c, set) = case(path, &|_| {});
        bench(path, &c, &set, 200, threads);
    }
    if only == "expansion3d" {
        let (c, set) = at_spacing("examples/expansion3d.chan", 4.925e-5);
        bench(
            "3D sudden expansion 10 across, inlet/outlet",
            &c,
            &set,
            5,
            threads,
        );
    }
}
