//! What compile and run would refuse, refused by the checker first, so that
//! a case `chan check` passes is one that builds and runs: the geometry's
//! own predicates ([`geometry::plan`], [`geometry::runnable`], the same
//! functions compile and run call), positions f64 can resolve, and the size
//! and cost of the run ([`estimate`]). A sweep is checked point by point,
//! each as the case it is, with what only a point has pointed at its value.

use super::spans::ItemSpans;
use super::{plausible, Checker};
use crate::case::{Case, Probe, Span};
use crate::estimate::{self, StepLimit};
use crate::geometry::{self, At, GeometryError};
use crate::io::format::{num, sig};
use crate::lang::diagnostic::Diagnostic;

/// Where a geometry error points.
fn geometry_error_at(spans: &ItemSpans, case: &Case, e: &GeometryError) -> Span {
    let pick = |v: &[Span], i: usize| v.get(i).copied();
    match e.at {
        At::Spacing => Some(spans.spacing),
        At::Segment(i) => pick(&spans.segments, i),
        At::Length(i) => pick(&spans.lengths, i),
        At::Section(i) => pick(&spans.sections, i),
        At::Probe(i) => case.output.probes.get(i).map(|p| match p {
            Probe::Profile { span, .. }
            | Probe::FlowRate { span, .. }
            | Probe::WallShear { span, .. } => *span,
        }),
        At::Case => None,
    }
    .or(e.span)
    .unwrap_or(spans.channel)
}
/// f64 must resolve particle positions to this fraction of dp.
const RESOLUTION: f64 = 1e-6;

impl Checker {
    /// The checks of this module for a case that checked clean otherwise,
    /// read from `source`.
    pub(super) fn feasible(&mut self, case: &Case, source: &str) {
        let spans = &self.spans;
        let base = runs(case, spans);
        let Some(sweep) = &case.sweep else {
            self.diagnostics.extend(base);
            return;
        };
        // The sweep's points are what runs, not the case as written: a point
        // that fails says so at its value; what the case as written has in
        // common with a point is said once, where the case says it.
        let name = sweep.param.name();
        let same = |a: &Diagnostic, b: &Diagnostic| a.code == b.code && a.message == b.message;
        let mut shared = vec![false; base.len()];
        let mut own = Vec::new();
        for (k, &v) in sweep.values.iter().enumerate() {
            let pc = crate::geometry::sweep_point(case, sweep.param, v).0;
            let at = spans.sweep.get(k).copied().unwrap_or(spans.dimensions);
            let written = source.get(at.0..at.1).unwrap_or("").to_string();
            let mut point = Checker {
                spans: spans.clone(),
                ..Checker::default()
            };
            point.cross_checks(&pc);
            let mut found = point.diagnostics;
            found.extend(plausible::check(&pc, spans));
            found.extend(runs(&pc, spans));
            for d in found {
                if let Some(i) = base.iter().position(|b| same(b, &d)) {
                    shared[i] = true;
                } else if !self.diagnostics.iter().any(|b| same(b, &d)) {
                    own.push(at_point(d, k, name, &written, at));
                }
            }
        }
        self.diagnostics.extend(
            base.into_iter()
                .zip(shared)
                .filter(|(_, s)| *s)
                .map(|(d, _)| d),
        );
        self.diagnostics.extend(own);
    }
}

/// A diagnostic of sweep point k, moved to the swept value; where it
/// pointed before becomes a secondary span.
fn at_point(mut d: Diagnostic, k: usize, name: &str, written: &str, at: Span) -> Diagnostic {
    d.message = format!("sweep point {} ({name} = {written}): {}", k + 1, d.message);
    if d.span != at {
        let label = std::mem::replace(&mut d.label, format!("with {name} = {written}"));
        d.related.push((d.span, label));
    }
    d.span = at;
    d
}

/// Everything a run of this case needs that the values alone do not show.
fn runs(case: &Case, spans: &ItemSpans) -> Vec<Diagnostic> {
    if let Some(d) = resolution(case, spans) {
        return vec![d];
    }
    let plan = match geometry::plan(case) {
        Ok(p) => p,
        Err(e) => return vec![geometry_error(case, spans, &e, "cannot be built")],
    };
    if let Err(e) = geometry::runnable(case) {
        return vec![geometry_error(case, spans, &e, "cannot be run")];
    }
    cost(case, spans, &estimate::estimate(case, &plan))
}

fn geometry_error(case: &Case, spans: &ItemSpans, e: &GeometryError, label: &str) -> Diagnostic {
    Diagnostic::error(
        "chan::geometry",
        e.message.clone(),
        geometry_error_at(spans, case, e),
    )
    .label(label)
    .help(e.help.clone())
}

/// Particle positions must be resolved by f64 to [`RESOLUTION`] dp: far
/// from x = 0 neighbouring lattice columns fall on one number (at `start
/// 1e12 m` 102 columns land on 33 positions) and the periodic length
/// collapses to zero.
fn resolution(case: &Case, spans: &ItemSpans) -> Option<Diagnostic> {
    let dp = case.particles.spacing;
    let buffers = match &case.x_boundary {
        crate::case::XBoundary::InletOutlet { inlet, outlet } => {
            (inlet.buffer_layers.max(outlet.buffer_layers) + 1) as f64 * dp
        }
        crate::case::XBoundary::Periodic => dp,
    };
    let far = case
        .channel
        .start
        .abs()
        .max(case.x_end().abs())
        .max(case.envelope().0.max(case.envelope().1))
        + buffers;
    let step = far * f64::EPSILON;
    if step.is_finite() && step <= RESOLUTION * dp {
        return None;
    }
    let limit = RESOLUTION * dp / f64::EPSILON;
    Some(
        Diagnostic::error(
            "chan::unresolved_positions",
            format!(
                "at |x| = {} m, floating point resolves positions only to {} m = {} dp; \
                 particles {} dp apart need every |x| below {} m",
                num(far),
                num(step),
                sig(step / dp, 3),
                num(RESOLUTION),
                sig(limit, 3)
            ),
            spans.start.unwrap_or(spans.channel),
        )
        .label("too far from x = 0 for this spacing")
        .help(format!(
            "start the channel near x = 0, e.g. `start 0 mm` (the channel is {} long; every |x| must stay below {} m)",
            crate::io::format::mm(case.length()),
            sig(limit, 3)
        )),
    )
}

/// Memory, steps and frames.
fn cost(case: &Case, spans: &ItemSpans, e: &estimate::Estimate) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    let memory = estimate::machine_memory();
    let total = e.particles.total() as f64;
    let dim = case.dim as f64;
    // The spacing at which the run would take `share` of `limit`.
    let fit = |limit: f64, share: f64| {
        let dp = case.particles.spacing * (e.bytes / (share * limit)).powf(1.0 / dim);
        format!(
            "use a spacing of at least {} m (the count scales as dp^-{}), or a shorter channel",
            sig(dp * 1.01, 3),
            case.dim
        )
    };
    let need = format!(
        "{} particles need about {} of memory to run ({} B each on the CPU)",
        num(total),
        estimate::bytes(e.bytes),
        sig(e.bytes / total.max(1.0), 3)
    );
    if e.bytes > memory.total as f64 {
        out.push(
            Diagnostic::error(
                "chan::too_big",
                format!(
                    "{need}; {} has {} in all",
                    memory.source,
                    estimate::bytes(memory.total as f64)
                ),
                spans.spacing,
            )
            .label("too fine for this machine")
            .help(fit(memory.total as f64, 0.8)),
        );
    } else if e.bytes > memory.available as f64 {
        out.push(
            Diagnostic::warning(
                "chan::too_big",
                format!(
                    "{need}; {} has {} available now ({} in all)",
                    memory.source,
                    estimate::bytes(memory.available as f64),
                    estimate::bytes(memory.total as f64)
                ),
                spans.spacing,
            )
            .label("more than is free")
            .help(fit(memory.available as f64, 0.8)),
        );
    }
    // Where the sound speed or the force sets the step, so many steps are
    // an error of plausible.rs (`chan::too_many_steps`) at the value to
    // change; where the viscous limit sets it, a warning here.
    if e.steps > estimate::MANY_STEPS && e.limit == StepLimit::Viscous {
        out.push(
            Diagnostic::warning(
                "chan::many_steps",
                format!(
                    "about {} time steps to t = {} s (dt ≈ {} s)",
                    sig(e.steps, 3),
                    num(case.time.end),
                    sig(e.dt, 3)
                ),
                spans.end,
            )
            .label(format!("{} steps", sig(e.steps, 3)))
            .help("the step is set by the viscous limit 0.125 h²/ν, which scales as dp²: a coarser spacing or a shorter end time shortens the run"),
        );
    }
    if let Some(frames) = e.frames.filter(|&f| f > estimate::MANY_FRAMES) {
        let every = case.time.end / 100.0;
        out.push(
            Diagnostic::warning(
                "chan::many_frames",
                format!(
                    "{} VTK frames of {} particles each to t = {} s",
                    num(frames),
                    num(total),
                    num(case.time.end)
                ),
                spans.vtk_item.unwrap_or(spans.end),
            )
            .label(format!("{} frames", num(frames)))
            .help(format!(
                "write `vtk every {} s` for 100 frames, or `vtk off`",
                num(every)
            )),
        );
    }
    out
}
