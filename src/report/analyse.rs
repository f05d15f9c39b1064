//! The comparisons of a run with its references, stage by stage: the
//! references (exact, lubrication estimate, or inflow), the mass balance,
//! the station flow rates, the exact flow quantities (V̄, Re, f, f·Re), the
//! profiles against the analytic ones, and the wall shear. The references
//! describe the sections as built, asked of geometry.

use super::model::Comparison;
use super::reference::{duct_wall_shear_z, reference, Reference};
use crate::analytic;
use crate::case::Case;
use crate::geometry::Domain;
use crate::io::format::mm as length;
use crate::io::format::num;
use crate::run::RunResult;

/// What [`analyse`] finds: the comparisons and notes of the report, and the
/// references its plots draw.
pub(super) struct Analysis {
    pub(super) comparisons: Vec<Comparison>,
    pub(super) notes: Vec<String>,
    pub(super) reference: Option<Reference>,
    /// The "analytic" Q of the flow-rate plot and its label.
    pub(super) q_reference: Option<(f64, String)>,
}

/// The comparisons and notes as the stages add them.
#[derive(Default)]
struct Findings {
    comparisons: Vec<Comparison>,
    notes: Vec<String>,
}

impl Findings {
    fn compare(
        &mut self,
        name: impl Into<String>,
        measured: f64,
        analytic: Option<f64>,
        unit: &str,
    ) {
        self.comparisons
            .push(Comparison::new(name, measured, analytic, unit));
    }
    /// A time mean, with its standard deviation over the window where known.
    fn compare_mean(
        &mut self,
        name: impl Into<String>,
        (measured, std): (f64, Option<f64>),
        analytic: Option<f64>,
        unit: &str,
    ) {
        self.comparisons.push(Comparison {
            std,
            ..Comparison::new(name, measured, analytic, unit)
        });
    }
}

pub(super) fn analyse(case: &Case, result: &RunResult) -> Analysis {
    let mut found = Findings::default();
    // The domain as built: the case ran, so its plan succeeds; should it
    // not, the references that need the built sections are left out.
    let domain = match crate::geometry::plan(case) {
        Ok(plan) => Some(plan.domain),
        Err(e) => {
            found
                .notes
                .push(format!("no reference for the sections as built: {e}"));
            None
        }
    };
    let reference = domain
        .as_ref()
        .and_then(|d| reference(case, d, result, &mut found.notes));
    packing_note(case, result, &mut found.notes);
    let q_reference = flow_rate_reference(
        case,
        domain.as_ref(),
        result,
        reference.as_ref(),
        &mut found.notes,
    );
    mass_balance(result, &mut found);
    let q_mean = station_flow_rates(
        case,
        result,
        reference.as_ref(),
        q_reference.as_ref(),
        &mut found,
    );
    if let Some(r) = &reference {
        if let Some(q) = q_mean {
            exact_flow(case, r, q, result.flow_rates.stations.len(), &mut found);
        }
    }
    profiles(case, result, reference.as_ref(), &mut found);
    wall_shear(case, result, reference.as_ref(), &mut found);
    Analysis {
        comparisons: found.comparisons,
        notes: found.notes,
        reference,
        q_reference,
    }
}

fn flow_rate_unit(case: &Case) -> &'static str {
    if case.dim == 2 {
        "m²/s"
    } else {
        "m³/s"
    }
}

/// The first words of the packing's note and of its collapse warning: the
/// validation page finds them in a report by these.
pub fn packing_note_head() -> String {
    format!("packing ({}): ", crate::run::packing::CSV)
}
pub const COLLAPSE_NOTE: &str = "warning: the packing collapsed: ";

/// How the particles are kept packed, and how well that held.
fn packing_note(case: &Case, result: &RunResult, notes: &mut Vec<String>) {
    // Params::new turns the shifting on exactly where `relaxes_density` says.
    if case.relaxes_density() {
        notes.push(
            "particles are shifted by a transport velocity (background pressure ρ0c0², its mean \
             along the channel removed over each cross section, so it carries no flow) and \
             densities relax slowly toward the summation density, so voids fill \
             (docs/physics.md, \"Packing\")"
                .into(),
        );
    }
    let (Some(end), Some(worst)) = (
        result.packing.last(),
        crate::run::packing::closest(&result.packing),
    ) else {
        return;
    };
    notes.push(format!(
        "{}at the end the closest fluid pair {}, and {:.2}% of the fluid particles \
         have a neighbour closer than {} dp; the closest over the run, {:.2} dp, at t = {} s",
        packing_note_head(),
        end.closest_text(),
        100.0 * end.close_fraction,
        crate::run::packing::CLOSE,
        worst.closest,
        num(worst.time),
    ));
    if let Some(first) = result
        .packing
        .iter()
        .find(|p| p.closest < crate::run::packing::COLLAPSED)
    {
        notes.push(format!(
            "{COLLAPSE_NOTE}by t = {} s two fluid particles were {}; particles \
             clump there and what the run measured after that is not to be trusted \
             (docs/physics.md, \"Packing\")",
            num(first.time),
            first.closest_text(),
        ));
    }
}

/// The "analytic" flow rate and its label: exact, conservation of the
/// inflow, or the lubrication estimate of the sections as built.
fn flow_rate_reference(
    case: &Case,
    domain: Option<&Domain>,
    result: &RunResult,
    reference: Option<&Reference>,
    notes: &mut Vec<String>,
) -> Option<(f64, String)> {
    let lubrication = || domain.map(|d| analytic::lubrication(&d.as_built(case)).0);
    if let Some(r) = reference {
        Some((r.flow_rate(), format!("analytic ({})", r.label())))
    } else if !case.is_periodic() {
        notes.push(
            "with an inlet, every station should carry the inflow u·A (mass conservation)".into(),
        );
        Some((result.inflow.or_else(lubrication)?, "inflow u·A".into()))
    } else if case.body_force != 0.0 {
        notes.push(
            "the lubrication estimate treats each segment, in its section as built, as fully \
             developed and ignores the losses at the junctions: an estimate, not an exact \
             reference"
                .into(),
        );
        Some((lubrication()?, "lubrication estimate".into()))
    } else {
        None
    }
}

/// With an inlet: particles entered − left − change of fluid, which is 0.
fn mass_balance(result: &RunResult, found: &mut Findings) {
    if let Some(b) = result.mass_balance() {
        found.compare(
            "mass balance: entered − left − change of fluid (particles)".to_string(),
            b as f64,
            Some(0.0),
            "",
        );
    }
}

/// The last averaged flow rate at each station against the reference, and
/// their spread; returns their mean.
fn station_flow_rates(
    case: &Case,
    result: &RunResult,
    reference: Option<&Reference>,
    q_reference: Option<&(f64, String)>,
    found: &mut Findings,
) -> Option<f64> {
    let fr = &result.flow_rates;
    let q_unit = flow_rate_unit(case);
    let q_tag = match (reference, q_reference) {
        (None, Some((_, label))) => format!(" ({label})"),
        _ => String::new(),
    };
    if fr.final_mean.is_some() {
        window_notes(case, result, &mut found.notes);
    }
    let last = fr.final_mean.as_ref().or(fr.values.last());
    let spread = fr.final_mean.as_ref().and(fr.final_std.as_ref());
    if let Some(row) = last {
        for (k, (x, q)) in fr.stations.iter().zip(row).enumerate() {
            found.compare_mean(
                format!("flow rate Q at x = {}{q_tag}", length(*x)),
                (*q, spread.map(|s| s[k])),
                q_reference.map(|r| r.0),
                q_unit,
            );
        }
        if row.len() > 1 {
            let mean = row.iter().sum::<f64>() / row.len() as f64;
            let max = row.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let min = row.iter().cloned().fold(f64::INFINITY, f64::min);
            // Steady incompressible flow carries the same Q through every section.
            found.compare(
                "spread of Q between stations, (max − min)/|mean|",
                (max - min) / mean.abs(),
                Some(0.0),
                "",
            );
        }
    } else {
        found
            .notes
            .push("no flow rate was measured (no `flowrate` probe or no sample)".into());
    }
    let q_mean = last
        .filter(|r| !r.is_empty())
        .map(|r| r.iter().sum::<f64>() / r.len() as f64);
    if let (Some(q), None, Some((qa, label))) = (q_mean, reference, q_reference) {
        if fr.stations.len() > 1 {
            found.compare(
                format!("flow rate Q, mean over stations ({label})"),
                q,
                Some(*qa),
                q_unit,
            );
        }
    }
    q_mean
}

/// The averaging window of the flow rates and, with an inlet, its length
/// against the time the channel takes to fill: short windows see the
/// packing breathe.
fn window_notes(case: &Case, result: &RunResult, notes: &mut Vec<String>) {
    let fr = &result.flow_rates;
    notes.push(format!(
        "flow rates are the time mean over the last {} s of simulated time, ± the standard \
         deviation of their tenth-of-an-output-interval means over it",
        num(fr.final_window)
    ));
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

/// Against an exact reference: the mean flow rate `q` over `stations`, and
/// the mean velocity, Reynolds number, friction factor and f·Re from it.
fn exact_flow(case: &Case, r: &Reference, q: f64, stations: usize, found: &mut Findings) {
    let q_unit = flow_rate_unit(case);
    let g = case.body_force.abs();
    let nu = case.fluid.viscosity;
    let dh = r.hydraulic_diameter();
    let v_an = r.flow_rate() / r.area();
    let v = q / r.area();
    let f = |v: f64| 2.0 * g * dh / (v * v);
    let re = |v: f64| v.abs() * dh / nu;
    let avg = if stations > 1 {
        ", mean over stations"
    } else {
        ""
    };
    found.compare(format!("flow rate Q{avg}"), q, Some(r.flow_rate()), q_unit);
    found.compare("mean velocity V̄ = Q/A", v, Some(v_an), "m/s");
    found.compare("Reynolds number Re = V̄·D_h/ν", re(v), Some(re(v_an)), "");
    found.compare("friction factor f = 2·g·D_h/V̄²", f(v), Some(f(v_an)), "");
    found.compare("f·Re", f(v) * re(v), Some(r.f_re()), "");
}

/// Each probe's last profile: in 2D its peak u against the analytic one at
/// the bin nearest the centre, in 3D the centre-line u once per point
/// (below); and the largest deviation over the line; only the peak where
/// the line has no reference.
fn profiles(case: &Case, result: &RunResult, reference: Option<&Reference>, found: &mut Findings) {
    // 3D: per point of the section (x, y, z) the probes' centre values from
    // the fit, measured and analytic, and how many probes gave them.
    let mut centres: Vec<([f64; 3], f64, f64, usize)> = Vec::new();
    for (k, ser) in result.profiles.iter().enumerate() {
        let Some(p) = ser.profiles.last() else {
            found.notes.push(format!("profile {}: no samples", k + 1));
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
        let line = reference.and_then(|r| r.line(ser));
        let Some(line) = line else {
            let max = p.u.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            found.compare(format!("u_max, {at}"), max, None, "m/s");
            continue;
        };
        let centre = line.centre();
        if case.dim == 2 {
            // Compare like with like: the analytic value at the bin nearest the centre.
            let j = nearest_bin(&p.coord, centre);
            let max = p.u.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            found.compare(format!("u_max, {at}"), max, Some(line.u(p.coord[j])), "m/s");
        } else {
            let u_an: Vec<f64> = p.coord.iter().map(|&c| line.u(c)).collect();
            let half = 0.25 * (line.hi - line.lo);
            if let (Some(m), Some(a)) = (
                centre_value(&p.coord, &p.u, centre, half),
                centre_value(&p.coord, &u_an, centre, half),
            ) {
                let point = [ser.x, line.point_y(), line.point_z()];
                let near = |q: &[f64; 3]| (0..3).all(|c| (q[c] - point[c]).abs() < 1e-9);
                match centres.iter_mut().find(|c| near(&c.0)) {
                    Some(c) => {
                        c.1 += m;
                        c.2 += a;
                        c.3 += 1;
                    }
                    None => centres.push((point, m, a, 1)),
                }
            }
        }
        let scale = line.u(centre).abs();
        let err = p
            .coord
            .iter()
            .zip(&p.u)
            .map(|(&c, &u)| (u - line.u(c)).abs())
            .fold(0.0, f64::max);
        found.compare(
            format!("profile error max|u − u_an|/u_max, {at}"),
            err / scale,
            Some(0.0),
            "",
        );
    }
    for (x, m, a, n) in centres {
        found.compare(
            format!(
                "centre-line u at x = {}, y = {}, z = {} (quadratic fit over the central half, \
                 {n} profile(s))",
                length(x[0]),
                length(x[1]),
                length(x[2])
            ),
            m / n as f64,
            Some(a / n as f64),
            "m/s",
        );
    }
}

/// The index of the bin nearest `centre` (0 for no bins).
fn nearest_bin(coord: &[f64], centre: f64) -> usize {
    (0..coord.len())
        .min_by(|&a, &b| {
            (coord[a] - centre)
                .abs()
                .total_cmp(&(coord[b] - centre).abs())
        })
        .unwrap_or(0)
}

/// The value at `centre` of the least-squares quadratic through the bins
/// within `half` of it: the centre-line value one measurement gives,
/// whichever way the line crosses the section (the bin next to the centre
/// gives a rectangular duct different errors along y and z). The analytic
/// profile goes through the same fit, so the fit's own bias cancels. None
/// with fewer than 3 bins there; then the bin nearest the centre.
fn centre_value(coord: &[f64], u: &[f64], centre: f64, half: f64) -> Option<f64> {
    let near: Vec<(f64, f64)> = coord
        .iter()
        .zip(u)
        .map(|(&c, &v)| (c - centre, v))
        .filter(|(s, v)| s.abs() <= half && v.is_finite())
        .collect();
    if near.len() < 3 {
        return u.get(nearest_bin(coord, centre)).copied();
    }
    // Normal equations in s/half (well scaled) for u = a + b·t + c·t².
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut r = nalgebra::Vector3::<f64>::zeros();
    for &(s, v) in &near {
        let t = s / half;
        let basis = nalgebra::Vector3::new(1.0, t, t * t);
        m += basis * basis.transpose();
        r += basis * v;
    }
    m.lu().solve(&r).map(|c| c[0])
}

/// The wall shear rate at each station, mean of both walls, against the
/// exact one where there is one.
fn wall_shear(
    case: &Case,
    result: &RunResult,
    reference: Option<&Reference>,
    found: &mut Findings,
) {
    for s in &result.shear {
        let Some((lo, hi)) = s.rate else {
            found.notes.push(format!(
                "wall shear at x = {}: too few bins near the walls for the fit",
                length(s.x)
            ));
            continue;
        };
        let analytic = reference.map(|r| match r {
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
        found.compare(name, 0.5 * (lo + hi), analytic, "1/s");
    }
}
