//! `time { integrator symplectic|verlet [every N]  cfl C  end <time>
//! steady <tolerance> [over <window>] }`: only `end` is required.

use super::ItemsSeen;
use crate::case::{Integrator, Span, SteadyStop, Time};
use crate::io::format::num;
use crate::lang::check::vocab::TIME;
use crate::lang::check::Checker;
use crate::lang::diagnostic::Diagnostic;
use crate::lang::syntax::{self, Rule};
use crate::lang::units::Dimension;
use pest::iterators::Pair;

/// Verlet's full step comes every this many steps unless the case says.
const VERLET_FULL_STEP_EVERY: usize = 40;

impl Checker {
    pub(in crate::lang::check) fn time(
        &mut self,
        block: Option<Pair<'_, Rule>>,
        file_end: Span,
    ) -> Option<Time> {
        let Some(block) = block else {
            self.missing(
                "`time { ... }`",
                file_end,
                "the case has no end time",
                "add `time { integrator symplectic  cfl 0.2  end 5 s }`",
            );
            return None;
        };
        let head = syntax::keyword_span(&block);
        self.spans.time = head;
        let mut seen = ItemsSeen::default();
        let mut integrator = Some(Integrator::Symplectic);
        let mut cfl = Some(0.2);
        let mut end = None;
        let mut steady = Some(None);
        for item in syntax::after_keyword(block) {
            let at = syntax::keyword_span(&item);
            match item.as_rule() {
                Rule::integrator_item if seen.first(self, "integrator", TIME.label, at) => {
                    integrator = self.integrator(syntax::argument(item));
                }
                Rule::cfl_item if seen.first(self, "cfl", TIME.label, at) => {
                    cfl = self.cfl(syntax::argument(item));
                }
                Rule::end_item if seen.first(self, "end", TIME.label, at) => {
                    let q = syntax::argument(item);
                    self.spans.end = syntax::span(&q);
                    end = Some(self.positive(q, Dimension::Time, "the end time"));
                }
                Rule::steady_item if seen.first(self, "steady", TIME.label, at) => {
                    self.spans.steady = Some(at);
                    steady = self.steady(item).map(Some);
                }
                Rule::unknown_time => self.unknown_keyword(item, &TIME),
                _ => {}
            }
        }
        if end.is_none() {
            self.missing(
                "`end` in time",
                head,
                "when does the run end?",
                "add e.g. `end 5 s`",
            );
        }
        Some(Time {
            integrator: integrator?,
            cfl: cfl?,
            end: end??,
            steady: steady?,
        })
    }

    /// `symplectic`, or `verlet` with its full-step interval.
    fn integrator(&mut self, arg: Pair<'_, Rule>) -> Option<Integrator> {
        if arg.as_rule() != Rule::verlet {
            return Some(Integrator::Symplectic);
        }
        match syntax::after_keyword(arg).find(|n| n.as_rule() == Rule::number) {
            Some(n) => self
                .integer(&n, "the Verlet full-step interval", 1, 1_000_000)
                .map(|n| Integrator::Verlet { full_step_every: n }),
            None => Some(Integrator::Verlet {
                full_step_every: VERLET_FULL_STEP_EVERY,
            }),
        }
    }

    /// The CFL number: positive and at most 1.
    fn cfl(&mut self, n: Pair<'_, Rule>) -> Option<f64> {
        let c = self.positive_number(&n, "the CFL number", false)?;
        if c > 1.0 {
            self.report(
                Diagnostic::error(
                    "chan::number_range",
                    format!("a CFL number of {} is unstable", num(c)),
                    syntax::span(&n),
                )
                .label("must be at most 1")
                .help("0.1–0.3 is usual for SPH"),
            );
            return None;
        }
        Some(c)
    }

    /// `steady <tolerance> [over <window>]`; None if either is broken.
    fn steady(&mut self, item: Pair<'_, Rule>) -> Option<SteadyStop> {
        let mut args = syntax::after_keyword(item);
        let tolerance = args.next().and_then(|n| {
            self.spans.steady_tolerance = Some(syntax::span(&n));
            self.positive_number(&n, "the steady-state tolerance", false)
        });
        let window = match args.find(|q| q.as_rule() == Rule::quantity) {
            Some(q) => {
                self.spans.steady_window = Some(syntax::span(&q));
                self.positive(q, Dimension::Time, "the steady-state window")
                    .map(Some)
            }
            None => Some(None),
        };
        match (tolerance, window) {
            (Some(tolerance), Some(window)) => Some(SteadyStop { tolerance, window }),
            _ => None,
        }
    }
}
