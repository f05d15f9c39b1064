//! The `chan` command line.

use chan::app::batch::Job;
use chan::lang::diagnostic::{self, Severity};
use clap::{Parser, Subcommand, ValueEnum};
use std::io::{IsTerminal, Write as _};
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
        /// Override an item of the case, as for `run` (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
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
        /// The case (not with --resume, which reads it from the checkpoint).
        #[arg(required_unless_present = "resume")]
        file: Option<PathBuf>,
        /// Output directory (default: the case's `output` directory).
        #[arg(long, conflicts_with = "resume")]
        out: Option<PathBuf>,
        /// Continue the interrupted, killed or timed-out run in DIR from its
        /// checkpoint (DIR/checkpoint.bin holds the case as it was run),
        /// as if it had not stopped.
        #[arg(long, value_name = "DIR", conflicts_with_all = ["file", "set"])]
        resume: Option<PathBuf>,
        /// Wall time between checkpoints (30s, 10min, 1h; 0 or off: none,
        /// but a stop signal still writes one).
        #[arg(long, value_name = "DURATION", default_value = "10min")]
        checkpoint_every: String,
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
        /// Override an item of the case for this run, checked like the
        /// file (repeatable): end, cfl, steady, spacing, smoothing, force,
        /// initial, density, viscosity, sound, diffusion, walls, start,
        /// velocity, pressure, vtk. E.g. `--set end=0.2s --set spacing=4e-5m`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Start from the last frame of the run in DIR (its output
        /// directory), instead of the file's `initial` item: the same
        /// geometry and spacing, refused otherwise.
        #[arg(long, value_name = "DIR", conflicts_with = "resume")]
        from: Option<PathBuf>,
        /// With --from: velocities and pressures times K (the ratio of
        /// forces or inflows).
        #[arg(
            long,
            value_name = "K",
            requires = "from",
            default_value_t = 1.0,
            allow_negative_numbers = true
        )]
        scale: f64,
    },
    /// The continuum reference of a 2D case: its steady Stokes flow as
    /// built, by finite elements on three meshes, with their convergence.
    Reference {
        file: PathBuf,
        /// Override an item of the case, as for `run` (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Reproduce the paper: run the cases a manifest lists and write
    /// validation.md with its figures from their reports.
    Validate {
        /// The manifest (examples/paper.toml).
        manifest: PathBuf,
        /// Where the runs go, one directory per case.
        #[arg(long, default_value = "target/validation")]
        work: PathBuf,
        /// Where validation.md and validation/*.svg go.
        #[arg(long, default_value = "docs")]
        docs: PathBuf,
        /// Read back runs that finished instead of running them again.
        #[arg(long)]
        reuse: bool,
        /// Continue a stopped `chan validate` in the same work directory:
        /// keep the runs it finished, resume the stopped ones from their
        /// checkpoints, run the rest (never the record's).
        #[arg(long, conflicts_with = "reuse")]
        resume: bool,
        /// Run only these cases (comma-separated names); the others are
        /// read back where their runs are there.
        #[arg(long, value_delimiter = ',')]
        only: Vec<String>,
        /// CPU threads (default: every core).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
        backend: BackendChoice,
        /// No progress bars.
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
/// 3 the simulation blew up, 128 + the signal's number when stopped by one
/// (130 SIGINT/Ctrl-C, 143 SIGTERM, 129 SIGHUP).
const EXIT_CASE: u8 = 1;
const EXIT_IO: u8 = 2;
const EXIT_BLOWUP: u8 = 3;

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
            set,
        } => match overrides(&set) {
            Ok(sets) => check_files(&files, deny_warnings, quiet, color, &sets),
            Err(code) => ExitCode::from(code),
        },
        Command::Compile { file, output } => compile(&file, output, color),
        Command::Reference { file, set } => match overrides(&set) {
            Ok(sets) => reference(&file, color, &sets),
            Err(code) => ExitCode::from(code),
        },
        Command::Run {
            file,
            out,
            resume,
            checkpoint_every,
            threads,
            backend,
            quiet,
            set,
            from,
            scale,
        } => {
            let every = match chan::run::checkpoint::parse_every(&checkpoint_every) {
                Ok(e) => e,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(EXIT_IO);
                }
            };
            let opts = RunArgs {
                threads: capped(threads),
                backend,
                quiet,
                color,
                every,
            };
            let start = from.map(|dir| chan::case::Initial::From { dir, scale });
            match (resume, file) {
                (Some(dir), _) => resume_run(&dir, &opts),
                (None, Some(file)) => match overrides(&set) {
                    Ok(sets) => run(&file, out, &opts, &sets, start),
                    Err(code) => ExitCode::from(code),
                },
                (None, None) => unreachable!("clap requires a file without --resume"),
            }
        }
        Command::Validate {
            manifest,
            work,
            docs,
            reuse,
            resume,
            only,
            threads,
            backend,
            quiet,
        } => validate(chan::validate::Options {
            manifest,
            work,
            docs,
            reuse,
            resume,
            only,
            threads: capped(threads),
            backend: backend.into(),
            quiet,
        }),
    }
}

/// `--threads` above the core count is capped (with a note): more threads
/// than cores only slow a run, and the OS may refuse them.
fn capped(threads: usize) -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if threads > cores {
        eprintln!("note: --threads {threads} is more than the {cores} cores here; using {cores}");
        cores
    } else {
        threads
    }
}

/// The `--set` arguments, parsed; each key at most once.
fn overrides(args: &[String]) -> Result<Vec<chan::lang::overrides::Override>, u8> {
    let mut sets: Vec<chan::lang::overrides::Override> = Vec::new();
    for a in args {
        let o = chan::lang::overrides::parse(a).map_err(|e| {
            eprintln!("error: {e}");
            EXIT_IO
        })?;
        if let Some(prev) = sets.iter().find(|p| p.key == o.key) {
            eprintln!(
                "error: --set {} and --set {} set `{}` twice; keep one",
                prev.text(),
                o.text(),
                o.key
            );
            return Err(EXIT_IO);
        }
        sets.push(o);
    }
    Ok(sets)
}

/// Read, check and compile a case (and, `for_run`, check that the engine
/// can run it); diagnostics go to stderr.
fn load(
    path: &Path,
    color: bool,
    for_run: bool,
    sets: &[chan::lang::overrides::Override],
    start: Option<chan::case::Initial>,
) -> Result<(chan::case::Case, chan::geometry::ParticleSet), u8> {
    let bytes = std::fs::read(path).map_err(|e| {
        eprintln!("error: cannot read {}: {e}", path.display());
        EXIT_IO
    })?;
    load_bytes(path, &bytes, color, for_run, sets, start)
}

/// [`load`] of a case's bytes (read from `path`, or kept by a checkpoint).
fn load_bytes(
    path: &Path,
    bytes: &[u8],
    color: bool,
    for_run: bool,
    sets: &[chan::lang::overrides::Override],
    start: Option<chan::case::Initial>,
) -> Result<(chan::case::Case, chan::geometry::ParticleSet), u8> {
    let chan::app::pipeline::Source {
        name,
        text,
        checked,
    } = chan::app::pipeline::check_source(path, bytes, sets);
    if !checked.diagnostics.is_empty() {
        eprint!(
            "{}",
            diagnostic::render(&checked.diagnostics, &name, &text, color)
        );
    }
    let Some(mut case) = checked.case else {
        return Err(EXIT_CASE);
    };
    if let Some(start) = start {
        case.initial = start;
    }
    match chan::app::pipeline::build(&case, for_run) {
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
    let (case, set) = match load(path, color, false, &[], None) {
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
    if let Err(e) = chan::io::vtk::write_particles(&out, &set) {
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

/// `chan reference`: the case's steady Stokes flow on three meshes, each
/// figure with its mesh convergence, beside the lubrication estimate.
fn reference(path: &Path, color: bool, sets: &[chan::lang::overrides::Override]) -> ExitCode {
    let (case, _) = match load(path, color, false, sets, None) {
        Ok(x) => x,
        Err(code) => return ExitCode::from(code),
    };
    let as_built = match chan::geometry::as_built(&case) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_CASE);
        }
    };
    let t = std::time::Instant::now();
    let r = match chan::reference::compute(&case) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_CASE);
        }
    };
    print!(
        "{}",
        chan::reference::summary(&case, &r, chan::analytic::lubrication(&as_built).0)
    );
    println!("({:.1} s)", t.elapsed().as_secs_f64());
    ExitCode::SUCCESS
}

/// What `chan run` and `chan run --resume` share.
struct RunArgs {
    threads: usize,
    backend: BackendChoice,
    quiet: bool,
    color: bool,
    every: Option<std::time::Duration>,
}

impl RunArgs {
    fn checkpoints(&self, resume: chan::app::batch::Resume) -> chan::app::batch::Checkpoints {
        chan::app::batch::Checkpoints {
            every: self.every,
            resume,
        }
    }
}

/// One run (a single case or one sweep point) and its exit code.
fn run_job(job: &Job, a: &RunArgs) -> ExitCode {
    match chan::app::batch::run_one(job, a.threads, a.backend.into(), a.quiet) {
        Ok(d) => {
            // After a SIGHUP the terminal may be gone: a failed write
            // must not turn the exit code into a panic's.
            let _ = write!(std::io::stdout(), "{}", d.summary);
            exit_for(&d.result.outcome)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_IO)
        }
    }
}

/// `chan run --resume DIR`: the case rebuilt from what the checkpoint kept
/// (the input's bytes and overrides; a sweep's point found by the case's
/// hash), then continued.
fn resume_run(dir: &Path, a: &RunArgs) -> ExitCode {
    use chan::run::checkpoint;
    let ck = match checkpoint::Checkpoint::read(dir) {
        Ok(Some(c)) => c,
        Ok(None) => {
            eprintln!("error: {}", chan::app::batch::no_checkpoint(dir));
            return ExitCode::from(EXIT_IO);
        }
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_IO);
        }
    };
    let (Some(input), Some(source)) = (&ck.origin.input, &ck.origin.source) else {
        eprintln!(
            "error: the checkpoint in {} is of a run `chan validate` planned (`{}`): run the same `chan validate` again, it resumes it",
            dir.display(),
            ck.case_name
        );
        return ExitCode::from(EXIT_IO);
    };
    let sets = match overrides(&ck.origin.overrides) {
        Ok(s) => s,
        Err(code) => return ExitCode::from(code),
    };
    let input = PathBuf::from(input);
    let (case, set) = match load_bytes(
        &input,
        source,
        a.color,
        true,
        &sets,
        Some(ck.origin.start.clone()),
    ) {
        Ok(x) => x,
        Err(code) => return ExitCode::from(code),
    };
    let want = ck.case_hash;
    drop(ck);
    let job = |case, set| Job {
        case,
        set,
        out: dir.to_path_buf(),
        input: Some(input.clone()),
        checkpoints: a.checkpoints(chan::app::batch::Resume::Required),
    };
    chan::run::signals::install();
    if checkpoint::case_hash(&case) == want {
        return run_job(&job(case, set), a);
    }
    // A sweep's point: the one whose case the checkpoint is of.
    if let Some(sweep) = &case.sweep {
        for p in chan::app::pipeline::sweep_points(&case, &case.name, sweep.param, &sweep.values) {
            if checkpoint::case_hash(&p.case) != want {
                continue;
            }
            return match chan::app::pipeline::build(&p.case, true) {
                Ok(s) => run_job(&job(p.case, s), a),
                Err(e) => {
                    eprintln!("error: {e} ({})", e.help);
                    ExitCode::from(EXIT_CASE)
                }
            };
        }
    }
    eprintln!(
        "error: the checkpoint in {} is of none of the cases its input {} gives now (another build of chan reads it otherwise): run the case from the start",
        dir.display(),
        input.display()
    );
    ExitCode::from(EXIT_IO)
}

fn run(
    path: &Path,
    out: Option<PathBuf>,
    a: &RunArgs,
    sets: &[chan::lang::overrides::Override],
    start: Option<chan::case::Initial>,
) -> ExitCode {
    let (threads, backend, quiet, color) = (a.threads, a.backend, a.quiet, a.color);
    let (case, set) = match load(path, color, true, sets, start) {
        Ok(x) => x,
        Err(code) => return ExitCode::from(code),
    };
    for n in &set.notes {
        eprintln!("note: {n}");
    }
    let out = out.unwrap_or_else(|| case.output.dir.clone());
    chan::run::signals::install();
    let Some(sweep) = case.sweep.clone() else {
        let job = Job {
            case,
            set,
            out,
            input: Some(path.to_path_buf()),
            checkpoints: a.checkpoints(chan::app::batch::Resume::Never),
        };
        return run_job(&job, a);
    };
    // A sweep: one run per value, each in its own directory, then the fit.
    let name = sweep.param.name();
    let mut sweep_points =
        chan::app::pipeline::sweep_points(&case, &case.name, sweep.param, &sweep.values);
    for point in &sweep_points {
        if let Some(note) = &point.note {
            eprintln!(
                "note: sweep point {name} = {}: {note}",
                chan::io::format::num(point.value)
            );
        }
    }
    // The sweep's own directory (sweep.md and the points' directories) is
    // held for the whole sweep; each point's run locks its own.
    let _lock = match chan::io::outdir::lock(&out) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(EXIT_IO);
        }
    };
    let outs: Vec<PathBuf> = sweep_points.iter().map(|p| out.join(&p.dir)).collect();
    let settings = chan::app::chain::Settings {
        threads,
        choice: backend.into(),
        quiet,
        checkpoints: a.checkpoints(chan::app::batch::Resume::Never),
        input: Some(path.to_path_buf()),
    };
    let runs = match chan::app::chain::run(&mut sweep_points, &outs, 0, &sweep, &settings) {
        Ok(r) => r,
        Err(u) => {
            let e = &u.error;
            eprintln!(
                "error: sweep point {name} = {}: {e} ({})",
                chan::io::format::num(sweep_points[u.point].value),
                e.help
            );
            return ExitCode::from(EXIT_CASE);
        }
    };
    let mut points = Vec::new();
    for (chan::app::chain::Ran { job, result }, &v) in runs.iter().zip(&sweep.values) {
        let d = match result {
            Ok(d) => d,
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(EXIT_IO);
            }
        };
        if !d.result.outcome.finished() {
            return exit_for(&d.result.outcome);
        }
        points.push(chan::app::sweep::point(
            v,
            &job.case,
            &job.set.domain,
            &d.report,
        ));
    }
    match chan::app::sweep::write_summary(&out, &case, sweep.param, &points) {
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

impl From<BackendChoice> for chan::app::batch::Where {
    fn from(c: BackendChoice) -> Self {
        match c {
            BackendChoice::Auto => chan::app::batch::Where::Auto,
            BackendChoice::Cpu => chan::app::batch::Where::Cpu,
            BackendChoice::Gpu => chan::app::batch::Where::Gpu,
        }
    }
}

fn validate(opts: chan::validate::Options) -> ExitCode {
    chan::run::signals::install();
    match chan::validate::validate(&opts) {
        Ok((_, path)) => {
            println!("wrote {}", path.display());
            ExitCode::SUCCESS
        }
        // A signal stopped a run: the shell's code for it (130 for SIGINT).
        Err(e) if chan::run::signals::received().is_some() => {
            eprintln!("error: {e}");
            ExitCode::from(chan::run::signals::exit_code())
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(EXIT_IO)
        }
    }
}

fn exit_for(outcome: &chan::run::Outcome) -> ExitCode {
    match outcome {
        chan::run::Outcome::BlewUp { message, .. } => {
            let _ = writeln!(
                std::io::stderr(),
                "error: {message}; the last good state is the last frame"
            );
            ExitCode::from(EXIT_BLOWUP)
        }
        chan::run::Outcome::DeviceFailed { message, .. } => {
            let _ = writeln!(
                std::io::stderr(),
                "error: {message}; the last good state is the last frame"
            );
            ExitCode::from(EXIT_IO)
        }
        chan::run::Outcome::Interrupted => {
            let by = chan::run::signals::received().map_or("a signal", |(_, name)| name);
            let _ = writeln!(
                std::io::stderr(),
                "interrupted by {by}: frames so far, the .pvd and the report are valid"
            );
            ExitCode::from(chan::run::signals::exit_code())
        }
        chan::run::Outcome::Steady { .. } => {
            let _ = writeln!(std::io::stdout(), "stopped: steady state");
            ExitCode::SUCCESS
        }
        chan::run::Outcome::EndTime => ExitCode::SUCCESS,
    }
}

fn check_files(
    files: &[PathBuf],
    deny_warnings: bool,
    quiet: bool,
    color: bool,
    sets: &[chan::lang::overrides::Override],
) -> ExitCode {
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
        let chan::app::pipeline::Source {
            name,
            text,
            checked,
        } = chan::app::pipeline::check_source(path, &bytes, sets);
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
                print!("{}", chan::app::summary::case_summary(case));
            }
            println!("{name}: ok ({warnings} warning(s))");
        }
    }
    ExitCode::from(worst)
}
