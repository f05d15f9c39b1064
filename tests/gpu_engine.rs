//! The GPU backend against the CPU backend, on whatever adapter wgpu finds
//! (CI: lavapipe; skipped without an adapter unless CHAN_REQUIRE_GPU is set,
//! as `.ci/run` does). Against the analytic solutions: `tests/engine.rs`.

mod support;
use chan::case::Case;
use chan::engine::{cpu::CpuBackend, Backend, Params, Rates, State};
use chan::geometry::{self, Kind, ParticleSet};
use chan::gpu::engine::GpuBackend;
use chan::run::probes;
use support::{checked_case as case, gpu};

const GAP: f64 = 0.985e-3;
const NU: f64 = 1e-6;

fn plates(n: usize, cols: usize, extra: &str) -> Case {
    let dp = GAP / n as f64;
    case(&format!(
        "case plates\ndimensions 2\nfluid {{ density 1000 kg/m3 viscosity {NU} m2/s }}\n\
         channel {{ segment {{ length {} m gap {GAP} m }} walls 4 layers }}\nperiodic\nforce 1e-3 m/s2\n\
         particles {{ spacing {dp} m }}\n{extra}\n",
        dp * cols as f64
    ))
}

fn duct(n: usize, cols: usize, extra: &str) -> Case {
    let dp = GAP / n as f64;
    case(&format!(
        "case duct\ndimensions 3\nfluid {{ density 1000 kg/m3 viscosity {NU} m2/s }}\n\
         channel {{ segment {{ length {} m square {GAP} m }} walls 4 layers }}\nperiodic\nforce 1e-3 m/s2\n\
         particles {{ spacing {dp} m }}\n{extra}\n",
        dp * cols as f64
    ))
}

/// A state that exercises every term: fluid displaced by up to ±0.1 dp,
/// with a parabolic flow plus noise in every component, and density
/// deviations of ±1e-4 ρ0 (walls too: DBC walls carry their own).
fn stirred(set: &ParticleSet, seed: u64) -> State {
    let mut s = State::from_particles(set);
    let mut x = seed | 1;
    let mut rnd = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let d = &set.domain;
    let (y0, y1) = d.segments[0].y;
    let dp = d.dp;
    for i in 0..s.len() {
        s.drho[i] = 0.2 * rnd();
        if s.kind[i] != Kind::Fluid {
            continue;
        }
        for a in 0..set.domain.dim {
            s.pos[i][a] += 0.2 * dp * rnd();
        }
        let eta = (s.pos[i][1] - y0) / (y1 - y0);
        let u = 1e-4 * 4.0 * eta * (1.0 - eta);
        s.vel[i] = [u + 2e-5 * rnd(), 2e-5 * rnd(), 0.0];
        if set.domain.dim == 3 {
            s.vel[i][2] = 2e-5 * rnd();
        }
    }
    s
}

/// max |gpu − cpu| / max |cpu| of the accelerations and density rates.
fn compare(cpu: &Rates, gpu: &Rates) -> (f64, f64) {
    let c = compare_all(cpu, gpu);
    (c[0], c[1])
}

/// The same for accelerations, density rates, shifting accelerations and
/// kernel sums (these two 0 where the CPU has no shifting).
fn compare_all(cpu: &Rates, gpu: &Rates) -> [f64; 4] {
    let n = cpu.id.len();
    assert_eq!(gpu.id.len(), n);
    let mut at = vec![usize::MAX; n];
    for (k, &id) in gpu.id.iter().enumerate() {
        at[id as usize] = k;
    }
    let (mut da, mut ma, mut dd, mut md) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut ds, mut ms, mut dw, mut mw) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for i in 0..n {
        let k = at[cpu.id[i] as usize];
        for c in 0..3 {
            da = da.max((gpu.acc[k][c] - cpu.acc[i][c]).abs());
            ma = ma.max(cpu.acc[i][c].abs());
        }
        dd = dd.max((gpu.ddrho[k] - cpu.ddrho[i]).abs());
        md = md.max(cpu.ddrho[i].abs());
        for c in 0..4 {
            let (x, y) = (cpu.shift[i][c], gpu.shift[k][c]);
            let (d, m) = if c < 3 {
                (&mut ds, &mut ms)
            } else {
                (&mut dw, &mut mw)
            };
            *d = d.max((x - y).abs());
            *m = m.max(x.abs());
        }
    }
    let rel = |d: f64, m: f64| if m > 0.0 { d / m } else { 0.0 };
    [da / ma, dd / md, rel(ds, ms), rel(dw, mw)]
}

/// The worse of the GPU's two ways to find neighbours (lists, and walking
/// the cells, which big cases use) against the CPU.
fn one_evaluation(c: &Case, seed: u64) -> Option<(f64, f64)> {
    one_evaluation_all(c, seed).map(|r| (r[0], r[1]))
}

/// The same, also for the shifting terms.
fn one_evaluation_all(c: &Case, seed: u64) -> Option<[f64; 4]> {
    let set = geometry::build(c).expect("builds");
    one_evaluation_of(c, &set, stirred(&set, seed))
}

/// `stirred`'s positions at rest, their densities a smooth rise across the
/// channel (2%): the pressure term dominates, and its gradient is one the
/// second moment acts on (the stirred state's forces are its velocities'
/// and its densities' noise, which the correction hardly changes).
fn graded(set: &ParticleSet, seed: u64) -> State {
    let mut s = stirred(set, seed);
    let (y0, y1) = set.domain.segments[0].y;
    for i in 0..s.len() {
        s.drho[i] = 20.0 * (s.pos[i][1] - y0) / (y1 - y0);
        s.vel[i] = [0.0; 3];
    }
    s
}

/// `one_evaluation_all` from a given state.
fn one_evaluation_of(c: &Case, set: &ParticleSet, state: State) -> Option<[f64; 4]> {
    let g = gpu()?;
    let mut cpu = CpuBackend::new(
        Params::new(c, &set.domain),
        set.domain.clone(),
        state.clone(),
        0,
    );
    let mut gpu = GpuBackend::new(g, Params::new(c, &set.domain), set.domain.clone(), state)
        .expect("GPU backend");
    let reference = cpu.evaluate_rates();
    assert!(gpu.uses_lists());
    let l = compare_all(&reference, &gpu.evaluate_rates().unwrap());
    gpu.set_lists(false).unwrap();
    assert!(!gpu.uses_lists());
    let c = compare_all(&reference, &gpu.evaluate_rates().unwrap());
    let e = |r: [f64; 4]| r.map(|x| format!("{x:.2e}")).join(", ");
    eprintln!("  lists: {}; cells: {}", e(l), e(c));
    Some([0, 1, 2, 3].map(|k| l[k].max(c[k])))
}

#[test]
fn one_evaluation_matches_the_cpu_2d() {
    for (extra, what) in [
        ("time { end 1 s }", "no-slip walls, laminar"),
        (
            "physics { boundary dbc viscosity artificial 0.02 }\ntime { end 1 s }",
            "DBC walls, artificial",
        ),
        (
            "physics { diffusion 0.1 }\ntime { end 1 s }",
            "no-slip walls, laminar, density diffusion",
        ),
        (
            "physics { viscosity laminar tensor }\ntime { end 1 s }",
            "no-slip walls, laminar renormalised by its fourth moments",
        ),
        (
            "physics { pressure corrected }\ntime { end 1 s }",
            "no-slip walls, the pressure term corrected by its second moment",
        ),
        (
            "physics { continuity corrected }\ntime { end 1 s }",
            "no-slip walls, continuity corrected by the second moment",
        ),
    ] {
        let Some((a, d)) = one_evaluation(&plates(20, 12, extra), 7) else {
            return;
        };
        eprintln!("2D {what}: acceleration {a:.2e}, density rate {d:.2e} (of the max)");
        assert!(a < 1e-4 && d < 1e-4, "2D {what}: {a:e}, {d:e}");
    }
    // The diffusion term is material in that state (so matching it means
    // the GPU computes it): it changes the density rates by > 1% of their max.
    let rates = |extra: &str| {
        let c = plates(20, 12, extra);
        let set = geometry::build(&c).unwrap();
        CpuBackend::new(
            Params::new(&c, &set.domain),
            set.domain.clone(),
            stirred(&set, 7),
            0,
        )
        .evaluate_rates()
    };
    let (_, change) = compare(
        &rates("time { end 1 s }"),
        &rates("physics { diffusion 0.1 }\ntime { end 1 s }"),
    );
    assert!(
        change > 0.01,
        "diffusion changes the density rates by {change:e}"
    );
    // So is the tensor renormalisation: it changes the accelerations by
    // > 1% of their max.
    let (change, _) = compare(
        &rates("time { end 1 s }"),
        &rates("physics { viscosity laminar tensor }\ntime { end 1 s }"),
    );
    assert!(
        change > 0.01,
        "the tensor renormalisation changes the accelerations by {change:e}"
    );
    // And continuity's correction: it changes the density rates by > 1% of
    // their max.
    let (_, change) = compare(
        &rates("time { end 1 s }"),
        &rates("physics { continuity corrected }\ntime { end 1 s }"),
    );
    assert!(
        change > 0.01,
        "continuity's correction changes the density rates by {change:e}"
    );
    // And the pressure correction, in a state with a pressure gradient: it
    // changes the accelerations by more than 1% of their max, and the GPU
    // matches the CPU there to 1e-4.
    let graded_rates = |extra: &str| {
        let c = plates(20, 12, extra);
        let set = geometry::build(&c).unwrap();
        let state = graded(&set, 7);
        let r = CpuBackend::new(
            Params::new(&c, &set.domain),
            set.domain.clone(),
            state.clone(),
            0,
        )
        .evaluate_rates();
        (r, one_evaluation_of(&c, &set, state))
    };
    let (plain, _) = graded_rates("time { end 1 s }");
    let (fixed, parity) = graded_rates("physics { pressure corrected }\ntime { end 1 s }");
    let (change, _) = compare(&plain, &fixed);
    let parity = parity.expect("a GPU, as above");
    eprintln!(
        "a pressure gradient: the correction changes the accelerations by {change:.2e} of their max; GPU against CPU {:.2e}",
        parity[0]
    );
    assert!(
        change > 1e-2 && parity[0] < 1e-4,
        "the pressure correction changes the accelerations by {change:e}; GPU {:e}",
        parity[0]
    );
    // With inlet and outlet buffers: their pressure and velocity fits too,
    // and the shifting (on with an inlet: its acceleration and kernel sums).
    let c = case(DEVELOPING);
    let set = geometry::build(&c).unwrap();
    let r = CpuBackend::new(
        Params::new(&c, &set.domain),
        set.domain.clone(),
        stirred(&set, 5),
        0,
    )
    .evaluate_rates();
    assert!(
        r.shift.iter().any(|s| s[0] != 0.0) && r.shift.iter().any(|s| s[3] > 0.0),
        "the inlet case shifts"
    );
    let Some([a, d, s, w]) = one_evaluation_all(&c, 5) else {
        return;
    };
    eprintln!(
        "2D inlet/outlet: acceleration {a:.2e}, density rate {d:.2e}, shifting {s:.2e}, kernel sum {w:.2e} (of the max)"
    );
    assert!(
        a < 1e-4 && d < 1e-4 && s < 1e-4 && w < 1e-5,
        "2D inlet/outlet: {a:e}, {d:e}, {s:e}, {w:e}"
    );
    // Both remove the shift's streamwise mean over each slab, so the
    // fluid's streamwise shifts sum to zero (the fluid masses are equal).
    let state = stirred(&set, 5);
    let fluid: Vec<u32> = (0..state.len())
        .filter(|&i| state.kind[i] == chan::geometry::Kind::Fluid)
        .map(|i| state.id[i])
        .collect();
    let mut gpu = GpuBackend::new(
        gpu().unwrap(),
        Params::new(&c, &set.domain),
        set.domain.clone(),
        state,
    )
    .expect("GPU backend");
    for (name, r) in [("CPU", &r), ("GPU", &gpu.evaluate_rates().unwrap())] {
        let mut at = std::collections::HashMap::new();
        for (k, &id) in r.id.iter().enumerate() {
            at.insert(id, k);
        }
        let (sum, abs) = fluid.iter().fold((0.0, 0.0), |(s, a), id| {
            let x = r.shift[at[id]][0];
            (s + x, a + x.abs())
        });
        eprintln!("{name}: Σ streamwise shift / Σ |…| = {:.2e}", sum / abs);
        assert!((sum / abs).abs() < 1e-5, "{name}: {sum:e} of {abs:e}");
    }
}

const DEVELOPING: &str = "case dev
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel { segment { length 0.6 mm  gap 0.4 mm }  walls 4 layers }
inlet  { velocity 5e-3 m/s  buffer 4 layers }
outlet { pressure 0 Pa  buffer 4 layers }
particles { spacing 2e-5 m }
time { end 0.01 s }
";

/// Inlet and outlet on the GPU: the same particles created, converted and
/// removed as on the CPU, the balance exactly zero, the same flow rates.
#[test]
fn gpu_inlet_outlet_matches_the_cpu() {
    let Some(g) = gpu() else {
        return;
    };
    let c = case(DEVELOPING);
    let set = geometry::build(&c).expect("builds");
    let d = &set.domain;
    let mut cpu = CpuBackend::new(
        Params::new(&c, &set.domain),
        d.clone(),
        State::from_particles(&set),
        0,
    );
    let mut gpu = GpuBackend::new(
        g,
        Params::new(&c, &set.domain),
        d.clone(),
        State::from_particles(&set),
    )
    .expect("GPU backend");
    let fluid0 = set.counts().fluid as i64;
    let stations = [0.2e-3, 0.4e-3];
    let mut results = Vec::new();
    for b in [&mut cpu as &mut dyn Backend, &mut gpu] {
        // Flow rates averaged over the last two column passages (dp/V).
        let mut q = [0.0; 2];
        let mut span = 0.0;
        while b.time() < 0.01 {
            let dt = b.step().unwrap_or_else(|f| panic!("{f}")).dt;
            if b.time() > 0.01 - 2.0 * d.dp / 5e-3 {
                for (k, &x) in stations.iter().enumerate() {
                    q[k] += probes::flow_rate(d, b.state(), x) * dt;
                }
                span += dt;
            }
        }
        let e = b.exchange().unwrap();
        let fluid = b.state().kind.iter().filter(|&&k| k == Kind::Fluid).count() as i64;
        assert_eq!(
            e.entered as i64 - e.left as i64 - (fluid - fluid0),
            0,
            "{}: mass balance",
            b.describe()
        );
        eprintln!(
            "{}: {e:?}, fluid {fluid}, Q {:?}",
            b.describe(),
            q.map(|v| v / span)
        );
        results.push((e, fluid, q.map(|v| v / span)));
    }
    let (ec, fc, qc) = results[0];
    let (eg, fg, qg) = results[1];
    assert_eq!((ec, fc), (eg, fg), "CPU vs GPU exchange and fluid count");
    for k in 0..2 {
        assert!(
            (qg[k] / qc[k] - 1.0).abs() < 1e-3,
            "station {k}: {qc:?} vs {qg:?}"
        );
    }
}

#[test]
fn one_evaluation_matches_the_cpu_3d() {
    for (extra, what) in [
        ("time { end 1 s }", "no-slip walls, laminar"),
        (
            "physics { boundary dbc }\ntime { end 1 s }",
            "DBC walls, laminar",
        ),
        (
            "physics { diffusion 0.1 }\ntime { end 1 s }",
            "no-slip walls, laminar, density diffusion",
        ),
        (
            "physics { viscosity laminar tensor }\ntime { end 1 s }",
            "no-slip walls, laminar renormalised by its fourth moments",
        ),
        (
            "physics { pressure corrected }\ntime { end 1 s }",
            "no-slip walls, the pressure term corrected by its second moment",
        ),
        (
            "physics { continuity corrected }\ntime { end 1 s }",
            "no-slip walls, continuity corrected by the second moment",
        ),
    ] {
        let Some((a, d)) = one_evaluation(&duct(10, 12, extra), 11) else {
            return;
        };
        eprintln!("3D {what}: acceleration {a:.2e}, density rate {d:.2e} (of the max)");
        assert!(a < 1e-4 && d < 1e-4, "3D {what}: {a:e}, {d:e}");
    }
}

/// Whole steps on both backends, both integrators (Verlet with its full
/// step every 5, so both branches run): velocities, densities and
/// displacements after 60 steps agree to 1e-4 of their largest value.
#[test]
fn steps_match_the_cpu_with_both_integrators() {
    for (extra, what) in [
        (
            "physics { boundary dbc }\ntime { integrator verlet every 5 end 1 s }",
            "Verlet, DBC",
        ),
        (
            "time { integrator symplectic end 1 s }",
            "symplectic, no-slip",
        ),
    ] {
        let Some(g) = gpu() else {
            return;
        };
        let c = plates(20, 12, extra);
        let set = geometry::build(&c).expect("builds");
        let d = &set.domain;
        let state = stirred(&set, 3);
        let start: std::collections::HashMap<u32, [f64; 3]> = state
            .id
            .iter()
            .copied()
            .zip(state.pos.iter().copied())
            .collect();
        let mut cpu = CpuBackend::new(Params::new(&c, &set.domain), d.clone(), state.clone(), 0);
        let mut gpu = GpuBackend::new(g, Params::new(&c, &set.domain), d.clone(), state)
            .expect("GPU backend");
        for _ in 0..60 {
            cpu.step().unwrap_or_else(|f| panic!("{f}"));
            gpu.step().unwrap_or_else(|f| panic!("{f}"));
        }
        assert!(
            (gpu.time() / cpu.time() - 1.0).abs() < 1e-6,
            "{what}: times"
        );
        let (a, b) = (cpu.state().clone(), gpu.state().clone());
        let mut at = vec![usize::MAX; a.len()];
        for (k, &id) in b.id.iter().enumerate() {
            at[id as usize] = k;
        }
        let (mut dv, mut mv, mut dd, mut md) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut dx, mut mx) = (0.0f64, 0.0f64);
        for i in 0..a.len() {
            let k = at[a.id[i] as usize];
            for (c, x0) in start[&a.id[i]].into_iter().enumerate() {
                dv = dv.max((b.vel[k][c] - a.vel[i][c]).abs());
                mv = mv.max(a.vel[i][c].abs());
                dx = dx.max((b.pos[k][c] - a.pos[i][c]).abs());
                // Periodic in x: the displacement is small, so fold the seam.
                let l = d.periodic_x.map_or(f64::INFINITY, |(x0, x1)| x1 - x0);
                let mut m = a.pos[i][c] - x0;
                if m.abs() > 0.5 * l {
                    m -= m.signum() * l;
                }
                mx = mx.max(m.abs());
            }
            dd = dd.max((b.drho[k] - a.drho[i]).abs());
            md = md.max(a.drho[i].abs());
        }
        eprintln!(
            "{what}: velocity {:.2e}, density {:.2e}, displacement {:.2e} (of the max; it is {:.2e} dp)",
            dv / mv,
            dd / md,
            dx / mx,
            mx / d.dp
        );
        assert!(
            dv / mv < 1e-4 && dd / md < 1e-4,
            "{what}: {:e} {:e}",
            dv / mv,
            dd / md
        );
        assert!(
            dx / mx < 1e-4,
            "{what}: displacements differ by {:e}",
            dx / mx
        );
    }
}
