//! What the test files share: `Case` values built directly in Rust (the
//! geometry tests and the fill benchmark), a case from `.chan` text that must
//! check clean, the `chan` binary run in a directory, and the GPU adapter
//! (required where `CHAN_REQUIRE_GPU` is set, as CI does).
// Each test file uses its own part of this.
#![allow(dead_code)]

use chan::case::*;
use std::path::PathBuf;

/// A segment: length along x, width (y), height (z; ignored in 2D), in m.
#[derive(Debug, Clone, Copy)]
pub struct Seg {
    pub len: f64,
    pub w: f64,
    pub h: f64,
}

pub fn seg(len: f64, w: f64, h: f64) -> Seg {
    Seg { len, w, h }
}

/// The span given to segment `s`: distinct per segment so tests can tell
/// which one an error points at.
pub fn seg_span(s: usize) -> Span {
    (1000 + 100 * s, 1000 + 100 * s + 40)
}

pub fn periodic() -> XBoundary {
    XBoundary::Periodic
}

pub fn inlet_outlet(velocity: f64, inlet_layers: usize, outlet_layers: usize) -> XBoundary {
    XBoundary::InletOutlet {
        inlet: Inlet {
            velocity,
            buffer_layers: inlet_layers,
        },
        outlet: Outlet {
            pressure: 0.0,
            buffer_layers: outlet_layers,
        },
    }
}

/// A water case with the given channel; everything not geometric is a
/// plausible default.
pub fn case(
    dim: usize,
    dp: f64,
    segs: &[Seg],
    align: Align,
    wall_layers: usize,
    x_boundary: XBoundary,
) -> Case {
    let segments = segs
        .iter()
        .enumerate()
        .map(|(s, g)| Segment {
            name: format!("s{s}"),
            length: g.len,
            section: if dim == 2 {
                Section::Gap(g.w)
            } else {
                Section::Rect {
                    width: g.w,
                    height: g.h,
                }
            },
            span: seg_span(s),
        })
        .collect();
    Case {
        name: "test".into(),
        dim,
        fluid: Fluid {
            name: "water".into(),
            density: 1000.0,
            viscosity: 1e-6,
        },
        channel: Channel {
            start: 0.0,
            segments,
            align,
            wall_layers,
        },
        x_boundary,
        body_force: 0.001,
        particles: Particles {
            spacing: dp,
            smoothing: 1.2,
        },
        physics: Physics {
            viscosity: ViscosityModel::Laminar,
            wall: WallModel::NoSlip,
            sound: SoundSpeed::Auto,
            diffusion: None,
            shifting: None,
            pressure: PressureGradient::Plain,
            continuity: ContinuityForm::Plain,
        },
        time: Time {
            integrator: Integrator::Symplectic,
            cfl: 0.2,
            end: 1.0,
            steady: None,
        },
        output: Output {
            dir: PathBuf::from("out/test"),
            vtk_every: None,
            probes: Vec::new(),
        },
        sweep: None,
        initial: Initial::Rest,
        overrides: Vec::new(),
    }
}

/// The paper's 3D periodic expansion/contraction module (section 3.2.4):
/// 0.4925 mm square (x = 0–4 mm), 0.985 mm square (4–8 mm), 0.4925 mm
/// (8–12 mm), 5 wall layers, dp = 2.98e-5 m. Each part is 134 dp (3.9932 mm)
/// so the periodic module is a whole number of dp (402 dp = 11.98 mm).
/// `modules` repeats it along x.
pub fn expansion_contraction_3d(modules: usize) -> Case {
    let dp = 2.98e-5;
    let part = 134.0 * dp;
    let narrow = seg(part, 0.4925e-3, 0.4925e-3);
    let wide = seg(part, 0.985e-3, 0.985e-3);
    let segs: Vec<Seg> = (0..modules).flat_map(|_| [narrow, wide, narrow]).collect();
    case(3, dp, &segs, Align::Centre, 5, periodic())
}

/// The case a `.chan` text describes; the text must check without errors.
pub fn checked_case(src: &str) -> Case {
    let c = chan::lang::check::check_source(src);
    assert!(!c.has_errors(), "{:#?}", c.diagnostics);
    c.case.expect("a clean check gives a case")
}

/// The `chan` binary run with `args` in `dir`.
pub fn chan(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_chan"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("chan runs")
}

/// `chan ARGS` in `dir`, which must succeed (its stderr says why not).
pub fn chan_ok(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    let out = chan(args, dir);
    assert!(
        out.status.success(),
        "chan {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Sends `signal` to `child` once `path` exists (which must happen while
/// it runs, within a minute), and waits for it.
#[cfg(unix)]
pub fn signal_once_written(
    mut child: std::process::Child,
    path: &std::path::Path,
    signal: i32,
) -> std::process::Output {
    use std::time::{Duration, Instant};
    let t0 = Instant::now();
    while !path.exists() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended first");
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no {}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(unsafe { libc::kill(child.id() as i32, signal) }, 0);
    child.wait_with_output().unwrap()
}

/// The GPU adapter, or None (the test skips, saying so); with
/// `CHAN_REQUIRE_GPU` set a missing adapter fails the test instead.
pub fn gpu() -> Option<chan::gpu::Gpu> {
    match chan::gpu::Gpu::new() {
        Ok(g) => Some(g),
        Err(e) if std::env::var_os("CHAN_REQUIRE_GPU").is_some() => panic!("{e}"),
        Err(e) => {
            eprintln!("GPU test skipped: {e}");
            None
        }
    }
}

/// A whole run of a built case on the CPU (every core), its outputs written
/// into `dir`: the backend after the run and what the run measured.
pub fn run_on_cpu(
    c: &Case,
    set: &chan::geometry::ParticleSet,
    dir: &std::path::Path,
) -> (chan::engine::cpu::CpuBackend, chan::run::RunResult) {
    let params = chan::engine::Params::new(c, &set.domain);
    let mut b = chan::engine::cpu::CpuBackend::new(
        params.clone(),
        set.domain.clone(),
        chan::engine::State::from_particles(set),
        0,
    );
    let opts = chan::run::RunOptions {
        out: dir.to_path_buf(),
        progress: false,
    };
    let r = chan::run::run(c, set, &params, &mut b, &opts).expect("the run writes its outputs");
    (b, r)
}
