//! One reader per block of the language, as grammar/chan.pest has them: each
//! turns its part of the tree into its part of the case, records where its
//! items were written, and reports duplicates, absent required items and
//! bad values.

mod boundaries;
mod case;
mod channel;
mod fluid;
mod initial;
mod output;
mod particles;
mod physics;
mod sweep;
mod time;

pub use channel::MAX_WALL_LAYERS;

use super::vocab::TOP;
use super::Checker;
use crate::case::Span;
use crate::lang::diagnostic::Diagnostic;
use crate::lang::syntax::{self, Rule};
use pest::iterators::Pair;
use std::collections::HashMap;

/// Which items a block has seen, for duplicate detection.
#[derive(Default)]
pub(super) struct ItemsSeen {
    at: HashMap<&'static str, Span>,
}

impl ItemsSeen {
    /// True the first time `key` is seen in `block` (as diagnostics name
    /// it); a later time reports a duplicate.
    pub(super) fn first(
        &mut self,
        checker: &mut Checker,
        key: &'static str,
        block: &str,
        at: Span,
    ) -> bool {
        if let Some(&prev) = self.at.get(key) {
            checker.report(
                Diagnostic::error(
                    "chan::duplicate_item",
                    format!("`{key}` is given twice in {block}"),
                    at,
                )
                .label("second time here")
                .related(prev, "first given here")
                .help(format!("keep one `{key}` and delete the other")),
            );
            false
        } else {
            self.at.insert(key, at);
            true
        }
    }

    pub(super) fn contains(&self, key: &str) -> bool {
        self.at.contains_key(key)
    }
}

/// The file's top-level items, each the first of its keyword.
pub(super) struct TopItems<'i> {
    items: HashMap<&'static str, Pair<'i, Rule>>,
}

impl<'i> TopItems<'i> {
    pub(super) fn take(&mut self, keyword: &str) -> Option<Pair<'i, Rule>> {
        self.items.remove(keyword)
    }
}

impl Checker {
    /// The top-level items by keyword; a second of a keyword and an unknown
    /// word are reported here.
    pub(super) fn top_items<'i>(&mut self, file: Pair<'i, Rule>) -> TopItems<'i> {
        let mut seen = ItemsSeen::default();
        let mut items = HashMap::new();
        for item in file.into_inner() {
            let key = match item.as_rule() {
                Rule::EOI => continue,
                Rule::unknown_top => {
                    self.unknown_keyword(item, &TOP);
                    continue;
                }
                Rule::case_item => "case",
                Rule::dimensions_item => "dimensions",
                Rule::fluid_block => "fluid",
                Rule::channel_block => "channel",
                Rule::periodic_item => "periodic",
                Rule::inlet_block => "inlet",
                Rule::outlet_block => "outlet",
                Rule::force_item => "force",
                Rule::particles_block => "particles",
                Rule::physics_block => "physics",
                Rule::time_block => "time",
                Rule::output_block => "output",
                Rule::sweep_item => "sweep",
                Rule::initial_item => "initial",
                _ => continue,
            };
            if seen.first(self, key, TOP.label, syntax::keyword_span(&item)) {
                items.insert(key, item);
            }
        }
        TopItems { items }
    }
}
