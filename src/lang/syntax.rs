//! The syntax tree: the pest grammar in `grammar/chan.pest`, the conversion
//! of a parse failure into a diagnostic, and the few ways its readers walk
//! the tree (an item's keyword, its arguments, its quantities).

use crate::lang::diagnostic::{Diagnostic, Span};
use pest::error::{ErrorVariant, InputLocation};
use pest::iterators::Pair;
use pest::Parser;
use std::fmt;

#[derive(pest_derive::Parser)]
#[grammar = "../grammar/chan.pest"]
pub struct ChanParser;

/// Parse a whole file into its `file` node.
pub fn parse(source: &str) -> Result<Pair<'_, Rule>, Diagnostic> {
    // Without it pest records only rules, not a missing literal such as `=`.
    pest::set_error_detail(true);
    match ChanParser::parse(Rule::file, source) {
        // `file` always yields exactly one pair when parsing succeeds.
        Ok(mut pairs) => Ok(pairs.next().expect("file rule")),
        Err(e) => Err(parse_error(source, e)),
    }
}

// ---- reading the tree ----------------------------------------------------------
// Every item of the grammar is `k_<keyword> ~ arguments`, and every block
// `k_<keyword> ~ name? ~ "{" ~ items ~ "}"`: its readers ask for the keyword,
// for what follows it, or for its quantities, with these.

/// The byte range a node covers.
pub fn span(node: &Pair<'_, Rule>) -> Span {
    let s = node.as_span();
    (s.start(), s.end())
}

/// An item's leading keyword (its first child).
pub fn keyword<'i>(item: &Pair<'i, Rule>) -> Option<Pair<'i, Rule>> {
    item.clone().into_inner().next()
}

/// The span of an item's leading keyword (where "duplicate" and "missing"
/// diagnostics point); the item's own span if it has no children.
pub fn keyword_span(item: &Pair<'_, Rule>) -> Span {
    keyword(item).map_or_else(|| span(item), |k| span(&k))
}

/// What follows an item's keyword: a block's name and items, an item's
/// arguments.
pub fn after_keyword<'i>(item: Pair<'i, Rule>) -> impl Iterator<Item = Pair<'i, Rule>> {
    item.into_inner().skip(1)
}

/// The first argument of an item whose grammar requires one (`density_item
/// = { k_density ~ quantity }`, `shear_item = { k_shear ~ station }`, ...).
pub fn argument(item: Pair<'_, Rule>) -> Pair<'_, Rule> {
    let rule = item.as_rule();
    after_keyword(item)
        .next()
        .unwrap_or_else(|| panic!("the grammar gives {rule:?} an argument"))
}

/// The quantities among a node's children, in order.
pub fn quantities<'i>(node: Pair<'i, Rule>) -> impl Iterator<Item = Pair<'i, Rule>> {
    node.into_inner().filter(|q| q.as_rule() == Rule::quantity)
}

/// Characters that look like nothing (or like a blank) but are not the
/// blanks the grammar takes, with their names.
const INVISIBLE: &[(char, &str)] = &[
    ('\u{feff}', "a byte-order mark (U+FEFF)"),
    ('\u{200b}', "a zero-width space (U+200B)"),
    ('\u{200c}', "a zero-width non-joiner (U+200C)"),
    ('\u{200d}', "a zero-width joiner (U+200D)"),
    ('\u{2060}', "a word joiner (U+2060)"),
    ('\u{00a0}', "a no-break space (U+00A0)"),
];

/// Problems of the text itself, found before parsing because the parser
/// would misread them: strings left open at the end of their line,
/// invisible characters inside a token, hexadecimal numbers. When
/// any is found the file is not parsed (its errors would only follow
/// from these).
pub fn lexical(source: &str) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    let bytes = source.as_bytes();
    let is_ident = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.';
    let (mut in_comment, mut string_at) = (false, None::<usize>);
    let mut chars = source.char_indices().peekable();
    let mut prev: Option<char> = None;
    while let Some((i, c)) = chars.next() {
        let next = chars.peek().map(|&(_, n)| n);
        // A lone CR ends a line too (classic Mac OS), as in the grammar.
        if c == '\n' || c == '\r' {
            if let Some(q) = string_at.take() {
                out.push(unclosed_string(source, q));
            }
            in_comment = false;
        } else if in_comment {
        } else if let Some(_q) = string_at {
            if c == '"' {
                string_at = None;
            }
        } else if c == '"' {
            string_at = Some(i);
        } else if c == '#' {
            in_comment = true;
        } else if let Some(&(_, name)) = INVISIBLE.iter().find(|(ch, _)| *ch == c) {
            // A BOM between tokens (two files put together) is a blank;
            // inside a token it splits it.
            let inside = prev.is_some_and(|p| !p.is_whitespace())
                && next.is_some_and(|n| !n.is_whitespace());
            if c != '\u{feff}' || (i > 0 && inside) {
                out.push(
                    Diagnostic::error(
                        "chan::invisible_char",
                        format!("{name} in the text"),
                        (i, i + c.len_utf8()),
                    )
                    .label("an invisible character here")
                    .help(if c == '\u{00a0}' {
                        "replace it with an ordinary space"
                    } else {
                        "delete it (editors do not show it; it often comes with pasted text)"
                    }),
                );
            }
        } else if c == '0'
            && matches!(next, Some('x' | 'X'))
            && !prev.is_some_and(is_ident)
            && bytes.get(i + 2).is_some_and(u8::is_ascii_hexdigit)
        {
            let len = source[i + 2..]
                .find(|c: char| !c.is_ascii_hexdigit())
                .map_or(source.len() - i - 2, |n| n);
            let digits = &source[i + 2..i + 2 + len];
            let help = match u128::from_str_radix(digits, 16) {
                Ok(v) => format!("chan reads decimal numbers only: write `{v}`"),
                Err(_) => "chan reads decimal numbers only: write it in decimal".to_string(),
            };
            out.push(
                Diagnostic::error(
                    "chan::hex_number",
                    format!("`{}` is a hexadecimal number", &source[i..i + 2 + len]),
                    (i, i + 2 + len),
                )
                .label("hexadecimal")
                .help(help),
            );
        }
        prev = Some(c);
    }
    if let Some(q) = string_at {
        out.push(unclosed_string(source, q));
    }
    out
}

fn unclosed_string(source: &str, at: usize) -> Diagnostic {
    let line_end = source[at..]
        .find(['\n', '\r'])
        .map_or(source.len(), |n| at + n);
    Diagnostic::error(
        "chan::unclosed_string",
        "unclosed string: this `\"` opens a string that its line never closes",
        (at, at + 1),
    )
    .label("the string starts here")
    .related(
        (line_end, line_end),
        "the line ends with the string still open",
    )
    .help("close it with `\"` on the same line (a string cannot span lines)")
}

fn parse_error(source: &str, e: pest::error::Error<Rule>) -> Diagnostic {
    if let ErrorVariant::CustomError { message } = &e.variant {
        // pest's own limits ("stack limit reached"): only deep nesting gets there.
        let at = match e.location {
            InputLocation::Pos(p) | InputLocation::Span((p, _)) => p,
        };
        let end = at + token_len(&source[at..]);
        return Diagnostic::error(
            "chan::syntax",
            format!("the file nests too deeply to parse ({message})"),
            (at, end),
        )
        .label("nested too deeply here")
        .help("blocks nest at most two deep (`channel { segment { ... } }`): close the `{` above");
    }
    let (mut start, mut end) = match e.location {
        InputLocation::Pos(p) => (p, p),
        InputLocation::Span((a, b)) => (a, b),
    };
    let mut expected = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => expected_list(positives),
        ErrorVariant::CustomError { message } => message.clone(),
    };
    // pest places the error at the start of the last rule it tried; a literal
    // that is missing further on (`=` in `at x 2 mm`) shows only in the attempts.
    if let Some(attempts) = e.parse_attempts() {
        let tokens = attempts.expected_tokens();
        if attempts.max_position > start && attempts.max_position <= source.len() {
            if let Some(words) = token_list(&tokens) {
                (start, end, expected) = (attempts.max_position, attempts.max_position, words);
            }
        } else if attempts.max_position == start
            && tokens
                .iter()
                .any(|t| format!("{t:?}") == r#"Sensitive { token: "}" }"#)
            && !expected.contains('}')
        {
            expected = format!("{expected} or `}}`");
        }
    }
    // At the end of the file, point at the end of its last line, not past
    // the final newline.
    let trimmed = source.trim_end().len();
    if start >= trimmed {
        (start, end) = (trimmed, trimmed);
    }
    // Point at the whole offending token, not just its first byte.
    let end = if end > start || start == trimmed {
        end
    } else {
        start + token_len(&source[start..])
    };
    let found = describe_token(&source[start..end]);
    let help = if start >= trimmed {
        "the file ends early: close every `{` with `}` and finish the last item".to_string()
    } else if &source[start..end] == "}" {
        "this `}` closes nothing, or an item before it is incomplete".to_string()
    } else if !source[start..end].is_ascii() {
        "names and keywords are ASCII: letters, digits, `_`, `-` and `.`".to_string()
    } else {
        format!("expected {expected}")
    };
    let mut d = Diagnostic::error("chan::syntax", format!("unexpected {found}"), (start, end))
        .label(format!("expected {expected}"))
        .help(help);
    match unbalanced_brace(source) {
        Some(Unbalanced::Unclosed(at)) => d = d.related((at, at + 1), "this `{` is never closed"),
        Some(Unbalanced::Unopened(at)) if at != start => {
            d = d.related((at, at + 1), "this `}` has no matching `{`")
        }
        _ => {}
    }
    d
}

enum Unbalanced {
    Unclosed(usize),
    Unopened(usize),
}

/// The first brace that does not pair up, skipping comments and strings.
fn unbalanced_brace(source: &str) -> Option<Unbalanced> {
    let mut open = Vec::new();
    let (mut in_comment, mut in_string) = (false, false);
    for (i, c) in source.char_indices() {
        match c {
            '\n' | '\r' => {
                in_comment = false;
                in_string = false;
            }
            _ if in_comment => {}
            '"' => in_string = !in_string,
            _ if in_string => {}
            '#' => in_comment = true,
            '{' => open.push(i),
            '}' if open.pop().is_none() => return Some(Unbalanced::Unopened(i)),
            _ => {}
        }
    }
    open.pop().map(Unbalanced::Unclosed)
}

fn token_len(rest: &str) -> usize {
    let mut chars = rest.char_indices();
    match chars.next() {
        None => 0,
        Some((_, c)) if c.is_alphanumeric() || c == '_' => rest
            .char_indices()
            .find(|&(_, c)| !(c.is_alphanumeric() || c == '_' || c == '.'))
            .map_or(rest.len(), |(i, _)| i),
        Some((_, c)) => c.len_utf8(),
    }
}

fn describe_token(tok: &str) -> String {
    if tok.is_empty() {
        "end of file".to_string()
    } else if tok.chars().all(|c| !c.is_control()) {
        format!("`{tok}`")
    } else {
        format!("character {:?}", tok.chars().next().unwrap_or(' '))
    }
}

/// Blanks and comments pest could also have taken: not worth listing.
const BLANKS: &[&str] = &[" ", "\t", "\r", "\n", "#", "\u{feff}"];

/// The literal tokens pest wanted (`=`, `by`), or None where a character
/// range shows a name or number was wanted (the rules say that better).
/// (pest does not export its token type: only its Display and Debug.)
fn token_list<T: fmt::Display + fmt::Debug>(tokens: &[T]) -> Option<String> {
    let mut words = Vec::new();
    for t in tokens {
        if !format!("{t:?}").starts_with("Sensitive") {
            return None;
        }
        let text = t.to_string();
        if !BLANKS.contains(&text.as_str()) {
            words.push(format!("`{text}`"));
        }
    }
    words.sort_unstable();
    words.dedup();
    match words.split_last()? {
        (last, []) => Some(last.clone()),
        (last, rest) => Some(format!("{} or {}", rest.join(", "), last)),
    }
}

/// A readable list of what the parser wanted, in the language's words.
fn expected_list(rules: &[Rule]) -> String {
    let mut words: Vec<&str> = rules.iter().filter_map(|r| rule_word(*r)).collect();
    words.sort_unstable();
    words.dedup();
    match words.len() {
        0 => "a keyword".to_string(),
        1 => words[0].to_string(),
        n if n > 8 => "an item of this block or `}`".to_string(),
        _ => {
            let (last, rest) = words.split_last().unwrap();
            format!("{} or {}", rest.join(", "), last)
        }
    }
}

fn rule_word(r: Rule) -> Option<&'static str> {
    use Rule::*;
    Some(match r {
        EOI => "end of file",
        number => "a number",
        quantity => "a number with a unit",
        unit => "a unit",
        name => "a name",
        string => "a quoted string",
        alignment => "`centre` or `bottom`",
        axis => "`y` or `z`",
        station => "`at x = <position>`",
        verlet => "`verlet`",
        k_by => "`by`",
        k_at => "`at`",
        k_x => "`x`",
        k_along => "`along`",
        k_every => "`every`",
        k_laminar => "`laminar`",
        k_tensor => "`tensor`",
        k_plain => "`plain`",
        k_corrected => "`corrected`",
        k_artificial => "`artificial <alpha>`",
        k_noslip => "`noslip`",
        k_dbc => "`dbc`",
        k_auto => "`auto`",
        k_off => "`off`",
        k_on => "`on`",
        k_symplectic => "`symplectic`",
        k_verlet => "`verlet`",
        k_layers => "`layers`",
        k_over => "`over`",
        k_u => "`u`",
        // Item keywords of the blocks: one word covers them.
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn codes(src: &str) -> Vec<&'static str> {
        lexical(src).iter().map(|d| d.code).collect()
    }

    #[test]
    fn lexical_problems_are_named() {
        assert_eq!(codes("force 0x10 m/s2\n"), ["chan::hex_number"]);
        // Not at a token start: `a0x1` is a name.
        assert!(codes("case a0x1\n").is_empty());
        assert_eq!(codes("output \"a {\n}\n"), ["chan::unclosed_string"]);
        assert_eq!(codes("output \"a"), ["chan::unclosed_string"]);
        assert!(codes("output \"a\" { }\n# \"x\n").is_empty());
        assert_eq!(codes("force 1\u{feff}000 m/s2\n"), ["chan::invisible_char"]);
        // A BOM at the start or between tokens is a blank.
        assert!(codes("\u{feff}case a\n\u{feff}dimensions 2\n").is_empty());
        assert_eq!(codes("case\u{a0}a\n"), ["chan::invisible_char"]);
    }

    #[test]
    fn a_lone_cr_ends_a_comment() {
        let lf = "# a comment\ncase a\ndimensions 2\n";
        let cr = lf.replace('\n', "\r");
        let names = |src: &str| {
            let file = parse(src).unwrap();
            file.into_inner()
                .map(|p| format!("{:?}", p.as_rule()))
                .collect::<Vec<_>>()
        };
        assert_eq!(names(&cr), names(lf));
    }
}
