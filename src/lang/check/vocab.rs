//! The checker's vocabulary: the keywords of each block, the words people
//! bring from other tools, the sweepable parameters and the argument words
//! read by their text, and the diagnostic for a word that is none of them.
//! A test holds these tables against grammar/chan.pest.

use super::Checker;
use crate::case::{Align, Axis, Initial, SweepParam, WallModel};
use crate::lang::diagnostic::Diagnostic;
use crate::lang::syntax::{self, Rule};
use crate::lang::units::{self, Dimension};
use pest::iterators::Pair;

/// A block of the language (or the file's top level) and its items.
pub(super) struct Block {
    /// The block's keyword (`top` for the file's top level), as in the
    /// grammar's `unknown_<name>` rule.
    pub name: &'static str,
    /// How diagnostics name it: "fluid", "a segment", "the case".
    pub label: &'static str,
    /// The keywords of its items.
    pub items: &'static [&'static str],
}

pub(super) const TOP: Block = Block {
    name: "top",
    label: "the case",
    items: &[
        "case",
        "dimensions",
        "fluid",
        "channel",
        "periodic",
        "inlet",
        "outlet",
        "force",
        "particles",
        "physics",
        "time",
        "output",
        "sweep",
        "initial",
    ],
};
pub(super) const FLUID: Block = Block {
    name: "fluid",
    label: "fluid",
    items: &["density", "viscosity"],
};
pub(super) const CHANNEL: Block = Block {
    name: "channel",
    label: "channel",
    items: &["start", "segment", "align", "walls"],
};
pub(super) const SEGMENT: Block = Block {
    name: "segment",
    label: "a segment",
    items: &["length", "gap", "square", "rect"],
};
pub(super) const INLET: Block = Block {
    name: "inlet",
    label: "inlet",
    items: &["velocity", "buffer"],
};
pub(super) const OUTLET: Block = Block {
    name: "outlet",
    label: "outlet",
    items: &["pressure", "buffer"],
};
pub(super) const PARTICLES: Block = Block {
    name: "particles",
    label: "particles",
    items: &["spacing", "smoothing"],
};
pub(super) const PHYSICS: Block = Block {
    name: "physics",
    label: "physics",
    items: &[
        "viscosity",
        "boundary",
        "sound",
        "diffusion",
        "shifting",
        "pressure",
        "continuity",
    ],
};
pub(super) const TIME: Block = Block {
    name: "time",
    label: "time",
    items: &["integrator", "cfl", "end", "steady"],
};
pub(super) const OUTPUT: Block = Block {
    name: "output",
    label: "output",
    items: &["vtk", "profile", "flowrate", "shear"],
};
/// The blocks inside the file, in the order a misplaced item's home is
/// looked for.
pub(super) const BLOCKS: &[Block] = &[
    FLUID, CHANNEL, SEGMENT, INLET, OUTLET, PARTICLES, PHYSICS, TIME, OUTPUT,
];

/// Words people bring from other tools, and what chan calls them.
const SYNONYMS: &[(&str, &str)] = &[
    ("dp", "spacing"),
    ("coefh", "smoothing"),
    ("h", "smoothing"),
    ("rho", "density"),
    ("rho0", "density"),
    ("nu", "viscosity"),
    ("visc", "viscosity"),
    ("gravity", "force"),
    ("g", "force"),
    ("gx", "force"),
    ("tmax", "end"),
    ("tend", "end"),
    ("duration", "end"),
    ("dim", "dimensions"),
    ("dimension", "dimensions"),
    ("name", "case"),
    ("wall", "walls"),
    ("layers", "walls"),
    ("width", "rect"),
    ("height", "rect"),
    ("section", "gap"),
    ("cs", "sound"),
    ("c0", "sound"),
    ("speed", "sound"),
    ("delta", "diffusion"),
    ("scheme", "integrator"),
    ("stepper", "integrator"),
    ("q", "flowrate"),
    ("flow", "flowrate"),
    ("discharge", "flowrate"),
    ("tau", "shear"),
];

/// What a sweep may vary: the item's keyword, the parameter, its unit's
/// dimension.
pub(super) const SWEEP_PARAMS: &[(&str, SweepParam, Dimension)] = &[
    ("force", SweepParam::Force, Dimension::Acceleration),
    ("velocity", SweepParam::Velocity, Dimension::Velocity),
    ("spacing", SweepParam::Spacing, Dimension::Length),
    (
        "viscosity",
        SweepParam::Viscosity,
        Dimension::KinematicViscosity,
    ),
    ("sound", SweepParam::Sound, Dimension::Velocity),
    ("smoothing", SweepParam::Smoothing, Dimension::None),
];

/// `align <word>` (the grammar's `alignment`).
pub(super) const ALIGNMENTS: &[(&str, Align)] = &[
    ("centre", Align::Centre),
    ("center", Align::Centre),
    ("bottom", Align::Bottom),
];

/// `initial <word>` (the words without arguments; `from "DIR"` is read by
/// its rule).
pub(super) const STARTS: &[(&str, Initial)] =
    &[("rest", Initial::Rest), ("developed", Initial::Developed)];

/// `boundary <word>`.
pub(super) const WALL_MODELS: &[(&str, WallModel)] =
    &[("noslip", WallModel::NoSlip), ("dbc", WallModel::Dbc)];

/// The cross-stream axes of a profile (the grammar's `axis`).
pub(super) const AXES: &[(&str, Axis)] = &[("y", Axis::Y), ("z", Axis::Z)];

/// Words of the grammar that only mark an argument's place (`rect a by b`,
/// `vtk every`, `sound auto`, ...): the checker reads them by their rule,
/// never by their text. Listed so that the vocabulary test accounts for
/// every word of the grammar.
#[cfg(test)]
const MARKERS: &[&str] = &[
    "by",
    "layers",
    "laminar",
    "artificial",
    "auto",
    "off",
    "on",
    "verlet",
    "symplectic",
    "every",
    "over",
    "u",
    "along",
    "at",
    "x",
    "from",
    "scale",
    "independent",
    "tensor",
    "plain",
    "corrected",
];

/// The value an argument word stands for in `table`; the grammar admits
/// only the table's words there.
pub(super) fn word_value<T: Copy>(table: &[(&str, T)], word: &str) -> T {
    table
        .iter()
        .find(|(w, _)| *w == word)
        .map(|(_, v)| *v)
        .unwrap_or_else(|| {
            panic!("the grammar admits `{word}` where the checker knows no such word")
        })
}

/// How an axis is written.
pub(super) fn axis_word(axis: Axis) -> &'static str {
    AXES.iter().find(|(_, a)| *a == axis).map_or("", |(w, _)| w)
}

/// The valid word a misspelt `word` most likely meant: a synonym's target
/// if valid here, else the nearest by edit distance (within a third of its
/// length, at least 2).
pub(super) fn nearest<'a>(word: &str, valid: &[&'a str]) -> Option<&'a str> {
    let lower = word.to_ascii_lowercase();
    if let Some(&(_, to)) = SYNONYMS.iter().find(|(from, _)| *from == lower) {
        if let Some(v) = valid.iter().find(|v| **v == to) {
            return Some(v);
        }
    }
    valid
        .iter()
        .map(|v| (strsim::damerau_levenshtein(&lower, v), *v))
        .filter(|&(d, v)| d <= 2.max(v.len() / 3) && d < v.len())
        .min()
        .map(|(_, v)| v)
}

impl Checker {
    /// An `unknown_*` item of `block`: a unit after a plain number, an item
    /// of another block, a misspelling of one of this block's items, or a
    /// word chan does not know.
    pub(super) fn unknown_keyword(&mut self, item: Pair<'_, Rule>, block: &Block) {
        // unknown_* → unknown_body → name, ...
        let Some(word_pair) = syntax::keyword(&item).and_then(|body| syntax::keyword(&body)) else {
            return;
        };
        let word = word_pair.as_str();
        let sp = syntax::span(&word_pair);
        if self.unit_words.contains(&sp) {
            return;
        }
        // `cfl 0.2 s`: a unit after a plain number parses as a stray word.
        let before = word_pair.as_span().get_input()[..sp.0].trim_end_matches([' ', '\t']);
        let prev = before.rsplit(char::is_whitespace).next().unwrap_or("");
        let after_number = prev.bytes().any(|b| b.is_ascii_digit())
            && prev
                .bytes()
                .all(|b| b.is_ascii_digit() || b"+-.eE".contains(&b));
        if after_number && units::lookup(word).is_some() {
            self.report(
                Diagnostic::error(
                    "chan::unexpected_unit",
                    format!("`{word}` is a unit, but the number before it takes none"),
                    sp,
                )
                .label("remove this unit")
                .help("this item is a plain number (a count or a coefficient): write it without a unit"),
            );
            return;
        }
        let label = block.label;
        let mut d = Diagnostic::error(
            "chan::unknown_keyword",
            format!("unknown keyword `{word}` in {label}"),
            sp,
        );
        let home = BLOCKS
            .iter()
            .find(|b| b.name != block.name && b.items.contains(&word))
            .map(|b| b.name)
            .or_else(|| (block.name != TOP.name && TOP.items.contains(&word)).then_some(TOP.name));
        let valid = block.items.join(", ");
        // A word after a sweep's values on its line is its `independent`.
        let line = before.rsplit('\n').next().unwrap_or("").trim_start();
        let sweep_word = (block.name == TOP.name && line.starts_with("sweep"))
            .then(|| nearest(word, &["independent"]))
            .flatten();
        // One right after `viscosity laminar` is its `tensor`.
        let laminar_word = (block.name == PHYSICS.name && before.trim_end().ends_with("laminar"))
            .then(|| nearest(word, &["tensor"]))
            .flatten();
        if let Some(s) = sweep_word {
            self.suggested.push((s, sp));
            d = d
                .label(format!("did you mean `{s}`?"))
                .help("a sweep's values may end with `independent`: every point from the case's own start, none from the one before");
        } else if let Some(s) = laminar_word {
            self.suggested.push((s, sp));
            d = d
                .label(format!("did you mean `{s}`?"))
                .help("`viscosity laminar tensor` renormalises the laminar term by its neighbours' fourth moments: exact for a quadratic velocity in any packing");
        } else if let Some(home) = home {
            d = d.label("not an item of this block");
            d = if home == TOP.name {
                d.help(format!(
                    "`{word}` is a top-level item: move it outside this block"
                ))
            } else {
                d.help(format!("`{word}` belongs inside `{home} {{ ... }}`"))
            };
        } else if let Some(s) = nearest(word, block.items) {
            self.suggested.push((s, sp));
            d = d
                .label(format!("did you mean `{s}`?"))
                .help(format!("the items of {label} are: {valid}"));
        } else {
            d = d
                .label("not a keyword here")
                .help(format!("the items of {label} are: {valid}"));
        }
        self.report(d);
    }
}

#[cfg(test)]
mod tests {
    //! The tables above against the grammar's own text: a keyword added to,
    //! renamed in or removed from grammar/chan.pest without the checker
    //! following fails here.

    use super::*;
    use std::collections::{BTreeMap, BTreeSet};

    const GRAMMAR: &str = include_str!("../../../grammar/chan.pest");

    /// The grammar's rules: name → body (between the outer braces), with
    /// comments dropped and string literals kept whole.
    fn rules(text: &str) -> BTreeMap<String, String> {
        let mut out = BTreeMap::new();
        let mut chars = text.chars().peekable();
        let (mut head, mut body, mut depth) = (String::new(), String::new(), 0usize);
        while let Some(c) = chars.next() {
            match c {
                '/' if chars.peek() == Some(&'/') => {
                    while chars.next_if(|&c| c != '\n').is_some() {}
                }
                '"' => {
                    let target = if depth > 0 { &mut body } else { &mut head };
                    target.push(c);
                    while let Some(s) = chars.next() {
                        target.push(s);
                        match s {
                            '\\' => target.extend(chars.next()),
                            '"' => break,
                            _ => {}
                        }
                    }
                }
                '{' => {
                    if depth > 0 {
                        body.push(c);
                    }
                    depth += 1;
                }
                '}' => {
                    depth -= 1;
                    if depth > 0 {
                        body.push(c);
                    } else {
                        let name = head.split('=').next().unwrap().trim().to_string();
                        out.insert(name, std::mem::take(&mut body));
                        head.clear();
                    }
                }
                _ if depth > 0 => body.push(c),
                _ => head.push(c),
            }
        }
        assert_eq!(depth, 0, "unbalanced braces in the grammar");
        out
    }

    /// The identifiers of a rule body, in order.
    fn identifiers(body: &str) -> Vec<&str> {
        let mut out = Vec::new();
        let mut in_string = false;
        let mut start = None;
        for (i, c) in body.char_indices().chain([(body.len(), ' ')]) {
            if in_string {
                in_string = c != '"' || body[..i].ends_with('\\');
                continue;
            }
            let ident = c.is_ascii_alphanumeric() || c == '_';
            match (start, ident) {
                (None, true) => start = Some(i),
                (Some(s), false) => {
                    out.push(&body[s..i]);
                    start = None;
                }
                _ => {}
            }
            in_string = c == '"';
        }
        out
    }

    struct Grammar {
        rules: BTreeMap<String, String>,
    }

    impl Grammar {
        fn new() -> Grammar {
            Grammar {
                rules: rules(GRAMMAR),
            }
        }

        fn body(&self, rule: &str) -> &str {
            self.rules
                .get(rule)
                .unwrap_or_else(|| panic!("grammar/chan.pest has no rule `{rule}`"))
        }

        /// The word of keyword rule `k_...`: its first string literal.
        fn word(&self, keyword_rule: &str) -> String {
            let body = self.body(keyword_rule);
            let open = body.find('"').expect("a keyword rule spells its word");
            let close = open + 1 + body[open + 1..].find('"').unwrap();
            body[open + 1..close].to_string()
        }

        /// The words of the keywords `text` names, rules such as
        /// `top_keyword` expanded to theirs (each once: rules recurse).
        fn words(&self, text: &str) -> BTreeSet<String> {
            let mut out = BTreeSet::new();
            let mut expanded = BTreeSet::new();
            let mut pending = vec![text];
            while let Some(text) = pending.pop() {
                for id in identifiers(text) {
                    if id.starts_with("k_") {
                        out.insert(self.word(id));
                    } else if self.rules.contains_key(id) && expanded.insert(id) {
                        pending.push(self.body(id));
                    }
                }
            }
            out
        }

        /// The keywords an `unknown_<block>` rule refuses to take: its
        /// negative lookahead `!(k_a | k_b)` or `!top_keyword`.
        fn block_items(&self, block: &str) -> BTreeSet<String> {
            let body = self.body(&format!("unknown_{block}"));
            let lookahead = body.trim_start().strip_prefix('!').expect("a lookahead");
            self.words(lookahead.split('~').next().unwrap())
        }

        /// Every keyword rule: `k_...` → its word.
        fn keyword_rules(&self) -> BTreeMap<String, String> {
            self.rules
                .keys()
                .filter(|r| r.starts_with("k_"))
                .map(|r| (r.clone(), self.word(r)))
                .collect()
        }
    }

    fn set<'a>(words: impl IntoIterator<Item = &'a str>) -> BTreeSet<String> {
        words.into_iter().map(String::from).collect()
    }

    fn table_words<T>(table: &[(&str, T)]) -> BTreeSet<String> {
        set(table.iter().map(|(w, _)| *w))
    }

    #[test]
    fn the_reader_of_the_grammar_reads_it() {
        let g = Grammar::new();
        assert_eq!(g.word("k_layers"), "layers");
        assert_eq!(
            g.words("!(k_density | k_viscosity)"),
            set(["density", "viscosity"])
        );
        assert!(g.body("fluid_block").contains("\"{\""));
        // A rule named in the text counts with its keywords.
        assert!(g.words("k_density | top_keyword").contains("sweep"));
        assert_eq!(identifiers(r#"k_a ~ "\"x y\"" ~ b1"#), ["k_a", "b1"]);
    }

    #[test]
    fn every_keyword_rule_spells_its_own_name() {
        for (rule, word) in Grammar::new().keyword_rules() {
            assert_eq!(rule, format!("k_{word}"), "`{rule}` spells `{word}`");
        }
    }

    #[test]
    fn each_block_has_the_items_of_the_grammar() {
        let g = Grammar::new();
        let blocks: Vec<&Block> = std::iter::once(&TOP).chain(BLOCKS).collect();
        for b in &blocks {
            assert_eq!(
                set(b.items.iter().copied()),
                g.block_items(b.name),
                "items of `{}`",
                b.name
            );
        }
        assert_eq!(
            set(TOP.items.iter().copied()),
            g.words(g.body("top_keyword"))
        );
        // Every block the grammar has is a block of the checker.
        for rule in g.rules.keys() {
            if let Some(name) = rule.strip_prefix("unknown_").filter(|n| *n != "body") {
                assert!(
                    blocks.iter().any(|b| b.name == name),
                    "the checker has no block `{name}`"
                );
            }
        }
        // The words an unknown item never starts with are all items.
        let all: BTreeSet<String> = blocks
            .iter()
            .flat_map(|b| set(b.items.iter().copied()))
            .collect();
        assert_eq!(all, g.words(g.body("keyword")));
    }

    #[test]
    fn argument_words_are_the_grammar_alternatives() {
        let g = Grammar::new();
        assert_eq!(table_words(ALIGNMENTS), g.words(g.body("alignment")));
        assert_eq!(table_words(AXES), g.words(g.body("axis")));
        let mut boundary = g.words(g.body("boundary_item"));
        assert!(boundary.remove("boundary"));
        assert_eq!(table_words(WALL_MODELS), boundary);
        let mut starts = g.words(g.body("initial_item"));
        for marker in ["initial", "from", "scale"] {
            assert!(starts.remove(marker), "`initial` without `{marker}`");
        }
        // `initial_word` is any word but a top-level keyword.
        for top in TOP.items {
            starts.remove(*top);
        }
        assert_eq!(table_words(STARTS), starts);
    }

    #[test]
    fn every_word_of_the_grammar_is_in_a_table_and_every_table_word_in_the_grammar() {
        let g = Grammar::new();
        let grammar: BTreeSet<String> = g.keyword_rules().into_values().collect();
        let mut known = set(TOP.items.iter().copied());
        for b in BLOCKS {
            known.extend(set(b.items.iter().copied()));
        }
        let items = known.clone();
        known.extend(table_words(ALIGNMENTS));
        known.extend(table_words(WALL_MODELS));
        known.extend(table_words(AXES));
        known.extend(table_words(STARTS));
        known.extend(set(MARKERS.iter().copied()));
        assert_eq!(
            grammar.difference(&known).collect::<Vec<_>>(),
            Vec::<&String>::new(),
            "grammar words no table of the checker names"
        );
        assert_eq!(
            known.difference(&grammar).collect::<Vec<_>>(),
            Vec::<&String>::new(),
            "table words the grammar does not have"
        );
        // Suggestions and sweeps name items.
        for (from, to) in SYNONYMS {
            assert!(
                items.contains(*to),
                "synonym `{from}` → `{to}`: no such item"
            );
        }
        for (name, _, _) in SWEEP_PARAMS {
            assert!(items.contains(*name), "sweep parameter `{name}` is no item");
        }
    }
}
