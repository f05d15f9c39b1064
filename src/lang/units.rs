//! Units of the language: each spelling maps to a physical dimension and a
//! factor to SI. The checker rejects a unit of the wrong dimension by name.

use std::fmt;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    Length,
    Time,
    Velocity,
    Acceleration,
    Density,
    KinematicViscosity,
    Pressure,
    /// A plain number (smoothing coefficient, CFL, ...).
    None,
}

impl Dimension {
    /// The SI unit, as written in a .chan file.
    pub fn si_unit(self) -> &'static str {
        match self {
            Dimension::Length => "m",
            Dimension::Time => "s",
            Dimension::Velocity => "m/s",
            Dimension::Acceleration => "m/s2",
            Dimension::Density => "kg/m3",
            Dimension::KinematicViscosity => "m2/s",
            Dimension::Pressure => "Pa",
            Dimension::None => "",
        }
    }
    /// Units of this dimension, for a help text.
    pub fn examples(self) -> &'static str {
        match self {
            Dimension::Length => "m, mm, um",
            Dimension::Time => "s, ms",
            Dimension::Velocity => "m/s, mm/s, um/s",
            Dimension::Acceleration => "m/s2, mm/s2",
            Dimension::Density => "kg/m3, g/cm3",
            Dimension::KinematicViscosity => "m2/s, mm2/s",
            Dimension::Pressure => "Pa, kPa",
            Dimension::None => "no unit",
        }
    }
}

impl fmt::Display for Dimension {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Dimension::Length => "length",
            Dimension::Time => "time",
            Dimension::Velocity => "velocity",
            Dimension::Acceleration => "acceleration",
            Dimension::Density => "density",
            Dimension::KinematicViscosity => "kinematic viscosity",
            Dimension::Pressure => "pressure",
            Dimension::None => "a plain number",
        })
    }
}

impl Dimension {
    /// The dimension with its article, for a sentence: "a length",
    /// "an acceleration", "a plain number".
    pub fn with_article(&self) -> String {
        match self {
            // Its name already reads as "a plain number".
            Dimension::None => self.to_string(),
            Dimension::Acceleration => format!("an {self}"),
            _ => format!("a {self}"),
        }
    }
}

/// Dimension and factor to SI of a unit spelling; None if unknown.
pub fn lookup(unit: &str) -> Option<(Dimension, f64)> {
    use Dimension::*;
    Some(match unit {
        "m" => (Length, 1.0),
        "cm" => (Length, 1e-2),
        "mm" => (Length, 1e-3),
        "um" | "µm" | "μm" => (Length, 1e-6),
        "nm" => (Length, 1e-9),
        "s" => (Time, 1.0),
        "ms" => (Time, 1e-3),
        "us" | "µs" | "μs" => (Time, 1e-6),
        "min" => (Time, 60.0),
        "m/s" => (Velocity, 1.0),
        "mm/s" => (Velocity, 1e-3),
        "um/s" | "µm/s" | "μm/s" => (Velocity, 1e-6),
        "m/s2" => (Acceleration, 1.0),
        "mm/s2" => (Acceleration, 1e-3),
        "kg/m3" => (Density, 1.0),
        "g/cm3" => (Density, 1e3),
        "m2/s" => (KinematicViscosity, 1.0),
        "mm2/s" | "cSt" => (KinematicViscosity, 1e-6),
        "Pa" => (Pressure, 1.0),
        "kPa" => (Pressure, 1e3),
        "MPa" => (Pressure, 1e6),
        _ => return Option::None,
    })
}

/// Every known spelling, for "did you mean" suggestions.
pub const ALL: &[&str] = &[
    "m", "cm", "mm", "um", "nm", "s", "ms", "us", "min", "m/s", "mm/s", "um/s", "m/s2", "mm/s2",
    "kg/m3", "g/cm3", "m2/s", "mm2/s", "cSt", "Pa", "kPa", "MPa",
];

/// The known unit a misspelling most likely means: the same letters in
/// another case first (`MM` → `mm`, `mpa` → `MPa`: units are
/// case-sensitive), then the nearest spelling, preferring units of `dim`.
pub fn suggest(word: &str, dim: Option<Dimension>) -> Option<&'static str> {
    if let Some(u) = ALL.iter().find(|u| u.eq_ignore_ascii_case(word)) {
        return Some(u);
    }
    let of_dim = |u: &&str| dim.is_none_or(|d| lookup(u).is_some_and(|(ud, _)| ud == d));
    let near = |pool: &mut dyn Iterator<Item = &'static str>| {
        pool.map(|u| (strsim::damerau_levenshtein(word, u), u))
            .filter(|&(d, u)| d <= 2.max(u.len() / 3) && d < u.len())
            .min()
            .map(|(_, u)| u)
    };
    near(&mut ALL.iter().copied().filter(of_dim)).or_else(|| near(&mut ALL.iter().copied()))
}

/// Whether a word could be meant as a unit: it looks like one of the known
/// spellings in another case or with a slip of one letter.
pub fn looks_like_unit(word: &str) -> bool {
    !word.is_empty() && word.len() <= 8 && suggest(word, None).is_some()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dimensions_read_with_their_article() {
        assert_eq!(Dimension::Acceleration.with_article(), "an acceleration");
        assert_eq!(Dimension::Length.with_article(), "a length");
        assert_eq!(Dimension::None.with_article(), "a plain number");
    }

    #[test]
    fn suggestions_respect_case_first() {
        assert_eq!(suggest("MM", None), Some("mm"));
        assert_eq!(suggest("MPA", Some(Dimension::Pressure)), Some("MPa"));
        assert_eq!(suggest("mpa", None), Some("MPa"));
        assert_eq!(suggest("M/S", None), Some("m/s"));
        assert_eq!(suggest("kpa", None), Some("kPa"));
        assert_eq!(
            suggest("mm/s3", Some(Dimension::Acceleration)),
            Some("mm/s2")
        );
        assert_eq!(suggest("furlong", None), None);
    }

    #[test]
    fn every_listed_unit_is_known() {
        for u in ALL {
            assert!(lookup(u).is_some(), "{u}");
        }
    }

    #[test]
    fn factors() {
        assert_eq!(lookup("mm"), Some((Dimension::Length, 1e-3)));
        assert_eq!(lookup("um/s"), Some((Dimension::Velocity, 1e-6)));
        assert_eq!(lookup("g/cm3"), Some((Dimension::Density, 1e3)));
        assert_eq!(lookup("furlong"), None);
    }
}
