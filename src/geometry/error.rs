//! A case that cannot be built: the message, the part of the case at fault,
//! and how to fix it.

use crate::case::Span;

/// Geometry that cannot be built, pointing at the part of the case to change.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct GeometryError {
    pub message: String,
    /// The segment or probe at fault; None when no single one is.
    pub span: Option<Span>,
    /// How to fix it.
    pub help: String,
    /// The item of the case to change, finer than `span`: the checker
    /// points its diagnostic there.
    pub at: At,
}

/// The item of a case a [`GeometryError`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum At {
    /// No single item.
    Case,
    /// `particles { spacing ... }`.
    Spacing,
    /// Segment i as a whole (e.g. one more than the tags hold).
    Segment(usize),
    /// Segment i's `length`.
    Length(usize),
    /// Segment i's section (`gap`, `square`, `rect`).
    Section(usize),
    /// Probe i of `output`.
    Probe(usize),
}

impl GeometryError {
    pub(super) fn new(message: String, span: Option<Span>, help: String) -> Self {
        GeometryError {
            message,
            span,
            help,
            at: At::Case,
        }
    }
    pub(super) fn at(mut self, at: At) -> Self {
        self.at = at;
        self
    }
}
