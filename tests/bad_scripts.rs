//! Every file in tests/bad/ is a malformed case. Each says which diagnostic it
//! must produce and exactly where, so a wrong code or a drifted span fails.
//!
//! A `.chan` file states its expectations in its leading comments:
//!
//! ```text
//! # expect: chan::unknown_keyword at "densty"     text at the primary span
//! # expect: chan::syntax at "}"#2                 2nd occurrence after the header
//! # expect: chan::missing_item at 0..0            byte offsets into the file
//! # expect: chan::missing_item at eof             empty span at the end of the text
//! # label: "did you mean `density`?"              substrings of the diagnostic
//! # help: "belongs inside"                         matched by the expect above
//! # message: "twice"
//! # warning: chan::mach at "1e-9 m/s"            a warning, not an error
//! ```
//!
//! `expect` wants an error at the span, `warning` a warning; `label`,
//! `help` and `message` belong to the `expect` or `warning` above them. A
//! file whose expectations are all warnings must check clean otherwise: the
//! case is accepted, with those warnings.
//!
//! Quoted text is searched for after the last directive line; if it occurs
//! more than once there, `#N` must say which. Files that cannot hold a
//! comment (empty, binary, not UTF-8) have their expectations in
//! tests/bad/expect.txt as `FILE: CODE at SPEC`.

use chan::lang::check::check_bytes;
use chan::lang::diagnostic::{render, Diagnostic};
use std::collections::BTreeMap;
use std::path::Path;

const MIN_FILES: usize = 35;
const SIDECAR: &str = "expect.txt";

#[derive(Debug, Clone, PartialEq)]
enum Where {
    /// Text at the span, with a 1-based occurrence index when given.
    Text(String, Option<usize>),
    Bytes(usize, usize),
    Eof,
}

#[derive(Debug, Default)]
struct Expect {
    /// A warning (`# warning:`) rather than an error (`# expect:`).
    warning: bool,
    code: String,
    at: Option<Where>,
    label: Vec<String>,
    help: Vec<String>,
    message: Vec<String>,
}

/// The text between the first and the last `"` of `s`.
fn quoted(s: &str) -> Result<String, String> {
    let s = s.trim();
    match (s.find('"'), s.rfind('"')) {
        (Some(0), Some(b)) if b > 0 && b == s.len() - 1 => Ok(s[1..b].to_string()),
        _ => Err(format!("expected a quoted string, found `{s}`")),
    }
}

/// `CODE at SPEC`.
fn parse_expect(s: &str) -> Result<Expect, String> {
    let (code, spec) = s
        .trim()
        .split_once(" at ")
        .ok_or_else(|| format!("`{s}`: expected `CODE at SPEC`"))?;
    if !code.starts_with("chan::") || code.contains(' ') {
        return Err(format!("`{code}` is not a diagnostic code"));
    }
    let spec = spec.trim();
    let at = if spec == "eof" {
        Where::Eof
    } else if spec.starts_with('"') {
        // `"text"` or `"text"#N`
        let (text, nth) = match spec.rsplit_once("\"#") {
            Some((t, n)) if n.chars().all(|c| c.is_ascii_digit()) && !n.is_empty() => {
                let n: usize = n.parse().map_err(|e| format!("{e}"))?;
                if n == 0 {
                    return Err("occurrences count from 1".into());
                }
                (format!("{t}\""), Some(n))
            }
            _ => (spec.to_string(), None),
        };
        let text = quoted(&text)?;
        if text.is_empty() {
            return Err("an empty span needs byte offsets or `eof`".into());
        }
        Where::Text(text, nth)
    } else {
        let (a, b) = spec
            .split_once("..")
            .ok_or_else(|| format!("bad span `{spec}`"))?;
        let a = a.parse().map_err(|_| format!("bad span `{spec}`"))?;
        let b = b.parse().map_err(|_| format!("bad span `{spec}`"))?;
        Where::Bytes(a, b)
    };
    Ok(Expect {
        code: code.to_string(),
        at: Some(at),
        ..Expect::default()
    })
}

const DIRECTIVES: &[&str] = &["expect", "warning", "label", "help", "message"];

/// The expectations in a file's header and the byte offset where its body
/// (the part quoted text is searched in) starts.
fn parse_header(text: &str) -> Result<(Vec<Expect>, usize), String> {
    let mut expects: Vec<Expect> = Vec::new();
    let mut body = 0;
    let bom = if text.starts_with('\u{feff}') { 3 } else { 0 };
    let mut offset = bom;
    let mut in_header = true;
    for line in text[bom..].split_inclusive('\n') {
        let start = offset;
        offset += line.len();
        let l = line.trim_end_matches(['\n', '\r']);
        let directive = l.strip_prefix("# ").and_then(|rest| {
            let (word, arg) = rest.split_once(':')?;
            DIRECTIVES
                .contains(&word.trim())
                .then_some((word.trim(), arg))
        });
        // A misspelt directive must not be read as a plain comment.
        if directive.is_none()
            && DIRECTIVES
                .iter()
                .any(|d| l.trim_start_matches(['#', ' ']).starts_with(d))
            && l.starts_with('#')
        {
            return Err(format!("malformed directive at byte {start}: `{l}`"));
        }
        let Some((word, arg)) = directive else {
            if !l.starts_with('#') {
                in_header = false;
            }
            continue;
        };
        if !in_header {
            return Err(format!("directive after the header at byte {start}: `{l}`"));
        }
        body = offset;
        match word {
            "expect" => expects.push(parse_expect(arg)?),
            "warning" => expects.push(Expect {
                warning: true,
                ..parse_expect(arg)?
            }),
            _ => {
                let last = expects
                    .last_mut()
                    .ok_or_else(|| format!("`# {word}:` before any `# expect:` or `# warning:`"))?;
                let q = quoted(arg)?;
                match word {
                    "label" => last.label.push(q),
                    "help" => last.help.push(q),
                    _ => last.message.push(q),
                }
            }
        }
    }
    Ok((expects, body))
}

/// The sidecar: file name → its expectations.
fn parse_sidecar(text: &str) -> Result<BTreeMap<String, Vec<Expect>>, String> {
    let mut map: BTreeMap<String, Vec<Expect>> = BTreeMap::new();
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (file, rest) = line
            .split_once(':')
            .filter(|(f, _)| !f.contains(' '))
            .ok_or_else(|| format!("{SIDECAR}: `{line}`: expected `FILE: CODE at SPEC`"))?;
        map.entry(file.to_string())
            .or_default()
            .push(parse_expect(rest)?);
    }
    Ok(map)
}

fn resolve(at: &Where, text: &str, body: usize) -> Result<(usize, usize), String> {
    match at {
        Where::Bytes(a, b) => Ok((*a, *b)),
        Where::Eof => {
            let end = text.trim_end().len();
            Ok((end, end))
        }
        Where::Text(t, nth) => {
            let hits: Vec<usize> = text[body..]
                .match_indices(t.as_str())
                .map(|(i, _)| body + i)
                .collect();
            let i = match (hits.len(), nth) {
                (0, _) => return Err(format!("{t:?} does not occur in the file's body")),
                (1, None) => hits[0],
                (n, None) => return Err(format!("{t:?} occurs {n} times: add `#N` to say which")),
                (n, Some(k)) if *k > n => {
                    return Err(format!("{t:?} occurs {n} times, not {k}"));
                }
                (_, Some(k)) => hits[k - 1],
            };
            Ok((i, i + t.len()))
        }
    }
}

fn show(diags: &[Diagnostic], text: &str) -> String {
    diags
        .iter()
        .map(|d| {
            format!(
                "    {:?} {} {}..{} {:?}: {} [label: {}] [help: {}]\n",
                d.severity,
                d.code,
                d.span.0,
                d.span.1,
                text.get(d.span.0..d.span.1).unwrap_or("<not in text>"),
                d.message,
                d.label,
                d.help.as_deref().unwrap_or("")
            )
        })
        .collect()
}

/// Check one file against its expectations; Err says what is wrong.
fn verify(bytes: &[u8], expects: &[Expect], body: usize) -> Result<(), String> {
    if expects.is_empty() {
        return Err("no expectation".into());
    }
    let (text, checked) = check_bytes(bytes);
    let mut problems = Vec::new();
    let only_warnings = expects.iter().all(|e| e.warning);
    if only_warnings {
        if let Some(e) = checked.diagnostics.iter().find(|d| d.is_error()) {
            problems.push(format!(
                "only warnings expected, but {} is an error",
                e.code
            ));
        }
        if checked.case.is_none() {
            problems.push("the case was refused".to_string());
        }
    } else if checked.case.is_some() || !checked.has_errors() {
        problems.push("the case was accepted".to_string());
    }
    for d in &checked.diagnostics {
        let (a, b) = d.span;
        if !(a <= b && b <= text.len() && text.is_char_boundary(a) && text.is_char_boundary(b)) {
            problems.push(format!("{} has span {a}..{b} outside the text", d.code));
        }
    }
    let rendered = render(&checked.diagnostics, "bad.chan", &text, false);
    for e in expects {
        let at = match resolve(e.at.as_ref().unwrap(), &text, body) {
            Ok(at) => at,
            Err(msg) => {
                problems.push(format!("{}: {msg}", e.code));
                continue;
            }
        };
        let Some(d) = checked
            .diagnostics
            .iter()
            .find(|d| d.code == e.code && d.span == at && d.is_error() != e.warning)
        else {
            problems.push(format!(
                "no {} {} at {}..{} {:?}",
                if e.warning { "warning" } else { "error" },
                e.code,
                at.0,
                at.1,
                text.get(at.0..at.1).unwrap_or("<not in text>")
            ));
            continue;
        };
        let checks = [
            ("label", &e.label, d.label.as_str()),
            ("help", &e.help, d.help.as_deref().unwrap_or("")),
            ("message", &e.message, d.message.as_str()),
        ];
        for (what, wanted, actual) in checks {
            for w in wanted {
                if !actual.contains(w.as_str()) {
                    problems.push(format!("{} {what} {actual:?} lacks {w:?}", e.code));
                }
            }
        }
        if !rendered.contains(&e.code) {
            problems.push(format!("the rendering does not show {}", e.code));
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{}\n  diagnostics:\n{}",
            problems.join("\n  "),
            show(&checked.diagnostics, &text)
        ))
    }
}

#[test]
fn bad_scripts_give_their_diagnostics() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad");
    let sidecar = std::fs::read_to_string(dir.join(SIDECAR)).expect("tests/bad/expect.txt");
    let mut sidecar = parse_sidecar(&sidecar).unwrap();
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n != SIDECAR)
        .collect();
    names.sort();
    assert!(
        names.len() >= MIN_FILES,
        "tests/bad holds {} scripts, fewer than {MIN_FILES}",
        names.len()
    );
    let mut failures = Vec::new();
    for name in &names {
        let bytes = std::fs::read(dir.join(name)).unwrap();
        let from_header = std::str::from_utf8(&bytes)
            .map_err(|e| e.to_string())
            .and_then(parse_header);
        let from_sidecar = sidecar.remove(name);
        let result = match (from_header, from_sidecar) {
            (Ok((h, _)), Some(_)) if !h.is_empty() => {
                Err("has expectations both in its header and in expect.txt".into())
            }
            (Ok((h, body)), None) => verify(&bytes, &h, body),
            (Err(e), None) => Err(e),
            (_, Some(s)) => verify(&bytes, &s, 0),
        };
        if let Err(e) = result {
            failures.push(format!("{name}: {e}"));
        }
    }
    for orphan in sidecar.keys() {
        failures.push(format!("{SIDECAR} names {orphan}, which does not exist"));
    }
    assert!(
        failures.is_empty(),
        "{} of {} bad scripts failed:\n{}",
        failures.len(),
        names.len(),
        failures.join("\n")
    );
}

/// The harness itself must reject what it cannot confirm.
#[test]
fn wrong_expectations_fail() {
    let text = "# expect: chan::bad_dimensions at \"4\"\ncase a\ndimensions 4\n";
    let (e, body) = parse_header(text).unwrap();
    verify(text.as_bytes(), &e, body).unwrap();
    let wrong = [
        // wrong code, wrong text, ambiguous text, missing occurrence, wrong bytes
        "# expect: chan::syntax at \"4\"\ncase a\ndimensions 4\n",
        "# expect: chan::bad_dimensions at \"dimensions\"\ncase a\ndimensions 4\n",
        "# expect: chan::bad_dimensions at \"a\"\ncase a\ndimensions 4\n",
        "# expect: chan::bad_dimensions at \"4\"#2\ncase a\ndimensions 4\n",
        "# expect: chan::bad_dimensions at 0..1\ncase a\ndimensions 4\n",
        "# expect: chan::bad_dimensions at \"4\"\n# help: \"no such help\"\ncase a\ndimensions 4\n",
        // an error expected as a warning
        "# warning: chan::bad_dimensions at \"4\"\ncase a\ndimensions 4\n",
        // no expectation at all; a case that checks clean
        "# just a comment\ncase a\ndimensions 4\n",
        "# expect: chan::bad_dimensions at \"2\"\ncase a\ndimensions 2\n",
    ];
    for w in wrong {
        let failed = parse_header(w).and_then(|(e, body)| verify(w.as_bytes(), &e, body));
        assert!(failed.is_err(), "accepted: {w}");
    }
    for malformed in [
        "# expect chan::syntax at \"x\"\nx\n",
        "# expect: syntax at \"x\"\nx\n",
        "# expect: chan::syntax at \"\"\nx\n",
        "# help: \"x\"\nx\n",
        "x\n# expect: chan::syntax at \"x\"\n",
    ] {
        assert!(parse_header(malformed).is_err(), "parsed: {malformed}");
    }
    for malformed in [
        "a.bin chan::empty at 0..0",
        "a.bin: empty at 0..0",
        "a.bin: chan::empty 0..0",
        "a.bin: chan::empty at 0-0",
    ] {
        assert!(parse_sidecar(malformed).is_err(), "parsed: {malformed}");
    }
    let e = &parse_sidecar("a.bin: chan::not_utf8 at 0..3").unwrap()["a.bin"];
    verify(b"\xff", e, 0).unwrap();
    assert!(verify(
        b"\xff",
        &parse_sidecar("a.bin: chan::not_utf8 at 1..4").unwrap()["a.bin"],
        0
    )
    .is_err());
}

/// Lines too long to commit: a span past column 65,535 once panicked in the
/// renderer (miette pads with `{:width$}`, a u16). Each must give its error,
/// render without a panic, and say the span's true line and column.
#[test]
fn long_single_lines_render() {
    let cases: [(String, &str, &str); 3] = [
        // The missing items are reported at the end of the one line.
        (
            format!("case {}", "a".repeat(1_000_000)),
            "chan::missing_item",
            ":1:1000006]",
        ),
        (
            format!("channel {}", "{".repeat(100_000)),
            "chan::syntax",
            ":1:10]",
        ),
        (
            format!("case a\ndimensions 2\n{}densty", " ".repeat(70_000)),
            "chan::unknown_keyword",
            ":3:70001]",
        ),
    ];
    for (text, code, at) in &cases {
        let (text, checked) = check_bytes(text.as_bytes());
        assert!(checked.case.is_none() && checked.has_errors());
        let rendered =
            std::panic::catch_unwind(|| render(&checked.diagnostics, "long.chan", &text, false))
                .unwrap_or_else(|_| {
                    panic!("the renderer panicked on a line of {} bytes", text.len())
                });
        assert!(
            checked.diagnostics.iter().any(|d| d.code == *code),
            "no {code}:\n{rendered}"
        );
        assert!(rendered.contains(at), "no `{at}` in:\n{rendered}");
        assert!(
            rendered.lines().all(|l| l.chars().count() < 400),
            "a rendered line is longer than a screen:\n{}",
            &rendered[..rendered.len().min(2000)]
        );
    }
}

/// Classic Mac OS line ends (a lone CR): once the first comment swallowed
/// the whole file ("the case is empty"). The case reads as with LF.
#[test]
fn cr_only_line_ends_read_like_lf() {
    let lf = "# a comment on the first line\ncase plates\ndimensions 2\n\
              fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }\n\
              channel { segment { length 1 mm  gap 0.4 mm }  walls 4 layers }  # trailing\n\
              periodic\nforce 0.001 m/s2\nparticles { spacing 2e-5 m }\ntime { end 1 s }\n";
    let cr = lf.replace('\n', "\r");
    let (_, from_lf) = check_bytes(lf.as_bytes());
    let (_, from_cr) = check_bytes(cr.as_bytes());
    assert!(from_lf.case.is_some(), "{:?}", from_lf.diagnostics);
    assert!(from_cr.case.is_some(), "{:?}", from_cr.diagnostics);
    assert_eq!(from_cr.case, from_lf.case);
}
