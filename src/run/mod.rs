//! The time loop: advances a backend to the end time (or to steady state),
//! samples the probes, writes VTK frames, CSV series and the report, and
//! stops cleanly on a blow-up or an interrupt.
//!
//! Its stages, one module each: `setup` (schedule, stations, probe lines,
//! steady monitor), `sampling` (probes, flow rates, steady test), `frames`
//! (VTK) and `series` (CSV) at each output, `progress` (the bar),
//! `signals` (what stops a run), `checkpoint` (the state to resume from);
//! [`run`] is the loop that drives them, `result` what it measured.

pub mod checkpoint;
mod frames;
pub mod packing;
pub mod probes;
mod progress;
mod result;
mod sampling;
mod series;
mod setup;
pub mod signals;

pub use checkpoint::{Checkpoint, Checkpointing, Origin};
pub use packing::Packing;
pub use result::{FlowRates, Outcome, ProfileSeries, RunResult, SeriesProfile, ShearResult};
pub use series::{profile_csv_name, SHEAR_CSV};
pub use setup::scheduled;

use crate::case::Case;
use crate::engine::{Backend, Failure, Params, StepError};
use crate::geometry::{Domain, Kind, ParticleSet};
use crate::io::vtk;
use frames::Frames;
use progress::Progress;
use sampling::Sampler;
use series::write_series;
use setup::{clean, Schedule};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub out: PathBuf,
    /// Show a progress bar on stderr.
    pub progress: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("cannot write {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Vtk(#[from] vtk::VtkError),
    #[error("{0}")]
    Checkpoint(String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Run a case on a backend to the end; outputs go to `opts.out`. No
/// checkpoints.
pub fn run(
    case: &Case,
    set: &ParticleSet,
    params: &Params,
    backend: &mut dyn Backend,
    opts: &RunOptions,
) -> Result<RunResult, RunError> {
    run_with(case, set, params, backend, opts, None)
}

/// [`run`], writing checkpoints into `opts.out` as `ck` says (periodically,
/// and when a stop signal ends the run; removed when the run finishes) and
/// continuing from its checkpoint, if any (refused when it is of another
/// case).
pub fn run_with(
    case: &Case,
    set: &ParticleSet,
    params: &Params,
    backend: &mut dyn Backend,
    opts: &RunOptions,
    mut ck: Option<&mut Checkpointing>,
) -> Result<RunResult, RunError> {
    let out = &opts.out;
    let resume = ck.as_mut().and_then(|c| c.resume.take());
    if let Some(r) = &resume {
        r.check(case, set).map_err(RunError::Checkpoint)?;
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let mut run = Loop::set_up(case, set, params, backend, opts, resume.is_none())?;
    let mut last_dt = 0.0;
    if let Some(r) = resume {
        last_dt = run.restore(backend, r)?;
    }
    let (outcome, last_dt) = run.advance(backend, &mut ck, last_dt)?;
    if let Some(c) = ck.as_deref() {
        // Neither failure costs the run its report.
        match outcome {
            // The state to continue from: before `finish` closes the
            // probes' partial intervals.
            Outcome::Interrupted => {
                if let Err(e) = run.save(backend, c, last_dt) {
                    eprintln!("warning: {e}; this run cannot be resumed");
                }
            }
            // A device error is no state to continue from; a finished or
            // blown-up run has nothing left to resume.
            Outcome::DeviceFailed { .. } => {}
            _ => {
                if let Err(e) = checkpoint::remove(out) {
                    eprintln!("warning: {e}");
                }
            }
        }
    }
    run.finish(backend, &outcome)?;
    let Loop {
        sampler,
        frames,
        packing,
        started,
        started_utc,
        resumed_utc,
        wall_before,
        ..
    } = run;
    let shear = sampler.shear();
    let profiles = sampler.profiles().cloned().collect();
    let described = backend.describe();
    let exchange = backend.exchange();
    let s = backend.state();
    let counts = set.counts();
    Ok(RunResult {
        case: case.name.clone(),
        backend: described,
        sound_speed: params.eos.c0,
        sound_reason: params.sound_reason.clone(),
        particles: set.len(),
        fluid: counts.fluid,
        walls: counts.wall,
        buffer: counts.inlet_buffer + counts.outlet_buffer,
        particles_final: s.len(),
        steps: s.step,
        time: s.time,
        last_dt,
        wall_seconds: wall_before + started.elapsed().as_secs_f64(),
        signal: match outcome {
            Outcome::Interrupted => crate::run::signals::received().map(|(_, n)| n.to_string()),
            _ => None,
        },
        outcome,
        started_utc,
        finished_utc: crate::io::provenance::now_utc(),
        resumed_utc,
        flow_rates: sampler.flow,
        profiles,
        shear,
        frames: frames.written,
        packing,
        exchange,
        fluid_final: s.kind.iter().filter(|&&k| k == Kind::Fluid).count(),
        inflow: params
            .inflow
            .map(|v| v * inlet_section(case.dim, &set.domain)),
    })
}

/// The time loop and what it writes to.
struct Loop<'a> {
    case: &'a Case,
    set: &'a ParticleSet,
    domain: &'a Domain,
    out: &'a Path,
    name: &'a str,
    schedule: Schedule,
    sampler: Sampler<'a>,
    frames: Frames,
    /// The packing at the start and at every output (`packing.csv`).
    packing: Vec<Packing>,
    progress: Progress,
    started: Instant,
    started_utc: String,
    /// When it resumed from a checkpoint, if it did.
    resumed_utc: Option<String>,
    /// Wall time of the run before it was resumed, s.
    wall_before: f64,
    last_checkpoint: Instant,
}

impl<'a> Loop<'a> {
    /// Set-up: the schedule, the probes (their rows from the initial
    /// state), the steady monitor, and the first frame (`first_frame`).
    fn set_up(
        case: &'a Case,
        set: &'a ParticleSet,
        params: &Params,
        backend: &mut dyn Backend,
        opts: &'a RunOptions,
        first_frame: bool,
    ) -> Result<Self, RunError> {
        let domain = &set.domain;
        let schedule = Schedule::new(case);
        // The flow-rate stations the loop monitors (the steady stop, the CSV).
        let stations = case.flow_rate_stations();
        let lines = setup::probe_lines(case, domain, backend.state());
        let steady = setup::steady_monitor(case, params, domain, stations.len().max(1));
        let sampler = Sampler::new(domain, stations, lines, steady, schedule.interval);
        let mut frames = Frames::new(&opts.out, &case.name);
        if schedule.want_vtk && first_frame {
            frames.emit(backend.state(), 0.0, domain)?;
        }
        // A resumed run takes its series from the checkpoint.
        let packing = if first_frame {
            packing::measure(backend.state(), domain)
                .into_iter()
                .collect()
        } else {
            Vec::new()
        };
        Ok(Loop {
            case,
            set,
            domain,
            out: &opts.out,
            name: &case.name,
            schedule,
            sampler,
            frames,
            packing,
            progress: Progress::new(opts.progress),
            started: Instant::now(),
            started_utc: crate::io::provenance::now_utc(),
            resumed_utc: None,
            wall_before: 0.0,
            last_checkpoint: Instant::now(),
        })
    }

    /// Continue from checkpoint `c` (of this case: checked): the backend's
    /// state and the loop's. Returns the last step's dt.
    fn restore(&mut self, backend: &mut dyn Backend, c: Checkpoint) -> Result<f64, RunError> {
        let Checkpoint { engine, run, .. } = c;
        backend.restore(engine).map_err(RunError::Checkpoint)?;
        self.sampler
            .restore(run.sampler)
            .map_err(RunError::Checkpoint)?;
        self.schedule = run.schedule;
        self.frames.restore(run.frames, run.last_frame_step);
        self.packing = run.packing;
        self.started_utc = run.started_utc;
        self.resumed_utc = Some(crate::io::provenance::now_utc());
        self.wall_before = run.wall_seconds;
        Ok(run.last_dt)
    }

    /// Write the checkpoint of the run as it stands (between two steps).
    fn save(
        &mut self,
        backend: &mut dyn Backend,
        ck: &Checkpointing,
        last_dt: f64,
    ) -> Result<(), RunError> {
        let engine = backend.checkpoint().map_err(RunError::Checkpoint)?;
        let (version, describe) = crate::io::provenance::version();
        let c = Checkpoint {
            origin: ck.origin.clone(),
            case_name: self.case.name.clone(),
            case_hash: checkpoint::case_hash(self.case),
            particles_hash: checkpoint::particles_hash(self.set),
            chan_version: match describe {
                Some(d) => format!("{version} ({d})"),
                None => version,
            },
            written_utc: crate::io::provenance::now_utc(),
            engine,
            run: checkpoint::LoopState {
                schedule: self.schedule.clone(),
                sampler: self.sampler.save(),
                frames: self.frames.written.clone(),
                last_frame_step: self.frames.last_step,
                packing: self.packing.clone(),
                last_dt,
                started_utc: self.started_utc.clone(),
                wall_seconds: self.wall_before + self.started.elapsed().as_secs_f64(),
            },
        };
        c.write(self.out).map_err(RunError::Checkpoint)?;
        self.last_checkpoint = Instant::now();
        Ok(())
    }

    /// Step until the end time, a steady state, a blow-up or an interrupt;
    /// how it ended and the last time step.
    fn advance(
        &mut self,
        backend: &mut dyn Backend,
        ck: &mut Option<&mut Checkpointing>,
        mut last_dt: f64,
    ) -> Result<(Outcome, f64), RunError> {
        let stride = backend.probe_stride().max(1);
        let outcome = loop {
            if crate::run::signals::stop_requested() {
                break Outcome::Interrupted;
            }
            if let Some(c) = ck.as_deref() {
                if c.stop_at_step.is_some_and(|n| backend.steps() >= n) {
                    break Outcome::Interrupted;
                }
                if c.every
                    .is_some_and(|every| self.last_checkpoint.elapsed() >= every)
                {
                    // A checkpoint that cannot be written (a full disk) must
                    // not end the run it is there to save.
                    if let Err(e) = self.save(backend, c, last_dt) {
                        eprintln!("warning: {e}; the run goes on");
                        self.last_checkpoint = Instant::now();
                    }
                }
            }
            if self.schedule.at_end(backend.time()) {
                break Outcome::EndTime;
            }
            match backend.step() {
                Ok(info) => last_dt = info.dt,
                Err(StepError::Failure(f)) => break blew_up(&f),
                Err(StepError::Device(message)) => {
                    break Outcome::DeviceFailed {
                        message,
                        step: backend.steps(),
                    }
                }
            }
            let t = backend.time();
            self.sampler.advance(last_dt);
            // A backend that must download the state to probe it (the GPU) is
            // probed every few steps, each sample weighted by the time since
            // the last; the CPU every step. Sample times and output times always.
            let due = self.sampler.sample_due(t)
                || self.schedule.output_due(t)
                || self.schedule.at_end(t);
            if !due && !backend.steps().is_multiple_of(stride) {
                continue;
            }
            let is_steady = self.sampler.sample(t, backend.state());
            if self.schedule.output_due(t) || is_steady {
                // A steady stop between outputs is labelled with its own time.
                let label = self.schedule.take_output(t);
                if self.schedule.want_vtk {
                    self.frames.emit(backend.state(), label, self.domain)?;
                }
                self.sampler.output(label, t, is_steady);
                self.measure_packing(backend.state());
                write_series(
                    self.out,
                    self.name,
                    &self.sampler.flow,
                    &self.sampler.shear_series(),
                    self.sampler.profiles(),
                    &self.packing,
                )?;
            }
            let steps = backend.steps();
            let steady = self.sampler.steady();
            self.progress
                .update(t, self.schedule.end, steps, self.started, steady);
            if is_steady {
                break self
                    .sampler
                    .steady_outcome()
                    .expect("only a steady monitor stops steady");
            }
        };
        Ok((outcome, last_dt))
    }

    /// After the loop: the last state (the last good one after a blow-up)
    /// always gets a frame and the probes' partial interval; at the end time
    /// it is labelled with the end time.
    fn finish(&mut self, backend: &mut dyn Backend, outcome: &Outcome) -> Result<(), RunError> {
        self.progress.finish();
        let s = backend.state();
        let t = s.time;
        let label = match outcome {
            Outcome::EndTime => self.schedule.end,
            _ => clean(t),
        };
        if self.schedule.want_vtk && self.frames.last_step != Some(s.step) {
            self.frames.emit(backend.state(), label, self.domain)?;
        }
        // The final flow rates average over the steady monitor's window when
        // the run stopped steady, else over one output interval, but never
        // over more than the run's second half: an interval as long as the
        // run would take in the start-up.
        let final_window = match outcome {
            Outcome::Steady { window, .. } => *window,
            _ => self.schedule.interval.min(0.5 * t),
        };
        self.sampler.finish(t, label, final_window);
        if self.packing.last().is_none_or(|p| p.time != t) {
            self.measure_packing(backend.state());
        }
        write_series(
            self.out,
            self.name,
            &self.sampler.flow,
            &self.sampler.shear_series(),
            self.sampler.profiles(),
            &self.packing,
        )
    }

    /// The packing of the state now, appended to the series.
    fn measure_packing(&mut self, s: &crate::engine::State) {
        self.packing.extend(packing::measure(s, self.domain));
    }
}

/// The inlet section as built: the first segment's width (2D, per unit
/// depth) or its cross-section (3D).
fn inlet_section(dim: usize, domain: &Domain) -> f64 {
    let r = &domain.segments[0];
    if dim == 2 {
        r.y.1 - r.y.0
    } else {
        (r.y.1 - r.y.0) * (r.z.1 - r.z.0)
    }
}

fn blew_up(f: &Failure) -> Outcome {
    Outcome::BlewUp {
        message: f.to_string(),
        step: f.step,
        id: f.id,
    }
}
