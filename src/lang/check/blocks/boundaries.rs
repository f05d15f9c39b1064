//! The x boundaries: `periodic`, or `inlet { velocity ...  buffer ... }`
//! with `outlet { pressure ...  buffer ... }`.

use super::ItemsSeen;
use crate::case::{Inlet, Outlet, Span, XBoundary};
use crate::lang::check::vocab::{INLET, OUTLET};
use crate::lang::check::Checker;
use crate::lang::diagnostic::Diagnostic;
use crate::lang::syntax::{self, Rule};
use crate::lang::units::Dimension;
use pest::iterators::Pair;

/// The most buffer layers an inlet or outlet may have.
const MAX_BUFFER_LAYERS: usize = 64;

impl Checker {
    /// Periodic, or an inlet and an outlet: exactly one of the two.
    pub(in crate::lang::check) fn x_boundaries(
        &mut self,
        periodic: Option<Pair<'_, Rule>>,
        inlet: Option<Pair<'_, Rule>>,
        outlet: Option<Pair<'_, Rule>>,
        file_end: Span,
    ) -> Option<XBoundary> {
        let periodic = periodic.map(|p| syntax::keyword_span(&p));
        let inlet = inlet.map(|p| {
            let at = syntax::keyword_span(&p);
            self.spans.inlet = Some(at);
            (at, self.inlet(p))
        });
        let outlet = outlet.map(|p| (syntax::keyword_span(&p), self.outlet(p)));
        match (periodic, inlet, outlet) {
            (Some(p), i, o) if i.is_some() || o.is_some() => {
                // (matched first, so the arms below see no periodic)
                let other = i.map(|x| x.0).or(o.map(|x| x.0)).unwrap();
                self.report(
                    Diagnostic::error(
                        "chan::periodic_and_inlet",
                        "a case is either periodic or has an inlet and an outlet, not both",
                        p,
                    )
                    .label("periodic here")
                    .related(other, "inlet/outlet here")
                    .help("delete `periodic` for developing flow, or the inlet/outlet for fully developed flow"),
                );
                None
            }
            (Some(_), _, _) => Some(XBoundary::Periodic),
            (None, Some((_, i)), Some((_, o))) => Some(XBoundary::InletOutlet {
                inlet: i?,
                outlet: o?,
            }),
            (None, Some((sp, _)), None) => {
                self.report(
                    Diagnostic::error("chan::inlet_without_outlet", "an inlet needs an outlet", sp)
                        .label("inlet here, but no outlet")
                        .help("add `outlet { pressure 0 Pa  buffer 4 layers }`"),
                );
                None
            }
            (None, None, Some((sp, _))) => {
                self.report(
                    Diagnostic::error("chan::outlet_without_inlet", "an outlet needs an inlet", sp)
                        .label("outlet here, but no inlet")
                        .help("add `inlet { velocity 1e-4 m/s  buffer 4 layers }`"),
                );
                None
            }
            (None, None, None) => {
                self.missing(
                    "the x boundaries",
                    file_end,
                    "neither periodic nor inlet/outlet",
                    "add `periodic`, or `inlet { ... }` and `outlet { ... }`",
                );
                None
            }
        }
    }

    fn inlet(&mut self, block: Pair<'_, Rule>) -> Option<Inlet> {
        let head = syntax::keyword_span(&block);
        let mut seen = ItemsSeen::default();
        let (mut velocity, mut buffer) = (None, None);
        for item in syntax::after_keyword(block) {
            let at = syntax::keyword_span(&item);
            match item.as_rule() {
                Rule::velocity_item if seen.first(self, "velocity", INLET.label, at) => {
                    let q = syntax::argument(item);
                    self.spans.velocity = Some(syntax::span(&q));
                    velocity = Some(self.positive(q, Dimension::Velocity, "the inlet velocity"));
                }
                Rule::buffer_item if seen.first(self, "buffer", INLET.label, at) => {
                    let n = syntax::argument(item);
                    self.spans.inlet_buffer = Some(syntax::span(&n));
                    buffer =
                        Some(self.integer(&n, "the inlet buffer layers", 1, MAX_BUFFER_LAYERS));
                }
                Rule::unknown_inlet => self.unknown_keyword(item, &INLET),
                _ => {}
            }
        }
        if velocity.is_none() {
            self.missing(
                "`velocity` in inlet",
                head,
                "no inflow velocity",
                "add e.g. `velocity 8.075e-5 m/s`",
            );
        }
        if buffer.is_none() {
            self.missing(
                "`buffer` in inlet",
                head,
                "no buffer zone",
                "add e.g. `buffer 4 layers` (≥ 2h/dp)",
            );
        }
        Some(Inlet {
            velocity: velocity??,
            buffer_layers: buffer??,
        })
    }

    fn outlet(&mut self, block: Pair<'_, Rule>) -> Option<Outlet> {
        let head = syntax::keyword_span(&block);
        let mut seen = ItemsSeen::default();
        let (mut pressure, mut buffer) = (Some(Some(0.0)), None);
        for item in syntax::after_keyword(block) {
            let at = syntax::keyword_span(&item);
            match item.as_rule() {
                Rule::pressure_item if seen.first(self, "pressure", OUTLET.label, at) => {
                    let q = syntax::argument(item);
                    self.spans.pressure = Some(syntax::span(&q));
                    pressure = Some(self.quantity(q, Dimension::Pressure, "the outlet pressure"));
                }
                Rule::buffer_item if seen.first(self, "buffer", OUTLET.label, at) => {
                    let n = syntax::argument(item);
                    self.spans.outlet_buffer = Some(syntax::span(&n));
                    buffer =
                        Some(self.integer(&n, "the outlet buffer layers", 1, MAX_BUFFER_LAYERS));
                }
                Rule::unknown_outlet => self.unknown_keyword(item, &OUTLET),
                _ => {}
            }
        }
        if buffer.is_none() {
            self.missing(
                "`buffer` in outlet",
                head,
                "no buffer zone",
                "add e.g. `buffer 4 layers` (≥ 2h/dp)",
            );
        }
        Some(Outlet {
            pressure: pressure??,
            buffer_layers: buffer??,
        })
    }
}
