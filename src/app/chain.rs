//! Running a sweep's points: the one rule `chan run` and `chan validate`
//! share. A force or inflow sweep whose case does not start at rest (and
//! writes frames) runs its points one after another, each from the last
//! frame of the one before scaled by the ratio of their values (Stokes flow
//! is linear in its drive: `pipeline::sweep_chains`, `pipeline::chain`);
//! any other sweep builds every point, then runs them side by side
//! (`batch::run_all`), each from its own start, as it always has.

use super::batch::{self, Checkpoints, Done, Job, Where};
use super::pipeline::{self, BuildError, SweepPoint};
use crate::case::Sweep;
use std::path::PathBuf;

/// How the points' runs are made and run.
#[derive(Debug, Clone)]
pub struct Settings {
    /// CPU threads (0: every core).
    pub threads: usize,
    pub choice: Where,
    pub quiet: bool,
    pub checkpoints: Checkpoints,
    /// The `.chan` file the sweep was read from (see [`Job::input`]).
    pub input: Option<PathBuf>,
}

/// A point whose run could not be built: its index and why.
#[derive(Debug, Clone)]
pub struct Unbuilt {
    pub point: usize,
    pub error: BuildError,
}

/// A point's job, as it ran, and its result.
pub struct Ran {
    pub job: Job,
    pub result: Result<Done, String>,
}

/// Whether `sweep` chains its `points` (the rule of
/// `pipeline::sweep_chains`, on the sweep's first point: every point has
/// the case's start and output, only its value differs).
pub fn chains(points: &[SweepPoint], sweep: &Sweep) -> bool {
    points
        .first()
        .is_some_and(|p| pipeline::sweep_chains(&p.case, sweep))
}

/// Whether the sweep chains; when it does, every point after the first is
/// given its start: the last frame of the point before (whose run goes to
/// `outs[k - 1]`), scaled by the ratio of their values (`pipeline::chain`).
/// The run before need not have run yet: the start is built when its point
/// runs.
pub fn starts(points: &mut [SweepPoint], outs: &[PathBuf], sweep: &Sweep) -> bool {
    assert_eq!(points.len(), outs.len(), "one directory per point");
    if !chains(points, sweep) {
        return false;
    }
    for k in 1..points.len() {
        let (before, rest) = points.split_at_mut(k);
        pipeline::chain(&mut rest[0], &before[k - 1], &outs[k - 1]);
    }
    true
}

/// Run `points[from..]`, point k into `outs[k]`; the points before `from`
/// ran before, their outputs in their directories. Chained ([`starts`]):
/// one after another, each point after the first started from the previous
/// point's last frame scaled by the ratio of their values (its case's
/// `initial` set so, which a checkpoint of it keeps, so that a resumed
/// point has the same start), stopping after the first that does not
/// finish; each summary is printed as its run ends. Otherwise every point
/// is built first, then they run side by side. The result is in the
/// points' order, from `from`; a chain that stopped early has fewer.
pub fn run(
    points: &mut [SweepPoint],
    outs: &[PathBuf],
    from: usize,
    sweep: &Sweep,
    s: &Settings,
) -> Result<Vec<Ran>, Unbuilt> {
    let param = sweep.param;
    let chained = starts(points, outs, sweep);
    let job = |k: usize, point: &SweepPoint| -> Result<Job, Unbuilt> {
        let set =
            pipeline::build(&point.case, true).map_err(|error| Unbuilt { point: k, error })?;
        Ok(Job {
            case: point.case.clone(),
            set,
            out: outs[k].clone(),
            input: s.input.clone(),
            checkpoints: s.checkpoints,
        })
    };
    if !chained {
        eprintln!("sweep of {}: {} points", param.name(), points.len() - from);
        let jobs = (from..points.len())
            .map(|k| job(k, &points[k]))
            .collect::<Result<Vec<_>, _>>()?;
        let results = batch::run_all(&jobs, s.threads, s.choice, s.quiet);
        return Ok(jobs
            .into_iter()
            .zip(results)
            .map(|(job, result)| Ran { job, result })
            .collect());
    }
    eprintln!(
        "sweep of {}: {} points, one after another, each from the last state of the one before",
        param.name(),
        points.len() - from
    );
    let mut ran = Vec::new();
    for k in from..points.len() {
        let job = job(k, &points[k])?;
        let result = batch::run_one(&job, s.threads, s.choice, s.quiet);
        let stop = match &result {
            Ok(d) => {
                print!("{}", d.summary);
                !d.result.outcome.finished()
            }
            Err(_) => true,
        };
        ran.push(Ran { job, result });
        if stop {
            break;
        }
    }
    Ok(ran)
}
