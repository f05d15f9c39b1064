//! The syntax tree: the pest grammar in `grammar/chan.pest`, and the
//! conversion of a parse failure into a diagnostic.

use crate::diagnostic::Diagnostic;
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
            '\n' => {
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
        k_artificial => "`artificial <alpha>`",
        k_noslip => "`noslip`",
        k_dbc => "`dbc`",
        k_auto => "`auto`",
        k_off => "`off`",
        k_symplectic => "`symplectic`",
        k_verlet => "`verlet`",
        k_layers => "`layers`",
        k_over => "`over`",
        k_u => "`u`",
        // Item keywords of the blocks: one word covers them.
        _ => return None,
    })
}
