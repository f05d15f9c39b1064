//! Running built cases: one, or several side by side (a sweep's points, a
//! validation's runs), on the backend asked for, each into its own
//! directory with its report.

use crate::case::Case;
use crate::engine::{cpu::CpuBackend, Backend, Params, State};
use crate::geometry::ParticleSet;
use crate::gpu::{engine::GpuBackend, Gpu, GpuError};
use crate::io::format::num;
use crate::report::Report;
use crate::run::RunResult;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Duration;

/// Where to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Where {
    /// A hardware GPU when there is one and the case runs on it, else the CPU.
    Auto,
    Cpu,
    /// Any adapter wgpu finds, software ones too; an error when none runs it.
    Gpu,
}

impl Where {
    /// Whether runs go to a GPU (then one at a time).
    pub fn on_gpu(self) -> bool {
        match self {
            Where::Cpu => false,
            Where::Gpu => true,
            Where::Auto => Gpu::hardware().is_ok(),
        }
    }
}

/// A built case and the directory its outputs go to.
pub struct Job {
    pub case: Case,
    pub set: ParticleSet,
    pub out: PathBuf,
    /// The `.chan` file the case was read from, copied into `out` and named
    /// in the report; None where the case was derived in code (validation
    /// runs at another spacing).
    pub input: Option<PathBuf>,
    pub checkpoints: Checkpoints,
}

/// How a job writes checkpoints (`run::checkpoint`) and whether it
/// continues the one in its directory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Checkpoints {
    /// Wall time between checkpoints; None: only when a stop signal ends
    /// the run.
    pub every: Option<Duration>,
    pub resume: Resume,
}

/// Whether a job continues the checkpoint in its directory.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resume {
    /// Start from the beginning (a checkpoint there is removed).
    Never,
    /// Continue the checkpoint there when it is of this case (`chan validate`).
    IfFound,
    /// Continue it; an error when there is none or it is of another case
    /// (`chan run --resume`).
    Required,
}

/// Checkpoints every 10 minutes of wall time.
pub const CHECKPOINT_EVERY: Duration = Duration::from_secs(600);

impl Checkpoints {
    /// Every [`CHECKPOINT_EVERY`], starting from the beginning.
    pub fn fresh() -> Self {
        Checkpoints {
            every: Some(CHECKPOINT_EVERY),
            resume: Resume::Never,
        }
    }
}

/// A finished run: the result, its report, and the comparisons as text (one
/// block, so that runs side by side do not interleave their output).
pub struct Done {
    pub result: RunResult,
    pub report: Report,
    pub summary: String,
}

/// The backend asked for; `Auto` says on stderr why it falls back to the CPU.
pub fn backend(
    choice: Where,
    params: &Params,
    set: &ParticleSet,
    threads: usize,
) -> Result<Box<dyn Backend>, String> {
    let state = || State::from_particles(set);
    let gpu = match choice {
        Where::Cpu => None,
        Where::Gpu => Some(Gpu::new()),
        Where::Auto => Some(Gpu::hardware()),
    };
    if let Some(device) = gpu {
        match device.and_then(|g| GpuBackend::new(g, params.clone(), set.domain.clone(), state())) {
            Ok(b) => return Ok(Box::new(b)),
            Err(e) if choice == Where::Gpu => {
                return Err(format!(
                    "--backend gpu: {e}; `--backend cpu` runs the case on the CPU"
                ))
            }
            Err(GpuError::NoAdapter(_)) => {
                eprintln!("backend: no hardware GPU found; running on the CPU")
            }
            Err(e) => eprintln!("backend: {e}; running on the CPU"),
        }
    }
    Ok(Box::new(CpuBackend::try_new(
        params.clone(),
        set.domain.clone(),
        state(),
        threads,
    )?))
}

/// Run one job on `threads` CPU threads (0: every core) and write its report.
/// The job's directory is locked for the run, and a previous run's outputs
/// there are removed first.
pub fn run_one(job: &Job, threads: usize, choice: Where, quiet: bool) -> Result<Done, String> {
    let (case, set) = (&job.case, &job.set);
    let params = Params::new(case, &set.domain);
    // Locked before a checkpoint is read, so that no other run writes one
    // there meanwhile; a fresh run locks once its backend is up (a backend
    // that fails leaves no directory).
    let early = match job.checkpoints.resume {
        Resume::Never => None,
        _ => Some(crate::io::outdir::lock(&job.out)?),
    };
    let resume = found_checkpoint(job)?;
    // Only the CPU backend writes checkpoints: one continues there.
    let choice = match (&resume, choice) {
        (None, c) => c,
        (Some(_), Where::Gpu) => {
            return Err(format!(
                "{}: the checkpoint continues on the CPU backend (the GPU backend keeps its state on the device and writes none): drop `--backend gpu`",
                job.out.display()
            ))
        }
        (Some(_), _) => Where::Cpu,
    };
    let mut backend = backend(choice, &params, set, threads)?;
    let _lock = match early {
        Some(l) => l,
        None => crate::io::outdir::lock(&job.out)?,
    };
    if let Some(c) = &resume {
        let s = &c.engine.state;
        eprintln!(
            "{}: resuming the checkpoint of {} at t = {} s, step {}",
            case.name,
            c.written_utc,
            num(s.time),
            s.step
        );
    } else {
        let (frames, files) = crate::io::outdir::clear(&job.out, &case.name)?;
        if frames + files > 0 {
            eprintln!(
                "note: removed a previous run's outputs from {} ({frames} frame(s), {files} other file(s))",
                job.out.display()
            );
        }
    }
    let origin = match &resume {
        Some(c) => c.origin.clone(),
        None => crate::run::Origin {
            input: job.input.as_ref().map(|p| p.display().to_string()),
            source: job.input.as_ref().and_then(|p| std::fs::read(p).ok()),
            overrides: case.overrides.clone(),
            start: case.initial.clone(),
        },
    };
    if let (Some(input), None) = (&job.input, &resume) {
        crate::io::provenance::copy_input(input, &job.out).map_err(|e| {
            format!(
                "cannot copy {} into {}: {e}",
                input.display(),
                job.out.display()
            )
        })?;
    }
    let c = set.counts();
    eprintln!(
        "{}: {} on {}",
        case.name,
        crate::io::format::particle_counts(
            set.len(),
            c.fluid,
            c.wall,
            c.inlet_buffer + c.outlet_buffer
        ),
        backend.describe()
    );
    eprintln!("{}", params.sound_reason);
    if case.initial != crate::case::Initial::Rest {
        eprintln!("start: {}", case.initial.describe());
    }
    if let Some(w) = crate::initial::start_warning(case) {
        eprintln!("warning: {w}");
    }
    if params.shifting {
        eprintln!(
            "packing: transport-velocity shifting (p_b = {} Pa, no net shift through a cross section) and relaxation toward the summation density",
            num(params.background_pressure())
        );
    }
    let opts = crate::run::RunOptions {
        out: job.out.clone(),
        progress: !quiet && std::io::stderr().is_terminal(),
    };
    let mut ck = backend
        .checkpoints()
        .then(|| crate::run::Checkpointing::new(job.checkpoints.every, origin, resume));
    if ck.is_none() && job.checkpoints.every.is_some() {
        eprintln!(
            "note: {} writes no checkpoints (its state lives on the device): a stopped run starts again",
            backend.describe()
        );
    }
    let result = crate::run::run_with(case, set, &params, backend.as_mut(), &opts, ck.as_mut())
        .map_err(|e| e.to_string())?;
    let (chan_version, git_describe) = crate::io::provenance::version();
    let provenance = crate::io::provenance::Provenance {
        chan_version,
        git_describe,
        command_line: std::env::args().collect(),
        backend: result.backend.clone(),
        threads_requested: threads,
        started_utc: result.started_utc.clone(),
        finished_utc: result.finished_utc.clone(),
        resumed_utc: result.resumed_utc.clone(),
        input: job.input.as_ref().map(|p| p.display().to_string()),
        input_copy: job
            .input
            .as_ref()
            .map(|_| crate::io::provenance::INPUT_COPY.to_string()),
        overrides: case.overrides.clone(),
    };
    let report = crate::report::write_report(&job.out, case, &result, Some(&provenance))
        .map_err(|e| format!("cannot write the report in {}: {e}", job.out.display()))?;
    let summary = summary(&result, &report, &job.out);
    Ok(Done {
        result,
        report,
        summary,
    })
}

/// The checkpoint in the job's directory that it continues, as its
/// `checkpoints.resume` asks.
fn found_checkpoint(job: &Job) -> Result<Option<crate::run::Checkpoint>, String> {
    use crate::run::Checkpoint;
    let dir = &job.out;
    match job.checkpoints.resume {
        Resume::Never => Ok(None),
        Resume::IfFound => match Checkpoint::read(dir) {
            Ok(Some(c)) => match c.check(&job.case, &job.set) {
                Ok(()) => Ok(Some(c)),
                Err(e) => {
                    eprintln!("note: {}: not resumed: {e}", dir.display());
                    Ok(None)
                }
            },
            Ok(None) => Ok(None),
            Err(e) => {
                eprintln!("note: not resumed: {e}");
                Ok(None)
            }
        },
        Resume::Required => {
            let c = Checkpoint::read(dir)?.ok_or_else(|| no_checkpoint(dir))?;
            c.check(&job.case, &job.set)
                .map_err(|e| format!("{}: {e}", dir.display()))?;
            Ok(Some(c))
        }
    }
}

/// Why there is nothing to resume in `dir`.
pub fn no_checkpoint(dir: &std::path::Path) -> String {
    format!(
        "no checkpoint in {} (a run writes {} every --checkpoint-every and when a signal stops it; a finished run removes it)",
        dir.display(),
        crate::run::checkpoint::FILE
    )
}

fn summary(result: &RunResult, report: &Report, out: &std::path::Path) -> String {
    let mut s = String::new();
    for c in &report.comparisons {
        let unit = if c.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", c.unit)
        };
        let _ = match (c.analytic, c.rel_error) {
            (Some(a), Some(e)) => writeln!(
                s,
                "  {:<28} {:>12}{unit} (analytic {}, {:+.2}%)",
                c.name,
                c.measured_text(),
                num(a),
                e * 100.0
            ),
            _ => writeln!(s, "  {:<28} {:>12}{unit}", c.name, c.measured_text()),
        };
    }
    if let (Some(e), Some(b)) = (result.exchange, result.mass_balance()) {
        let _ = writeln!(
            s,
            "  buffers: {} created, {} entered the fluid, {} left it, {} removed; fluid {} → {}; balance {b} particles",
            e.created, e.entered, e.left, e.removed, result.fluid, result.fluid_final
        );
    }
    if let Some(p) = crate::run::packing::closest(&result.packing) {
        let _ = writeln!(
            s,
            "  packing: closest fluid pair {} at t = {} s; at the end {:.2}% closer than {} dp",
            p.closest_text(),
            num(p.time),
            100.0 * result.packing.last().map_or(0.0, |e| e.close_fraction),
            crate::run::packing::CLOSE,
        );
    }
    for w in report.notes.iter().filter(|n| n.starts_with("warning:")) {
        let _ = writeln!(s, "  {w}");
    }
    let _ = writeln!(
        s,
        "{}: t = {} s in {} steps, {} s wall, {} particle-steps/s; results in {}",
        result.case,
        num(result.time),
        result.steps,
        crate::io::format::sig(result.wall_seconds, 3),
        crate::io::format::sig(result.particle_steps_per_second(), 4),
        out.display()
    );
    s
}

/// Run the jobs; the results are in the jobs' order. On the CPU they run side
/// by side with the cores shared out (one run on fewer threads scales better
/// than one on all of them); a GPU takes them one at a time. Each summary is
/// printed as its run ends.
pub fn run_all(
    jobs: &[Job],
    threads: usize,
    choice: Where,
    quiet: bool,
) -> Vec<Result<Done, String>> {
    // One job bigger than all the others together (a case at the paper's
    // spacing with its coarser convergence runs) would leave cores idle once
    // the small ones finish: it runs first, on every core, alone.
    let sizes: Vec<usize> = jobs.iter().map(|j| j.set.len()).collect();
    let total: usize = sizes.iter().sum();
    if let Some(big) = (0..jobs.len()).find(|&k| jobs.len() > 1 && 2 * sizes[k] > total) {
        let first = run_one(&jobs[big], threads, choice, quiet);
        if let Ok(d) = &first {
            print!("{}", d.summary);
        }
        let rest: Vec<usize> = (0..jobs.len()).filter(|&k| k != big).collect();
        let mut others = side_by_side(
            &rest.iter().map(|&k| &jobs[k]).collect::<Vec<_>>(),
            threads,
            choice,
            quiet,
        )
        .into_iter();
        let mut first = Some(first);
        return (0..jobs.len())
            .map(|k| {
                if k == big {
                    first.take().unwrap()
                } else {
                    others.next().unwrap()
                }
            })
            .collect();
    }
    side_by_side(&jobs.iter().collect::<Vec<_>>(), threads, choice, quiet)
}

fn side_by_side(
    jobs: &[&Job],
    threads: usize,
    choice: Where,
    quiet: bool,
) -> Vec<Result<Done, String>> {
    pool(jobs.len(), threads, choice, |k, per_job, alone| {
        let r = run_one(jobs[k], per_job, choice, quiet || !alone);
        if let Ok(d) = &r {
            print!("{}", d.summary);
        }
        r
    })
}

/// Runs tasks 0..n side by side, the cores shared out among as many as
/// there are cores (one at a time on a GPU), each taking the next task as it
/// finishes one; `task(k, threads, alone)` runs task k on `threads` (alone:
/// no other task runs beside it, so it may draw a progress bar). The results
/// are in the tasks' order.
pub fn pool<T: Send>(
    n: usize,
    threads: usize,
    choice: Where,
    task: impl Fn(usize, usize, bool) -> T + Sync,
) -> Vec<T> {
    let cores = if threads > 0 {
        threads
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    };
    let side_by_side = if choice.on_gpu() {
        1
    } else {
        cores.min(n).max(1)
    };
    let per_task = if side_by_side > 1 {
        (cores / side_by_side).max(1)
    } else {
        threads
    };
    if side_by_side > 1 {
        eprintln!("{n} runs, {side_by_side} at a time on {per_task} thread(s) each");
    }
    let next = AtomicUsize::new(0);
    let results: Vec<Mutex<Option<T>>> = (0..n).map(|_| Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..side_by_side {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= n {
                    break;
                }
                let r = task(k, per_task, side_by_side == 1);
                *results[k].lock().unwrap() = Some(r);
            });
        }
    });
    results
        .into_iter()
        .map(|m| m.into_inner().unwrap().expect("every task ran"))
        .collect()
}
