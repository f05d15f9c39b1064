//! Checkpoint and resume: a run stopped half-way and resumed from its
//! checkpoint ends bit for bit where the same run uninterrupted ends —
//! every particle array, the flow-rate series, the profiles, the frames —
//! for a periodic and an inlet/outlet case, symplectic and Verlet; a
//! run resumed while its steady test runs stops steady at the same step; a
//! checkpoint of another case is refused; `chan run --resume` after a
//! SIGKILL and after a SIGTERM; and validation's runs continuing theirs.

mod support;

use chan::engine::cpu::CpuBackend;
use chan::engine::{Backend, Params, State};
use chan::run::{Checkpoint, Checkpointing, Origin, RunError, RunOptions, RunResult};
use std::path::Path;
use support::checked_case;

/// A periodic channel between plates, 20 rows, with every probe; the steady
/// test runs (and never stops it).
fn periodic(integrator: &str) -> String {
    format!(
        "case periodic
dimensions 2
fluid water {{ density 1000 kg/m3  viscosity 1e-6 m2/s }}
channel {{ segment {{ length 0.3 mm  gap 0.4 mm }}  walls 3 layers }}
periodic
force 0.5 m/s2
particles {{ spacing 2e-5 m }}
physics {{ viscosity laminar  boundary noslip  sound 0.2 m/s  diffusion 0.1 }}
time {{ integrator {integrator}  end 0.008 s  steady 1e-12 over 0.002 s }}
output \"res\" {{ vtk every 0.002 s  profile at x = 0.15 mm along y  flowrate at x = 0.1 mm, 0.2 mm  shear at x = 0.15 mm }}
"
    )
}

/// A sudden expansion with an inlet and an outlet: buffer particles enter,
/// leave and are created within the run.
fn expansion(integrator: &str) -> String {
    format!(
        "case expansion
dimensions 2
fluid water {{ density 1000 kg/m3  viscosity 1e-6 m2/s }}
channel {{
  segment narrow {{ length 0.2 mm  gap 0.2 mm }}
  segment wide   {{ length 0.3 mm  gap 0.4 mm }}
  align centre
  walls 3 layers
}}
inlet  {{ velocity 0.02 m/s  buffer 4 layers }}
outlet {{ pressure 0 Pa  buffer 4 layers }}
particles {{ spacing 2e-5 m }}
physics {{ sound 1 m/s  diffusion 0.1 }}
time {{ integrator {integrator}  end 0.006 s  steady 1e-12 over 0.002 s }}
output \"res\" {{ vtk every 0.0015 s  profile at x = 0.3 mm along y  flowrate at x = 0.15 mm, 0.35 mm }}
"
    )
}

/// A CPU backend of the case, at the start.
fn start(
    src: &str,
) -> (
    chan::case::Case,
    chan::geometry::ParticleSet,
    Params,
    CpuBackend,
) {
    let case = checked_case(src);
    let mut set = chan::geometry::build(&case).unwrap();
    // The case's start, as `chan run` builds it (a no-op from rest).
    chan::initial::apply(&case, &mut set, &chan::numerics::eos(&case)).unwrap();
    let params = Params::new(&case, &set.domain);
    let b = CpuBackend::new(
        params.clone(),
        set.domain.clone(),
        State::from_particles(&set),
        0,
    );
    (case, set, params, b)
}

fn opts(dir: &Path) -> RunOptions {
    RunOptions {
        out: dir.to_path_buf(),
        progress: false,
    }
}

/// The case run straight through (no checkpoints) into `dir`.
fn straight(src: &str, dir: &Path) -> (State, RunResult) {
    let (case, set, params, mut b) = start(src);
    let r = chan::run::run(&case, &set, &params, &mut b, &opts(dir)).unwrap();
    (b.state().clone(), r)
}

/// The case stopped after `stop` steps (its checkpoint written), then
/// resumed from the checkpoint by a new backend, into `dir`.
/// Run `src` into `dir` and stop it at step `stop`, leaving a checkpoint.
fn stopped_at(src: &str, dir: &Path, stop: u64) -> RunResult {
    let (case, set, params, mut b) = start(src);
    let mut ck = Checkpointing::new(None, Origin::default(), None);
    ck.stop_at_step = Some(stop);
    chan::run::run_with(&case, &set, &params, &mut b, &opts(dir), Some(&mut ck)).unwrap()
}

fn stopped_and_resumed(src: &str, dir: &Path, stop: u64) -> (State, RunResult) {
    let r = stopped_at(src, dir, stop);
    assert_eq!(r.outcome, chan::run::Outcome::Interrupted);
    assert_eq!(r.steps, stop);
    let c = Checkpoint::read(dir)
        .unwrap()
        .expect("a checkpoint was written");
    let (case, set, params, mut b) = start(src);
    let mut ck = Checkpointing::new(None, Origin::default(), Some(c));
    let r = chan::run::run_with(&case, &set, &params, &mut b, &opts(dir), Some(&mut ck)).unwrap();
    assert!(
        !chan::run::checkpoint::path(dir).exists(),
        "a finished run removes its checkpoint"
    );
    (b.state().clone(), r)
}

/// Every file the runs wrote but the report (which has wall times), equal
/// byte for byte; returns how many were compared.
fn same_outputs(a: &Path, b: &Path) -> usize {
    let mut names: Vec<String> = std::fs::read_dir(a)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| !n.starts_with("report."))
        .collect();
    names.sort();
    for n in &names {
        let (x, y) = (std::fs::read(a.join(n)).unwrap(), std::fs::read(b.join(n)));
        assert!(y.as_ref().is_ok_and(|y| *y == x), "{n} differs");
    }
    let theirs = std::fs::read_dir(b)
        .unwrap()
        .filter(|e| {
            !e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("report.")
        })
        .count();
    assert_eq!(theirs, names.len(), "the resumed run wrote other files");
    names.len()
}

fn bits3(v: &[[f64; 3]]) -> Vec<[u64; 3]> {
    v.iter().map(|p| p.map(f64::to_bits)).collect()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The whole comparison: straight vs stopped at `stop` and resumed.
fn resumes_bit_for_bit(src: &str, stop: u64) {
    let (da, db) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (a, ra) = straight(src, da.path());
    assert!(
        ra.steps > stop + 10,
        "the run ({} steps) outlasts the stop",
        ra.steps
    );
    let (b, rb) = stopped_and_resumed(src, db.path(), stop);
    assert_eq!(ra.outcome, rb.outcome);
    assert_eq!((a.step, a.time.to_bits()), (b.step, b.time.to_bits()));
    assert_eq!(a.len(), b.len());
    assert_eq!(a.id, b.id);
    assert_eq!(a.kind, b.kind);
    assert_eq!(bits3(&a.pos), bits3(&b.pos), "positions");
    assert_eq!(bits3(&a.vel), bits3(&b.vel), "velocities");
    assert_eq!(bits(&a.drho), bits(&b.drho), "densities");
    assert_eq!(bits(&a.mass), bits(&b.mass), "masses");
    assert_eq!(bits(&a.pressure), bits(&b.pressure), "pressures");
    assert_eq!(ra.last_dt.to_bits(), rb.last_dt.to_bits());
    assert_eq!(ra.exchange, rb.exchange);
    assert_eq!(ra.frames, rb.frames);
    // The packing series carries over the checkpoint: the start's sample
    // and every output's, once each.
    assert!(ra.packing.len() >= 2, "{:?}", ra.packing);
    assert_eq!(ra.packing, rb.packing);
    assert_eq!(ra.flow_rates.times, rb.flow_rates.times);
    assert_eq!(ra.flow_rates.values, rb.flow_rates.values);
    assert_eq!(ra.flow_rates.final_mean, rb.flow_rates.final_mean);
    assert_eq!(ra.profiles.len(), rb.profiles.len());
    for (p, q) in ra.profiles.iter().zip(&rb.profiles) {
        assert_eq!(p.times, q.times);
        for (x, y) in p.profiles.iter().zip(&q.profiles) {
            assert_eq!((&x.bins, bits(&x.u)), (&y.bins, bits(&y.u)));
        }
    }
    assert_eq!(
        ra.shear.iter().map(|s| s.rate).collect::<Vec<_>>(),
        rb.shear.iter().map(|s| s.rate).collect::<Vec<_>>()
    );
    // Frames, the .pvd, the CSV series and profiles.
    let n = same_outputs(da.path(), db.path());
    assert!(n >= 5, "{n} files compared");
}

#[test]
fn a_periodic_run_resumes_bit_for_bit_symplectic() {
    resumes_bit_for_bit(&periodic("symplectic"), 137);
}

#[test]
fn a_periodic_run_resumes_bit_for_bit_verlet() {
    // Stopped between two full steps of the Verlet cycle.
    resumes_bit_for_bit(&periodic("verlet every 7"), 240);
}

#[test]
fn a_run_resumed_mid_test_stops_steady_at_the_same_step() {
    // From the developed start the flow is steady within a few windows: a
    // run stopped while the monitor's windows are filling and one stopped
    // while they agree both stop steady where the straight run does (the
    // monitor's chunks and its run of agreements carry over the checkpoint).
    let src = periodic("symplectic")
        .replacen("\nperiodic\n", "\nperiodic\ninitial developed\n", 1)
        .replace(
            "end 0.008 s  steady 1e-12 over 0.002 s",
            "end 0.1 s  steady 1e-3 over 0.005 s",
        );
    let (_, ra) = straight(&src, tempfile::tempdir().unwrap().path());
    assert!(
        matches!(ra.outcome, chan::run::Outcome::Steady { .. }),
        "{:?} at {} steps",
        ra.outcome,
        ra.steps
    );
    for stop in [ra.steps / 3, ra.steps - 12] {
        resumes_bit_for_bit(&src, stop);
    }
}

/// The first step after `after` that changed a particle's role at a plane:
/// stopped there, the checkpoint has lists to rebuild by a re-sort.
fn role_change_after(src: &str, after: u64) -> u64 {
    let (_, _, _, mut b) = start(src);
    let mut last = b.exchange().expect("an inlet/outlet case");
    loop {
        b.step().unwrap();
        let now = b.exchange().unwrap();
        if b.steps() > after && now != last {
            return b.steps();
        }
        last = now;
    }
}

#[test]
fn an_inlet_outlet_run_resumes_bit_for_bit_symplectic() {
    let src = expansion("symplectic");
    // Just after particles changed roles (a re-sort due), and between two.
    resumes_bit_for_bit(&src, role_change_after(&src, 400));
    resumes_bit_for_bit(&src, 517);
}

#[test]
fn an_inlet_outlet_run_resumes_bit_for_bit_verlet() {
    resumes_bit_for_bit(&expansion("verlet every 5"), 263);
}

#[test]
fn a_checkpoint_of_another_case_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let src = periodic("symplectic");
    stopped_at(&src, dir.path(), 20);
    // The same channel with another force: another case.
    let other = src.replace("force 0.5 m/s2", "force 0.25 m/s2");
    let (case, set, params, mut b) = start(&other);
    let c = Checkpoint::read(dir.path()).unwrap().unwrap();
    let mut ck = Checkpointing::new(None, Origin::default(), Some(c));
    let e = chan::run::run_with(
        &case,
        &set,
        &params,
        &mut b,
        &opts(dir.path()),
        Some(&mut ck),
    )
    .unwrap_err();
    assert!(matches!(e, RunError::Checkpoint(_)), "{e}");
    assert!(e.to_string().contains("another case"), "{e}");
    assert_eq!(b.steps(), 0, "nothing ran");
    // Not a checkpoint at all.
    std::fs::write(chan::run::checkpoint::path(dir.path()), b"PK\x03\x04 a zip").unwrap();
    let e = Checkpoint::read(dir.path()).err().unwrap();
    assert!(e.contains("not a chan checkpoint"), "{e}");
}

/// A temporary directory holding `c.chan`: the periodic case run longer
/// than the others, so that a `chan run` child is still running when it is
/// stopped.
#[cfg(unix)]
fn long_periodic_case() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let src = periodic("symplectic")
        .replace("end 0.008 s", "end 0.05 s")
        .replace("vtk every 0.002 s", "vtk every 0.01 s");
    std::fs::write(dir.path().join("c.chan"), src).unwrap();
    dir
}

/// `chan run c.chan` (with `extra` arguments) into `out` under `dir`, on
/// one thread, to its end.
#[cfg(unix)]
fn run_straight(dir: &Path, extra: &[&str], out: &str) {
    let mut args = vec!["run", "c.chan", "--quiet", "--threads", "1", "--out", out];
    args.extend(extra);
    support::chan_ok(&args, dir);
}

/// `chan run c.chan` (with `extra` arguments) into `out` under `dir`, no
/// periodic checkpoints, stopped by SIGTERM once its first frame after the
/// start is written; the output directory.
#[cfg(unix)]
fn stopped_by_sigterm(dir: &Path, extra: &[&str], out: &str) -> std::path::PathBuf {
    use std::process::{Command, Stdio};
    let stopped = dir.join(out);
    let child = Command::new(env!("CARGO_BIN_EXE_chan"))
        .args(["run", "c.chan", "--quiet", "--threads", "1", "--out", out])
        .args(extra)
        .args(["--checkpoint-every", "off"])
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let status =
        support::signal_once_written(child, &stopped.join("periodic_00001.vtp"), libc::SIGTERM);
    assert_eq!(status.status.code(), Some(143));
    stopped
}

/// `chan run` killed with SIGKILL after it wrote a periodic checkpoint, and
/// one stopped by SIGTERM (which writes one), each then `chan run
/// --resume`d: the outputs are those of the run uninterrupted.
#[cfg(unix)]
#[test]
fn a_killed_run_resumes_from_its_checkpoint() {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let dir = long_periodic_case();
    let chan = env!("CARGO_BIN_EXE_chan");
    run_straight(dir.path(), &[], "straight");
    let killed = dir.path().join("killed");
    let mut child = Command::new(chan)
        .args([
            "run",
            "c.chan",
            "--quiet",
            "--threads",
            "1",
            "--out",
            "killed",
        ])
        .args(["--checkpoint-every", "200ms"])
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !chan::run::checkpoint::path(&killed).exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before a checkpoint"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no checkpoint written"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // Some steps past the checkpoint, which the resumed run takes again.
    std::thread::sleep(Duration::from_millis(300));
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert!(!status.success(), "killed, not finished");
    let at = Checkpoint::read(&killed)
        .unwrap()
        .unwrap()
        .engine
        .state
        .step;
    assert!(at > 0);
    // The GPU backend keeps no checkpoint it could continue.
    let out = support::chan(
        &["run", "--resume", "killed", "--backend", "gpu"],
        dir.path(),
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("continues on the CPU backend"), "{err}");
    let out = support::chan(&["run", "--resume", "killed", "--quiet"], dir.path());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("resuming"), "{err}");
    let n = same_outputs(&dir.path().join("straight"), &killed);
    assert!(n >= 7, "{n} files compared");
    let report = |d: &str| -> serde_json::Value {
        serde_json::from_str(
            &std::fs::read_to_string(dir.path().join(d).join("report.json")).unwrap(),
        )
        .unwrap()
    };
    let (a, b) = (report("straight"), report("killed"));
    for k in [
        "steps",
        "simulated_time",
        "last_dt",
        "outcome",
        "final_flow_rates",
        "final_profiles",
        "comparisons",
    ] {
        assert_eq!(
            a.pointer(&format!("/{k}")),
            b.pointer(&format!("/{k}")),
            "{k}"
        );
    }
    // Nothing left to resume.
    let out = support::chan(&["run", "--resume", "killed"], dir.path());
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no checkpoint"));

    // SIGTERM (a batch system's time limit): the run stops, writes its
    // checkpoint (none periodic), and resumes to the same end.
    let stopped = stopped_by_sigterm(dir.path(), &[], "stopped");
    assert!(chan::run::checkpoint::path(&stopped).exists());
    support::chan_ok(&["run", "--resume", "stopped", "--quiet"], dir.path());
    same_outputs(&dir.path().join("straight"), &stopped);
}

/// A run started with `chan run --from DIR --scale K`, stopped by SIGTERM
/// and resumed, ends where the same warm start run straight through ends:
/// the checkpoint keeps the start, which the file does not say.
#[cfg(unix)]
#[test]
fn a_warm_started_run_resumes_from_the_same_start() {
    let dir = long_periodic_case();
    let warm = ["--from", "first", "--scale", "0.5"];
    run_straight(dir.path(), &[], "first");
    run_straight(dir.path(), &warm, "straight");
    let stopped = stopped_by_sigterm(dir.path(), &warm, "stopped");
    support::chan_ok(&["run", "--resume", "stopped", "--quiet"], dir.path());
    let n = same_outputs(&dir.path().join("straight"), &stopped);
    assert!(n >= 7, "{n} files compared");
    // And the warm start did start warm: the first frames differ.
    let first = |d: &str| std::fs::read(dir.path().join(d).join("periodic_00000.vtp")).unwrap();
    assert_ne!(first("first"), first("straight"));
}

/// What `chan validate` runs do (`Resume::IfFound`): a run whose directory
/// holds a checkpoint of its case continues it; one of another case is
/// left alone and the run starts from the beginning.
#[test]
fn runs_that_find_their_checkpoint_continue_it() {
    use chan::app::batch::{run_one, Checkpoints, Job, Resume, Where};
    let src = periodic("symplectic");
    let job = |src: &str, dir: &Path, resume| {
        let case = checked_case(src);
        let set = chan::geometry::build(&case).unwrap();
        Job {
            case,
            set,
            out: dir.to_path_buf(),
            input: None,
            checkpoints: Checkpoints {
                every: None,
                resume,
            },
        }
    };
    let (da, db) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let a = run_one(&job(&src, da.path(), Resume::Never), 0, Where::Cpu, true).unwrap();
    // Stopped half-way, as a killed validation leaves it.
    stopped_at(&src, db.path(), a.result.steps / 2);
    let b = run_one(&job(&src, db.path(), Resume::IfFound), 0, Where::Cpu, true).unwrap();
    assert_eq!(a.result.steps, b.result.steps);
    assert!(same_outputs(da.path(), db.path()) >= 5);
    // A checkpoint of another case: not resumed, the run starts afresh.
    stopped_at(&src, db.path(), 10);
    let other = src.replace("force 0.5 m/s2", "force 0.25 m/s2");
    let c = run_one(
        &job(&other, db.path(), Resume::IfFound),
        0,
        Where::Cpu,
        true,
    )
    .unwrap();
    assert_ne!(
        c.result.flow_rates.values, a.result.flow_rates.values,
        "the other case's own run"
    );
    assert!(!chan::run::checkpoint::path(db.path()).exists());
}
