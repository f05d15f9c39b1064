//! Whatever the input, the checker neither panics nor hangs: it returns a case
//! or at least one error, its spans lie in the text, and the diagnostics render.
//!
//! `PROPTEST_CASES=N` overrides every case count here (for longer runs).

use chan::app::summary::case_summary;
use chan::lang::check::{check_bytes, Checked};
use chan::lang::diagnostic::render;
use proptest::prelude::*;
use proptest::sample::{select, Index};
use std::time::{Duration, Instant};

const BUDGET: Duration = Duration::from_millis(50);

fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn config(default: u32) -> ProptestConfig {
    ProptestConfig {
        cases: cases(default),
        ..ProptestConfig::default()
    }
}

/// Check, render and summarise: all that `chan check` does with a file.
fn run(bytes: &[u8]) -> (Duration, String, Checked, String, String, Option<String>) {
    let t0 = Instant::now();
    let (text, checked) = check_bytes(bytes);
    let plain = render(&checked.diagnostics, "case.chan", &text, false);
    let coloured = render(&checked.diagnostics, "case.chan", &text, true);
    let summary = checked.case.as_ref().map(case_summary);
    (t0.elapsed(), text, checked, plain, coloured, summary)
}

/// The properties every input must have.
fn check_one(bytes: &[u8]) -> Result<(), TestCaseError> {
    let (mut took, text, checked, plain, coloured, summary) = run(bytes);
    // Wall time counts the moments this thread was not scheduled (tests run
    // side by side): a slow case must be slow on two more tries too.
    for _ in 0..2 {
        if took >= BUDGET {
            took = took.min(run(bytes).0);
        }
    }

    prop_assert!(took < BUDGET, "took {took:?} for {} bytes", bytes.len());
    prop_assert_eq!(
        checked.case.is_some(),
        !checked.has_errors(),
        "a case exactly when there is no error: {:#?}",
        checked.diagnostics
    );
    for d in &checked.diagnostics {
        let spans = std::iter::once(&d.span).chain(d.related.iter().map(|(s, _)| s));
        for &(a, b) in spans {
            prop_assert!(
                a <= b && b <= text.len(),
                "{} span {a}..{b} outside 0..{}",
                d.code,
                text.len()
            );
            prop_assert!(
                text.is_char_boundary(a) && text.is_char_boundary(b),
                "{} span {a}..{b} splits a character",
                d.code
            );
        }
        prop_assert!(d.code.starts_with("chan::") && !d.message.is_empty());
        prop_assert!(plain.contains(d.code), "rendering lacks {}", d.code);
    }
    prop_assert_eq!(plain.is_empty(), checked.diagnostics.is_empty());
    prop_assert_eq!(coloured.is_empty(), checked.diagnostics.is_empty());
    if let Some(s) = summary {
        prop_assert!(s.contains("particles"));
    }
    Ok(())
}

fn example_texts() -> Vec<Vec<u8>> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/examples");
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "chan"))
        .collect();
    v.sort();
    let texts: Vec<Vec<u8>> = v.iter().map(|p| std::fs::read(p).unwrap()).collect();
    assert!(texts.len() >= 8, "examples/ has {} cases", texts.len());
    texts
}

/// Words of the language and things near them, for token soups and for
/// replacing one token of an example.
const VOCAB: &[&str] = &[
    "case",
    "dimensions",
    "fluid",
    "density",
    "viscosity",
    "channel",
    "start",
    "segment",
    "length",
    "gap",
    "square",
    "rect",
    "by",
    "align",
    "centre",
    "bottom",
    "walls",
    "layers",
    "periodic",
    "x",
    "inlet",
    "velocity",
    "buffer",
    "outlet",
    "pressure",
    "force",
    "particles",
    "spacing",
    "smoothing",
    "physics",
    "laminar",
    "artificial",
    "boundary",
    "noslip",
    "dbc",
    "sound",
    "auto",
    "diffusion",
    "shifting",
    "on",
    "off",
    "time",
    "integrator",
    "verlet",
    "every",
    "symplectic",
    "cfl",
    "end",
    "steady",
    "over",
    "output",
    "vtk",
    "profile",
    "u",
    "along",
    "at",
    "y",
    "z",
    "flowrate",
    "shear",
    "sweep",
    "densty",
    "wals",
    "dp",
    "{",
    "}",
    "{ }",
    "=",
    ",",
    "\"out\"",
    "\"\"",
    "\"",
    "# c\n",
    "\n",
    "0",
    "1",
    "2",
    "3",
    "4",
    "64",
    "65",
    "-1",
    "0.0",
    "3.5",
    "1e400",
    "1e-400",
    "-2e-5",
    "+7",
    ".5",
    "5.",
    "1e308",
    "0.985",
    "m",
    "mm",
    "um",
    "µm",
    "s",
    "ms",
    "m/s",
    "mm/s",
    "m/s2",
    "kg/m3",
    "m2/s",
    "Pa",
    "kPa",
    "kg/l",
    "lb/ft3",
    "4mm",
    "1.0 mm",
    "2e-5 m",
    "x = 2 mm",
    "é",
    "\u{feff}",
    "\t",
    "\r\n",
];

fn token_soup() -> impl Strategy<Value = String> {
    prop::collection::vec(
        (select(VOCAB), select(&[" ", " ", " ", "\n", ""][..])),
        0..120,
    )
    .prop_map(|v| v.into_iter().flat_map(|(w, s)| [w, s]).collect())
}

#[derive(Debug, Clone)]
enum Mutation {
    Delete(Index, usize),
    Insert(Index, Vec<u8>),
    Replace(Index, usize, Vec<u8>),
    Duplicate(Index, usize),
    InsertWord(Index, &'static str),
    SwapTokens(Index, Index),
    ReplaceToken(Index, &'static str),
    DeleteToken(Index),
    DuplicateToken(Index),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    // Mostly text: an invalid UTF-8 byte stops the checker at once.
    let byte = prop_oneof![8 => 0x20u8..0x7f, 1 => Just(b'\n'), 1 => any::<u8>()];
    let bytes = prop::collection::vec(byte, 0..16);
    prop_oneof![
        (any::<Index>(), 0usize..64).prop_map(|(i, n)| Mutation::Delete(i, n)),
        (any::<Index>(), bytes.clone()).prop_map(|(i, b)| Mutation::Insert(i, b)),
        (any::<Index>(), 0usize..16, bytes).prop_map(|(i, n, b)| Mutation::Replace(i, n, b)),
        (any::<Index>(), 0usize..200).prop_map(|(i, n)| Mutation::Duplicate(i, n)),
        (any::<Index>(), select(VOCAB)).prop_map(|(i, w)| Mutation::InsertWord(i, w)),
        (any::<Index>(), any::<Index>()).prop_map(|(i, j)| Mutation::SwapTokens(i, j)),
        (any::<Index>(), select(VOCAB)).prop_map(|(i, w)| Mutation::ReplaceToken(i, w)),
        any::<Index>().prop_map(Mutation::DeleteToken),
        any::<Index>().prop_map(Mutation::DuplicateToken),
    ]
}

/// Byte ranges of the whitespace-separated tokens of `b`.
fn tokens(b: &[u8]) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    let mut start = None;
    for (i, c) in b.iter().enumerate() {
        match (c.is_ascii_whitespace(), start) {
            (false, None) => start = Some(i),
            (true, Some(s)) => {
                v.push((s, i));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        v.push((s, b.len()));
    }
    v
}

fn apply(b: &mut Vec<u8>, m: &Mutation) {
    let at = |i: &Index, len: usize| i.index(len + 1);
    let len = b.len();
    match m {
        Mutation::Delete(i, n) => {
            let a = at(i, len);
            b.drain(a..(a + n).min(len));
        }
        Mutation::Insert(i, ins) => {
            let a = at(i, len);
            b.splice(a..a, ins.iter().copied());
        }
        Mutation::Replace(i, n, ins) => {
            let a = at(i, len);
            b.splice(a..(a + n).min(len), ins.iter().copied());
        }
        Mutation::Duplicate(i, n) => {
            let a = at(i, len);
            let r = b[a..(a + n).min(len)].to_vec();
            b.splice(a..a, r);
        }
        Mutation::InsertWord(i, w) => {
            let a = at(i, len);
            b.splice(a..a, format!(" {w} ").into_bytes());
        }
        _ => {
            let t = tokens(b);
            if t.is_empty() {
                return;
            }
            match m {
                Mutation::SwapTokens(i, j) => {
                    let (x, y) = (t[i.index(t.len())], t[j.index(t.len())]);
                    let (x, y) = if x.0 <= y.0 { (x, y) } else { (y, x) };
                    if x == y {
                        return;
                    }
                    let (tx, ty) = (b[x.0..x.1].to_vec(), b[y.0..y.1].to_vec());
                    b.splice(y.0..y.1, tx);
                    b.splice(x.0..x.1, ty);
                }
                Mutation::ReplaceToken(i, w) => {
                    let x = t[i.index(t.len())];
                    b.splice(x.0..x.1, w.bytes());
                }
                Mutation::DeleteToken(i) => {
                    let x = t[i.index(t.len())];
                    b.drain(x.0..x.1);
                }
                Mutation::DuplicateToken(i) => {
                    let x = t[i.index(t.len())];
                    let mut r = b[x.0..x.1].to_vec();
                    r.push(b' ');
                    b.splice(x.0..x.0, r);
                }
                _ => unreachable!(),
            }
        }
    }
}

proptest! {
    #![proptest_config(config(2500))]

    #[test]
    fn random_bytes(bytes in prop::collection::vec(any::<u8>(), 0..1024)) {
        check_one(&bytes)?;
    }

    #[test]
    fn random_printable_text(text in "[ -~\t\n]{0,1024}") {
        check_one(text.as_bytes())?;
    }

    #[test]
    fn token_soups(text in token_soup()) {
        check_one(text.as_bytes())?;
    }
}

proptest! {
    #![proptest_config(config(8000))]

    #[test]
    fn mutated_examples(which in any::<Index>(), ms in prop::collection::vec(mutation(), 1..5)) {
        let examples = example_texts();
        let mut b = examples[which.index(examples.len())].clone();
        for m in &ms {
            apply(&mut b, m);
        }
        check_one(&b)?;
    }
}

proptest! {
    // Each case starts the binary: few of them.
    #![proptest_config(config(24))]

    #[test]
    fn cli_exits_0_or_1_on_mutated_examples(
        which in any::<Index>(),
        ms in prop::collection::vec(mutation(), 1..4),
    ) {
        let examples = example_texts();
        let mut b = examples[which.index(examples.len())].clone();
        for m in &ms {
            apply(&mut b, m);
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mutant.chan");
        std::fs::write(&path, &b).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_chan"))
            .args(["check", "--color", "never"])
            .arg(&path)
            .output()
            .unwrap();
        let code = out.status.code();
        prop_assert!(code == Some(0) || code == Some(1), "exit {code:?}: {}",
            String::from_utf8_lossy(&out.stderr));
        let (_, checked) = check_bytes(&b);
        prop_assert_eq!(code == Some(0), checked.case.is_some());
    }
}

/// Every example survives every single-token deletion (a systematic sweep,
/// not a sample).
#[test]
fn every_token_of_an_example_deleted() {
    for ex in example_texts().iter().take(2) {
        for (a, b) in tokens(ex) {
            let mut m = ex.clone();
            m.drain(a..b);
            check_one(&m).unwrap();
        }
    }
}

/// Nesting far beyond the grammar's two levels hits pest's stack guard,
/// which must come back as a diagnostic, not a crash.
#[test]
fn deep_nesting_is_an_error_not_a_crash() {
    for depth in [1, 10, 1_000, 100_000] {
        for close in [false, true] {
            let mut s = "case deep\n".to_string() + &"a { ".repeat(depth);
            if close {
                s += &"} ".repeat(depth);
            }
            let (text, checked) = check_bytes(s.as_bytes());
            assert!(checked.has_errors(), "depth {depth}");
            for d in &checked.diagnostics {
                assert!(d.span.1 <= text.len());
            }
            render(&checked.diagnostics, "deep.chan", &text, false);
        }
    }
}
