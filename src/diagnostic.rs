//! Diagnostics: what the checker (and later stages) say about a case, with the
//! byte span it points at, and their rustc-style rendering through miette.

use crate::case::Span;
use miette::{GraphicalReportHandler, GraphicalTheme, LabeledSpan, NamedSource, SourceCode};
use std::fmt;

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
    src: NamedSource<String>,
}

impl fmt::Display for Sourced<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.diag.message)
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
            .map(|h| Box::new(h) as Box<dyn fmt::Display>)
    }
    fn source_code(&self) -> Option<&dyn SourceCode> {
        Some(&self.src)
    }
    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let len = self.src.inner().len();
        let clamp = move |(a, b): Span| {
            let a = a.min(len);
            (a, b.clamp(a, len) - a)
        };
        let d = self.diag;
        let main = {
            let (off, n) = clamp(d.span);
            let label = (!d.label.is_empty()).then(|| d.label.clone());
            LabeledSpan::new_primary_with_span(label, (off, n))
        };
        let rest = d.related.iter().map(move |(s, l)| {
            let (off, n) = clamp(*s);
            LabeledSpan::new_with_span(Some(l.clone()), (off, n))
        });
        Some(Box::new(std::iter::once(main).chain(rest)))
    }
}

/// At most this many diagnostics are rendered; the rest are counted. Each
/// rendering walks its source line, so thousands on one long line would take
/// seconds and gigabytes, and nobody reads past the first screens anyway.
pub const MAX_RENDERED: usize = 50;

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
        let sourced = Sourced {
            diag: d,
            src: NamedSource::new(file_name, source.to_string()),
        };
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
