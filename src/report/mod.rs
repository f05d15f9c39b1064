//! The report of a run: measured values against the analytic references
//! (`report.json`, `report.md`) and SVG plots of the final profiles and of
//! the flow rate over time.
//!
//! Analytic comparisons are made only where a reference is exact: a single
//! periodic segment driven by the body force (plane Poiseuille flow in 2D,
//! eqs. 15a/15b in 3D). A periodic channel of several segments is compared
//! with the lubrication estimate, an inlet/outlet one with the inflow.
//! The references use the section as built (snapped to whole layers of dp),
//! since that is the channel that was simulated.

pub mod plot;

use crate::analytic::{self, Duct, Plates};
use crate::case::{Case, Section};
use crate::io::atomic::write_atomic;
use crate::io::format::num;
use crate::report::plot::linear_mesh;
use crate::report::plot::{axis_label, exponent, legend, length, range, PlotResult};
use crate::run::{Outcome, ProfileSeries, RunResult};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// One measured quantity and, where one exists, its analytic value.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub name: String,
    pub measured: f64,
    pub analytic: Option<f64>,
    pub unit: String,
    /// (measured − analytic)/|analytic|; None without an analytic value or
    /// when it is zero.
    pub rel_error: Option<f64>,
}

impl Comparison {
    fn new(name: impl Into<String>, measured: f64, analytic: Option<f64>, unit: &str) -> Self {
        let rel_error = analytic
            .filter(|a| *a != 0.0 && a.is_finite())
            .map(|a| (measured - a) / a.abs());
        Comparison {
            name: name.into(),
            measured,
            analytic,
            unit: unit.into(),
            rel_error,
        }
    }
}

/// The case facts a reader of the report needs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CaseSummary {
    pub name: String,
    pub dim: usize,
    /// Particle spacing dp, m.
    pub dp: f64,
    /// Smoothing length h, m.
    pub h: f64,
    /// Particles at the start: fluid + walls + buffer.
    pub particles: usize,
    pub fluid: usize,
    pub walls: usize,
    /// Inlet and outlet buffer particles at the start (0 in reports written
    /// before they were recorded).
    #[serde(default)]
    pub buffer: usize,
    /// Particles at the end (buffers create and remove them).
    #[serde(default)]
    pub particles_final: Option<usize>,
    pub periodic: bool,
    pub sections: Vec<Section>,
    pub body_force: f64,
    pub viscosity: f64,
    pub wall_model: String,
    /// Density diffusion δ; None when off (and in reports written before
    /// it was recorded, which all ran without).
    #[serde(default)]
    pub diffusion: Option<f64>,
}

/// The last averaged flow rate at each station.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FinalFlowRates {
    pub time: f64,
    pub stations: Vec<f64>,
    pub values: Vec<f64>,
}

/// The last averaged profile of a probe, with the analytic one at its bins.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FinalProfile {
    /// 1-based, as in the profile CSV and the SVG names.
    pub probe: usize,
    pub x: f64,
    pub along: String,
    pub through: Option<(String, f64)>,
    pub walls: Option<(f64, f64)>,
    pub time: f64,
    pub coord: Vec<f64>,
    pub u: Vec<f64>,
    pub u_analytic: Option<Vec<f64>>,
}

/// Everything in `report.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Report {
    pub case: CaseSummary,
    pub outcome: Outcome,
    /// The outcome in words, as in `report.md`.
    pub stopped_because: String,
    pub simulated_time: f64,
    pub steps: u64,
    pub last_dt: f64,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    pub backend: String,
    pub sound_speed: f64,
    pub sound_reason: String,
    pub comparisons: Vec<Comparison>,
    /// What the references assume, and anything that could not be compared.
    pub notes: Vec<String>,
    pub final_flow_rates: Option<FinalFlowRates>,
    pub final_profiles: Vec<FinalProfile>,
    /// SVG files written, relative to the report's directory.
    pub plots: Vec<String>,
    /// The signal that stopped an interrupted run.
    #[serde(default)]
    pub interrupted_by: Option<String>,
    /// How the run was made: chan's version, command line, backend, threads,
    /// wall-clock start and end, the input (None in reports written before
    /// it was recorded, and for reports written outside `chan run`).
    #[serde(default)]
    pub provenance: Option<crate::io::provenance::Provenance>,
}

/// An exact reference for a single periodic segment, in the built section.
#[derive(Debug, Clone, Copy)]
enum Reference {
    /// `low`: the y of the lower wall.
    Plates { p: Plates, low: f64 },
    /// (y0, z0): the duct's lower corner.
    Duct { d: Duct, y0: f64, z0: f64 },
}

impl Reference {
    fn flow_rate(&self) -> f64 {
        match self {
            Reference::Plates { p, .. } => p.flow_rate(),
            Reference::Duct { d, .. } => d.flow_rate(),
        }
    }
    fn area(&self) -> f64 {
        match self {
            Reference::Plates { p, .. } => p.gap,
            Reference::Duct { d, .. } => d.width * d.height,
        }
    }
    fn hydraulic_diameter(&self) -> f64 {
        match self {
            Reference::Plates { p, .. } => 2.0 * p.gap,
            Reference::Duct { d, .. } => d.hydraulic_diameter(),
        }
    }
    fn f_re(&self) -> f64 {
        match self {
            Reference::Plates { p, .. } => analytic::f_re(&Section::Gap(p.gap)),
            Reference::Duct { d, .. } => d.f_re(),
        }
    }
    fn label(&self) -> &'static str {
        match self {
            Reference::Plates { .. } => "plane Poiseuille",
            Reference::Duct { .. } => "eq. (15)",
        }
    }

    /// The analytic u along a probe's line as a function of its coordinate,
    /// with the line's extent (walls) and centre; None where the line has no
    /// reference (a 3D line without a fixed other coordinate).
    fn line(&self, ser: &ProfileSeries) -> Option<Line> {
        match *self {
            Reference::Plates { p, low } => (ser.along == "y").then_some(Line {
                r: *self,
                along_y: true,
                other: 0.0,
                lo: low,
                hi: low + p.gap,
            }),
            Reference::Duct { d, y0, z0 } => {
                let (axis, at) = ser.through.as_ref()?;
                match (ser.along.as_str(), axis.as_str()) {
                    ("y", "z") => Some(Line {
                        r: *self,
                        along_y: true,
                        other: *at - (z0 + d.height / 2.0),
                        lo: y0,
                        hi: y0 + d.width,
                    }),
                    ("z", "y") => Some(Line {
                        r: *self,
                        along_y: false,
                        other: *at - (y0 + d.width / 2.0),
                        lo: z0,
                        hi: z0 + d.height,
                    }),
                    _ => None,
                }
            }
        }
    }
}

/// A line through the reference section.
struct Line {
    r: Reference,
    along_y: bool,
    /// The other coordinate, from the duct's axis.
    other: f64,
    lo: f64,
    hi: f64,
}

impl Line {
    fn u(&self, c: f64) -> f64 {
        match self.r {
            Reference::Plates { p, low } => p.u(c - low),
            Reference::Duct { d, .. } => {
                let s = c - 0.5 * (self.lo + self.hi);
                if self.along_y {
                    d.u(s, self.other)
                } else {
                    d.u(self.other, s)
                }
            }
        }
    }
    fn centre(&self) -> f64 {
        0.5 * (self.lo + self.hi)
    }
}

/// |du/dz| at the middle-ish of a z-wall (z = ±h/2), at `y` from the axis:
/// eq. (15a) differentiated, 8a/π² · g/ν · |Σ (−1)ⁿ tanh(iπb/2a) cos(iπy/2a) / i²|.
/// The y-walls follow by swapping the duct's sides.
fn duct_wall_shear_z(d: &Duct, y: f64) -> f64 {
    let (a, b) = (d.width / 2.0, d.height / 2.0);
    let pi = std::f64::consts::PI;
    let mut s = 0.0;
    // Terms fall as 1/i² with alternating sign: 20,000 terms leave ~1e-9.
    for n in 0..20_000 {
        let i = (2 * n + 1) as f64;
        let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
        s += sign * (i * pi * b / (2.0 * a)).tanh() * (i * pi * y / (2.0 * a)).cos() / (i * i);
    }
    (8.0 * a / (pi * pi) * d.g / d.nu * s).abs()
}

/// A section size as the geometry builds it: a whole number of layers
/// (docs/geometry.md, rule 1).
fn snapped(size: f64, dp: f64) -> f64 {
    (size / dp).round().max(1.0) * dp
}

/// The case with every section as the geometry builds it, for the
/// references: the lubrication estimate goes as the narrow gap cubed, so
/// the half layer a 16.5-dp gap gains when built moves it by ~9%.
pub fn as_built(case: &Case) -> Case {
    let dp = case.particles.spacing;
    let mut c = case.clone();
    for s in &mut c.channel.segments {
        s.section = match s.section {
            Section::Gap(g) => Section::Gap(snapped(g, dp)),
            Section::Rect { width, height } => Section::Rect {
                width: snapped(width, dp),
                height: snapped(height, dp),
            },
        };
    }
    c
}

/// The walls of the first probe line along `axis`, as the run measured them.
fn measured_walls(result: &RunResult, axis: &str) -> Option<(f64, f64)> {
    result
        .profiles
        .iter()
        .filter(|s| s.along == axis)
        .find_map(|s| s.walls)
}

struct Analysis {
    comparisons: Vec<Comparison>,
    notes: Vec<String>,
    reference: Option<Reference>,
    /// The "analytic" Q of the flow-rate plot and its label.
    q_reference: Option<(f64, String)>,
}

fn reference(case: &Case, result: &RunResult, notes: &mut Vec<String>) -> Option<Reference> {
    if case.channel.segments.len() != 1 || !case.is_periodic() || case.body_force == 0.0 {
        return None;
    }
    let dp = case.particles.spacing;
    let g = case.body_force;
    let nu = case.fluid.viscosity;
    let mut built = |axis: &str, nominal: f64| -> (f64, f64) {
        let (lo, hi) = measured_walls(result, axis).unwrap_or((0.0, snapped(nominal, dp)));
        let size = hi - lo;
        if (size / nominal - 1.0).abs() > 1e-9 {
            notes.push(format!(
                "the analytic values use the section as built: {axis} extent {} (nominal {}, {:+.2}%)",
                length(size),
                length(nominal),
                100.0 * (size / nominal - 1.0)
            ));
        }
        (lo, size)
    };
    Some(match case.channel.segments[0].section {
        Section::Gap(h) => {
            let (low, gap) = built("y", h);
            Reference::Plates {
                p: Plates { gap, g, nu },
                low,
            }
        }
        Section::Rect { width, height } => {
            let (y0, width) = built("y", width);
            let (z0, height) = built("z", height);
            Reference::Duct {
                d: Duct {
                    width,
                    height,
                    g,
                    nu,
                },
                y0,
                z0,
            }
        }
    })
}

fn analyse(case: &Case, result: &RunResult) -> Analysis {
    let mut notes = Vec::new();
    let mut out = Vec::new();
    let reference = reference(case, result, &mut notes);
    // Params::new turns the shifting on exactly for these cases.
    if !case.is_periodic() {
        notes.push(
            "with an inlet, particles are shifted by a transport velocity (background pressure \
             ρ0c0², its mean along the channel removed over each cross section, so it carries no \
             flow) and densities relax slowly toward the summation density, so the void the \
             plug inflow opens at the walls fills (docs/physics.md, \"Packing\")"
                .into(),
        );
    }
    let q_unit = if case.dim == 2 { "m²/s" } else { "m³/s" };
    let fr = &result.flow_rates;

    // The "analytic" flow rate: exact, an estimate, or conservation of the inflow.
    let q_reference: Option<(f64, String)> = if let Some(r) = &reference {
        Some((r.flow_rate(), format!("analytic ({})", r.label())))
    } else if !case.is_periodic() {
        notes.push(
            "with an inlet, every station should carry the inflow u·A (mass conservation)".into(),
        );
        Some((
            result
                .inflow
                .unwrap_or_else(|| analytic::lubrication(&as_built(case)).0),
            "inflow u·A".into(),
        ))
    } else if case.body_force != 0.0 {
        notes.push(
            "the lubrication estimate treats each segment, in its section as built, as fully \
             developed and ignores the losses at the junctions: an estimate, not an exact \
             reference"
                .into(),
        );
        Some((
            analytic::lubrication(&as_built(case)).0,
            "lubrication estimate".into(),
        ))
    } else {
        None
    };
    let q_tag = match (&reference, &q_reference) {
        (None, Some((_, label))) => format!(" ({label})"),
        _ => String::new(),
    };

    if let Some(b) = result.mass_balance() {
        out.push(Comparison::new(
            "mass balance: entered − left − change of fluid (particles)".to_string(),
            b as f64,
            Some(0.0),
            "",
        ));
    }
    if fr.final_mean.is_some() {
        notes.push(format!(
            "flow rates are the mean over the last {} s of simulated time",
            num(fr.final_window)
        ));
        // With an inlet, how long that window is against the time the
        // channel takes to fill: short windows see the packing breathe.
        if let Some(q) = result.inflow.filter(|q| *q > 0.0) {
            let volume: f64 = case
                .channel
                .segments
                .iter()
                .map(|s| s.length * s.section.area())
                .sum();
            let through = volume / q;
            notes.push(format!(
                "that window is {:.2} flow-through times (fluid volume / inflow = {} s); over windows \
                 short against it the station flow rates scatter by a few percent, as the \
                 particles' packing breathes (docs/physics.md)",
                fr.final_window / through,
                num(through)
            ));
        }
    }
    let last = fr.final_mean.as_ref().or(fr.values.last());
    if let Some(row) = last {
        for (x, q) in fr.stations.iter().zip(row) {
            out.push(Comparison::new(
                format!("flow rate Q at x = {}{q_tag}", length(*x)),
                *q,
                q_reference.as_ref().map(|r| r.0),
                q_unit,
            ));
        }
        if row.len() > 1 {
            let mean = row.iter().sum::<f64>() / row.len() as f64;
            let max = row.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let min = row.iter().cloned().fold(f64::INFINITY, f64::min);
            // Steady incompressible flow carries the same Q through every section.
            out.push(Comparison::new(
                "spread of Q between stations, (max − min)/|mean|",
                (max - min) / mean.abs(),
                Some(0.0),
                "",
            ));
        }
    } else {
        notes.push("no flow rate was measured (no `flowrate` probe or no sample)".into());
    }

    let q_mean = last
        .filter(|r| !r.is_empty())
        .map(|r| r.iter().sum::<f64>() / r.len() as f64);
    if let (Some(q), None, Some((qa, label))) = (q_mean, &reference, &q_reference) {
        if fr.stations.len() > 1 {
            out.push(Comparison::new(
                format!("flow rate Q, mean over stations ({label})"),
                q,
                Some(*qa),
                q_unit,
            ));
        }
    }

    if let Some(r) = &reference {
        let g = case.body_force.abs();
        let nu = case.fluid.viscosity;
        let dh = r.hydraulic_diameter();
        let v_an = r.flow_rate() / r.area();
        if let Some(q) = q_mean {
            let v = q / r.area();
            let f = |v: f64| 2.0 * g * dh / (v * v);
            let re = |v: f64| v.abs() * dh / nu;
            let avg = if fr.stations.len() > 1 {
                ", mean over stations"
            } else {
                ""
            };
            out.push(Comparison::new(
                format!("flow rate Q{avg}"),
                q,
                Some(r.flow_rate()),
                q_unit,
            ));
            out.push(Comparison::new(
                "mean velocity V̄ = Q/A",
                v,
                Some(v_an),
                "m/s",
            ));
            out.push(Comparison::new(
                "Reynolds number Re = V̄·D_h/ν",
                re(v),
                Some(re(v_an)),
                "",
            ));
            out.push(Comparison::new(
                "friction factor f = 2·g·D_h/V̄²",
                f(v),
                Some(f(v_an)),
                "",
            ));
            out.push(Comparison::new("f·Re", f(v) * re(v), Some(r.f_re()), ""));
        }
    }

    for (k, ser) in result.profiles.iter().enumerate() {
        let Some(p) = ser.profiles.last() else {
            notes.push(format!("profile {}: no samples", k + 1));
            continue;
        };
        if p.u.is_empty() {
            continue;
        }
        let at = format!(
            "profile {} (x = {}, along {})",
            k + 1,
            length(ser.x),
            ser.along
        );
        let line = reference.as_ref().and_then(|r| r.line(ser));
        let Some(line) = line else {
            let max = p.u.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            out.push(Comparison::new(format!("u_max, {at}"), max, None, "m/s"));
            continue;
        };
        // Compare like with like: the analytic value at the bin nearest the centre.
        let centre = line.centre();
        let j = (0..p.coord.len())
            .min_by(|&a, &b| {
                (p.coord[a] - centre)
                    .abs()
                    .total_cmp(&(p.coord[b] - centre).abs())
            })
            .unwrap_or(0);
        let u_an_centre = line.u(p.coord[j]);
        if case.dim == 2 {
            let max = p.u.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            out.push(Comparison::new(
                format!("u_max, {at}"),
                max,
                Some(u_an_centre),
                "m/s",
            ));
        } else {
            out.push(Comparison::new(
                format!("centre-line u, {at}"),
                p.u[j],
                Some(u_an_centre),
                "m/s",
            ));
        }
        let scale = line.u(centre).abs();
        let err = p
            .coord
            .iter()
            .zip(&p.u)
            .map(|(&c, &u)| (u - line.u(c)).abs())
            .fold(0.0, f64::max);
        out.push(Comparison::new(
            format!("profile error max|u − u_an|/u_max, {at}"),
            err / scale,
            Some(0.0),
            "",
        ));
    }

    for s in &result.shear {
        let Some((lo, hi)) = s.rate else {
            notes.push(format!(
                "wall shear at x = {}: too few bins near the walls for the fit",
                length(s.x)
            ));
            continue;
        };
        let analytic = reference.as_ref().map(|r| match r {
            Reference::Plates { p, .. } => p.wall_shear_rate().abs(),
            // run.rs measures 3D shear along z through y = (envelope width)/2.
            Reference::Duct { d, y0, .. } => {
                let y = case.envelope().0 / 2.0 - (y0 + d.width / 2.0);
                duct_wall_shear_z(d, y)
            }
        });
        let name = if case.dim == 2 {
            format!(
                "wall shear rate |du/dy| at x = {}, mean of both walls",
                length(s.x)
            )
        } else {
            format!(
                "wall shear rate |du/dz| at x = {}, mean of both z-walls",
                length(s.x)
            )
        };
        out.push(Comparison::new(name, 0.5 * (lo + hi), analytic, "1/s"));
    }

    Analysis {
        comparisons: out,
        notes,
        reference,
        q_reference,
    }
}

/// Measured against analytic values for a finished (or stopped) run.
pub fn comparisons(case: &Case, result: &RunResult) -> Vec<Comparison> {
    analyse(case, result).comparisons
}

fn stopped_because(result: &RunResult) -> String {
    let (t, n) = (num(result.time), result.steps);
    match &result.outcome {
        Outcome::EndTime => format!("it reached the end time, t = {t} s, after {n} steps"),
        Outcome::Steady { tolerance, window } => format!(
            "the flow was steady at t = {t} s (step {n}): every monitored flow rate changed by less than {} (relative) over the last {} s",
            num(*tolerance),
            num(*window)
        ),
        Outcome::Interrupted => format!(
            "it was interrupted ({}) at t = {t} s, step {n}; the outputs hold everything up to then",
            match result.signal.as_deref() {
                Some("SIGINT") | None => "Ctrl-C, SIGINT".to_string(),
                Some(sig) => sig.to_string(),
            }
        ),
        Outcome::BlewUp { message, step, id } => format!(
            "it blew up at step {step} (particle {id}): {message}; the last good state (t = {t} s) is kept"
        ),
        Outcome::DeviceFailed { message, step } => format!(
            "the device failed at step {step}: {message}; the last good state (t = {t} s) is kept"
        ),
    }
}

/// Write `report.json`, `report.md` and the SVG plots into `dir`, with the
/// run's provenance where the caller knows it.
pub fn write_report(
    dir: &Path,
    case: &Case,
    result: &RunResult,
    provenance: Option<&crate::io::provenance::Provenance>,
) -> Result<Report, std::io::Error> {
    std::fs::create_dir_all(dir)?;
    let Analysis {
        comparisons,
        mut notes,
        reference,
        q_reference,
    } = analyse(case, result);

    let final_profiles: Vec<FinalProfile> = result
        .profiles
        .iter()
        .enumerate()
        .filter_map(|(k, ser)| {
            let p = ser.profiles.last()?;
            let line = reference.as_ref().and_then(|r| r.line(ser));
            Some(FinalProfile {
                probe: k + 1,
                x: ser.x,
                along: ser.along.clone(),
                through: ser.through.clone(),
                walls: ser.walls,
                time: ser.times.last().copied().unwrap_or(result.time),
                coord: p.coord.clone(),
                u: p.u.clone(),
                u_analytic: line.map(|l| p.coord.iter().map(|&c| l.u(c)).collect()),
            })
        })
        .collect();
    let fr = &result.flow_rates;
    let final_flow_rates = fr
        .final_mean
        .as_ref()
        .or(fr.values.last())
        .map(|v| FinalFlowRates {
            time: fr.times.last().copied().unwrap_or(result.time),
            stations: fr.stations.clone(),
            values: v.clone(),
        });

    // Plots first, so that the report lists only those written.
    let mut plots = Vec::new();
    for fp in &final_profiles {
        let ser = &result.profiles[fp.probe - 1];
        let name = format!("profile_{}.svg", fp.probe);
        let line = reference.as_ref().and_then(|r| r.line(ser));
        match profile_svg(fp, line.as_ref(), &case.name) {
            Ok(svg) => {
                write_atomic(&dir.join(&name), svg.as_bytes())?;
                plots.push(name);
            }
            Err(e) => notes.push(format!("{name} not drawn: {e}")),
        }
    }
    if !fr.times.is_empty() {
        let name = "flowrate.svg".to_string();
        match flowrate_svg(result, q_reference.as_ref(), case.dim, &case.name) {
            Ok(svg) => {
                write_atomic(&dir.join(&name), svg.as_bytes())?;
                plots.push(name);
            }
            Err(e) => notes.push(format!("{name} not drawn: {e}")),
        }
    }

    let report = Report {
        case: CaseSummary {
            name: case.name.clone(),
            dim: case.dim,
            dp: case.particles.spacing,
            h: case.smoothing_length(),
            particles: result.particles,
            fluid: result.fluid,
            walls: result.walls,
            buffer: result.buffer,
            particles_final: Some(result.particles_final),
            periodic: case.is_periodic(),
            sections: case.channel.segments.iter().map(|s| s.section).collect(),
            body_force: case.body_force,
            viscosity: case.fluid.viscosity,
            wall_model: format!("{:?}", case.physics.wall).to_lowercase(),
            diffusion: case.physics.diffusion,
        },
        outcome: result.outcome.clone(),
        stopped_because: stopped_because(result),
        simulated_time: result.time,
        steps: result.steps,
        last_dt: result.last_dt,
        wall_seconds: result.wall_seconds,
        particle_steps_per_second: result.particle_steps_per_second(),
        backend: result.backend.clone(),
        sound_speed: result.sound_speed,
        sound_reason: result.sound_reason.clone(),
        comparisons,
        notes,
        final_flow_rates,
        final_profiles,
        plots,
        interrupted_by: result.signal.clone(),
        provenance: provenance.cloned(),
    };
    let json = serde_json::to_string_pretty(&report).map_err(std::io::Error::other)?;
    write_atomic(&dir.join("report.json"), json.as_bytes())?;
    write_atomic(&dir.join("report.md"), markdown(&report).as_bytes())?;
    Ok(report)
}

fn markdown(r: &Report) -> String {
    let c = &r.case;
    let mut s = format!("# Report: {}\n\n", c.name);
    let sections: Vec<String> = c.sections.iter().map(|s| section(*s)).collect();
    let _ = writeln!(
        s,
        "{}D, {} segment{} ({}), {}; dp = {} m, h = {} m; {}{}; \
         wall model `{}`, density diffusion {}; body force {} m/s², ν = {} m²/s.\n",
        c.dim,
        c.sections.len(),
        if c.sections.len() == 1 { "" } else { "s" },
        sections.join(", "),
        if c.periodic {
            "periodic"
        } else {
            "inlet/outlet"
        },
        num(c.dp),
        num(c.h),
        crate::io::format::particle_counts(c.particles, c.fluid, c.walls, c.buffer),
        match c.particles_final {
            Some(n) if n != c.particles => format!(" at the start, {n} at the end"),
            _ => String::new(),
        },
        c.wall_model,
        c.diffusion
            .map_or("off".to_string(), |d| format!("δ = {}", num(d))),
        num(c.body_force),
        num(c.viscosity),
    );
    let _ = writeln!(s, "**Stopped because** {}.\n", r.stopped_because);
    s.push_str("## Measured vs analytic\n\n");
    if r.comparisons.is_empty() {
        s.push_str("Nothing was measured.\n\n");
    } else {
        s.push_str("| quantity | measured | analytic | unit | error |\n|---|---:|---:|---|---:|\n");
        for cmp in &r.comparisons {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} |",
                cmp.name.replace('|', "\\|"),
                num(cmp.measured),
                cmp.analytic.map(num).unwrap_or_else(|| "—".into()),
                cmp.unit,
                cmp.rel_error.map(percent).unwrap_or_else(|| "—".into()),
            );
        }
        s.push('\n');
    }
    for n in &r.notes {
        let _ = writeln!(s, "- {n}");
    }
    if !r.notes.is_empty() {
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "## Sound speed\n\nc0 = {} m/s: {}\n",
        num(r.sound_speed),
        r.sound_reason
    );
    if let Some(p) = &r.provenance {
        let _ = writeln!(
            s,
            "## Provenance\n\nchan {}{}; `{}`; {} ({} thread(s) asked for, 0: every core); \
             {} to {} (UTC){}{}.\n",
            p.chan_version,
            p.git_describe
                .as_ref()
                .map(|d| format!(" ({d})"))
                .unwrap_or_default(),
            p.command_line.join(" "),
            p.backend,
            p.threads_requested,
            p.started_utc,
            p.finished_utc,
            match (&p.input, &p.input_copy) {
                (Some(i), Some(c)) => format!("; input {i}, copied as [{c}]({c})"),
                (Some(i), None) => format!("; input {i}"),
                _ => String::new(),
            },
            match p.overrides.as_slice() {
                [] => String::new(),
                o => format!("; overridden with `--set {}`", o.join("` `--set ")),
            }
        );
    }
    let _ = writeln!(
        s,
        "## Performance\n\n{} steps to t = {} s (last dt = {} s) in {} s of wall time on {}: {} particle-steps/s.\n",
        r.steps,
        num(r.simulated_time),
        num(r.last_dt),
        num(r.wall_seconds),
        r.backend,
        num(r.particle_steps_per_second),
    );
    if !r.plots.is_empty() {
        s.push_str("## Plots\n\n");
        for p in &r.plots {
            let _ = writeln!(s, "[{p}]({p})\n\n![{p}]({p})\n");
        }
    }
    s
}

/// A signed percentage; one that rounds to zero shows without a sign.
fn percent(e: f64) -> String {
    if (100.0 * e).abs() < 5e-4 {
        "0.000 %".into()
    } else {
        format!("{:+.3} %", 100.0 * e)
    }
}

fn section(s: Section) -> String {
    match s {
        Section::Gap(h) => format!("gap {}", length(h)),
        Section::Rect { width, height } => format!("{} × {}", length(width), length(height)),
    }
}

fn profile_svg(fp: &FinalProfile, line: Option<&Line>, case: &str) -> PlotResult {
    use plotters::prelude::*;
    let (lo, hi) = match (line, fp.walls) {
        (Some(l), _) => (l.lo, l.hi),
        (None, Some(w)) => w,
        (None, None) => range(fp.coord.iter().copied(), 0.0),
    };
    let curve: Vec<(f64, f64)> = line
        .map(|l| {
            (0..=200)
                .map(|i| {
                    let c = lo + (hi - lo) * i as f64 / 200.0;
                    (c, l.u(c))
                })
                .collect()
        })
        .unwrap_or_default();
    let pts: Vec<(f64, f64)> = fp
        .coord
        .iter()
        .zip(&fp.u)
        .map(|(&c, &u)| (c, u))
        .filter(|(c, u)| c.is_finite() && u.is_finite())
        .collect();
    let ux = exponent(lo.abs().max(hi.abs()));
    let umax = pts
        .iter()
        .chain(&curve)
        .map(|p| p.1.abs())
        .fold(0.0, f64::max);
    let uy = exponent(umax);
    let (sx, sy) = (10f64.powi(-ux), 10f64.powi(-uy));
    let (x0, x1) = (lo * sx, hi * sx);
    let (y0, y1) = range(
        pts.iter().chain(&curve).map(|p| p.1 * sy).chain([0.0]),
        0.08,
    );

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let title = format!(
            "{case}: u along {} at x = {}{}, t = {} s",
            fp.along,
            length(fp.x),
            fp.through
                .as_ref()
                .map(|(a, v)| format!(", {a} = {}", length(*v)))
                .unwrap_or_default(),
            num(fp.time)
        );
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        linear_mesh(
            &mut chart,
            &axis_label(&fp.along, ux, "m"),
            &axis_label("u", uy, "m/s"),
        )?;
        if !curve.is_empty() {
            chart
                .draw_series(LineSeries::new(
                    curve.iter().map(|&(c, u)| (c * sx, u * sy)),
                    RED.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label("analytic")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
        }
        chart
            .draw_series(
                pts.iter()
                    .map(|&(c, u)| Circle::new((c * sx, u * sy), 3, BLUE.filled())),
            )
            .map_err(|e| e.to_string())?
            .label("measured (final average)")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, BLUE.filled()));
        legend(&mut chart, SeriesLabelPosition::LowerMiddle)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

fn flowrate_svg(
    result: &RunResult,
    q_ref: Option<&(f64, String)>,
    dim: usize,
    case: &str,
) -> PlotResult {
    use plotters::prelude::*;
    let fr = &result.flow_rates;
    let t_hi = fr
        .times
        .iter()
        .copied()
        .filter(|t| t.is_finite())
        .fold(0.0, f64::max);
    let t_hi = if t_hi > 0.0 { t_hi } else { 1.0 };
    let qs = fr
        .values
        .iter()
        .flatten()
        .copied()
        .chain(q_ref.map(|r| r.0));
    let qmax = qs
        .clone()
        .filter(|v| v.is_finite())
        .map(f64::abs)
        .fold(0.0, f64::max);
    let uy = exponent(qmax);
    let sy = 10f64.powi(-uy);
    let (y0, y1) = range(qs.map(|q| q * sy).chain([0.0]), 0.08);
    let unit = if dim == 2 { "m²/s" } else { "m³/s" };

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{case}: flow rate vs time"), ("sans-serif", 18))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_hi, y0..y1)
            .map_err(|e| e.to_string())?;
        linear_mesh(&mut chart, "t (s)", &axis_label("Q", uy, unit))?;
        if let Some((q, label)) = q_ref {
            if q.is_finite() {
                let style = BLACK.stroke_width(1);
                chart
                    .draw_series(DashedLineSeries::new(
                        [(0.0, q * sy), (t_hi, q * sy)],
                        8,
                        5,
                        style,
                    ))
                    .map_err(|e| e.to_string())?
                    .label(label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            }
        }
        for (s, x) in fr.stations.iter().enumerate() {
            // Distinct on white; Palette99's third is a pale yellow.
            const COLOURS: [RGBColor; 6] = [
                RGBColor(31, 119, 180),
                RGBColor(214, 39, 40),
                RGBColor(44, 160, 44),
                RGBColor(255, 127, 14),
                RGBColor(148, 103, 189),
                RGBColor(140, 86, 75),
            ];
            let color = if s < COLOURS.len() {
                COLOURS[s].to_rgba()
            } else {
                Palette99::pick(s).to_rgba()
            };
            let pts: Vec<(f64, f64)> = fr
                .times
                .iter()
                .zip(&fr.values)
                .filter_map(|(t, row)| Some((*t, row.get(s)? * sy)))
                .filter(|(t, q)| t.is_finite() && q.is_finite())
                .collect();
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(format!("x = {}", length(*x)))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 2, color.filled())))
                .map_err(|e| e.to_string())?;
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}
