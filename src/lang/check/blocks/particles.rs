//! `particles { spacing <length>  smoothing <coefficient> }`.

use super::ItemsSeen;
use crate::case::{Particles, Span};
use crate::lang::check::plausible::DEFAULT_SMOOTHING;
use crate::lang::check::vocab::PARTICLES;
use crate::lang::check::Checker;
use crate::lang::syntax::{self, Rule};
use crate::lang::units::Dimension;
use pest::iterators::Pair;

impl Checker {
    pub(in crate::lang::check) fn particles(
        &mut self,
        block: Option<Pair<'_, Rule>>,
        file_end: Span,
    ) -> Option<Particles> {
        let Some(block) = block else {
            self.missing(
                "`particles { ... }`",
                file_end,
                "no particle spacing given",
                "add `particles { spacing 2e-5 m  smoothing 1.0 }`",
            );
            return None;
        };
        let head = syntax::keyword_span(&block);
        let mut seen = ItemsSeen::default();
        let (mut spacing, mut smoothing) = (None, Some(DEFAULT_SMOOTHING));
        for item in syntax::after_keyword(block) {
            let at = syntax::keyword_span(&item);
            match item.as_rule() {
                Rule::spacing_item if seen.first(self, "spacing", PARTICLES.label, at) => {
                    let q = syntax::argument(item);
                    self.spans.spacing = syntax::span(&q);
                    spacing = Some(self.positive(q, Dimension::Length, "the particle spacing"));
                }
                Rule::smoothing_item if seen.first(self, "smoothing", PARTICLES.label, at) => {
                    let n = syntax::argument(item);
                    self.spans.smoothing = Some(syntax::span(&n));
                    smoothing = self.positive_number(&n, "the smoothing coefficient", false);
                }
                Rule::unknown_particles => self.unknown_keyword(item, &PARTICLES),
                _ => {}
            }
        }
        let spacing = match spacing {
            Some(s) => s,
            None => {
                self.missing(
                    "`spacing` in particles",
                    head,
                    "no particle spacing dp",
                    "add `spacing 2e-5 m` (the initial inter-particle distance dp)",
                );
                None
            }
        };
        Some(Particles {
            spacing: spacing?,
            smoothing: smoothing?,
        })
    }
}
