//! `fluid <name>? { density ...  viscosity ... }`.

use super::ItemsSeen;
use crate::case::{Fluid, Span};
use crate::lang::check::vocab::FLUID;
use crate::lang::check::Checker;
use crate::lang::syntax::{self, Rule};
use crate::lang::units::Dimension;
use pest::iterators::Pair;

impl Checker {
    pub(in crate::lang::check) fn fluid(
        &mut self,
        block: Option<Pair<'_, Rule>>,
        file_end: Span,
    ) -> Option<Fluid> {
        let Some(block) = block else {
            self.missing(
                "`fluid { ... }`",
                file_end,
                "no fluid given",
                "add `fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }`",
            );
            return None;
        };
        let head = syntax::keyword_span(&block);
        let mut seen = ItemsSeen::default();
        let mut name = "fluid".to_string();
        let (mut density, mut viscosity) = (None, None);
        let mut bad = false;
        for item in syntax::after_keyword(block) {
            let at = syntax::keyword_span(&item);
            match item.as_rule() {
                Rule::name => name = item.as_str().to_string(),
                Rule::density_item if seen.first(self, "density", FLUID.label, at) => {
                    let q = syntax::argument(item);
                    density = self.positive(q, Dimension::Density, "the density");
                    bad |= density.is_none();
                }
                Rule::viscosity_nu_item if seen.first(self, "viscosity", FLUID.label, at) => {
                    let q = syntax::argument(item);
                    viscosity = self.positive(q, Dimension::KinematicViscosity, "the viscosity");
                    bad |= viscosity.is_none();
                }
                Rule::unknown_fluid => self.unknown_keyword(item, &FLUID),
                _ => bad = true,
            }
        }
        if density.is_none() && !seen.contains("density") {
            self.missing(
                "`density` in fluid",
                head,
                "this fluid has no density",
                "add `density 1000 kg/m3`",
            );
        }
        if viscosity.is_none() && !seen.contains("viscosity") {
            self.missing(
                "`viscosity` in fluid",
                head,
                "this fluid has no viscosity",
                "add `viscosity 1e-6 m2/s` (kinematic viscosity; water at 20 °C)",
            );
        }
        if bad {
            return None;
        }
        Some(Fluid {
            name,
            density: density?,
            viscosity: viscosity?,
        })
    }
}
