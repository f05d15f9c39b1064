//! `chan validate`: the paper's cases, run as a manifest lists them (an
//! example, the spacing to run it at, sweeps, convergence spacings, the
//! paper's own figures and the targets), then `docs/validation.md` and its
//! SVG figures written from the runs' reports.
//!
//! Each run goes to its own directory under the work directory; with
//! `reuse`, a run whose `report.json` describes the same case (name,
//! spacing, particle counts, body force, density diffusion, end time,
//! start: a warm start from another of its runs by that run's place under
//! the work directory, so the record's runs match under any `--work`) and
//! finished is read back instead of run again, so the document can be
//! rebuilt, or a few cases rerun, without rerunning all of them. What
//! the runs measured is also copied into the record under the docs
//! (`record`), which `reuse` falls back on, so that works on a fresh clone.
//!
//! A stopped validation continues with `resume`: the runs its work
//! directory finished are read back (never the record's, which would mix
//! an older run into a rebuild from scratch), the stopped ones resume from
//! their checkpoints and the rest run.
//!
//! A sweep whose points chain (`app::chain`, as `chan run` runs it) runs
//! from its first point not read back, each later point again too.
//!
//! The runs of every selected entry share one queue (`app::batch::pool`):
//! side by side on the cores, the longest first, a chain as one item.

pub mod doc;
pub mod figures;
pub mod manifest;
pub mod measure;
pub mod record;
pub mod starts;

use crate::app::batch::{self, Job, Where};
use crate::app::chain;
use crate::app::pipeline::{self, SweepPoint};
use crate::case::{Case, Initial, Sweep, SweepParam};
use crate::report::Report;
use manifest::{Entry, Manifest};
use std::path::{Path, PathBuf};

/// What to run and where to write.
pub struct Options {
    pub manifest: PathBuf,
    /// Run directories.
    pub work: PathBuf,
    /// Where `validation.md` and `validation/*.svg` go.
    pub docs: PathBuf,
    pub reuse: bool,
    /// Continue a stopped validation in `work`: read back what the work
    /// directory finished (never the record), resume the stopped runs from
    /// their checkpoints, run the rest.
    pub resume: bool,
    /// Run only these entries (by name); the others are read back when
    /// their reports are there. Empty: all.
    pub only: Vec<String>,
    pub threads: usize,
    pub backend: Where,
    pub quiet: bool,
}

/// One run of an entry: its case and, once run or read back, its report.
pub struct Run {
    pub job: Job,
    pub report: Option<Report>,
    /// Where the report and `flowrate.csv` were read: the work directory
    /// (`job.out`), or the run's place in the record.
    pub source: PathBuf,
}

/// The runs of one entry.
pub struct EntryRuns {
    pub entry: Entry,
    /// The example's path: the manifest's directory joined with its name.
    pub example_path: PathBuf,
    /// What was changed for the validation run (spacing, module length).
    pub changes: Vec<String>,
    /// The swept parameter and its runs (value, run); empty without a sweep.
    pub sweep: Option<SweepParam>,
    pub points: Vec<(f64, Run)>,
    /// Whether the sweep's points run one after another, each from the
    /// last frame of the one before (`app::chain`); their cases' `initial`
    /// says so from the second on.
    pub chained: bool,
    /// The entry's case at the validation spacing, when not a sweep.
    pub main: Option<Run>,
    /// (spacing, run) at the convergence spacings.
    pub convergence: Vec<(f64, Run)>,
    /// The case from the manifest's `other_start`.
    pub other_start: Option<Run>,
}

impl EntryRuns {
    /// The run the paper's baseline corresponds to: the case itself, or the
    /// sweep's first point.
    pub fn baseline(&self) -> Option<&Run> {
        self.main.as_ref().or(self.points.first().map(|p| &p.1))
    }
    pub fn runs(&self) -> impl Iterator<Item = &Run> {
        self.main
            .iter()
            .chain(self.points.iter().map(|p| &p.1))
            .chain(self.convergence.iter().map(|c| &c.1))
            .chain(self.other_start.iter())
    }
    fn runs_mut(&mut self) -> impl Iterator<Item = &mut Run> {
        self.main
            .iter_mut()
            .chain(self.points.iter_mut().map(|p| &mut p.1))
            .chain(self.convergence.iter_mut().map(|c| &mut c.1))
            .chain(self.other_start.iter_mut())
    }
}

/// Run (or read back) every entry, then write the document. Returns the
/// entries' runs and the document's path.
pub fn validate(opts: &Options) -> Result<(Vec<EntryRuns>, PathBuf), String> {
    let manifest = Manifest::load(&opts.manifest)?;
    for name in &opts.only {
        if !manifest.cases.iter().any(|e| &e.name == name) {
            let names: Vec<&str> = manifest.cases.iter().map(|e| e.name.as_str()).collect();
            return Err(format!(
                "--only {name}: no such entry in {}; the entries are {}",
                opts.manifest.display(),
                names.join(", ")
            ));
        }
    }
    let base = opts.manifest.parent().unwrap_or(Path::new("."));
    let record = record::dir(&opts.docs);
    let mut entries = Vec::new();
    for entry in &manifest.cases {
        entries.push(plan(entry, base, &opts.work)?);
    }
    // An interrupted or killed validation run continues.
    let checkpoints = batch::Checkpoints {
        resume: batch::Resume::IfFound,
        ..batch::Checkpoints::fresh()
    };
    // Every selected entry's runs go into one queue, so that the cores
    // stay busy across entries (a 1-thread run beside another scales better
    // than one run on both cores).
    let mut tasks = Vec::new();
    for (entry, e) in entries.iter_mut().enumerate() {
        let selected =
            e.entry.skip.is_none() && (opts.only.is_empty() || opts.only.contains(&e.entry.name));
        // Read back what matches; run the rest when the entry is selected.
        for run in e.runs_mut() {
            if selected && !opts.reuse && !opts.resume {
                continue;
            }
            // Continuing a validation: what it has not run yet runs, not
            // an older run's record.
            let kept =
                record::place(run, &opts.work, &record).filter(|_| !(selected && opts.resume));
            if let Some(r) = read_back(&run.job, &run.job.out, &opts.work) {
                run.report = Some(r);
            } else if let Some((r, dir)) =
                kept.and_then(|dir| read_back(&run.job, &dir, &opts.work).map(|r| (r, dir)))
            {
                run.report = Some(r);
                run.source = dir;
            }
        }
        if !selected {
            continue;
        }
        let name = e.entry.name.clone();
        // A chain runs from its first point not read back; from the one
        // before that too where that one's frames are not in the work
        // directory (read back from the record), as its start needs them.
        let chain_from = e.chained.then(|| {
            let mut k = e.points.iter().position(|p| p.1.report.is_none());
            while let Some(j) = k.filter(|&j| j > 0) {
                if crate::initial::last_frame(&e.points[j - 1].1.job.out).is_ok() {
                    break;
                }
                k = Some(j - 1);
            }
            k
        });
        let chain_from = chain_from.flatten();
        if let Some(k) = chain_from {
            // What they read back is of other starts: they run again.
            for (_, run) in &mut e.points[k..] {
                run.report = None;
                run.source = run.job.out.clone();
            }
        }
        let chained = e.chained;
        let chain_runs = chain_from.map_or(0, |k| e.points.len() - k);
        let todo: Vec<RunAt> = e
            .places()
            .into_iter()
            .filter(|&at| !(chained && matches!(at, RunAt::Point(_))))
            .filter(|&at| e.run_at(at).report.is_none())
            .collect();
        if todo.is_empty() && chain_runs == 0 {
            let kept = e.runs().filter(|r| r.source != r.job.out).count();
            let from = match kept {
                0 => opts.work.display().to_string(),
                n if n == e.runs().count() => format!("the record, {}", record.display()),
                n => format!("{} ({n} from the record)", opts.work.display()),
            };
            eprintln!("{name}: every run read back from {from}");
            continue;
        }
        eprintln!("{name}: {} run(s)", todo.len() + chain_runs);
        for at in todo {
            let r = e.run_at(at);
            let job = Job {
                case: r.job.case.clone(),
                set: r.job.set.clone(),
                out: r.job.out.clone(),
                input: None,
                checkpoints,
            };
            let job = Box::new(job);
            tasks.push((cost(r, &opts.work, &record), Task::Run { entry, at, job }));
        }
        if let (Some(from), Some(param)) = (chain_from, e.sweep) {
            let total = e.points[from..]
                .iter()
                .map(|p| cost(&p.1, &opts.work, &record))
                .sum();
            let chain = Task::Chain {
                entry,
                from,
                param,
                points: std::sync::Mutex::new(chain_points(e)),
                outs: e.points.iter().map(|p| p.1.job.out.clone()).collect(),
            };
            tasks.push((total, chain));
        }
    }
    execute(&mut entries, tasks, opts, checkpoints)?;
    for e in &entries {
        interrupted(e)?;
    }
    // Between two runs: none was stopped, some did not start.
    if crate::run::signals::stop_requested() {
        return Err(
            "stopped by a signal before every run had started; validation.md and the \
                    record are left as they were (the same command with `--resume` continues)"
                .into(),
        );
    }
    record::save(&entries, &opts.work, &record)?;
    let path = doc::write(&manifest, &entries, opts)?;
    Ok((entries, path))
}

/// A run a signal stopped is not a result: the page and the record keep
/// what they held, and the next `chan validate` resumes it from its
/// checkpoint.
fn interrupted(e: &EntryRuns) -> Result<(), String> {
    let stopped = e.runs().find(|r| {
        r.report
            .as_ref()
            .is_some_and(|r| r.outcome == crate::run::Outcome::Interrupted)
    });
    match stopped {
        Some(run) => Err(format!(
            "{} stopped by a signal at t = {} s; validation.md and the record are left as they \
             were (its checkpoint is in {}: the same command with `--resume` continues: it keeps \
             the runs that finished, resumes the stopped ones and runs the rest; `--reuse` would \
             also read back the record's runs for those not run yet, and without either every run \
             starts again)",
            run.job.case.name,
            crate::io::format::num(run.report.as_ref().map_or(0.0, |r| r.simulated_time)),
            run.job.out.display()
        )),
        None => Ok(()),
    }
}

/// Run the entry's chained sweep from point `from` on (`app::chain`, the
/// rule `chan run` follows); each point's run, as built from its start, and
/// its report replace the planned ones.
/// A chain's points as `app::chain` runs them.
fn chain_points(e: &EntryRuns) -> Vec<SweepPoint> {
    e.points
        .iter()
        .map(|(value, run)| SweepPoint {
            value: *value,
            case: run.job.case.clone(),
            dir: String::new(),
            note: None,
        })
        .collect()
}

/// `sweep_same_distance`: each force point's end time scaled by the first
/// force over its own, so that every point's fluid moves as far (Stokes
/// flow's velocities scale with the force) and their packings are as old
/// over the windows compared; the packing's own fluctuation goes with that
/// distance, not with the time (docs/physics.md, "Strain at steps").
fn same_distance(points: &mut [SweepPoint], sweep: &Sweep) -> Result<(), String> {
    let first = points.first().map(|p| p.value);
    if sweep.param != SweepParam::Force || first.is_none_or(|v| v == 0.0) {
        return Err(
            "`sweep_same_distance` scales a force sweep's end times by the first force \
                    over each one's: it needs a force sweep whose first force is not zero"
                .into(),
        );
    }
    let first = first.unwrap();
    for p in points {
        p.case.time.end *= first / p.value;
    }
    Ok(())
}

/// Where one of an entry's runs sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RunAt {
    Main,
    Point(usize),
    Convergence(usize),
    OtherStart,
}

impl EntryRuns {
    fn places(&self) -> Vec<RunAt> {
        let mut at = Vec::new();
        if self.main.is_some() {
            at.push(RunAt::Main);
        }
        at.extend((0..self.points.len()).map(RunAt::Point));
        at.extend((0..self.convergence.len()).map(RunAt::Convergence));
        if self.other_start.is_some() {
            at.push(RunAt::OtherStart);
        }
        at
    }
    fn run_at(&self, at: RunAt) -> &Run {
        match at {
            RunAt::Main => self.main.as_ref().expect("a main run"),
            RunAt::Point(k) => &self.points[k].1,
            RunAt::Convergence(k) => &self.convergence[k].1,
            RunAt::OtherStart => self.other_start.as_ref().expect("another start"),
        }
    }
    fn run_at_mut(&mut self, at: RunAt) -> &mut Run {
        match at {
            RunAt::Main => self.main.as_mut().expect("a main run"),
            RunAt::Point(k) => &mut self.points[k].1,
            RunAt::Convergence(k) => &mut self.convergence[k].1,
            RunAt::OtherStart => self.other_start.as_mut().expect("another start"),
        }
    }
}

/// One item of the queue: a run, or a chain's points from `from` on (one
/// after another, each from the one before).
enum Task {
    Run {
        entry: usize,
        at: RunAt,
        job: Box<Job>,
    },
    Chain {
        entry: usize,
        from: usize,
        param: SweepParam,
        points: std::sync::Mutex<Vec<SweepPoint>>,
        outs: Vec<PathBuf>,
    },
}

/// What a run costs, roughly: particles × steps × neighbours in the
/// kernel's support (a 3D pair loop is several times a 2D one's per
/// particle). The steps are those of this run's last report, in the work
/// directory or the record, where one of the same case and spacing is
/// there (most runs stop once steady, far before their end time); else
/// the steps to the end time at the acoustic or viscous limit. The queue
/// runs the longest first, so that no core waits alone at the end.
fn cost(run: &Run, work: &Path, record: &Path) -> f64 {
    let (case, set) = (&run.job.case, &run.job.set);
    let p = crate::engine::Params::new(case, &set.domain);
    let h = p.h();
    let visc = crate::physics::timestep::viscous_limit(h, p.nu, None);
    let dt = crate::physics::timestep::dt(p.cfl, h, p.eos.c0, visc, 0.0, 0.0);
    let last = [Some(run.job.out.clone()), record::place(run, work, record)]
        .into_iter()
        .flatten()
        .find_map(|dir| {
            let text = std::fs::read_to_string(dir.join("report.json")).ok()?;
            let r: Report = serde_json::from_str(&text).ok()?;
            let same = r.case.name == case.name && r.case.dp == case.particles.spacing;
            (same && r.outcome.finished()).then_some(r.steps as f64)
        });
    let steps = last.unwrap_or(case.time.end / dt);
    let neighbours = (p.kernel.support() / p.dp).powi(p.dim as i32);
    set.len() as f64 * steps * neighbours
}

enum Ran {
    Run(Box<Result<batch::Done, String>>),
    Chain(Result<Vec<chain::Ran>, chain::Unbuilt>),
    /// A stop signal came before its turn: it did not start (`--resume`
    /// runs it).
    NotStarted,
}

/// Runs the queue (with each task's cost) side by side, the longest first,
/// and puts the reports
/// into their entries.
fn execute(
    entries: &mut [EntryRuns],
    mut tasks: Vec<(f64, Task)>,
    opts: &Options,
    checkpoints: batch::Checkpoints,
) -> Result<(), String> {
    tasks.sort_by(|a, b| b.0.total_cmp(&a.0));
    let tasks: Vec<Task> = tasks.into_iter().map(|(_, t)| t).collect();
    let results = batch::pool(
        tasks.len(),
        opts.threads,
        opts.backend,
        |k, threads, alone| {
            let quiet = opts.quiet || !alone;
            if crate::run::signals::stop_requested() {
                return Ran::NotStarted;
            }
            match &tasks[k] {
                Task::Run { job, .. } => {
                    let r = batch::run_one(job, threads, opts.backend, quiet);
                    if let Ok(d) = &r {
                        print!("{}", d.summary);
                    }
                    Ran::Run(Box::new(r))
                }
                Task::Chain {
                    from,
                    param,
                    points,
                    outs,
                    ..
                } => {
                    let settings = chain::Settings {
                        threads,
                        choice: opts.backend,
                        quiet,
                        checkpoints,
                        input: None,
                    };
                    let mut points = points.lock().unwrap();
                    // Only a chained sweep is a chain task.
                    let sweep = Sweep {
                        param: *param,
                        values: points.iter().map(|p| p.value).collect(),
                        independent: false,
                    };
                    Ran::Chain(chain::run(&mut points, outs, *from, &sweep, &settings))
                }
            }
        },
    );
    for (task, result) in tasks.into_iter().zip(results) {
        match (task, result) {
            (Task::Run { entry, at, .. }, Ran::Run(r)) => {
                let run = entries[entry].run_at_mut(at);
                match *r {
                    Ok(d) => run.report = Some(d.report),
                    Err(e) => return Err(format!("{}: {e}", run.job.case.name)),
                }
            }
            (
                Task::Chain {
                    entry,
                    from,
                    points,
                    ..
                },
                Ran::Chain(r),
            ) => {
                let points = points.into_inner().unwrap();
                let ran = r.map_err(|u| {
                    format!(
                        "{}: cannot be run: {} ({})",
                        points[u.point].case.name, u.error, u.error.help
                    )
                })?;
                for (k, r) in (from..).zip(ran) {
                    let run = &mut entries[entry].points[k].1;
                    let d = r
                        .result
                        .map_err(|err| format!("{}: {err}", r.job.case.name))?;
                    run.job = r.job;
                    run.report = Some(d.report);
                }
            }
            (_, Ran::NotStarted) => {}
            _ => unreachable!("each task has its own kind of result"),
        }
    }
    Ok(())
}

/// The entry's runs: the example at the validation spacing, its sweep's
/// points (the example's own sweep, or the manifest's `sweep_force`), and
/// the convergence spacings.
pub fn plan(entry: &Entry, base: &Path, work: &Path) -> Result<EntryRuns, String> {
    let example_path = base.join(&entry.example);
    let example = load(&example_path)?;
    let mut changes = Vec::new();
    let mut case = match entry.spacing {
        Some(dp) => at_spacing(&example, dp, &mut changes),
        None => example.clone(),
    };
    if let Some(t) = entry.end_time {
        changes.push(format!(
            "end time {} s instead of the example's {} s",
            crate::io::format::figure(t),
            crate::io::format::figure(case.time.end)
        ));
        case.time.end = t;
    }
    let dir = work.join(&entry.name);
    let mut out = EntryRuns {
        entry: entry.clone(),
        example_path: example_path.clone(),
        changes,
        sweep: None,
        points: Vec::new(),
        chained: false,
        main: None,
        convergence: Vec::new(),
        other_start: None,
    };
    let sweep = match (&case.sweep, entry.sweep_force.is_empty()) {
        (Some(s), _) => Some(s.clone()),
        (None, false) => Some(Sweep {
            param: SweepParam::Force,
            values: entry.sweep_force.clone(),
            independent: entry.sweep_independent,
        }),
        (None, true) => None,
    };
    let mut single = case.clone();
    single.sweep = None;
    single.name = entry.name.clone();
    if let Some(sweep) = sweep {
        out.sweep = Some(sweep.param);
        let mut points = pipeline::sweep_points(&single, &entry.name, sweep.param, &sweep.values);
        if entry.sweep_same_distance {
            same_distance(&mut points, &sweep)?;
        }
        let outs: Vec<PathBuf> = points.iter().map(|p| dir.join(&p.dir)).collect();
        out.chained = chain::starts(&mut points, &outs, &sweep);
        for ((k, p), out_dir) in points.into_iter().enumerate().zip(outs) {
            let r = if out.chained && k > 0 {
                // Its start is a run not made yet: the planned particles
                // are the geometry's, which `app::chain` builds again from
                // that run's last frame when it runs.
                let mut geometry = p.case.clone();
                geometry.initial = Initial::Rest;
                let mut r = run(geometry, out_dir)?;
                r.job.case = p.case;
                r
            } else {
                run(p.case, out_dir)?
            };
            out.points.push((p.value, r));
        }
    } else {
        out.main = Some(run(single.clone(), dir.clone())?);
    }
    if let Some(o) = &entry.other_start {
        if out.sweep.is_some() {
            return Err(format!(
                "{}: `other_start` compares one run with another, and this entry is a sweep",
                entry.name
            ));
        }
        let mut c = single.clone();
        c.initial = o.initial.initial();
        if let Some(t) = o.end_time {
            c.time.end = t;
        }
        out.other_start = Some(run(c, dir.join(o.initial.dir()))?);
    }
    for (k, &dp) in entry.convergence.iter().enumerate() {
        let mut notes = Vec::new();
        let mut c = at_spacing(&single, dp, &mut notes);
        c.name = format!("{}_dp{}", entry.name, k + 1);
        out.convergence
            .push((dp, run(c, dir.join(format!("dp_{}", k + 1)))?));
    }
    Ok(out)
}

fn run(case: Case, out: PathBuf) -> Result<Run, String> {
    let set = crate::app::pipeline::build(&case, true)
        .map_err(|e| format!("{}: cannot be run: {e} ({})", case.name, e.help))?;
    Ok(Run {
        source: out.clone(),
        job: Job {
            case,
            set,
            out,
            input: None,
            checkpoints: crate::app::batch::Checkpoints::fresh(),
        },
        report: None,
    })
}

/// Read and check an example; its diagnostics are errors here.
pub fn load(path: &Path) -> Result<Case, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let (_, checked) = crate::lang::check::check_bytes(&bytes);
    checked.case.ok_or_else(|| {
        let msgs: Vec<String> = checked
            .diagnostics
            .iter()
            .map(|d| d.message.clone())
            .collect();
        format!(
            "{} has errors (`chan check {}` shows them): {}",
            path.display(),
            path.display(),
            msgs.join("; ")
        )
    })
}

/// The case at spacing `dp` ([`crate::geometry::at_spacing`], the rule
/// spacing sweeps follow too), with the changes from the example said in
/// `changes`.
fn at_spacing(case: &Case, dp: f64, changes: &mut Vec<String>) -> Case {
    changes.push(format!(
        "spacing {} m instead of the example's {} m",
        crate::io::format::figure(dp),
        crate::io::format::figure(case.particles.spacing)
    ));
    let (c, stretched) = crate::geometry::at_spacing(case, dp);
    changes.extend(stretched);
    c
}

/// The report in `dir` (the job's directory or its record), when it
/// describes the job's case, from the same start, and the run finished.
fn read_back(job: &Job, dir: &Path, work: &Path) -> Option<Report> {
    let text = std::fs::read_to_string(dir.join("report.json")).ok()?;
    let r: Report = serde_json::from_str(&text).ok()?;
    let same = r.case.name == job.case.name
        && r.case.dp == job.case.particles.spacing
        // The initial counts: with an inlet the total changes as it runs
        // (and a warm start's are its frame's).
        && (r.case.fluid == job.set.counts().fluid
            || matches!(job.case.initial, Initial::From { .. }))
        && same_start(&r.case.initial, &job.case.initial, work)
        && r.case.walls == job.set.counts().wall
        && r.case.body_force == job.case.body_force
        && r.case.diffusion == job.case.physics.diffusion
        && r.case.shifted() == job.case.relaxes_density()
        && r.case.viscous_term() == job.case.physics.viscosity.words()
        && r.case.pressure_term() == job.case.physics.pressure.words()
        && r.case.continuity_term() == job.case.physics.continuity.words()
        && r.simulated_time <= job.case.time.end + 2.0 * r.last_dt
        && r.outcome.finished();
    same.then_some(r)
}

/// Whether a report's start (`Initial::describe`'s words) is the job's. A
/// warm start from another run of this validation names that run's
/// directory, which lies under the work directory: the report's may lie
/// under another one (the record's runs went to `target/validation`), so
/// the path is compared from the work directory down, with the same scale.
fn same_start(reported: &str, start: &Initial, work: &Path) -> bool {
    let words = start.describe();
    if reported == words {
        return true;
    }
    let Initial::From { dir, scale } = start else {
        return false;
    };
    let Ok(rel) = dir.strip_prefix(work) else {
        return false;
    };
    // The words around the path, from `describe` itself with a marker for
    // the path.
    const MARK: &str = "\u{0}";
    let marked = Initial::From {
        dir: PathBuf::from(MARK),
        scale: *scale,
    }
    .describe();
    let Some((head, tail)) = marked.split_once(MARK) else {
        return false;
    };
    reported
        .strip_prefix(head)
        .and_then(|r| r.strip_suffix(tail))
        .is_some_and(|path| !rel.as_os_str().is_empty() && Path::new(path).ends_with(rel))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chained point read back from the record (run under
    /// `target/validation`) matches the same point run under another work
    /// directory; another point, scale or start does not.
    #[test]
    fn a_warm_start_matches_from_any_work_directory() {
        let work = Path::new("/tmp/other");
        let start = |dir: &str, scale: f64| Initial::From {
            dir: PathBuf::from(dir),
            scale,
        };
        let recorded = "from the last frame of target/validation/duct3d_fre/force_1, \
                        velocities and pressures × 2";
        assert!(same_start(
            recorded,
            &start("/tmp/other/duct3d_fre/force_1", 2.0),
            work
        ));
        assert!(!same_start(
            recorded,
            &start("/tmp/other/duct3d_fre/force_2", 2.0),
            work
        ));
        assert!(!same_start(
            recorded,
            &start("/tmp/other/duct3d_fre/force_1", 1.5),
            work
        ));
        assert!(!same_start(
            recorded,
            &start("/elsewhere/duct3d_fre/force_1", 2.0),
            work
        ));
        assert!(!same_start(recorded, &Initial::Developed, work));
        let unscaled = "from the last frame of target/validation/a/b";
        assert!(same_start(unscaled, &start("/tmp/other/a/b", 1.0), work));
        assert!(!same_start(unscaled, &start("/tmp/other/a/b", 2.0), work));
        assert!(same_start("rest", &Initial::Rest, work));
        assert!(!same_start("rest", &Initial::Developed, work));
    }
}
