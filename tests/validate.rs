//! `chan validate`: the paper's manifest is complete and builds; a small
//! manifest runs end to end, writes the document with its figures, and is
//! read back rather than rerun with `--reuse`.

mod support;
use chan::validate::manifest::{Manifest, Quantity};
use std::path::Path;
use support::chan;

/// `chan validate m.toml`, work `runs`, docs `docs`, CPU, quiet.
const ARGS: [&str; 9] = [
    "validate",
    "m.toml",
    "--work",
    "runs",
    "--docs",
    "docs",
    "--backend",
    "cpu",
    "-q",
];

/// `chan validate m.toml` in `d` (work `runs`, docs `docs`, CPU), with
/// `--reuse` or not; asserts that it succeeds and returns its stderr.
fn validate(d: &Path, reuse: bool) -> String {
    let mut args = ARGS.to_vec();
    if reuse {
        args.push("--reuse");
    }
    let out = chan(&args, d);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    stderr
}

fn manifest_path() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/paper.toml")
}

#[test]
fn the_papers_manifest_covers_its_eight_cases_and_every_run_builds() {
    let path = manifest_path();
    let m = Manifest::load(&path).unwrap();
    let work = tempfile::tempdir().unwrap();
    let mut examples = std::collections::BTreeSet::new();
    for e in &m.cases {
        let runs = chan::validate::plan(e, path.parent().unwrap(), work.path())
            .unwrap_or_else(|err| panic!("{}: {err}", e.name));
        examples.insert(e.example.clone());
        assert!(runs.baseline().is_some(), "{}", e.name);
        for t in &e.target {
            match t.quantity {
                // The issue's fit is over at least four forces.
                Quantity::FRe => assert!(runs.points.len() >= 4, "{}", e.name),
                Quantity::Linearity => assert!(runs.points.len() >= 2, "{}", e.name),
                Quantity::StationFlowRate | Quantity::MeanVelocity => {
                    let x = t.at.expect("a station quantity names its station");
                    let base = runs.baseline().unwrap();
                    let stations = base.job.case.output.probes.iter().flat_map(|p| match p {
                        chan::case::Probe::FlowRate { stations, .. } => stations.clone(),
                        _ => Vec::new(),
                    });
                    assert!(
                        stations.into_iter().any(|s| (s - x).abs() < 1e-12),
                        "{}: no flowrate probe at x = {x}",
                        e.name
                    );
                }
                _ => {}
            }
            if let Some(w) = t.within {
                assert!(w > 0.0 && w < 0.05, "{}: target {w}", e.name);
            }
        }
        // A coarser spacing says why.
        assert_eq!(e.spacing.is_some(), e.spacing_why.is_some(), "{}", e.name);
    }
    // Tables 1 and 3: eight cases, one example each (the f–Re sweeps reuse
    // or extend them).
    for name in [
        "plates2d_periodic",
        "plates2d_developing",
        "expansion2d",
        "expansion_contraction2d",
        "duct3d_periodic",
        "duct3d_developing",
        "expansion3d",
        "expansion_contraction3d",
    ] {
        let e = m.cases.iter().find(|e| e.name == name).unwrap();
        assert!(
            e.paper_np.is_some() && e.paper_gpu_minutes.is_some(),
            "{name}"
        );
        assert!(examples.contains(&format!("{name}.chan")), "{name}");
    }
}

#[test]
fn a_periodic_module_stays_whole_at_another_spacing() {
    let case =
        chan::validate::load(&manifest_path().with_file_name("duct3d_periodic.chan")).unwrap();
    let (c, stretched) = chan::geometry::at_spacing(&case, 4.925e-5);
    let total: f64 = c.channel.segments.iter().map(|s| s.length).sum();
    let n = total / 4.925e-5;
    assert!((n - n.round()).abs() < 1e-9, "{n}");
    assert!(stretched.is_some_and(|s| s.contains("spacings")));
    chan::geometry::build(&c).unwrap();
}

/// A periodic module 20 dp long at its own spacing and a whole number of
/// neither swept spacing (13.3 and 16.7 of them).
const MODULE: &str = "case module
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel { segment plates { length 0.4 mm  gap 0.3 mm }  walls 3 layers }
periodic
force 0.01 m/s2
particles { spacing 2e-5 m }
physics { boundary noslip }
time { end 0.1 s }
output \"res\" { vtk off  flowrate at x = 0.1 mm }
sweep spacing 3e-5 m, 2.4e-5 m
";

#[test]
fn a_spacing_sweep_gets_the_module_validation_gets() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("module.chan"), MODULE).unwrap();
    std::fs::write(
        d.join("m.toml"),
        "paper = \"p\"\npaper_hardware = \"h\"\n[[case]]\nname = \"module\"\n\
         example = \"module.chan\"\ntitle = \"t\"\nsource = \"s\"\n\
         convergence = [3e-5, 2.4e-5]\n",
    )
    .unwrap();
    let m = Manifest::load(&d.join("m.toml")).unwrap();
    // The sweep's points (as `chan run` makes them) and the convergence
    // runs (as validation makes them) at the same two spacings.
    let runs = chan::validate::plan(&m.cases[0], d, &d.join("work")).unwrap();
    assert_eq!(runs.points.len(), 2);
    for ((v, point), (dp, conv)) in runs.points.iter().zip(&runs.convergence) {
        assert_eq!(v, dp);
        let (a, b) = (&point.job.case, &conv.job.case);
        let len = |c: &chan::case::Case| c.channel.segments[0].length;
        assert_eq!(len(a).to_bits(), len(b).to_bits(), "{} {}", len(a), len(b));
        assert_eq!(
            point.job.set.domain.periodic_x,
            conv.job.set.domain.periodic_x
        );
        let n = len(a) / dp;
        assert!(
            (n - n.round()).abs() < 1e-9 && (n - 20.0 * 2e-5 / dp).abs() > 0.3,
            "{n}"
        );
    }
    // `chan run` sweeps through the same function.
    let case = chan::validate::load(&d.join("module.chan")).unwrap();
    let (c, note) = chan::geometry::sweep_point(&case, chan::case::SweepParam::Spacing, 3e-5);
    assert_eq!(
        c.channel.segments[0].length,
        runs.convergence[0].1.job.case.channel.segments[0].length
    );
    assert!(note.is_some_and(|n| n.contains("13 spacings")), "{c:?}");
}

const PLATES: &str = "case tiny
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel { segment { length 0.4 mm  gap 0.2 mm }  walls 3 layers }
periodic
force 0.01 m/s2
particles { spacing 2e-5 m }
physics { boundary noslip }
time { end 0.1 s  steady 1e-4 over 0.01 s }
output \"res\" { vtk off  profile at x = 0.1 mm along y  flowrate at x = 0.1 mm, 0.3 mm  shear at x = 0.1 mm }
";

/// PLATES without its steady stop, to `end`, with a frame every `vtk`.
fn plates_to_end(end: &str, vtk: &str) -> String {
    PLATES
        .replace(
            "time { end 0.1 s  steady 1e-4 over 0.01 s }",
            &format!("time {{ end {end} }}"),
        )
        .replace("vtk off", &format!("vtk every {vtk}"))
}

const MANIFEST: &str = r#"
paper = "the test paper"
paper_hardware = "a test GPU"

[[case]]
name = "tiny"
example = "tiny.chan"
title = "tiny plates"
source = "Figure 1"
paper_np = 100
paper_end_time = 1
paper_gpu_minutes = 1
convergence = [4e-5]

[[case.paper_value]]
quantity = "wall_shear"
value = 0.99
unit = "1/s"
source = "Table 9"

[[case.target]]
quantity = "flow_rate"
within = 0.2
paper_error = 0.03

[[case.target]]
quantity = "wall_shear"

[[case.target]]
quantity = "station_spread"

[[case.target]]
quantity = "continuum"

[[case]]
name = "tiny_fre"
example = "tiny.chan"
title = "tiny plates, two forces"
source = "Figure 2"
sweep_force = [0.01, 0.02]

[[case.target]]
quantity = "f_re"
within = 0.2

[[case.target]]
quantity = "linearity"
within = 0.01
"#;

#[test]
fn validate_runs_a_manifest_writes_the_document_and_reuses_finished_runs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("tiny.chan"), PLATES).unwrap();
    std::fs::write(d.join("m.toml"), MANIFEST).unwrap();
    let stderr = validate(d, false);
    // The two entries' four runs share one queue, side by side on the cores.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cores >= 2 {
        let side = cores.min(4);
        assert!(
            stderr.contains(&format!(
                "4 runs, {side} at a time on {} thread(s) each",
                cores / side
            )),
            "{stderr}"
        );
    }
    let doc = std::fs::read_to_string(d.join("docs/validation.md")).unwrap();
    // The summary, both sections, the targets, the paper's value, the
    // convergence table and the figures.
    // The continuum reference of straight plates is plane Poiseuille
    // through the gap as built: the same reference, to the digits shown.
    let references: Vec<&str> = doc
        .lines()
        .filter(|l| l.starts_with("| flow rate Q (mean over stations) |"))
        .map(|l| l.split(" | ").nth(2).unwrap())
        .filter(|r| r.contains(" m²/s ("))
        .collect();
    assert_eq!(references.len(), 2, "{doc}");
    let number = |r: &str| r.split(' ').next().unwrap().to_string();
    assert!(references[0].contains("plane Poiseuille"), "{references:?}");
    assert!(
        references[1].contains("chan's continuum reference"),
        "{references:?}"
    );
    assert_eq!(
        number(references[0]),
        number(references[1]),
        "{references:?}"
    );
    for want in [
        "| [tiny plates](#tiny) |",
        "## tiny plates, two forces",
        "| flow rate Q (mean over stations) |",
        "0.99 1/s, Table 9",
        "| f·Re, least-squares fit f = C/Re |",
        "Convergence (the same case at 2 spacings",
        "![tiny_profiles.svg](validation/tiny_profiles.svg)",
        "![tiny_fre_f_re.svg](validation/tiny_fre_f_re.svg)",
        "![tiny_convergence.svg](validation/tiny_convergence.svg)",
    ] {
        assert!(doc.contains(want), "missing {want:?} in\n{doc}");
    }
    for f in [
        "tiny_profiles.svg",
        "tiny_fre_f_re.svg",
        "tiny_convergence.svg",
    ] {
        let svg = std::fs::read_to_string(d.join("docs/validation").join(f)).unwrap();
        assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{f}");
    }
    // Each section names the filter its stations were measured with.
    assert!(
        doc.contains("Station filter: Gaussian along x, σ = 1.7 dp"),
        "{doc}"
    );
    // One invocation ran every run: the page states how long the machine
    // took, at least the longest run and at most their sum (side by side).
    let walls: Vec<f64> = ["tiny", "tiny/dp_1", "tiny_fre/force_1", "tiny_fre/force_2"]
        .iter()
        .map(|r| {
            let t = std::fs::read_to_string(d.join("runs").join(r).join("report.json")).unwrap();
            let v: serde_json::Value = serde_json::from_str(&t).unwrap();
            v["wall_seconds"].as_f64().unwrap()
        })
        .collect();
    let line = doc
        .lines()
        .find(|l| l.starts_with("Machine time to rebuild this page from scratch, measured: "))
        .unwrap_or_else(|| panic!("no machine time in\n{doc}"));
    assert!(
        line.contains("from one `chan validate m.toml --work runs --docs docs --backend cpu -q`"),
        "{line}"
    );
    let hours: f64 = line
        .trim_start_matches("Machine time to rebuild this page from scratch, measured: ")
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let (longest, sum) = (
        walls.iter().cloned().fold(0.0, f64::max) / 3600.0,
        walls.iter().sum::<f64>() / 3600.0,
    );
    // The page rounds to 0.01 h; finish times are whole seconds.
    assert!(
        hours >= longest - 0.006 && hours <= sum + 0.006,
        "{hours} h against {longest}…{sum}"
    );
    // The spread between stations, beside the finest a window resolves:
    // one particle's volume dp² over what the mean Q carries in the window.
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("runs/tiny/report.json")).unwrap())
            .unwrap();
    let f = &r["final_flow_rates"];
    let q: Vec<f64> = f["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let window = f["window"].as_f64().unwrap();
    let floor = 2e-5f64.powi(2) / (q.iter().sum::<f64>() / q.len() as f64 * window);
    let spread = doc
        .lines()
        .find(|l| l.starts_with("| spread of Q over the stations"))
        .unwrap();
    assert!(
        spread.contains(&format!(
            "one particle's volume over the {} s window is {:.2}% of Q",
            chan::io::format::num(window),
            100.0 * floor
        )),
        "{spread}"
    );
    // Linear in the force (Stokes flow), within the 1% target.
    let lin = doc
        .lines()
        .find(|l| l.starts_with("| Q/g against the first force's"))
        .unwrap();
    assert!(lin.ends_with("| met |"), "{lin}");
    // Four runs: tiny, its convergence run, two sweep points.
    for r in [
        "runs/tiny",
        "runs/tiny/dp_1",
        "runs/tiny_fre/force_1",
        "runs/tiny_fre/force_2",
    ] {
        assert!(d.join(r).join("report.json").is_file(), "{r}");
    }

    // Again with --reuse: nothing runs, and the document is the same.
    let stamp = std::fs::metadata(d.join("runs/tiny/report.json"))
        .unwrap()
        .modified()
        .unwrap();
    let stderr = validate(d, true);
    assert!(
        stderr.contains("tiny: every run read back from runs\n"),
        "{stderr}"
    );
    let again = std::fs::read_to_string(d.join("docs/validation.md")).unwrap();
    assert_eq!(doc, again);
    let stamp2 = std::fs::metadata(d.join("runs/tiny/report.json"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(stamp, stamp2);

    // A report of the same case with another density diffusion is not
    // read back: that run is made again, the others are reused. (Both the
    // work directory's copy and the record's, which would be read next.)
    let path = d.join("runs/tiny/report.json");
    let mut r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert!(r["case"]["diffusion"].is_null(), "{}", r["case"]);
    r["case"]["diffusion"] = serde_json::json!(0.1);
    std::fs::write(&path, r.to_string()).unwrap();
    std::fs::write(
        d.join("docs/validation/runs/tiny/report.json"),
        r.to_string(),
    )
    .unwrap();
    let stderr = validate(d, true);
    assert!(!stderr.contains("tiny: every run read back"), "{stderr}");
    assert!(stderr.contains("tiny_fre: every run read back"), "{stderr}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert!(r["case"]["diffusion"].is_null(), "{}", r["case"]);
    assert!(stderr.contains("tiny: 1 run(s)"), "{stderr}");
    // Its runs now come from two invocations, one with --reuse: not a
    // rebuild from scratch, and the page says so.
    let doc = std::fs::read_to_string(d.join("docs/validation.md")).unwrap();
    assert!(!doc.contains("from scratch, measured"), "{doc}");
    assert!(
        doc.contains("-q --reuse` (1 run)") && doc.contains("-q` (3 runs)"),
        "{doc}"
    );

    // The runs' record (next to the figures) holds what the document needs:
    // without the work directory, as on a fresh clone, nothing runs and the
    // document is the same.
    let record = d.join("docs/validation/runs");
    for r in ["tiny", "tiny/dp_1", "tiny_fre/force_1", "tiny_fre/force_2"] {
        assert!(record.join(r).join("report.json").is_file(), "{r}");
        assert!(record.join(r).join("flowrate.csv").is_file(), "{r}");
    }
    let doc = std::fs::read_to_string(d.join("docs/validation.md")).unwrap();
    std::fs::remove_dir_all(d.join("runs")).unwrap();
    let stderr = validate(d, true);
    // The message says where they came from.
    for name in ["tiny", "tiny_fre"] {
        let line = format!("{name}: every run read back from the record, docs/validation/runs\n");
        assert!(stderr.contains(&line), "{stderr}");
    }
    assert!(!d.join("runs/tiny/report.json").exists());
    let again = std::fs::read_to_string(d.join("docs/validation.md")).unwrap();
    assert_eq!(doc, again);
    // A record that no longer matches its case is run again and replaced.
    let path = record.join("tiny_fre/force_2/report.json");
    let mut r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    r["case"]["body_force"] = serde_json::json!(1.0);
    std::fs::write(&path, r.to_string()).unwrap();
    let stderr = validate(d, true);
    assert!(stderr.contains("tiny_fre: 1 run(s)"), "{stderr}");
    assert!(d.join("runs/tiny_fre/force_2/report.json").is_file());
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_ne!(r["case"]["body_force"], serde_json::json!(1.0));
    // So is one whose viscous or pressure term is not the case's (a record
    // from before the terms were recorded counts as `laminar` and `plain`,
    // which these cases are).
    let mut r = r;
    for (key, case_has, other) in [
        ("viscous_term", "laminar", "laminar tensor"),
        ("pressure_term", "plain", "corrected"),
        ("continuity_term", "plain", "corrected"),
    ] {
        assert_eq!(r["case"][key], serde_json::json!(case_has));
        r["case"][key] = serde_json::json!(other);
        // In the record and in the work directory, which holds the rerun.
        std::fs::write(&path, r.to_string()).unwrap();
        std::fs::write(d.join("runs/tiny_fre/force_2/report.json"), r.to_string()).unwrap();
        let stderr = validate(d, true);
        assert!(stderr.contains("tiny_fre: 1 run(s)"), "{key}: {stderr}");
        r = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(r["case"][key], serde_json::json!(case_has));
    }

    // An unknown entry is an error that names the entries.
    let out = chan(&["validate", "m.toml", "--only", "nope"], d);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("tiny, tiny_fre"), "{stderr}");
}

const DUCT: &str = "case tinyduct
dimensions 3
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel { segment { length 0.48 mm  square 0.4 mm }  walls 4 layers }
periodic
force 0.01 m/s2
particles { spacing 4e-5 m }
physics { boundary noslip }
time { end 0.01 s }
output \"res\" { vtk every 0.005 s  profile at x = 0.2 mm along z at y = 0.2 mm  flowrate at x = 0.2 mm }
";

#[test]
fn the_cross_section_maps_are_redrawn_from_the_record() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("duct.chan"), DUCT).unwrap();
    std::fs::write(
        d.join("m.toml"),
        r#"
paper = "the test paper"
paper_hardware = "a test GPU"

[[case]]
name = "duct"
example = "duct.chan"
title = "tiny duct"
source = "Figure 13"
cross_section = [2e-4, 3.6e-4]
"#,
    )
    .unwrap();
    validate(d, false);
    let figs: Vec<_> = (1..=2)
        .map(|k| d.join(format!("docs/validation/duct_cross_section_{k}.svg")))
        .collect();
    let svgs: Vec<String> = figs
        .iter()
        .map(|f| std::fs::read_to_string(f).unwrap())
        .collect();
    assert!(svgs[0].contains("x = 0.2 mm"), "{}", svgs[0]);
    assert!(svgs[1].contains("x = 0.36 mm"), "{}", svgs[1]);
    // A straight periodic duct is drawn against eq. (15a) for its force.
    assert!(svgs[0].contains("right: eq. 15a)"), "{}", svgs[0]);
    let slabs: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("docs/validation/runs/duct/cross_section.json")).unwrap(),
    )
    .unwrap();
    let slabs = slabs.as_array().unwrap();
    assert_eq!(slabs.len(), 2);
    for slab in slabs {
        assert_eq!(slab["ny"], 10);
        assert_eq!(slab["nz"], 10);
        assert!(slab["u"].as_array().unwrap().iter().all(|u| u.is_number()));
    }
    // Without the run's frames, the record draws the same maps.
    std::fs::remove_dir_all(d.join("runs")).unwrap();
    for f in &figs {
        std::fs::remove_file(f).unwrap();
    }
    let stderr = validate(d, true);
    assert!(stderr.contains("every run read back"), "{stderr}");
    for (f, svg) in figs.iter().zip(&svgs) {
        assert_eq!(&std::fs::read_to_string(f).unwrap(), svg);
    }
}

/// Periodic plates from the developed start, writing frames: a force sweep
/// of it chains its points.
const DEVELOPED: &str = "case fre
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel { segment { length 0.4 mm  gap 0.2 mm }  walls 3 layers }
periodic
force 0.01 m/s2
initial developed
particles { spacing 2e-5 m }
physics { boundary noslip }
time { end 0.1 s  steady 1e-4 over 0.01 s }
output \"res\" { vtk every 0.01 s  flowrate at x = 0.1 mm, 0.3 mm }
";

/// A point's report in the work directory.
fn report(d: &Path, point: &str) -> serde_json::Value {
    let path = d.join("runs/fre").join(point).join("report.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The particles of a point's first or last frame.
fn frame(d: &Path, point: &str, last: bool) -> chan::io::vtk::ParticleArrays {
    let dir = d.join("runs/fre").join(point);
    let name = report(d, point)["case"]["name"]
        .as_str()
        .unwrap()
        .to_owned();
    let pvd = chan::io::vtk::read_pvd(&dir.join(format!("{name}.pvd"))).unwrap();
    let (_, file) = if last { pvd.last() } else { pvd.first() }.unwrap();
    chan::io::vtk::read_particles(&dir.join(file)).unwrap()
}

/// `sweep_independent = true`: the manifest's force sweep runs every point
/// from the example's own start, none chained.
#[test]
fn an_independent_sweep_runs_each_point_from_the_examples_start() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("fre.chan"), DEVELOPED).unwrap();
    let manifest = |independent: &str| {
        format!(
            "paper = \"p\"\npaper_hardware = \"h\"\n[[case]]\nname = \"fre\"\n\
             example = \"fre.chan\"\ntitle = \"two forces\"\nsource = \"s\"\n\
             sweep_force = [0.01, 0.02]\n{independent}"
        )
    };
    let plan = |text: String| {
        std::fs::write(d.join("m.toml"), text).unwrap();
        let m = Manifest::load(&d.join("m.toml")).unwrap();
        chan::validate::plan(&m.cases[0], d, Path::new("runs")).unwrap()
    };
    let chained = plan(manifest(""));
    assert!(chained.chained);
    assert!(matches!(
        chained.points[1].1.job.case.initial,
        chan::case::Initial::From { .. }
    ));
    let independent = plan(manifest("sweep_independent = true\n"));
    assert!(!independent.chained);
    for (g, run) in &independent.points {
        assert_eq!(run.job.case.initial, chan::case::Initial::Developed, "{g}");
        assert_eq!(run.job.case.body_force, *g);
    }
    // `sweep_same_distance`: twice the force, half the end time.
    let end = independent.points[0].1.job.case.time.end;
    assert_eq!(independent.points[1].1.job.case.time.end, end);
    let same = plan(manifest(
        "sweep_independent = true\nsweep_same_distance = true\n",
    ));
    assert_eq!(same.points[0].1.job.case.time.end, end);
    assert_eq!(same.points[1].1.job.case.time.end, end / 2.0);
}

#[test]
fn validate_chains_a_force_sweep_that_does_not_start_at_rest_and_resumes_a_point() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("fre.chan"), DEVELOPED).unwrap();
    std::fs::write(
        d.join("m.toml"),
        "paper = \"p\"\npaper_hardware = \"h\"\n[[case]]\nname = \"fre\"\n\
         example = \"fre.chan\"\ntitle = \"three forces\"\nsource = \"s\"\n\
         sweep_force = [0.01, 0.02, 0.03]\n\
         [[case.target]]\nquantity = \"linearity\"\nwithin = 0.01\n",
    )
    .unwrap();
    let m = Manifest::load(&d.join("m.toml")).unwrap();
    let plan = chan::validate::plan(&m.cases[0], d, Path::new("runs")).unwrap();
    assert!(plan.chained);
    let stderr = validate(d, false);
    assert!(stderr.contains("one after another"), "{stderr}");
    // Each later point starts from the one before's last frame, scaled.
    let forces = [0.01, 0.02, 0.03];
    for k in 1..3 {
        let (prev, here) = (format!("force_{k}"), format!("force_{}", k + 1));
        let scale = forces[k] / forces[k - 1];
        let start = report(d, &here)["case"]["initial"]
            .as_str()
            .unwrap()
            .to_owned();
        assert!(
            start.starts_with(&format!("from the last frame of runs/fre/{prev}")),
            "{start}"
        );
        let (last, first) = (frame(d, &prev, true), frame(d, &here, false));
        assert_eq!(last.pos.len(), first.pos.len());
        let mut moving = 0;
        for i in 0..first.pos.len() {
            let j = last.id.iter().position(|&id| id == first.id[i]).unwrap();
            assert_eq!(first.pos[i], last.pos[j]);
            for a in 0..3 {
                let want = last.vel[j][a] * scale;
                assert!(
                    (first.vel[i][a] - want).abs() <= 1e-12 * want.abs(),
                    "particle {}: {} against {want}",
                    first.id[i],
                    first.vel[i][a]
                );
            }
            moving += (last.vel[j][0] != 0.0) as usize;
        }
        assert!(moving > 100, "{moving} moving");
    }
    // Stokes flow: Q ∝ g, within 1%.
    let q = |point: &str| {
        let r = report(d, point);
        let v = r["final_flow_rates"]["values"].as_array().unwrap().clone();
        v.iter().map(|q| q.as_f64().unwrap()).sum::<f64>() / v.len() as f64
    };
    let q1 = q("force_1") / forces[0];
    for (k, g) in forces.iter().enumerate().skip(1) {
        let qk = q(&format!("force_{}", k + 1)) / g;
        assert!((qk / q1 - 1.0).abs() < 0.01, "Q/g {qk} against {q1}");
    }
    // The page says per point where it started and how long it ran.
    let doc = std::fs::read_to_string(d.join("docs/validation.md")).unwrap();
    assert!(
        doc.contains("| force | started from | simulated | stopped |"),
        "{doc}"
    );
    assert!(
        doc.contains("| 0.01 | developed (the lubrication estimate) |"),
        "{doc}"
    );
    assert!(
        doc.contains(
            "| 0.03 | from the last frame of runs/fre/force_2, velocities and pressures × 1.5 |"
        ),
        "{doc}"
    );
    // And how each point's packing held, from its report.
    let packing = doc
        .lines()
        .find(|l| l.starts_with("Packing (`packing.csv`"))
        .unwrap_or_else(|| panic!("{doc}"));
    for g in ["0.01", "0.02", "0.03"] {
        assert!(
            packing.contains(&format!("force {g}: at the end the closest fluid pair ")),
            "{packing}"
        );
    }
    assert!(
        d.join("docs/validation/runs/fre/force_3/packing.csv")
            .exists(),
        "the record keeps the packing's series"
    );
    // Read back, warm starts and all.
    let stderr = validate(d, true);
    assert!(stderr.contains("fre: every run read back"), "{stderr}");
    assert_eq!(
        doc,
        std::fs::read_to_string(d.join("docs/validation.md")).unwrap()
    );

    // The third point killed half-way (its checkpoint there, no report, and
    // none in the record):
    // validate runs it alone, resumed, from the same start, and it ends as
    // it did straight through.
    let straight = report(d, "force_3");
    let straight_2 = report(d, "force_2");
    let out = d.join("runs/fre/force_3");
    let case = plan.points[2].1.job.case.clone();
    std::fs::remove_dir_all(&out).unwrap();
    std::fs::remove_dir_all(d.join("docs/validation/runs/fre/force_3")).unwrap();
    // The chained start names the previous run relative to `d`.
    let set = {
        let mut c = case.clone();
        if let chan::case::Initial::From { dir, .. } = &mut c.initial {
            *dir = d.join(&*dir);
        }
        chan::app::pipeline::build(&c, true).unwrap()
    };
    let params = chan::engine::Params::new(&case, &set.domain);
    let mut b = chan::app::batch::backend(chan::app::batch::Where::Cpu, &params, &set, 0).unwrap();
    let origin = chan::run::Origin {
        start: case.initial.clone(),
        ..Default::default()
    };
    let mut ck = chan::run::Checkpointing::new(None, origin, None);
    let steps = straight["steps"].as_u64().unwrap();
    ck.stop_at_step = Some(steps / 2);
    let opts = chan::run::RunOptions {
        out: out.clone(),
        progress: false,
    };
    let r = chan::run::run_with(&case, &set, &params, b.as_mut(), &opts, Some(&mut ck)).unwrap();
    assert_eq!(r.outcome, chan::run::Outcome::Interrupted);
    assert!(chan::run::checkpoint::path(&out).exists());
    let stderr = validate(d, true);
    assert!(stderr.contains("fre: 1 run(s)"), "{stderr}");
    assert!(stderr.contains("resuming the checkpoint"), "{stderr}");
    let resumed = report(d, "force_3");
    assert_eq!(resumed["case"]["initial"], straight["case"]["initial"]);
    assert_eq!(resumed["steps"], straight["steps"]);
    assert_eq!(resumed["final_flow_rates"], straight["final_flow_rates"]);
    // On a fresh clone (no work directory) with the second point's record
    // gone, its start (the first point's frames) is not there either: the
    // chain runs again from the first point.
    std::fs::remove_dir_all(d.join("runs")).unwrap();
    std::fs::remove_dir_all(d.join("docs/validation/runs/fre/force_2")).unwrap();
    let stderr = validate(d, true);
    assert!(stderr.contains("fre: 3 run(s)"), "{stderr}");
    assert_eq!(report(d, "force_2")["steps"], straight_2["steps"]);
}

/// A validation stopped by a signal (Ctrl-C) mid-run: exit code 130, the
/// page and the record as they were, the run's checkpoint kept; the same
/// command with `--resume` resumes it, runs what had not run yet (not the
/// record's older run of it), writes the page and says how long the
/// machine took, the pause left out.
#[cfg(unix)]
#[test]
fn an_interrupted_validation_writes_nothing_and_resumes() {
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("tiny.chan"), plates_to_end("0.3 s", "0.002 s")).unwrap();
    let entry = |name: &str, end: &str| {
        format!(
            "[[case]]\nname = \"{name}\"\nexample = \"tiny.chan\"\ntitle = \"{name} plates\"\n\
             source = \"s\"\n{end}[[case.target]]\nquantity = \"flow_rate\"\n"
        )
    };
    std::fs::write(
        d.join("m.toml"),
        format!(
            "paper = \"p\"\npaper_hardware = \"h\"\n{}{}",
            entry("tiny", ""),
            entry("quick", "end_time = 0.004\nend_why = \"short\"\n")
        ),
    )
    .unwrap();
    let args = [&ARGS[..], &["--threads", "1"][..]].concat();
    // An older run of `quick` in the record only.
    let out = chan(&[&args[..], &["--only", "quick"][..]].concat(), d);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let quick = d.join("docs/validation/runs/quick/report.json");
    let older = std::fs::read_to_string(&quick).unwrap();
    std::fs::remove_dir_all(d.join("runs/quick")).unwrap();
    let page = std::fs::read_to_string(d.join("docs/validation.md")).unwrap();

    // One at a time, the longer first: stopped in `tiny`, before `quick`.
    let out = d.join("runs/tiny");
    let child = Command::new(env!("CARGO_BIN_EXE_chan"))
        .args(&args)
        .current_dir(d)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stopped = support::signal_once_written(child, &out.join("tiny_00002.vtp"), libc::SIGINT);
    let stderr = String::from_utf8_lossy(&stopped.stderr);
    assert_eq!(stopped.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("stopped by a signal"), "{stderr}");
    assert!(
        stderr.contains("the same command with `--resume` continues"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(d.join("docs/validation.md")).unwrap(),
        page
    );
    assert!(!d.join("docs/validation/runs/tiny/report.json").exists());
    assert!(chan::run::checkpoint::path(&out).exists());
    assert!(!d.join("runs/quick").exists(), "{stderr}");

    let resumed = chan(&[&args[..], &["--resume"][..]].concat(), d);
    let stderr = String::from_utf8_lossy(&resumed.stderr);
    assert!(resumed.status.success(), "{stderr}");
    assert!(stderr.contains("resuming the checkpoint"), "{stderr}");
    assert!(stderr.contains("quick: 1 run(s)"), "{stderr}");
    assert!(d.join("runs/quick/report.json").is_file(), "{stderr}");
    assert_ne!(std::fs::read_to_string(&quick).unwrap(), older);
    let doc = std::fs::read_to_string(d.join("docs/validation.md")).unwrap();
    assert!(doc.contains("0.3 s, end time"), "{doc}");
    assert!(d.join("docs/validation/runs/tiny/report.json").is_file());
    // The resumed run says when it resumed, and the page counts both of its
    // stretches, not the pause between.
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert!(
        r["provenance"]["resumed_utc"].is_string(),
        "{}",
        r["provenance"]
    );
    assert!(
        doc.contains(
            "Every run above came from one `chan validate m.toml --work runs --docs docs \
             --backend cpu -q --threads 1`, stopped and continued with `--resume`"
        ),
        "{doc}"
    );

    // With --reuse instead, a run not in the work directory is read back
    // from the record: what --resume is for.
    let out = chan(&[&args[..], &["--resume", "--reuse"][..]].concat(), d);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A `flowrate.csv`'s rows (t, then Q per station).
fn rows(csv: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(csv)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

/// Per station over the second half: the mean and the envelope (largest
/// |sample / mean − 1|), computed here on their own.
fn steady(rows: &[Vec<f64>]) -> Vec<(f64, f64)> {
    let end = rows.last().unwrap()[0];
    let late: Vec<&Vec<f64>> = rows.iter().filter(|r| r[0] >= end / 2.0).collect();
    (1..rows[0].len())
        .map(|s| {
            let m = late.iter().map(|r| r[s]).sum::<f64>() / late.len() as f64;
            let e = late
                .iter()
                .map(|r| (r[s] / m - 1.0).abs())
                .fold(0.0, f64::max);
            (m, e)
        })
        .collect()
}

/// The page's settling rule, on its own: the time of the first sample from
/// which every later sample lies within the envelope, and whether it is the
/// first sample at all.
fn settle(rows: &[Vec<f64>], about: &[(f64, f64)]) -> (f64, bool) {
    let out = |r: &Vec<f64>| {
        about
            .iter()
            .enumerate()
            .any(|(s, (m, e))| (r[s + 1] / m - 1.0).abs() > *e)
    };
    let first_in = (0..rows.len())
        .find(|&k| !rows[k..].iter().any(out))
        .expect("settled");
    (rows[first_in][0], first_in == 0)
}

#[test]
fn an_entry_runs_from_another_start_too_and_the_page_compares_the_two() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("tiny.chan"),
        PLATES
            .replace("steady 1e-4 over 0.01 s", "")
            .replace("end 0.1 s", "end 0.06 s"),
    )
    .unwrap();
    let entry = "paper = \"p\"\npaper_hardware = \"h\"\n[[case]]\nname = \"tiny\"\n\
         example = \"tiny.chan\"\ntitle = \"tiny plates\"\nsource = \"s\"\n\
         [[case.target]]\nquantity = \"flow_rate\"\n\
         [[case.target]]\nquantity = \"station_flow_rate\"\nat = 3e-4\n\
         [[case.target]]\nquantity = \"station_spread\"\n\
         [case.other_start]\ninitial = \"developed\"\nend_time = 0.03\n\
         why = \"to see the start\"\n";
    std::fs::write(d.join("m.toml"), entry).unwrap();
    validate(d, false);
    let doc = std::fs::read_to_string(d.join("docs/validation.md")).unwrap();
    assert!(doc.contains("### From rest and from developed"), "{doc}");
    assert!(doc.contains("to see the start"), "{doc}");
    // Both against the longer run's (the one from rest, 0.06 s) second half.
    let (rest, developed) = (
        rows(&d.join("runs/tiny/flowrate.csv")),
        rows(&d.join("runs/tiny/from_developed/flowrate.csv")),
    );
    let about = steady(&rest);
    let own: Vec<f64> = about.iter().map(|s| s.0).collect();
    let other: Vec<f64> = steady(&developed).iter().map(|s| s.0).collect();
    let (a, b) = (settle(&rest, &about), settle(&developed, &about));
    // From rest the plates take a viscous time to fill in; the developed
    // start is nearer the answer from the start.
    assert!(!a.1 && b.0 < a.0, "rest {a:?}, developed {b:?}");
    let line = doc
        .lines()
        .find(|l| l.starts_with("Time to settle:"))
        .unwrap_or_else(|| panic!("{doc}"));
    let fig = chan::io::format::figure;
    let shown = |(t, first): (f64, bool)| match first {
        true => format!("inside from its first sample (t = {} s)", fig(t)),
        false => format!("{} s", fig(t)),
    };
    assert!(
        line.contains(&format!("from rest {} (of 0.06 s)", shown(a))),
        "{line}"
    );
    assert!(
        line.contains(&format!("from developed {} (of 0.03 s)", shown(b))),
        "{line}"
    );
    let less = match (b.1, a.0 / b.0) {
        (true, r) => format!("(at least {r:.1}× less)"),
        (false, r) if (r - 1.0).abs() < 0.05 => "(the same)".to_string(),
        (false, r) => format!("({r:.1}× less)"),
    };
    assert!(line.contains(&less), "{line}");
    // The standard error of a second half's mean at station k, from the
    // means of five consecutive batches of its samples.
    let se = |rows: &[Vec<f64>], k: usize| {
        let end = rows.last().unwrap()[0];
        let late: Vec<f64> = rows
            .iter()
            .filter(|r| r[0] >= end / 2.0)
            .map(|r| r[k + 1])
            .collect();
        let per = late.len() / 5;
        let means: Vec<f64> = (0..5)
            .map(|b| late[b * per..(b + 1) * per].iter().sum::<f64>() / per as f64)
            .collect();
        let m = means.iter().sum::<f64>() / 5.0;
        (means.iter().map(|v| (v - m).powi(2)).sum::<f64>() / 4.0 / 5.0).sqrt()
    };
    // One row per station: the two means, twice the standard error of
    // their difference, and the difference.
    for (k, x) in ["0.1 mm", "0.3 mm"].iter().enumerate() {
        let row = doc
            .lines()
            .find(|l| l.starts_with(&format!("| {x} | ")) && l.matches('±').count() == 2)
            .unwrap_or_else(|| panic!("no row for {x} in\n{doc}"));
        let two_se = 2.0 * (se(&rest, k).powi(2) + se(&developed, k).powi(2)).sqrt() / own[k];
        assert!(
            row.contains(&format!("| {:.2}% |", 100.0 * two_se)),
            "{row}: {two_se}"
        );
        let diff = other[k] / own[k] - 1.0;
        assert!(
            row.trim_end()
                .ends_with(&format!("{:+.2}% |", diff * 100.0)),
            "{row}: {diff}"
        );
    }
    // The run went to its end time: its targets are judged on the second
    // half's means, the standard deviation beside them, and the spread's
    // floor is one particle over that half.
    let end = rest.last().unwrap()[0];
    let late: Vec<&Vec<f64>> = rest.iter().filter(|r| r[0] >= end / 2.0).collect();
    let sd = (late.iter().map(|r| (r[2] - own[1]).powi(2)).sum::<f64>() / late.len() as f64).sqrt();
    let row = doc
        .lines()
        .find(|l| l.starts_with("| flow rate Q at x = 0.3 mm |"))
        .unwrap_or_else(|| panic!("{doc}"));
    assert!(
        row.contains(&format!("| {} ± {} m²/s |", fig(own[1]), fig(sd))),
        "{row}: {} ± {}",
        own[1],
        sd
    );
    let mean = (own[0] + own[1]) / 2.0;
    let spread = (own[0] - own[1]).abs() / mean;
    let floor = 2e-5f64.powi(2) / (mean * end / 2.0);
    let row = doc
        .lines()
        .find(|l| l.starts_with("| spread of Q over the stations"))
        .unwrap_or_else(|| panic!("{doc}"));
    assert!(
        row.contains(&format!("| {:.3}% |", spread * 100.0))
            && row.contains(&format!(
                "one particle's volume over the {} s window is {:.2}% of Q",
                fig(end / 2.0),
                100.0 * floor
            )),
        "{row}: {spread}, floor {floor}"
    );
    assert!(
        doc.contains("The run went to its end time, so its steady window is its second half"),
        "{doc}"
    );
    // Both runs kept their profile series: the profiles compare as means
    // over each run's second half.
    assert!(
        line.contains("Profiles, each run's mean over its second half: largest difference"),
        "{line}"
    );
    // The record keeps it, with the profile series, and a sweep cannot have one.
    let kept = d.join("docs/validation/runs/tiny/from_developed");
    assert!(kept.join("flowrate.csv").is_file());
    let series = std::fs::read_dir(&kept)
        .unwrap()
        .flatten()
        .filter(|f| {
            f.file_name()
                .to_string_lossy()
                .starts_with("tiny_profile1_")
        })
        .count();
    assert_eq!(series, 1);
    std::fs::write(
        d.join("m.toml"),
        entry.replace(
            "source = \"s\"\n",
            "source = \"s\"\nsweep_force = [0.01, 0.02]\n",
        ),
    )
    .unwrap();
    let out = chan(
        &["validate", "m.toml", "--work", "runs", "--docs", "docs"],
        d,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("is a sweep"), "{err}");
}

/// A run that goes to its end time is judged on its second half: the page's
/// flow rate and wall shear are the means of `flowrate.csv`'s and
/// `shear.csv`'s samples at t ≥ half the end time, each with the samples'
/// standard deviation beside it, and the page says so.
#[test]
fn an_end_time_run_is_judged_on_its_second_half_with_standard_deviations() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("tiny.chan"), plates_to_end("0.04 s", "0.004 s")).unwrap();
    let manifest = r#"
paper = "the test paper"
paper_hardware = "a test GPU"

[[case]]
name = "tiny"
example = "tiny.chan"
title = "tiny plates"
source = "Figure 1"

[[case.target]]
quantity = "flow_rate"
within = 0.5

[[case.target]]
quantity = "wall_shear"
within = 0.5
"#;
    std::fs::write(d.join("m.toml"), manifest).unwrap();
    validate(d, false);
    let doc = std::fs::read_to_string(d.join("docs/validation.md")).unwrap();
    let csv = |name: &str| -> Vec<Vec<f64>> {
        std::fs::read_to_string(d.join("docs/validation/runs/tiny").join(name))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
            .collect()
    };
    // Mean and (population) standard deviation of a column over the second
    // half (t ≥ half the last sample's time).
    let half = |rows: &[Vec<f64>], value: &dyn Fn(&[f64]) -> f64| {
        let t_end = rows.last().unwrap()[0];
        let v: Vec<f64> = rows
            .iter()
            .filter(|r| r[0] >= 0.5 * t_end)
            .map(|r| value(&r[1..]))
            .collect();
        assert!(v.len() >= 4, "{v:?}");
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
        (mean, sd)
    };
    let flow = csv("flowrate.csv");
    let shear = csv("shear.csv");
    let (q, q_sd) = half(&flow, &|q| q.iter().sum::<f64>() / q.len() as f64);
    let (g, g_sd) = half(&shear, &|g| g[0]);
    assert!(q_sd > 0.0 && g_sd > 0.0, "{q_sd} {g_sd}");
    let num = chan::io::format::figure;
    for (quantity, mean, sd, unit) in [
        ("flow rate Q (mean over stations)", q, q_sd, "m²/s"),
        ("velocity derivative at the wall, du/dn", g, g_sd, "1/s"),
    ] {
        let row = doc
            .lines()
            .find(|l| l.starts_with(&format!("| {quantity} |")))
            .unwrap_or_else(|| panic!("no `{quantity}` row: {doc}"));
        let shown = format!("| {} ± {} {unit} |", num(mean), num(sd));
        assert!(row.contains(&shown), "{row} lacks {shown}");
    }
    assert!(
        doc.contains(
            "The run went to its end time, so the flow rate (the stations' mean, from \
             `flowrate.csv`) and the velocity derivative at the wall (each output interval's \
             profile fitted, from `shear.csv`) above are each its mean over the second half, \
             t ≥ 0.02 s"
        ),
        "{doc}"
    );
}
