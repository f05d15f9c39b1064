//! `initial rest | developed | from "DIR" [scale K]`: the state the run
//! starts from; rest when not written.

use crate::case::Initial;
use crate::lang::check::vocab::{self, STARTS};
use crate::lang::check::Checker;
use crate::lang::diagnostic::Diagnostic;
use crate::lang::syntax::{self, Rule};
use pest::iterators::Pair;
use std::path::PathBuf;

impl Checker {
    /// The start; None (with a diagnostic) for a word that is no start or a
    /// bad directory or scale.
    pub(in crate::lang::check) fn initial(
        &mut self,
        item: Option<Pair<'_, Rule>>,
    ) -> Option<Initial> {
        let Some(item) = item else {
            return Some(Initial::Rest);
        };
        let arg = syntax::argument(item);
        match arg.as_rule() {
            Rule::k_rest => Some(Initial::Rest),
            Rule::k_developed => Some(Initial::Developed),
            Rule::initial_from => self.initial_from(arg),
            _ => {
                let word = arg.as_str();
                let names: Vec<&str> = STARTS.iter().map(|(w, _)| *w).collect();
                let mut d = Diagnostic::error(
                    "chan::unknown_start",
                    format!("`initial {word}` is no start"),
                    syntax::span(&arg),
                )
                .help(
                    "write `initial rest` (the default), `initial developed` (the lubrication \
                     estimate) or `initial from \"DIR\"` (another run's last frame)",
                );
                d = match vocab::nearest(word, &names) {
                    Some(s) => d.label(format!("did you mean `{s}`?")),
                    None => d.label("not a start"),
                };
                self.report(d);
                None
            }
        }
    }

    /// `from "DIR" [scale K]`: a directory that is not empty and a finite
    /// scale (negative reverses the flow; 0 keeps the packing at rest).
    fn initial_from(&mut self, from: Pair<'_, Rule>) -> Option<Initial> {
        let mut args = syntax::after_keyword(from);
        let string = args.next().expect("the grammar gives `from` a string");
        let at = syntax::span(&string);
        let dir = string.into_inner().next().map_or("", |b| b.as_str());
        if dir.trim().is_empty() {
            self.report(
                Diagnostic::error("chan::empty_path", "the run to start from is empty", at)
                    .label("no directory")
                    .help("name the output directory of the run to start from, e.g. `initial from \"out/plates2d\"`"),
            );
            return None;
        }
        let scale = match args.find(|p| p.as_rule() == Rule::number) {
            Some(n) => self.number(&n)?,
            None => 1.0,
        };
        Some(Initial::From {
            dir: PathBuf::from(dir),
            scale,
        })
    }
}
