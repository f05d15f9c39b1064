//! The lattice layout: each section fitted to whole layers of dp
//! ([`fit_axis`], n±1 where centring needs it), each segment to whole
//! columns, and the [`Domain`] that records the regions as built, so that
//! everything downstream asks it rather than re-deriving a section.

use super::error::{At, GeometryError};
use super::model::{Domain, Kind, Lattice, Region};
use crate::case::{Align, Case, SoundSpeed, SweepParam, XBoundary};
use crate::io::format::mm;

/// A length that should be a whole number of dp, in mm with as few
/// significant digits (at least 6) as keep it whole when read back, so a
/// length suggested in a help text is one the lattice accepts.
/// `before` is the length the lattice adds it to (the segments upstream).
pub(super) fn mm_on_lattice(x: f64, dp: f64, before: f64) -> String {
    let digits = (6..=17)
        .find(|&d| {
            let back: f64 = crate::io::format::sig(x * 1e3, d)
                .parse()
                .unwrap_or(f64::NAN);
            is_whole((back * 1e-3 + before) / dp)
        })
        .unwrap_or(17);
    format!("{} mm", crate::io::format::sig(x * 1e3, digits))
}

/// `length / n` with as few significant digits (at least 6) as keep
/// `length` a whole number of it when read back.
fn dividing(length: f64, n: f64) -> String {
    let dp = length / n;
    (6..=17)
        .map(|d| crate::io::format::sig(dp, d))
        .find(|t| t.parse::<f64>().is_ok_and(|v| is_whole(length / v)))
        .unwrap_or_else(|| crate::io::format::sig(dp, 17))
}

/// Whether a ratio is a whole number (tolerance covers decimal inputs like
/// 3.6 mm / 0.02 mm = 180.00000000000003).
pub(super) fn is_whole(v: f64) -> bool {
    (v - v.round()).abs() < 1e-6
}
/// A half-open index rectangle in (j, k).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Rect {
    pub(super) j0: i32,
    pub(super) j1: i32,
    pub(super) k0: i32,
    pub(super) k1: i32,
}

impl Rect {
    pub(super) fn area(&self) -> usize {
        ((self.j1 - self.j0).max(0) as usize) * ((self.k1 - self.k0).max(0) as usize)
    }
    pub(super) fn dilate(&self, n: i32, dim: usize) -> Rect {
        let nk = if dim == 2 { 0 } else { n };
        Rect {
            j0: self.j0 - n,
            j1: self.j1 + n,
            k0: self.k0 - nk,
            k1: self.k1 + nk,
        }
    }
}
/// Layer counts and offsets of every section along one cross axis.
struct AxisFit {
    layers: Vec<i32>,
    offset: Vec<i32>,
    /// Per segment, how the built size differs from the asked one.
    notes: Vec<Option<String>>,
}

/// Snaps each segment's extent along one cross axis to whole layers on a
/// lattice shared by all sections (see docs/geometry.md, "Gap rounding").
fn fit_axis(
    case: &Case,
    axis: &str,
    sizes: &[f64],
    centred: bool,
) -> Result<AxisFit, GeometryError> {
    let dp = case.particles.spacing;
    let segs = &case.channel.segments;
    let exact: Vec<f64> = sizes.iter().map(|s| s / dp).collect();
    let mut layers = nearest_layers(case, axis, sizes, &exact)?;
    let envelope = *layers.iter().max().expect("at least one segment");
    let mut notes = vec![None; layers.len()];
    let widest = layers.iter().position(|&n| n == envelope).unwrap_or(0);
    let mut offset = vec![0; layers.len()];
    for s in 0..layers.len() {
        let n = layers[s];
        let mut parity_note = String::new();
        if centred && (envelope - n) % 2 != 0 {
            // Centring on the shared lattice needs an even layer difference.
            // Prefer the nearer of n±1, but never grow a smaller section to
            // the envelope: that would erase the step the case asks for.
            let e = exact[s];
            let choice = if n + 1 < envelope {
                if n > 2 && (e - (n - 1) as f64).abs() < ((n + 1) as f64 - e).abs() {
                    n - 1
                } else {
                    n + 1
                }
            } else if n > 2 {
                n - 1
            } else {
                return Err(GeometryError::new(
                    format!(
                        "segment `{}`: a {axis} of {n} layers cannot be centred in the {envelope}-layer {axis} of segment `{}` on one lattice \
                         (centring needs an even difference; {} layers is too narrow and {} would erase the step)",
                        segs[s].name,
                        segs[widest].name,
                        n - 1,
                        n + 1
                    ),
                    Some(segs[s].span),
                    format!(
                        "halve the spacing (dp = {:e} m gives {} and {} layers){}",
                        dp / 2.0,
                        (2.0 * exact[s]).round(),
                        (2.0 * exact[widest]).round(),
                        if axis == "width" {
                            ""
                        } else {
                            ", or align the sections at the bottom"
                        }
                    ),
                )
                .at(At::Section(s)));
            };
            parity_note = format!(
                " ({n} layers would not centre in the {envelope}-layer envelope; centring needs an even difference)"
            );
            layers[s] = choice;
        }
        let n = layers[s];
        if centred {
            offset[s] = (envelope - n) / 2;
        }
        if !is_whole(exact[s]) || !parity_note.is_empty() {
            let built = n as f64 * dp;
            notes[s] = Some(format!(
                "{} is {:.2} dp; built {n} layers = {} ({:+.1}%){parity_note}",
                mm(sizes[s]),
                exact[s],
                mm(built),
                (built / sizes[s] - 1.0) * 100.0
            ));
        }
    }
    Ok(AxisFit {
        layers,
        offset,
        notes,
    })
}

/// Each size's nearest whole number of layers (`exact` = size / dp), or the
/// refusal of a section under 2 layers or too many to index.
fn nearest_layers(
    case: &Case,
    axis: &str,
    sizes: &[f64],
    exact: &[f64],
) -> Result<Vec<i32>, GeometryError> {
    let dp = case.particles.spacing;
    let segs = &case.channel.segments;
    let mut layers = Vec::with_capacity(sizes.len());
    for (s, &e) in exact.iter().enumerate() {
        let n = e.round();
        if n.is_nan() || n < 2.0 {
            return Err(GeometryError::new(
                format!(
                    "segment `{}`: its {axis} of {} holds {} particle{} across at spacing {}; at least 2 are needed",
                    segs[s].name,
                    mm(sizes[s]),
                    n.max(0.0),
                    if n == 1.0 { "" } else { "s" },
                    mm(dp)
                ),
                Some(segs[s].span),
                format!(
                    "use a spacing of at most {:e} m (half the {axis}), or make the {axis} at least {}",
                    sizes[s] / 2.0,
                    mm(2.0 * dp)
                ),
            )
            .at(At::Section(s)));
        }
        if n > i32::MAX as f64 / 4.0 {
            return Err(GeometryError::new(
                format!(
                    "segment `{}`: {} particles across is too many",
                    segs[s].name, n
                ),
                Some(segs[s].span),
                "use a coarser spacing".into(),
            )
            .at(At::Section(s)));
        }
        layers.push(n as i32);
    }
    Ok(layers)
}

/// Lattice columns [J_s, J_s+1) of each segment along x.
pub(super) fn fit_columns(
    case: &Case,
    notes: &mut Vec<String>,
) -> Result<Vec<(i32, i32)>, GeometryError> {
    let dp = case.particles.spacing;
    let segs = &case.channel.segments;
    let last = segs.len() - 1;
    let total = case.length() / dp;
    if total > i32::MAX as f64 / 4.0 {
        return Err(GeometryError::new(
            format!("the channel is {total:.0} particle spacings long, too many"),
            Some(segs[last].span),
            "use a coarser spacing or a shorter channel".into(),
        )
        .at(At::Spacing));
    }
    if case.is_periodic() && !is_whole(total) {
        let name = &segs[last].name;
        let len = segs[last].length;
        let fits: Vec<String> = periodic_lengths(case)
            .iter()
            .map(|&n| {
                format!(
                    "{n:.0} dp = {} (segment `{name}` {})",
                    mm_on_lattice(n * dp, dp, 0.0),
                    mm_on_lattice(len + (n - total) * dp, dp, case.length() - len)
                )
            })
            .collect();
        return Err(GeometryError::new(
            format!(
                "a periodic channel must be a whole number of particle spacings long so the lattice continues across the seam; \
                 it is {} = {total:.3} dp",
                mm(case.length())
            ),
            Some(segs[last].span),
            format!(
                "make it {} long, or use a spacing that divides {} (e.g. {} m)",
                fits.join(" or "),
                mm(case.length()),
                dividing(case.length(), total.ceil())
            ),
        )
        .at(At::Length(last)));
    }
    let mut cols = Vec::with_capacity(segs.len());
    let mut cum = 0.0;
    let mut j_prev = 0i32;
    for (s, seg) in segs.iter().enumerate() {
        cum += seg.length;
        let e = cum / dp;
        let j = e.round() as i32;
        if j <= j_prev {
            return Err(GeometryError::new(
                format!(
                    "segment `{}` is {} long, under one particle spacing ({}) on the lattice",
                    seg.name,
                    mm(seg.length),
                    mm(dp)
                ),
                Some(seg.span),
                format!("make it at least {} long, or remove it", mm(dp)),
            )
            .at(At::Length(s)));
        }
        if !is_whole(e) {
            let what = if s == last {
                "the channel end".to_string()
            } else {
                format!("the junction `{}` → `{}`", seg.name, segs[s + 1].name)
            };
            notes.push(format!(
                "{what} at x = {} is {e:.2} dp from the start; built at {j} dp, x = {}",
                mm(case.channel.start + cum),
                mm(case.channel.start + j as f64 * dp)
            ));
        }
        cols.push((j_prev, j));
        j_prev = j;
    }
    Ok(cols)
}

/// The whole numbers of dp a periodic channel can be made long, changing
/// only its last segment, that both the build and the run accept: the
/// nearest below and above its length, where the last segment keeps at
/// least one column and the channel holds three neighbour cells; else the
/// shortest such length.
pub(super) fn periodic_lengths(case: &Case) -> Vec<f64> {
    let dp = case.particles.spacing;
    let segs = &case.channel.segments;
    let total = case.length() / dp;
    let before = ((case.length() - segs[segs.len() - 1].length) / dp).round();
    let cell = crate::physics::kernel::cell_size(case.smoothing_length());
    let least = (before + 1.0).max((3.0 * cell / dp - 1e-9).ceil());
    let mut near: Vec<f64> = [total.floor(), total.ceil()]
        .into_iter()
        .filter(|&n| n >= least)
        .collect();
    near.dedup();
    if near.is_empty() {
        vec![least.max(total.ceil())]
    } else {
        near
    }
}

/// Every segment's fluid rectangle in (j, k): the sections fitted along y
/// (always) and z (3D) on one shared lattice, with a note for each section
/// built other than asked.
pub(super) fn fit_sections(
    case: &Case,
    notes: &mut Vec<String>,
) -> Result<Vec<Rect>, GeometryError> {
    let dim = case.dim;
    let segs = &case.channel.segments;
    let widths: Vec<f64> = segs.iter().map(|s| s.section.extents().0).collect();
    let y_centred = dim == 3 || case.channel.align == Align::Centre;
    let y_axis = if dim == 2 { "gap" } else { "width" };
    let fy = fit_axis(case, y_axis, &widths, y_centred)?;
    let fz = if dim == 3 {
        let heights: Vec<f64> = segs.iter().map(|s| s.section.extents().1).collect();
        Some(fit_axis(
            case,
            "height",
            &heights,
            case.channel.align == Align::Centre,
        )?)
    } else {
        None
    };
    for (s, seg) in segs.iter().enumerate() {
        let ny = &fy.notes[s];
        let nz = fz.as_ref().and_then(|f| f.notes[s].as_ref());
        match (ny, nz) {
            // A square section snapped the same way both ways: one note.
            (Some(a), Some(b)) if a == b => {
                notes.push(format!("segment `{}`: width and height {a}", seg.name))
            }
            _ => {
                if let Some(a) = ny {
                    notes.push(format!("segment `{}`: {y_axis} {a}", seg.name));
                }
                if let Some(b) = nz {
                    notes.push(format!("segment `{}`: height {b}", seg.name));
                }
            }
        }
    }
    Ok((0..segs.len())
        .map(|s| {
            let (k0, k1) = match &fz {
                Some(f) => (f.offset[s], f.offset[s] + f.layers[s]),
                None => (0, 1),
            };
            Rect {
                j0: fy.offset[s],
                j1: fy.offset[s] + fy.layers[s],
                k0,
                k1,
            }
        })
        .collect())
}

/// What the open ends add: buffer columns upstream and downstream, and the
/// inflow speed the inlet buffer starts with (all zero when periodic).
#[derive(Debug, Clone, Copy)]
pub(super) struct Ends {
    pub(super) inlet_columns: i32,
    pub(super) outlet_columns: i32,
    pub(super) inlet_velocity: f64,
}

impl Ends {
    pub(super) fn of(case: &Case) -> Ends {
        let (inlet_columns, outlet_columns, inlet_velocity) = match &case.x_boundary {
            XBoundary::Periodic => (0, 0, 0.0),
            XBoundary::InletOutlet { inlet, outlet } => (
                inlet.buffer_layers as i32,
                outlet.buffer_layers as i32,
                inlet.velocity,
            ),
        };
        Ends {
            inlet_columns,
            outlet_columns,
            inlet_velocity,
        }
    }
}

/// The domain as built: the lattice, one region per segment (its section
/// `rects[s]`, its columns `columns[s]`) and per buffer, the bounds and the
/// open or periodic ends.
pub(super) fn lay_out(case: &Case, rects: &[Rect], columns: &[(i32, i32)], ends: Ends) -> Domain {
    let dp = case.particles.spacing;
    let dim = case.dim;
    let segs = &case.channel.segments;
    let n_wall = case.channel.wall_layers as i32;
    let nx = columns[columns.len() - 1].1;
    let (b_in, b_out) = (ends.inlet_columns, ends.outlet_columns);
    let start = case.channel.start;
    let origin = [
        start + 0.5 * dp,
        0.5 * dp,
        if dim == 2 { 0.0 } else { 0.5 * dp },
    ];
    let i_lo = -b_in;
    let i_hi = nx + b_out;
    let last = segs.len() - 1;
    let region = |name: String, kind: Kind, s: usize, (c0, c1): (i32, i32)| {
        let r = rects[s];
        let z = if dim == 2 {
            (0.0, 0.0)
        } else {
            (r.k0 as f64 * dp, r.k1 as f64 * dp)
        };
        Region {
            name,
            kind,
            segment: s,
            x: (start + c0 as f64 * dp, start + c1 as f64 * dp),
            y: (r.j0 as f64 * dp, r.j1 as f64 * dp),
            z,
            columns: (c0, c1),
            rows: (r.j0, r.j1),
            layers: (r.k0, r.k1),
        }
    };
    let segments: Vec<Region> = segs
        .iter()
        .enumerate()
        .map(|(s, seg)| region(seg.name.clone(), Kind::Fluid, s, columns[s]))
        .collect();
    let inlet_buffer =
        (b_in > 0).then(|| region("inlet buffer".into(), Kind::InletBuffer, 0, (i_lo, 0)));
    let outlet_buffer =
        (b_out > 0).then(|| region("outlet buffer".into(), Kind::OutletBuffer, last, (nx, i_hi)));
    let periodic = case.is_periodic();
    let bounds_j = (
        rects.iter().map(|r| r.j0).min().unwrap_or(0) - n_wall,
        rects.iter().map(|r| r.j1).max().unwrap_or(0) + n_wall,
    );
    let bounds_k = if dim == 2 {
        (0, 1)
    } else {
        (
            rects.iter().map(|r| r.k0).min().unwrap_or(0) - n_wall,
            rects.iter().map(|r| r.k1).max().unwrap_or(0) + n_wall,
        )
    };
    let lattice = Lattice {
        dim,
        dp,
        origin,
        i: (i_lo, i_hi),
        j: bounds_j,
        k: bounds_k,
    };
    let rho0 = case.fluid.density;
    let particle_mass = rho0 * dp.powi(dim as i32);
    Domain {
        dim,
        dp,
        h: case.smoothing_length(),
        rho0,
        particle_mass,
        wall_layers: case.channel.wall_layers,
        bounds: (
            lattice.site(i_lo, bounds_j.0, bounds_k.0),
            lattice.site(i_hi - 1, bounds_j.1 - 1, bounds_k.1 - 1),
        ),
        periodic_x: periodic.then_some((start, start + nx as f64 * dp)),
        inlet_x: (!periodic).then_some(start),
        outlet_x: (!periodic).then_some(start + nx as f64 * dp),
        segments,
        inlet_buffer,
        outlet_buffer,
        lattice,
    }
}

/// The case at spacing `dp`: the one rule for changing the spacing, which
/// spacing sweeps and validation follow alike. A periodic module must be a
/// whole number of spacings long so the lattice continues across the seam
/// (`fit_columns` refuses it otherwise), so its last segment is stretched
/// to the nearest whole number; the note says so (None when nothing
/// changed but the spacing).
pub fn at_spacing(case: &Case, dp: f64) -> (Case, Option<String>) {
    let mut c = case.clone();
    c.particles.spacing = dp;
    let mut note = None;
    if matches!(c.x_boundary, XBoundary::Periodic) {
        let total: f64 = c.channel.segments.iter().map(|s| s.length).sum();
        let n = (total / dp).round().max(1.0);
        let stretch = n * dp - total;
        if stretch.abs() > 1e-9 * total {
            if let Some(last) = c.channel.segments.last_mut() {
                last.length += stretch;
                note = Some(format!(
                    "segment `{}` {} long so that the periodic module is {n} spacings ({})",
                    last.name,
                    mm(last.length),
                    mm(n * dp)
                ));
            }
        }
    }
    (c, note)
}

/// A sweep's point: the case with the swept parameter set to `value`, and
/// what else had to change for it (the one rule `chan check`, `chan run` and
/// `chan validate` follow). A spacing goes through [`at_spacing`],
/// the one rule validation follows too: a periodic module is stretched to a
/// whole number of spacings, which the note says.
pub fn sweep_point(case: &Case, param: SweepParam, value: f64) -> (Case, Option<String>) {
    let (mut c, note) = match param {
        SweepParam::Spacing => at_spacing(case, value),
        _ => (case.clone(), None),
    };
    c.sweep = None;
    match param {
        SweepParam::Force => c.body_force = value,
        SweepParam::Velocity => {
            if let XBoundary::InletOutlet { inlet, .. } = &mut c.x_boundary {
                inlet.velocity = value;
            }
        }
        SweepParam::Spacing => {}
        SweepParam::Viscosity => c.fluid.viscosity = value,
        SweepParam::Sound => c.physics.sound = SoundSpeed::Fixed(value),
        SweepParam::Smoothing => c.particles.smoothing = value,
    }
    (c, note)
}
