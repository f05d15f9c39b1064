//! Any bytes: the checker must not panic, must give a case or an error, keep
//! its spans inside the text, and its diagnostics must render.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (text, checked) = chan::lang::check::check_bytes(data);
    assert_eq!(checked.case.is_some(), !checked.has_errors());
    for d in &checked.diagnostics {
        for &(a, b) in std::iter::once(&d.span).chain(d.related.iter().map(|(s, _)| s)) {
            assert!(a <= b && b <= text.len(), "{} span {a}..{b}", d.code);
            assert!(text.is_char_boundary(a) && text.is_char_boundary(b));
        }
    }
    let _ = chan::lang::diagnostic::render(&checked.diagnostics, "fuzz.chan", &text, false);
    if let Some(case) = &checked.case {
        let _ = chan::app::summary::case_summary(case);
    }
});
