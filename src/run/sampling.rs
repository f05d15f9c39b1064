//! Sampling during the time loop: the probes' profile lines, the flow
//! rates at the stations and the steady-state monitor, accumulated between
//! samples and recorded as series at each output.

use super::probes::{self, Profile, ProfileProbe};
use super::result::{FlowRates, Outcome, ProfileSeries, SeriesProfile, ShearResult};
use super::setup::ProbeLines;
use crate::engine::State;
use crate::geometry::{Domain, Kind};
use crate::io::format::num;
use serde::{Deserialize, Serialize};

/// A profile line sampled by the run: a `profile` probe's, or the line a
/// `shear` probe reads the wall shear from (the same line when a profile
/// probe lies on it).
#[derive(Clone, Serialize, Deserialize)]
pub(super) struct Line {
    pub probe: ProfileProbe,
    pub series: ProfileSeries,
}

/// The steady-state monitor: the means of the monitored flow rates over two
/// consecutive windows, compared.
///
/// Samples (each a time mean since the one before) are gathered in chunks
/// (a tenth of the window, or longer with an inlet); a window is the last
/// chunks spanning W (at least one chunk: W is never shorter than a chunk).
/// At each chunk's end the mean over the last window is compared, station by
/// station, with the mean over the window before it; the run is steady once
/// they have agreed to the tolerance (relative) at every chunk end for a
/// whole window. One agreement is not enough: two windows straddling a crest
/// of an oscillation have equal means by symmetry.
/// Comparing means, not single samples, is what a fluctuating particle
/// method allows: the station flow rates of an inlet/outlet case scatter by
/// ~1% from sample to sample as the packing breathes, and a test of samples
/// one window apart never passes 1e-4 however steady the mean flow is.
#[derive(Clone, Serialize, Deserialize)]
pub(super) struct Steady {
    tolerance: f64,
    /// The window W, s (the case's, or one chunk where that is longer).
    window: f64,
    chunk: f64,
    /// Σ q·span and Σ span of the open chunk.
    acc: Vec<f64>,
    acc_span: f64,
    last_t: f64,
    chunk_end: f64,
    /// Closed chunks: (span, per-station mean), two windows' worth.
    chunks: std::collections::VecDeque<(f64, Vec<f64>)>,
    /// When the current run of agreements began.
    agreeing_since: Option<f64>,
    /// The largest relative change between the two windows' means at the
    /// last comparison.
    pub(super) last_change: Option<f64>,
}

/// A hair of relative slack in comparing times made of summed steps.
const SLACK: f64 = 1e-9;

impl Steady {
    pub(super) fn new(tolerance: f64, window: f64, chunk: f64, monitored: usize) -> Self {
        Steady {
            tolerance,
            window: window.max(chunk),
            chunk,
            acc: vec![0.0; monitored],
            acc_span: 0.0,
            last_t: 0.0,
            chunk_end: chunk,
            chunks: std::collections::VecDeque::new(),
            agreeing_since: None,
            last_change: None,
        }
    }

    /// The longest time between samples that still puts several in a chunk.
    pub(super) fn sample_period(&self) -> f64 {
        self.chunk / 2.0
    }

    /// Add a sample at time t (the mean since the last one); true once the
    /// flow is steady.
    pub(super) fn sample(&mut self, t: f64, q: &[f64]) -> bool {
        let span = t - self.last_t;
        self.last_t = t;
        for (a, v) in self.acc.iter_mut().zip(q) {
            *a += v * span;
        }
        self.acc_span += span;
        if t < self.chunk_end * (1.0 - SLACK) || self.acc_span <= 0.0 {
            return false;
        }
        let avg: Vec<f64> = self.acc.iter().map(|a| a / self.acc_span).collect();
        self.chunks.push_back((self.acc_span, avg));
        self.acc.iter_mut().for_each(|a| *a = 0.0);
        self.acc_span = 0.0;
        // On a fixed schedule, so that windows stay whole chunks long.
        while self.chunk_end <= t * (1.0 + SLACK) {
            self.chunk_end += self.chunk;
        }
        let w = self.window * (1.0 - SLACK);
        // The newest chunks spanning a window, and the ones before them
        // spanning another. Chunks close at the first sample past their
        // scheduled end, so their spans jitter about the chunk: a window can
        // take one more chunk than w/chunk, and the window before it must
        // then reach one further back (keeping exactly 2w of chunks left it a
        // hair short at every comparison, and a run that jitters that way
        // never stopped).
        let mut now_span = 0.0;
        let mut split = self.chunks.len();
        while split > 0 && now_span < w {
            split -= 1;
            now_span += self.chunks[split].0;
        }
        let mut then_span = 0.0;
        let mut from = split;
        while from > 0 && then_span < w {
            from -= 1;
            then_span += self.chunks[from].0;
        }
        if now_span < w || then_span < w {
            return false;
        }
        // Later windows start no earlier: the chunks before these are done.
        self.chunks.drain(..from);
        let split = split - from;
        let then = span_mean(self.chunks.range(..split));
        let now = span_mean(self.chunks.range(split..));
        let change = relative_change(&now, &then);
        self.last_change = Some(change);
        if change > self.tolerance {
            self.agreeing_since = None;
            return false;
        }
        let since = *self.agreeing_since.get_or_insert(t);
        t - since >= w
    }

    /// Where the test stands, for the progress bar: how much of the first
    /// two windows is covered, then the last relative change between the
    /// windows' means against the tolerance.
    pub(super) fn status(&self, t: f64) -> String {
        match self.last_change {
            None => format!(
                "steady test: {} of 2 × {} s windows",
                crate::io::format::sig(t.min(2.0 * self.window), 2),
                num(self.window)
            ),
            Some(c) => format!(
                "steady test: ΔQ̄ {} between {} s windows, stops below {}",
                crate::io::format::sig(c, 2),
                num(self.window),
                num(self.tolerance)
            ),
        }
    }

    /// The outcome of a run this monitor stopped.
    fn outcome(&self) -> Outcome {
        Outcome::Steady {
            tolerance: self.tolerance,
            window: self.window,
        }
    }
}

/// The span-weighted mean of chunks (span, per-station mean).
fn span_mean<'c>(chunks: impl Iterator<Item = &'c (f64, Vec<f64>)> + Clone) -> Vec<f64> {
    let span: f64 = chunks.clone().map(|(s, _)| s).sum();
    let n = chunks.clone().next().map_or(0, |(_, v)| v.len());
    (0..n)
        .map(|k| chunks.clone().map(|(s, v)| s * v[k]).sum::<f64>() / span)
        .collect()
}

/// The largest relative difference between two windows' means, station by
/// station (infinite where both are zero: no flow is not a steady flow).
fn relative_change(now: &[f64], then: &[f64]) -> f64 {
    now.iter()
        .zip(then)
        .map(|(a, b)| {
            let scale = a.abs().max(b.abs());
            if scale > 0.0 {
                (a - b).abs() / scale
            } else {
                f64::INFINITY
            }
        })
        .fold(0.0, f64::max)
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

/// The probes' sums between samples and outputs, and the series recorded.
pub(super) struct Sampler<'a> {
    domain: &'a Domain,
    stations: Vec<f64>,
    lines: ProbeLines,
    pub flow: FlowRates,
    /// Time integrals (Σ q dt) and their spans: of the current flow-rate
    /// interval, and of the current sample (what the steady monitor sees).
    q_acc: Vec<f64>,
    q_span: f64,
    win_acc: Vec<f64>,
    win_w: f64,
    /// Samples since the profiles were last recorded.
    prof_n: usize,
    steady: Option<Steady>,
    /// Flow rates are averaged and recorded ten times per output interval.
    flow_interval: f64,
    next_flow: f64,
    /// Probes integrate every step (weighted by dt: a fixed sampling period
    /// would strobe the lattice columns streaming through a station; at
    /// dp/V it read a 2D expansion's narrow station 2% low); the steady
    /// monitor sees their means about 50 times per output interval.
    sample_dt: f64,
    next_sample: f64,
    /// Simulated time since the probes' last sample.
    span: f64,
}

impl<'a> Sampler<'a> {
    /// A sampler of `lines` and the flow rates at `stations`, with outputs
    /// every `interval`.
    pub fn new(
        domain: &'a Domain,
        stations: Vec<f64>,
        lines: ProbeLines,
        steady: Option<Steady>,
        interval: f64,
    ) -> Self {
        let flow = FlowRates {
            stations: stations.clone(),
            times: Vec::new(),
            values: Vec::new(),
            final_mean: None,
            final_std: None,
            final_window: 0.0,
        };
        let monitored_n = stations.len().max(1);
        let flow_interval = interval / 10.0;
        // The steady monitor needs several samples per chunk.
        let sample_dt = steady.as_ref().map_or(interval / 50.0, |st| {
            (interval / 50.0).min(st.sample_period())
        });
        Sampler {
            domain,
            q_acc: vec![0.0; stations.len()],
            q_span: 0.0,
            win_acc: vec![0.0; monitored_n],
            win_w: 0.0,
            prof_n: 0,
            stations,
            lines,
            flow,
            steady,
            flow_interval,
            next_flow: flow_interval,
            sample_dt,
            next_sample: sample_dt,
            span: 0.0,
        }
    }

    /// The steady-state monitor, if the case has a steady stop.
    pub fn steady(&self) -> Option<&Steady> {
        self.steady.as_ref()
    }

    /// The outcome of a run that turned steady.
    pub fn steady_outcome(&self) -> Option<Outcome> {
        self.steady.as_ref().map(Steady::outcome)
    }

    /// A step of dt was taken since the last sample.
    pub fn advance(&mut self, dt: f64) {
        self.span += dt;
    }

    /// A sample time is reached at t (the probes must be sampled then).
    pub fn sample_due(&self, t: f64) -> bool {
        t >= self.next_sample
    }

    /// Sample the state at time t, weighted by the time since the last
    /// sample; true once the steady monitor finds the flow steady.
    pub fn sample(&mut self, t: f64, s: &State) -> bool {
        let domain = self.domain;
        let mut is_steady = false;
        let weight = std::mem::take(&mut self.span);
        for l in self.lines.lines.iter_mut() {
            l.probe.sample(domain, s, weight);
        }
        self.prof_n += 1;
        // Without stations the steady monitor watches the mean velocity (and
        // nothing else needs it).
        let q: Vec<f64> = if self.stations.is_empty() {
            if self.steady.is_some() {
                vec![mean_u(s)]
            } else {
                Vec::new()
            }
        } else {
            self.stations
                .iter()
                .map(|&x| probes::flow_rate(domain, s, x))
                .collect()
        };
        for (a, v) in self.win_acc.iter_mut().zip(&q) {
            *a += v * weight;
        }
        self.win_w += weight;
        if t >= self.next_sample {
            self.next_sample += self.sample_dt;
            for l in self.lines.lines.iter_mut() {
                l.probe.close_window(t);
            }
            if !self.stations.is_empty() {
                self.add_window();
            }
            let mean: Vec<f64> = self.win_acc.iter().map(|a| a / self.win_w).collect();
            self.win_acc.iter_mut().for_each(|a| *a = 0.0);
            self.win_w = 0.0;
            if let Some(st) = self.steady.as_mut() {
                is_steady = st.sample(t, &mean);
            }
        }
        if self.q_span > 0.0 && (t >= self.next_flow * (1.0 - 1e-12) || is_steady) {
            self.next_flow += self.flow_interval;
            self.flush_flow(t);
        }
        is_steady
    }

    /// At an output labelled `label` (reached at t): record the profiles.
    /// Steady: the last profile is the steady window's, as the flow rates
    /// are (the interval may reach back into the start-up).
    pub fn output(&mut self, label: f64, t: f64, is_steady: bool) {
        let since = match (is_steady, &self.steady) {
            (true, Some(st)) => t - st.window * (1.0 + 1e-9),
            _ => f64::NEG_INFINITY,
        };
        self.record_profiles(label, since);
        self.prof_n = 0;
    }

    /// At the last state (time t, labelled `label`): close the partial
    /// intervals, and average the final flow rates over `final_window`.
    pub fn finish(&mut self, t: f64, label: f64, final_window: f64) {
        if self.win_w > 0.0 && !self.stations.is_empty() {
            self.add_window();
        }
        if self.q_span > 0.0 {
            self.flush_flow(t);
        }
        if let Some((mean, std, window)) = self.flow.mean_over_last(final_window) {
            self.flow.final_mean = Some(mean);
            self.flow.final_std = std;
            self.flow.final_window = window;
        }
        if self.prof_n > 0 {
            self.record_profiles(label, f64::NEG_INFINITY);
        }
    }

    /// The series of the profile probes, in order.
    pub fn profiles(&self) -> impl Iterator<Item = &ProfileSeries> + '_ {
        self.lines
            .profile
            .iter()
            .map(|&k| &self.lines.lines[k].series)
    }

    /// Per shear probe, the wall shear rates of its line's last profile.
    pub fn shear(&self) -> Vec<ShearResult> {
        self.lines
            .shear
            .iter()
            .map(|&k| {
                let ser = &self.lines.lines[k].series;
                ShearResult {
                    x: ser.x,
                    rate: ser.profiles.last().and_then(|p| interval_shear(ser, p)),
                }
            })
            .collect()
    }

    /// The shear probes' series for `shear.csv`: per output interval, each
    /// probe's |du/dn| (mean of both walls) of that interval's profile, so
    /// that a run judged on a time window has the rate's spread over it as
    /// well as its mean.
    pub fn shear_series(&self) -> ShearSeries {
        let lines: Vec<&ProfileSeries> = self
            .lines
            .shear
            .iter()
            .map(|&k| &self.lines.lines[k].series)
            .collect();
        let times = lines.first().map(|l| l.times.clone()).unwrap_or_default();
        let rows = (0..times.len())
            .map(|i| {
                lines
                    .iter()
                    .map(|l| {
                        l.profiles
                            .get(i)
                            .and_then(|p| interval_shear(l, p))
                            .map(|(lo, hi)| 0.5 * (lo + hi))
                    })
                    .collect()
            })
            .collect();
        ShearSeries {
            stations: lines.iter().map(|l| l.x).collect(),
            times,
            rows,
        }
    }

    /// Add the current sample window's integrals to the flow-rate interval's.
    fn add_window(&mut self) {
        for (a, w) in self.q_acc.iter_mut().zip(&self.win_acc) {
            *a += w;
        }
        self.q_span += self.win_w;
    }

    /// Close a profile averaging interval labelled t: record each line's
    /// average over the windows closed after `since`.
    fn record_profiles(&mut self, t: f64, since: f64) {
        for l in self.lines.lines.iter_mut() {
            let prof = l.probe.take_since(self.domain, since);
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

    /// Close a flow-rate averaging interval ending at t: `q_acc` holds
    /// Σ q dt over the interval and `q_span` its length.
    fn flush_flow(&mut self, t: f64) {
        if self.q_span > 0.0 && !self.flow.stations.is_empty() {
            self.flow.times.push(t);
            self.flow
                .values
                .push(self.q_acc.iter().map(|a| a / self.q_span).collect());
        }
        self.q_acc.iter_mut().for_each(|a| *a = 0.0);
        self.q_span = 0.0;
    }
}

/// What a checkpoint keeps of a [`Sampler`]: its sums and series (the
/// domain and the stations are the case's).
#[derive(Serialize, Deserialize)]
pub(super) struct SamplerState {
    lines: Vec<Line>,
    flow: FlowRates,
    q_acc: Vec<f64>,
    q_span: f64,
    win_acc: Vec<f64>,
    win_w: f64,
    prof_n: usize,
    steady: Option<Steady>,
    next_flow: f64,
    next_sample: f64,
    span: f64,
}

impl Sampler<'_> {
    /// The sampler's state, for a checkpoint.
    pub fn save(&self) -> SamplerState {
        SamplerState {
            lines: self.lines.lines.clone(),
            flow: self.flow.clone(),
            q_acc: self.q_acc.clone(),
            q_span: self.q_span,
            win_acc: self.win_acc.clone(),
            win_w: self.win_w,
            prof_n: self.prof_n,
            steady: self.steady.clone(),
            next_flow: self.next_flow,
            next_sample: self.next_sample,
            span: self.span,
        }
    }

    /// Continue from a checkpoint's state of this case's sampler.
    pub fn restore(&mut self, s: SamplerState) -> Result<(), String> {
        if s.lines.len() != self.lines.lines.len()
            || s.flow.stations != self.stations
            || s.steady.is_some() != self.steady.is_some()
        {
            return Err("the checkpoint's probes are not this case's".into());
        }
        self.lines.lines = s.lines;
        self.flow = s.flow;
        self.q_acc = s.q_acc;
        self.q_span = s.q_span;
        self.win_acc = s.win_acc;
        self.win_w = s.win_w;
        self.prof_n = s.prof_n;
        self.steady = s.steady;
        self.next_flow = s.next_flow;
        self.next_sample = s.next_sample;
        self.span = s.span;
        Ok(())
    }
}

/// |du/dn| at both walls of one output interval's profile of a line.
fn interval_shear(ser: &ProfileSeries, p: &SeriesProfile) -> Option<(f64, f64)> {
    let prof = Profile {
        bins: p.bins.clone(),
        coord: p.coord.clone(),
        u: p.u.clone(),
        samples: vec![1; p.coord.len()],
    };
    probes::wall_shear_rate(&prof, ser.walls?)
}

/// The shear probes' rates per output interval (`shear.csv`): None where
/// an interval's profile had too few bins near a wall for the fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ShearSeries {
    pub stations: Vec<f64>,
    pub times: Vec<f64>,
    pub rows: Vec<Vec<Option<f64>>>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Feed `q(t)` every `dt` up to `end`; the time the monitor stops, if it does.
    fn stops(st: &mut Steady, dt: f64, end: f64, q: impl Fn(f64) -> f64) -> Option<f64> {
        let mut k = 0u64;
        loop {
            k += 1;
            let t = k as f64 * dt;
            if t > end {
                return None;
            }
            if st.sample(t, &[q(t)]) {
                return Some(t);
            }
        }
    }

    #[test]
    fn a_steady_mean_under_a_one_percent_oscillation_is_steady() {
        // The station flow rate of an inlet/outlet case: steady in the mean,
        // ±1% from the packing, period 1 s. Windows of 2 s (whole periods):
        // their means agree, though single samples a window apart differ by
        // up to 2%.
        let q = |t: f64| 1.0 + 0.01 * (2.0 * std::f64::consts::PI * t).sin();
        let mut st = Steady::new(1e-3, 2.0, 0.2, 1);
        let t = stops(&mut st, 0.01, 10.0, q).expect("steady in the mean");
        // Agreeing first at 4 s (two windows), then for a whole window.
        assert!(
            (t - 6.0).abs() < 0.02,
            "stopped at {t}: two windows are 4 s, then one more of agreement"
        );
        // A window of a quarter period sees the oscillation, and never stops.
        let mut short = Steady::new(1e-3, 0.25, 0.025, 1);
        assert_eq!(stops(&mut short, 0.01, 10.0, q), None);
    }

    #[test]
    fn a_flow_still_developing_is_not_steady_until_its_windows_agree() {
        // A start-up from rest, 1 − e^(−t/τ): the monitor stops at the first
        // chunk end where the exact means over the last two windows agree.
        let tau = 0.5;
        let q = |t: f64| 1.0 - (-t / tau).exp();
        let mean = |a: f64, b: f64| 1.0 - tau * ((-a / tau).exp() - (-b / tau).exp()) / (b - a);
        let (w, chunk) = (0.2, 0.02);
        let change = |t: f64| (mean(t - w, t) - mean(t - 2.0 * w, t - w)) / mean(t - w, t);
        let mut st = Steady::new(1e-3, w, chunk, 1);
        let t = stops(&mut st, 1e-4, 20.0, q).expect("steady");
        // The change falls monotonically: the first agreement, then a window
        // of them.
        let first = t - w;
        assert!(change(first) <= 1.01e-3, "at {first}: {}", change(first));
        assert!(
            change(first - chunk) > 1e-3,
            "at {first}: stopped a chunk late"
        );
        assert!(
            t > 3.0,
            "{t}: the flow is within 0.3% of its final value only then"
        );
    }

    #[test]
    fn a_constant_flow_is_steady_whatever_the_step() {
        // As the sampler feeds the monitor: a sample at the first step past
        // each sample time, so chunks close a fraction of a step after their
        // scheduled ends and their spans jitter about the chunk. A constant
        // flow must stop two windows and one more after the start, whatever
        // the step (a duct's 3.3e-5 s made windows of chunks a hair short,
        // and it never stopped).
        let (w, chunk) = (0.1, 0.01);
        for dt in [3.3e-5, 3.0151e-5, 3.333e-5, 4.1e-5, 1.7e-4, 9.9e-4, 2.3e-3] {
            let mut st = Steady::new(1e-4, w, chunk, 1);
            let period = st.sample_period();
            let (mut t, mut next, mut stopped) = (0.0, period, None);
            for k in 1..=(1.0 / dt) as u64 {
                t = k as f64 * dt;
                if t >= next {
                    next += period;
                    if st.sample(t, &[1.0]) {
                        stopped = Some(t);
                        break;
                    }
                }
            }
            let t = stopped.unwrap_or_else(|| panic!("dt {dt}: not steady by {t} s"));
            assert!(
                t <= 3.0 * w + 2.0 * chunk + dt,
                "dt {dt}: stopped at {t}, two windows and one are {} s",
                3.0 * w
            );
        }
    }

    #[test]
    fn no_flow_is_not_a_steady_flow() {
        let mut st = Steady::new(1e-3, 0.1, 0.01, 2);
        let mut steady = false;
        for k in 1..=100 {
            steady |= st.sample(k as f64 * 0.01, &[0.0, 1.0]);
        }
        assert!(!steady);
        assert_eq!(st.last_change, Some(f64::INFINITY));
    }
}
