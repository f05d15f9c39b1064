//! Checks across blocks, on the case the blocks made: its resolution (particles
//! across the narrowest section), wall layers against the kernel support,
//! and what drives the flow. They run again for each point of a sweep
//! (feasible.rs), so they read only the case and the item spans.

use super::blocks::MAX_WALL_LAYERS;
use super::plausible::DEFAULT_SMOOTHING;
use super::Checker;
use crate::case::{Case, Initial, SweepParam};
use crate::io::format::{num, sig};
use crate::lang::diagnostic::Diagnostic;

impl Checker {
    /// Checks across items: resolution, wall layers, what drives the flow.
    pub(super) fn cross_checks(&mut self, case: &Case) {
        self.resolution(case);
        self.wall_layers(case);
        self.driving_force(case);
    }

    /// At least 10 particles across the narrowest section (20 for errors
    /// below a few percent).
    fn resolution(&mut self, case: &Case) {
        let dp = case.particles.spacing;
        let (i, seg) = case
            .channel
            .segments
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.section.narrowest().total_cmp(&b.1.section.narrowest()))
            .unwrap();
        let section = self.spans.sections[i];
        let n = case.particles_across();
        let want = |k: f64| k * dp * 1e3;
        if n < 10 {
            self.report(
                Diagnostic::error(
                    "chan::too_coarse",
                    format!(
                        "only {n} particles across segment `{}`; at least 10 are needed",
                        seg.name
                    ),
                    section,
                )
                .label(format!("{n} particles across"))
                .help(format!(
                    "make the spacing at most {:.4e} m (10 across), better {:.4e} m (20 across); or widen this section to {:.4} mm",
                    seg.section.narrowest() / 10.0,
                    seg.section.narrowest() / 20.0,
                    want(10.0)
                )),
            );
        } else if n < 20 {
            // The error chan measured at this resolution, and at 20 across.
            let (here, there) = match crate::accuracy::expected(case) {
                Some((e, study)) => (
                    format!(
                        "expect the flow rate about {:+.1}% off (chan's {} at {n} across)",
                        100.0 * e,
                        study.what
                    ),
                    format!(" (about {:+.1}%)", 100.0 * study.at(20.0)),
                ),
                None => (
                    "expect errors of several percent".to_string(),
                    String::new(),
                ),
            };
            self.report(
                Diagnostic::warning(
                    "chan::coarse",
                    format!("only {n} particles across segment `{}`: {here}", seg.name),
                    section,
                )
                .label(format!("{n} particles across"))
                .help(format!(
                    "a spacing of {:.4e} m gives 20 across{there}",
                    seg.section.narrowest() / 20.0
                )),
            );
        }
    }

    /// Enough wall layers to cover the kernel support 2h.
    fn wall_layers(&mut self, case: &Case) {
        let dp = case.particles.spacing;
        let needed = case.wall_layers_needed();
        if case.channel.wall_layers < needed {
            let h = case.smoothing_length();
            self.report(
                Diagnostic::error(
                    "chan::too_few_wall_layers",
                    format!(
                        "{} wall layers do not cover the kernel support: {needed} are needed",
                        case.channel.wall_layers
                    ),
                    self.spans.walls,
                )
                .label(format!(
                    "layers·dp = {:.3} dp < 2h = {:.3} dp",
                    case.channel.wall_layers as f64,
                    2.0 * h / dp
                ))
                .help(if needed > MAX_WALL_LAYERS {
                    // No `walls` line can be written: say what smoothing fits.
                    let root = (case.dim as f64).sqrt();
                    format!(
                        "no wall thickness can cover it: at most {MAX_WALL_LAYERS} layers are allowed, which cover smoothing ≤ {}; with `walls {} layers`, write `smoothing {}` or less (the usual is {})",
                        sig(MAX_WALL_LAYERS as f64 / (2.0 * root), 3),
                        case.channel.wall_layers,
                        sig(case.channel.wall_layers as f64 / (2.0 * root), 3),
                        num(DEFAULT_SMOOTHING)
                    )
                } else {
                    format!("write `walls {needed} layers`")
                }),
            );
        }
    }

    /// A periodic case is driven by its body force alone.
    fn driving_force(&mut self, case: &Case) {
        if case.is_periodic() && case.body_force == 0.0 {
            self.report(
                Diagnostic::warning(
                    "chan::no_driving_force",
                    "a periodic case without a body force has nothing to drive the flow",
                    self.spans.dimensions,
                )
                .label("the fluid will stay at rest")
                .help("add e.g. `force 0.001 m/s2`"),
            );
        }
    }

    /// An inlet/outlet case needs density diffusion (the case runs without
    /// it, so this is a warning).
    pub(super) fn inflow_without_diffusion(&mut self, case: &Case) {
        if let (Some(at), None) = (self.spans.inlet, case.physics.diffusion) {
            self.report(
                Diagnostic::warning(
                    "chan::no_diffusion",
                    "an inlet/outlet case without density diffusion: odd-even pressure noise grows from the outlet",
                    at,
                )
                .label("no `diffusion` in `physics`")
                .help("add `diffusion 0.1` to `physics { ... }` (docs/physics.md, \"Density diffusion\")"),
            );
        }
    }

    /// A force or inflow sweep that does not start at rest chains its points
    /// only when the case writes frames (`Case::points_chain`); without
    /// them each point starts on its own, which a user asking for a
    /// developed or warm start most likely did not mean (unless the sweep
    /// says `independent`).
    pub(super) fn sweep_without_frames(&mut self, case: &Case) {
        let (Some(sw), Some(&at)) = (&case.sweep, self.spans.sweep.first()) else {
            return;
        };
        let drive = matches!(sw.param, SweepParam::Force | SweepParam::Velocity);
        if !drive || sw.independent || case.initial == Initial::Rest || case.points_chain(sw) {
            return;
        }
        self.report(
            Diagnostic::warning(
                "chan::sweep_unchained",
                "the sweep's points run side by side, each from its own start: a chain from one point to the next needs frames",
                at,
            )
            .label("no `vtk every` in `output`")
            .help("add `vtk every <interval>` to `output { ... }` (an interval past `end` writes the start and the end only), so that each point starts from the one before, scaled"),
        );
    }
}
