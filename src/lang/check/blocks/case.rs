//! The one-line top-level items: `case <name>`, `dimensions 2|3` and the
//! body force `force <acceleration>`.

use crate::io::format::num;
use crate::lang::check::Checker;
use crate::lang::diagnostic::Diagnostic;
use crate::lang::syntax::{self, Rule};
use crate::lang::units::Dimension;
use pest::iterators::Pair;

impl Checker {
    pub(in crate::lang::check) fn case_name(
        &mut self,
        item: Option<Pair<'_, Rule>>,
    ) -> Option<String> {
        match item {
            Some(item) => Some(syntax::argument(item).as_str().to_string()),
            None => {
                self.missing(
                    "`case <name>`",
                    (0, 0),
                    "the case has no name",
                    "start the file with e.g. `case plates2d`",
                );
                None
            }
        }
    }

    pub(in crate::lang::check) fn dimensions(
        &mut self,
        item: Option<Pair<'_, Rule>>,
    ) -> Option<usize> {
        let Some(item) = item else {
            self.missing(
                "`dimensions 2` or `dimensions 3`",
                (0, 0),
                "the case does not say 2D or 3D",
                "add `dimensions 2` (plates) or `dimensions 3` (ducts)",
            );
            return None;
        };
        self.spans.dimensions = syntax::span(&item);
        let n = syntax::argument(item);
        match self.number(&n)? {
            v if v == 2.0 || v == 3.0 => Some(v as usize),
            v => {
                self.report(
                    Diagnostic::error(
                        "chan::bad_dimensions",
                        format!("dimensions must be 2 or 3, found {}", num(v)),
                        syntax::span(&n),
                    )
                    .label("expected 2 or 3"),
                );
                None
            }
        }
    }

    /// The body force along x; none given is no force.
    pub(in crate::lang::check) fn force(&mut self, item: Option<Pair<'_, Rule>>) -> Option<f64> {
        let Some(item) = item else {
            return Some(0.0);
        };
        let q = syntax::argument(item);
        self.spans.force = Some(syntax::span(&q));
        self.quantity(q, Dimension::Acceleration, "the body force")
    }
}
