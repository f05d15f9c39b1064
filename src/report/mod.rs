//! The report of a run: measured values against the analytic references
//! (`report.json`, `report.md`) and SVG plots of the final profiles and of
//! the flow rate over time.
//!
//! Analytic comparisons are made only where a reference is exact: a single
//! periodic segment driven by the body force (plane Poiseuille flow in 2D,
//! eqs. 15a/15b in 3D). A periodic channel of several segments is compared
//! with the lubrication estimate, an inlet/outlet one with the inflow.
//! The references use the sections as built, as geometry reports them
//! ([`crate::geometry::Domain::section`]), since that is the channel that
//! was simulated.
//!
//! [`model`] holds `report.json`'s types, `analyse` the comparisons stage
//! by stage, `reference` the exact references, `markdown` and `svg` the
//! outputs.

mod analyse;
pub use analyse::{packing_note_head, COLLAPSE_NOTE};
mod markdown;
pub mod model;
pub mod plot;
mod reference;
mod svg;

pub use model::{CaseSummary, Comparison, FinalFlowRates, FinalProfile, Report};

use crate::case::Case;
use crate::io::atomic::write_atomic;
use crate::io::format::num;
use crate::run::{Outcome, RunResult};
use analyse::{analyse, Analysis};
use std::path::Path;

/// Measured against analytic values for a finished (or stopped) run.
pub fn comparisons(case: &Case, result: &RunResult) -> Vec<Comparison> {
    analyse(case, result).comparisons
}

fn stopped_because(result: &RunResult) -> String {
    let (t, n) = (num(result.time), result.steps);
    match &result.outcome {
        Outcome::EndTime => format!("it reached the end time, t = {t} s, after {n} steps"),
        Outcome::Steady { tolerance, window } => format!(
            "the flow was steady at t = {t} s (step {n}): every monitored flow rate's mean over {w} s windows agreed within {} (relative) with the window before, at every check over the last {w} s",
            num(*tolerance),
            w = num(*window)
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
            std: fr.final_mean.as_ref().and(fr.final_std.clone()),
            window: fr.final_window,
            filter: crate::run::probes::flow_filter(),
        });

    // Plots first, so that the report lists only those written.
    let mut plots = Vec::new();
    for fp in &final_profiles {
        let ser = &result.profiles[fp.probe - 1];
        let name = format!("profile_{}.svg", fp.probe);
        let line = reference.as_ref().and_then(|r| r.line(ser));
        match svg::profile_svg(fp, line.as_ref(), &case.name) {
            Ok(svg) => {
                write_atomic(&dir.join(&name), svg.as_bytes())?;
                plots.push(name);
            }
            Err(e) => notes.push(format!("{name} not drawn: {e}")),
        }
    }
    if !fr.times.is_empty() {
        let name = "flowrate.svg".to_string();
        match svg::flowrate_svg(result, q_reference.as_ref(), case.dim, &case.name) {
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
            initial: case.initial.describe(),
            shifting: Some(case.relaxes_density()),
            viscous_term: Some(case.physics.viscosity.words()),
            pressure_term: Some(case.physics.pressure.words().to_string()),
            continuity_term: Some(case.physics.continuity.words().to_string()),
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
    write_atomic(
        &dir.join("report.md"),
        markdown::markdown(&report).as_bytes(),
    )?;
    Ok(report)
}
