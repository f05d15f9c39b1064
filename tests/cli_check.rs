//! `chan check` as a promise that the case runs: its summary gives the size
//! and cost of the run, what compile and run refuse it refuses first, no
//! input reaches an allocation abort or a panic, and `--set` overrides are
//! checked like the file.

mod support;
use chan::lang::check::check_source;
use std::path::Path;
use std::process::Output;
use support::chan;

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn repo(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// A run of a few steps: 13 columns of 10 particles, 3 wall layers.
const TINY: &str = "case tiny
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel { segment { length 0.52 mm  gap 0.4 mm }  walls 3 layers }
periodic
force 0.01 m/s2
particles { spacing 4e-5 m  smoothing 1.0 }
time { end 2e-3 s }
output \"res\" { vtk off  flowrate at x = 0.25 mm }
";

fn tiny_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.chan"), TINY).unwrap();
    dir
}

#[test]
fn summary_gives_the_particle_total_memory_steps_and_frames() {
    let path = repo("examples/plates2d_periodic.chan");
    let out = chan(&["check", path.to_str().unwrap()], Path::new("."));
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    // The total is the built set's; the estimate's figures are its own.
    let case = chan::lang::check::load_case(&path).unwrap();
    let set = chan::geometry::build(&case).unwrap();
    let c = set.counts();
    let plan = chan::geometry::plan(&case).unwrap();
    let e = chan::estimate::estimate(&case, &plan);
    for want in [
        format!(
            "{} particles ({} fluid, {} wall)",
            set.len(),
            c.fluid,
            c.wall
        ),
        format!(
            "about {} of memory",
            chan::estimate::bytes(set.len() as f64 * chan::estimate::bytes_per_particle(&case))
        ),
        format!("about {} steps", chan::io::format::sig(e.steps, 3)),
        format!("{} VTK frames", 1.0 + (case.time.end / 0.25).round()),
    ] {
        assert!(stdout.contains(&want), "no {want:?} in\n{stdout}");
    }
    // dt is the engine's rule at the start: the viscous limit binds here.
    let h = case.smoothing_length();
    let visc = chan::physics::timestep::viscous_limit(h, 1e-6, None);
    assert!((e.dt - visc).abs() < 1e-12 * visc, "{} {visc}", e.dt);
}

#[test]
fn the_plan_counts_what_the_build_places() {
    for f in std::fs::read_dir(repo("examples")).unwrap() {
        let p = f.unwrap().path();
        if p.extension().is_none_or(|e| e != "chan") {
            continue;
        }
        let case = chan::lang::check::load_case(&p).unwrap();
        let plan = chan::geometry::plan(&case).unwrap();
        let set = chan::geometry::build(&case).unwrap();
        assert_eq!(plan.counts, set.counts(), "{}", p.display());
    }
}

#[test]
fn many_steps_and_many_frames_are_warned_of_at_their_items() {
    let src = TINY
        .replace("end 2e-3 s", "end 1e4 s")
        .replace("vtk off", "vtk every 1 s");
    let checked = check_source(&src);
    assert!(!checked.has_errors(), "{:?}", checked.diagnostics);
    let at = |code: &str| {
        let d = checked
            .diagnostics
            .iter()
            .find(|d| d.code == code)
            .unwrap_or_else(|| panic!("no {code}: {:?}", checked.diagnostics));
        &src[d.span.0..d.span.1]
    };
    assert_eq!(at("chan::many_steps"), "1e4 s");
    assert_eq!(at("chan::many_frames"), "vtk every 1 s");
    // Below the thresholds: nothing.
    let quiet = check_source(TINY);
    assert!(
        !quiet
            .diagnostics
            .iter()
            .any(|d| d.code == "chan::many_steps" || d.code == "chan::many_frames"),
        "{:?}",
        quiet.diagnostics
    );
}

#[test]
fn a_case_too_big_for_memory_is_refused_not_aborted() {
    let bad = repo("tests/bad/too_big_for_memory.chan");
    let dir = tempfile::tempdir().unwrap();
    for cmd in ["check", "compile", "run"] {
        let out = chan(&[cmd, bad.to_str().unwrap()], dir.path());
        assert_eq!(out.status.code(), Some(1), "{cmd}: {}", text(&out));
        assert!(
            text(&out).contains("chan::too_big"),
            "{cmd}: {}",
            text(&out)
        );
    }
    // geometry::build refuses by itself, before allocating.
    let mut case = chan::lang::check::load_case(repo("examples/duct3d_periodic.chan")).unwrap();
    case.particles.spacing = 1.5e-6;
    case.channel.segments[0].length = 6666.0 * 1.5e-6;
    case.output.probes.clear();
    let t = std::time::Instant::now();
    let e = chan::geometry::build(&case).unwrap_err();
    assert_eq!(e.at, chan::geometry::At::Spacing, "{e}");
    assert!(t.elapsed().as_secs_f64() < 5.0, "{:?}", t.elapsed());
}

#[test]
fn more_segments_than_the_tags_hold_is_refused_at_the_first_untagged_one() {
    let n = u16::MAX as usize + 1;
    let mut src = String::from(
        "case many\ndimensions 2\nfluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }\nchannel {\n",
    );
    for _ in 0..n {
        src.push_str("segment { length 0.04 mm  gap 0.8 mm }\n");
    }
    src.push_str(
        "walls 3 layers }\ninlet { velocity 1e-4 m/s  buffer 3 layers }\noutlet { buffer 3 layers }\n\
         physics { diffusion 0.1 }\nparticles { spacing 4e-5 m }\ntime { end 1 s }\n",
    );
    let checked = check_source(&src);
    let d = checked
        .diagnostics
        .iter()
        .find(|d| d.code == "chan::geometry")
        .unwrap_or_else(|| panic!("{:?}", checked.diagnostics));
    let nth = src.match_indices("segment").nth(n - 1).unwrap().0;
    assert_eq!(d.span, (nth, nth + "segment".len()), "{}", d.message);
    assert!(d.message.contains("65535"), "{}", d.message);
}

#[test]
fn threads_beyond_the_cores_are_capped_with_a_note() {
    let dir = tiny_dir();
    for threads in ["1000", "18446744073709551615"] {
        let out = chan(
            &[
                "run",
                "c.chan",
                "--backend",
                "cpu",
                "--threads",
                threads,
                "-q",
            ],
            dir.path(),
        );
        assert_eq!(out.status.code(), Some(0), "{}", text(&out));
        assert!(
            text(&out).contains(&format!("note: --threads {threads} is more than")),
            "{}",
            text(&out)
        );
    }
}

#[test]
fn far_starts_are_diagnosed_not_panicked_on() {
    let dir = tempfile::tempdir().unwrap();
    for start in ["1e300 m", "1e12 m"] {
        let src = TINY.replace("channel {", &format!("channel {{ start {start}"));
        let src = src.replace("flowrate at x = 0.25 mm", "");
        std::fs::write(dir.path().join("c.chan"), src).unwrap();
        let out = chan(&["run", "c.chan", "--backend", "cpu", "-q"], dir.path());
        assert_eq!(out.status.code(), Some(1), "{start}: {}", text(&out));
        assert!(
            text(&out).contains("chan::unresolved_positions"),
            "{start}: {}",
            text(&out)
        );
    }
}

#[test]
fn set_overrides_an_item_and_is_checked_like_the_file() {
    let dir = tiny_dir();
    // Applied: the summary shows the new end time and spacing.
    let out = chan(
        &[
            "check",
            "c.chan",
            "--set",
            "end=0.5 s",
            "--set",
            "spacing=2e-5m",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", text(&out));
    let s = text(&out);
    assert!(s.contains("end 0.5 s") && s.contains("dp = 2e-5 m"), "{s}");
    // A bad value gets the file's diagnostic, naming the override.
    let out = chan(&["check", "c.chan", "--set", "spacing=2e-5"], dir.path());
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let s = text(&out);
    assert!(
        s.contains("chan::missing_unit") && s.contains("from --set spacing=2e-5"),
        "{s}"
    );
    // Cross checks see the override too: smoothing 5 needs 15 wall layers.
    let out = chan(&["check", "c.chan", "--set", "smoothing=5"], dir.path());
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        text(&out).contains("chan::too_few_wall_layers"),
        "{}",
        text(&out)
    );
    // An unknown key or a repeated one is a usage error.
    for args in [
        &["check", "c.chan", "--set", "ends=1s"][..],
        &["check", "c.chan", "--set", "end=1s", "--set", "end=2s"][..],
    ] {
        let out = chan(args, dir.path());
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
    }
    // A run takes them: it ends at the overridden time.
    let out = chan(
        &[
            "run",
            "c.chan",
            "--backend",
            "cpu",
            "-q",
            "--set",
            "end=1e-3s",
        ],
        dir.path(),
    );
    assert!(out.status.success(), "{}", text(&out));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("res/report.json")).unwrap())
            .unwrap();
    let t = report["simulated_time"].as_f64().unwrap();
    assert!((1e-3..1.5e-3).contains(&t), "{t}");
}

#[test]
fn set_records_the_overrides_on_the_case() {
    let dir = tiny_dir();
    let sets = [
        chan::lang::overrides::parse("end=0.2 s").unwrap(),
        chan::lang::overrides::parse("walls=4").unwrap(),
    ];
    let src = std::fs::read_to_string(dir.path().join("c.chan")).unwrap();
    let (_, checked) = chan::lang::overrides::check(&src, &sets);
    let case = checked.case.unwrap();
    assert_eq!(case.time.end, 0.2);
    assert_eq!(case.channel.wall_layers, 4);
    assert_eq!(case.overrides, ["end=0.2 s", "walls=4"]);
    // The file alone records none.
    assert!(check_source(&src).case.unwrap().overrides.is_empty());
}
