//! Diagnostics: what the checker (and later stages) say about a case, with the
//! byte span it points at, and their rustc-style rendering through miette.

use miette::{
    GraphicalReportHandler, GraphicalTheme, LabeledSpan, MietteSpanContents, NamedSource,
    SourceCode, SpanContents,
};
use std::fmt;

/// A byte range in the source text, for diagnostics raised after checking.
pub type Span = (usize, usize);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    Error,
    Warning,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    pub severity: Severity,
    /// Stable machine-readable code, e.g. `chan::unknown_keyword`.
    pub code: &'static str,
    pub message: String,
    pub span: Span,
    pub label: String,
    pub help: Option<String>,
    /// Secondary spans ("first given here").
    pub related: Vec<(Span, String)>,
}

impl Diagnostic {
    pub fn error(code: &'static str, message: impl Into<String>, span: Span) -> Self {
        Diagnostic {
            severity: Severity::Error,
            code,
            message: message.into(),
            span,
            label: String::new(),
            help: None,
            related: Vec::new(),
        }
    }
    pub fn warning(code: &'static str, message: impl Into<String>, span: Span) -> Self {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(code, message, span)
        }
    }
    pub fn label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }
    pub fn help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }
    pub fn related(mut self, span: Span, label: impl Into<String>) -> Self {
        self.related.push((span, label.into()));
        self
    }
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

/// A diagnostic together with the source it points into, as miette wants it.
#[derive(Debug)]
struct Sourced<'a> {
    diag: &'a Diagnostic,
    src: Src,
}

/// The whole file, or a window of one long line of it (see [`MAX_LINE`]).
#[derive(Debug)]
enum Src {
    Whole(NamedSource<String>),
    Window(Window),
}

impl Src {
    fn len(&self) -> usize {
        match self {
            Src::Whole(s) => s.inner().len(),
            Src::Window(w) => w.text.len(),
        }
    }
}

/// A piece of one source line that reports the line and column it has in
/// the file, so the rendering still says where the span truly is.
#[derive(Debug)]
struct Window {
    name: String,
    text: String,
    /// 0-based line of the window in the file.
    line: usize,
    /// Byte column in the file of the window's byte 0 (may be negative by the
    /// length of the leading `…`, which is not in the file).
    column: isize,
}

impl SourceCode for Window {
    fn read_span<'a>(
        &'a self,
        span: &miette::SourceSpan,
        before: usize,
        after: usize,
    ) -> Result<Box<dyn SpanContents<'a> + 'a>, miette::MietteError> {
        let c = self.text.read_span(span, before, after)?;
        let column = (c.column() as isize + self.column).max(0) as usize;
        Ok(Box::new(MietteSpanContents::new_named(
            self.name.clone(),
            c.data(),
            *c.span(),
            c.line() + self.line,
            column,
            c.line_count(),
        )))
    }
}

impl fmt::Display for Sourced<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&shorten(&self.diag.message))
    }
}

impl std::error::Error for Sourced<'_> {}

impl miette::Diagnostic for Sourced<'_> {
    fn code<'b>(&'b self) -> Option<Box<dyn fmt::Display + 'b>> {
        Some(Box::new(self.diag.code))
    }
    fn severity(&self) -> Option<miette::Severity> {
        Some(match self.diag.severity {
            Severity::Error => miette::Severity::Error,
            Severity::Warning => miette::Severity::Warning,
        })
    }
    fn help<'b>(&'b self) -> Option<Box<dyn fmt::Display + 'b>> {
        self.diag
            .help
            .as_ref()
            .map(|h| Box::new(shorten(h)) as Box<dyn fmt::Display>)
    }
    fn source_code(&self) -> Option<&dyn SourceCode> {
        Some(match &self.src {
            Src::Whole(s) => s,
            Src::Window(w) => w,
        })
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let len = self.src.len();
        let clamp = move |(a, b): Span| {
            let a = a.min(len);
            (a, b.clamp(a, len) - a)
        };
        let d = self.diag;
        let main = {
            let (off, n) = clamp(d.span);
            let label = (!d.label.is_empty()).then(|| shorten(&d.label));
            LabeledSpan::new_primary_with_span(label, (off, n))
        };
        let rest = d.related.iter().map(move |(s, l)| {
            let (off, n) = clamp(*s);
            LabeledSpan::new_with_span(Some(shorten(l)), (off, n))
        });
        Some(Box::new(std::iter::once(main).chain(rest)))
    }
}

/// Messages quote what they found; a token of a million characters is shown
/// by its start and its length.
fn shorten(s: &str) -> String {
    const MAX: usize = 300;
    if s.len() <= MAX {
        return s.to_string();
    }
    let mut cut = MAX;
    while !s.is_char_boundary(cut) {
        cut -= 1;
    }
    format!("{}… ({} bytes in all)", &s[..cut], s.len())
}

/// At most this many diagnostics are rendered; the rest are counted. Each
/// rendering walks its source line, so thousands on one long line would take
/// seconds and gigabytes, and nobody reads past the first screens anyway.
pub const MAX_RENDERED: usize = 50;

/// A span on a line longer than this (bytes) is shown in a window of its
/// line. miette pads its underlines with Rust's `{:width$}`, whose width is
/// limited to u16: a span past column 65,535 panics there ("Formatting
/// argument out of range"); and a line of 100 kB is unreadable anyway.
pub const MAX_LINE: usize = 400;
/// Bytes of the line shown before the span's start and after its end, and
/// the most of a long span itself that is shown.
const BEFORE: usize = 40;
const AFTER: usize = 60;
const SPAN_SHOWN: usize = 120;

/// The line holding byte `at`: (0-based line number, start, end) of it, with
/// the line ends miette counts (`\n`, `\r\n` and a lone `\r`).
fn line_at(source: &str, at: usize) -> (usize, usize, usize) {
    let bytes = source.as_bytes();
    let at = at.min(bytes.len());
    let (mut line, mut start) = (0, 0);
    let mut i = 0;
    while i < at {
        match bytes[i] {
            b'\n' => (line, start) = (line + 1, i + 1),
            b'\r' if bytes.get(i + 1) != Some(&b'\n') => (line, start) = (line + 1, i + 1),
            _ => {}
        }
        i += 1;
    }
    let end = bytes[at..]
        .iter()
        .position(|&b| b == b'\n' || b == b'\r')
        .map_or(bytes.len(), |p| at + p);
    (line, start, end)
}

fn floor_boundary(s: &str, mut i: usize) -> usize {
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

fn ceil_boundary(s: &str, mut i: usize) -> usize {
    while !s.is_char_boundary(i) {
        i += 1;
    }
    i
}

/// What to hand miette for `d`: the whole file, or, where a span sits on a
/// line too long to show, a window of the primary span's line with `d`'s
/// spans moved into it. Related spans outside the window become notes in the
/// help, with their line and column.
fn prepare(d: &Diagnostic, file_name: &str, source: &str) -> (Diagnostic, Src) {
    let len = source.len();
    let clamp = |(a, b): Span| {
        let a = floor_boundary(source, a.min(len));
        (a, ceil_boundary(source, b.clamp(a, len)))
    };
    // Every line a span touches counts: miette shows them all, and
    // underlines up to the end column of the last.
    let long = |(a, b): Span| {
        let (_, start, _) = line_at(source, a);
        let (_, _, end) = line_at(source, b);
        source[start..end]
            .split(['\n', '\r'])
            .any(|l| l.len() > MAX_LINE)
    };
    let spans = std::iter::once(d.span).chain(d.related.iter().map(|r| r.0));
    if !spans.map(clamp).any(long) {
        let src = NamedSource::new(file_name, source.to_string());
        return (d.clone(), Src::Whole(src));
    }
    let (a, b) = clamp(d.span);
    let (line, ls, le) = line_at(source, a);
    let ws = floor_boundary(source, a.saturating_sub(BEFORE).max(ls));
    let shown_end = b.min(le).min(a + SPAN_SHOWN);
    let we = ceil_boundary(source, (shown_end + AFTER).min(le)).max(ws);
    let prefix = if ws > ls { "…" } else { "" };
    let suffix = if we < le { "…" } else { "" };
    let text = format!("{prefix}{}{suffix}", &source[ws..we]);
    let inside = |x: usize| (ws..=we).contains(&x);
    let map = |x: usize| x.clamp(ws, we) - ws + prefix.len();
    let mut out = d.clone();
    out.span = (map(a), map(b.min(shown_end).max(a)));
    out.related.clear();
    let mut notes = Vec::new();
    for &(s, ref label) in &d.related {
        let (sa, sb) = clamp(s);
        if inside(sa) && inside(sb) {
            out.related.push(((map(sa), map(sb)), label.clone()));
        } else {
            let (l, start, _) = line_at(source, sa);
            notes.push(format!("{label} (at {}:{})", l + 1, sa - start + 1));
        }
    }
    if !notes.is_empty() {
        let help = out
            .help
            .take()
            .map(|h| format!("{h}\n"))
            .unwrap_or_default();
        out.help = Some(format!("{help}also: {}", notes.join("; ")));
    }
    let window = Window {
        name: file_name.to_string(),
        text,
        line,
        column: (ws - ls) as isize - prefix.len() as isize,
    };
    (out, Src::Window(window))
}

/// Render diagnostics rustc-style against the source text they point into.
pub fn render(diags: &[Diagnostic], file_name: &str, source: &str, color: bool) -> String {
    let theme = if color {
        GraphicalTheme::unicode()
    } else {
        GraphicalTheme::unicode_nocolor()
    };
    let handler = GraphicalReportHandler::new_themed(theme).with_width(100);
    let mut out = String::new();
    for d in diags.iter().take(MAX_RENDERED) {
        let (diag, src) = prepare(d, file_name, source);
        let sourced = Sourced { diag: &diag, src };
        // Writing into a String cannot fail.
        let _ = handler.render_report(&mut out, &sourced);
    }
    if diags.len() > MAX_RENDERED {
        let rest = &diags[MAX_RENDERED..];
        let errors = rest.iter().filter(|d| d.is_error()).count();
        out.push_str(&format!(
            "... and {} more ({errors} errors, {} warnings) not shown\n",
            rest.len(),
            rest.len() - errors
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn syntax_at(at: usize) -> Diagnostic {
        Diagnostic::error("chan::syntax", "unexpected `x`", (at, at + 1)).label("here")
    }

    /// Past column 65,535 miette's `{:width$}` panics; the window does not,
    /// and the header still gives the span's true line and column.
    #[test]
    fn a_span_far_out_on_a_long_line_renders_with_its_true_position() {
        let mut src = "case a\n".to_string();
        src.push_str(&"a".repeat(100_000));
        src.push_str("x\n");
        let at = src.find('x').unwrap();
        let out = render(&[syntax_at(at)], "long.chan", &src, false);
        assert!(out.contains("[long.chan:2:100001]"), "{out}");
        assert!(out.contains("here"), "{out}");
        assert!(out.lines().all(|l| l.chars().count() < 300), "{out}");
        // The window is the line's text around the span, marked as cut.
        assert!(out.contains("…aaaa"), "{out}");
    }

    #[test]
    fn a_related_span_outside_the_window_becomes_a_note() {
        let src = format!("{{\n{}x\n", "b".repeat(70_000));
        let at = src.find('x').unwrap();
        let d = syntax_at(at).related((0, 1), "this `{` is never closed");
        let out = render(&[d], "f.chan", &src, false);
        assert!(out.contains("this `{` is never closed (at 1:1)"), "{out}");
        assert!(out.contains("[f.chan:2:70001]"), "{out}");
    }

    #[test]
    fn a_span_ending_on_a_long_line_is_windowed() {
        let src = format!("case a\n{}\n", "c".repeat(80_000));
        let d = Diagnostic::error("chan::empty", "whole", (0, src.len()));
        let out = render(&[d], "f.chan", &src, false);
        assert!(out.contains("[f.chan:1:1]"), "{out}");
        assert!(out.len() < 2_000, "{} bytes", out.len());
    }

    #[test]
    fn short_lines_render_as_before() {
        let src = "case a\ndimensions 4\n";
        let d = Diagnostic::error("chan::bad_dimensions", "bad", (18, 19)).label("expected 2 or 3");
        let out = render(&[d], "f.chan", src, false);
        assert!(out.contains("[f.chan:2:12]"), "{out}");
        assert!(out.contains("dimensions 4"), "{out}");
    }

    #[test]
    fn a_huge_message_is_shortened() {
        let word = "q".repeat(10_000);
        let d = Diagnostic::error("chan::unknown_keyword", format!("unknown `{word}`"), (0, 1));
        let out = render(&[d], "f.chan", "q", false);
        assert!(out.contains("bytes in all"), "{out}");
        assert!(out.len() < 2_000);
    }
}
