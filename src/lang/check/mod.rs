//! The checker: from the syntax tree to a [`Case`] in SI units, or to
//! diagnostics that say what is wrong, where, and how to fix it.
//!
//! Every problem found is reported (the checker does not stop at the first);
//! a case is returned only when there is no error. Its layers, each a module:
//! the keyword tables (`vocab`), the readers of numbers and quantities
//! (`values`), one reader per block of the language (`blocks`), the checks
//! across blocks (`cross`), then the physics ([`plausible`]) and what
//! compile and run would refuse (`feasible`). [`spans`] records where the
//! items were written, for the layers after the blocks.

mod blocks;
mod cross;
mod feasible;
pub mod plausible;
pub mod spans;
mod values;
mod vocab;

pub use blocks::MAX_WALL_LAYERS;

use crate::case::*;
use crate::lang::diagnostic::Diagnostic;
use crate::lang::syntax::{self, Rule};
use pest::iterators::Pair;
use std::path::{Path, PathBuf};

/// The outcome of checking one source text.
#[derive(Debug)]
pub struct Checked {
    pub case: Option<Case>,
    pub diagnostics: Vec<Diagnostic>,
}

impl Checked {
    pub fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(Diagnostic::is_error)
    }
}

/// Check raw bytes (a file as read). Returns the text diagnostics refer to
/// (lossy for non-UTF-8 input) and the outcome.
pub fn check_bytes(bytes: &[u8]) -> (String, Checked) {
    match std::str::from_utf8(bytes) {
        Ok(s) => (s.to_string(), check_source(s)),
        Err(e) => {
            let text = String::from_utf8_lossy(bytes).into_owned();
            // Offsets before the first bad byte are the same in the lossy text.
            let at = e.valid_up_to();
            let d = Diagnostic::error(
                "chan::not_utf8",
                "the file is not valid UTF-8 text",
                (at, at + '\u{fffd}'.len_utf8()),
            )
            .label(format!("invalid byte at offset {at}"))
            .help("save the case as UTF-8 text (a .chan file is plain text)");
            let diagnostics = vec![d];
            (
                text,
                Checked {
                    case: None,
                    diagnostics,
                },
            )
        }
    }
}

/// Check a source text.
pub fn check_source(source: &str) -> Checked {
    let mut checker = Checker::default();
    let lexical = syntax::lexical(source);
    if !lexical.is_empty() {
        checker.diagnostics.extend(lexical);
        return checker.finish(None);
    }
    if source.trim().is_empty()
        || source
            .split(['\n', '\r'])
            .all(|l| l.trim().is_empty() || l.trim_start().starts_with('#'))
    {
        checker.report(
            Diagnostic::error("chan::empty", "the case is empty", (0, source.len()))
                .label("nothing here")
                .help(
                    "start with `case <name>` and `dimensions 2`; see examples/ for complete cases",
                ),
        );
        return checker.finish(None);
    }
    let case = match syntax::parse(source) {
        Ok(file) => checker.file(file, source),
        Err(d) => {
            checker.report(d);
            None
        }
    };
    checker.finish(case)
}

/// Why a case file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} has errors:\n{rendered}")]
    Invalid {
        path: PathBuf,
        rendered: String,
        diagnostics: Vec<Diagnostic>,
    },
}

/// Read and check a case file; its errors come back rendered.
pub fn load_case(path: impl AsRef<Path>) -> Result<Case, LoadError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let (text, checked) = check_bytes(&bytes);
    match checked.case {
        Some(case) => Ok(case),
        None => Err(LoadError::Invalid {
            path: path.to_path_buf(),
            rendered: crate::lang::diagnostic::render(
                &checked.diagnostics,
                &path.display().to_string(),
                &text,
                false,
            ),
            diagnostics: checked.diagnostics,
        }),
    }
}

// ---- the checker's state ------------------------------------------------------

/// What one check of a source has found so far.
#[derive(Default)]
struct Checker {
    diagnostics: Vec<Diagnostic>,
    /// (keyword suggested for a misspelling, where the misspelling is).
    suggested: Vec<(&'static str, Span)>,
    /// Where the items were written, for the checks after the blocks.
    spans: spans::ItemSpans,
    /// Words already reported as a misspelt unit (`1 MM`): not keywords too.
    unit_words: Vec<Span>,
}

impl Checker {
    fn report(&mut self, d: Diagnostic) {
        self.diagnostics.push(d);
    }

    /// A required item that is absent, reported at `at` (where it would be
    /// added).
    fn missing(&mut self, what: &str, at: Span, label: &str, help: &str) {
        self.report(
            Diagnostic::error("chan::missing_item", format!("missing {what}"), at)
                .label(label.to_string())
                .help(help.to_string()),
        );
    }

    /// The outcome: the diagnostics in a stable order, less the "missing"
    /// that a suggested misspelling already explains; the case only if no
    /// error was found.
    fn finish(mut self, case: Option<Case>) -> Checked {
        // A misspelt `densty` already says "did you mean `density`?": the
        // "missing `density`" of the same block would only repeat it.
        let suggested = std::mem::take(&mut self.suggested);
        let mut dropped = vec![false; self.diagnostics.len()];
        for (word, at) in suggested {
            // "missing `density` in fluid", "missing `fluid { ... }`".
            let prefixes = [format!("missing `{word}`"), format!("missing `{word} ")];
            let candidates = || {
                self.diagnostics.iter().enumerate().filter(|(_, d)| {
                    d.code == "chan::missing_item"
                        && prefixes.iter().any(|p| d.message.starts_with(p.as_str()))
                })
            };
            // A block's item is missed at the block's head, before the
            // misspelling; a top-level item at the end of the file, after it.
            let nearest_before = candidates()
                .filter(|(_, d)| d.span.0 <= at.0)
                .max_by_key(|(_, d)| d.span.0)
                .or_else(|| candidates().min_by_key(|(_, d)| d.span.0))
                .map(|(i, _)| i);
            if let Some(i) = nearest_before {
                dropped[i] = true;
            }
        }
        let mut keep = dropped.iter().map(|d| !d);
        self.diagnostics.retain(|_| keep.next().unwrap_or(true));
        // Stable order: by position, errors before warnings at the same place.
        self.diagnostics
            .sort_by_key(|d| (d.span.0, !d.is_error() as u8, d.span.1));
        let has_errors = self.diagnostics.iter().any(Diagnostic::is_error);
        Checked {
            case: if has_errors { None } else { case },
            diagnostics: self.diagnostics,
        }
    }

    // ---- the pipeline ----------------------------------------------------------

    /// The whole file: its blocks, the case they make, then the checks that
    /// need the whole case.
    fn file(&mut self, file: Pair<'_, Rule>, source: &str) -> Option<Case> {
        // Missing top-level items are reported where they would be added.
        let end = source.trim_end().len();
        let file_end = (end, end);
        let mut items = self.top_items(file);
        let mut case = self.case_from_blocks(&mut items, file_end)?;
        // The output and the sweep need the channel's extent and the case's
        // name and periodicity; their errors leave the case for the checks
        // below, which report on the rest.
        let mut ok = true;
        if let Some(output) = items.take("output") {
            ok &= self.output(output, &mut case);
        }
        if let Some(sweep) = items.take("sweep") {
            ok &= self.sweep(sweep, &mut case);
        }
        self.cross_checks(&case);
        self.diagnostics
            .extend(plausible::check(&case, &self.spans));
        self.inflow_without_diffusion(&case);
        self.sweep_without_frames(&case);
        // What compile and run would refuse, once the items themselves are right.
        if ok && !self.diagnostics.iter().any(Diagnostic::is_error) {
            self.feasible(&case, source);
        }
        ok.then_some(case)
    }

    /// Read the blocks the case is made of, in the order of the case model;
    /// None if any is missing or broken (each has said why).
    fn case_from_blocks(
        &mut self,
        items: &mut blocks::TopItems<'_>,
        file_end: Span,
    ) -> Option<Case> {
        let name = self.case_name(items.take("case"));
        let dim = self.dimensions(items.take("dimensions"));
        let fluid = self.fluid(items.take("fluid"), file_end);
        let particles = self.particles(items.take("particles"), file_end);
        let channel = self.channel(items.take("channel"), dim, file_end);
        let x_boundary = self.x_boundaries(
            items.take("periodic"),
            items.take("inlet"),
            items.take("outlet"),
            file_end,
        );
        let force = self.force(items.take("force"));
        let physics = self.physics(items.take("physics"));
        let time = self.time(items.take("time"), file_end);
        let initial = self.initial(items.take("initial"));
        // Everything after needs all of these; stop if any is broken.
        let (name, dim, fluid, particles, channel, x_boundary, force, physics, time, initial) = (
            name?,
            dim?,
            fluid?,
            particles?,
            channel?,
            x_boundary?,
            force?,
            physics?,
            time?,
            initial?,
        );
        Some(Case {
            output: Output {
                dir: PathBuf::from("out").join(&name),
                vtk_every: Some(time.end / 20.0),
                probes: Vec::new(),
            },
            name,
            dim,
            fluid,
            channel,
            x_boundary,
            body_force: force,
            particles,
            physics,
            time,
            sweep: None,
            initial,
            overrides: Vec::new(),
        })
    }
}
