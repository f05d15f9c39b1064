//! The time loop: advances a backend to the end time (or to steady state),
//! samples the probes, writes VTK frames, CSV series and the report, and
//! stops cleanly on a blow-up or an interrupt.

pub mod probes;
pub mod signals;

use crate::case::{Case, Probe};
use crate::engine::{Backend, Failure, Params, State, StepError};
use crate::geometry::{Domain, Kind, ParticleSet};
use crate::io::atomic::write_atomic;
use crate::io::format::num;
use crate::io::vtk::{self, Collection, PointArray, Values};
use probes::{Profile, ProfileProbe};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub out: PathBuf,
    /// Show a progress bar on stderr.
    pub progress: bool,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Outcome {
    /// Reached the end time.
    EndTime,
    /// Every monitored flow rate changed by less than the tolerance over the window.
    Steady {
        tolerance: f64,
        window: f64,
    },
    Interrupted,
    BlewUp {
        message: String,
        step: u64,
        id: u32,
    },
    /// The device failed (not the physics): the last good state is kept.
    DeviceFailed {
        message: String,
        step: u64,
    },
}

impl Outcome {
    /// Ran to its end time or to steady state (not interrupted, no blow-up).
    pub fn finished(&self) -> bool {
        matches!(self, Outcome::EndTime | Outcome::Steady { .. })
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct ProfileSeries {
    pub x: f64,
    /// "y" or "z".
    pub along: String,
    /// The other coordinate of the line in 3D: (axis, position).
    pub through: Option<(String, f64)>,
    /// The wall positions bounding the line at its station.
    pub walls: Option<(f64, f64)>,
    /// The CSV's rows, fixed at the start: the bins the initial state fills
    /// and their coordinate then (a lattice row). Coordinates averaged
    /// later drift by ~1e-10 m, so intervals are matched by bin, not by
    /// coordinate.
    pub rows: Vec<(usize, f64)>,
    /// End of each averaging interval.
    pub times: Vec<f64>,
    pub profiles: Vec<SeriesProfile>,
}

#[derive(Debug, Clone, Serialize)]
pub struct SeriesProfile {
    /// The bin of each point (see [`ProfileSeries::rows`]).
    pub bins: Vec<usize>,
    pub coord: Vec<f64>,
    pub u: Vec<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct FlowRates {
    pub stations: Vec<f64>,
    pub times: Vec<f64>,
    /// `values[k][s]`: average over the interval ending at `times[k]`, station s.
    pub values: Vec<Vec<f64>>,
    /// Per station, the mean over the last output interval: what the report
    /// compares (a single short interval carries the noise of lattice
    /// columns streaming through the stations in inlet/outlet cases).
    pub final_mean: Option<Vec<f64>>,
    /// Length of simulated time `final_mean` averages over, s.
    pub final_window: f64,
}

impl FlowRates {
    /// Mean of the recorded rows with times in (t_end − window, t_end].
    fn mean_over_last(&self, window: f64) -> Option<(Vec<f64>, f64)> {
        let t_end = *self.times.last()?;
        let rows: Vec<(f64, &Vec<f64>)> = self
            .times
            .iter()
            .zip(&self.values)
            .filter(|(t, _)| **t > t_end - window * (1.0 + 1e-9))
            .map(|(t, v)| (*t, v))
            .collect();
        let first = rows.first()?.0;
        let n = rows.len() as f64;
        let mean = (0..self.stations.len())
            .map(|s| rows.iter().map(|(_, v)| v[s]).sum::<f64>() / n)
            .collect();
        // The span covered: from the start of the first row's interval.
        let before = self
            .times
            .iter()
            .rev()
            .find(|t| **t < first)
            .copied()
            .unwrap_or(0.0);
        Some((mean, t_end - before))
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct ShearResult {
    pub x: f64,
    /// |du/dn| at the low and high wall of the final profile, 1/s.
    pub rate: Option<(f64, f64)>,
}

/// Everything a run measured, for the report.
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    pub case: String,
    pub backend: String,
    pub sound_speed: f64,
    pub sound_reason: String,
    /// Particles at the start: fluid + walls + buffer.
    pub particles: usize,
    pub fluid: usize,
    pub walls: usize,
    /// Inlet and outlet buffer particles at the start.
    pub buffer: usize,
    /// Particles at the end (with buffers, particles are created and removed).
    pub particles_final: usize,
    pub steps: u64,
    pub time: f64,
    pub last_dt: f64,
    pub wall_seconds: f64,
    pub outcome: Outcome,
    /// The signal that stopped an interrupted run (SIGINT, SIGTERM, SIGHUP).
    pub signal: Option<String>,
    /// Wall-clock start and end of the run, UTC, RFC 3339.
    pub started_utc: String,
    pub finished_utc: String,
    pub flow_rates: FlowRates,
    pub profiles: Vec<ProfileSeries>,
    pub shear: Vec<ShearResult>,
    pub frames: Vec<(f64, String)>,
    /// Inlet/outlet cases: particles created, converted and removed, and the
    /// fluid count at the end.
    pub exchange: Option<crate::engine::Exchange>,
    pub fluid_final: usize,
    /// Inlet velocity × the inlet section as built: the flow rate every
    /// station must carry (inlet/outlet cases).
    pub inflow: Option<f64>,
}

impl RunResult {
    /// Particles in − out − change of the fluid count: exactly 0 when no
    /// particle is lost or made outside the buffers.
    pub fn mass_balance(&self) -> Option<i64> {
        self.exchange.map(|e| {
            e.entered as i64 - e.left as i64 - (self.fluid_final as i64 - self.fluid as i64)
        })
    }
}

impl RunResult {
    /// Particle-steps per second of wall time.
    pub fn particle_steps_per_second(&self) -> f64 {
        self.particles as f64 * self.steps as f64 / self.wall_seconds.max(1e-9)
    }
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
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The segment whose x-range holds x (x wrapped in a periodic domain),
/// clamped to the first/last: the `segment` tag of the particle files.
fn segment_at(domain: &Domain, x: f64) -> u16 {
    let x = domain.wrap_x(x);
    let last = domain.segments.len().saturating_sub(1);
    domain
        .segments
        .iter()
        .position(|r| x < r.x.1)
        .unwrap_or(last) as u16
}

/// Frame arrays of a state: what the particle files carry (kind, velocity,
/// density, mass, id, segment), then pressure and the smoothing length h,
/// which VTK's SPH filters need beside the mass.
fn write_frame(path: &Path, s: &State, domain: &Domain) -> Result<(), RunError> {
    let density: Vec<f64> = s.drho.iter().map(|d| domain.rho0 + d).collect();
    let segment: Vec<u16> = s.pos.iter().map(|p| segment_at(domain, p[0])).collect();
    let h = vec![domain.h; s.len()];
    let arrays = [
        PointArray::new("kind", Values::Kind(&s.kind)),
        PointArray::new("velocity", Values::Vec3(&s.vel)),
        PointArray::new("density", Values::F64(&density)),
        PointArray::new("mass", Values::F64(&s.mass)),
        PointArray::new("id", Values::U32(&s.id)),
        PointArray::new("segment", Values::U16(&segment)),
        PointArray::new("pressure", Values::F64(&s.pressure)),
        PointArray::new("h", Values::F64(&h)),
    ];
    vtk::write_points(path, &s.pos, &arrays)?;
    Ok(())
}

/// The flow-rate stations the loop monitors (for the steady-state stop and
/// the CSV): every `flowrate` probe's stations, in order.
fn stations(case: &Case) -> Vec<f64> {
    case.output
        .probes
        .iter()
        .filter_map(|p| match p {
            Probe::FlowRate { stations, .. } => Some(stations.clone()),
            _ => None,
        })
        .flatten()
        .collect()
}

/// Mean x-velocity of the fluid: the monitored quantity when a case has no
/// flow-rate station.
fn mean_u(s: &State) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for i in 0..s.len() {
        if s.kind[i] == Kind::Fluid {
            sum += s.vel[i][0];
            n += 1;
        }
    }
    sum / n.max(1) as f64
}

/// The k-th scheduled time of a period: k·period with the float noise of
/// the product dropped (3 × 0.1 s is 0.30000000000000004 in f64; the output
/// is the scheduled 0.3 s). 12 significant digits keep any period a case
/// can state.
pub fn scheduled(k: u64, period: f64) -> f64 {
    clean(k as f64 * period)
}

/// A time with the noise of summed steps dropped (12 significant digits):
/// the label of an output at an unscheduled time (a steady or interrupted
/// stop), 0.9601 rather than 0.9600999999999106.
fn clean(t: f64) -> f64 {
    crate::io::format::sig(t, 12).parse().unwrap_or(t)
}

/// The steady-state monitor: flow rates averaged over chunks (a tenth of the
/// window, or longer with an inlet), compared with the chunk one window
/// earlier.
struct Steady {
    tolerance: f64,
    window: f64,
    chunk: f64,
    acc: Vec<f64>,
    n: usize,
    chunk_end: f64,
    history: Vec<(f64, Vec<f64>)>,
    /// The largest relative change over the window at the last comparison.
    last_change: Option<f64>,
}

impl Steady {
    fn new(tolerance: f64, window: f64, chunk: f64, monitored: usize) -> Self {
        Steady {
            tolerance,
            window,
            chunk,
            acc: vec![0.0; monitored],
            n: 0,
            chunk_end: chunk,
            history: Vec::new(),
            last_change: None,
        }
    }

    /// Add a sample at time t; true once the flow is steady.
    fn sample(&mut self, t: f64, q: &[f64]) -> bool {
        for (a, v) in self.acc.iter_mut().zip(q) {
            *a += v;
        }
        self.n += 1;
        if t < self.chunk_end {
            return false;
        }
        let avg: Vec<f64> = self.acc.iter().map(|a| a / self.n as f64).collect();
        self.acc.iter_mut().for_each(|a| *a = 0.0);
        self.n = 0;
        self.chunk_end = t + self.chunk;
        self.history.push((t, avg));
        let (t_now, now) = self.history.last().unwrap();
        let Some((_, then)) = self
            .history
            .iter()
            .rev()
            .find(|(tt, _)| *t_now - *tt >= self.window * (1.0 - 1e-9))
        else {
            return false;
        };
        let change = now
            .iter()
            .zip(then)
            .map(|(a, b)| {
                let scale = a.abs().max(b.abs());
                if scale > 0.0 {
                    (a - b).abs() / scale
                } else {
                    f64::INFINITY
                }
            })
            .fold(0.0, f64::max);
        self.last_change = Some(change);
        change <= self.tolerance
    }

    /// Where the test stands, for the progress bar: how much of the first
    /// window is covered, then the last relative change of the flow rates
    /// over the window against the tolerance.
    fn status(&self, t: f64) -> String {
        match self.last_change {
            None => format!(
                "steady test: {} of {} s window",
                crate::io::format::sig(t.min(self.window), 2),
                num(self.window)
            ),
            Some(c) => format!(
                "steady test: ΔQ {} over {} s, stops below {}",
                crate::io::format::sig(c, 2),
                num(self.window),
                num(self.tolerance)
            ),
        }
    }
}

/// A wall-clock duration for the progress bar: `40 s`, `14 min`, `2.1 h`.
fn duration(s: f64) -> String {
    if !s.is_finite() {
        "?".into()
    } else if s < 90.0 {
        format!("{} s", s.ceil().max(1.0))
    } else if s < 5400.0 {
        format!("{} min", (s / 60.0).ceil())
    } else {
        format!("{} h", crate::io::format::sig(s / 3600.0, 2))
    }
}

/// The progress bar's message: simulated time, speed, and the time left —
/// to the end time, at the mean speed so far; with a steady-state stop that
/// is an upper bound, and the bar says how far the steady test is.
fn bar_message(t: f64, end: f64, steps: u64, elapsed: f64, steady: Option<&Steady>) -> String {
    let rate = steps as f64 / elapsed.max(1e-9);
    let left = if t > 0.0 {
        (end - t).max(0.0) * elapsed / t
    } else {
        f64::INFINITY
    };
    let mut m = format!(
        "t = {} of {} s, {} steps/s | ",
        crate::io::format::sig(t, 4),
        num(end),
        crate::io::format::sig(rate, 3)
    );
    match steady {
        Some(st) => {
            let _ = write!(m, "≤ {} (end time); {}", duration(left), st.status(t));
        }
        None => {
            let _ = write!(m, "≈ {} (end time, no steady stop)", duration(left));
        }
    }
    m
}

/// A profile line sampled by the run: a `profile` probe's, or the line a
/// `shear` probe reads the wall shear from (the same line when a profile
/// probe lies on it).
struct Line {
    probe: ProfileProbe,
    series: ProfileSeries,
}

/// The index in `lines` of the line (x, along, through), added if new.
fn line_index(
    lines: &mut Vec<Line>,
    domain: &Domain,
    s0: &State,
    x: f64,
    along: crate::case::Axis,
    through: Option<(crate::case::Axis, f64)>,
) -> usize {
    if let Some(k) = lines
        .iter()
        .position(|l| l.probe.x == x && l.probe.along == along && l.probe.through == through)
    {
        return k;
    }
    // The rows are the bins the initial state fills.
    let mut first = ProfileProbe::new(domain, x, along, through);
    first.sample(domain, s0, 1.0);
    let start = first.take(domain);
    lines.push(Line {
        probe: ProfileProbe::new(domain, x, along, through),
        series: ProfileSeries {
            x,
            along: axis_name(along).into(),
            through: through.map(|(a, v)| (axis_name(a).into(), v)),
            walls: probes::walls_at(domain, x, along),
            rows: start.bins.iter().copied().zip(start.coord).collect(),
            times: Vec::new(),
            profiles: Vec::new(),
        },
    });
    lines.len() - 1
}

/// Run a case on a backend to the end; outputs go to `opts.out`.
pub fn run(
    case: &Case,
    set: &ParticleSet,
    params: &Params,
    backend: &mut dyn Backend,
    opts: &RunOptions,
) -> Result<RunResult, RunError> {
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(io(out))?;
    let started_utc = crate::io::provenance::now_utc();
    let domain: &Domain = &set.domain;
    let end = case.time.end;
    let interval = case.output.vtk_every.unwrap_or(end / 20.0);
    let want_vtk = case.output.vtk_every.is_some();
    let stations = stations(case);
    // Profile probes and shear probes share a line when they lie on the
    // same one; only the profile probes' lines are written as profiles.
    let mut lines: Vec<Line> = Vec::new();
    let mut profile_lines: Vec<usize> = Vec::new();
    let mut shear_lines: Vec<usize> = Vec::new();
    let s0 = backend.state().clone();
    for p in &case.output.probes {
        match p {
            Probe::Profile {
                x, along, through, ..
            } => profile_lines.push(line_index(&mut lines, domain, &s0, *x, *along, *through)),
            Probe::WallShear { .. } | Probe::FlowRate { .. } => {}
        }
    }
    for p in &case.output.probes {
        if let Probe::WallShear { x, .. } = p {
            // Across the smaller dimension in 3D, through the centre.
            let (along, through) = if case.dim == 2 {
                (crate::case::Axis::Y, None)
            } else {
                let (w, _) = case.envelope();
                (crate::case::Axis::Z, Some((crate::case::Axis::Y, w / 2.0)))
            };
            shear_lines.push(line_index(&mut lines, domain, &s0, *x, along, through));
        }
    }
    drop(s0);
    let mut flow = FlowRates {
        stations: stations.clone(),
        times: Vec::new(),
        values: Vec::new(),
        final_mean: None,
        final_window: 0.0,
    };
    // Time integrals (Σ q dt) and their spans: of the current flow-rate
    // interval, and of the current sample (what the steady monitor sees).
    let mut q_acc = vec![0.0; stations.len()];
    let mut q_span = 0.0f64;
    let monitored_n = stations.len().max(1);
    let mut win_acc = vec![0.0; monitored_n];
    let mut win_w = 0.0f64;
    let mut prof_n = 0usize;
    let steady_window = case.steady_window();
    // Chunks of a tenth of the window; with an inlet, at least two passages
    // of a lattice column through a station (dp/V), whose streaming makes the
    // station flow rates oscillate at that period.
    let passage = params.inflow.map_or(0.0, |v| 2.0 * domain.dp / v);
    let mut steady = steady_window
        .map(|(tol, w)| Steady::new(tol, w, (w / 10.0).max(passage), stations.len().max(1)));
    let mut frames = Frames {
        dir: out.clone(),
        name: case.name.clone(),
        pvd: Collection::new(out.join(format!("{}.pvd", case.name))),
        written: Vec::new(),
        last_step: None,
    };
    if want_vtk {
        frames.emit(backend.state(), 0.0, domain)?;
    }
    let bar = progress_bar(opts.progress);
    let started = Instant::now();
    // Outputs are due at k·interval; they are labelled with that scheduled
    // time (the state is the first one at or past it, within one step).
    let mut outputs = 1u64;
    let mut next_output = scheduled(outputs, interval);
    // Flow rates are averaged and recorded ten times per output interval.
    let flow_interval = interval / 10.0;
    let mut next_flow = flow_interval;
    // Probes integrate every step (weighted by dt: a fixed sampling period
    // would strobe the lattice columns streaming through a station; at
    // dp/V it read a 2D expansion's narrow station 2% low); the steady
    // monitor sees their means about 50 times per output interval.
    let sample_dt = interval / 50.0;
    let mut next_sample = sample_dt;
    let mut last_dt = 0.0;
    // Simulated time since the probes' last sample.
    let mut span = 0.0f64;
    let stride = backend.probe_stride().max(1);
    let outcome;
    loop {
        if crate::run::signals::stop_requested() {
            outcome = Outcome::Interrupted;
            break;
        }
        let t_before = backend.time();
        if t_before >= end * (1.0 - 1e-12) {
            outcome = Outcome::EndTime;
            break;
        }
        match backend.step() {
            Ok(info) => last_dt = info.dt,
            Err(StepError::Failure(f)) => {
                outcome = blew_up(&f);
                break;
            }
            Err(StepError::Device(message)) => {
                outcome = Outcome::DeviceFailed {
                    message,
                    step: backend.steps(),
                };
                break;
            }
        }
        let t = backend.time();
        let mut is_steady = false;
        span += last_dt;
        // A backend that must download the state to probe it (the GPU) is
        // probed every few steps, each sample weighted by the time since the
        // last; the CPU every step. Sample times and output times always.
        let due = t >= next_sample || t >= next_output * (1.0 - 1e-12) || t >= end * (1.0 - 1e-12);
        if !due && backend.steps() % stride != 0 {
            continue;
        }
        let weight = std::mem::take(&mut span);
        let s = backend.state();
        for l in lines.iter_mut() {
            l.probe.sample(domain, s, weight);
        }
        prof_n += 1;
        // Without stations the steady monitor watches the mean velocity (and
        // nothing else needs it).
        let q: Vec<f64> = if stations.is_empty() {
            if steady.is_some() {
                vec![mean_u(s)]
            } else {
                Vec::new()
            }
        } else {
            stations
                .iter()
                .map(|&x| probes::flow_rate(domain, s, x))
                .collect()
        };
        for (a, v) in win_acc.iter_mut().zip(&q) {
            *a += v * weight;
        }
        win_w += weight;
        if t >= next_sample {
            next_sample += sample_dt;
            for l in lines.iter_mut() {
                l.probe.close_window(t);
            }
            if !stations.is_empty() {
                for (a, w) in q_acc.iter_mut().zip(&win_acc) {
                    *a += w;
                }
                q_span += win_w;
            }
            let mean: Vec<f64> = win_acc.iter().map(|a| a / win_w).collect();
            win_acc.iter_mut().for_each(|a| *a = 0.0);
            win_w = 0.0;
            if let Some(st) = steady.as_mut() {
                is_steady = st.sample(t, &mean);
            }
        }
        if q_span > 0.0 && (t >= next_flow * (1.0 - 1e-12) || is_steady) {
            next_flow += flow_interval;
            flush_flow(&mut flow, &mut q_acc, &mut q_span, t);
        }
        if t >= next_output * (1.0 - 1e-12) || is_steady {
            // A steady stop between outputs is labelled with its own time.
            let label = if t >= next_output * (1.0 - 1e-12) {
                next_output
            } else {
                clean(t)
            };
            outputs += 1;
            next_output = scheduled(outputs, interval);
            if want_vtk {
                frames.emit(backend.state(), label, domain)?;
            }
            // Steady: the last profile is the steady window's, as the flow
            // rates are (the interval may reach back into the start-up).
            let since = match (is_steady, steady_window) {
                (true, Some((_, w))) => t - w * (1.0 + 1e-9),
                _ => f64::NEG_INFINITY,
            };
            record_profiles(&mut lines, domain, label, since);
            prof_n = 0;
            write_series(out, &case.name, &lines, &profile_lines, &flow)?;
        }
        if let Some(b) = &bar {
            b.set_position(((t / end).min(1.0) * 1000.0) as u64);
            b.set_message(bar_message(
                t,
                end,
                backend.steps(),
                started.elapsed().as_secs_f64(),
                steady.as_ref(),
            ));
        }
        if is_steady {
            let (tolerance, window) = steady_window.unwrap();
            outcome = Outcome::Steady { tolerance, window };
            break;
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    // The last state (the last good one after a blow-up) always gets a frame
    // and the probes' partial interval; at the end time it is labelled with
    // the end time.
    let s = backend.state();
    let t = s.time;
    let label = match outcome {
        Outcome::EndTime => end,
        _ => clean(t),
    };
    if want_vtk && frames.last_step != Some(s.step) {
        frames.emit(backend.state(), label, domain)?;
    }
    if win_w > 0.0 && !stations.is_empty() {
        for (a, w) in q_acc.iter_mut().zip(&win_acc) {
            *a += w;
        }
        q_span += win_w;
    }
    if q_span > 0.0 {
        flush_flow(&mut flow, &mut q_acc, &mut q_span, t);
    }
    // The final flow rates average over the steady monitor's window when the
    // run stopped steady (the output interval can be longer than the whole
    // run, and would take in the start-up), else over one output interval.
    let final_window = match outcome {
        Outcome::Steady { window, .. } => window,
        _ => interval,
    };
    if let Some((mean, window)) = flow.mean_over_last(final_window) {
        flow.final_mean = Some(mean);
        flow.final_window = window;
    }
    if prof_n > 0 {
        record_profiles(&mut lines, domain, label, f64::NEG_INFINITY);
    }
    write_series(out, &case.name, &lines, &profile_lines, &flow)?;
    let described = backend.describe();
    let exchange = backend.exchange();
    let s = backend.state();
    let fluid_final = s.kind.iter().filter(|&&k| k == Kind::Fluid).count();
    let shear = shear_lines
        .iter()
        .map(|&k| {
            let ser = &lines[k].series;
            ShearResult {
                x: ser.x,
                rate: ser.profiles.last().and_then(|p| {
                    let prof = Profile {
                        bins: p.bins.clone(),
                        coord: p.coord.clone(),
                        u: p.u.clone(),
                        samples: vec![1; p.coord.len()],
                    };
                    probes::wall_shear_rate(&prof, ser.walls?)
                }),
            }
        })
        .collect();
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
        wall_seconds: started.elapsed().as_secs_f64(),
        signal: match outcome {
            Outcome::Interrupted => crate::run::signals::received().map(|(_, n)| n.to_string()),
            _ => None,
        },
        outcome,
        started_utc,
        finished_utc: crate::io::provenance::now_utc(),
        flow_rates: flow,
        profiles: profile_lines
            .iter()
            .map(|&k| lines[k].series.clone())
            .collect(),
        shear,
        frames: frames.written,
        exchange,
        fluid_final,
        inflow: params.inflow.map(|v| {
            let r = &domain.segments[0];
            let across = if case.dim == 2 {
                r.y.1 - r.y.0
            } else {
                (r.y.1 - r.y.0) * (r.z.1 - r.z.0)
            };
            v * across
        }),
    })
}

/// VTK frames and their `.pvd` collection, rewritten after every frame.
struct Frames {
    dir: PathBuf,
    name: String,
    pvd: Collection,
    /// (time label, file name) of each frame written.
    written: Vec<(f64, String)>,
    /// The step of the last frame, so that the final state is not written
    /// twice.
    last_step: Option<u64>,
}

impl Frames {
    /// Write the state as the next frame, labelled `time` in the `.pvd`.
    fn emit(&mut self, s: &State, time: f64, domain: &Domain) -> Result<(), RunError> {
        let file = format!("{}_{:05}.vtp", self.name, self.written.len());
        let path = self.dir.join(&file);
        write_frame(&path, s, domain)?;
        self.pvd.push(time, &path)?;
        self.written.push((time, file));
        self.last_step = Some(s.step);
        Ok(())
    }
}

fn blew_up(f: &Failure) -> Outcome {
    Outcome::BlewUp {
        message: f.to_string(),
        step: f.step,
        id: f.id,
    }
}

fn axis_name(a: crate::case::Axis) -> &'static str {
    match a {
        crate::case::Axis::Y => "y",
        crate::case::Axis::Z => "z",
    }
}

/// Close a profile averaging interval labelled t: record each line's
/// average over the windows closed after `since`.
fn record_profiles(lines: &mut [Line], domain: &Domain, t: f64, since: f64) {
    for l in lines.iter_mut() {
        let prof = l.probe.take_since(domain, since);
        if !prof.coord.is_empty() {
            l.series.times.push(t);
            l.series.profiles.push(SeriesProfile {
                bins: prof.bins,
                coord: prof.coord,
                u: prof.u,
            });
        }
    }
}

/// Close a flow-rate averaging interval ending at t.
/// `q_acc` holds Σ q dt over the interval and `span` its length.
fn flush_flow(flow: &mut FlowRates, q_acc: &mut [f64], span: &mut f64, t: f64) {
    if *span > 0.0 && !flow.stations.is_empty() {
        flow.times.push(t);
        flow.values.push(q_acc.iter().map(|a| a / *span).collect());
    }
    q_acc.iter_mut().for_each(|a| *a = 0.0);
    *span = 0.0;
}

/// The file name of profile probe k (0-based) of case `name`.
pub fn profile_csv_name(name: &str, k: usize, x: f64) -> String {
    format!("{name}_profile{}_x={}m.csv", k + 1, num(x))
}

/// The CSV text of a profile series: the coordinate of each fixed row, then
/// u at each output time (a cell is empty only where no fluid particle
/// crossed that bin's slab over the interval).
fn profile_csv(ser: &ProfileSeries) -> String {
    let mut s = format!("{}_m", ser.along);
    for t in &ser.times {
        let _ = write!(s, ",u_at_t={}s", num(*t));
    }
    s.push('\n');
    for &(bin, c) in &ser.rows {
        let _ = write!(s, "{c:e}");
        for p in &ser.profiles {
            match p.bins.iter().position(|&b| b == bin) {
                Some(j) => {
                    let _ = write!(s, ",{:e}", p.u[j]);
                }
                None => s.push(','),
            }
        }
        s.push('\n');
    }
    s
}

/// flowrate.csv (time, one column per station) and one profile CSV per
/// profile probe (coordinate, then u at each output time).
fn write_series(
    out: &Path,
    name: &str,
    lines: &[Line],
    profile_lines: &[usize],
    flow: &FlowRates,
) -> Result<(), RunError> {
    if !flow.stations.is_empty() {
        let mut s = String::from("t_s");
        for x in &flow.stations {
            let _ = write!(s, ",Q_at_x={}m", num(*x));
        }
        s.push('\n');
        for (t, row) in flow.times.iter().zip(&flow.values) {
            let _ = write!(s, "{t:e}");
            for v in row {
                let _ = write!(s, ",{v:e}");
            }
            s.push('\n');
        }
        let path = out.join("flowrate.csv");
        write_atomic(&path, s.as_bytes()).map_err(io(&path))?;
    }
    for (k, &line) in profile_lines.iter().enumerate() {
        let ser = &lines[line].series;
        let path = out.join(profile_csv_name(name, k, ser.x));
        write_atomic(&path, profile_csv(ser).as_bytes()).map_err(io(&path))?;
    }
    Ok(())
}

fn progress_bar(show: bool) -> Option<indicatif::ProgressBar> {
    if !show {
        return None;
    }
    let b = indicatif::ProgressBar::new(1000);
    b.set_style(
        indicatif::ProgressStyle::with_template("{bar:20} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    Some(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scheduled_times_have_no_float_noise() {
        assert_eq!(scheduled(3, 0.1), 0.3);
        assert_eq!(scheduled(5, 0.05), 0.25);
        assert_eq!(scheduled(7, 1e-3), 0.007);
        assert_eq!(scheduled(0, 0.1), 0.0);
        assert_eq!(clean(0.9600999999999106), 0.9601);
        assert_eq!(clean(1.0 / 3.0), 0.333333333333);
    }

    #[test]
    fn the_bar_says_what_stops_the_run_and_bounds_its_eta() {
        // 0.1 of 1 s simulated in 60 s: 9 min more to the end time.
        let none = bar_message(0.1, 1.0, 1000, 60.0, None);
        assert!(
            none.contains("≈ 9 min (end time, no steady stop)"),
            "{none}"
        );
        let mut st = Steady::new(1e-3, 0.2, 0.02, 1);
        let filling = bar_message(0.1, 1.0, 1000, 60.0, Some(&st));
        assert!(filling.contains("≤ 9 min (end time)"), "{filling}");
        assert!(
            filling.contains("steady test: 0.1 of 0.2 s window"),
            "{filling}"
        );
        // A flow still rising 10% over the window: the change is shown.
        let mut t = 0.0;
        while st.last_change.is_none() {
            t += 0.02;
            st.sample(t, &[1.0 + t / 2.0]);
        }
        let msg = bar_message(t, 1.0, 1000, 60.0, Some(&st));
        assert!(msg.contains("ΔQ 0.09"), "{msg}");
        assert!(msg.contains("stops below 0.001"), "{msg}");
    }

    #[test]
    fn profile_rows_are_matched_by_bin_not_by_coordinate() {
        // The same bins, their mean coordinates drifting by 1e-10 m.
        let ser = ProfileSeries {
            x: 0.0,
            along: "y".into(),
            through: None,
            walls: None,
            rows: vec![(1, 1.5e-5), (2, 2.5e-5)],
            times: vec![0.1, 0.2],
            profiles: vec![
                SeriesProfile {
                    bins: vec![1, 2],
                    coord: vec![1.5e-5, 2.5e-5],
                    u: vec![1.0, 2.0],
                },
                SeriesProfile {
                    bins: vec![1, 2],
                    coord: vec![1.5e-5 + 1e-10, 2.5e-5 - 1e-10],
                    u: vec![3.0, 4.0],
                },
            ],
        };
        let csv = profile_csv(&ser);
        assert_eq!(
            csv,
            "y_m,u_at_t=0.1s,u_at_t=0.2s\n1.5e-5,1e0,3e0\n2.5e-5,2e0,4e0\n"
        );
    }
}
