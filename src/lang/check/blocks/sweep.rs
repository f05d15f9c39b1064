//! `sweep <parameter> <value>, <value>, ... [independent]`: one parameter
//! over a list of values.

use crate::case::{Case, Sweep, SweepParam};
use crate::lang::check::vocab::{self, SWEEP_PARAMS};
use crate::lang::check::Checker;
use crate::lang::diagnostic::Diagnostic;
use crate::lang::syntax::{self, Rule};
use pest::iterators::Pair;

impl Checker {
    /// Fill the sweep of `case`; false if it has errors.
    pub(in crate::lang::check) fn sweep(&mut self, item: Pair<'_, Rule>, case: &mut Case) -> bool {
        let mut args = syntax::after_keyword(item);
        let name = args.next().expect("the grammar gives a sweep a parameter");
        let (independent, written): (Vec<_>, Vec<_>) =
            args.partition(|p| p.as_rule() == Rule::k_independent);
        let independent = !independent.is_empty();
        self.spans.sweep = written.iter().map(syntax::span).collect();
        let word = name.as_str();
        let Some(&(_, param, dim)) = SWEEP_PARAMS.iter().find(|(n, _, _)| *n == word) else {
            let names: Vec<&str> = SWEEP_PARAMS.iter().map(|(n, _, _)| *n).collect();
            let mut d = Diagnostic::error(
                "chan::unknown_sweep_param",
                format!("cannot sweep `{word}`"),
                syntax::span(&name),
            )
            .help(format!("a sweep varies one of: {}", names.join(", ")));
            d = match vocab::nearest(word, &names) {
                Some(s) => d.label(format!("did you mean `{s}`?")),
                None => d.label("not a sweepable parameter"),
            };
            self.report(d);
            return false;
        };
        if param == SweepParam::Velocity && case.is_periodic() {
            self.report(
                Diagnostic::error(
                    "chan::unknown_sweep_param",
                    "a periodic case has no inlet velocity to sweep",
                    syntax::span(&name),
                )
                .label("no inlet in this case")
                .help("sweep `force` to vary the flow of a periodic case"),
            );
            return false;
        }
        let mut values = Vec::new();
        let mut ok = true;
        for q in written {
            let v = if param == SweepParam::Force {
                self.quantity(q, dim, "a swept value")
            } else {
                self.positive(q, dim, "a swept value")
            };
            match v {
                Some(v) => values.push(v),
                None => ok = false,
            }
        }
        case.sweep = Some(Sweep {
            param,
            values,
            independent,
        });
        ok
    }
}
