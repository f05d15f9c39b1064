//! `chan compile` and `chan run` as a user calls them.

use std::path::Path;
use std::process::Command;

fn chan(args: &[&str], dir: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_chan"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("chan runs")
}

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
    let back = chan::vtk::read_particles(&dir.path().join("p.vtp")).unwrap();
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
    let pvd = chan::vtk::read_pvd(&res.join("small.pvd")).unwrap();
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
fn have_gpu() -> bool {
    match chan::gpu::Gpu::new() {
        Ok(_) => true,
        Err(e) if std::env::var_os("CHAN_REQUIRE_GPU").is_some() => panic!("{e}"),
        Err(e) => {
            eprintln!("GPU test skipped: {e}");
            false
        }
    }
}

/// `--backend gpu` runs the case and gives the CPU's answers; the report
/// names the device.
#[test]
fn gpu_run_matches_the_cpu_run() {
    if !have_gpu() {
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
    let backends: &[&str] = if have_gpu() {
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
    let pvd = chan::vtk::read_pvd(&res.join("blowup.pvd")).unwrap();
    let last = &pvd.last().unwrap().1;
    let frame = chan::vtk::read_points(&res.join(last)).unwrap();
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

/// Ctrl-C: the run stops at the next step with exit code 130, and the frames
/// so far, the .pvd and a report saying it was interrupted are all valid.
#[test]
fn interrupt_leaves_valid_outputs() {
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
    // Wait until a few frames exist, then interrupt.
    let t0 = std::time::Instant::now();
    while chan::vtk::read_pvd(&pvd_path).map_or(0, |p| p.len()) < 3 {
        assert!(t0.elapsed().as_secs() < 60, "no frames after 60 s");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    let pvd = chan::vtk::read_pvd(&pvd_path).unwrap();
    for (_, f) in &pvd {
        chan::vtk::read_points(&dir.path().join("res").join(f)).unwrap();
    }
    let report = std::fs::read_to_string(dir.path().join("res/report.md")).unwrap();
    assert!(report.contains("interrupted"), "{report}");
}
