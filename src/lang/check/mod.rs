//! The checker: from the syntax tree to a [`Case`] in SI units, or to
//! diagnostics that say what is wrong, where, and how to fix it.
//!
//! Every problem found is reported (the checker does not stop at the first);
//! a case is returned only when there is no error.

pub mod plausible;

use crate::case::*;
use crate::lang::diagnostic::Diagnostic;
use crate::lang::syntax::{self, Rule};
use crate::lang::units::{self, Dimension};
use pest::iterators::Pair;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

mod feasible;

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
    let mut cx = Cx::default();
    let lexical = syntax::lexical(source);
    if !lexical.is_empty() {
        cx.diags.extend(lexical);
        return cx.finish(None);
    }
    if source.trim().is_empty()
        || source
            .split(['\n', '\r'])
            .all(|l| l.trim().is_empty() || l.trim_start().starts_with('#'))
    {
        cx.diags.push(
            Diagnostic::error("chan::empty", "the case is empty", (0, source.len()))
                .label("nothing here")
                .help(
                    "start with `case <name>` and `dimensions 2`; see examples/ for complete cases",
                ),
        );
        return cx.finish(None);
    }
    let case = match syntax::parse(source) {
        Ok(file) => cx.file(file, source),
        Err(d) => {
            cx.diags.push(d);
            None
        }
    };
    cx.finish(case)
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

// ---- keyword tables, for suggestions -------------------------------------------

const TOP: &[&str] = &[
    "case",
    "dimensions",
    "fluid",
    "channel",
    "periodic",
    "inlet",
    "outlet",
    "force",
    "particles",
    "physics",
    "time",
    "output",
    "sweep",
];
const BLOCKS: &[(&str, &[&str])] = &[
    ("fluid", &["density", "viscosity"]),
    ("channel", &["start", "segment", "align", "walls"]),
    ("segment", &["length", "gap", "square", "rect"]),
    ("inlet", &["velocity", "buffer"]),
    ("outlet", &["pressure", "buffer"]),
    ("particles", &["spacing", "smoothing"]),
    ("physics", &["viscosity", "boundary", "sound", "diffusion"]),
    ("time", &["integrator", "cfl", "end", "steady"]),
    ("output", &["vtk", "profile", "flowrate", "shear"]),
];
/// Words people bring from other tools, and what chan calls them.
const SYNONYMS: &[(&str, &str)] = &[
    ("dp", "spacing"),
    ("coefh", "smoothing"),
    ("h", "smoothing"),
    ("rho", "density"),
    ("rho0", "density"),
    ("nu", "viscosity"),
    ("visc", "viscosity"),
    ("gravity", "force"),
    ("g", "force"),
    ("gx", "force"),
    ("tmax", "end"),
    ("tend", "end"),
    ("duration", "end"),
    ("dim", "dimensions"),
    ("dimension", "dimensions"),
    ("name", "case"),
    ("wall", "walls"),
    ("layers", "walls"),
    ("width", "rect"),
    ("height", "rect"),
    ("section", "gap"),
    ("cs", "sound"),
    ("c0", "sound"),
    ("speed", "sound"),
    ("delta", "diffusion"),
    ("scheme", "integrator"),
    ("stepper", "integrator"),
    ("q", "flowrate"),
    ("flow", "flowrate"),
    ("discharge", "flowrate"),
    ("tau", "shear"),
];
const SWEEP_PARAMS: &[(&str, SweepParam, Dimension)] = &[
    ("force", SweepParam::Force, Dimension::Acceleration),
    ("velocity", SweepParam::Velocity, Dimension::Velocity),
    ("spacing", SweepParam::Spacing, Dimension::Length),
    (
        "viscosity",
        SweepParam::Viscosity,
        Dimension::KinematicViscosity,
    ),
    ("sound", SweepParam::Sound, Dimension::Velocity),
    ("smoothing", SweepParam::Smoothing, Dimension::None),
];

fn nearest<'a>(word: &str, valid: &[&'a str]) -> Option<&'a str> {
    let lower = word.to_ascii_lowercase();
    if let Some(&(_, to)) = SYNONYMS.iter().find(|(from, _)| *from == lower) {
        if let Some(v) = valid.iter().find(|v| **v == to) {
            return Some(v);
        }
    }
    valid
        .iter()
        .map(|v| (strsim::damerau_levenshtein(&lower, v), *v))
        .filter(|&(d, v)| d <= 2.max(v.len() / 3) && d < v.len())
        .min()
        .map(|(_, v)| v)
}

/// The most wall layers a channel may have.
pub const MAX_WALL_LAYERS: usize = 64;

fn show(v: f64) -> String {
    crate::io::format::num(v)
}

fn span(p: &Pair<'_, Rule>) -> Span {
    let s = p.as_span();
    (s.start(), s.end())
}

// ---- the checking context --------------------------------------------------------

#[derive(Default)]
struct Cx {
    diags: Vec<Diagnostic>,
    /// (keyword suggested for a misspelling, where the misspelling is).
    suggested: Vec<(&'static str, Span)>,
    /// Where the values the plausibility checks judge were written.
    spans: crate::lang::check::plausible::Spans,
    /// Words already reported as a misspelt unit (`1 MM`): not keywords too.
    unit_words: Vec<Span>,
}

/// Which items a block has seen, for duplicate detection.
#[derive(Default)]
struct Seen {
    at: HashMap<&'static str, Span>,
}

impl Seen {
    /// True the first time `key` is seen; a later time reports a duplicate.
    fn first(&mut self, cx: &mut Cx, key: &'static str, block: &str, sp: Span) -> bool {
        if let Some(&prev) = self.at.get(key) {
            cx.diags.push(
                Diagnostic::error(
                    "chan::duplicate_item",
                    format!("`{key}` is given twice in {block}"),
                    sp,
                )
                .label("second time here")
                .related(prev, "first given here")
                .help(format!("keep one `{key}` and delete the other")),
            );
            false
        } else {
            self.at.insert(key, sp);
            true
        }
    }
}

/// A partially checked section of a segment.
struct SegmentDraft {
    name: String,
    /// The name as written (None: the default `segmentN`).
    name_span: Option<Span>,
    length: Option<f64>,
    section: Option<(Section, Span)>,
    span: Span,
}

impl Cx {
    fn finish(mut self, case: Option<Case>) -> Checked {
        // A misspelt `densty` already says "did you mean `density`?": the
        // "missing `density`" of the same block would only repeat it.
        let suggested = std::mem::take(&mut self.suggested);
        let mut dropped = vec![false; self.diags.len()];
        for (word, at) in suggested {
            // "missing `density` in fluid", "missing `fluid { ... }`".
            let prefixes = [format!("missing `{word}`"), format!("missing `{word} ")];
            let candidates = || {
                self.diags.iter().enumerate().filter(|(_, d)| {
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
        self.diags.retain(|_| keep.next().unwrap_or(true));
        // Stable order: by position, errors before warnings at the same place.
        self.diags
            .sort_by_key(|d| (d.span.0, !d.is_error() as u8, d.span.1));
        let has_errors = self.diags.iter().any(Diagnostic::is_error);
        Checked {
            case: if has_errors { None } else { case },
            diagnostics: self.diags,
        }
    }

    fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn unknown(&mut self, p: Pair<'_, Rule>, block: &str, valid: &[&str]) {
        // unknown_* → unknown_body → name, ...
        let body = p.into_inner().next();
        let Some(word_pair) = body.and_then(|b| b.into_inner().next()) else {
            return;
        };
        let word = word_pair.as_str();
        let sp = span(&word_pair);
        if self.unit_words.contains(&sp) {
            return;
        }
        // `cfl 0.2 s`: a unit after a plain number parses as a stray word.
        let before = word_pair.as_span().get_input()[..sp.0].trim_end_matches([' ', '\t']);
        let prev = before.rsplit(char::is_whitespace).next().unwrap_or("");
        let after_number = prev.bytes().any(|b| b.is_ascii_digit())
            && prev
                .bytes()
                .all(|b| b.is_ascii_digit() || b"+-.eE".contains(&b));
        if after_number && units::lookup(word).is_some() {
            self.err(
                Diagnostic::error(
                    "chan::unexpected_unit",
                    format!("`{word}` is a unit, but the number before it takes none"),
                    sp,
                )
                .label("remove this unit")
                .help("this item is a plain number (a count or a coefficient): write it without a unit"),
            );
            return;
        }
        let mut d = Diagnostic::error(
            "chan::unknown_keyword",
            format!("unknown keyword `{word}` in {block}"),
            sp,
        );
        let home = BLOCKS
            .iter()
            .filter(|(b, kws)| !block.contains(b) && kws.contains(&word))
            .map(|(b, _)| *b)
            .next()
            .or_else(|| (block != "the case" && TOP.contains(&word)).then_some("top"));
        if let Some(home) = home {
            d = d.label("not an item of this block");
            d = if home == "top" {
                d.help(format!(
                    "`{word}` is a top-level item: move it outside this block"
                ))
            } else {
                d.help(format!("`{word}` belongs inside `{home} {{ ... }}`"))
            };
        } else if let Some(s) = nearest(word, valid) {
            if let Some(k) = TOP
                .iter()
                .chain(BLOCKS.iter().flat_map(|(_, k)| k.iter()))
                .find(|k| **k == s)
            {
                self.suggested.push((k, sp));
            }
            d = d
                .label(format!("did you mean `{s}`?"))
                .help(format!("the items of {block} are: {}", valid.join(", ")));
        } else {
            d = d
                .label("not a keyword here")
                .help(format!("the items of {block} are: {}", valid.join(", ")));
        }
        self.err(d);
    }

    fn number(&mut self, p: &Pair<'_, Rule>) -> Option<f64> {
        let text = p.as_str();
        // `1e-400` parses as 0: report it as out of range, not as "zero".
        let mantissa = text.split(['e', 'E']).next().unwrap_or(text);
        let underflow = |v: f64| v == 0.0 && mantissa.bytes().any(|b| (b'1'..=b'9').contains(&b));
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() && !underflow(v) => Some(v),
            v => {
                let label = if v.is_ok_and(underflow) {
                    "so small it rounds to zero"
                } else {
                    "not a finite number"
                };
                self.err(
                    Diagnostic::error(
                        "chan::number_range",
                        format!("`{text}` is out of range"),
                        span(p),
                    )
                    .label(label)
                    .help("use a number between about 1e-300 and 1e300"),
                );
                None
            }
        }
    }

    /// A plain number (no unit) that must be > 0 (or ≥ 0 with `allow_zero`).
    fn positive_number(&mut self, p: &Pair<'_, Rule>, what: &str, allow_zero: bool) -> Option<f64> {
        let v = self.number(p)?;
        if v < 0.0 || (v == 0.0 && !allow_zero) {
            let bound = if allow_zero {
                "zero or more"
            } else {
                "positive"
            };
            self.err(
                Diagnostic::error(
                    "chan::non_positive",
                    format!("{what} must be {bound}, found {}", show(v)),
                    span(p),
                )
                .label(format!("must be {bound}"))
                .help(if allow_zero {
                    "write zero or a positive number"
                } else {
                    "write a number greater than zero"
                }),
            );
            return None;
        }
        Some(v)
    }

    /// A whole number in [min, max].
    fn integer(&mut self, p: &Pair<'_, Rule>, what: &str, min: usize, max: usize) -> Option<usize> {
        let v = self.number(p)?;
        if v.fract() != 0.0 {
            self.err(
                Diagnostic::error(
                    "chan::not_integer",
                    format!("{what} must be a whole number, found {}", show(v)),
                    span(p),
                )
                .label("not a whole number")
                .help(format!(
                    "write e.g. `{}`",
                    show(v.round().clamp(min as f64, max as f64))
                )),
            );
            return None;
        }
        if v < min as f64 || v > max as f64 {
            self.err(
                Diagnostic::error(
                    if v <= 0.0 {
                        "chan::non_positive"
                    } else {
                        "chan::number_range"
                    },
                    format!("{what} must be between {min} and {max}, found {}", show(v)),
                    span(p),
                )
                .label(format!("expected {min}..={max}"))
                .help(format!("write a whole number from {min} to {max}")),
            );
            return None;
        }
        Some(v as usize)
    }

    /// A number with a unit of `dim`, converted to SI.
    fn quantity(&mut self, p: Pair<'_, Rule>, dim: Dimension, what: &str) -> Option<f64> {
        let sp = span(&p);
        let mut inner = p.into_inner();
        let num = inner.next()?;
        let unit = inner.next();
        let value = self.number(&num)?;
        let factor = match (unit, dim) {
            (None, Dimension::None) => 1.0,
            (Some(u), Dimension::None) => {
                self.err(
                    Diagnostic::error(
                        "chan::unexpected_unit",
                        format!("{what} is a plain number and takes no unit"),
                        span(&u),
                    )
                    .label("remove this unit"),
                );
                return None;
            }
            (None, _) => {
                if self.misspelt_unit(&num, dim, what) {
                    return None;
                }
                self.err(
                    Diagnostic::error(
                        "chan::missing_unit",
                        format!("{what} needs a unit of {dim}"),
                        sp,
                    )
                    .label(format!("{} without a unit", dim.with_article()))
                    .help(format!(
                        "write e.g. `{} {}` (units of {dim}: {})",
                        num.as_str(),
                        dim.si_unit(),
                        dim.examples()
                    )),
                );
                return None;
            }
            (Some(u), _) => match units::lookup(u.as_str()) {
                None => {
                    let mut d = Diagnostic::error(
                        "chan::unknown_unit",
                        format!("unknown unit `{}`", u.as_str()),
                        span(&u),
                    )
                    .help(format!(
                        "{what} is {}: use {}",
                        dim.with_article(),
                        dim.examples()
                    ));
                    d = match units::suggest(u.as_str(), Some(dim)) {
                        Some(s) => d.label(format!("did you mean `{s}`?")),
                        None => d.label("not a unit chan knows"),
                    };
                    self.err(d);
                    return None;
                }
                Some((found, _)) if found != dim => {
                    self.err(
                        Diagnostic::error(
                            "chan::wrong_dimension",
                            format!(
                                "{what} needs a unit of {dim}, but `{}` is a unit of {found}",
                                u.as_str()
                            ),
                            span(&u),
                        )
                        .label(format!("expected a unit of {dim}"))
                        .help(format!("units of {dim}: {}", dim.examples())),
                    );
                    return None;
                }
                Some((_, f)) => f,
            },
        };
        let si = value * factor;
        if !si.is_finite() || (value != 0.0 && si == 0.0) {
            self.err(
                Diagnostic::error(
                    "chan::number_range",
                    format!("{what} is out of range in SI units"),
                    sp,
                )
                .label("too large or too small"),
            );
            return None;
        }
        Some(si)
    }

    /// `1 MM`: the grammar knows no unit `MM`, so the quantity ends at the
    /// number and the word parses as an unknown item. Report it as the unit
    /// it was meant to be; true if so.
    fn misspelt_unit(&mut self, num: &Pair<'_, Rule>, dim: Dimension, what: &str) -> bool {
        let input = num.as_span().get_input();
        let end = span(num).1;
        let rest = &input[end..];
        let blanks = rest.len() - rest.trim_start_matches([' ', '\t']).len();
        let rest = &rest[blanks..];
        let len = rest
            .find(|c: char| !(c.is_alphanumeric() || c == '/' || c == '_'))
            .unwrap_or(rest.len());
        let word = &rest[..len];
        if !units::looks_like_unit(word) {
            return false;
        }
        let Some(s) = units::suggest(word, Some(dim)) else {
            return false;
        };
        let at = (end + blanks, end + blanks + len);
        self.unit_words.push(at);
        let case_only = s.eq_ignore_ascii_case(word);
        self.err(
            Diagnostic::error("chan::unknown_unit", format!("unknown unit `{word}`"), at)
                .label(format!("did you mean `{s}`?"))
                .help(format!(
                    "{}{what} is {}: use {}",
                    if case_only {
                        "units are case-sensitive; "
                    } else {
                        ""
                    },
                    dim.with_article(),
                    dim.examples()
                )),
        );
        true
    }

    /// A given sound speed (its span kept for the plausibility checks).
    fn sound_speed(&mut self, q: Pair<'_, Rule>) -> Option<f64> {
        self.spans.sound = Some(span(&q));
        self.positive(q, Dimension::Velocity, "the sound speed")
    }

    /// The VTK frame interval (its span kept for the plausibility checks).
    fn vtk_interval(&mut self, q: Pair<'_, Rule>) -> Option<f64> {
        self.spans.vtk = Some(span(&q));
        self.positive(q, Dimension::Time, "the VTK interval")
    }

    /// A quantity that must be > 0.
    fn positive(&mut self, p: Pair<'_, Rule>, dim: Dimension, what: &str) -> Option<f64> {
        let sp = span(&p);
        let v = self.quantity(p, dim, what)?;
        if v <= 0.0 {
            self.err(
                Diagnostic::error(
                    "chan::non_positive",
                    format!(
                        "{what} must be positive, found {} {}",
                        show(v),
                        dim.si_unit()
                    ),
                    sp,
                )
                .label("must be greater than zero")
                .help(format!(
                    "write {} greater than zero (in {})",
                    dim.with_article(),
                    dim.examples()
                )),
            );
            return None;
        }
        Some(v)
    }

    fn missing(&mut self, what: &str, where_: Span, label: &str, help: &str) {
        self.err(
            Diagnostic::error("chan::missing_item", format!("missing {what}"), where_)
                .label(label.to_string())
                .help(help.to_string()),
        );
    }

    // ---- the file ----------------------------------------------------------------

    fn file(&mut self, file: Pair<'_, Rule>, source: &str) -> Option<Case> {
        let tree = file.clone();
        // Missing top-level items are reported where they would be added.
        let end = source.trim_end().len();
        let whole = (end, end);
        let mut seen = Seen::default();
        let mut items: HashMap<&'static str, Pair<'_, Rule>> = HashMap::new();
        for item in file.into_inner() {
            let key = match item.as_rule() {
                Rule::EOI => continue,
                Rule::unknown_top => {
                    self.unknown(item, "the case", TOP);
                    continue;
                }
                Rule::case_item => "case",
                Rule::dimensions_item => "dimensions",
                Rule::fluid_block => "fluid",
                Rule::channel_block => "channel",
                Rule::periodic_item => "periodic",
                Rule::inlet_block => "inlet",
                Rule::outlet_block => "outlet",
                Rule::force_item => "force",
                Rule::particles_block => "particles",
                Rule::physics_block => "physics",
                Rule::time_block => "time",
                Rule::output_block => "output",
                Rule::sweep_item => "sweep",
                _ => continue,
            };
            let sp = keyword_span(&item);
            if seen.first(self, key, "the case", sp) {
                items.insert(key, item);
            }
        }
        let mut take = |k: &str| items.remove(k);

        let name = match take("case") {
            Some(p) => p.into_inner().nth(1).map(|n| n.as_str().to_string()),
            None => {
                self.missing(
                    "`case <name>`",
                    (0, 0),
                    "the case has no name",
                    "start the file with e.g. `case plates2d`",
                );
                None
            }
        };
        let (dim, dim_span) = match take("dimensions") {
            Some(p) => {
                let sp = span(&p);
                let n = p.into_inner().nth(1).unwrap();
                let d = self.number(&n);
                match d {
                    Some(v) if v == 2.0 || v == 3.0 => (Some(v as usize), sp),
                    Some(v) => {
                        self.err(
                            Diagnostic::error(
                                "chan::bad_dimensions",
                                format!("dimensions must be 2 or 3, found {}", show(v)),
                                span(&n),
                            )
                            .label("expected 2 or 3"),
                        );
                        (None, sp)
                    }
                    None => (None, sp),
                }
            }
            None => {
                self.missing(
                    "`dimensions 2` or `dimensions 3`",
                    (0, 0),
                    "the case does not say 2D or 3D",
                    "add `dimensions 2` (plates) or `dimensions 3` (ducts)",
                );
                (None, (0, 0))
            }
        };
        let fluid = match take("fluid") {
            Some(p) => self.fluid(p),
            None => {
                self.missing(
                    "`fluid { ... }`",
                    whole,
                    "no fluid given",
                    "add `fluid water { density 1000 kg/m3  viscosity 1e-6 m2/s }`",
                );
                None
            }
        };
        let particles = match take("particles") {
            Some(p) => self.particles(p),
            None => {
                self.missing(
                    "`particles { ... }`",
                    whole,
                    "no particle spacing given",
                    "add `particles { spacing 2e-5 m  smoothing 1.0 }`",
                );
                None
            }
        };
        let channel = match take("channel") {
            Some(p) => self.channel(p, dim),
            None => {
                self.missing(
                    "`channel { ... }`",
                    whole,
                    "no channel given",
                    "add `channel { segment { length 4 mm  gap 0.985 mm }  walls 3 layers }`",
                );
                None
            }
        };
        let periodic = take("periodic").map(|p| keyword_span(&p));
        let inlet = take("inlet").map(|p| (keyword_span(&p), self.inlet(p)));
        let inlet_span = inlet.as_ref().map(|i| i.0);
        let outlet = take("outlet").map(|p| (keyword_span(&p), self.outlet(p)));
        let x_boundary = self.x_boundary(periodic, inlet, outlet, whole);
        let force = match take("force") {
            Some(p) => {
                let q = p.into_inner().nth(1).unwrap();
                self.spans.force = Some(span(&q));
                self.quantity(q, Dimension::Acceleration, "the body force")
            }
            None => Some(0.0),
        };
        let physics = match take("physics") {
            Some(p) => self.physics(p),
            None => Some(Physics {
                viscosity: ViscosityModel::Laminar,
                wall: WallModel::NoSlip,
                sound: SoundSpeed::Auto,
                diffusion: None,
            }),
        };
        let time = match take("time") {
            Some(p) => self.time(p),
            None => {
                self.missing(
                    "`time { ... }`",
                    whole,
                    "the case has no end time",
                    "add `time { integrator symplectic  cfl 0.2  end 5 s }`",
                );
                None
            }
        };
        let output = take("output").map(|p| (keyword_span(&p), p));
        let sweep = take("sweep");

        // Everything below needs the parts above; stop if any is broken.
        let (
            name,
            dim,
            fluid,
            particles,
            (channel, seg_spans, walls_span),
            x_boundary,
            force,
            physics,
            time,
        ) = (
            name?,
            dim?,
            fluid?,
            particles?,
            channel?,
            x_boundary?,
            force?,
            physics?,
            time?,
        );
        let end = time.end;
        let mut case = Case {
            output: Output {
                dir: PathBuf::from("out").join(&name),
                vtk_every: Some(end / 20.0),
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
            overrides: Vec::new(),
        };
        let mut ok = true;
        if let Some((_, p)) = output {
            ok &= self.output(p, &mut case);
        }
        if let Some(p) = sweep {
            ok &= self.sweep(p, &mut case);
        }
        self.cross_checks(&case, &seg_spans, walls_span, dim_span);
        self.diags
            .extend(crate::lang::check::plausible::check(&case, &self.spans));
        if let (Some(at), None) = (inlet_span, case.physics.diffusion) {
            self.err(
                Diagnostic::warning(
                    "chan::no_diffusion",
                    "an inlet/outlet case without density diffusion: odd-even pressure noise grows from the outlet",
                    at,
                )
                .label("no `diffusion` in `physics`")
                .help("add `diffusion 0.1` to `physics { ... }` (docs/physics.md, \"Density diffusion\")"),
            );
        }
        // What compile and run would refuse, once the items themselves are right.
        if ok && !self.diags.iter().any(Diagnostic::is_error) {
            self.feasible(&case, tree);
        }
        ok.then_some(case)
    }

    fn fluid(&mut self, p: Pair<'_, Rule>) -> Option<Fluid> {
        let head = keyword_span(&p);
        let mut seen = Seen::default();
        let mut name = "fluid".to_string();
        let (mut density, mut viscosity) = (None, None);
        let mut bad = false;
        for it in p.into_inner().skip(1) {
            match it.as_rule() {
                Rule::name => name = it.as_str().to_string(),
                Rule::density_item if seen.first(self, "density", "fluid", keyword_span(&it)) => {
                    let q = it.into_inner().nth(1).unwrap();
                    density = self.positive(q, Dimension::Density, "the density");
                    bad |= density.is_none();
                }
                Rule::viscosity_nu_item
                    if seen.first(self, "viscosity", "fluid", keyword_span(&it)) =>
                {
                    let q = it.into_inner().nth(1).unwrap();
                    viscosity = self.positive(q, Dimension::KinematicViscosity, "the viscosity");
                    bad |= viscosity.is_none();
                }
                Rule::unknown_fluid => self.unknown(it, "fluid", &["density", "viscosity"]),
                _ => bad = true,
            }
        }
        if density.is_none() && !seen.at.contains_key("density") {
            self.missing(
                "`density` in fluid",
                head,
                "this fluid has no density",
                "add `density 1000 kg/m3`",
            );
        }
        if viscosity.is_none() && !seen.at.contains_key("viscosity") {
            self.missing(
                "`viscosity` in fluid",
                head,
                "this fluid has no viscosity",
                "add `viscosity 1e-6 m2/s` (kinematic viscosity; water at 20 °C)",
            );
        }
        if bad {
            return None;
        }
        Some(Fluid {
            name,
            density: density?,
            viscosity: viscosity?,
        })
    }

    fn particles(&mut self, p: Pair<'_, Rule>) -> Option<Particles> {
        let head = keyword_span(&p);
        let mut seen = Seen::default();
        let (mut spacing, mut smoothing) =
            (None, Some(crate::lang::check::plausible::DEFAULT_SMOOTHING));
        for it in p.into_inner().skip(1) {
            match it.as_rule() {
                Rule::spacing_item
                    if seen.first(self, "spacing", "particles", keyword_span(&it)) =>
                {
                    let q = it.into_inner().nth(1).unwrap();
                    spacing = Some(self.positive(q, Dimension::Length, "the particle spacing"));
                }
                Rule::smoothing_item
                    if seen.first(self, "smoothing", "particles", keyword_span(&it)) =>
                {
                    let n = it.into_inner().nth(1).unwrap();
                    self.spans.smoothing = Some(span(&n));
                    smoothing = self.positive_number(&n, "the smoothing coefficient", false);
                }
                Rule::unknown_particles => self.unknown(it, "particles", &["spacing", "smoothing"]),
                _ => {}
            }
        }
        let spacing = match spacing {
            Some(s) => s,
            None => {
                self.missing(
                    "`spacing` in particles",
                    head,
                    "no particle spacing dp",
                    "add `spacing 2e-5 m` (the initial inter-particle distance dp)",
                );
                None
            }
        };
        Some(Particles {
            spacing: spacing?,
            smoothing: smoothing?,
        })
    }

    /// The channel, each segment's section span and the `walls` span (for
    /// the cross checks).
    fn channel(
        &mut self,
        p: Pair<'_, Rule>,
        dim: Option<usize>,
    ) -> Option<(Channel, Vec<Span>, Span)> {
        let head = keyword_span(&p);
        let mut seen = Seen::default();
        let mut start = Some(0.0);
        let mut align = Align::Centre;
        let mut walls = None;
        let mut segments = Vec::new();
        for it in p.into_inner().skip(1) {
            match it.as_rule() {
                Rule::start_item if seen.first(self, "start", "channel", keyword_span(&it)) => {
                    let q = it.into_inner().nth(1).unwrap();
                    start = self.quantity(q, Dimension::Length, "the channel start");
                }
                Rule::align_item if seen.first(self, "align", "channel", keyword_span(&it)) => {
                    let a = it.into_inner().nth(1).unwrap();
                    align = match a.as_str() {
                        "bottom" => Align::Bottom,
                        _ => Align::Centre,
                    };
                }
                Rule::walls_item if seen.first(self, "walls", "channel", keyword_span(&it)) => {
                    let ksp = keyword_span(&it);
                    let n = it.into_inner().nth(1).unwrap();
                    walls = Some((
                        self.integer(&n, "the number of wall layers", 1, MAX_WALL_LAYERS),
                        ksp,
                    ));
                }
                Rule::segment_block => segments.push(self.segment(it, dim, segments.len())),
                Rule::unknown_channel => {
                    self.unknown(it, "channel", &["start", "segment", "align", "walls"])
                }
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
        let walls_span = walls.as_ref().map_or(head, |w| w.1);
        let wall_layers = match walls {
            Some((n, _)) => n,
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
        let mut spans = Vec::new();
        for d in drafts {
            let (section, sp) = d.section?;
            out.push(Segment {
                name: d.name,
                length: d.length?,
                section,
                span: d.span,
            });
            spans.push(sp);
        }
        if out.is_empty() {
            return None;
        }
        Some((
            Channel {
                start: start?,
                segments: out,
                align,
                wall_layers: wall_layers?,
            },
            spans,
            walls_span,
        ))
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
                    self.err(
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

    fn segment(
        &mut self,
        p: Pair<'_, Rule>,
        dim: Option<usize>,
        index: usize,
    ) -> Option<SegmentDraft> {
        let whole = span(&p);
        let head = keyword_span(&p);
        let mut seen = Seen::default();
        let mut d = SegmentDraft {
            name: format!("segment{}", index + 1),
            name_span: None,
            length: None,
            section: None,
            span: whole,
        };
        let mut bad = false;
        for it in p.into_inner().skip(1) {
            let sp = span(&it);
            match it.as_rule() {
                Rule::name => {
                    d.name = it.as_str().to_string();
                    d.name_span = Some(sp);
                }
                Rule::length_item if seen.first(self, "length", "a segment", keyword_span(&it)) => {
                    let q = it.into_inner().nth(1).unwrap();
                    d.length = self.positive(q, Dimension::Length, "the segment length");
                    bad |= d.length.is_none();
                }
                Rule::gap_item | Rule::square_item | Rule::rect_item => {
                    if !seen.first(self, "section", "a segment", keyword_span(&it)) {
                        bad = true;
                        continue;
                    }
                    let rule = it.as_rule();
                    let mut qs = it
                        .into_inner()
                        .skip(1)
                        .filter(|q| q.as_rule() == Rule::quantity);
                    let a = qs
                        .next()
                        .and_then(|q| self.positive(q, Dimension::Length, "the section size"));
                    let b = qs
                        .next()
                        .and_then(|q| self.positive(q, Dimension::Length, "the section height"));
                    let section = match (rule, a, b) {
                        (Rule::gap_item, Some(g), _) => Some(Section::Gap(g)),
                        (Rule::square_item, Some(s), _) => Some(Section::Rect {
                            width: s,
                            height: s,
                        }),
                        (Rule::rect_item, Some(w), Some(h)) => Some(Section::Rect {
                            width: w,
                            height: h,
                        }),
                        _ => None,
                    };
                    let Some(section) = section else {
                        bad = true;
                        continue;
                    };
                    let is_2d = matches!(section, Section::Gap(_));
                    match dim {
                        Some(3) if is_2d => {
                            self.err(
                                Diagnostic::error(
                                    "chan::section_dimension",
                                    "`gap` is a 2D section, but the case has `dimensions 3`",
                                    sp,
                                )
                                .label("a 2D section")
                                .help("in 3D write `square <side>` or `rect <width> by <height>`"),
                            );
                            bad = true;
                        }
                        Some(2) if !is_2d => {
                            self.err(
                                Diagnostic::error(
                                    "chan::section_dimension",
                                    "this is a 3D section, but the case has `dimensions 2`",
                                    sp,
                                )
                                .label("a 3D section")
                                .help("in 2D a section is the gap between the plates: `gap <H>`"),
                            );
                            bad = true;
                        }
                        _ => d.section = Some((section, sp)),
                    }
                }
                Rule::unknown_segment => {
                    self.unknown(it, "a segment", &["length", "gap", "square", "rect"])
                }
                _ => {}
            }
        }
        if !seen.at.contains_key("length") {
            self.missing(
                "`length` in segment",
                head,
                "how long is this segment?",
                "add e.g. `length 4 mm`",
            );
            bad = true;
        }
        if !seen.at.contains_key("section") {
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

    fn inlet(&mut self, p: Pair<'_, Rule>) -> Option<Inlet> {
        let head = keyword_span(&p);
        let mut seen = Seen::default();
        let (mut velocity, mut buffer) = (None, None);
        for it in p.into_inner().skip(1) {
            match it.as_rule() {
                Rule::velocity_item if seen.first(self, "velocity", "inlet", keyword_span(&it)) => {
                    let q = it.into_inner().nth(1).unwrap();
                    self.spans.velocity = Some(span(&q));
                    velocity = Some(self.positive(q, Dimension::Velocity, "the inlet velocity"));
                }
                Rule::buffer_item if seen.first(self, "buffer", "inlet", keyword_span(&it)) => {
                    let n = it.into_inner().nth(1).unwrap();
                    self.spans.inlet_buffer = Some(span(&n));
                    buffer = Some(self.integer(&n, "the inlet buffer layers", 1, 64));
                }
                Rule::unknown_inlet => self.unknown(it, "inlet", &["velocity", "buffer"]),
                _ => {}
            }
        }
        if velocity.is_none() {
            self.missing(
                "`velocity` in inlet",
                head,
                "no inflow velocity",
                "add e.g. `velocity 8.075e-5 m/s`",
            );
        }
        if buffer.is_none() {
            self.missing(
                "`buffer` in inlet",
                head,
                "no buffer zone",
                "add e.g. `buffer 4 layers` (≥ 2h/dp)",
            );
        }
        Some(Inlet {
            velocity: velocity??,
            buffer_layers: buffer??,
        })
    }

    fn outlet(&mut self, p: Pair<'_, Rule>) -> Option<Outlet> {
        let head = keyword_span(&p);
        let mut seen = Seen::default();
        let (mut pressure, mut buffer) = (Some(Some(0.0)), None);
        for it in p.into_inner().skip(1) {
            match it.as_rule() {
                Rule::pressure_item
                    if seen.first(self, "pressure", "outlet", keyword_span(&it)) =>
                {
                    let q = it.into_inner().nth(1).unwrap();
                    self.spans.pressure = Some(span(&q));
                    pressure = Some(self.quantity(q, Dimension::Pressure, "the outlet pressure"));
                }
                Rule::buffer_item if seen.first(self, "buffer", "outlet", keyword_span(&it)) => {
                    let n = it.into_inner().nth(1).unwrap();
                    self.spans.outlet_buffer = Some(span(&n));
                    buffer = Some(self.integer(&n, "the outlet buffer layers", 1, 64));
                }
                Rule::unknown_outlet => self.unknown(it, "outlet", &["pressure", "buffer"]),
                _ => {}
            }
        }
        if buffer.is_none() {
            self.missing(
                "`buffer` in outlet",
                head,
                "no buffer zone",
                "add e.g. `buffer 4 layers` (≥ 2h/dp)",
            );
        }
        Some(Outlet {
            pressure: pressure??,
            buffer_layers: buffer??,
        })
    }

    fn x_boundary(
        &mut self,
        periodic: Option<Span>,
        inlet: Option<(Span, Option<Inlet>)>,
        outlet: Option<(Span, Option<Outlet>)>,
        whole: Span,
    ) -> Option<XBoundary> {
        match (periodic, inlet, outlet) {
            (Some(p), i, o) if i.is_some() || o.is_some() => {
                // (matched first, so the arms below see no periodic)
                let other = i.map(|x| x.0).or(o.map(|x| x.0)).unwrap();
                self.err(
                    Diagnostic::error(
                        "chan::periodic_and_inlet",
                        "a case is either periodic or has an inlet and an outlet, not both",
                        p,
                    )
                    .label("periodic here")
                    .related(other, "inlet/outlet here")
                    .help("delete `periodic` for developing flow, or the inlet/outlet for fully developed flow"),
                );
                None
            }
            (Some(_), _, _) => Some(XBoundary::Periodic),
            (None, Some((_, i)), Some((_, o))) => Some(XBoundary::InletOutlet {
                inlet: i?,
                outlet: o?,
            }),
            (None, Some((sp, _)), None) => {
                self.err(
                    Diagnostic::error("chan::inlet_without_outlet", "an inlet needs an outlet", sp)
                        .label("inlet here, but no outlet")
                        .help("add `outlet { pressure 0 Pa  buffer 4 layers }`"),
                );
                None
            }
            (None, None, Some((sp, _))) => {
                self.err(
                    Diagnostic::error("chan::outlet_without_inlet", "an outlet needs an inlet", sp)
                        .label("outlet here, but no inlet")
                        .help("add `inlet { velocity 1e-4 m/s  buffer 4 layers }`"),
                );
                None
            }
            (None, None, None) => {
                self.missing(
                    "the x boundaries",
                    whole,
                    "neither periodic nor inlet/outlet",
                    "add `periodic`, or `inlet { ... }` and `outlet { ... }`",
                );
                None
            }
        }
    }

    fn physics(&mut self, p: Pair<'_, Rule>) -> Option<Physics> {
        let mut seen = Seen::default();
        let mut ph = Physics {
            viscosity: ViscosityModel::Laminar,
            wall: WallModel::NoSlip,
            sound: SoundSpeed::Auto,
            diffusion: None,
        };
        let mut bad = false;
        for it in p.into_inner().skip(1) {
            let rule = it.as_rule();
            let key = match rule {
                Rule::viscosity_model => "viscosity",
                Rule::boundary_item => "boundary",
                Rule::sound_item => "sound",
                Rule::diffusion_item => "diffusion",
                Rule::unknown_physics => {
                    self.unknown(
                        it,
                        "physics",
                        &["viscosity", "boundary", "sound", "diffusion"],
                    );
                    continue;
                }
                _ => continue,
            };
            if !seen.first(self, key, "physics", keyword_span(&it)) {
                continue;
            }
            let kids: Vec<_> = it.into_inner().skip(1).collect();
            let arg = kids[0].clone();
            match rule {
                Rule::viscosity_model => {
                    ph.viscosity = match kids.get(1) {
                        // `artificial <alpha>`
                        Some(n) => {
                            match self.positive_number(n, "the artificial viscosity α", false) {
                                Some(alpha) => ViscosityModel::Artificial { alpha },
                                None => {
                                    bad = true;
                                    continue;
                                }
                            }
                        }
                        None => ViscosityModel::Laminar,
                    };
                }
                Rule::boundary_item => {
                    ph.wall = if arg.as_str() == "dbc" {
                        WallModel::Dbc
                    } else {
                        WallModel::NoSlip
                    }
                }
                Rule::sound_item => match arg.as_rule() {
                    Rule::k_auto => ph.sound = SoundSpeed::Auto,
                    _ => match self.sound_speed(arg) {
                        Some(c) => ph.sound = SoundSpeed::Fixed(c),
                        None => bad = true,
                    },
                },
                Rule::diffusion_item => match arg.as_rule() {
                    Rule::k_off => ph.diffusion = None,
                    _ => match self.positive_number(&arg, "the diffusion coefficient δ", true) {
                        Some(d) => ph.diffusion = Some(d),
                        None => bad = true,
                    },
                },
                _ => {}
            }
        }
        (!bad).then_some(ph)
    }

    fn time(&mut self, p: Pair<'_, Rule>) -> Option<Time> {
        let head = keyword_span(&p);
        self.spans.time = head;
        let mut seen = Seen::default();
        let mut integrator = Some(Integrator::Symplectic);
        let mut cfl = Some(0.2);
        let mut end = None;
        let mut steady = Some(None);
        for it in p.into_inner().skip(1) {
            match it.as_rule() {
                Rule::integrator_item
                    if seen.first(self, "integrator", "time", keyword_span(&it)) =>
                {
                    let arg = it.into_inner().nth(1).unwrap();
                    integrator = if arg.as_rule() == Rule::verlet {
                        match arg.into_inner().nth(2) {
                            Some(n) => self
                                .integer(&n, "the Verlet full-step interval", 1, 1_000_000)
                                .map(|n| Integrator::Verlet { full_step_every: n }),
                            None => Some(Integrator::Verlet {
                                full_step_every: 40,
                            }),
                        }
                    } else {
                        Some(Integrator::Symplectic)
                    };
                }
                Rule::cfl_item if seen.first(self, "cfl", "time", keyword_span(&it)) => {
                    let n = it.into_inner().nth(1).unwrap();
                    cfl = self.positive_number(&n, "the CFL number", false);
                    if let Some(c) = cfl {
                        if c > 1.0 {
                            self.err(
                                Diagnostic::error(
                                    "chan::number_range",
                                    format!("a CFL number of {} is unstable", show(c)),
                                    span(&n),
                                )
                                .label("must be at most 1")
                                .help("0.1–0.3 is usual for SPH"),
                            );
                            cfl = None;
                        }
                    }
                }
                Rule::end_item if seen.first(self, "end", "time", keyword_span(&it)) => {
                    let q = it.into_inner().nth(1).unwrap();
                    end = Some(self.positive(q, Dimension::Time, "the end time"));
                }
                Rule::steady_item if seen.first(self, "steady", "time", keyword_span(&it)) => {
                    self.spans.steady = Some(keyword_span(&it));
                    let mut inner = it.into_inner().skip(1);
                    let tol = inner.next().and_then(|n| {
                        self.spans.steady_tol = Some(span(&n));
                        self.positive_number(&n, "the steady-state tolerance", false)
                    });
                    let window = match inner.find(|q| q.as_rule() == Rule::quantity) {
                        Some(q) => {
                            self.spans.steady_window = Some(span(&q));
                            self.positive(q, Dimension::Time, "the steady-state window")
                                .map(Some)
                        }
                        None => Some(None),
                    };
                    steady = match (tol, window) {
                        (Some(tolerance), Some(window)) => {
                            Some(Some(SteadyStop { tolerance, window }))
                        }
                        _ => None,
                    };
                }
                Rule::unknown_time => {
                    self.unknown(it, "time", &["integrator", "cfl", "end", "steady"])
                }
                _ => {}
            }
        }
        if end.is_none() {
            self.missing(
                "`end` in time",
                head,
                "when does the run end?",
                "add e.g. `end 5 s`",
            );
        }
        Some(Time {
            integrator: integrator?,
            cfl: cfl?,
            end: end??,
            steady: steady?,
        })
    }

    /// Fill the output part of `case`; false if it has errors.
    fn output(&mut self, p: Pair<'_, Rule>, case: &mut Case) -> bool {
        let mut seen = Seen::default();
        let mut ok = true;
        let (x0, x1) = (case.channel.start, case.x_end());
        let (wmax, hmax) = case.envelope();
        for it in p.into_inner().skip(1) {
            let item_span = span(&it);
            match it.as_rule() {
                Rule::string => {
                    let dir = it.into_inner().next().map_or("", |s| s.as_str());
                    if dir.trim().is_empty() {
                        self.err(
                            Diagnostic::error(
                                "chan::empty_path",
                                "the output directory is empty",
                                item_span,
                            )
                            .label("an empty path")
                            .help("write e.g. `output \"out/plates2d\" { ... }`"),
                        );
                        ok = false;
                    } else if Path::new(dir).file_name().is_none() {
                        // `/`, `.`, `..`, `C:\`: a directory the run would
                        // fill with frames and clear of old ones.
                        self.err(
                            Diagnostic::error(
                                "chan::output_path",
                                format!("the output directory `{dir}` names no directory of its own"),
                                item_span,
                            )
                            .label("a root, `.` or `..`")
                            .help(format!(
                                "a run writes its frames, CSVs and report into its output directory: write e.g. `output \"out/{}\" {{ ... }}`",
                                case.name
                            )),
                        );
                        ok = false;
                    } else {
                        case.output.dir = PathBuf::from(dir);
                    }
                }
                Rule::vtk_item if seen.first(self, "vtk", "output", keyword_span(&it)) => {
                    match it.into_inner().find(|q| q.as_rule() == Rule::quantity) {
                        Some(q) => match self.vtk_interval(q) {
                            Some(v) => case.output.vtk_every = Some(v),
                            None => ok = false,
                        },
                        None => case.output.vtk_every = None,
                    }
                }
                Rule::profile_item => {
                    let mut x = None;
                    let mut axes = Vec::new();
                    let mut at = None;
                    for c in it.into_inner() {
                        match c.as_rule() {
                            Rule::station => x = self.station(c, x0, x1),
                            Rule::axis => axes.push((c.as_str(), span(&c))),
                            Rule::quantity => {
                                at = Some((
                                    span(&c),
                                    self.quantity(c, Dimension::Length, "the profile position"),
                                ))
                            }
                            _ => {}
                        }
                    }
                    let axis_of = |s: &str| if s == "y" { Axis::Y } else { Axis::Z };
                    let (along, along_span) = axes[0];
                    let mut through = None;
                    if case.dim == 2 {
                        if along == "z" {
                            self.err(
                                Diagnostic::error(
                                    "chan::section_dimension",
                                    "a 2D case has no z axis",
                                    along_span,
                                )
                                .label("z in a 2D case")
                                .help("in 2D a profile runs across the gap: `along y`"),
                            );
                            ok = false;
                        }
                        if let Some((sp, _)) = at {
                            self.err(
                                Diagnostic::error(
                                    "chan::section_dimension",
                                    "a 2D profile has no second coordinate",
                                    sp,
                                )
                                .label("not used in 2D")
                                .help("delete the `at ... = ...` part"),
                            );
                            ok = false;
                        }
                    } else {
                        let other = if along == "y" { Axis::Z } else { Axis::Y };
                        let limit = if other == Axis::Y { wmax } else { hmax };
                        match at {
                            Some((sp, Some(v))) => {
                                let (name, asp) = axes[1];
                                if axis_of(name) != other {
                                    self.err(
                                        Diagnostic::error(
                                            "chan::bad_profile",
                                            format!(
                                                "a profile along {along} is taken at a fixed {}",
                                                if other == Axis::Y { "y" } else { "z" }
                                            ),
                                            asp,
                                        )
                                        .label("the same axis twice")
                                        .help(format!(
                                            "write `along {along} at {} = ...`",
                                            if other == Axis::Y { "y" } else { "z" }
                                        )),
                                    );
                                    ok = false;
                                } else if v < 0.0 || v > limit {
                                    self.err(
                                        Diagnostic::error("chan::probe_outside", format!("{name} = {} mm is outside the channel (0 to {} mm)", show(v * 1e3), show(limit * 1e3)), sp)
                                            .label("outside the fluid")
                                            .help(format!("pick a position between 0 and {} mm", show(limit * 1e3))),
                                    );
                                    ok = false;
                                } else {
                                    through = Some((other, v));
                                }
                            }
                            Some((_, None)) => ok = false,
                            None => through = Some((other, limit / 2.0)),
                        }
                    }
                    match x {
                        Some(x) => case.output.probes.push(Probe::Profile {
                            x,
                            along: axis_of(along),
                            through,
                            span: item_span,
                        }),
                        None => ok = false,
                    }
                }
                Rule::flowrate_item => {
                    let mut stations = Vec::new();
                    for q in it.into_inner().filter(|q| q.as_rule() == Rule::quantity) {
                        let sp = span(&q);
                        match self.quantity(q, Dimension::Length, "a flow-rate station") {
                            Some(v) if self.in_channel(v, x0, x1, sp) => stations.push(v),
                            _ => ok = false,
                        }
                    }
                    case.output.probes.push(Probe::FlowRate {
                        stations,
                        span: item_span,
                    });
                }
                Rule::shear_item => {
                    let st = it.into_inner().nth(1).unwrap();
                    match self.station(st, x0, x1) {
                        Some(x) => case
                            .output
                            .probes
                            .push(Probe::WallShear { x, span: item_span }),
                        None => ok = false,
                    }
                }
                Rule::unknown_output => {
                    self.unknown(it, "output", &["vtk", "profile", "flowrate", "shear"])
                }
                _ => {}
            }
        }
        ok
    }

    fn station(&mut self, st: Pair<'_, Rule>, x0: f64, x1: f64) -> Option<f64> {
        let q = st.into_inner().find(|q| q.as_rule() == Rule::quantity)?;
        let sp = span(&q);
        let v = self.quantity(q, Dimension::Length, "the station")?;
        self.in_channel(v, x0, x1, sp).then_some(v)
    }

    fn in_channel(&mut self, x: f64, x0: f64, x1: f64, sp: Span) -> bool {
        if x < x0 || x > x1 {
            self.err(
                Diagnostic::error(
                    "chan::probe_outside",
                    format!("station x = {} mm is outside the channel", show(x * 1e3)),
                    sp,
                )
                .label("outside the channel")
                .help(format!(
                    "the channel runs from x = {} mm to {} mm",
                    show(x0 * 1e3),
                    show(x1 * 1e3)
                )),
            );
            return false;
        }
        true
    }

    fn sweep(&mut self, p: Pair<'_, Rule>, case: &mut Case) -> bool {
        let mut inner = p.into_inner().skip(1);
        let name = inner.next().unwrap();
        let word = name.as_str();
        let Some(&(_, param, dim)) = SWEEP_PARAMS.iter().find(|(n, _, _)| *n == word) else {
            let names: Vec<&str> = SWEEP_PARAMS.iter().map(|(n, _, _)| *n).collect();
            let mut d = Diagnostic::error(
                "chan::unknown_sweep_param",
                format!("cannot sweep `{word}`"),
                span(&name),
            )
            .help(format!("a sweep varies one of: {}", names.join(", ")));
            d = match nearest(word, &names) {
                Some(s) => d.label(format!("did you mean `{s}`?")),
                None => d.label("not a sweepable parameter"),
            };
            self.err(d);
            return false;
        };
        if param == SweepParam::Velocity && case.is_periodic() {
            self.err(
                Diagnostic::error(
                    "chan::unknown_sweep_param",
                    "a periodic case has no inlet velocity to sweep",
                    span(&name),
                )
                .label("no inlet in this case")
                .help("sweep `force` to vary the flow of a periodic case"),
            );
            return false;
        }
        let mut values = Vec::new();
        let mut ok = true;
        for q in inner {
            let v = if param == SweepParam::Force {
                self.quantity(q, dim, "a swept value")
            } else {
                self.positive(q, dim, "a swept value")
            };
            match v {
                Some(v) => values.push(v),
                None => ok = false,
            }
        }
        case.sweep = Some(Sweep { param, values });
        ok
    }

    /// Checks across items: resolution, wall layers, what drives the flow.
    fn cross_checks(&mut self, case: &Case, sections: &[Span], walls: Span, dim_span: Span) {
        let dp = case.particles.spacing;
        // Narrowest section in particles.
        let (i, seg) = case
            .channel
            .segments
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.section.narrowest().total_cmp(&b.1.section.narrowest()))
            .unwrap();
        let n = case.particles_across();
        let want = |k: f64| k * dp * 1e3;
        if n < 10 {
            self.err(
                Diagnostic::error(
                    "chan::too_coarse",
                    format!(
                        "only {n} particles across segment `{}`; at least 10 are needed",
                        seg.name
                    ),
                    sections[i],
                )
                .label(format!("{n} particles across"))
                .help(format!(
                    "make the spacing at most {:.4e} m (10 across), better {:.4e} m (20 across); or widen this section to {:.4} mm",
                    seg.section.narrowest() / 10.0,
                    seg.section.narrowest() / 20.0,
                    want(10.0)
                )),
            );
        } else if n < 20 {
            self.err(
                Diagnostic::warning(
                    "chan::coarse",
                    format!(
                        "only {n} particles across segment `{}`: expect errors of several percent",
                        seg.name
                    ),
                    sections[i],
                )
                .label(format!("{n} particles across"))
                .help(format!(
                    "a spacing of {:.4e} m gives 20 across",
                    seg.section.narrowest() / 20.0
                )),
            );
        }
        let needed = case.wall_layers_needed();
        if case.channel.wall_layers < needed {
            let h = case.smoothing_length();
            self.err(
                Diagnostic::error(
                    "chan::too_few_wall_layers",
                    format!(
                        "{} wall layers do not cover the kernel support: {needed} are needed",
                        case.channel.wall_layers
                    ),
                    walls,
                )
                .label(format!(
                    "layers·dp = {:.3} dp < 2h = {:.3} dp",
                    case.channel.wall_layers as f64,
                    2.0 * h / dp
                ))
                .help(if needed > MAX_WALL_LAYERS {
                    // No `walls` line can be written: say what smoothing fits.
                    let root = (case.dim as f64).sqrt();
                    format!(
                        "no wall thickness can cover it: at most {MAX_WALL_LAYERS} layers are allowed, which cover smoothing ≤ {}; with `walls {} layers`, write `smoothing {}` or less (the usual is {})",
                        crate::io::format::sig(MAX_WALL_LAYERS as f64 / (2.0 * root), 3),
                        case.channel.wall_layers,
                        crate::io::format::sig(case.channel.wall_layers as f64 / (2.0 * root), 3),
                        crate::io::format::num(crate::lang::check::plausible::DEFAULT_SMOOTHING)
                    )
                } else {
                    format!("write `walls {needed} layers`")
                }),
            );
        }
        if case.is_periodic() && case.body_force == 0.0 {
            self.err(
                Diagnostic::warning(
                    "chan::no_driving_force",
                    "a periodic case without a body force has nothing to drive the flow",
                    dim_span,
                )
                .label("the fluid will stay at rest")
                .help("add e.g. `force 0.001 m/s2`"),
            );
        }
    }
}

/// The span of an item's leading keyword (where "duplicate" and "missing"
/// diagnostics point).
fn keyword_span(p: &Pair<'_, Rule>) -> Span {
    p.clone()
        .into_inner()
        .next()
        .map_or_else(|| span(p), |k| span(&k))
}
