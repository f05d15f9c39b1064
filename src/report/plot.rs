//! The axis helpers the SVG plots share (run reports and the validation
//! report); their numbers come from `io::format`.

/// A power of ten (a multiple of 3) that brings `max_abs` into 1..1000.
pub fn exponent(max_abs: f64) -> i32 {
    if !(max_abs.is_finite() && max_abs > 0.0) {
        return 0;
    }
    ((max_abs.log10() / 3.0).floor() * 3.0) as i32
}

/// "u (10⁻⁶ m/s)", or with a prefix for plain metres: "y (mm)".
pub fn axis_label(what: &str, exp: i32, unit: &str) -> String {
    if exp == 0 {
        return format!("{what} ({unit})");
    }
    if unit == "m" {
        match exp {
            -3 => return format!("{what} (mm)"),
            -6 => return format!("{what} (µm)"),
            _ => {}
        }
    }
    let sup: String = exp
        .to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            d => ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹']
                [d.to_digit(10).unwrap_or(0) as usize],
        })
        .collect();
    format!("{what} (10{sup} {unit})")
}

/// Tick text with as many decimals as the axis span needs.
pub fn tick_formatter(span: f64) -> impl Fn(&f64) -> String {
    let decimals = if span > 0.0 && span.is_finite() {
        (1 - span.log10().floor() as i32).clamp(0, 6) as usize
    } else {
        3
    };
    move |v: &f64| {
        let s = format!("{v:.decimals$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    }
}

/// A finite range around `values` (and `extra`), padded by `pad` of its span.
pub fn range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span <= 0.0 {
        let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - d, hi + d);
    }
    // A side at zero stays there: profiles and flow rates start from rest.
    let lo = if lo == 0.0 { 0.0 } else { lo - pad * span };
    let hi = if hi == 0.0 { 0.0 } else { hi + pad * span };
    (lo, hi)
}

pub type PlotResult = Result<String, String>;

/// The legend box every plot uses, at `pos`.
pub fn legend<
    'a,
    DB: plotters::prelude::DrawingBackend + 'a,
    CT: plotters::coord::CoordTranslate,
>(
    chart: &mut plotters::chart::ChartContext<'a, DB, CT>,
    pos: plotters::chart::SeriesLabelPosition,
) -> Result<(), String> {
    use plotters::style::{Color, BLACK, WHITE};
    chart
        .configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())
}

/// The axes every linear plot uses: descriptions, ticks with as many
/// decimals as the span needs, no minor grid.
pub fn linear_mesh<'a, DB: plotters::prelude::DrawingBackend + 'a>(
    chart: &mut plotters::chart::ChartContext<
        'a,
        DB,
        plotters::coord::cartesian::Cartesian2d<
            plotters::coord::types::RangedCoordf64,
            plotters::coord::types::RangedCoordf64,
        >,
    >,
    x_desc: &str,
    y_desc: &str,
) -> Result<(), String> {
    use plotters::style::{Color, WHITE};
    let (xr, yr) = (chart.x_range(), chart.y_range());
    let fx = tick_formatter(xr.end - xr.start);
    let fy = tick_formatter(yr.end - yr.start);
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| e.to_string())
}
