//! The one number formatter for everything a person reads: console lines,
//! summaries, diagnostics' help texts, report.md, CSV headers, `.pvd` time
//! stamps. Values computed in floating point carry noise in their last bits
//! (0.2499999999999888 for a scheduled 0.25 s); what a person reads is the
//! value rounded to a stated number of significant digits, trailing zeros
//! dropped. Machine-read numbers (CSV cells, report.json) keep full precision.

/// Significant digits of [`num`]: enough for any spacing or time a case
/// states, few enough to drop f64 noise (which sits near the 16th digit).
pub const DIGITS: usize = 6;

/// A number with at most [`DIGITS`] significant digits: `0.25`, `1.25e-5`,
/// `96`, `-3.5e7`. Plain form for 1e-3 ≤ |v| < 1e6, exponent form outside.
pub fn num(v: f64) -> String {
    sig(v, DIGITS)
}

/// A number with at most `digits` significant digits (1..=17), trailing
/// zeros dropped; plain form for 1e-3 ≤ |v| < 1e6 (after rounding), else
/// `mantissa e exponent` with no `+` and no leading zeros (`1.5e-5`, `2e8`).
pub fn sig(v: f64, digits: usize) -> String {
    let digits = digits.clamp(1, 17);
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    // Round first, so 999999.7 at 6 digits is 1e6 and takes the exponent form.
    let e = format!("{:.*e}", digits - 1, v);
    let (mantissa, exp) = e.split_once('e').unwrap_or((&e, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    if (-3..6).contains(&exp) {
        let decimals = (digits as i32 - 1 - exp).max(0) as usize;
        let rounded: f64 = e.parse().unwrap_or(v);
        trim(&format!("{rounded:.decimals$}"))
    } else {
        format!("{}e{exp}", trim(mantissa))
    }
}

/// The style of the validation page and its figures (ticks, tables): 4
/// significant digits in plain form for 0.01 ≤ |v| < 1e5, `{:.4e}` (5 digits)
/// outside. Kept apart from [`num`] because the recorded page is written in it.
pub fn figure(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    let trim = |s: &str| -> String {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    if (1e-2..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        trim(&format!("{v:.decimals$}"))
    } else {
        let s = format!("{v:.4e}");
        let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
        format!("{}e{exp}", trim(mantissa))
    }
}

/// A number with its unit: `1.25e-5 m`.
pub fn qty(v: f64, unit: &str) -> String {
    format!("{} {unit}", num(v))
}

/// A length in mm with at most 4 decimals (µm resolution), for station and
/// section names: `2 mm`, `-0.5 mm`.
pub fn mm(m: f64) -> String {
    let s = trim(&format!("{:.4}", m * 1e3));
    format!("{} mm", if s == "-0" { "0" } else { &s })
}

fn trim(s: &str) -> String {
    let t = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    };
    if t == "-0" {
        "0".into()
    } else {
        t.into()
    }
}

/// "N particles (F fluid, W wall, B buffer)", the buffer only where there
/// is one: the same words on the console and in report.md.
pub fn particle_counts(total: usize, fluid: usize, wall: usize, buffer: usize) -> String {
    if buffer > 0 {
        format!("{total} particles ({fluid} fluid, {wall} wall, {buffer} buffer)")
    } else {
        format!("{total} particles ({fluid} fluid, {wall} wall)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drops_float_noise() {
        assert_eq!(num(0.2499999999999888), "0.25");
        assert_eq!(num(2.499999999999888e-1), "0.25");
        assert_eq!(num(1.2499999999999999e-5), "1.25e-5");
        assert_eq!(num(9.000000000000002), "9");
        assert_eq!(num(5.161511406555254e-5), "5.16151e-5");
        assert_eq!(num(1.9951219512195123e-5), "1.99512e-5");
    }

    #[test]
    fn plain_and_exponent_ranges() {
        assert_eq!(num(0.0), "0");
        assert_eq!(num(-0.0), "0");
        assert_eq!(num(1e-3), "0.001");
        assert_eq!(num(9.99e-4), "9.99e-4");
        assert_eq!(num(123456.0), "123456");
        assert_eq!(num(999999.7), "1e6");
        assert_eq!(num(1e300), "1e300");
        assert_eq!(num(-3.5e7), "-3.5e7");
        assert_eq!(num(96.0), "96");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(num(f64::INFINITY), "inf");
        assert_eq!(sig(1234.5678, 4), "1235");
        assert_eq!(sig(0.012345, 2), "0.012");
        assert_eq!(mm(2e-3), "2 mm");
        assert_eq!(mm(-1e-9), "0 mm");
        assert_eq!(qty(2e-5, "m"), "2e-5 m");
    }

    #[test]
    fn reads_back_within_its_precision() {
        for &v in &[1.0f64 / 3.0, 2.0 / 3.0e-7, -7.77777e12, 4.2e-300, 0.1 + 0.2] {
            let back: f64 = num(v).parse().unwrap();
            assert!(((back - v) / v).abs() <= 5e-6, "{v} -> {}", num(v));
        }
    }
}
