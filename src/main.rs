//! The `chan` command line.

use chan::check;
use chan::diagnostic::{self, Severity};
use clap::{Parser, Subcommand, ValueEnum};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "chan",
    version,
    about = "Compile and run micro-channel SPH flow cases"
)]
struct Cli {
    /// When to colour diagnostics.
    #[arg(long, value_enum, default_value_t = Color::Auto, global = true)]
    color: Color,
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Color {
    Auto,
    Always,
    Never,
}

#[derive(Subcommand)]
enum Command {
    /// Check cases and print a summary of each (exit 1 if any has errors).
    Check {
        /// .chan files to check.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Treat warnings as errors.
        #[arg(long)]
        deny_warnings: bool,
        /// Print only diagnostics, no summary.
        #[arg(short, long)]
        quiet: bool,
    },
    /// Compile a case into its initial particle set, written as VTK (.vtp).
    Compile {
        file: PathBuf,
        /// Output file (default: <output dir of the case>/particles.vtp).
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Run a case: VTK frames, probes (CSV), report.json/report.md and plots.
    Run {
        file: PathBuf,
        /// Output directory (default: the case's `output` directory).
        #[arg(long)]
        out: Option<PathBuf>,
        /// CPU threads (default: every core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Where to run: `gpu` (any adapter wgpu finds, software ones too),
        /// `cpu` (rayon), or `auto` (a hardware GPU when there is one and the
        /// case runs on it, else the CPU).
        #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
        backend: BackendChoice,
        /// No progress bar.
        #[arg(short, long)]
        quiet: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum BackendChoice {
    Auto,
    Cpu,
    Gpu,
}

/// Exit codes: 0 clean, 1 the case has errors, 2 usage or I/O error,
/// 3 the simulation blew up, 130 interrupted.
const EXIT_CASE: u8 = 1;
const EXIT_IO: u8 = 2;
const EXIT_BLOWUP: u8 = 3;
const EXIT_INTERRUPTED: u8 = 130;

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            // --help and --version are not errors.
            return if e.use_stderr() {
                ExitCode::from(EXIT_IO)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let color = match cli.color {
        Color::Always => true,
        Color::Never => false,
        Color::Auto => std::io::stderr().is_terminal(),
    };
    match cli.command {
        Command::Check {
            files,
            deny_warnings,
            quiet,
        } => check_files(&files, deny_warnings, quiet, color),
        Command::Compile { file, output } => compile(&file, output, color),
        Command::Run {
            file,
            out,
            threads,
            backend,
            quiet,
        } => run(&file, out, threads, backend, quiet, color),
    }
}

/// Read, check and compile a case; diagnostics go to stderr.
fn load(path: &Path, color: bool) -> Result<(chan::case::Case, chan::geometry::ParticleSet), u8> {
    let bytes = std::fs::read(path).map_err(|e| {
        eprintln!("error: cannot read {}: {e}", path.display());
        EXIT_IO
    })?;
    let (text, checked) = check::check_bytes(&bytes);
    let name = path.display().to_string();
    if !checked.diagnostics.is_empty() {
        eprint!(
            "{}",
            diagnostic::render(&checked.diagnostics, &name, &text, color)
        );
    }
    let Some(case) = checked.case else {
        return Err(EXIT_CASE);
    };
    match chan::geometry::build(&case) {
        Ok(set) => Ok((case, set)),
        Err(e) => {
            let d = diagnostic::Diagnostic::error(
                "chan::geometry",
                e.message.clone(),
                e.span.unwrap_or((0, 0)),
            )
            .label("cannot be built")
            .help(e.help.clone());
            eprint!("{}", diagnostic::render(&[d], &name, &text, color));
            Err(EXIT_CASE)
        }
    }
}

fn compile(path: &Path, output: Option<PathBuf>, color: bool) -> ExitCode {
    let (case, set) = match load(path, color) {
        Ok(x) => x,
        Err(code) => return ExitCode::from(code),
    };
    for n in &set.notes {
        eprintln!("note: {n}");
    }
    let out = output.unwrap_or_else(|| case.output.dir.join("particles.vtp"));
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        if let Err(e) = std::fs::create_dir_all(dir) {
            eprintln!("error: cannot create {}: {e}", dir.display());
            return ExitCode::from(EXIT_IO);
        }
    }
    let t = std::time::Instant::now();
    if let Err(e) = chan::vtk::write_particles(&out, &set) {
        eprintln!("error: {e}");
        return ExitCode::from(EXIT_IO);
    }
    print!("{}", set.summary());
    println!(
        "wrote {} ({:.2} s)",
        out.display(),
        t.elapsed().as_secs_f64()
    );
    ExitCode::SUCCESS
}

fn run(
    path: &Path,
    out: Option<PathBuf>,
    threads: usize,
    backend: BackendChoice,
    quiet: bool,
    color: bool,
) -> ExitCode {
    let (case, set) = match load(path, color) {
        Ok(x) => x,
        Err(code) => return ExitCode::from(code),
    };
    for n in &set.notes {
        eprintln!("note: {n}");
    }
    let out = out.unwrap_or_else(|| case.output.dir.clone());
    let _ = ctrlc::set_handler(|| {
        chan::run::INTERRUPTED.store(true, std::sync::atomic::Ordering::Relaxed)
    });
    let Some(sweep) = case.sweep.clone() else {
        return match run_one(&case, &set, &out, threads, backend, quiet) {
            Ok((r, summary)) => {
                print!("{summary}");
                exit_for(&r.outcome)
            }
            Err(code) => ExitCode::from(code),
        };
    };
    // A sweep: one run per value, each in its own directory, then the fit.
    let name = chan::sweep::param_name(sweep.param);
    let mut cases = Vec::new();
    for (k, &v) in sweep.values.iter().enumerate() {
        let mut pc = chan::sweep::apply(&case, sweep.param, v);
        pc.name = format!("{}_{name}{}", case.name, k + 1);
        match chan::geometry::build(&pc) {
            Ok(s) => cases.push((v, pc, s, out.join(format!("{name}_{}", k + 1)))),
            Err(e) => {
                eprintln!("error: sweep point {name} = {v:e}: {e} ({})", e.help);
                return ExitCode::from(EXIT_CASE);
            }
        }
    }
    // On the CPU the points run side by side, the cores shared out: one
    // point on fewer threads scales better than one on all of them. A GPU
    // takes them one at a time.
    let on_gpu = match backend {
        BackendChoice::Cpu => false,
        BackendChoice::Gpu => true,
        BackendChoice::Auto => chan::gpu::Gpu::hardware().is_ok(),
    };
    let cores = if threads > 0 {
        threads
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    };
    let jobs = if on_gpu {
        1
    } else {
        cores.min(cases.len()).max(1)
    };
    let per_job = if jobs > 1 {
        (cores / jobs).max(1)
    } else {
        threads
    };
    if jobs > 1 {
        eprintln!(
            "sweep of {name}: {} points, {jobs} at a time on {per_job} thread(s) each",
            cases.len()
        );
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Vec<std::sync::Mutex<Option<Result<chan::run::RunResult, u8>>>> =
        cases.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some((v, pc, pset, dir)) = cases.get(k) else {
                    break;
                };
                eprintln!("sweep point {}/{}: {name} = {v:e}", k + 1, cases.len());
                let r = run_one(pc, pset, dir, per_job, backend, quiet || jobs > 1).map(
                    |(r, summary)| {
                        print!("{summary}");
                        r
                    },
                );
                *results[k].lock().unwrap() = Some(r);
            });
        }
    });
    let mut points = Vec::new();
    for ((v, pc, pset, _), r) in cases.iter().zip(results) {
        let r = match r.into_inner().unwrap() {
            Some(Ok(r)) => r,
            Some(Err(code)) => return ExitCode::from(code),
            None => unreachable!("every point ran"),
        };
        if !matches!(
            r.outcome,
            chan::run::Outcome::EndTime | chan::run::Outcome::Steady { .. }
        ) {
            return exit_for(&r.outcome);
        }
        points.push(chan::sweep::point(*v, pc, &pset.domain, &r));
    }
    match chan::sweep::write_summary(&out, &case, sweep.param, &points) {
        Ok(Some(c)) => println!(
            "sweep of {name}: f = {c:.3}/Re; see {}",
            out.join("sweep.md").display()
        ),
        Ok(None) => println!("sweep of {name}: see {}", out.join("sweep.md").display()),
        Err(e) => {
            eprintln!(
                "error: cannot write the sweep summary in {}: {e}",
                out.display()
            );
            return ExitCode::from(EXIT_IO);
        }
    }
    ExitCode::SUCCESS
}

/// Run one case into `out`; returns its result and the comparisons to
/// print (one block, so parallel sweep points do not interleave).
fn run_one(
    case: &chan::case::Case,
    set: &chan::geometry::ParticleSet,
    out: &Path,
    threads: usize,
    choice: BackendChoice,
    quiet: bool,
) -> Result<(chan::run::RunResult, String), u8> {
    use std::fmt::Write as _;
    let params = chan::engine::Params::new(case);
    let mut backend = backend(choice, &params, set, threads)?;
    let c = set.counts();
    eprintln!(
        "{}: {} particles ({} fluid, {} wall) on {}",
        case.name,
        set.len(),
        c.fluid,
        c.wall,
        backend.describe()
    );
    eprintln!("{}", params.sound_reason);
    if params.shifting {
        eprintln!(
            "packing: transport-velocity shifting (p_b = {:.3e} Pa, no net shift through a cross section) and relaxation toward the summation density",
            params.background_pressure()
        );
    }
    let opts = chan::run::RunOptions {
        out: out.to_path_buf(),
        progress: !quiet && std::io::stderr().is_terminal(),
    };
    let result = chan::run::run(case, set, &params, backend.as_mut(), &opts).map_err(|e| {
        eprintln!("error: {e}");
        EXIT_IO
    })?;
    let report = chan::report::write_report(out, case, &result).map_err(|e| {
        eprintln!("error: cannot write the report in {}: {e}", out.display());
        EXIT_IO
    })?;
    let mut summary = String::new();
    for c in &report.comparisons {
        let _ = match (c.analytic, c.rel_error) {
            (Some(a), Some(e)) => writeln!(
                summary,
                "  {:<28} {:>12.5e} {} (analytic {:.5e}, {:+.2}%)",
                c.name,
                c.measured,
                c.unit,
                a,
                e * 100.0
            ),
            _ => writeln!(summary, "  {:<28} {:>12.5e} {}", c.name, c.measured, c.unit),
        };
    }
    if let (Some(e), Some(b)) = (result.exchange, result.mass_balance()) {
        let _ = writeln!(
            summary,
            "  buffers: {} created, {} entered the fluid, {} left it, {} removed; fluid {} → {}; balance {b} particles",
            e.created, e.entered, e.left, e.removed, result.fluid, result.fluid_final
        );
    }
    let _ = writeln!(
        summary,
        "{}: t = {:.4} s in {} steps, {:.1} s wall, {:.3e} particle-steps/s; results in {}",
        case.name,
        result.time,
        result.steps,
        result.wall_seconds,
        result.particle_steps_per_second(),
        out.display()
    );
    Ok((result, summary))
}

/// The backend asked for: `gpu` fails (exit 2) when no adapter can run the
/// case; `auto` says why it falls back to the CPU.
fn backend(
    choice: BackendChoice,
    params: &chan::engine::Params,
    set: &chan::geometry::ParticleSet,
    threads: usize,
) -> Result<Box<dyn chan::engine::Backend>, u8> {
    use chan::gpu::{engine::GpuBackend, Gpu};
    let state = || chan::engine::State::from_particles(set);
    let gpu = match choice {
        BackendChoice::Cpu => None,
        BackendChoice::Gpu => Some(Gpu::new()),
        BackendChoice::Auto => Some(Gpu::hardware()),
    };
    let fallback = match gpu {
        None => None,
        Some(device) => {
            match device
                .and_then(|g| GpuBackend::new(g, params.clone(), set.domain.clone(), state()))
            {
                Ok(b) => return Ok(Box::new(b)),
                Err(e) if matches!(choice, BackendChoice::Gpu) => {
                    eprintln!(
                        "error: --backend gpu: {e}; `--backend cpu` runs the case on the CPU"
                    );
                    return Err(EXIT_IO);
                }
                Err(chan::gpu::GpuError::NoAdapter(_)) => Some("no hardware GPU found".to_string()),
                Err(e) => Some(e.to_string()),
            }
        }
    };
    if let Some(e) = fallback {
        eprintln!("backend: {e}; running on the CPU");
    }
    Ok(Box::new(chan::engine::cpu::CpuBackend::new(
        params.clone(),
        set.domain.clone(),
        state(),
        threads,
    )))
}

fn exit_for(outcome: &chan::run::Outcome) -> ExitCode {
    match outcome {
        chan::run::Outcome::BlewUp { message, .. } => {
            eprintln!("error: {message}; the last good state is the last frame");
            ExitCode::from(EXIT_BLOWUP)
        }
        chan::run::Outcome::Interrupted => {
            eprintln!("interrupted: frames so far, the .pvd and the report are valid");
            ExitCode::from(EXIT_INTERRUPTED)
        }
        chan::run::Outcome::Steady { .. } => {
            println!("stopped: steady state");
            ExitCode::SUCCESS
        }
        chan::run::Outcome::EndTime => ExitCode::SUCCESS,
    }
}

fn check_files(files: &[PathBuf], deny_warnings: bool, quiet: bool, color: bool) -> ExitCode {
    let mut worst = 0u8;
    for path in files {
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("error: cannot read {}: {e}", path.display());
                worst = worst.max(EXIT_IO);
                continue;
            }
        };
        let (text, checked) = check::check_bytes(&bytes);
        let name = path.display().to_string();
        if !checked.diagnostics.is_empty() {
            eprint!(
                "{}",
                diagnostic::render(&checked.diagnostics, &name, &text, color)
            );
        }
        let errors = checked
            .diagnostics
            .iter()
            .filter(|d| d.severity == Severity::Error)
            .count();
        let warnings = checked.diagnostics.len() - errors;
        if errors > 0 || (deny_warnings && warnings > 0) {
            eprintln!("{name}: {errors} error(s), {warnings} warning(s)");
            worst = worst.max(EXIT_CASE);
        } else if let Some(case) = &checked.case {
            if !quiet {
                print!("{}", chan::summary::case_summary(case));
            }
            println!("{name}: ok ({warnings} warning(s))");
        }
    }
    ExitCode::from(worst)
}
