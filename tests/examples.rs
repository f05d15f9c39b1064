//! The shipped examples check clean, and `chan check` keeps its promises:
//! exit codes, the summary on stdout, diagnostics on stderr with file and line.

use chan::lang::check::{check_bytes, check_source};
use chan::lang::diagnostic::Severity;
use std::path::PathBuf;
use std::process::{Command, Output};

const PAPER_CASES: &[&str] = &[
    "plates2d_periodic",
    "plates2d_developing",
    "expansion2d",
    "expansion_contraction2d",
    "duct3d_periodic",
    "duct3d_developing",
    "expansion3d",
    "expansion_contraction3d",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn examples() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("examples"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "chan"))
        .collect();
    v.sort();
    v
}

fn chan(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_chan"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run chan")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn every_example_checks_without_errors() {
    let files = examples();
    for name in PAPER_CASES {
        assert!(
            files.iter().any(|f| f.file_stem().unwrap() == *name),
            "examples/{name}.chan is missing"
        );
    }
    for f in &files {
        let (_, checked) = check_bytes(&std::fs::read(f).unwrap());
        let errors: Vec<_> = checked
            .diagnostics
            .iter()
            .filter(|d| d.is_error())
            .collect();
        assert!(errors.is_empty(), "{}: {errors:#?}", f.display());
        let case = checked
            .case
            .unwrap_or_else(|| panic!("{}: no case", f.display()));
        assert_eq!(
            case.name,
            f.file_stem().unwrap().to_str().unwrap(),
            "{}: the case is named after its file",
            f.display()
        );
    }
}

#[test]
fn check_exits_0_on_an_example_and_prints_the_summary() {
    let out = chan(&[
        "check",
        "--color",
        "never",
        "examples/plates2d_periodic.chan",
    ]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    // h = coefh·√dim·dp, particles across the narrowest section, wall layers
    // given vs needed.
    for want in [
        "h = 1 × √2 × dp",
        "49 across the narrowest section",
        "accuracy   ≈ +",
        "in Q at 49 across (chan's periodic plates: ",
        "4 layers given, 3 needed",
        "periodic in x",
        "examples/plates2d_periodic.chan: ok",
    ] {
        assert!(stdout.contains(want), "summary lacks {want:?}:\n{stdout}");
    }
    // Every example passes through the CLI too, all in one call.
    let files = examples();
    let mut args = vec!["check", "--quiet", "--color", "never"];
    args.extend(files.iter().map(|f| f.to_str().unwrap()));
    let out = chan(&args);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(
        !text(&out.stdout).contains("particles  dp"),
        "--quiet printed a summary"
    );
}

#[test]
fn check_exits_1_on_a_bad_file_with_file_and_line_on_stderr() {
    let out = chan(&["check", "--color", "never", "tests/bad/unknown_fluid.chan"]);
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    // `densty` is on line 6, column 15 of that file.
    for want in [
        "chan::unknown_keyword",
        "tests/bad/unknown_fluid.chan:6:15",
        "did you mean `density`?",
        "1 error(s)",
    ] {
        assert!(stderr.contains(want), "stderr lacks {want:?}:\n{stderr}");
    }
    assert!(
        !text(&out.stdout).contains("chan::"),
        "diagnostics went to stdout"
    );
    // Non-UTF-8 input is a case error too, not an I/O error.
    let out = chan(&["check", "--color", "never", "tests/bad/garbage_png.bin"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("garbage_png.bin:1:1"));
}

#[test]
fn check_exits_2_on_a_missing_file_and_on_bad_usage() {
    let out = chan(&["check", "no/such/case.chan"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("no/such/case.chan"));
    // A missing file outranks a bad one and a good one.
    let out = chan(&[
        "check",
        "examples/plates2d_periodic.chan",
        "tests/bad/unknown_fluid.chan",
        "no/such/case.chan",
    ]);
    assert_eq!(out.status.code(), Some(2));
    for usage in [
        &[][..],
        &["check"][..],
        &["check", "--bogus", "examples/plates2d_periodic.chan"][..],
        &["frobnicate"][..],
        &[
            "check",
            "--color",
            "sometimes",
            "examples/plates2d_periodic.chan",
        ][..],
    ] {
        let out = chan(usage);
        assert_eq!(out.status.code(), Some(2), "chan {usage:?}");
    }
    assert_eq!(chan(&["--help"]).status.code(), Some(0));
}

/// The plates case with dp = 60 µm: 0.985 mm / 60 µm = 16 particles across.
fn coarse_case() -> String {
    let src = std::fs::read_to_string(root().join("examples/plates2d_periodic.chan")).unwrap();
    assert!(src.contains("spacing 2e-5 m"));
    src.replace("spacing 2e-5 m", "spacing 6e-5 m")
}

#[test]
fn ten_to_nineteen_particles_across_is_a_warning() {
    let checked = check_source(&coarse_case());
    let coarse: Vec<_> = checked
        .diagnostics
        .iter()
        .filter(|d| d.code == "chan::coarse")
        .collect();
    assert_eq!(coarse.len(), 1, "{:#?}", checked.diagnostics);
    assert_eq!(coarse[0].severity, Severity::Warning);
    assert!(coarse[0].message.contains("only 16 particles across"));
    // With the error chan measured at 16 across, and at 20 (the help's
    // spacing), from its convergence study of the plates.
    let plates = chan::accuracy::Convergence::for_dim(2);
    let want = format!(
        "expect the flow rate about {:+.1}% off (chan's periodic plates at 16 across)",
        100.0 * plates.at(985.0 / 60.0)
    );
    assert!(coarse[0].message.ends_with(&want), "{}", coarse[0].message);
    let help = coarse[0].help.as_deref().unwrap();
    let want = format!("20 across (about {:+.1}%)", 100.0 * plates.at(20.0));
    assert!(help.ends_with(&want), "{help}");
    // DBC walls: not what was measured, so no figure.
    let dbc = check_source(&coarse_case().replace("boundary noslip", "boundary dbc"));
    let d = dbc.diagnostics.iter().find(|d| d.code == "chan::coarse");
    assert!(
        d.unwrap()
            .message
            .ends_with("expect errors of several percent"),
        "{:#?}",
        dbc.diagnostics
    );
    assert!(!checked.has_errors(), "{:#?}", checked.diagnostics);
    assert_eq!(
        checked
            .case
            .expect("a warning keeps the case")
            .particles_across(),
        16
    );

    // 9.85 rounds to 10: still a warning; 0.985 mm / 0.11 mm = 9: an error.
    // (The periodic length must stay a whole number of dp: 41 × 9.85e-5 m.)
    let ten = coarse_case()
        .replace("spacing 6e-5 m", "spacing 9.85e-5 m")
        .replace("length 4.08 mm", "length 4.0385 mm");
    let checked = check_source(&ten);
    assert!(checked.case.is_some(), "{:#?}", checked.diagnostics);
    let nine = coarse_case().replace("spacing 6e-5 m", "spacing 1.1e-4 m");
    let checked = check_source(&nine);
    assert!(checked.case.is_none());
    assert!(checked
        .diagnostics
        .iter()
        .any(|d| d.code == "chan::too_coarse" && d.is_error()));
}

/// An inlet/outlet case without density diffusion is warned about, at its
/// `inlet`; with it, or in a periodic case, not.
#[test]
fn an_inlet_without_density_diffusion_is_a_warning() {
    let warned = |src: &str| {
        let checked = check_source(src);
        assert!(checked.case.is_some(), "{:#?}", checked.diagnostics);
        checked
            .diagnostics
            .into_iter()
            .filter(|d| d.code == "chan::no_diffusion")
            .collect::<Vec<_>>()
    };
    let src = std::fs::read_to_string(root().join("examples/expansion2d.chan")).unwrap();
    assert!(src.contains("  diffusion 0.1 }"));
    assert!(warned(&src).is_empty());
    for without in [
        src.replace("diffusion 0.1", "diffusion off"),
        src.replace("  diffusion 0.1 }", " }"),
    ] {
        let d = warned(&without);
        assert_eq!(d.len(), 1, "{d:#?}");
        assert_eq!(d[0].severity, Severity::Warning);
        assert_eq!(&without[d[0].span.0..d[0].span.1], "inlet");
        assert!(d[0].help.as_deref().unwrap().contains("diffusion 0.1"));
    }
    let periodic = std::fs::read_to_string(root().join("examples/plates2d_periodic.chan")).unwrap();
    assert!(periodic.contains("diffusion off"));
    assert!(warned(&periodic).is_empty());
}

/// A force sweep from a developed start without frames cannot chain its
/// points: warned about at the sweep's first value, with the fix; with
/// frames, from rest, or `independent`, not. The summary says how the
/// points run.
#[test]
fn a_sweep_that_cannot_chain_is_a_warning() {
    let check = |src: &str| {
        let checked = check_source(src);
        assert!(checked.case.is_some(), "{:#?}", checked.diagnostics);
        let warned: Vec<_> = checked
            .diagnostics
            .into_iter()
            .filter(|d| d.code == "chan::sweep_unchained")
            .collect();
        let summary = chan::app::summary::case_summary(checked.case.as_ref().unwrap());
        (warned, summary)
    };
    let src = std::fs::read_to_string(root().join("examples/duct3d_fre.chan")).unwrap();
    assert!(src.contains("initial developed") && src.contains("    vtk every 1 s\n"));
    let (w, summary) = check(&src);
    assert!(w.is_empty(), "{w:#?}");
    assert!(summary.contains("one after another"), "{summary}");
    let without = src.replace("    vtk every 1 s\n", "    vtk off\n");
    let (w, summary) = check(&without);
    assert_eq!(w.len(), 1, "{w:#?}");
    assert_eq!(w[0].severity, Severity::Warning);
    assert_eq!(&without[w[0].span.0..w[0].span.1], "0.001 m/s2");
    assert!(w[0].help.as_deref().unwrap().contains("vtk every"));
    assert!(summary.contains("side by side"), "{summary}");
    let (w, _) = check(&without.replace("initial developed\n", ""));
    assert!(w.is_empty(), "{w:#?}");
    // `independent` asks for side by side: said, with frames or without.
    let sweep = src.lines().find(|l| l.starts_with("sweep force")).unwrap();
    for text in [&src, &without] {
        let (w, summary) = check(&text.replace(sweep, &format!("{sweep} independent")));
        assert!(w.is_empty(), "{w:#?}");
        assert!(summary.contains("side by side"), "{summary}");
    }
}

/// `physics { shifting on|off }` decides the packing; without it, on with an
/// inlet and off when periodic. The summary says which, and whether by default.
#[test]
fn shifting_is_the_cases_choice_with_a_default_by_its_boundaries() {
    let case = |src: &str| {
        let checked = check_source(src);
        checked
            .case
            .unwrap_or_else(|| panic!("{:#?}", checked.diagnostics))
    };
    let periodic = std::fs::read_to_string(root().join("examples/plates2d_periodic.chan")).unwrap();
    let inflow = std::fs::read_to_string(root().join("examples/expansion2d.chan")).unwrap();
    for (src, default) in [(&periodic, false), (&inflow, true)] {
        let c = case(src);
        assert_eq!(c.relaxes_density(), default);
        let summary = chan::app::summary::case_summary(&c);
        let word = if default {
            "on (the default"
        } else {
            "off (the default"
        };
        assert!(summary.contains(&format!("shifting {word}")), "{summary}");
        for (say, on) in [("on", true), ("off", false)] {
            let said = src.replacen("physics   {", &format!("physics   {{ shifting {say} "), 1);
            assert_ne!(&said, src);
            let c = case(&said);
            assert_eq!(c.relaxes_density(), on, "{said}");
            let summary = chan::app::summary::case_summary(&c);
            assert!(summary.contains(&format!("shifting {say}\n")), "{summary}");
        }
    }
}

#[test]
fn deny_warnings_turns_a_warning_into_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("coarse.chan");
    std::fs::write(&path, coarse_case()).unwrap();
    let p = path.to_str().unwrap();
    let out = chan(&["check", "--color", "never", p]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("chan::coarse"));
    assert!(text(&out.stdout).contains("ok (1 warning(s))"));
    let out = chan(&["check", "--deny-warnings", "--color", "never", p]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("0 error(s), 1 warning(s)"));
    // A clean case is unaffected.
    let out = chan(&[
        "check",
        "--deny-warnings",
        "examples/plates2d_periodic.chan",
    ]);
    assert_eq!(out.status.code(), Some(0));
}

/// `chan reference`: on the periodic plates the steady Stokes flow is plane
/// Poiseuille through the gap as built, to rounding; a 3D case is refused.
#[test]
fn reference_solves_the_plates_as_built_and_refuses_3d() {
    let out = chan(&["reference", "examples/plates2d_periodic.chan"]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    let case = chan::validate::load(&root().join("examples/plates2d_periodic.chan")).unwrap();
    let built = chan::geometry::as_built(&case).unwrap();
    let chan::case::Section::Gap(gap) = built.channel.segments[0].section else {
        panic!("plates")
    };
    let exact = case.body_force * gap.powi(3) / (12.0 * case.fluid.viscosity);
    let line = stdout
        .lines()
        .find(|l| l.contains("mean over the channel"))
        .unwrap_or_else(|| panic!("{stdout}"));
    let q: f64 = line
        .split(": ")
        .nth(1)
        .and_then(|v| v.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    assert!((q / exact - 1.0).abs() < 1e-7, "{q} against {exact}");
    assert_eq!(
        stdout.matches("cells across the narrowest section").count(),
        3
    );
    // The developed profile's centre: 1.5·Q/H to rounding.
    let centre = |stdout: &str, x: &str| -> f64 {
        let line = stdout
            .lines()
            .find(|l| l.contains("u_centre") && l.contains(&format!("at x = {x} mm")))
            .unwrap_or_else(|| panic!("{stdout}"));
        line.split(", ")
            .nth(1)
            .and_then(|v| v.split('%').next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("{line}"))
    };
    assert!(centre(&stdout, "2").abs() < 1e-5, "{stdout}");
    // A plug inflow 0.61 gaps downstream of the inlet: creeping entrance
    // flow reaches 99% of its developed centre velocity at 0.63 gaps (Durst
    // et al. 2005, Re → 0); 2 mm on it is developed.
    let dir = tempfile::tempdir().unwrap();
    let case_text = std::fs::read_to_string(root().join("examples/plates2d_developing.chan"))
        .unwrap()
        .replace(
            "profile at x = 2 mm along y",
            "profile at x = 0.6 mm along y\n    profile at x = 2 mm along y",
        );
    std::fs::write(dir.path().join("dev.chan"), case_text).unwrap();
    let out = chan(&["reference", dir.path().join("dev.chan").to_str().unwrap()]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    let near = centre(&stdout, "0.6");
    assert!((-1.5..-0.8).contains(&near), "{stdout}");
    assert!(centre(&stdout, "2").abs() < 1e-3, "{stdout}");
    let out = chan(&["reference", "examples/duct3d_periodic.chan"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr).contains("2D only"),
        "{}",
        text(&out.stderr)
    );
}
