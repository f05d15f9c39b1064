//! `output "<dir>"? { vtk every <interval>|off  profile ...  flowrate ...
//! shear ... }`: where the run writes, and the probes it samples.

use super::ItemsSeen;
use crate::case::{Axis, Case, Probe, Span};
use crate::io::format::num;
use crate::lang::check::vocab::{self, OUTPUT};
use crate::lang::check::Checker;
use crate::lang::diagnostic::Diagnostic;
use crate::lang::syntax::{self, Rule};
use crate::lang::units::Dimension;
use pest::iterators::Pair;
use std::path::{Path, PathBuf};

impl Checker {
    /// Fill the output part of `case`; false if it has errors.
    pub(in crate::lang::check) fn output(
        &mut self,
        block: Pair<'_, Rule>,
        case: &mut Case,
    ) -> bool {
        let mut seen = ItemsSeen::default();
        let mut ok = true;
        for item in syntax::after_keyword(block) {
            match item.as_rule() {
                Rule::string => ok &= self.output_dir(item, case),
                Rule::vtk_item
                    if seen.first(self, "vtk", OUTPUT.label, syntax::keyword_span(&item)) =>
                {
                    self.spans.vtk_item = Some(syntax::span(&item));
                    match syntax::quantities(item).next() {
                        Some(q) => {
                            self.spans.vtk_every = Some(syntax::span(&q));
                            match self.positive(q, Dimension::Time, "the VTK interval") {
                                Some(v) => case.output.vtk_every = Some(v),
                                None => ok = false,
                            }
                        }
                        None => case.output.vtk_every = None,
                    }
                }
                Rule::profile_item => ok &= self.profile(item, case),
                Rule::flowrate_item => ok &= self.flow_rate(item, case),
                Rule::shear_item => ok &= self.wall_shear(item, case),
                Rule::unknown_output => self.unknown_keyword(item, &OUTPUT),
                _ => {}
            }
        }
        ok
    }

    /// The output directory: one of its own (not empty, a root, `.` or `..`).
    fn output_dir(&mut self, string: Pair<'_, Rule>, case: &mut Case) -> bool {
        let at = syntax::span(&string);
        let dir = string.into_inner().next().map_or("", |body| body.as_str());
        if dir.trim().is_empty() {
            self.report(
                Diagnostic::error("chan::empty_path", "the output directory is empty", at)
                    .label("an empty path")
                    .help("write e.g. `output \"out/plates2d\" { ... }`"),
            );
            return false;
        }
        if Path::new(dir).file_name().is_none() {
            // `/`, `.`, `..`, `C:\`: a directory the run would
            // fill with frames and clear of old ones.
            self.report(
                Diagnostic::error(
                    "chan::output_path",
                    format!("the output directory `{dir}` names no directory of its own"),
                    at,
                )
                .label("a root, `.` or `..`")
                .help(format!(
                    "a run writes its frames, CSVs and report into its output directory: write e.g. `output \"out/{}\" {{ ... }}`",
                    case.name
                )),
            );
            return false;
        }
        case.output.dir = PathBuf::from(dir);
        true
    }

    /// `profile [u] at x = X along y|z [at z|y = P]`: a velocity profile
    /// across the channel at station X (in 3D through the other axis at P,
    /// the middle if not given).
    fn profile(&mut self, item: Pair<'_, Rule>, case: &mut Case) -> bool {
        let item_span = syntax::span(&item);
        let (x0, x1) = (case.channel.start, case.x_end());
        let mut ok = true;
        let mut x = None;
        let mut axes = Vec::new();
        let mut at = None;
        for c in item.into_inner() {
            match c.as_rule() {
                Rule::station => x = self.station(c, x0, x1),
                Rule::axis => axes.push((c.as_str(), syntax::span(&c))),
                Rule::quantity => {
                    at = Some((
                        syntax::span(&c),
                        self.quantity(c, Dimension::Length, "the profile position"),
                    ))
                }
                _ => {}
            }
        }
        let (along, along_span) = axes[0];
        let through = if case.dim == 2 {
            ok &= self.profile_in_2d(along, along_span, at);
            None
        } else {
            let through = self.profile_through(case, &axes, at);
            ok &= through.is_some();
            through
        };
        match x {
            Some(x) => case.output.probes.push(Probe::Profile {
                x,
                along: vocab::word_value(vocab::AXES, along),
                through,
                span: item_span,
            }),
            None => ok = false,
        }
        ok
    }

    /// A 2D profile runs along y and has no second coordinate; false if
    /// this one does not.
    fn profile_in_2d(
        &mut self,
        along: &str,
        along_span: Span,
        at: Option<(Span, Option<f64>)>,
    ) -> bool {
        let mut ok = true;
        if vocab::word_value(vocab::AXES, along) == Axis::Z {
            self.report(
                Diagnostic::error(
                    "chan::section_dimension",
                    "a 2D case has no z axis",
                    along_span,
                )
                .label("z in a 2D case")
                .help("in 2D a profile runs across the gap: `along y`"),
            );
            ok = false;
        }
        if let Some((sp, _)) = at {
            self.report(
                Diagnostic::error(
                    "chan::section_dimension",
                    "a 2D profile has no second coordinate",
                    sp,
                )
                .label("not used in 2D")
                .help("delete the `at ... = ...` part"),
            );
            ok = false;
        }
        ok
    }

    /// The fixed coordinate of a 3D profile: the other cross-stream axis, at
    /// the position given (inside the channel) or its middle; None if wrong.
    fn profile_through(
        &mut self,
        case: &Case,
        axes: &[(&str, Span)],
        at: Option<(Span, Option<f64>)>,
    ) -> Option<(Axis, f64)> {
        let axis_of = |word: &str| vocab::word_value(vocab::AXES, word);
        let (wmax, hmax) = case.envelope();
        let along = axes[0].0;
        let mut through = None;
        let other = if axis_of(along) == Axis::Y {
            Axis::Z
        } else {
            Axis::Y
        };
        let other_word = vocab::axis_word(other);
        let limit = if other == Axis::Y { wmax } else { hmax };
        match at {
            Some((sp, Some(v))) => {
                let (name, name_span) = axes[1];
                if axis_of(name) != other {
                    self.report(
                        Diagnostic::error(
                            "chan::bad_profile",
                            format!("a profile along {along} is taken at a fixed {other_word}"),
                            name_span,
                        )
                        .label("the same axis twice")
                        .help(format!("write `along {along} at {other_word} = ...`")),
                    );
                } else if v < 0.0 || v > limit {
                    self.report(
                        Diagnostic::error(
                            "chan::probe_outside",
                            format!(
                                "{name} = {} mm is outside the channel (0 to {} mm)",
                                num(v * 1e3),
                                num(limit * 1e3)
                            ),
                            sp,
                        )
                        .label("outside the fluid")
                        .help(format!(
                            "pick a position between 0 and {} mm",
                            num(limit * 1e3)
                        )),
                    );
                } else {
                    through = Some((other, v));
                }
            }
            // The position itself is wrong, and said so.
            Some((_, None)) => {}
            None => through = Some((other, limit / 2.0)),
        }
        through
    }

    /// `flowrate at x = X1, X2, ...`.
    fn flow_rate(&mut self, item: Pair<'_, Rule>, case: &mut Case) -> bool {
        let item_span = syntax::span(&item);
        let (x0, x1) = (case.channel.start, case.x_end());
        let mut ok = true;
        let mut stations = Vec::new();
        for q in syntax::quantities(item) {
            let sp = syntax::span(&q);
            match self.quantity(q, Dimension::Length, "a flow-rate station") {
                Some(v) if self.in_channel(v, x0, x1, sp) => stations.push(v),
                _ => ok = false,
            }
        }
        case.output.probes.push(Probe::FlowRate {
            stations,
            span: item_span,
        });
        ok
    }

    /// `shear at x = X`: the wall shear stress at station X.
    fn wall_shear(&mut self, item: Pair<'_, Rule>, case: &mut Case) -> bool {
        let item_span = syntax::span(&item);
        let (x0, x1) = (case.channel.start, case.x_end());
        match self.station(syntax::argument(item), x0, x1) {
            Some(x) => {
                case.output
                    .probes
                    .push(Probe::WallShear { x, span: item_span });
                true
            }
            None => false,
        }
    }

    /// `at x = X`, inside the channel.
    fn station(&mut self, station: Pair<'_, Rule>, x0: f64, x1: f64) -> Option<f64> {
        let q = syntax::quantities(station).next()?;
        let sp = syntax::span(&q);
        let v = self.quantity(q, Dimension::Length, "the station")?;
        self.in_channel(v, x0, x1, sp).then_some(v)
    }

    fn in_channel(&mut self, x: f64, x0: f64, x1: f64, at: Span) -> bool {
        if x < x0 || x > x1 {
            self.report(
                Diagnostic::error(
                    "chan::probe_outside",
                    format!("station x = {} mm is outside the channel", num(x * 1e3)),
                    at,
                )
                .label("outside the channel")
                .help(format!(
                    "the channel runs from x = {} mm to {} mm",
                    num(x0 * 1e3),
                    num(x1 * 1e3)
                )),
            );
            return false;
        }
        true
    }
}
