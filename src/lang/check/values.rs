//! Readers of values: numbers, whole numbers, and quantities with a unit
//! of a given dimension, converted to SI; each reports what is wrong with
//! the value it was given.

use super::Checker;
use crate::io::format::num;
use crate::lang::diagnostic::{Diagnostic, Span};
use crate::lang::syntax::{self, Rule};
use crate::lang::units::{self, Dimension};
use pest::iterators::Pair;

impl Checker {
    /// A number as written, refused if it is not finite or underflows to 0.
    pub(super) fn number(&mut self, p: &Pair<'_, Rule>) -> Option<f64> {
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
                self.report(
                    Diagnostic::error(
                        "chan::number_range",
                        format!("`{text}` is out of range"),
                        syntax::span(p),
                    )
                    .label(label)
                    .help("use a number between about 1e-300 and 1e300"),
                );
                None
            }
        }
    }

    /// A plain number (no unit) that must be > 0 (or ≥ 0 with `allow_zero`).
    pub(super) fn positive_number(
        &mut self,
        p: &Pair<'_, Rule>,
        what: &str,
        allow_zero: bool,
    ) -> Option<f64> {
        let v = self.number(p)?;
        if v < 0.0 || (v == 0.0 && !allow_zero) {
            let bound = if allow_zero {
                "zero or more"
            } else {
                "positive"
            };
            self.report(
                Diagnostic::error(
                    "chan::non_positive",
                    format!("{what} must be {bound}, found {}", num(v)),
                    syntax::span(p),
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
    pub(super) fn integer(
        &mut self,
        p: &Pair<'_, Rule>,
        what: &str,
        min: usize,
        max: usize,
    ) -> Option<usize> {
        let v = self.number(p)?;
        if v.fract() != 0.0 {
            self.report(
                Diagnostic::error(
                    "chan::not_integer",
                    format!("{what} must be a whole number, found {}", num(v)),
                    syntax::span(p),
                )
                .label("not a whole number")
                .help(format!(
                    "write e.g. `{}`",
                    num(v.round().clamp(min as f64, max as f64))
                )),
            );
            return None;
        }
        if v < min as f64 || v > max as f64 {
            self.report(
                Diagnostic::error(
                    if v <= 0.0 {
                        "chan::non_positive"
                    } else {
                        "chan::number_range"
                    },
                    format!("{what} must be between {min} and {max}, found {}", num(v)),
                    syntax::span(p),
                )
                .label(format!("expected {min}..={max}"))
                .help(format!("write a whole number from {min} to {max}")),
            );
            return None;
        }
        Some(v as usize)
    }

    /// A number with a unit of `dim`, converted to SI.
    pub(super) fn quantity(
        &mut self,
        p: Pair<'_, Rule>,
        dim: Dimension,
        what: &str,
    ) -> Option<f64> {
        let sp = syntax::span(&p);
        let mut inner = p.into_inner();
        let digits = inner.next()?;
        let unit = inner.next();
        let value = self.number(&digits)?;
        let factor = match unit {
            Some(u) => self.unit_factor(u, dim, what)?,
            None if matches!(dim, Dimension::None) => 1.0,
            None => {
                self.missing_unit(&digits, dim, what, sp);
                return None;
            }
        };
        let si = value * factor;
        if !si.is_finite() || (value != 0.0 && si == 0.0) {
            self.report(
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

    /// The SI factor of the unit written after a number, which must be of
    /// `dim`; None (reported) if the quantity takes no unit, the unit is
    /// unknown or of another dimension.
    fn unit_factor(&mut self, u: Pair<'_, Rule>, dim: Dimension, what: &str) -> Option<f64> {
        if matches!(dim, Dimension::None) {
            self.report(
                Diagnostic::error(
                    "chan::unexpected_unit",
                    format!("{what} is a plain number and takes no unit"),
                    syntax::span(&u),
                )
                .label("remove this unit"),
            );
            return None;
        }
        match units::lookup(u.as_str()) {
            None => {
                let mut d = Diagnostic::error(
                    "chan::unknown_unit",
                    format!("unknown unit `{}`", u.as_str()),
                    syntax::span(&u),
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
                self.report(d);
                None
            }
            Some((found, _)) if found != dim => {
                self.report(
                    Diagnostic::error(
                        "chan::wrong_dimension",
                        format!(
                            "{what} needs a unit of {dim}, but `{}` is a unit of {found}",
                            u.as_str()
                        ),
                        syntax::span(&u),
                    )
                    .label(format!("expected a unit of {dim}"))
                    .help(format!("units of {dim}: {}", dim.examples())),
                );
                None
            }
            Some((_, f)) => Some(f),
        }
    }

    /// A number written without the unit its quantity needs (or with a
    /// misspelt one the grammar did not take as a unit).
    fn missing_unit(&mut self, digits: &Pair<'_, Rule>, dim: Dimension, what: &str, sp: Span) {
        if self.misspelt_unit(digits, dim, what) {
            return;
        }
        self.report(
            Diagnostic::error(
                "chan::missing_unit",
                format!("{what} needs a unit of {dim}"),
                sp,
            )
            .label(format!("{} without a unit", dim.with_article()))
            .help(format!(
                "write e.g. `{} {}` (units of {dim}: {})",
                digits.as_str(),
                dim.si_unit(),
                dim.examples()
            )),
        );
    }

    /// `1 MM`: the grammar knows no unit `MM`, so the quantity ends at the
    /// number and the word parses as an unknown item. Report it as the unit
    /// it was meant to be; true if so.
    fn misspelt_unit(&mut self, digits: &Pair<'_, Rule>, dim: Dimension, what: &str) -> bool {
        let input = digits.as_span().get_input();
        let end = syntax::span(digits).1;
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
        self.report(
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

    /// A quantity that must be > 0.
    pub(super) fn positive(
        &mut self,
        p: Pair<'_, Rule>,
        dim: Dimension,
        what: &str,
    ) -> Option<f64> {
        let sp = syntax::span(&p);
        let v = self.quantity(p, dim, what)?;
        if v <= 0.0 {
            self.report(
                Diagnostic::error(
                    "chan::non_positive",
                    format!(
                        "{what} must be positive, found {} {}",
                        num(v),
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
}
