//! The run's initial state (`initial rest | developed | from "DIR"`): the
//! checker's word for it, the developed start against the lubrication
//! estimate, a short run from it, and the warm start from another run's
//! last frame.

mod support;
use chan::analytic::Plates;
use chan::app::pipeline;
use chan::case::{Case, Initial};
use chan::engine::State;
use chan::geometry::{Kind, ParticleSet};
use chan::physics::eos::Eos;
use support::{checked_case, run_on_cpu};

const NU: f64 = 1e-6;

/// Periodic plates, `n` across a 0.4 mm gap, 40 columns long.
fn plates(n: usize, extra: &str) -> String {
    plates_of(n, 40, extra)
}

/// Periodic plates, `n` across a 0.4 mm gap, `columns` long.
fn plates_of(n: usize, columns: usize, extra: &str) -> String {
    let dp = 0.4e-3 / n as f64;
    format!(
        "case plates\ndimensions 2\nfluid {{ density 1000 kg/m3 viscosity {NU} m2/s }}\n\
         channel {{ segment {{ length {} m gap 0.4 mm }} walls 4 layers }}\nperiodic\nforce 0.001 m/s2\n\
         particles {{ spacing {dp} m  smoothing 1.0 }}\n\
         time {{ integrator symplectic cfl 0.2 end 1 s }}\n{extra}\n",
        dp * columns as f64
    )
}

/// A small 2D sudden expansion 1:2 with an inlet and an outlet
/// (examples/expansion2d.chan at about a third of its lengths, 10 across the narrow gap).
fn expansion(extra: &str) -> String {
    format!(
        "case expansion\ndimensions 2\nfluid {{ density 1000 kg/m3 viscosity {NU} m2/s }}\n\
         channel {{ segment narrow {{ length 1.2 mm gap 0.3 mm }} segment wide {{ length 1.8 mm gap 0.6 mm }}\n\
         align centre walls 4 layers }}\n\
         inlet {{ velocity 3.125e-5 m/s buffer 4 layers }}\noutlet {{ pressure 0.01 Pa buffer 4 layers }}\n\
         particles {{ spacing 3e-5 m smoothing 1.0 }}\n\
         physics {{ diffusion 0.1 }}\ntime {{ integrator symplectic cfl 0.2 end 1 s }}\n{extra}\n"
    )
}

fn eos(c: &Case) -> Eos {
    chan::numerics::eos(c)
}

fn built(c: &Case) -> ParticleSet {
    pipeline::build(c, true).unwrap_or_else(|e| panic!("{e} ({})", e.help))
}

fn pressure(e: &Eos, rho: f64) -> f64 {
    e.pressure(rho - e.rho0)
}

#[test]
fn the_checker_reads_the_start_and_names_the_nearest_for_a_typo() {
    assert_eq!(checked_case(&plates(20, "")).initial, Initial::Rest);
    assert_eq!(
        checked_case(&plates(20, "initial rest")).initial,
        Initial::Rest
    );
    assert_eq!(
        checked_case(&plates(20, "initial developed")).initial,
        Initial::Developed
    );
    assert_eq!(
        checked_case(&plates(20, "initial from \"out/a b\" scale -0.5")).initial,
        Initial::From {
            dir: "out/a b".into(),
            scale: -0.5
        }
    );
    assert_eq!(
        checked_case(&plates(20, "initial from \"out/a\"")).initial,
        Initial::From {
            dir: "out/a".into(),
            scale: 1.0
        }
    );
    // `--set initial=developed` writes the item.
    let set = chan::lang::overrides::parse("initial=developed").unwrap();
    let (_, checked) = chan::lang::overrides::check(&plates(20, "initial rest"), &[set]);
    assert_eq!(checked.case.unwrap().initial, Initial::Developed);
    let refused = |extra: &str| {
        let c = chan::lang::check::check_source(&plates(20, extra));
        assert!(c.case.is_none(), "`{extra}` was accepted");
        c.diagnostics
    };
    let d = refused("initial developd");
    assert!(
        d.iter()
            .any(|d| d.code == "chan::unknown_start"
                && d.label.contains("did you mean `developed`?")),
        "{d:#?}"
    );
    let d = refused("initial from \"\"");
    assert!(d.iter().any(|d| d.code == "chan::empty_path"), "{d:#?}");
    let d = refused("initial developed initial rest");
    assert!(d.iter().any(|d| d.code == "chan::duplicate_item"), "{d:#?}");
    // A misspelt `initial` itself is named as the top-level item.
    let d = refused("inital developed");
    assert!(
        d.iter()
            .any(|d| d.label.contains("did you mean `initial`?")),
        "{d:#?}"
    );
}

#[test]
fn rest_is_the_set_geometry_builds_bit_for_bit() {
    for text in [plates(20, ""), expansion("initial rest")] {
        let c = checked_case(&text);
        assert_eq!(built(&c), chan::geometry::build(&c).unwrap());
    }
}

#[test]
fn developed_periodic_plates_are_plane_poiseuille_at_rho0() {
    let c = checked_case(&plates(20, "initial developed"));
    let set = built(&c);
    let r = &set.domain.segments[0];
    let exact = Plates {
        gap: r.y.1 - r.y.0,
        g: c.body_force,
        nu: NU,
    };
    let mut fluid = 0;
    for i in 0..set.len() {
        // A uniform periodic channel has no pressure gradient: ρ0 everywhere.
        assert_eq!(set.density[i], set.domain.rho0, "particle {i}");
        let v = set.vel[i];
        match set.kind[i] {
            Kind::Fluid => {
                fluid += 1;
                let u = exact.u(set.pos[i][1] - r.y.0);
                assert!((v[0] - u).abs() <= 1e-12 * exact.u_max(), "{} vs {u}", v[0]);
                assert_eq!((v[1], v[2]), (0.0, 0.0));
            }
            _ => assert_eq!(v, [0.0; 3], "walls start at rest"),
        }
    }
    assert_eq!(fluid, 20 * 40);
}

/// Least-squares line p = a + b x through the points.
fn line(points: &[(f64, f64)]) -> (f64, f64, f64) {
    let n = points.len() as f64;
    let (sx, sp) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), &(x, p)| (a + x, b + p));
    let (mx, mp) = (sx / n, sp / n);
    let sxx: f64 = points.iter().map(|&(x, _)| (x - mx).powi(2)).sum();
    let sxp: f64 = points.iter().map(|&(x, p)| (x - mx) * (p - mp)).sum();
    let b = sxp / sxx;
    let a = mp - b * mx;
    let worst = points
        .iter()
        .map(|&(x, p)| (p - a - b * x).abs())
        .fold(0.0, f64::max);
    (a, b, worst)
}

#[test]
fn developed_expansion_pressure_is_linear_per_segment_and_carries_the_inflow() {
    let c = checked_case(&expansion("initial developed"));
    let set = built(&c);
    let e = eos(&c);
    let d = &set.domain;
    let p_out = 0.01;
    // Pressure of the fluid particles of each segment, against x.
    let fits: Vec<(f64, f64, f64)> = (0..d.segments.len())
        .map(|s| {
            let pts: Vec<(f64, f64)> = (0..set.len())
                .filter(|&i| set.kind[i] == Kind::Fluid && set.segment[i] as usize == s)
                .map(|i| (set.pos[i][0], pressure(&e, set.density[i])))
                .collect();
            line(&pts)
        })
        .collect();
    let drop = fits[0].0 + fits[0].1 * d.segments[0].x.0 - p_out;
    assert!(drop > 0.0, "the pressure falls toward the outlet");
    for (s, &(_, slope, worst)) in fits.iter().enumerate() {
        assert!(slope < 0.0, "segment {s}: slope {slope}");
        assert!(
            worst < 1e-9 * drop,
            "segment {s} is not linear: {worst} Pa off"
        );
    }
    // The narrow gap needs 8× the wide one's gradient (gap cubed, same Q).
    assert!((fits[0].1 / fits[1].1 / 8.0 - 1.0).abs() < 1e-9);
    // Continuous at the step, the outlet's pressure at the outlet plane.
    let at = |s: usize, x: f64| fits[s].0 + fits[s].1 * x;
    let step = d.segments[0].x.1;
    assert!((at(0, step) - at(1, step)).abs() < 1e-9 * drop);
    let outlet = d.outlet_x.unwrap();
    assert!((at(1, outlet) - p_out).abs() < 1e-9 * drop);
    // The outlet buffer holds the outlet's pressure; the inlet buffer the
    // line continued upstream, at the inflow velocity.
    for i in 0..set.len() {
        let p = pressure(&e, set.density[i]);
        match set.kind[i] {
            Kind::OutletBuffer => assert!((p - p_out).abs() < 1e-9 * drop),
            Kind::InletBuffer => {
                assert!((p - at(0, set.pos[i][0])).abs() < 1e-9 * drop);
                assert_eq!(set.vel[i], [3.125e-5, 0.0, 0.0]);
            }
            _ => {}
        }
    }
    // The flow rate through every station, as the run measures it, is the
    // inflow's u·A.
    let inflow = 3.125e-5 * (d.segments[0].y.1 - d.segments[0].y.0);
    let state = State::from_particles(&set);
    for x in [0.3e-3, 0.9e-3, 1.5e-3, 2.4e-3, 2.82e-3] {
        let q = chan::run::probes::flow_rate(d, &state, x);
        assert!(
            (q / inflow - 1.0).abs() < 1e-3,
            "x = {x}: Q = {q}, inflow {inflow}"
        );
    }
}

/// Σⱼ mⱼWᵢⱼ over the whole set at particle i (itself excluded), as the
/// density the run relaxes toward: ρ0 over the lattice's own sum.
fn summation_density(set: &ParticleSet, i: usize) -> f64 {
    let d = &set.domain;
    let k = chan::physics::kernel::Kernel::new(d.h, d.dim);
    let lattice = chan::physics::shifting::lattice_sum(&k, d.dp, d.dim, d.particle_mass);
    let sum: f64 = (0..set.len())
        .filter(|&j| j != i)
        .map(|j| {
            let r2: f64 = (0..3)
                .map(|c| (set.pos[i][c] - set.pos[j][c]).powi(2))
                .sum();
            set.mass[j] * k.w(r2.sqrt())
        })
        .sum();
    d.rho0 * sum / lattice
}

#[test]
fn the_developed_packing_carries_its_pressure_where_the_run_relaxes_toward_the_summation() {
    // An inlet/outlet run relaxes each density toward the kernel summation
    // over the packing; on the built lattice that reads ρ0 everywhere and
    // would erase the start's pressure within ~1000 steps. So the start
    // compresses the packing along x to read its density instead.
    let c = checked_case(&expansion("initial developed"));
    let set = built(&c);
    let rest = built(&checked_case(&expansion("")));
    let rho0 = set.domain.rho0;
    let fluid: Vec<usize> = (0..set.len())
        .filter(|&i| set.kind[i] == Kind::Fluid)
        .collect();
    let range = fluid
        .iter()
        .map(|&i| set.density[i] - rho0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), d| {
            (a.min(d), b.max(d))
        });
    let signal = range.1 - range.0;
    assert!(signal > 0.0);
    let mut worst = 0.0f64;
    for &i in fluid.iter().step_by(7) {
        worst = worst.max((summation_density(&set, i) - set.density[i]).abs());
    }
    assert!(
        worst < 0.02 * signal,
        "summation off the start's density by {worst} kg/m3 where the start spans {signal}"
    );
    // On the lattice as built the summation sees none of it.
    let mut flat = 0.0f64;
    for &i in fluid.iter().step_by(7) {
        flat = flat.max((summation_density(&rest, i) - set.density[i]).abs());
    }
    assert!(flat > 0.4 * signal, "{flat} of {signal}");
    // Every particle moved along x only, by less than a spacing; the outlet
    // plane's did not move.
    let dp = set.domain.dp;
    let outlet = set.domain.outlet_x.unwrap();
    for i in 0..set.len() {
        let (a, b) = (set.pos[i], rest.pos[i]);
        assert_eq!((a[1], a[2]), (b[1], b[2]));
        assert!(
            (a[0] - b[0]).abs() < 0.5 * dp,
            "particle {i} moved {}",
            a[0] - b[0]
        );
        if (b[0] - outlet).abs() < 1e-12 {
            assert!((a[0] - b[0]).abs() < 1e-6 * dp);
        }
    }
    // A periodic run relaxes nothing: its developed start stays on the lattice.
    let p = built(&checked_case(&plates(20, "initial developed")));
    let q = built(&checked_case(&plates(20, "")));
    assert_eq!(p.pos, q.pos);
}

#[test]
fn an_inlet_outlet_run_from_the_developed_start_keeps_its_flow_rates() {
    // 0.3 s is over 1000 steps here, about one e-fold of the relaxation
    // toward the summation: with the start's pressure left on the built
    // lattice the stations had fallen 16–30% below the inflow by then
    // (examples/expansion2d.chan at 10 across).
    let text = expansion(
        "initial developed\noutput \"out\" { vtk off flowrate at x = 0.6 mm, 1.5 mm, 2.4 mm }",
    )
    .replace("end 1 s", "end 0.3 s");
    let c = checked_case(&text);
    let set = built(&c);
    let dir = tempfile::tempdir().unwrap();
    let (_, r) = run_on_cpu(&c, &set, dir.path());
    assert!(r.outcome.finished(), "{:?}", r.outcome);
    assert!(r.steps > 1000, "{} steps", r.steps);
    let d = &set.domain;
    let inflow = 3.125e-5 * (d.segments[0].y.1 - d.segments[0].y.0);
    let n = r.flow_rates.times.len();
    for s in 0..3 {
        let last: Vec<f64> = r.flow_rates.values[n * 2 / 3..]
            .iter()
            .map(|v| v[s] / inflow)
            .collect();
        let mean = last.iter().sum::<f64>() / last.len() as f64;
        eprintln!("station {s}: Q/inflow over the last third {mean}");
        // Left on the built lattice the start reads 0.89 of the inflow at
        // the first station here; carried by the packing, 1.018–1.028 (the
        // packing's slow drift above the inflow, which a run from rest
        // shows at this age too).
        assert!(
            (mean - 1.0).abs() < 0.05,
            "station {s}: {mean} of the inflow"
        );
    }
}

/// The station flow rates of the first sample of a short run (0.03 s, a few
/// hundred steps), relative to plane Poiseuille's.
fn first_flow_rates(initial: &str) -> Vec<f64> {
    let extra = format!("{initial}\noutput \"out\" {{ vtk off flowrate at x = 0.2 mm, 0.4 mm }}\n");
    let c = checked_case(&plates(20, &extra).replace("end 1 s", "end 0.03 s"));
    let set = built(&c);
    let dir = tempfile::tempdir().unwrap();
    let (_, r) = run_on_cpu(&c, &set, dir.path());
    assert!(r.outcome.finished(), "{:?}", r.outcome);
    assert!(r.steps > 200, "{} steps", r.steps);
    let gap = set.domain.segments[0].y.1 - set.domain.segments[0].y.0;
    let exact = Plates {
        gap,
        g: c.body_force,
        nu: NU,
    }
    .flow_rate();
    let first: Vec<f64> = r.flow_rates.values[0].iter().map(|q| q / exact).collect();
    eprintln!(
        "start `{initial}`: first sample (t = {} s, {} steps in all) Q/Q_exact = {first:?}",
        r.flow_rates.times[0], r.steps
    );
    first
}

#[test]
fn a_run_from_the_developed_start_stays_developed() {
    for q in first_flow_rates("initial developed") {
        assert!((q - 1.0).abs() < 0.01, "developed: first Q {q} of analytic");
    }
    // From rest the first interval's mean is far below it.
    for q in first_flow_rates("") {
        assert!(q < 0.5, "rest: first Q {q} of analytic");
    }
}

/// A finished run of `text` (its report and frames) in `dir`.
fn finished_run(text: &str, dir: &std::path::Path) -> chan::app::batch::Done {
    let c = checked_case(text);
    let job = chan::app::batch::Job {
        set: built(&c),
        case: c,
        out: dir.to_path_buf(),
        input: None,
        checkpoints: chan::app::batch::Checkpoints::fresh(),
    };
    let done = chan::app::batch::run_one(&job, 0, chan::app::batch::Where::Cpu, true)
        .expect("the run writes its outputs");
    assert!(done.result.outcome.finished(), "{:?}", done.result.outcome);
    done
}

fn frames_every(end: &str) -> String {
    format!("output \"out\" {{ vtk every {end} flowrate at x = 0.2 mm }}")
}

#[test]
fn a_warm_start_is_the_last_frame_scaled() {
    let base = tempfile::tempdir().unwrap();
    let a = base.path().join("a");
    let text = plates(
        20,
        &format!("initial developed\n{}", frames_every("0.005 s")),
    )
    .replace("end 1 s", "end 0.01 s");
    let done = finished_run(&text, &a);
    assert_eq!(done.report.case.initial, Initial::Developed.describe());
    let last = chan::initial::last_frame(&a).unwrap();
    assert_eq!(
        last.file_name().unwrap(),
        done.result.frames.last().unwrap().1.as_str()
    );
    let frame = chan::io::vtk::read_particles(&last).unwrap();
    let from = |scale: f64| {
        format!(
            "initial from \"{}\" scale {scale}\n{}",
            a.display(),
            frames_every("0.005 s")
        )
    };
    let c = checked_case(&plates(20, &from(2.0)));
    let set = built(&c);
    let rho0 = set.domain.rho0;
    let eos = chan::physics::eos::Eos::new(rho0, done.report.sound_speed);
    assert_eq!(set.len(), frame.pos.len());
    // The built order: walls first, then by id.
    let walls = set.count(Kind::Wall);
    assert!(set.kind[..walls].iter().all(|&k| k == Kind::Wall));
    assert!(set.id[walls..].windows(2).all(|w| w[0] < w[1]));
    let mut moving = 0;
    for k in 0..frame.pos.len() {
        let i = set.id.iter().position(|&id| id == frame.id[k]).unwrap();
        assert_eq!(set.pos[i], frame.pos[k]);
        assert_eq!(set.kind[i], frame.kind[k]);
        assert_eq!(set.vel[i], frame.vel[k].map(|v| 2.0 * v));
        // The pressure doubles (the same sound speed here: the same case),
        // to the density's roundoff at ρ0 (1e-12 of it, times c0²).
        let (p, was) = (
            eos.pressure(set.density[i] - rho0),
            eos.pressure(frame.density[k] - rho0),
        );
        assert!(
            (p - 2.0 * was).abs() <= 1e-12 * rho0 * eos.c0 * eos.c0,
            "{p} against 2 × {was}"
        );
        moving += (frame.vel[k][0] != 0.0) as usize;
    }
    assert!(moving > 700, "the frame is of a flow: {moving} moving");
    // The report says where the run started.
    let warm = finished_run(
        &plates(20, &from(1.0)).replace("end 1 s", "end 0.002 s"),
        &base.path().join("b"),
    );
    assert!(warm.report.case.initial.contains("from the last frame of"));
    assert!(warm.report.case.initial.contains(&a.display().to_string()));
}

#[test]
fn a_warm_start_refuses_another_geometry_or_spacing() {
    let base = tempfile::tempdir().unwrap();
    let a = base.path().join("a");
    let text = plates(20, &frames_every("0.002 s")).replace("end 1 s", "end 0.002 s");
    finished_run(&text, &a);
    let refusal = |text: String| {
        let c = checked_case(&text);
        match pipeline::build(&c, true) {
            Ok(_) => panic!("accepted: {text}"),
            Err(e) => e.to_string(),
        }
    };
    let start = format!("initial from \"{}\"", a.display());
    // Another spacing: the report names it.
    let e = refusal(plates(21, &start));
    assert!(e.contains("spacing"), "{e}");
    // Without the report: the particle mass says it.
    std::fs::remove_file(a.join("report.json")).unwrap();
    let e = refusal(plates(21, &start));
    assert!(e.contains("mass"), "{e}");
    // Another gap, same spacing: the walls are elsewhere.
    let e = refusal(plates(20, &start).replace("gap 0.4 mm", "gap 0.42 mm"));
    assert!(e.contains("wall"), "{e}");
    // Another length: other fluid ids.
    let e = refusal(plates_of(20, 41, &start));
    assert!(e.contains("not this case's"), "{e}");
    // No run there.
    let e = refusal(plates(
        20,
        &format!("initial from \"{}\"", base.path().join("none").display()),
    ));
    assert!(e.contains("no such directory"), "{e}");
    // A run without frames.
    let b = base.path().join("b");
    finished_run(
        &plates(20, "output \"out\" { vtk off }").replace("end 1 s", "end 0.002 s"),
        &b,
    );
    let e = refusal(plates(20, &format!("initial from \"{}\"", b.display())));
    assert!(e.contains("no frames"), "{e}");
}

#[test]
fn an_inlet_outlet_run_starts_warm_and_the_cli_flag_overrides_the_file() {
    let base = tempfile::tempdir().unwrap();
    let a = base.path().join("a");
    let text = expansion(
        "initial developed\noutput \"out\" { vtk every 0.005 s flowrate at x = 0.6 mm, 2 mm }",
    )
    .replace("end 1 s", "end 0.01 s");
    finished_run(&text, &a);
    // `chan run --from a` on a file that says `initial rest`.
    let file = base.path().join("b.chan");
    std::fs::write(
        &file,
        text.replace("initial developed", "initial rest")
            .replace("end 0.01 s", "end 0.002 s")
            .replace("output \"out\"", "output \"b\""),
    )
    .unwrap();
    let out = support::chan(
        &[
            "run",
            "b.chan",
            "--backend",
            "cpu",
            "-q",
            "--from",
            "a",
            "--scale",
            "0.5",
        ],
        base.path(),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("start: from the last frame of a"),
        "{stderr}"
    );
    let report = std::fs::read_to_string(base.path().join("b/report.md")).unwrap();
    assert!(
        report
            .contains("**Started from** from the last frame of a, velocities and pressures × 0.5."),
        "{report}"
    );
    // --scale without --from is a usage error.
    let out = support::chan(&["run", "b.chan", "--scale", "2"], base.path());
    assert_eq!(out.status.code(), Some(2));
}

/// A warm start from a run without the packing shift into one with it is
/// warned about (the relaxation erases a pressure its packing does not
/// carry: a surge before the run settles); the same packing, or the shift
/// turned off, is not.
#[test]
fn a_warm_start_that_turns_the_packing_on_is_warned_about() {
    let base = tempfile::tempdir().unwrap();
    let a = base.path().join("a");
    let text = plates(
        20,
        "initial developed\noutput \"out\" { vtk every 0.001 s flowrate at x = 0.2 mm }",
    )
    .replace("end 1 s", "end 0.001 s");
    finished_run(&text, &a);
    let run_from_a = |physics: &str, name: &str| {
        let file = base.path().join(format!("{name}.chan"));
        std::fs::write(
            &file,
            format!("{text}physics {{ {physics} }}\n")
                .replace("initial developed", "initial from \"a\"")
                .replace("output \"out\"", &format!("output \"{name}\"")),
        )
        .unwrap();
        let out = support::chan(
            &["run", &format!("{name}.chan"), "--backend", "cpu", "-q"],
            base.path(),
        );
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(out.status.success(), "{stderr}");
        stderr
    };
    let on = run_from_a("shifting on", "on");
    assert!(
        on.contains("warning: the run in a had `shifting off`"),
        "{on}"
    );
    assert!(on.contains("initial developed"), "{on}");
    let same = run_from_a("shifting off", "same");
    assert!(!same.contains("warning:"), "{same}");
    // From the run that had it on, into one without: its packing carries
    // its pressure, and the continuity densities keep it.
    let text_on = std::fs::read_to_string(base.path().join("on.chan")).unwrap();
    std::fs::write(
        base.path().join("off.chan"),
        text_on
            .replace("initial from \"a\"", "initial from \"on\"")
            .replace("shifting on", "shifting off")
            .replace("output \"on\"", "output \"off\""),
    )
    .unwrap();
    let out = support::chan(&["run", "off.chan", "--backend", "cpu", "-q"], base.path());
    let off = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{off}");
    assert!(!off.contains("warning:"), "{off}");
}

#[test]
fn a_force_sweep_from_a_developed_start_chains_its_points() {
    let base = tempfile::tempdir().unwrap();
    let text = plates(
        20,
        "initial developed\noutput \"sw\" { vtk every 0.001 s flowrate at x = 0.2 mm }\n\
         sweep force 1e-3 m/s2, 2e-3 m/s2, 3e-3 m/s2",
    )
    .replace("end 1 s", "end 0.002 s");
    std::fs::write(base.path().join("sw.chan"), &text).unwrap();
    let out = support::chan(&["run", "sw.chan", "--backend", "cpu", "-q"], base.path());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("one after another"), "{stderr}");
    let md = std::fs::read_to_string(base.path().join("sw/sweep.md")).unwrap();
    let rows: Vec<&str> = md
        .lines()
        .filter(|l| l.starts_with("| 1e-3") || l.starts_with("| 2e-3") || l.starts_with("| 3e-3"))
        .collect();
    assert_eq!(rows.len(), 3, "{md}");
    assert!(
        rows[0].ends_with("| developed (the lubrication estimate) |"),
        "{md}"
    );
    assert!(
        rows[1].contains("from the last frame of sw/force_1, velocities and pressures × 2 |"),
        "{md}"
    );
    assert!(
        rows[2].contains("from the last frame of sw/force_2, velocities and pressures × 1.5 |"),
        "{md}"
    );
    // `chan run` runs it through `app::chain`: the same points, run by it
    // here into another directory, give the same frames and flow rates.
    let case = checked_case(&text);
    let sweep = case.sweep.clone().unwrap();
    let mut points = pipeline::sweep_points(&case, &case.name, sweep.param, &sweep.values);
    let here = base.path().join("here");
    let outs: Vec<_> = points.iter().map(|p| here.join(&p.dir)).collect();
    let settings = chan::app::chain::Settings {
        threads: 0,
        choice: chan::app::batch::Where::Cpu,
        quiet: true,
        checkpoints: chan::app::batch::Checkpoints::fresh(),
        input: None,
    };
    let ran = chan::app::chain::run(&mut points, &outs, 0, &sweep, &settings)
        .unwrap_or_else(|u| panic!("{}", u.error));
    assert_eq!(ran.len(), 3);
    for (k, r) in ran.iter().enumerate() {
        let d = r.result.as_ref().unwrap();
        let name = &r.job.case.name;
        let cli = base.path().join("sw").join(&points[k].dir);
        let last = d.result.frames.last().unwrap().1.clone();
        for f in ["flowrate.csv".to_string(), last] {
            let (a, b) = (cli.join(&f), outs[k].join(&f));
            assert!(
                std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
                "{name}: {} and {} differ",
                a.display(),
                b.display()
            );
        }
    }
    // `independent`: every point from the developed start, side by side;
    // the first point is the chain's first, the others are not.
    std::fs::write(
        base.path().join("ind.chan"),
        text.replace("3e-3 m/s2", "3e-3 m/s2 independent")
            .replace("\"sw\"", "\"ind\""),
    )
    .unwrap();
    let out = support::chan(&["run", "ind.chan", "--backend", "cpu", "-q"], base.path());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("one after another"), "{stderr}");
    let md = std::fs::read_to_string(base.path().join("ind/sweep.md")).unwrap();
    assert_eq!(
        md.matches("| developed (the lubrication estimate) |")
            .count(),
        3,
        "{md}"
    );
    let q = |dir: &str, k: usize| {
        std::fs::read(
            base.path()
                .join(dir)
                .join(&points[k].dir)
                .join("flowrate.csv"),
        )
        .unwrap()
    };
    assert!(
        q("ind", 0) == q("sw", 0),
        "the first point starts as the chain's"
    );
    assert!(
        q("ind", 2) != q("sw", 2),
        "the last point starts from its own start"
    );
    // The same sweep from rest runs its points each from rest.
    std::fs::write(
        base.path().join("rest.chan"),
        text.replace("initial developed", "")
            .replace("\"sw\"", "\"rest\""),
    )
    .unwrap();
    let out = support::chan(&["run", "rest.chan", "--backend", "cpu", "-q"], base.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(base.path().join("rest/sweep.md")).unwrap();
    assert_eq!(md.matches("| rest |").count(), 3, "{md}");
}

#[test]
fn developed_periodic_duct_is_the_series_of_eq_15a() {
    // A 3D rectangular duct, 10 × 14 across, periodic: eq. (15a) at every
    // fluid particle, ρ0 everywhere.
    let dp = 3e-5;
    let c = checked_case(&format!(
        "case duct\ndimensions 3\nfluid {{ density 1000 kg/m3 viscosity {NU} m2/s }}\n\
         channel {{ segment {{ length {} m rect {} m by {} m }} walls 4 layers }}\nperiodic\nforce 0.001 m/s2\n\
         particles {{ spacing {dp} m smoothing 1.0 }}\ntime {{ end 1 s }}\ninitial developed\n",
        12.0 * dp,
        14.0 * dp,
        10.0 * dp
    ));
    let set = built(&c);
    let r = &set.domain.segments[0];
    let exact = chan::analytic::Duct {
        width: r.y.1 - r.y.0,
        height: r.z.1 - r.z.0,
        g: c.body_force,
        nu: NU,
    };
    let (yc, zc) = ((r.y.0 + r.y.1) / 2.0, (r.z.0 + r.z.1) / 2.0);
    let u_max = exact.u(0.0, 0.0);
    let mut fluid = 0;
    for i in 0..set.len() {
        assert_eq!(set.density[i], set.domain.rho0);
        if set.kind[i] == Kind::Fluid {
            fluid += 1;
            let p = set.pos[i];
            let u = exact.u(p[1] - yc, p[2] - zc);
            assert!(
                (set.vel[i][0] - u).abs() <= 1e-9 * u_max,
                "{:?}: {} vs {u}",
                p,
                set.vel[i][0]
            );
        } else {
            assert_eq!(set.vel[i], [0.0; 3]);
        }
    }
    assert_eq!(fluid, 12 * 14 * 10);
}

#[test]
fn developed_periodic_expansion_has_zero_mean_pressure_continuous_around_the_module() {
    // Narrow, wide, narrow (10, 20, 10 across), periodic: the body force
    // less each segment's resistance; the mean over the fluid is zero.
    let c = checked_case(&format!(
        "case ec\ndimensions 2\nfluid {{ density 1000 kg/m3 viscosity {NU} m2/s }}\n\
         channel {{ segment a {{ length 1.2 mm gap 0.3 mm }} segment b {{ length 0.6 mm gap 0.6 mm }}\n\
         segment c {{ length 1.2 mm gap 0.3 mm }} align centre walls 4 layers }}\nperiodic\nforce 0.001 m/s2\n\
         particles {{ spacing 3e-5 m smoothing 1.0 }}\nphysics {{ diffusion 0.1 }}\ntime {{ end 1 s }}\ninitial developed\n"
    ));
    let set = built(&c);
    let e = eos(&c);
    let d = &set.domain;
    let est = chan::initial::estimate(&c, d);
    let fluid: Vec<usize> = (0..set.len())
        .filter(|&i| set.kind[i] == Kind::Fluid)
        .collect();
    let p: Vec<f64> = fluid
        .iter()
        .map(|&i| pressure(&e, set.density[i]))
        .collect();
    let scale = p.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    assert!(scale > 0.0);
    // Zero mean over the fluid (equal volumes), to the EOS round trip.
    let mean = p.iter().sum::<f64>() / p.len() as f64;
    assert!(mean.abs() < 1e-9 * scale, "mean {mean} of {scale}");
    // The wide segment's resistance is an eighth: the body force drives it,
    // and the narrow ones need more than the force gives.
    assert!(est.gradient[1] > 0.0 && est.gradient[0] < 0.0 && est.gradient[2] < 0.0);
    // Continuous at both steps and around the seam.
    let at = |s: usize, x: f64| est.p0[s] + est.gradient[s] * (x - est.ranges[s].0);
    for s in 0..2 {
        let x = est.ranges[s].1;
        assert!((at(s, x) - at(s + 1, x)).abs() < 1e-9 * scale);
    }
    assert!((at(2, est.ranges[2].1) - est.p0[0]).abs() < 1e-9 * scale);
    // Every particle at the estimate's pressure, the fluid at its segment's
    // profile for the estimate's flow rate.
    for (k, &i) in fluid.iter().enumerate() {
        assert!((p[k] - est.pressure(set.pos[i][0])).abs() < 1e-9 * scale);
    }
    let q = chan::analytic::lubrication(&d.as_built(&c)).0;
    assert!((est.q / q - 1.0).abs() < 1e-3, "{} vs {q}", est.q);
    let state = State::from_particles(&set);
    for x in [0.6e-3, 1.5e-3, 2.4e-3] {
        let measured = chan::run::probes::flow_rate(d, &state, x);
        // The analytic profile on n lattice rows carries 1 + 1/(2n²) of it.
        let n = (d.segments[d.segments.iter().position(|r| x < r.x.1).unwrap()].across()).0 as f64;
        let expect = est.q * (1.0 + 0.5 / (n * n));
        assert!(
            (measured / expect - 1.0).abs() < 1e-9,
            "x = {x}: {measured} vs {expect}"
        );
    }
}

#[test]
fn an_end_time_run_shorter_than_its_output_interval_reports_its_second_half() {
    // The output interval (0.15 s) is longer than the run (0.1 s): the final
    // flow rates average over the run's second half (the rows, a tenth of
    // an interval each, that cover it), not over the start-up.
    let c = checked_case(
        &plates(
            20,
            "output \"out\" { vtk every 0.15 s flowrate at x = 0.2 mm }",
        )
        .replace("end 1 s", "end 0.1 s"),
    );
    let set = built(&c);
    let dir = tempfile::tempdir().unwrap();
    let (_, r) = run_on_cpu(&c, &set, dir.path());
    assert_eq!(r.outcome, chan::run::Outcome::EndTime);
    let f = &r.flow_rates;
    let row = 0.015;
    assert!(
        f.final_window >= 0.5 * r.time - 1e-9 && f.final_window < 0.5 * r.time + row,
        "window {} of a {} s run",
        f.final_window,
        r.time
    );
    // From rest the flow still rises: the second half's mean is above the
    // mean of all the run's rows.
    let all: f64 = f.values.iter().map(|v| v[0]).sum::<f64>() / f.values.len() as f64;
    assert!(f.final_mean.as_ref().unwrap()[0] > all);
}
