//! `chan validate`: the paper's cases, run as a manifest lists them (an
//! example, the spacing to run it at, sweeps, convergence spacings, the
//! paper's own figures and the targets), then `docs/validation.md` and its
//! SVG figures written from the runs' reports.
//!
//! Each run goes to its own directory under the work directory; with
//! `reuse`, a run whose `report.json` describes the same case (name,
//! spacing, particle counts, body force, density diffusion, end time) and
//! finished is read back instead of run again, so the document can be
//! rebuilt, or a few cases rerun, without rerunning all of them. What
//! the runs measured is also copied into the record under the docs
//! (`record`), which `reuse` falls back on, so that works on a fresh clone.

pub mod doc;
pub mod figures;
pub mod manifest;
pub mod measure;
pub mod record;

use crate::app::batch::{self, Job, Where};
use crate::case::{Case, SweepParam};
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
    /// The entry's case at the validation spacing, when not a sweep.
    pub main: Option<Run>,
    /// (spacing, run) at the convergence spacings.
    pub convergence: Vec<(f64, Run)>,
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
    }
    fn runs_mut(&mut self) -> impl Iterator<Item = &mut Run> {
        self.main
            .iter_mut()
            .chain(self.points.iter_mut().map(|p| &mut p.1))
            .chain(self.convergence.iter_mut().map(|c| &mut c.1))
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
    for e in &mut entries {
        let selected =
            e.entry.skip.is_none() && (opts.only.is_empty() || opts.only.contains(&e.entry.name));
        // Read back what matches; run the rest when the entry is selected.
        for run in e.runs_mut() {
            if selected && !opts.reuse {
                continue;
            }
            let kept = record::place(run, &opts.work, &record);
            if let Some(r) = read_back(&run.job, &run.job.out) {
                run.report = Some(r);
            } else if let Some((r, dir)) =
                kept.and_then(|dir| read_back(&run.job, &dir).map(|r| (r, dir)))
            {
                run.report = Some(r);
                run.source = dir;
            }
        }
        if !selected {
            continue;
        }
        let name = e.entry.name.clone();
        let (todo, jobs): (Vec<&mut Run>, Vec<Job>) = e
            .runs_mut()
            .filter(|r| r.report.is_none())
            .map(|r| {
                let job = Job {
                    case: r.job.case.clone(),
                    set: r.job.set.clone(),
                    out: r.job.out.clone(),
                    input: None,
                    // An interrupted or killed validation run continues.
                    checkpoints: batch::Checkpoints {
                        resume: batch::Resume::IfFound,
                        ..batch::Checkpoints::fresh()
                    },
                };
                (r, job)
            })
            .unzip();
        if jobs.is_empty() {
            let kept = e.runs().filter(|r| r.source != r.job.out).count();
            let from = match kept {
                0 => opts.work.display().to_string(),
                n if n == e.runs().count() => format!("the record, {}", record.display()),
                n => format!("{} ({n} from the record)", opts.work.display()),
            };
            eprintln!("{name}: every run read back from {from}");
            continue;
        }
        eprintln!("{name}: {} run(s)", jobs.len());
        let results = batch::run_all(&jobs, opts.threads, opts.backend, opts.quiet);
        for (run, r) in todo.into_iter().zip(results) {
            match r {
                Ok(d) => run.report = Some(d.report),
                Err(e) => return Err(format!("{}: {e}", run.job.case.name)),
            }
        }
    }
    record::save(&entries, &opts.work, &record)?;
    let path = doc::write(&manifest, &entries, opts)?;
    Ok((entries, path))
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
        main: None,
        convergence: Vec::new(),
    };
    let sweep = match (&case.sweep, entry.sweep_force.is_empty()) {
        (Some(s), _) => Some((s.param, s.values.clone())),
        (None, false) => Some((SweepParam::Force, entry.sweep_force.clone())),
        (None, true) => None,
    };
    let mut single = case.clone();
    single.sweep = None;
    single.name = entry.name.clone();
    if let Some((param, values)) = sweep {
        out.sweep = Some(param);
        for p in crate::app::pipeline::sweep_points(&single, &entry.name, param, &values) {
            out.points.push((p.value, run(p.case, dir.join(&p.dir))?));
        }
    } else {
        out.main = Some(run(single.clone(), dir.clone())?);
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
/// describes the job's case and the run finished.
fn read_back(job: &Job, dir: &Path) -> Option<Report> {
    let text = std::fs::read_to_string(dir.join("report.json")).ok()?;
    let r: Report = serde_json::from_str(&text).ok()?;
    let same = r.case.name == job.case.name
        && r.case.dp == job.case.particles.spacing
        // The initial counts: with an inlet the total changes as it runs.
        && r.case.fluid == job.set.counts().fluid
        && r.case.walls == job.set.counts().wall
        && r.case.body_force == job.case.body_force
        && r.case.diffusion == job.case.physics.diffusion
        && r.simulated_time <= job.case.time.end + 2.0 * r.last_dt
        && r.outcome.finished();
    same.then_some(r)
}
