//! The run's set-up: what is decided from the case before the first step —
//! the output schedule, the monitored flow-rate stations, the lines the
//! probes sample and the steady-state monitor.

use super::probes::{self, ProfileProbe};
use super::result::ProfileSeries;
use super::sampling::{Line, Steady};
use crate::case::{Axis, Case, Probe};
use crate::engine::{Params, State};
use crate::geometry::Domain;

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
pub(super) fn clean(t: f64) -> f64 {
    crate::io::format::sig(t, 12).parse().unwrap_or(t)
}

/// When the run ends and when its outputs fall due.
#[derive(Clone, serde::Serialize, serde::Deserialize)]
pub(super) struct Schedule {
    pub end: f64,
    /// The output interval: the case's VTK period, else a twentieth of the
    /// run (the CSV series are still written then).
    pub interval: f64,
    pub want_vtk: bool,
    /// Outputs are due at k·interval; they are labelled with that scheduled
    /// time (the state is the first one at or past it, within one step).
    outputs: u64,
    next_output: f64,
}

impl Schedule {
    pub fn new(case: &Case) -> Self {
        let end = case.time.end;
        let interval = case.output.vtk_every.unwrap_or(end / 20.0);
        let outputs = 1u64;
        Schedule {
            end,
            interval,
            want_vtk: case.output.vtk_every.is_some(),
            outputs,
            next_output: scheduled(outputs, interval),
        }
    }

    /// The end time is reached at t.
    pub fn at_end(&self, t: f64) -> bool {
        t >= self.end * (1.0 - 1e-12)
    }

    /// The next output is due at t.
    pub fn output_due(&self, t: f64) -> bool {
        t >= self.next_output * (1.0 - 1e-12)
    }

    /// Count the output written at t and give its label: the scheduled time
    /// when one is due, else (a steady stop between outputs) t itself.
    pub fn take_output(&mut self, t: f64) -> f64 {
        let label = if self.output_due(t) {
            self.next_output
        } else {
            clean(t)
        };
        self.outputs += 1;
        self.next_output = scheduled(self.outputs, self.interval);
        label
    }
}

/// The lines the probes sample. Profile probes and shear probes share a
/// line when they lie on the same one; only the profile probes' lines are
/// written as profiles.
pub(super) struct ProbeLines {
    pub lines: Vec<Line>,
    /// Per profile probe, in order, its index in `lines`.
    pub profile: Vec<usize>,
    /// Per shear probe, in order, its index in `lines`.
    pub shear: Vec<usize>,
}

/// The lines of the case's profile and shear probes, their rows fixed by
/// the initial state `s0`.
pub(super) fn probe_lines(case: &Case, domain: &Domain, s0: &State) -> ProbeLines {
    let mut lines: Vec<Line> = Vec::new();
    let mut profile: Vec<usize> = Vec::new();
    let mut shear: Vec<usize> = Vec::new();
    for p in &case.output.probes {
        match p {
            Probe::Profile {
                x, along, through, ..
            } => profile.push(line_index(&mut lines, domain, s0, *x, *along, *through)),
            Probe::WallShear { .. } | Probe::FlowRate { .. } => {}
        }
    }
    for p in &case.output.probes {
        if let Probe::WallShear { x, .. } = p {
            // Across the smaller dimension in 3D, through the centre.
            let (along, through) = if case.dim == 2 {
                (Axis::Y, None)
            } else {
                let (w, _) = case.envelope();
                (Axis::Z, Some((Axis::Y, w / 2.0)))
            };
            shear.push(line_index(&mut lines, domain, s0, *x, along, through));
        }
    }
    ProbeLines {
        lines,
        profile,
        shear,
    }
}

/// The index in `lines` of the line (x, along, through), added if new.
fn line_index(
    lines: &mut Vec<Line>,
    domain: &Domain,
    s0: &State,
    x: f64,
    along: Axis,
    through: Option<(Axis, f64)>,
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

fn axis_name(a: Axis) -> &'static str {
    match a {
        Axis::Y => "y",
        Axis::Z => "z",
    }
}

/// The steady-state monitor of a case with a steady stop, watching
/// `monitored` values.
pub(super) fn steady_monitor(
    case: &Case,
    params: &Params,
    domain: &Domain,
    monitored: usize,
) -> Option<Steady> {
    // Chunks of a tenth of the window; with an inlet, at least two passages
    // of a lattice column through a station (dp/V), whose streaming makes the
    // station flow rates oscillate at that period.
    let passage = params.inflow.map_or(0.0, |v| 2.0 * domain.dp / v);
    case.steady_window()
        .map(|(tol, w)| Steady::new(tol, w, (w / 10.0).max(passage), monitored))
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
}
