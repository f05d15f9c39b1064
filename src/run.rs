//! The time loop: advances a backend to the end time (or to steady state),
//! samples the probes, writes VTK frames, CSV series and the report, and
//! stops cleanly on a blow-up or an interrupt.

use crate::case::{Case, Probe};
use crate::engine::{Backend, Failure, Params, State};
use crate::geometry::{Domain, Kind, ParticleSet};
use crate::output::write_atomic;
use crate::probes::{self, Profile, ProfileProbe};
use crate::vtk::{self, Collection, PointArray, Values};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Set by the Ctrl-C handler; the loop stops at the next step.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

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
    /// End of each averaging interval.
    pub times: Vec<f64>,
    pub profiles: Vec<SeriesProfile>,
}

#[derive(Debug, Clone, Serialize)]
pub struct SeriesProfile {
    pub coord: Vec<f64>,
    pub u: Vec<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct FlowRates {
    pub stations: Vec<f64>,
    pub times: Vec<f64>,
    /// values[k][s]: average over the interval ending at times[k], station s.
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
    pub particles: usize,
    pub fluid: usize,
    pub walls: usize,
    pub steps: u64,
    pub time: f64,
    pub last_dt: f64,
    pub wall_seconds: f64,
    pub outcome: Outcome,
    pub flow_rates: FlowRates,
    pub profiles: Vec<ProfileSeries>,
    pub shear: Vec<ShearResult>,
    pub frames: Vec<(f64, String)>,
    /// Inlet/outlet cases: particles created, converted and removed, and the
    /// fluid count at the end.
    pub exchange: Option<crate::engine::cpu::Exchange>,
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

/// Frame arrays of a state.
fn write_frame(path: &Path, s: &State, rho0: f64) -> Result<(), RunError> {
    let density: Vec<f64> = s.drho.iter().map(|d| rho0 + d).collect();
    let arrays = [
        PointArray::new("velocity", Values::Vec3(&s.vel)),
        PointArray::new("density", Values::F64(&density)),
        PointArray::new("pressure", Values::F64(&s.pressure)),
        PointArray::new("kind", Values::Kind(&s.kind)),
        PointArray::new("id", Values::U32(&s.id)),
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
        now.iter().zip(then).all(|(a, b)| {
            let scale = a.abs().max(b.abs());
            scale > 0.0 && (a - b).abs() <= self.tolerance * scale
        })
    }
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
    let domain: &Domain = &set.domain;
    let rho0 = domain.rho0;
    let end = case.time.end;
    let interval = case.output.vtk_every.unwrap_or(end / 20.0);
    let want_vtk = case.output.vtk_every.is_some();
    let stations = stations(case);
    let mut profile_probes: Vec<(ProfileProbe, bool)> = Vec::new();
    for p in &case.output.probes {
        match p {
            Probe::Profile {
                x, along, through, ..
            } => profile_probes.push((ProfileProbe::new(domain, *x, *along, *through), false)),
            Probe::WallShear { x, .. } => {
                // Across the smaller dimension in 3D, through the centre.
                let (along, through) = if case.dim == 2 {
                    (crate::case::Axis::Y, None)
                } else {
                    let (w, _) = case.envelope();
                    (crate::case::Axis::Z, Some((crate::case::Axis::Y, w / 2.0)))
                };
                profile_probes.push((ProfileProbe::new(domain, *x, along, through), true));
            }
            Probe::FlowRate { .. } => {}
        }
    }
    let mut series: Vec<ProfileSeries> = profile_probes
        .iter()
        .map(|(p, _)| ProfileSeries {
            x: p.x,
            along: axis_name(p.along).into(),
            through: p.through.map(|(a, v)| (axis_name(a).into(), v)),
            walls: probes::walls_at(domain, p.x, p.along),
            times: Vec::new(),
            profiles: Vec::new(),
        })
        .collect();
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
    let steady_window = case.time.steady.map(|s| {
        let w = s.window.unwrap_or_else(|| {
            let h = case.narrowest_section();
            h * h / (std::f64::consts::PI.powi(2) * case.fluid.viscosity)
        });
        (s.tolerance, w)
    });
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
        rho0,
    };
    if want_vtk {
        frames.emit(backend.state())?;
    }
    let bar = progress_bar(opts.progress, end);
    let started = Instant::now();
    let mut next_output = interval;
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
        if INTERRUPTED.load(Ordering::Relaxed) {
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
            Err(f) => {
                outcome = blew_up(&f);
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
        for (p, _) in profile_probes.iter_mut() {
            p.sample(domain, s, weight);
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
            for (p, _) in profile_probes.iter_mut() {
                p.close_window(t);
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
            next_output += interval;
            if want_vtk {
                frames.emit(backend.state())?;
            }
            // Steady: the last profile is the steady window's, as the flow
            // rates are (the interval may reach back into the start-up).
            let since = match (is_steady, steady_window) {
                (true, Some((_, w))) => t - w * (1.0 + 1e-9),
                _ => f64::NEG_INFINITY,
            };
            record_profiles(&mut series, &mut profile_probes, domain, t, since);
            prof_n = 0;
            write_series(out, &case.name, &series, &flow)?;
        }
        if let Some(b) = &bar {
            let done = (t / end).min(1.0);
            b.set_position((done * 1000.0) as u64);
            let step = backend.steps();
            let rate = step as f64 / started.elapsed().as_secs_f64().max(1e-9);
            b.set_message(format!("t = {t:.4} s, step {step}, {rate:.0} steps/s"));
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
    // and the probes' partial interval.
    let s = backend.state();
    let t = s.time;
    if want_vtk && frames.written.last().is_none_or(|f| f.0 < t) {
        frames.emit(backend.state())?;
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
        record_profiles(
            &mut series,
            &mut profile_probes,
            domain,
            t,
            f64::NEG_INFINITY,
        );
    }
    write_series(out, &case.name, &series, &flow)?;
    let described = backend.describe();
    let exchange = backend.exchange();
    let s = backend.state();
    let fluid_final = s.kind.iter().filter(|&&k| k == Kind::Fluid).count();
    let shear = series
        .iter()
        .zip(&profile_probes)
        .filter(|(_, (_, is_shear))| *is_shear)
        .map(|(ser, _)| ShearResult {
            x: ser.x,
            rate: ser.profiles.last().and_then(|p| {
                let prof = Profile {
                    coord: p.coord.clone(),
                    u: p.u.clone(),
                    samples: vec![1; p.coord.len()],
                };
                probes::wall_shear_rate(&prof, ser.walls?)
            }),
        })
        .collect();
    let counts = set.counts();
    Ok(RunResult {
        case: case.name.clone(),
        backend: described,
        sound_speed: params.eos.c0,
        sound_reason: params.sound_reason.clone(),
        particles: s.len(),
        fluid: counts.fluid,
        walls: counts.wall,
        steps: s.step,
        time: s.time,
        last_dt,
        wall_seconds: started.elapsed().as_secs_f64(),
        outcome,
        flow_rates: flow,
        profiles: series,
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
    written: Vec<(f64, String)>,
    rho0: f64,
}

impl Frames {
    fn emit(&mut self, s: &State) -> Result<(), RunError> {
        let file = format!("{}_{:05}.vtp", self.name, self.written.len());
        let path = self.dir.join(&file);
        write_frame(&path, s, self.rho0)?;
        self.pvd.push(s.time, &path)?;
        self.written.push((s.time, file));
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

/// Close a profile averaging interval ending at t.
/// Record each probe's average over the windows closed after `since`.
fn record_profiles(
    series: &mut [ProfileSeries],
    probes_: &mut [(ProfileProbe, bool)],
    domain: &Domain,
    t: f64,
    since: f64,
) {
    for (ser, (p, _)) in series.iter_mut().zip(probes_.iter_mut()) {
        let prof = p.take_since(domain, since);
        if !prof.coord.is_empty() {
            ser.times.push(t);
            ser.profiles.push(SeriesProfile {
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

/// flowrate.csv (time, one column per station) and one profile CSV per
/// probe (coordinate, then u at each output time).
fn write_series(
    out: &Path,
    name: &str,
    series: &[ProfileSeries],
    flow: &FlowRates,
) -> Result<(), RunError> {
    if !flow.stations.is_empty() {
        let mut s = String::from("t_s");
        for x in &flow.stations {
            let _ = write!(s, ",Q_at_x={x:e}m");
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
    for (k, ser) in series.iter().enumerate() {
        let mut s = format!("{}_m", ser.along);
        for t in &ser.times {
            let _ = write!(s, ",u_at_t={t:e}s");
        }
        s.push('\n');
        // Bins can differ between intervals only if particles left a bin
        // entirely; rows follow the last profile's bins.
        if let Some(last) = ser.profiles.last() {
            for c in &last.coord {
                let _ = write!(s, "{c:e}");
                for p in &ser.profiles {
                    match p.coord.iter().position(|x| (x - c).abs() < 1e-15) {
                        Some(j) => {
                            let _ = write!(s, ",{:e}", p.u[j]);
                        }
                        None => s.push(','),
                    }
                }
                s.push('\n');
            }
        }
        let path = out.join(format!("{name}_profile{}_x={:e}m.csv", k + 1, ser.x));
        write_atomic(&path, s.as_bytes()).map_err(io(&path))?;
    }
    Ok(())
}

fn progress_bar(show: bool, end: f64) -> Option<indicatif::ProgressBar> {
    if !show {
        return None;
    }
    let b = indicatif::ProgressBar::new(1000);
    b.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {percent:>3}% of {len_t} | {msg} | eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .with_key(
            "len_t",
            move |_: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = write!(w, "{end} s");
            },
        ),
    );
    Some(b)
}
