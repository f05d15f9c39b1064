//! The validation figures, as SVG: profiles against the developed ones
//! (the paper's Figures 2, 4, 7, 10, 14, 21), f–Re fits (Figures 3, 15),
//! flow rate at the stations (Table 4, Figure 24), an x-velocity map of a
//! 3D cross-section (Figure 13) and convergence plots.

use super::manifest::Quantity;
use super::measure::Slab;
use super::{EntryRuns, Run};
use crate::analytic::Duct;
use crate::app::sweep::Point;
use crate::io::format::{figure as num, mm as length};
use crate::report::plot::linear_mesh;
use crate::report::plot::{axis_label, exponent, legend, range};
use crate::report::FinalProfile;
use plotters::prelude::*;

type Svg = Result<Option<String>, String>;
/// (legend, measured points, reference curve) of one profile.
type ProfileLine = (String, Vec<(f64, f64)>, Vec<(f64, f64)>);
/// A profile's line: station, axis along, and the other axis in 3D.
type LineKey<'a> = (f64, &'a str, Option<(String, f64)>);

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// The developed profile along a final profile's line, carrying flow rate
/// `q` through the section the line crosses (plates in 2D, a square duct
/// in 3D, centred on the line's walls): u(coordinate).
fn developed(fp: &FinalProfile, dim: usize, q: f64) -> Option<impl Fn(f64) -> f64> {
    let (lo, hi) = fp.walls?;
    let w = hi - lo;
    let centre = 0.5 * (lo + hi);
    let offset = fp.through.as_ref().map_or(0.0, |(_, v)| v - centre);
    let duct = Duct {
        width: w,
        height: w,
        g: 1.0,
        nu: 1.0,
    };
    let scale = if dim == 2 {
        6.0 * q / (w * w * w)
    } else {
        q / duct.flow_rate()
    };
    Some(move |c: f64| {
        if c <= lo || c >= hi {
            return 0.0;
        }
        if dim == 2 {
            scale * (c - lo) * (hi - c)
        } else {
            scale * duct.u(c - centre, offset)
        }
    })
}

/// Every final profile of the run against the developed profile with the
/// station's reference flow rate (the analytic one, or the inflow), or its
/// measured one where there is no reference.
pub fn profiles(run: &Run, title: &str) -> Svg {
    let Some(r) = run.report.as_ref() else {
        return Ok(None);
    };
    if r.final_profiles.is_empty() {
        return Ok(None);
    }
    let fr = r.final_flow_rates.as_ref();
    let station_q = |x: f64| -> Option<(f64, bool)> {
        let fr = fr?;
        // The nearest station.
        let k = (0..fr.stations.len()).min_by(|&a, &b| {
            (fr.stations[a] - x)
                .abs()
                .total_cmp(&(fr.stations[b] - x).abs())
        })?;
        let c = r
            .comparisons
            .iter()
            .filter(|c| c.name.starts_with("flow rate Q at x = "))
            .nth(k);
        match c.and_then(|c| c.analytic.filter(|_| !c.name.contains("lubrication"))) {
            Some(a) => Some((a, true)),
            None => Some((fr.values[k], false)),
        }
    };
    let mut lines: Vec<ProfileLine> = Vec::new();
    let mut any_measured_q = false;
    let mut seen: Vec<LineKey> = Vec::new();
    for fp in &r.final_profiles {
        // A shear probe repeats a profile probe's line; draw it once.
        let key = (fp.x, fp.along.as_str(), fp.through.clone());
        if seen.contains(&key) {
            continue;
        }
        seen.push(key);
        let pts: Vec<(f64, f64)> = fp
            .coord
            .iter()
            .zip(&fp.u)
            .map(|(&c, &u)| (c, u))
            .filter(|(c, u)| c.is_finite() && u.is_finite())
            .collect();
        let curve = match (&fp.u_analytic, station_q(fp.x)) {
            (Some(ua), _) => fp.coord.iter().copied().zip(ua.iter().copied()).collect(),
            (None, Some((q, exact))) => {
                any_measured_q |= !exact;
                match (developed(fp, r.case.dim, q), fp.walls) {
                    (Some(f), Some((lo, hi))) => (0..=100)
                        .map(|i| {
                            let c = lo + (hi - lo) * i as f64 / 100.0;
                            (c, f(c))
                        })
                        .collect(),
                    _ => Vec::new(),
                }
            }
            _ => Vec::new(),
        };
        let through = fp
            .through
            .as_ref()
            .map(|(a, v)| format!(", {a} = {}", length(*v)))
            .unwrap_or_default();
        lines.push((
            format!("x = {}, along {}{through}", length(fp.x), fp.along),
            pts,
            curve,
        ));
    }
    let all = || lines.iter().flat_map(|l| l.1.iter().chain(&l.2));
    let cx = exponent(all().map(|p| p.0.abs()).fold(0.0, f64::max));
    let cy = exponent(all().map(|p| p.1.abs()).fold(0.0, f64::max));
    let (sx, sy) = (10f64.powi(-cx), 10f64.powi(-cy));
    let (x0, x1) = range(all().map(|p| p.0 * sx), 0.02);
    let (y0, y1) = range(all().map(|p| p.1 * sy).chain([0.0]), 0.08);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (760, 520)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (plot, foot) = root.split_vertically(495);
        let mut chart = ChartBuilder::on(&plot)
            .caption(format!("{title}: u profiles"), ("sans-serif", 18))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        let along = r.final_profiles[0].along.clone();
        linear_mesh(
            &mut chart,
            &axis_label(&along, cx, "m"),
            &axis_label("u", cy, "m/s"),
        )?;
        for (k, (name, pts, curve)) in lines.iter().enumerate() {
            let col = COLOURS[k % COLOURS.len()];
            if !curve.is_empty() {
                chart
                    .draw_series(LineSeries::new(
                        curve.iter().map(|&(c, u)| (c * sx, u * sy)),
                        col.stroke_width(2),
                    ))
                    .map_err(err)?;
            }
            chart
                .draw_series(
                    pts.iter()
                        .map(|&(c, u)| Circle::new((c * sx, u * sy), 3, col.filled())),
                )
                .map_err(err)?
                .label(name.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, col.filled()));
        }
        legend(&mut chart, SeriesLabelPosition::LowerMiddle)?;
        let note = if any_measured_q {
            "dots: chan (final average); lines: developed profile with the station's measured Q"
        } else {
            "dots: chan (final average); lines: analytic (developed, with the reference Q)"
        };
        foot.draw(&Text::new(note, (70, 5), ("sans-serif", 12)))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(Some(svg))
}

/// f against Re on log axes: the points, the fit C/Re and the exact line.
pub fn f_re(points: &[Point], c: f64, exact: f64, title: &str) -> Result<String, String> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| Some((p.re?, p.f?)))
        .filter(|(re, f)| *re > 0.0 && *f > 0.0)
        .collect();
    let (re0, re1) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.0), b.max(p.0))
    });
    let (re0, re1) = (re0 / 2.0, re1 * 2.0);
    let (f0, f1) = (exact / re1 / 1.5, exact / re0 * 1.5);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d((re0..re1).log_scale(), (f0..f1).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("Re = V̄·D_h/ν")
            .y_desc("f = 2·g·D_h/V̄²")
            .x_label_formatter(&|v| num(*v))
            .y_label_formatter(&|v| num(*v))
            .light_line_style(WHITE.mix(0.0))
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(err)?;
        let line = |k: f64| {
            (0..=50).map(move |i| {
                let re = re0 * (re1 / re0).powf(i as f64 / 50.0);
                (re, k / re)
            })
        };
        chart
            .draw_series(LineSeries::new(line(exact), BLACK.stroke_width(1)))
            .map_err(err)?
            .label(format!("exact f = {}/Re", num(exact)))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        chart
            .draw_series(LineSeries::new(line(c), COLOURS[1].stroke_width(2)))
            .map_err(err)?
            .label(format!("fit f = {}/Re", num(c)))
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], COLOURS[1].stroke_width(2))
            });
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 4, COLOURS[0].filled())))
            .map_err(err)?
            .label("chan")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, COLOURS[0].filled()));
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// Q at each station, one series per run of a sweep (Figure 24), with the
/// reference where the report has one.
pub fn stations(e: &EntryRuns, title: &str) -> Svg {
    let runs: Vec<(String, &Run)> = if e.points.is_empty() {
        e.main
            .iter()
            .map(|r| {
                let over = match super::measure::station_means(r) {
                    Some(m) if m.second_half => "mean over the second half",
                    _ => "steady window",
                };
                (format!("chan, {over}"), r)
            })
            .collect()
    } else {
        let pname = e.sweep.map(crate::case::SweepParam::name).unwrap_or("");
        e.points
            .iter()
            .map(|(v, r)| (format!("{pname} = {}", num(*v)), r))
            .collect()
    };
    let mut series = Vec::new();
    for (name, run) in runs {
        let Some(r) = run.report.as_ref() else {
            continue;
        };
        // What the targets are judged on (measure::station_means).
        let Some(m) = super::measure::station_means(run) else {
            continue;
        };
        if m.stations.len() < 2 {
            continue;
        }
        let reference = super::measure::station_reference(run).map(|r| r.0);
        let pts: Vec<(f64, f64)> = m.stations.iter().copied().zip(m.values).collect();
        series.push((name, pts, reference, r.case.dim));
    }
    if series.is_empty() {
        return Ok(None);
    }
    let unit = if series[0].3 == 2 { "m²/s" } else { "m³/s" };
    let all = || {
        series
            .iter()
            .flat_map(|s| s.1.iter().map(|p| p.1).chain(s.2))
    };
    let cy = exponent(all().map(f64::abs).fold(0.0, f64::max));
    let sy = 10f64.powi(-cy);
    let paper_q: Vec<f64> = e
        .entry
        .paper_value
        .iter()
        .filter(|p| p.quantity == Quantity::StationFlowRate && p.at.is_some())
        .map(|p| p.value)
        .collect();
    let (x0, x1) = range(
        series.iter().flat_map(|s| s.1.iter().map(|p| p.0 * 1e3)),
        0.1,
    );
    let bars: Vec<f64> = e
        .baseline()
        .and_then(super::measure::second_half)
        .map(|rows| {
            rows.iter()
                .flat_map(|r| [r.mean - r.sd, r.mean + r.sd])
                .collect()
        })
        .unwrap_or_default();
    let (y0, y1) = range(
        all()
            .chain(paper_q)
            .chain(bars)
            .map(|v| v * sy)
            .chain([0.0]),
        0.1,
    );
    // The paper's station values, as the manifest quotes them.
    let paper: Vec<(f64, f64)> = e
        .entry
        .paper_value
        .iter()
        .filter(|p| p.quantity == Quantity::StationFlowRate)
        .filter_map(|p| Some((p.at?, p.value)))
        .collect();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (plot, foot) = root.split_vertically(480);
        let mut chart = ChartBuilder::on(&plot)
            .caption(format!("{title}: Q at the stations"), ("sans-serif", 18))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        linear_mesh(&mut chart, "x (mm)", &axis_label("Q", cy, unit))?;
        for (k, (name, pts, reference, _)) in series.iter().enumerate() {
            let col = COLOURS[k % COLOURS.len()];
            if let Some(q) = reference {
                chart
                    .draw_series(LineSeries::new(
                        [(x0, q * sy), (x1, q * sy)],
                        col.mix(0.6).stroke_width(1),
                    ))
                    .map_err(err)?;
            }
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|&(x, q)| (x * 1e3, q * sy)),
                    col.stroke_width(2),
                ))
                .map_err(err)?;
            chart
                .draw_series(
                    pts.iter()
                        .map(|&(x, q)| Circle::new((x * 1e3, q * sy), 4, col.filled())),
                )
                .map_err(err)?
                .label(name.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, col.filled()));
        }
        // The second half of the run: mean ± one standard deviation.
        if let Some(rows) = e.baseline().and_then(super::measure::second_half) {
            let grey = RGBColor(120, 120, 120);
            chart
                .draw_series(rows.iter().map(
                    |&crate::timemean::HalfMean { x, mean: m, sd, .. }| {
                        ErrorBar::new_vertical(
                            x * 1e3,
                            (m - sd) * sy,
                            m * sy,
                            (m + sd) * sy,
                            grey.stroke_width(1),
                            8,
                        )
                    },
                ))
                .map_err(err)?
                .label("second half of the run: mean ± s.d.")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x + 10, y - 5), (x + 10, y + 5)], grey)
                });
        }
        if !paper.is_empty() {
            chart
                .draw_series(
                    paper
                        .iter()
                        .map(|&(x, q)| Cross::new((x * 1e3, q * sy), 6, BLACK.stroke_width(2))),
                )
                .map_err(err)?
                .label("paper")
                .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(2)));
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        foot.draw(&Text::new(
            "thin lines: the reference (inflow, or the lubrication estimate)",
            (70, 2),
            ("sans-serif", 12),
        ))
        .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(Some(svg))
}

/// Colour scale from 0 (dark blue) to 1 (yellow), viridis-like.
fn colour(t: f64) -> RGBColor {
    let stops = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = t.clamp(0.0, 1.0) * (stops.len() - 1) as f64;
    let i = (t.floor() as usize).min(stops.len() - 2);
    let f = t - i as f64;
    let (a, b) = (stops[i], stops[i + 1]);
    let mix = |p: f64, q: f64| (p + f * (q - p)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// u(y, z) of the fluid on one cross-section (`slab`, binned on the
/// lattice), next to eq. (15a): for the force of a straight periodic duct,
/// else carrying the stations' reference flow rate.
pub fn cross_section(run: &Run, slab: &Slab, title: &str) -> Svg {
    let Some(r) = run.report.as_ref() else {
        return Ok(None);
    };
    let domain = &run.job.set.domain;
    let Some(reg) = domain.region_at(slab.x) else {
        return Ok(None);
    };
    let dp = domain.dp;
    let (ny, nz) = reg.across();
    if (ny, nz) != (slab.ny, slab.nz) {
        return Err(format!(
            "{}: the cross-section has {}×{} cells, the section {ny}×{nz}",
            run.job.case.name, slab.ny, slab.nz
        ));
    }
    let (x, t) = (slab.x, slab.time);
    let cells = &slab.u;
    let filled: Vec<f64> = cells.iter().flatten().copied().collect();
    if filled.is_empty() {
        return Ok(None);
    }
    let (w, h) = (reg.y.1 - reg.y.0, reg.z.1 - reg.z.0);
    // A straight periodic duct: eq. (15a) for its force, the accuracy test.
    // Anything else: the same profile carrying the flow every station should
    // (the inflow, or the lubrication estimate), for the shape alone.
    let mut duct = Duct {
        width: w,
        height: h,
        g: 1.0,
        nu: r.case.viscosity,
    };
    let straight = run.job.case.is_periodic() && run.job.case.channel.segments.len() == 1;
    let reference = if straight {
        duct.g = r.case.body_force;
        "eq. 15a".to_string()
    } else {
        let Some((q, _)) = super::measure::station_reference(run) else {
            return Ok(None);
        };
        duct.g = q / duct.flow_rate();
        format!("eq. 15a carrying Q = {} m³/s", num(q))
    };
    let centre = |j: usize, l: usize| {
        (
            (j as f64 + 0.5) * dp - 0.5 * w,
            (l as f64 + 0.5) * dp - 0.5 * h,
        )
    };
    let analytic: Vec<f64> = (0..ny * nz)
        .map(|c| {
            let (y, z) = centre(c / nz, c % nz);
            duct.u(y, z)
        })
        .collect();
    let umax = filled
        .iter()
        .chain(&analytic)
        .copied()
        .fold(0.0, f64::max)
        .max(1e-300);
    let worst = cells
        .iter()
        .zip(&analytic)
        .filter_map(|(c, a)| c.map(|c| (c - a).abs()))
        .fold(0.0, f64::max)
        / duct.u(0.0, 0.0);
    let cu = exponent(umax);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 470)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let (top, rest) = root.split_vertically(40);
        top.draw(&Text::new(
            format!(
                "{title}: u(y, z) at x = {}, t = {} s (left: chan, fluid within dp of x; right: {reference}); max |Δu| = {:.1}% of u_max",
                length(x),
                num(t),
                worst * 100.0
            ),
            (10, 12),
            ("sans-serif", 14),
        ))
        .map_err(err)?;
        let (maps, bar) = rest.split_horizontally(800);
        let panels = maps.split_evenly((1, 2));
        for (panel, values) in panels.iter().zip([
            cells,
            &analytic.iter().map(|&a| Some(a)).collect::<Vec<_>>(),
        ]) {
            let mut chart = ChartBuilder::on(panel)
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(reg.y.0 * 1e3..reg.y.1 * 1e3, reg.z.0 * 1e3..reg.z.1 * 1e3)
                .map_err(err)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("y (mm)")
                .y_desc("z (mm)")
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(err)?;
            chart
                .draw_series((0..ny * nz).filter_map(|c| {
                    let v = values[c]?;
                    let (j, l) = (c / nz, c % nz);
                    let y = reg.y.0 + j as f64 * dp;
                    let z = reg.z.0 + l as f64 * dp;
                    Some(Rectangle::new(
                        [(y * 1e3, z * 1e3), ((y + dp) * 1e3, (z + dp) * 1e3)],
                        colour(v / umax).filled(),
                    ))
                }))
                .map_err(err)?;
        }
        // Colour bar.
        let mut chart = ChartBuilder::on(&bar)
            .margin(10)
            .margin_top(20)
            .y_label_area_size(45)
            .build_cartesian_2d(0.0..1.0, 0.0..umax * 10f64.powi(-cu))
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(axis_label("u", cu, "m/s"))
            .label_style(("sans-serif", 11))
            .draw()
            .map_err(err)?;
        let top_v = umax * 10f64.powi(-cu);
        chart
            .draw_series((0..50).map(|i| {
                let a = top_v * i as f64 / 50.0;
                let b = top_v * (i + 1) as f64 / 50.0;
                Rectangle::new(
                    [(0.0, a), (1.0, b)],
                    colour((i as f64 + 0.5) / 50.0).filled(),
                )
            }))
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(Some(svg))
}

/// |error| against dp on log axes, one series per quantity, with a
/// second-order guide.
pub fn convergence(rows: &[(f64, usize, Quantity, f64)], title: &str) -> Svg {
    let pts: Vec<_> = rows.iter().filter(|r| r.3 != 0.0).collect();
    if pts.len() < 2 {
        return Ok(None);
    }
    let (d0, d1) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
        (a.min(r.0), b.max(r.0))
    });
    let (e0, e1) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), r| {
        (a.min(r.3.abs()), b.max(r.3.abs()))
    });
    let (d0, d1, e0, e1) = (d0 / 1.3, d1 * 1.3, e0 / 3.0, e1 * 3.0);
    let mut quantities: Vec<Quantity> = Vec::new();
    for r in &pts {
        if !quantities.contains(&r.2) {
            quantities.push(r.2);
        }
    }
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 480)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{title}: convergence"), ("sans-serif", 18))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            // x as log10(dp/µm) on a linear axis: plotters' log axis
            // labels nothing over less than a decade.
            .build_cartesian_2d(
                (d0 * 1e6).log10()..(d1 * 1e6).log10(),
                (e0 * 100.0..e1 * 100.0).log_scale(),
            )
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("dp (µm)")
            .y_desc("|error| (%)")
            .x_label_formatter(&|v| num(10f64.powf(*v)))
            .y_label_formatter(&|v| num(*v))
            .light_line_style(WHITE.mix(0.0))
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(err)?;
        for (k, q) in quantities.iter().enumerate() {
            let col = COLOURS[k % COLOURS.len()];
            let s: Vec<(f64, f64)> = pts
                .iter()
                .filter(|r| r.2 == *q)
                .map(|r| ((r.0 * 1e6).log10(), r.3.abs() * 100.0))
                .collect();
            chart
                .draw_series(LineSeries::new(s.clone(), col.stroke_width(2)))
                .map_err(err)?;
            chart
                .draw_series(s.iter().map(|&p| Circle::new(p, 4, col.filled())))
                .map_err(err)?
                .label(q.label())
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, col.filled()));
        }
        // dp² through the finest point of the first quantity.
        if let Some(f) = pts
            .iter()
            .filter(|r| r.2 == quantities[0])
            .min_by(|a, b| a.0.total_cmp(&b.0))
        {
            let k = f.3.abs() * 100.0 / (f.0 * 1e6).powi(2);
            let at = |d: f64| ((d * 1e6).log10(), k * (d * 1e6).powi(2));
            chart
                .draw_series(LineSeries::new([at(d0), at(d1)], BLACK.mix(0.5)))
                .map_err(err)?
                .label("∝ dp²")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.5)));
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        root.present().map_err(err)?;
    }
    Ok(Some(svg))
}
