//! The run report's SVG plots: each final profile against its analytic
//! one, and the flow rate at every station over time.

use super::model::FinalProfile;
use super::reference::Line;
use crate::io::format::mm as length;
use crate::io::format::num;
use crate::report::plot::linear_mesh;
use crate::report::plot::{axis_label, exponent, legend, range, PlotResult};
use crate::run::RunResult;

pub(super) fn profile_svg(fp: &FinalProfile, line: Option<&Line>, case: &str) -> PlotResult {
    use plotters::prelude::*;
    let (lo, hi) = match (line, fp.walls) {
        (Some(l), _) => (l.lo, l.hi),
        (None, Some(w)) => w,
        (None, None) => range(fp.coord.iter().copied(), 0.0),
    };
    let curve: Vec<(f64, f64)> = line
        .map(|l| {
            (0..=200)
                .map(|i| {
                    let c = lo + (hi - lo) * i as f64 / 200.0;
                    (c, l.u(c))
                })
                .collect()
        })
        .unwrap_or_default();
    let pts: Vec<(f64, f64)> = fp
        .coord
        .iter()
        .zip(&fp.u)
        .map(|(&c, &u)| (c, u))
        .filter(|(c, u)| c.is_finite() && u.is_finite())
        .collect();
    let ux = exponent(lo.abs().max(hi.abs()));
    let umax = pts
        .iter()
        .chain(&curve)
        .map(|p| p.1.abs())
        .fold(0.0, f64::max);
    let uy = exponent(umax);
    let (sx, sy) = (10f64.powi(-ux), 10f64.powi(-uy));
    let (x0, x1) = (lo * sx, hi * sx);
    let (y0, y1) = range(
        pts.iter().chain(&curve).map(|p| p.1 * sy).chain([0.0]),
        0.08,
    );

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let title = format!(
            "{case}: u along {} at x = {}{}, t = {} s",
            fp.along,
            length(fp.x),
            fp.through
                .as_ref()
                .map(|(a, v)| format!(", {a} = {}", length(*v)))
                .unwrap_or_default(),
            num(fp.time)
        );
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        linear_mesh(
            &mut chart,
            &axis_label(&fp.along, ux, "m"),
            &axis_label("u", uy, "m/s"),
        )?;
        if !curve.is_empty() {
            chart
                .draw_series(LineSeries::new(
                    curve.iter().map(|&(c, u)| (c * sx, u * sy)),
                    RED.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label("analytic")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
        }
        chart
            .draw_series(
                pts.iter()
                    .map(|&(c, u)| Circle::new((c * sx, u * sy), 3, BLUE.filled())),
            )
            .map_err(|e| e.to_string())?
            .label("measured (final average)")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, BLUE.filled()));
        legend(&mut chart, SeriesLabelPosition::LowerMiddle)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

pub(super) fn flowrate_svg(
    result: &RunResult,
    q_ref: Option<&(f64, String)>,
    dim: usize,
    case: &str,
) -> PlotResult {
    use plotters::prelude::*;
    let fr = &result.flow_rates;
    let t_hi = fr
        .times
        .iter()
        .copied()
        .filter(|t| t.is_finite())
        .fold(0.0, f64::max);
    let t_hi = if t_hi > 0.0 { t_hi } else { 1.0 };
    let qs = fr
        .values
        .iter()
        .flatten()
        .copied()
        .chain(q_ref.map(|r| r.0));
    let qmax = qs
        .clone()
        .filter(|v| v.is_finite())
        .map(f64::abs)
        .fold(0.0, f64::max);
    let uy = exponent(qmax);
    let sy = 10f64.powi(-uy);
    let (y0, y1) = range(qs.map(|q| q * sy).chain([0.0]), 0.08);
    let unit = if dim == 2 { "m²/s" } else { "m³/s" };

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{case}: flow rate vs time"), ("sans-serif", 18))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_hi, y0..y1)
            .map_err(|e| e.to_string())?;
        linear_mesh(&mut chart, "t (s)", &axis_label("Q", uy, unit))?;
        if let Some((q, label)) = q_ref {
            if q.is_finite() {
                let style = BLACK.stroke_width(1);
                chart
                    .draw_series(DashedLineSeries::new(
                        [(0.0, q * sy), (t_hi, q * sy)],
                        8,
                        5,
                        style,
                    ))
                    .map_err(|e| e.to_string())?
                    .label(label.clone())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            }
        }
        for (s, x) in fr.stations.iter().enumerate() {
            // Distinct on white; Palette99's third is a pale yellow.
            const COLOURS: [RGBColor; 6] = [
                RGBColor(31, 119, 180),
                RGBColor(214, 39, 40),
                RGBColor(44, 160, 44),
                RGBColor(255, 127, 14),
                RGBColor(148, 103, 189),
                RGBColor(140, 86, 75),
            ];
            let color = if s < COLOURS.len() {
                COLOURS[s].to_rgba()
            } else {
                Palette99::pick(s).to_rgba()
            };
            let pts: Vec<(f64, f64)> = fr
                .times
                .iter()
                .zip(&fr.values)
                .filter_map(|(t, row)| Some((*t, row.get(s)? * sy)))
                .filter(|(t, q)| t.is_finite() && q.is_finite())
                .collect();
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(|e| e.to_string())?
                .label(format!("x = {}", length(*x)))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 2, color.filled())))
                .map_err(|e| e.to_string())?;
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}
