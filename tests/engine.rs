//! The engine against analytic solutions, at CI-sized resolutions: the CPU
//! backend, and the GPU backend (`gpu_*`) with the same tolerances on
//! whatever adapter wgpu finds (CI: lavapipe; skipped without an adapter
//! unless CHAN_REQUIRE_GPU is set, as `.ci/run` does).

mod support;
use chan::analytic::{Duct, Plates};
use chan::case::{Axis, Case};
use chan::engine::{cpu::CpuBackend, Backend, Params, State};
use chan::geometry::{self, Kind, ParticleSet};
use chan::gpu::{engine::GpuBackend, Gpu};
use chan::run::probes::{self, ProfileProbe};
use chan::run::Outcome;
use support::checked_case as case;

const GAP: f64 = 0.985e-3;
const NU: f64 = 1e-6;

/// 2D plates, `n` particles across the 0.985 mm gap, `cols` columns long.
fn plates(n: usize, cols: usize, g: f64, extra: &str) -> Case {
    let dp = GAP / n as f64;
    case(&format!(
        "case plates\ndimensions 2\nfluid {{ density 1000 kg/m3 viscosity {NU} m2/s }}\n\
         channel {{ segment {{ length {} m gap {GAP} m }} walls 4 layers }}\nperiodic\nforce {g} m/s2\n\
         particles {{ spacing {dp} m }}\n{extra}\n",
        dp * cols as f64
    ))
}

fn backend(c: &Case, threads: usize) -> (CpuBackend, chan::geometry::ParticleSet) {
    let set = geometry::build(c).expect("builds");
    let b = CpuBackend::new(
        Params::new(c, &set.domain),
        set.domain.clone(),
        State::from_particles(&set),
        threads,
    );
    (b, set)
}

fn run_to(b: &mut dyn Backend, t: f64) {
    while b.time() < t {
        b.step().unwrap_or_else(|f| panic!("{f}"));
    }
}

#[derive(Clone, Copy, PartialEq)]
enum On {
    Cpu,
    Gpu,
}

/// A backend for a state: None where the GPU tests skip.
fn on(which: On, c: &Case, d: &chan::geometry::Domain, state: State) -> Option<Box<dyn Backend>> {
    Some(match which {
        On::Cpu => Box::new(CpuBackend::new(Params::new(c, d), d.clone(), state, 0)),
        On::Gpu => {
            let g = match Gpu::new() {
                Ok(g) => g,
                Err(e) if std::env::var_os("CHAN_REQUIRE_GPU").is_some() => panic!("{e}"),
                Err(e) => {
                    eprintln!("GPU test skipped: {e}");
                    return None;
                }
            };
            Box::new(GpuBackend::new(g, Params::new(c, d), d.clone(), state).expect("GPU backend"))
        }
    })
}

fn built(which: On, c: &Case) -> Option<(Box<dyn Backend>, ParticleSet)> {
    let set = geometry::build(c).expect("builds");
    let b = on(which, c, &set.domain, State::from_particles(&set))?;
    Some((b, set))
}

/// Start-up (Morris et al. 1997) and steady state of 2D Poiseuille flow with
/// the default (no-slip) walls, 20 particles across.
#[test]
fn plates_startup_and_steady_state() {
    plates_startup(On::Cpu);
}

#[test]
fn gpu_plates_startup_and_steady_state() {
    plates_startup(On::Gpu);
}

fn plates_startup(which: On) {
    let g = 1e-3;
    let c = plates(20, 30, g, "time { integrator symplectic end 2 s }");
    let Some((mut b, set)) = built(which, &c) else {
        return;
    };
    let b = b.as_mut();
    let d = &set.domain;
    let an = Plates {
        gap: GAP,
        g,
        nu: NU,
    };
    let y0 = d.segments[0].y.0;
    for t_check in [0.02, 0.05, 0.2] {
        run_to(b, t_check);
        let t = b.time();
        // Every column is a sample of the same profile: average them all.
        let mut probe = ProfileProbe::new(d, 0.0, Axis::Y, None);
        for k in 0..30 {
            probe.x = d.segments[0].x.0 + (k as f64 + 0.5) * d.dp;
            probe.sample(d, b.state(), 1.0);
        }
        let p = probe.take(d);
        assert_eq!(p.coord.len(), 20);
        let err = p
            .coord
            .iter()
            .zip(&p.u)
            .map(|(y, u)| (u - an.u_startup(y - y0, t)).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{}: t = {t:.3} s: max error {:.3}% of u_max",
            b.describe(),
            100.0 * err / an.u_max()
        );
        assert!(
            err < 0.02 * an.u_max(),
            "t = {t}: max error {:.3}% of u_max",
            100.0 * err / an.u_max()
        );
    }
    run_to(b, 1.5);
    let s = b.state();
    let mut probe = ProfileProbe::new(d, d.segments[0].x.0 + 0.5 * d.dp, Axis::Y, None);
    probe.sample(d, s, 1.0);
    let p = probe.take(d);
    // The bins nearest the centre are half a spacing off it.
    let umax = p.u.iter().cloned().fold(0.0, f64::max);
    let centre = p.coord.iter().map(|y| an.u(y - y0)).fold(0.0, f64::max);
    assert!(
        (umax / centre - 1.0).abs() < 0.01,
        "u_max {umax} vs {centre}"
    );
    let q = probes::flow_rate(d, s, d.segments[0].x.0 + 10.5 * d.dp);
    let v = q / GAP;
    let dh = 2.0 * GAP;
    let f_re = 2.0 * g * dh * dh / (v * NU);
    eprintln!(
        "{}: u_max/analytic − 1 = {:+.3}%, f·Re = {f_re:.2}",
        b.describe(),
        100.0 * (umax / centre - 1.0)
    );
    assert!((f_re / 96.0 - 1.0).abs() < 0.015, "f·Re = {f_re}");
}

/// 3D square duct: flow rate against eq. (15b) and f·Re. The error is second
/// order in dp with a large constant (measured +6.2%, +3.4%, +2.2% at 12,
/// 16, 20 across), so 24 across is the coarsest that meets 2% with margin.
#[test]
fn square_duct_flow_rate_and_f_re() {
    square_duct(On::Cpu);
}

#[test]
fn gpu_square_duct_flow_rate_and_f_re() {
    square_duct(On::Gpu);
}

fn square_duct(which: On) {
    let n = 24;
    let dp = GAP / n as f64;
    let g = 1e-3;
    let c = case(&format!(
        "case duct\ndimensions 3\nfluid {{ density 1000 kg/m3 viscosity {NU} m2/s }}\n\
         channel {{ segment {{ length {} m square {GAP} m }} walls 4 layers }}\nperiodic\nforce {g} m/s2\n\
         particles {{ spacing {dp} m }}\ntime {{ end 1 s }}\n",
        12.0 * dp
    ));
    let Some((mut b, set)) = built(which, &c) else {
        return;
    };
    run_to(b.as_mut(), 0.5);
    let d = &set.domain;
    let s = b.state();
    let q: f64 = (0..12)
        .map(|k| probes::flow_rate(d, s, d.segments[0].x.0 + (k as f64 + 0.5) * dp))
        .sum::<f64>()
        / 12.0;
    let an = Duct {
        width: GAP,
        height: GAP,
        g,
        nu: NU,
    };
    eprintln!(
        "{}: Q/eq. (15b) − 1 = {:+.3}%",
        b.describe(),
        100.0 * (q / an.flow_rate() - 1.0)
    );
    assert!(
        (q / an.flow_rate() - 1.0).abs() < 0.02,
        "Q = {q:e} vs {:e}",
        an.flow_rate()
    );
    let v = q / (GAP * GAP);
    let f_re = 2.0 * g * GAP * GAP / (v * NU);
    assert!((f_re / 56.908 - 1.0).abs() < 0.02, "f·Re = {f_re}");
}

/// Doubling the body force doubles the flow rate (Stokes flow is linear).
#[test]
fn flow_rate_is_linear_in_the_body_force() {
    let q = |g: f64| {
        let c = plates(20, 12, g, "time { integrator symplectic end 1 s }");
        let (mut b, set) = backend(&c, 0);
        run_to(&mut b, 1.0);
        let d = &set.domain;
        (0..12)
            .map(|k| probes::flow_rate(d, b.state(), d.segments[0].x.0 + (k as f64 + 0.5) * d.dp))
            .sum::<f64>()
    };
    let (q1, q2) = (q(1e-3), q(2e-3));
    assert!(
        (q2 / q1 / 2.0 - 1.0).abs() < 0.005,
        "Q(2g)/Q(g) = {}",
        q2 / q1
    );
}

/// Same input, same result, bit for bit: also across thread counts.
#[test]
fn deterministic_across_runs_and_threads() {
    let c = plates(20, 12, 1e-3, "time { integrator verlet every 5 end 1 s }");
    let states: Vec<State> = [2, 2, 1]
        .iter()
        .map(|&threads| {
            let (mut b, _) = backend(&c, threads);
            for _ in 0..60 {
                b.step().unwrap();
            }
            b.state().clone()
        })
        .collect();
    assert_eq!(states[0], states[1], "two runs on 2 threads differ");
    assert_eq!(states[0], states[2], "1 and 2 threads differ");
    assert!(states[0].vel.iter().any(|v| v[0] != 0.0), "nothing moved");
}

/// A particle at 1e-5 m/s in a 4 mm domain moves ~1e-9 m a step: in f32
/// coordinates that is a couple of ulps and motion would stall or jump
/// (4e-3 m has an ulp of 4.7e-10 m: each step would add 2 ulps, 7% short).
/// The CPU keeps f64; the GPU's offsets in cells keep f32's precision of
/// the cell, not of the coordinate.
#[test]
fn slow_particle_advances_at_the_right_rate() {
    slow_particle(On::Cpu, 1e-9);
}

#[test]
fn gpu_slow_particle_advances_at_the_right_rate() {
    slow_particle(On::Gpu, 1e-6);
}

fn slow_particle(which: On, tolerance: f64) {
    let c = plates(20, 80, 0.0, "time { integrator symplectic end 1 s }");
    let set = geometry::build(&c).unwrap();
    let d = set.domain.clone();
    // One fluid particle, no neighbours: no force acts on it.
    let i = set.kind.iter().position(|&k| k == Kind::Fluid).unwrap();
    let mut state = State::from_particles(&set);
    state.pos = vec![[d.segments[0].x.0 + 3.9e-3, set.pos[i][1] + 10.0 * d.dp, 0.0]];
    state.vel = vec![[1e-5, 0.0, 0.0]];
    state.drho = vec![0.0];
    state.mass = vec![set.mass[i]];
    state.kind = vec![Kind::Fluid];
    state.id = vec![0];
    state.pressure = vec![0.0];
    let x0 = state.pos[0][0];
    let Some(mut b) = on(which, &c, &d, state) else {
        return;
    };
    let mut t = 0.0;
    for _ in 0..1000 {
        t += b.step().unwrap().dt;
    }
    let s = b.state();
    let (a, bnd) = d.periodic_x.unwrap();
    // Unwrap the periodic seam.
    let mut moved = s.pos[0][0] - x0;
    if moved < 0.0 {
        moved += bnd - a;
    }
    assert!(t > 0.05, "steps too small to test: t = {t}");
    eprintln!("moved/expected − 1 = {:.2e}", moved / (1e-5 * t) - 1.0);
    assert!(
        (moved / (1e-5 * t) - 1.0).abs() < tolerance,
        "moved {moved:e} m in {t} s"
    );
}

/// The whole loop: steady-state stop, CSV, frames and .pvd.
#[test]
fn run_stops_at_steady_state_and_writes_outputs() {
    let c = plates(
        20,
        12,
        1e-3,
        "time { integrator symplectic end 5 s steady 1e-3 over 0.1 s }\n\
         output { vtk every 0.5 s  profile at x = 0.2 mm along y  flowrate at x = 0.1 mm, 0.3 mm  shear at x = 0.2 mm }",
    );
    let set = geometry::build(&c).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let (_, r) = support::run_on_cpu(&c, &set, dir.path());
    assert!(
        matches!(r.outcome, Outcome::Steady { .. }),
        "{:?}",
        r.outcome
    );
    assert!(r.time < 2.0 && r.time > 0.3, "steady at t = {}", r.time);
    let pvd = chan::io::vtk::read_pvd(&dir.path().join("plates.pvd")).unwrap();
    assert_eq!(pvd.len(), r.frames.len());
    assert!(pvd.len() >= 2);
    for (_, f) in &pvd {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    let csv = std::fs::read_to_string(dir.path().join("flowrate.csv")).unwrap();
    assert!(csv.lines().count() > 2, "{csv}");
    let an = Plates {
        gap: GAP,
        g: 1e-3,
        nu: NU,
    };
    let last = r.flow_rates.values.last().unwrap();
    for q in last {
        assert!(
            (q / an.flow_rate() - 1.0).abs() < 0.01,
            "Q = {q:e} vs {:e}",
            an.flow_rate()
        );
    }
    let (lo, hi) = r.shear[0].rate.unwrap();
    let exact = an.wall_shear_rate();
    assert!(
        ((lo + hi) / 2.0 / exact - 1.0).abs() < 0.02,
        "shear {lo} {hi} vs {exact}"
    );
}

/// A station's flow rate counts the mass through it whatever the packing's
/// spacing along x: rows compressed to 0.8 dp or stretched to 1.6 dp (as in a
/// contraction, or on a step) and moved through the station in twenty steps
/// read the row flux m·u/(ρ0·s) to 1e-6 at every phase (1.8e-7 the worst
/// measured, at 1.5 dp), and rows one dp apart exactly (2e-15: the filter's
/// sum over them telescopes to 1). A hat one dp wide, the first filter,
/// reads 29% off at some phases on rows 1.3 dp apart, 58% at 1.6 dp
/// (printed for comparison).
#[test]
fn flow_rate_counts_stretched_rows_at_every_phase() {
    let n = 10;
    let c = plates(n, 130, 0.0, "time { end 1 s }");
    let set = geometry::build(&c).expect("builds");
    let d = &set.domain;
    let (x0, x1) = d.periodic_x.expect("periodic");
    let dp = d.dp;
    let u = 1e-4;
    let m = d.particle_mass;
    let station = x0 + 37.3 * dp;
    let mut st = State::from_particles(&set);
    let fluid: Vec<usize> = (0..st.len())
        .filter(|&i| st.kind[i] == Kind::Fluid)
        .collect();
    assert_eq!(fluid.len(), n * 130);
    // 130 dp over `cols` particles: 0.8, 1, 1.1, 1.3, 1.5, 1.6 dp along x.
    for cols in [163, 130, 118, 100, 87, 81] {
        let s = (x1 - x0) / cols as f64;
        // As many whole rows as the fluid particles make (7 at 0.8 dp).
        let rows = n.min(fluid.len() / cols);
        let exact = m * u * rows as f64 / (d.rho0 * s);
        let (mut worst, mut worst_hat): (f64, f64) = (0.0, 0.0);
        for phase in 0..20 {
            // `rows` rows of `cols` particles; the rest parked as walls.
            for (k, &i) in fluid.iter().enumerate() {
                if k < rows * cols {
                    let (row, col) = (k / cols, k % cols);
                    st.kind[i] = Kind::Fluid;
                    st.pos[i][0] = x0 + (col as f64 + phase as f64 / 20.0) * s;
                    st.pos[i][1] = (row as f64 + 0.5) * dp;
                    st.vel[i] = [u, 0.0, 0.0];
                } else {
                    st.kind[i] = Kind::Wall;
                }
            }
            let q = probes::flow_rate(d, &st, station);
            worst = worst.max((q / exact - 1.0).abs());
            let hat: f64 = (0..st.len())
                .filter(|&i| st.kind[i] == Kind::Fluid)
                .map(|i| (1.0 - (st.pos[i][0] - station).abs() / dp).max(0.0) * m * u)
                .sum::<f64>()
                / (d.rho0 * dp);
            worst_hat = worst_hat.max((hat / exact - 1.0).abs());
        }
        let spacing = s / dp;
        eprintln!(
            "rows {spacing:.2} dp apart, worst phase: filter {worst:.1e} off, hat {:.2}% off",
            100.0 * worst_hat
        );
        let bound = if cols == 130 { 1e-13 } else { 1e-6 };
        assert!(worst < bound, "rows {spacing} dp apart: {worst} off");
    }
}

/// In a steady shear flow the rows slide past each other, so a particle's
/// neighbours are a lattice along y but at every offset along x: their
/// second moment is anisotropic (N_yy below tr N/2), and the laminar term
/// renormalised by the trace alone is weak in the shear by a fixed fraction
/// at every resolution (the 2D plates' flow rate converged to +0.17%, not to
/// zero). The bias, from the lattice sums over all offsets, is what the
/// plates' flow rate loses when the term is renormalised by its fourth
/// moments (`viscosity laminar tensor`); both runs on the same lattice, the
/// flow rate a mean over stations and times.
#[test]
fn tensor_laplacian_removes_the_sliding_rows_bias() {
    use chan::physics::{kernel::Kernel, viscosity};
    let (n, cols, g) = (16, 24, 1e-3);
    let mean_q = |extra: &str| {
        let c = plates(
            n,
            cols,
            g,
            &format!("{extra}\ntime {{ integrator symplectic end 2 s }}"),
        );
        let (mut b, set) = backend(&c, 0);
        let d = &set.domain;
        run_to(&mut b, 1.2);
        let (mut sum, mut count) = (0.0, 0);
        while b.time() < 2.0 {
            for _ in 0..10 {
                b.step().unwrap_or_else(|f| panic!("{f}"));
            }
            for k in 0..4 {
                let x = d.segments[0].x.0 + (6.0 * k as f64 + 0.5) * d.dp;
                sum += probes::flow_rate(d, b.state(), x);
                count += 1;
            }
        }
        sum / count as f64
    };
    let scalar = mean_q("");
    let tensor = mean_q("physics { viscosity laminar tensor }");
    // The trace's share of N_yy over the offsets of the rows (k dp apart
    // along y, slid by s along x), averaged over s.
    let dp = 1.0;
    let h = 2f64.sqrt() * dp;
    let kern = Kernel::new(h, 2);
    let eta2 = 0.01 * h * h;
    let (mut yy, mut trace) = (0.0, 0.0);
    let offsets = 1000;
    for o in 0..offsets {
        let s = (o as f64 + 0.5) / offsets as f64;
        for k in -3i32..=3 {
            for i in -4i32..=4 {
                let x = i as f64 + if k == 0 { 0.0 } else { s };
                let y = k as f64;
                let r2 = x * x + y * y;
                if r2 == 0.0 {
                    continue;
                }
                let ln = viscosity::laplacian_norm(
                    1.0,
                    kern.grad_factor(r2.sqrt()),
                    r2,
                    1.0 / (r2 + eta2),
                );
                yy += ln * y * y / r2;
                trace += ln;
            }
        }
    }
    let bias = trace / (2.0 * yy) - 1.0;
    let an = Plates {
        gap: GAP,
        g,
        nu: NU,
    }
    .flow_rate();
    let lost = scalar / tensor - 1.0;
    eprintln!(
        "plates {n} across: Q − Q_exact: scalar {:+.3}%, tensor {:+.3}%; scalar/tensor − 1 = {:+.4}%, the sliding rows' bias {:+.4}%",
        100.0 * (scalar / an - 1.0),
        100.0 * (tensor / an - 1.0),
        100.0 * lost,
        100.0 * bias
    );
    assert!(bias > 1e-3, "the lattice sums say {bias}");
    assert!(
        (lost - bias).abs() < 0.15 * bias,
        "the tensor form changed Q by {lost}, the bias is {bias}"
    );
}

/// One evaluation on the 20-across periodic plates' lattice, 40 long, with
/// `set_up` given the state, the parameters and the segment's ends in x:
/// `value` of the rates of each fluid particle that `keep` holds (given its
/// position after `set_up`, the parameters and the ends).
fn plates_evaluation(
    extra: &str,
    set_up: impl Fn(&mut State, &Params, [f64; 2]),
    keep: impl Fn([f64; 3], &Params, [f64; 2]) -> bool,
    value: impl Fn(&chan::engine::Rates, usize, &Params) -> f64,
) -> Vec<f64> {
    let c = plates(20, 40, 1e-3, &format!("{extra}\ntime {{ end 1 s }}"));
    let set = geometry::build(&c).expect("builds");
    let params = Params::new(&c, &set.domain);
    let (x0, x1) = set.domain.segments[0].x;
    let mut state = State::from_particles(&set);
    set_up(&mut state, &params, [x0, x1]);
    let kept: std::collections::HashMap<u32, bool> = (0..state.len())
        .map(|i| {
            let fluid = state.kind[i] == Kind::Fluid;
            (state.id[i], fluid && keep(state.pos[i], &params, [x0, x1]))
        })
        .collect();
    let mut b = CpuBackend::new(params.clone(), set.domain.clone(), state, 0);
    let r = b.evaluate_rates();
    let out: Vec<f64> = (0..r.id.len())
        .filter(|&k| kept[&r.id[k]])
        .map(|k| value(&r, k, &params))
        .collect();
    assert!(out.len() > 50, "{} particles", out.len());
    out
}

/// A streamwise linear pressure on the plates' lattice, fluid at rest: the
/// plain pressure term gives the neighbours' second moment M_xx times the
/// gradient (0.992 on this lattice, wall rows included, whose pressures the
/// mirror fit extrapolates), `pressure corrected` the gradient itself, at
/// every fluid particle clear of the periodic seam (where the pressure
/// jumps).
#[test]
fn corrected_pressure_term_gives_the_gradient() {
    use chan::physics::kernel::Kernel;
    let g = 1e-3;
    // Pa/m. What the errors leave scales with it (the densities it takes
    // change the volumes, a second-order term): 1.2e-5 at 1e-3 Pa/m.
    let grad = 1e-5;
    let ratios = |extra: &str| {
        plates_evaluation(
            extra,
            |state, params, [x0, x1]| {
                let xm = 0.5 * (x0 + x1);
                for i in 0..state.len() {
                    state.drho[i] = params.eos.drho(grad * (state.pos[i][0] - xm));
                }
            },
            |[x, _, _], params, [x0, x1]| {
                let clear = 2.0 * params.h() + params.dp;
                x - x0 > clear && x1 - x > clear
            },
            |r, k, params| (r.acc[k][0] - g) * params.eos.rho0 / -grad,
        )
    };
    // M_xx of the lattice, from the kernel.
    let h = 2f64.sqrt();
    let kern = Kernel::new(h, 2);
    let mut mxx = 0.0;
    for i in -3i32..=3 {
        for j in -3i32..=3 {
            let (x, y) = (i as f64, j as f64);
            let r2 = x * x + y * y;
            if r2 > 0.0 {
                mxx -= kern.grad_factor(r2.sqrt()) * x * x;
            }
        }
    }
    assert!((mxx - 0.9922).abs() < 1e-4, "M_xx {mxx}");
    let worst = |v: &[f64], target: f64| v.iter().map(|x| (x - target).abs()).fold(0.0, f64::max);
    let plain = ratios("");
    let fixed = ratios("physics { pressure corrected }");
    let (ep, ef) = (worst(&plain, mxx), worst(&fixed, 1.0));
    eprintln!("plain within {ep:.1e} of M_xx = {mxx:.5}, corrected within {ef:.1e} of 1");
    assert!(
        ep < 1e-6 && ef < 1e-6,
        "plain {ep:e} from M_xx, corrected {ef:e} from 1"
    );
}

/// A velocity linear in the streamwise coordinate on the plates' lattice
/// with the rows pressed along x by 10%, the densities uniform: the plain
/// continuity sum gives the divergence times the neighbours' second moment
/// M_xx (1.109 here: the volumes are the unpressed lattice's),
/// `continuity corrected` the divergence itself, at every fluid particle
/// clear of the walls (whose velocity is theirs, 0) and of the periodic
/// seam (where the velocity jumps).
#[test]
fn corrected_continuity_gives_the_divergence() {
    // 1/s.
    let grad = 1e-3;
    let ratios = |extra: &str| {
        plates_evaluation(
            extra,
            |state, _, [x0, x1]| {
                let xm = 0.5 * (x0 + x1);
                for i in 0..state.len() {
                    if state.kind[i] == Kind::Fluid {
                        state.pos[i][0] = xm + 0.9 * (state.pos[i][0] - xm);
                        state.vel[i][0] = grad * (state.pos[i][0] - xm);
                    }
                }
            },
            |[x, y, _], params, [x0, x1]| {
                // The fluid spans y = dp/2 .. 20 dp − dp/2 and, pressed,
                // x0 + 0.05 L .. x1 − 0.05 L.
                let clear = 2.0 * params.h() + params.dp;
                let (xa, xb) = (x0 + 0.05 * (x1 - x0), x1 - 0.05 * (x1 - x0));
                let gap = 20.0 * params.dp;
                x - xa > clear && xb - x > clear && y > clear && gap - y > clear
            },
            // dρ/dt = −ρ ∇·v.
            |r, k, params| r.ddrho[k] / (-params.eos.rho0 * grad),
        )
    };
    let plain = ratios("");
    let fixed = ratios("physics { continuity corrected }");
    let mean = plain.iter().sum::<f64>() / plain.len() as f64;
    let worst = |v: &[f64], target: f64| v.iter().map(|x| (x - target).abs()).fold(0.0, f64::max);
    let (ep, ef) = (worst(&plain, mean), worst(&fixed, 1.0));
    eprintln!(
        "plain {mean:.5} (within {ep:.1e}) over {} particles, corrected within {ef:.1e} of 1",
        plain.len()
    );
    assert!(
        (mean - 1.0).abs() > 1e-3 && ef < 1e-9,
        "plain {mean} (within {ep:e}), corrected {ef:e} from 1"
    );
}

/// The packed pair loop's AVX2 build and its baseline build (`CHAN_NO_AVX2`)
/// give the same bits, and so do the fluid in clusters of four and every
/// particle over its own list (`CHAN_NO_CLUSTERS`): every frame and probe of
/// three short runs that take all of their paths (2D inlet/outlet with
/// density diffusion and the shift; 2D DBC walls with the artificial
/// viscosity; a 3D periodic duct, clusters beside the seam that keep their
/// own lists, with the tensor laminar term, the corrected pressure term
/// and corrected continuity, which the first run has too) are byte for
/// byte equal. On a CPU without AVX2 the first two runs
/// take the baseline build.
#[test]
fn packed_loop_builds_give_the_same_bits() {
    let cases = [
        "case io\ndimensions 2\nfluid water { density 1000 kg/m3 viscosity 1e-6 m2/s }\n\
         channel { segment { length 0.6 mm gap 0.3 mm } walls 4 layers }\n\
         inlet { velocity 1e-4 m/s buffer 4 layers }\noutlet { pressure 0 Pa buffer 4 layers }\n\
         particles { spacing 2e-5 m }\nphysics { diffusion 0.1 continuity corrected }\n\
         time { end 0.03 s }\n\
         output \"res\" { vtk every 0.01 s flowrate at x = 0.3 mm }\n",
        "case dbc\ndimensions 2\nfluid water { density 1000 kg/m3 viscosity 1e-6 m2/s }\n\
         channel { segment { length 0.4 mm gap 0.3 mm } walls 4 layers }\nperiodic\nforce 0.01 m/s2\n\
         particles { spacing 2e-5 m }\nphysics { viscosity artificial 0.02 boundary dbc }\n\
         time { integrator verlet every 40 end 0.003 s }\n\
         output \"res\" { vtk every 0.001 s flowrate at x = 0.2 mm }\n",
        "case duct\ndimensions 3\nfluid water { density 1000 kg/m3 viscosity 1e-6 m2/s }\n\
         channel { segment { length 0.42 mm square 0.3 mm } walls 4 layers }\nperiodic\nforce 0.01 m/s2\n\
         particles { spacing 3e-5 m }\n\
         physics { viscosity laminar tensor pressure corrected continuity corrected }\n\
         time { end 0.02 s }\noutput \"res\" { vtk every 0.01 s flowrate at x = 0.2 mm }\n",
    ];
    for text in cases {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("c.chan"), text).unwrap();
        let run = |out: &str, env: Option<&str>| {
            let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_chan"));
            cmd.args(["run", "c.chan", "--quiet", "--backend", "cpu", "--out", out])
                .current_dir(dir.path());
            if let Some(var) = env {
                cmd.env(var, "1");
            }
            let o = cmd.output().expect("chan runs");
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        };
        run("a", None);
        // The baseline build; every particle over its own list, without
        // the clusters of four.
        for (other, var) in [("b", "CHAN_NO_AVX2"), ("c", "CHAN_NO_CLUSTERS")] {
            run(other, Some(var));
            let mut compared = 0;
            for e in std::fs::read_dir(dir.path().join("a")).unwrap() {
                let name = e.unwrap().file_name();
                let n = name.to_string_lossy();
                if n.ends_with(".vtp") || n.ends_with(".csv") {
                    let a = std::fs::read(dir.path().join("a").join(&name)).unwrap();
                    let b = std::fs::read(dir.path().join(other).join(&name)).unwrap();
                    assert!(
                        a == b,
                        "{}: {n} differs with {var}",
                        text.lines().next().unwrap()
                    );
                    compared += 1;
                }
            }
            assert!(compared >= 4, "{compared} files compared");
        }
    }
}
