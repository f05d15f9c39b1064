//! Where the items of a case were written: recorded by the block readers as
//! they read them, for the checks that judge the whole case afterwards (the
//! checks across blocks, plausibility, feasibility), which point their
//! diagnostics at the item to change.

use crate::case::Span;

/// The spans of the items the checks after the blocks point at. An `Option`
/// is None where the case left the item at its default; a plain `Span` is
/// that of a required item (or its fallback) and is meaningful once the case
/// checked clean.
#[derive(Debug, Clone, Default)]
pub struct ItemSpans {
    /// The whole `dimensions` item.
    pub dimensions: Span,
    /// The `channel` keyword.
    pub channel: Span,
    /// The `start` value.
    pub start: Option<Span>,
    /// The `walls` keyword, or the channel's where there is none.
    pub walls: Span,
    /// Per segment, in order: its keyword, its `length` value (or keyword)
    /// and its section item (or keyword).
    pub segments: Vec<Span>,
    pub lengths: Vec<Span>,
    pub sections: Vec<Span>,
    /// The `spacing` value.
    pub spacing: Span,
    pub smoothing: Option<Span>,
    pub force: Option<Span>,
    /// The `inlet` keyword.
    pub inlet: Option<Span>,
    pub velocity: Option<Span>,
    pub inlet_buffer: Option<Span>,
    pub pressure: Option<Span>,
    pub outlet_buffer: Option<Span>,
    pub sound: Option<Span>,
    /// The `time` keyword: where what has no span of its own is reported.
    pub time: Span,
    /// The `end` value.
    pub end: Span,
    /// The `steady` keyword, its tolerance and its window.
    pub steady: Option<Span>,
    pub steady_tolerance: Option<Span>,
    pub steady_window: Option<Span>,
    /// The whole `vtk` item, and its interval (`vtk every <interval>`).
    pub vtk_item: Option<Span>,
    pub vtk_every: Option<Span>,
    /// The swept values.
    pub sweep: Vec<Span>,
}
