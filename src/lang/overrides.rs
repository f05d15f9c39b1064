//! `--set KEY=VALUE`: a case's items overridden for one check or run. Each
//! override rewrites the item's text in the source (or adds the item), and
//! the result is checked like any file, so an override gets every check
//! and diagnostic the file's own text would; a diagnostic that points into
//! an override's text names it.

use crate::lang::diagnostic::Diagnostic;
use crate::lang::diagnostic::Span;
use crate::lang::syntax::{self, Rule};
use pest::iterators::Pair;

/// The keys `--set` takes: (key, the block it lives in, what it sets).
/// A key is the item's own keyword; `viscosity` is the fluid's ν (as in
/// `sweep viscosity`), not the physics model.
pub const KEYS: &[(&str, Option<&str>, &str)] = &[
    ("end", Some("time"), "end time, e.g. end=0.2s"),
    ("cfl", Some("time"), "CFL number, e.g. cfl=0.1"),
    (
        "steady",
        Some("time"),
        "steady stop, e.g. steady=1e-4 or steady=1e-4 over 0.1 s",
    ),
    (
        "spacing",
        Some("particles"),
        "particle spacing dp, e.g. spacing=4e-5m",
    ),
    (
        "smoothing",
        Some("particles"),
        "smoothing coefficient, e.g. smoothing=1.2",
    ),
    ("force", None, "body force, e.g. force=0.002m/s2"),
    (
        "initial",
        None,
        "initial state, e.g. initial=developed (`chan run --from DIR` starts from a run)",
    ),
    (
        "density",
        Some("fluid"),
        "fluid density, e.g. density=998kg/m3",
    ),
    (
        "viscosity",
        Some("fluid"),
        "kinematic viscosity, e.g. viscosity=1e-6m2/s",
    ),
    (
        "sound",
        Some("physics"),
        "sound speed, e.g. sound=0.5m/s or sound=auto",
    ),
    (
        "diffusion",
        Some("physics"),
        "density diffusion δ, e.g. diffusion=0.1 or diffusion=off",
    ),
    (
        "shifting",
        Some("physics"),
        "particle shifting, e.g. shifting=on or shifting=off",
    ),
    ("walls", Some("channel"), "wall layers, e.g. walls=5"),
    (
        "start",
        Some("channel"),
        "x of the channel start, e.g. start=0mm",
    ),
    (
        "velocity",
        Some("inlet"),
        "inlet velocity, e.g. velocity=1e-4m/s",
    ),
    (
        "pressure",
        Some("outlet"),
        "outlet pressure, e.g. pressure=0Pa",
    ),
    (
        "vtk",
        Some("output"),
        "VTK interval, e.g. vtk=0.1s or vtk=off",
    ),
];

/// One `--set`, parsed.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    pub key: &'static str,
    /// The item's value as it will be written in the case.
    pub value: String,
}

impl Override {
    /// `key=value`, for the report and the messages.
    pub fn text(&self) -> String {
        format!("{}={}", self.key, self.value)
    }
}

/// `KEY=VALUE` (blanks around `=` and inside the value allowed: `end=0.2 s`).
pub fn parse(arg: &str) -> Result<Override, String> {
    let keys: Vec<&str> = KEYS.iter().map(|k| k.0).collect();
    let Some((key, value)) = arg.split_once('=') else {
        return Err(format!(
            "--set `{arg}`: expected KEY=VALUE, e.g. --set end=0.2s (keys: {})",
            keys.join(", ")
        ));
    };
    let (key, value) = (key.trim(), value.trim());
    let Some(&(k, _, _)) = KEYS.iter().find(|(k, _, _)| *k == key) else {
        let near = keys
            .iter()
            .map(|k| (strsim::damerau_levenshtein(key, k), *k))
            .filter(|&(d, _)| d <= 2)
            .min()
            .map_or(String::new(), |(_, k)| format!("did you mean `{k}`? "));
        return Err(format!(
            "--set `{arg}`: `{key}` is not a key --set takes; {near}the keys are: {}",
            keys.join(", ")
        ));
    };
    if value.is_empty() {
        return Err(format!("--set `{arg}`: the value is empty"));
    }
    if value.contains(['\n', '\r', '{', '}', '#', '"']) {
        return Err(format!(
            "--set `{arg}`: a value is one item's value (no braces, quotes, comments or line breaks)"
        ));
    }
    // `vtk=0.1s` is `vtk every 0.1 s`.
    let value = if k == "vtk" && value != "off" && !value.starts_with("every") {
        format!("every {value}")
    } else {
        value.to_string()
    };
    Ok(Override { key: k, value })
}

/// The source with the overrides written in, and the span each override's
/// text has in it. A source that does not parse comes back as it is (the
/// checker reports its syntax error).
pub fn apply(source: &str, sets: &[Override]) -> (String, Vec<Span>) {
    let Ok(file) = syntax::parse(source) else {
        return (source.to_string(), Vec::new());
    };
    // (range replaced, text, override index); inserts have an empty range.
    let mut edits: Vec<(Span, String, usize)> = Vec::new();
    let mut items: Vec<String> = Vec::new();
    for (n, o) in sets.iter().enumerate() {
        let block = KEYS.iter().find(|k| k.0 == o.key).and_then(|k| k.1);
        let item = format!("{} {}", o.key, o.value);
        let edit = match block {
            None => find(file.clone(), o.key).map(|sp| (sp, item.clone())),
            Some(b) => match find_block(file.clone(), b) {
                Some(blk) => match find(blk.clone(), o.key) {
                    Some(sp) => Some((sp, item.clone())),
                    // Before the block's closing brace.
                    None => {
                        let end = blk.as_span().end() - 1;
                        Some(((end, end), format!(" {item} ")))
                    }
                },
                None => None,
            },
        };
        let edit = edit.unwrap_or_else(|| {
            let end = source.len();
            let text = match block {
                Some(b) => format!("\n{b} {{ {item} }}\n"),
                None => format!("\n{item}\n"),
            };
            ((end, end), text)
        });
        edits.push((edit.0, edit.1, n));
        items.push(item);
    }
    // Later edits first, so earlier offsets stay valid; then the spans of
    // the inserted texts, shifted by the edits before them.
    let mut order: Vec<usize> = (0..edits.len()).collect();
    order.sort_by_key(|&i| (edits[i].0 .0, i));
    let mut out = String::with_capacity(source.len() + 64);
    let mut spans = vec![(0, 0); sets.len()];
    let mut at = 0;
    for &i in &order {
        let ((a, b), text, n) = (&edits[i].0, &edits[i].1, edits[i].2);
        if *a < at {
            // Two overrides of one item: the later one wins, the earlier
            // has nothing left to replace.
            continue;
        }
        out.push_str(&source[at..*a]);
        // The item's own text, inside a block added for it.
        let start = out.len() + text.find(items[i].as_str()).unwrap_or(0);
        out.push_str(text);
        spans[n] = (start, start + items[i].len());
        at = *b;
    }
    out.push_str(&source[at..]);
    (out, spans)
}

/// The first item of `rule`'s keyword `key` directly inside `p`.
fn find(p: Pair<'_, Rule>, key: &str) -> Option<Span> {
    p.into_inner()
        .find(|it| {
            it.as_rule() != Rule::name
                && !matches!(
                    it.as_rule(),
                    Rule::unknown_top
                        | Rule::unknown_fluid
                        | Rule::unknown_channel
                        | Rule::unknown_time
                        | Rule::unknown_physics
                        | Rule::unknown_particles
                        | Rule::unknown_output
                        | Rule::unknown_inlet
                        | Rule::unknown_outlet
                        | Rule::viscosity_model
                )
                && syntax::keyword(it).is_some_and(|k| k.as_str() == key)
        })
        .map(|it| syntax::span(&it))
}

/// The first block `name { ... }` of the file.
fn find_block<'a>(file: Pair<'a, Rule>, name: &str) -> Option<Pair<'a, Rule>> {
    file.into_inner().find(|it| {
        it.as_str().starts_with(name)
            && syntax::keyword(it).is_some_and(|k| k.as_str() == name)
            && it.as_str().trim_end().ends_with('}')
    })
}

/// Check a source with the overrides written in: the text the diagnostics
/// point into and the outcome, whose case records the overrides.
pub fn check(source: &str, sets: &[Override]) -> (String, crate::lang::check::Checked) {
    let (text, spans) = apply(source, sets);
    let mut checked = crate::lang::check::check_source(&text);
    name_in(&mut checked.diagnostics, sets, &spans);
    if let Some(case) = checked.case.as_mut() {
        case.overrides = sets.iter().map(Override::text).collect();
    }
    (text, checked)
}

/// Says, in each diagnostic that points into an override's text, which
/// override it comes from.
pub fn name_in(diags: &mut [Diagnostic], sets: &[Override], spans: &[Span]) {
    for d in diags {
        let from = spans
            .iter()
            .position(|&(a, b)| d.span.0 >= a && d.span.1 <= b && b > a);
        if let Some(n) = from {
            let note = format!("from --set {}", sets[n].text());
            d.label = if d.label.is_empty() {
                note
            } else {
                format!("{} ({note})", d.label)
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CASE: &str =
        "case a\ndimensions 2\nfluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }\n\
        time { end 5 s }\noutput \"out/{x}\" { vtk every 1 s }\n";

    #[test]
    fn replaces_an_item_or_adds_it() {
        let sets = [
            parse("end=0.2 s").unwrap(),
            parse("cfl = 0.1").unwrap(),
            parse("vtk=0.5s").unwrap(),
            parse("force=1e-3 m/s2").unwrap(),
            parse("sound=auto").unwrap(),
        ];
        let (text, spans) = apply(CASE, &sets);
        assert!(text.contains("time { end 0.2 s  cfl 0.1 }"), "{text}");
        assert!(text.contains("{ vtk every 0.5s }"), "{text}");
        assert!(text.contains("\nforce 1e-3 m/s2\n"), "{text}");
        assert!(text.contains("\nphysics { sound auto }\n"), "{text}");
        for (o, &(a, b)) in sets.iter().zip(&spans) {
            assert_eq!(&text[a..b], format!("{} {}", o.key, o.value), "{text}");
        }
    }

    #[test]
    fn refuses_what_is_not_one_value() {
        assert!(parse("end").is_err());
        assert!(parse("ends=1s").unwrap_err().contains("did you mean `end`"));
        assert!(parse("end=").is_err());
        assert!(parse("end=1 s } time { end 2 s").is_err());
    }
}
