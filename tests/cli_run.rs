//! `chan compile` and `chan run` as a user calls them.

mod support;
use std::path::Path;
use std::process::Command;
use support::chan;

const PLATES: &str = "case small
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel { segment { length 0.5 mm  gap 0.4 mm }  walls 3 layers }
periodic
force 0.01 m/s2
particles { spacing 2e-5 m }
time { end 0.05 s }
output \"res\" { vtk every 0.01 s  profile at x = 0.25 mm along y  flowrate at x = 0.25 mm }
";

#[test]
fn compile_writes_a_vtp_that_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.chan"), PLATES).unwrap();
    let out = chan(&["compile", "c.chan", "-o", "p.vtp"], dir.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("fluid"), "{stdout}");
    let back = chan::io::vtk::read_particles(&dir.path().join("p.vtp")).unwrap();
    // 25 columns × 20 rows of fluid, 2 walls × 3 layers × 25 columns.
    assert_eq!(back.pos.len(), 25 * 20 + 2 * 3 * 25);
}

#[test]
fn run_writes_frames_series_and_report() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.chan"), PLATES).unwrap();
    let out = chan(&["run", "c.chan", "--quiet"], dir.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let res = dir.path().join("res");
    let pvd = chan::io::vtk::read_pvd(&res.join("small.pvd")).unwrap();
    assert_eq!(pvd.len(), 6, "frames at 0, 0.01, ..., 0.05 s: {pvd:?}");
    for f in [
        "report.json",
        "report.md",
        "flowrate.csv",
        "flowrate.svg",
        "profile_1.svg",
    ] {
        assert!(res.join(f).exists(), "{f} missing");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("report.json")).unwrap()).unwrap();
    assert!(json["steps"].as_u64().unwrap() > 10);
}

/// Whether the GPU tests run here (an adapter, or CHAN_REQUIRE_GPU, which
/// makes a missing one fail them).
/// `--backend gpu` runs the case and gives the CPU's answers; the report
/// names the device.
#[test]
fn gpu_run_matches_the_cpu_run() {
    if support::gpu().is_none() {
        return;
    }
    let mut q = Vec::new();
    for backend in ["cpu", "gpu"] {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("c.chan"), PLATES).unwrap();
        let out = chan(
            &["run", "c.chan", "--quiet", "--backend", backend],
            dir.path(),
        );
        assert!(
            out.status.success(),
            "{backend}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("res/report.json")).unwrap(),
        )
        .unwrap();
        let name = json["backend"].as_str().unwrap().to_string();
        assert!(name.starts_with(&backend.to_uppercase()), "{name}");
        q.push(json["final_flow_rates"]["values"][0].as_f64().unwrap());
    }
    // The GPU probes every 25 steps (the CPU every step): in this start-up
    // that shifts the averaging window's weight by ~12 steps.
    assert!(
        (q[1] / q[0] - 1.0).abs() < 2e-3,
        "CPU {:e}, GPU {:e}",
        q[0],
        q[1]
    );
}

/// Without an adapter (the Vulkan loader pointed at no driver): `--backend
/// gpu` fails with exit code 2, says what to install and writes nothing;
/// `auto` runs on the CPU and says why.
#[test]
fn no_gpu_adapter() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.chan"), PLATES).unwrap();
    let run = |backend: &str| {
        Command::new(env!("CARGO_BIN_EXE_chan"))
            .args(["run", "c.chan", "--quiet", "--backend", backend])
            .current_dir(dir.path())
            .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
            .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
            .output()
            .expect("chan runs")
    };
    let out = run("gpu");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--backend gpu: no GPU adapter found") && err.contains("mesa-vulkan-drivers"),
        "{err}"
    );
    assert!(!dir.path().join("res").exists());
    let out = run("auto");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("no hardware GPU found; running on the CPU"),
        "{err}"
    );
    assert!(err.contains("on CPU"), "{err}");
}

/// An absurdly low sound speed in a channel that must compress: the run stops
/// with exit code 3, names time, step and particle, and keeps valid outputs;
/// on both backends.
#[test]
fn blow_up_stops_with_exit_code_3() {
    let backends: &[&str] = if support::gpu().is_some() {
        &["cpu", "gpu"]
    } else {
        &["cpu"]
    };
    for backend in backends {
        blow_up_on(backend);
    }
}

fn blow_up_on(backend: &str) {
    let dir = tempfile::tempdir().unwrap();
    let src = "case blowup
dimensions 2
fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }
channel {
    segment narrow { length 0.6 mm  gap 0.2 mm }
    segment wide   { length 0.6 mm  gap 0.4 mm }
    walls 4 layers
}
periodic
force 0.1 m/s2
particles { spacing 2e-5 m }
physics { sound 1e-5 m/s }
time { end 1 s }
output \"res\" { vtk every 0.1 s  flowrate at x = 0.3 mm }
";
    std::fs::write(dir.path().join("b.chan"), src).unwrap();
    let out = chan(
        &["run", "b.chan", "--quiet", "--backend", backend],
        dir.path(),
    );
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("blew up") && err.contains("step") && err.contains("particle"),
        "{err}"
    );
    let res = dir.path().join("res");
    let pvd = chan::io::vtk::read_pvd(&res.join("blowup.pvd")).unwrap();
    let last = &pvd.last().unwrap().1;
    let frame = chan::io::vtk::read_points(&res.join(last)).unwrap();
    assert!(!frame.points.is_empty());
    assert!(frame.array("pressure").is_some() && frame.array("velocity").is_some());
    let report = std::fs::read_to_string(res.join("report.md")).unwrap();
    assert!(report.contains("blew up"), "{report}");
}

#[test]
fn bad_case_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("c.chan"),
        PLATES.replace("walls 3 layers", "walls 1 layers"),
    )
    .unwrap();
    let out = chan(&["run", "c.chan"], dir.path());
    assert_eq!(out.status.code(), Some(1));
    assert!(
        !dir.path().join("res").exists(),
        "no output for a case with errors"
    );
}

/// A run that turns steady before its first output interval ends reports
/// the flow rate over the steady window, not a mean that takes in the
/// start-up.
#[test]
fn steady_before_one_output_interval_reports_the_steady_flow_rate() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("c.chan"),
        PLATES
            .replace(
                "time { end 0.05 s }",
                "time { end 2 s  steady 1e-4 over 0.02 s }",
            )
            .replace("vtk every 0.01 s", "vtk every 2 s"),
    )
    .unwrap();
    let out = chan(&["run", "c.chan", "--backend", "cpu"], dir.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("res/report.json")).unwrap())
            .unwrap();
    assert_eq!(report["outcome"]["kind"], "steady", "{report}");
    let t = report["simulated_time"].as_f64().unwrap();
    assert!(t < 1.0, "steady at {t} s, before the 2 s output interval");
    let q = report["final_flow_rates"]["values"][0].as_f64().unwrap();
    let csv = std::fs::read_to_string(dir.path().join("res/flowrate.csv")).unwrap();
    let last: f64 = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (q / last - 1.0).abs() < 1e-3,
        "reported {q}, last sample {last}"
    );
    // The profile too: its u_max against the analytic one, not a start-up
    // average tens of percent below it.
    let umax = report["comparisons"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"].as_str().unwrap().starts_with("u_max"))
        .unwrap()["rel_error"]
        .as_f64()
        .unwrap();
    assert!(umax.abs() < 0.03, "u_max error {umax}");
}

/// A periodic channel shorter than three neighbour cells is a diagnostic
/// naming the segment, not a panic in the engine.
#[test]
fn too_short_a_periodic_channel_is_a_diagnostic() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("c.chan"),
        PLATES
            .replace("length 0.5 mm", "length 0.1 mm")
            .replace("0.25 mm", "0.05 mm"),
    )
    .unwrap();
    let out = chan(&["run", "c.chan"], dir.path());
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("at least three neighbour cells") && stderr.contains("longer"),
        "{stderr}"
    );
    assert!(!dir.path().join("res").exists());
}

/// A sweep runs each point into its own directory and fits f = C/Re.
#[test]
fn sweep_runs_every_point_and_fits_f_re() {
    let dir = tempfile::tempdir().unwrap();
    let src = PLATES.replace("end 0.05 s", "end 0.15 s") + "sweep force 0.01 m/s2, 0.03 m/s2\n";
    std::fs::write(dir.path().join("s.chan"), &src).unwrap();
    let out = chan(&["run", "s.chan", "--quiet"], dir.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let res = dir.path().join("res");
    for k in 1..=2 {
        assert!(res.join(format!("force_{k}/report.json")).exists());
    }
    let csv = std::fs::read_to_string(res.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("sweep.json")).unwrap()).unwrap();
    let fit = json["f_re_fit"].as_f64().unwrap();
    assert!((fit / 96.0 - 1.0).abs() < 0.015, "f·Re fit {fit}");
    // Stokes flow: tripling the force triples the flow rate.
    let q: Vec<f64> = json["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["flow_rate"].as_f64().unwrap())
        .collect();
    assert!((q[1] / q[0] / 3.0 - 1.0).abs() < 0.005, "{q:?}");
    // With two cores the points ran side by side, one thread each; one
    // after the other (one thread in all) gives the same numbers, bit for bit.
    let err = String::from_utf8_lossy(&out.stderr);
    if std::thread::available_parallelism().map_or(1, |n| n.get()) >= 2 {
        assert!(err.contains("2 at a time on 1 thread(s) each"), "{err}");
    }
    let seq = tempfile::tempdir().unwrap();
    std::fs::write(seq.path().join("s.chan"), &src).unwrap();
    let out = chan(&["run", "s.chan", "--quiet", "--threads", "1"], seq.path());
    assert!(out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).contains("at a time"));
    let one: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(seq.path().join("res/sweep.json")).unwrap())
            .unwrap();
    for k in 0..2 {
        assert_eq!(
            one["points"][k]["flow_rate"],
            json["points"][k]["flow_rate"]
        );
    }
}

/// SIGINT (Ctrl-C), SIGTERM and SIGHUP: the run stops at the next step with
/// exit code 128 + the signal's number, and the frames so far, the .pvd and
/// a report saying it was interrupted, and by what, are all valid; no
/// temporary file is left.
#[test]
fn signals_leave_valid_outputs() {
    for (sig, code) in [("INT", 130), ("TERM", 143), ("HUP", 129)] {
        let dir = tempfile::tempdir().unwrap();
        let src = PLATES
            .replace("end 0.05 s", "end 100 s")
            .replace("vtk every 0.01 s", "vtk every 0.002 s");
        std::fs::write(dir.path().join("c.chan"), src).unwrap();
        let mut child = Command::new(env!("CARGO_BIN_EXE_chan"))
            .args(["run", "c.chan", "--quiet"])
            .current_dir(dir.path())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let pvd_path = dir.path().join("res/small.pvd");
        // Wait until a few frames exist, then send the signal.
        let t0 = std::time::Instant::now();
        while chan::io::vtk::read_pvd(&pvd_path).map_or(0, |p| p.len()) < 3 {
            assert!(t0.elapsed().as_secs() < 60, "no frames after 60 s");
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        let killed = Command::new("kill")
            .args([format!("-{sig}"), child.id().to_string()])
            .status()
            .unwrap();
        assert!(killed.success());
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(code), "SIG{sig}");
        let res = dir.path().join("res");
        let pvd = chan::io::vtk::read_pvd(&pvd_path).unwrap();
        for (_, f) in &pvd {
            chan::io::vtk::read_points(&res.join(f)).unwrap();
        }
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(res.join("report.json")).unwrap())
                .unwrap();
        assert_eq!(json["outcome"]["kind"], "interrupted");
        assert_eq!(json["interrupted_by"], format!("SIG{sig}"));
        let report = std::fs::read_to_string(res.join("report.md")).unwrap();
        assert!(report.contains("interrupted"), "{report}");
        let left: Vec<String> = std::fs::read_dir(&res)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .filter(|n| n.ends_with(".tmp") || n == ".chan.lock")
            .collect();
        assert!(left.is_empty(), "SIG{sig} left {left:?}");
    }
}

/// One run of PLATES with a shear probe on the profile's line: what it
/// writes, named and filled as a user reads it.
#[test]
fn outputs_a_user_reads() {
    let dir = tempfile::tempdir().unwrap();
    let src = PLATES.replace(
        "flowrate at x = 0.25 mm }",
        "flowrate at x = 0.25 mm  shear at x = 0.25 mm }",
    );
    std::fs::write(dir.path().join("c.chan"), &src).unwrap();
    let out = chan(&["run", "c.chan", "--quiet"], dir.path());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let res = dir.path().join("res");
    let names: Vec<String> = std::fs::read_dir(&res)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    // The shear probe reads the wall shear; it writes no profile of its own.
    let csvs: Vec<&String> = names.iter().filter(|n| n.contains("_profile")).collect();
    assert_eq!(csvs, ["small_profile1_x=2.5e-4m.csv"], "{names:?}");
    assert!(!res.join("profile_2.svg").exists());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["final_profiles"].as_array().unwrap().len(), 1);
    let md = std::fs::read_to_string(res.join("report.md")).unwrap();
    assert_eq!(md.matches("| u_max, profile").count(), 1, "{md}");
    assert_eq!(md.matches("| wall shear rate").count(), 1, "{md}");
    // Every cell of every column of the profile CSV is filled, and the
    // columns are the scheduled output times.
    let csv = std::fs::read_to_string(res.join(csvs[0])).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "y_m,u_at_t=0.01s,u_at_t=0.02s,u_at_t=0.03s,u_at_t=0.04s,u_at_t=0.05s"
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 20, "{csv}");
    for row in &rows {
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells.len(), 6, "{row}");
        assert!(
            cells.iter().all(|c| c.parse::<f64>().is_ok()),
            "an empty or bad cell: {row}"
        );
    }
    // shear.csv: the wall shear of each output interval's profile, the
    // last one the report's.
    let shear = std::fs::read_to_string(res.join("shear.csv")).unwrap();
    let mut lines = shear.lines();
    assert_eq!(lines.next().unwrap(), "t_s,shear_at_x=2.5e-4m", "{shear}");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 5, "{shear}");
    let reported = json["comparisons"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"].as_str().unwrap().starts_with("wall shear rate"))
        .unwrap()["measured"]
        .as_f64()
        .unwrap();
    assert_eq!(rows[4][1], reported, "{shear}");
    assert!(rows.windows(2).all(|w| w[0][0] < w[1][0]));
    // The .pvd says the scheduled times.
    let pvd = std::fs::read_to_string(res.join("small.pvd")).unwrap();
    for t in ["0", "0.01", "0.02", "0.03", "0.04", "0.05"] {
        assert!(pvd.contains(&format!("timestep=\"{t}\"")), "{pvd}");
    }
    // Frames carry what ParaView's SPH filters need.
    let frame = chan::io::vtk::read_points(&res.join("small_00005.vtp")).unwrap();
    let n = frame.points.len();
    assert_eq!(n, 650);
    for (name, comps) in [
        ("velocity", 3),
        ("density", 1),
        ("pressure", 1),
        ("mass", 1),
        ("h", 1),
        ("segment", 1),
        ("kind", 1),
        ("id", 1),
    ] {
        let a = frame.array(name).unwrap_or_else(|| panic!("no `{name}`"));
        assert_eq!((a.num_comp, a.data.len()), (comps, n * comps), "{name}");
    }
    let h: Vec<f64> = frame.array("h").unwrap().data.cast_into().unwrap();
    let h_report = json["case"]["h"].as_f64().unwrap();
    assert!(h.iter().all(|&v| v == h_report));
    let mass: Vec<f64> = frame.array("mass").unwrap().data.cast_into().unwrap();
    assert!(mass.iter().all(|&m| m > 0.0));
    // Provenance: version, command line, times, and the input's copy.
    let p = &json["provenance"];
    assert_eq!(p["chan_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(p["command_line"][1], "run");
    assert_eq!(p["command_line"][2], "c.chan");
    assert_eq!(p["input"], "c.chan");
    assert!(p["backend"].as_str().unwrap().starts_with("CPU"));
    for k in ["started_utc", "finished_utc"] {
        let t = p[k].as_str().unwrap();
        assert!(
            t.len() == 20 && t.ends_with('Z') && t.as_bytes()[10] == b'T',
            "{t}"
        );
    }
    assert_eq!(
        std::fs::read_to_string(res.join("input.chan")).unwrap(),
        src
    );
    // The console names the counts and prints no float noise.
    assert!(
        stderr.contains("650 particles (500 fluid, 150 wall)"),
        "{stderr}"
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("small: t = 0.05 s in "), "{stdout}");
}

/// `--set` overrides the case for the run and is recorded in its report.
#[test]
fn set_overrides_are_recorded_in_the_report() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("c.chan"), PLATES).unwrap();
    let out = chan(
        &["run", "c.chan", "--quiet", "--set", "end=0.02 s"],
        dir.path(),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let res = dir.path().join("res");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["provenance"]["overrides"][0], "end=0.02 s");
    assert!(
        (json["simulated_time"].as_f64().unwrap() - 0.02).abs() < 1e-9,
        "{}",
        json["simulated_time"]
    );
    let md = std::fs::read_to_string(res.join("report.md")).unwrap();
    assert!(md.contains("overridden with `--set end=0.02 s`"), "{md}");
    // The copy is the file as given; the overrides are on top of it.
    assert_eq!(
        std::fs::read_to_string(res.join("input.chan")).unwrap(),
        PLATES
    );
}

/// A directory in use by a live run is refused (exit 2, naming it); a lock
/// left by a dead process is taken over; a previous run's frames and stale
/// temporary files are removed.
#[test]
fn output_directory_is_locked_and_cleared() {
    let dir = tempfile::tempdir().unwrap();
    let src = PLATES.replace("end 0.05 s", "end 0.02 s");
    std::fs::write(dir.path().join("c.chan"), &src).unwrap();
    // An --out that is a file is named as such.
    std::fs::write(dir.path().join("afile"), "x").unwrap();
    let out = chan(&["run", "c.chan", "--out", "afile", "--quiet"], dir.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("afile is a file, not a directory"), "{err}");
    assert!(!err.contains("File exists"), "{err}");
    assert_eq!(
        std::fs::read_to_string(dir.path().join("afile")).unwrap(),
        "x"
    );
    let res = dir.path().join("res");
    std::fs::create_dir_all(&res).unwrap();
    let lock = res.join(".chan.lock");
    // This test's own process is alive.
    let me = std::process::id();
    std::fs::write(
        &lock,
        format!("pid {me}\ncommand `chan run other.chan`\nstarted 2026-12-18T09:00:00Z\n"),
    )
    .unwrap();
    let out = chan(&["run", "c.chan", "--quiet"], dir.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("pid {me}")) && err.contains("chan run other.chan"),
        "{err}"
    );
    assert!(!res.join("report.json").exists());
    // A dead process's lock, a longer run's frames and a killed writer's
    // temporary file.
    let mut gone = Command::new("true").spawn().unwrap();
    let dead = gone.id();
    gone.wait().unwrap();
    std::fs::write(&lock, format!("pid {dead}\ncommand `chan run c.chan`\n")).unwrap();
    for k in 0..9 {
        std::fs::write(res.join(format!("small_{k:05}.vtp")), "old").unwrap();
    }
    let tmp = res.join(format!(".small_00003.vtp.{dead}.0.tmp"));
    std::fs::write(&tmp, "half").unwrap();
    std::fs::write(res.join("notes.txt"), "mine").unwrap();
    let out = chan(&["run", "c.chan", "--quiet"], dir.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("taking it over"), "{err}");
    assert!(err.contains("removed a previous run's outputs"), "{err}");
    let pvd = chan::io::vtk::read_pvd(&res.join("small.pvd")).unwrap();
    let listed: Vec<&str> = pvd.iter().map(|(_, f)| f.as_str()).collect();
    let mut on_disk: Vec<String> = std::fs::read_dir(&res)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".vtp"))
        .collect();
    on_disk.sort();
    assert_eq!(on_disk, listed, "every frame on disk is in the .pvd");
    assert!(!tmp.exists() && !lock.exists());
    assert!(res.join("notes.txt").exists(), "other files are left alone");
}

/// The frames open in VTK's own reader (Python's `vtk`), which reads back
/// every point and every value chan wrote. Skipped where `vtk` cannot be
/// imported, unless CHAN_REQUIRE_VTK is set (CI sets it).
#[test]
fn frames_open_in_vtk() {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    let have = Command::new(&python)
        .args(["-c", "import numpy, vtkmodules.vtkIOXML"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !have {
        assert!(
            std::env::var_os("CHAN_REQUIRE_VTK").is_none(),
            "CHAN_REQUIRE_VTK is set but `{python}` cannot import numpy and vtkmodules.vtkIOXML (pip install vtk numpy)"
        );
        eprintln!(
            "skipped: no Python vtk module (pip install vtk; CHAN_REQUIRE_VTK=1 requires it)"
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // 4096 points: an f64 array is exactly one 32 KiB block (the case a
    // block count off by one gets wrong), velocity three blocks and a part.
    let n = 4096 + 7;
    let pos: Vec<[f64; 3]> = (0..n)
        .map(|i| [i as f64 * 1e-5, (i % 13) as f64 / 3.0, -(i as f64).sqrt()])
        .collect();
    let vel: Vec<[f64; 3]> = (0..n).map(|i| [1.0 / (i + 1) as f64, 0.1, -2e-7]).collect();
    let exact: Vec<f64> = (0..4096).map(|i| (i as f64).sin()).collect();
    let ids: Vec<u32> = (0..n as u32).map(|i| i * 7).collect();
    let seg: Vec<u16> = (0..n).map(|i| (i % 3) as u16).collect();
    let kinds: Vec<u8> = (0..n).map(|i| (i % 4) as u8).collect();
    use chan::io::vtk::{write_points, PointArray, Values};
    let path = dir.path().join("a.vtp");
    write_points(
        &path,
        &pos,
        &[
            PointArray::new("velocity", Values::Vec3(&vel)),
            PointArray::new("id", Values::U32(&ids)),
            PointArray::new("segment", Values::U16(&seg)),
            PointArray::new("kind", Values::U8(&kinds)),
        ],
    )
    .unwrap();
    let block = dir.path().join("b.vtp");
    write_points(
        &block,
        &pos[..4096],
        &[PointArray::new("mass", Values::F64(&exact))],
    )
    .unwrap();
    // And a run's frame, against chan's own reader.
    std::fs::write(
        dir.path().join("c.chan"),
        PLATES.replace("end 0.05 s", "end 0.01 s"),
    )
    .unwrap();
    assert!(chan(&["run", "c.chan", "--quiet"], dir.path())
        .status
        .success());
    let frame = dir.path().join("res/small_00001.vtp");
    // Floats go through JSON as their bits: exact whatever the parser.
    let script = r#"
import json, sys
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader
from vtkmodules.util.numpy_support import vtk_to_numpy
def values(a):
    v = vtk_to_numpy(a).ravel()
    if v.dtype.kind == "f":
        return ["f", v.astype("<f8").view("<u8").tolist()]
    return ["i", v.tolist()]
out = {}
for f in sys.argv[1:]:
    r = vtkXMLPolyDataReader()
    r.SetFileName(f)
    r.Update()
    if r.GetErrorCode() != 0:
        sys.exit(f"{f}: VTK error {r.GetErrorCode()}")
    o = r.GetOutput()
    d = {"points": [3, values(o.GetPoints().GetData())], "verts": o.GetNumberOfVerts()}
    pd = o.GetPointData()
    for i in range(pd.GetNumberOfArrays()):
        a = pd.GetArray(i)
        d[a.GetName()] = [a.GetNumberOfComponents(), values(a)]
    out[f] = d
print(json.dumps(out))
"#;
    let files = [&path, &block, &frame];
    let run = Command::new(&python)
        .arg("-c")
        .arg(script)
        .args(files.iter().map(|p| p.as_os_str()))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let get = |p: &Path, k: &str| -> Vec<f64> {
        let a = &v[p.to_str().unwrap()][k][1];
        let vals = a[1]
            .as_array()
            .unwrap_or_else(|| panic!("VTK read no `{k}` in {}", p.display()));
        vals.iter()
            .map(|x| match a[0].as_str() {
                Some("f") => f64::from_bits(x.as_u64().unwrap()),
                _ => x.as_i64().unwrap() as f64,
            })
            .collect()
    };
    let flat = |v: &[[f64; 3]]| v.iter().flatten().copied().collect::<Vec<f64>>();
    // Compared value by value, so that a failure names one value, not 12,000.
    fn same(what: &str, got: Vec<f64>, want: Vec<f64>) {
        assert_eq!(got.len(), want.len(), "{what}: length");
        if let Some(k) = (0..got.len()).find(|&k| got[k] != want[k]) {
            panic!("{what}[{k}]: VTK read {}, chan wrote {}", got[k], want[k]);
        }
    }
    same("points", get(&path, "points"), flat(&pos));
    assert_eq!(v[path.to_str().unwrap()]["verts"], n);
    same("velocity", get(&path, "velocity"), flat(&vel));
    assert_eq!(v[path.to_str().unwrap()]["velocity"][0], 3);
    same(
        "id",
        get(&path, "id"),
        ids.iter().map(|&i| i as f64).collect(),
    );
    same(
        "segment",
        get(&path, "segment"),
        seg.iter().map(|&i| i as f64).collect(),
    );
    same(
        "kind",
        get(&path, "kind"),
        kinds.iter().map(|&i| i as f64).collect(),
    );
    same("mass", get(&block, "mass"), exact);
    // The run's frame: VTK reads what chan's reader reads, array by array.
    let ours = chan::io::vtk::read_points(&frame).unwrap();
    assert_eq!(ours.points.len(), 650);
    same("frame points", get(&frame, "points"), flat(&ours.points));
    for a in &ours.arrays {
        let want: Vec<f64> = a.data.cast_into().unwrap();
        same(&a.name, get(&frame, &a.name), want);
    }
    for k in ["mass", "h", "segment"] {
        assert!(ours.array(k).is_some(), "no {k}");
    }
}
