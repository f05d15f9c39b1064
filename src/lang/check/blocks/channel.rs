//! `channel { start ...  align ...  walls N layers  segment <name>? { ... } ... }`
//! and its segments, each a length and a section.

use super::ItemsSeen;
use crate::case::{Align, Channel, Section, Segment, Span};
use crate::lang::check::vocab::{self, CHANNEL, SEGMENT};
use crate::lang::check::Checker;
use crate::lang::diagnostic::Diagnostic;
use crate::lang::syntax::{self, Rule};
use crate::lang::units::Dimension;
use pest::iterators::Pair;
use std::collections::HashMap;

/// The most wall layers a channel may have.
pub const MAX_WALL_LAYERS: usize = 64;

/// A segment read but not yet part of a channel.
struct SegmentDraft {
    name: String,
    /// The name as written (None: the default `segmentN`).
    name_span: Option<Span>,
    length: Option<f64>,
    section: Option<Section>,
    span: Span,
}

impl Checker {
    pub(in crate::lang::check) fn channel(
        &mut self,
        block: Option<Pair<'_, Rule>>,
        dim: Option<usize>,
        file_end: Span,
    ) -> Option<Channel> {
        let Some(block) = block else {
            self.missing(
                "`channel { ... }`",
                file_end,
                "no channel given",
                "add `channel { segment { length 4 mm  gap 0.985 mm }  walls 3 layers }`",
            );
            return None;
        };
        let head = syntax::keyword_span(&block);
        self.spans.channel = head;
        self.spans.walls = head;
        let mut seen = ItemsSeen::default();
        let mut start = Some(0.0);
        let mut align = Align::Centre;
        let mut walls = None;
        let mut segments = Vec::new();
        for item in syntax::after_keyword(block) {
            let at = syntax::keyword_span(&item);
            match item.as_rule() {
                Rule::start_item if seen.first(self, "start", CHANNEL.label, at) => {
                    let q = syntax::argument(item);
                    self.spans.start = Some(syntax::span(&q));
                    start = self.quantity(q, Dimension::Length, "the channel start");
                }
                Rule::align_item if seen.first(self, "align", CHANNEL.label, at) => {
                    align = vocab::word_value(vocab::ALIGNMENTS, syntax::argument(item).as_str());
                }
                Rule::walls_item if seen.first(self, "walls", CHANNEL.label, at) => {
                    self.spans.walls = at;
                    let n = syntax::argument(item);
                    walls = Some(self.integer(&n, "the number of wall layers", 1, MAX_WALL_LAYERS));
                }
                Rule::segment_block => segments.push(self.segment(item, dim, segments.len())),
                Rule::unknown_channel => self.unknown_keyword(item, &CHANNEL),
                _ => {}
            }
        }
        if segments.is_empty() {
            self.missing(
                "a segment in channel",
                head,
                "this channel has no segment",
                "add `segment { length 4 mm  gap 0.985 mm }` (2D) or `segment { length 4 mm  square 0.985 mm }` (3D)",
            );
        }
        let wall_layers = match walls {
            Some(n) => n,
            None => {
                self.missing(
                    "`walls` in channel",
                    head,
                    "how many wall particle layers?",
                    "add e.g. `walls 4 layers` (layers·dp must cover the kernel support 2h)",
                );
                None
            }
        };
        self.unique_names(&segments);
        let drafts: Vec<SegmentDraft> = segments.into_iter().collect::<Option<_>>()?;
        let mut out = Vec::new();
        for d in drafts {
            out.push(Segment {
                name: d.name,
                length: d.length?,
                section: d.section?,
                span: d.span,
            });
        }
        if out.is_empty() {
            return None;
        }
        Some(Channel {
            start: start?,
            segments: out,
            align,
            wall_layers: wall_layers?,
        })
    }

    /// Segment names label the report, the CSVs and the frames' `segment`
    /// field: two alike could not be told apart.
    fn unique_names(&mut self, segments: &[Option<SegmentDraft>]) {
        let mut first: HashMap<&str, Span> = HashMap::new();
        let drafts = segments.iter().flatten();
        for d in drafts {
            let at = d
                .name_span
                .unwrap_or((d.span.0, d.span.0 + "segment".len()));
            match first.get(d.name.as_str()) {
                Some(&prev) => {
                    let taken: Vec<&str> =
                        segments.iter().flatten().map(|s| s.name.as_str()).collect();
                    let free = (2..)
                        .map(|k| format!("{}{k}", d.name))
                        .find(|n| !taken.contains(&n.as_str()))
                        .unwrap_or_default();
                    self.report(
                        Diagnostic::error(
                            "chan::duplicate_name",
                            format!("two segments are named `{}`", d.name),
                            at,
                        )
                        .label("second segment of this name")
                        .related(prev, "first named here")
                        .help(format!(
                            "segment names label the report, the CSVs and the frames: rename this one, e.g. `segment {free} {{ ... }}`"
                        )),
                    );
                }
                None => {
                    first.insert(&d.name, at);
                }
            }
        }
    }

    /// Segment number `index` (from 0), None if it is broken.
    fn segment(
        &mut self,
        block: Pair<'_, Rule>,
        dim: Option<usize>,
        index: usize,
    ) -> Option<SegmentDraft> {
        let whole = syntax::span(&block);
        let head = syntax::keyword_span(&block);
        let slot = self.spans.segments.len();
        self.spans.segments.push(head);
        self.spans.lengths.push(head);
        self.spans.sections.push(head);
        let mut seen = ItemsSeen::default();
        let mut d = SegmentDraft {
            name: format!("segment{}", index + 1),
            name_span: None,
            length: None,
            section: None,
            span: whole,
        };
        let mut bad = false;
        for item in syntax::after_keyword(block) {
            let sp = syntax::span(&item);
            let at = syntax::keyword_span(&item);
            match item.as_rule() {
                Rule::name => {
                    d.name = item.as_str().to_string();
                    d.name_span = Some(sp);
                }
                Rule::length_item if seen.first(self, "length", SEGMENT.label, at) => {
                    let q = syntax::argument(item);
                    self.spans.lengths[slot] = syntax::span(&q);
                    d.length = self.positive(q, Dimension::Length, "the segment length");
                    bad |= d.length.is_none();
                }
                Rule::gap_item | Rule::square_item | Rule::rect_item => {
                    if !seen.first(self, "section", SEGMENT.label, at) {
                        bad = true;
                        continue;
                    }
                    self.spans.sections[slot] = sp;
                    match self.section(item, dim) {
                        Some(section) => d.section = Some(section),
                        None => bad = true,
                    }
                }
                Rule::unknown_segment => self.unknown_keyword(item, &SEGMENT),
                _ => {}
            }
        }
        if !seen.contains("length") {
            self.missing(
                "`length` in segment",
                head,
                "how long is this segment?",
                "add e.g. `length 4 mm`",
            );
            bad = true;
        }
        if !seen.contains("section") {
            let help = match dim {
                Some(3) => "add `square <side>` or `rect <width> by <height>`",
                _ => "add `gap <H>` (2D) or `square <side>` (3D)",
            };
            self.missing(
                "a section in segment",
                head,
                "this segment has no section",
                help,
            );
            bad = true;
        }
        (!bad).then_some(d)
    }

    /// `gap <H>`, `square <side>` or `rect <width> by <height>`, of the
    /// case's dimension; None if broken.
    fn section(&mut self, item: Pair<'_, Rule>, dim: Option<usize>) -> Option<Section> {
        let sp = syntax::span(&item);
        let rule = item.as_rule();
        let mut sizes = syntax::quantities(item);
        let a = sizes
            .next()
            .and_then(|q| self.positive(q, Dimension::Length, "the section size"));
        let b = sizes
            .next()
            .and_then(|q| self.positive(q, Dimension::Length, "the section height"));
        let section = match (rule, a, b) {
            (Rule::gap_item, Some(g), _) => Section::Gap(g),
            (Rule::square_item, Some(s), _) => Section::Rect {
                width: s,
                height: s,
            },
            (Rule::rect_item, Some(w), Some(h)) => Section::Rect {
                width: w,
                height: h,
            },
            _ => return None,
        };
        let is_2d = matches!(section, Section::Gap(_));
        match dim {
            Some(3) if is_2d => {
                self.report(
                    Diagnostic::error(
                        "chan::section_dimension",
                        "`gap` is a 2D section, but the case has `dimensions 3`",
                        sp,
                    )
                    .label("a 2D section")
                    .help("in 3D write `square <side>` or `rect <width> by <height>`"),
                );
                None
            }
            Some(2) if !is_2d => {
                self.report(
                    Diagnostic::error(
                        "chan::section_dimension",
                        "this is a 3D section, but the case has `dimensions 2`",
                        sp,
                    )
                    .label("a 3D section")
                    .help("in 2D a section is the gap between the plates: `gap <H>`"),
                );
                None
            }
            _ => Some(section),
        }
    }
}
