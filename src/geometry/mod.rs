//! Geometry compiler: a checked [`Case`] becomes the initial [`ParticleSet`].
//!
//! Every particle sits on one lattice of spacing dp: site (i, j, k) is at
//! `(start + (i+½)dp, (j+½)dp, (k+½)dp)` (z = 0 in 2D). Fluid fills whole lattice
//! cells, so a wall surface lies on a lattice plane, halfway between the outermost
//! fluid layer and the innermost wall layer, and a gap of n·dp holds n layers.
//! Sizes that are not whole multiples of dp are snapped (see `docs/geometry.md`
//! and [`ParticleSet::notes`]). Walls are the sites within `wall_layers` lattice
//! steps (Chebyshev distance) of the fluid that are not fluid themselves, which
//! gives exactly N layers on every face, edge, corner and step face.
//!
//! The fill is analytic per lattice column (each column's fluid is a rectangle
//! in (j, k)); [`Domain::fluid_shape`] gives the same region as a parry compound,
//! and the tests check that both agree on every lattice site.

use crate::case::{Align, Axis, Case, Probe, Span, XBoundary};
use parry3d::math::{Isometry, Point, Real};
use parry3d::shape::{Compound, SharedShape};
use rayon::prelude::*;
use serde::Serialize;
use std::fmt::Write as _;

/// Geometry that cannot be built, pointing at the part of the case to change.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct GeometryError {
    pub message: String,
    /// The segment or probe at fault; None when no single one is.
    pub span: Option<Span>,
    /// How to fix it.
    pub help: String,
    /// The item of the case to change, finer than `span`: the checker
    /// points its diagnostic there.
    pub at: At,
}

/// The item of a case a [`GeometryError`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum At {
    /// No single item.
    Case,
    /// `particles { spacing ... }`.
    Spacing,
    /// Segment i as a whole (e.g. one more than the tags hold).
    Segment(usize),
    /// Segment i's `length`.
    Length(usize),
    /// Segment i's section (`gap`, `square`, `rect`).
    Section(usize),
    /// Probe i of `output`.
    Probe(usize),
}

impl GeometryError {
    fn new(message: String, span: Option<Span>, help: String) -> Self {
        GeometryError {
            message,
            span,
            help,
            at: At::Case,
        }
    }
    fn at(mut self, at: At) -> Self {
        self.at = at;
        self
    }
}

/// What a particle is. The numeric values are the `kind` array written to VTK.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum Kind {
    Fluid = 0,
    Wall = 1,
    InletBuffer = 2,
    OutletBuffer = 3,
}

impl Kind {
    pub const ALL: [Kind; 4] = [
        Kind::Fluid,
        Kind::Wall,
        Kind::InletBuffer,
        Kind::OutletBuffer,
    ];
    pub fn from_u8(v: u8) -> Option<Kind> {
        Kind::ALL.get(v as usize).copied()
    }
    pub fn name(self) -> &'static str {
        match self {
            Kind::Fluid => "fluid",
            Kind::Wall => "wall",
            Kind::InletBuffer => "inlet buffer",
            Kind::OutletBuffer => "outlet buffer",
        }
    }
}

/// Particles per kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct KindCounts {
    pub fluid: usize,
    pub wall: usize,
    pub inlet_buffer: usize,
    pub outlet_buffer: usize,
}

impl KindCounts {
    pub fn total(&self) -> usize {
        self.fluid + self.wall + self.inlet_buffer + self.outlet_buffer
    }
    pub fn get(&self, kind: Kind) -> usize {
        match kind {
            Kind::Fluid => self.fluid,
            Kind::Wall => self.wall,
            Kind::InletBuffer => self.inlet_buffer,
            Kind::OutletBuffer => self.outlet_buffer,
        }
    }
}

/// The lattice every particle sits on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Lattice {
    pub dim: usize,
    pub dp: f64,
    /// Position of site (0, 0, 0): `(start + dp/2, dp/2, dp/2)`, z = 0 in 2D.
    pub origin: [f64; 3],
    /// Half-open index ranges [lo, hi) of the sites that hold particles.
    pub i: (i32, i32),
    pub j: (i32, i32),
    pub k: (i32, i32),
}

impl Lattice {
    pub fn site(&self, i: i32, j: i32, k: i32) -> [f64; 3] {
        let z = if self.dim == 2 {
            0.0
        } else {
            self.origin[2] + k as f64 * self.dp
        };
        [
            self.origin[0] + i as f64 * self.dp,
            self.origin[1] + j as f64 * self.dp,
            z,
        ]
    }
    /// Indices of the site nearest to `p` (k = 0 in 2D).
    pub fn nearest(&self, p: [f64; 3]) -> [i32; 3] {
        let idx = |a: usize| ((p[a] - self.origin[a]) / self.dp).round() as i32;
        [idx(0), idx(1), if self.dim == 2 { 0 } else { idx(2) }]
    }
}

/// A box of the fluid region as built: one per segment, one per buffer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Region {
    /// Segment name, or "inlet buffer" / "outlet buffer".
    pub name: String,
    /// The kind of the mobile particles filling it (Fluid for a segment).
    pub kind: Kind,
    /// Segment index (for a buffer, the segment it extends).
    pub segment: usize,
    /// Built bounds in m (lattice planes). z is (0, 0) in 2D.
    pub x: (f64, f64),
    pub y: (f64, f64),
    pub z: (f64, f64),
    /// Lattice index ranges [lo, hi) of its particles (k is (0, 1) in 2D).
    pub columns: (i32, i32),
    pub rows: (i32, i32),
    pub layers: (i32, i32),
}

impl Region {
    /// Particles across the section: (along y, along z); z is 1 in 2D.
    pub fn across(&self) -> (usize, usize) {
        (
            (self.rows.1 - self.rows.0) as usize,
            (self.layers.1 - self.layers.0) as usize,
        )
    }
    /// Columns along x.
    pub fn length_columns(&self) -> usize {
        (self.columns.1 - self.columns.0) as usize
    }
    /// Whether `p` is strictly inside across the channel (y, and z in 3D) and
    /// in [x0, x1) along it.
    fn contains(&self, p: [f64; 3], dim: usize) -> bool {
        p[0] >= self.x.0
            && p[0] < self.x.1
            && p[1] > self.y.0
            && p[1] < self.y.1
            && (dim == 2 || (p[2] > self.z.0 && p[2] < self.z.1))
    }
}

/// Everything the engine needs to know about the space the particles live in.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Domain {
    pub dim: usize,
    pub dp: f64,
    /// Smoothing length h, m.
    pub h: f64,
    /// Reference density ρ0, kg/m³.
    pub rho0: f64,
    /// ρ0·dp^dim, kg (kg/m in 2D).
    pub particle_mass: f64,
    pub wall_layers: usize,
    pub lattice: Lattice,
    /// Min and max particle position over all particles.
    pub bounds: ([f64; 3], [f64; 3]),
    /// The periodic x-range [x0, x1): a particle leaving at x1 re-enters at x0.
    pub periodic_x: Option<(f64, f64)>,
    /// Inlet plane (inlet buffer upstream of it), when the case has one.
    pub inlet_x: Option<f64>,
    /// Outlet plane (outlet buffer downstream of it).
    pub outlet_x: Option<f64>,
    /// The channel's fluid region, one box per segment, in x order.
    pub segments: Vec<Region>,
    pub inlet_buffer: Option<Region>,
    pub outlet_buffer: Option<Region>,
}

impl Domain {
    /// x-range of the channel proper (without buffers), as built.
    pub fn channel_x(&self) -> (f64, f64) {
        (
            self.segments[0].x.0,
            self.segments[self.segments.len() - 1].x.1,
        )
    }
    /// All boxes upstream to downstream: inlet buffer, segments, outlet buffer.
    pub fn regions(&self) -> impl Iterator<Item = &Region> {
        self.inlet_buffer
            .iter()
            .chain(self.segments.iter())
            .chain(self.outlet_buffer.iter())
    }
    /// Maps x into the periodic range (identity for a non-periodic domain).
    pub fn wrap_x(&self, x: f64) -> f64 {
        match self.periodic_x {
            Some((a, b)) => a + (x - a).rem_euclid(b - a),
            None => x,
        }
    }
    /// The box whose x-range holds x (the upstream one at a junction), x
    /// wrapped first in a periodic domain.
    pub fn region_at(&self, x: f64) -> Option<&Region> {
        let x = self.wrap_x(x);
        self.regions().find(|r| x >= r.x.0 && x <= r.x.1)
    }
    /// Whether `p` is inside the fluid region (buffers included); a mobile
    /// particle for which this is false has entered a wall or left the domain.
    pub fn in_fluid(&self, p: [f64; 3]) -> bool {
        let p = [self.wrap_x(p[0]), p[1], p[2]];
        self.regions().any(|r| r.contains(p, self.dim))
    }
    /// The fluid region as a parry compound of the regions' boxes, in metres
    /// (f32, parry3d's precision). 2D is a one-layer slab |z| ≤ dp/2.
    pub fn fluid_shape(&self, include_buffers: bool) -> Compound {
        let half_dz = self.dp / 2.0;
        let shapes = self
            .regions()
            .filter(|r| include_buffers || r.kind == Kind::Fluid)
            .map(|r| {
                let (z0, z1) = if self.dim == 2 {
                    (-half_dz, half_dz)
                } else {
                    r.z
                };
                let c = [
                    (r.x.0 + r.x.1) / 2.0,
                    (r.y.0 + r.y.1) / 2.0,
                    (z0 + z1) / 2.0,
                ];
                let half = [
                    (r.x.1 - r.x.0) / 2.0,
                    (r.y.1 - r.y.0) / 2.0,
                    (z1 - z0) / 2.0,
                ];
                (
                    Isometry::translation(c[0] as Real, c[1] as Real, c[2] as Real),
                    SharedShape::cuboid(half[0] as Real, half[1] as Real, half[2] as Real),
                )
            })
            .collect();
        Compound::new(shapes)
    }
}

/// Convenience for parry point queries on [`Domain::fluid_shape`].
pub fn parry_point(p: [f64; 3]) -> Point<Real> {
    Point::new(p[0] as Real, p[1] as Real, p[2] as Real)
}

/// The compiled particle set, structure of arrays, all arrays of equal length.
///
/// Order: wall particles first (they never move, so the engine can keep them
/// as a fixed prefix), then the mobile ones column by column upstream to
/// downstream (inlet buffer, fluid, outlet buffer); within a column by y, then
/// z. `id` is the index in this order.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleSet {
    /// Position, m; z = 0 in 2D.
    pub pos: Vec<[f64; 3]>,
    /// Velocity, m/s.
    pub vel: Vec<[f64; 3]>,
    /// Density, kg/m³.
    pub density: Vec<f64>,
    /// Mass, kg (kg/m in 2D).
    pub mass: Vec<f64>,
    pub kind: Vec<Kind>,
    pub id: Vec<u32>,
    /// Segment index; for walls and buffers the segment whose x-range holds
    /// the particle, clamped to the first/last segment.
    pub segment: Vec<u16>,
    pub domain: Domain,
    /// Warnings: where the built geometry differs from the asked one.
    pub notes: Vec<String>,
}

impl ParticleSet {
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
    pub fn counts(&self) -> KindCounts {
        let mut n = [0usize; 4];
        for &k in &self.kind {
            n[k as usize] += 1;
        }
        KindCounts {
            fluid: n[0],
            wall: n[1],
            inlet_buffer: n[2],
            outlet_buffer: n[3],
        }
    }
    pub fn count(&self, kind: Kind) -> usize {
        self.kind.iter().filter(|&&k| k == kind).count()
    }
    /// The summary `chan compile` prints: counts, dp, h, mass, bounds, and the
    /// particles across each segment, then the notes.
    pub fn summary(&self) -> String {
        let d = &self.domain;
        let c = self.counts();
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} particles: {} fluid, {} wall, {} inlet buffer, {} outlet buffer",
            c.total(),
            c.fluid,
            c.wall,
            c.inlet_buffer,
            c.outlet_buffer
        );
        let unit = if d.dim == 2 { "kg/m" } else { "kg" };
        let _ = writeln!(
            s,
            "dp {:e} m, h {:e} m, particle mass {:e} {unit}, {} wall layers",
            d.dp, d.h, d.particle_mass, d.wall_layers
        );
        let (lo, hi) = d.bounds;
        let _ = writeln!(
            s,
            "bounds x {} … {}, y {} … {}, z {} … {}",
            mm(lo[0]),
            mm(hi[0]),
            mm(lo[1]),
            mm(hi[1]),
            mm(lo[2]),
            mm(hi[2])
        );
        for r in d.regions() {
            let (ny, nz) = r.across();
            let across = if d.dim == 2 {
                format!("{ny} across")
            } else {
                format!("{ny} × {nz} across")
            };
            let _ = writeln!(
                s,
                "  {:<16} x {} … {}: {} columns, {across}",
                r.name,
                mm(r.x.0),
                mm(r.x.1),
                r.length_columns()
            );
        }
        for n in &self.notes {
            let _ = writeln!(s, "note: {n}");
        }
        s
    }
}

/// Formats a length in m as mm, at most 4 decimals.
fn mm(x: f64) -> String {
    let s = format!("{:.4}", x * 1e3);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    let s = if s == "-0" { "0" } else { s };
    format!("{s} mm")
}

/// A length that should be a whole number of dp, in mm with as few
/// significant digits (at least 6) as keep it whole when read back, so a
/// length suggested in a help text is one the lattice accepts.
/// `before` is the length the lattice adds it to (the segments upstream).
fn mm_on_lattice(x: f64, dp: f64, before: f64) -> String {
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
fn is_whole(v: f64) -> bool {
    (v - v.round()).abs() < 1e-6
}

/// A half-open index rectangle in (j, k).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Rect {
    j0: i32,
    j1: i32,
    k0: i32,
    k1: i32,
}

impl Rect {
    fn area(&self) -> usize {
        ((self.j1 - self.j0).max(0) as usize) * ((self.k1 - self.k0).max(0) as usize)
    }
    fn dilate(&self, n: i32, dim: usize) -> Rect {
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

/// Lattice columns [J_s, J_s+1) of each segment along x.
fn fit_columns(case: &Case, notes: &mut Vec<String>) -> Result<Vec<(i32, i32)>, GeometryError> {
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
fn periodic_lengths(case: &Case) -> Vec<f64> {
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

/// Whether the engine can run the case on top of building it: the
/// neighbour grid divides a periodic channel into whole cells and needs
/// three, so that a particle never sees its own periodic image.
pub fn runnable(case: &Case) -> Result<(), GeometryError> {
    let h = case.smoothing_length();
    let cell = crate::physics::kernel::cell_size(h);
    let Some(last) = case.channel.segments.last() else {
        return Ok(());
    };
    if !case.is_periodic() {
        return Ok(());
    }
    // The period as the build lays it out and the grid divides it.
    let dp = case.particles.spacing;
    let x0 = case.channel.start;
    let x1 = x0 + (case.length() / dp).round() * dp;
    if crate::engine::grid::periodic_cells(x0, x1, cell) < 3 {
        let s = case.channel.segments.len() - 1;
        let n = periodic_lengths(case)
            .into_iter()
            .fold(0.0f64, f64::max)
            .max((3.0 * cell / dp - 1e-9).ceil());
        let grow = n * dp - case.length();
        return Err(GeometryError::new(
            format!(
                "a periodic channel must be at least three neighbour cells (3 × 2.1h = {}) long to run; it is {}",
                mm(3.0 * cell),
                mm(case.length())
            ),
            Some(last.span),
            format!(
                "make segment `{}` {} long ({} longer: the channel is then {n:.0} dp = {}), or use a finer spacing",
                last.name,
                mm_on_lattice(last.length + grow, dp, case.length() - last.length),
                mm(grow),
                mm_on_lattice(n * dp, dp, 0.0)
            ),
        )
        .at(At::Length(s)));
    }
    Ok(())
}

/// Lays out a checked case on the lattice without placing a particle:
/// every refusal [`build`] can give (sections, lengths, probes, tags), the
/// domain, and the particle counts, computed per run of equal columns
/// rather than per particle, so a case of 1e12 particles costs no more
/// than one of 1e3. `chan check` calls it, so what compile refuses, check
/// refuses first.
pub fn plan(case: &Case) -> Result<Plan, GeometryError> {
    let dp = case.particles.spacing;
    let dim = case.dim;
    let segs = &case.channel.segments;
    if segs.is_empty() {
        return Err(GeometryError::new(
            "the channel has no segments".into(),
            None,
            "add at least one `segment` to the channel".into(),
        ));
    }
    if !(dp.is_finite() && dp > 0.0) {
        return Err(GeometryError::new(
            format!("particle spacing {dp} m is not a positive length"),
            None,
            "set `particles { spacing ... }` to a positive length".into(),
        ));
    }
    if dim != 2 && dim != 3 {
        return Err(GeometryError::new(
            format!("dimensions {dim}: only 2 and 3 can be built"),
            None,
            "use `dimensions 2` or `dimensions 3`".into(),
        ));
    }
    if segs.len() > u16::MAX as usize {
        return Err(GeometryError::new(
            format!(
                "{} segments; at most {} can be tagged",
                segs.len(),
                u16::MAX
            ),
            Some(segs[u16::MAX as usize].span),
            "merge segments".into(),
        )
        .at(At::Segment(u16::MAX as usize)));
    }
    let mut notes = Vec::new();

    // Cross-section: y always from the section widths; z in 3D.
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
    let rects: Vec<Rect> = (0..segs.len())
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
        .collect();

    let seg_cols = fit_columns(case, &mut notes)?;
    let nx = seg_cols[seg_cols.len() - 1].1;
    let (b_in, b_out, inlet_velocity) = match &case.x_boundary {
        XBoundary::Periodic => (0, 0, 0.0),
        XBoundary::InletOutlet { inlet, outlet } => (
            inlet.buffer_layers as i32,
            outlet.buffer_layers as i32,
            inlet.velocity,
        ),
    };
    let n_wall = case.channel.wall_layers as i32;
    if case.channel.wall_layers < case.wall_layers_needed() {
        notes.push(format!(
            "{} wall layers are fewer than the {} the kernel support (2h) needs",
            case.channel.wall_layers,
            case.wall_layers_needed()
        ));
    }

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
    let seg_regions: Vec<Region> = segs
        .iter()
        .enumerate()
        .map(|(s, seg)| region(seg.name.clone(), Kind::Fluid, s, seg_cols[s]))
        .collect();
    let inlet_buffer =
        (b_in > 0).then(|| region("inlet buffer".into(), Kind::InletBuffer, 0, (i_lo, 0)));
    let outlet_buffer =
        (b_out > 0).then(|| region("outlet buffer".into(), Kind::OutletBuffer, last, (nx, i_hi)));

    // Runs of columns upstream to downstream, column index c = i - i_lo.
    let c_of = |i: i32| (i - i_lo) as usize;
    let mut runs = Vec::with_capacity(segs.len() + 2);
    if b_in > 0 {
        runs.push(Run {
            c0: 0,
            c1: c_of(0),
            kind: Kind::InletBuffer,
            segment: 0,
            rect: rects[0],
        });
    }
    for (s, &(a, b)) in seg_cols.iter().enumerate() {
        runs.push(Run {
            c0: c_of(a),
            c1: c_of(b),
            kind: Kind::Fluid,
            segment: s as u16,
            rect: rects[s],
        });
    }
    if b_out > 0 {
        runs.push(Run {
            c0: c_of(nx),
            c1: c_of(i_hi),
            kind: Kind::OutletBuffer,
            segment: last as u16,
            rect: rects[last],
        });
    }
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
    let domain = Domain {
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
        segments: seg_regions,
        inlet_buffer,
        outlet_buffer,
        lattice,
    };
    check_probes(case, &domain)?;

    let fill = Fill {
        runs: &runs,
        len: c_of(i_hi),
        n_wall,
        dim,
        periodic,
    };
    let mut counts = KindCounts {
        wall: fill.count_walls(),
        ..KindCounts::default()
    };
    for r in &runs {
        let n = (r.c1 - r.c0).saturating_mul(r.rect.area());
        let slot = match r.kind {
            Kind::Fluid => &mut counts.fluid,
            Kind::Wall => &mut counts.wall,
            Kind::InletBuffer => &mut counts.inlet_buffer,
            Kind::OutletBuffer => &mut counts.outlet_buffer,
        };
        *slot = slot.saturating_add(n);
    }
    let total = [counts.wall, counts.inlet_buffer, counts.outlet_buffer]
        .iter()
        .fold(counts.fluid, |a, &b| a.saturating_add(b));
    if total > u32::MAX as usize {
        return Err(GeometryError::new(
            format!(
                "{} particles exceed the 32-bit id range ({} at most)",
                crate::io::format::num(total as f64),
                u32::MAX
            ),
            None,
            format!(
                "use a spacing of at least {} m (the count scales as dp^-{dim}), or a smaller channel",
                crate::io::format::sig(
                    dp * (total as f64 / u32::MAX as f64).powf(1.0 / dim as f64) * 1.01,
                    3
                )
            ),
        )
        .at(At::Spacing));
    }
    Ok(Plan {
        domain,
        counts,
        notes,
        runs,
        inlet_velocity,
    })
}

/// A run of consecutive lattice columns that hold the same fluid rectangle:
/// a segment or a buffer.
#[derive(Debug, Clone, Copy)]
struct Run {
    /// Column indices [c0, c1), counted from the upstream end.
    c0: usize,
    c1: usize,
    kind: Kind,
    segment: u16,
    rect: Rect,
}

/// A case laid out on the lattice ([`plan`]): what [`build`] fills.
#[derive(Debug, Clone)]
pub struct Plan {
    pub domain: Domain,
    /// The particles the build will place, per kind.
    pub counts: KindCounts,
    /// Where the built geometry will differ from the asked one.
    pub notes: Vec<String>,
    runs: Vec<Run>,
    inlet_velocity: f64,
}

/// Bytes of a [`ParticleSet`] per particle (its seven arrays).
pub const SET_BYTES_PER_PARTICLE: usize = 2 * std::mem::size_of::<[f64; 3]>()
    + 2 * std::mem::size_of::<f64>()
    + std::mem::size_of::<Kind>()
    + std::mem::size_of::<u32>()
    + std::mem::size_of::<u16>();

/// Builds the initial particle set of a checked case.
pub fn build(case: &Case) -> Result<ParticleSet, GeometryError> {
    let Plan {
        domain,
        counts,
        notes,
        runs,
        inlet_velocity,
    } = plan(case)?;
    let total = counts.total();
    // Refuse what the machine cannot hold rather than abort in the allocator.
    let bytes = total as f64 * SET_BYTES_PER_PARTICLE as f64;
    let memory = crate::estimate::machine_memory();
    if bytes > memory.available as f64 {
        return Err(GeometryError::new(
            format!(
                "{} particles need {} for the particle set alone; {} has {} available",
                crate::io::format::num(total as f64),
                crate::estimate::bytes(bytes),
                memory.source,
                crate::estimate::bytes(memory.available as f64)
            ),
            None,
            "use a coarser spacing or a smaller channel (`chan check` gives the size of a run)"
                .into(),
        )
        .at(At::Spacing));
    }
    let dim = domain.dim;
    let n_wall = domain.wall_layers as i32;
    let periodic = domain.periodic_x.is_some();
    let rho0 = domain.rho0;
    let particle_mass = domain.particle_mass;
    let len = runs.last().map_or(0, |r| r.c1);
    let i_lo = domain.lattice.i.0;
    let fill = Fill {
        runs: &runs,
        len,
        n_wall,
        dim,
        periodic,
    };
    let wall_counts: Vec<usize> = (0..len)
        .into_par_iter()
        .map(|c| fill.wall_count(c))
        .collect();
    let mobile_counts: Vec<usize> = (0..len).map(|c| fill.run_of(c).rect.area()).collect();
    debug_assert_eq!(
        wall_counts.iter().sum::<usize>() + mobile_counts.iter().sum::<usize>(),
        total
    );

    // calloc'd buffers: the parallel pass below touches each page first.
    let mut arrays = Arrays {
        pos: vec![[0.0; 3]; total],
        vel: vec![[0.0; 3]; total],
        density: vec![0.0; total],
        mass: vec![0.0; total],
        kind: vec![Kind::Fluid; total],
        id: vec![0; total],
        segment: vec![0; total],
    };
    let tasks: Vec<(usize, bool, usize)> = (0..len)
        .map(|c| (c, true, wall_counts[c]))
        .chain((0..len).map(|c| (c, false, mobile_counts[c])))
        .collect();
    let lattice = &domain.lattice;
    arrays.chunks(&tasks).into_par_iter().for_each(|ch| {
        let col = fill.run_of(ch.column);
        let i = ch.column as i32 + i_lo;
        let kind = if ch.wall { Kind::Wall } else { col.kind };
        let v = if kind == Kind::InletBuffer {
            [inlet_velocity, 0.0, 0.0]
        } else {
            [0.0; 3]
        };
        let mut n = 0;
        let mut put = |j: i32, k: i32| {
            ch.pos[n] = lattice.site(i, j, k);
            n += 1;
        };
        if ch.wall {
            fill.walls(ch.column, |j0, j1, runs| {
                for j in j0..j1 {
                    for &(k0, k1) in runs {
                        (k0..k1).for_each(|k| put(j, k));
                    }
                }
            });
        } else {
            let r = col.rect;
            for j in r.j0..r.j1 {
                for k in r.k0..r.k1 {
                    put(j, k);
                }
            }
        }
        debug_assert_eq!(n, ch.pos.len());
        ch.vel.fill(v);
        ch.density.fill(rho0);
        ch.mass.fill(particle_mass);
        ch.kind.fill(kind);
        ch.segment.fill(col.segment);
        for (m, id) in ch.id.iter_mut().enumerate() {
            *id = (ch.first + m) as u32;
        }
    });
    let Arrays {
        pos,
        vel,
        density,
        mass,
        kind,
        id,
        segment,
    } = arrays;
    Ok(ParticleSet {
        pos,
        vel,
        density,
        mass,
        kind,
        id,
        segment,
        domain,
        notes,
    })
}

/// The particle arrays while they are being filled.
struct Arrays {
    pos: Vec<[f64; 3]>,
    vel: Vec<[f64; 3]>,
    density: Vec<f64>,
    mass: Vec<f64>,
    kind: Vec<Kind>,
    id: Vec<u32>,
    segment: Vec<u16>,
}

/// The part of a [`ParticleSet`] one column writes: its walls or its mobile
/// particles.
struct Chunk<'a> {
    column: usize,
    wall: bool,
    first: usize,
    pos: &'a mut [[f64; 3]],
    vel: &'a mut [[f64; 3]],
    density: &'a mut [f64],
    mass: &'a mut [f64],
    kind: &'a mut [Kind],
    id: &'a mut [u32],
    segment: &'a mut [u16],
}

impl Arrays {
    /// Splits every array into consecutive chunks of the tasks' sizes, so
    /// the columns fill disjoint slices in parallel and the order stays fixed.
    fn chunks(&mut self, tasks: &[(usize, bool, usize)]) -> Vec<Chunk<'_>> {
        fn take<'a, T>(s: &mut &'a mut [T], n: usize) -> &'a mut [T] {
            let (a, b) = std::mem::take(s).split_at_mut(n);
            *s = b;
            a
        }
        let mut pos = self.pos.as_mut_slice();
        let mut vel = self.vel.as_mut_slice();
        let mut density = self.density.as_mut_slice();
        let mut mass = self.mass.as_mut_slice();
        let mut kind = self.kind.as_mut_slice();
        let mut id = self.id.as_mut_slice();
        let mut segment = self.segment.as_mut_slice();
        let mut first = 0;
        tasks
            .iter()
            .map(|&(column, wall, n)| {
                let ch = Chunk {
                    column,
                    wall,
                    first,
                    pos: take(&mut pos, n),
                    vel: take(&mut vel, n),
                    density: take(&mut density, n),
                    mass: take(&mut mass, n),
                    kind: take(&mut kind, n),
                    id: take(&mut id, n),
                    segment: take(&mut segment, n),
                };
                first += n;
                ch
            })
            .collect()
    }
}

struct Fill<'a> {
    runs: &'a [Run],
    /// Columns in all.
    len: usize,
    n_wall: i32,
    dim: usize,
    periodic: bool,
}

impl Fill<'_> {
    /// The run column c belongs to.
    fn run_of(&self, c: usize) -> &Run {
        &self.runs[self.runs.partition_point(|r| r.c1 <= c)]
    }

    /// Calls `emit(j0, j1, runs)` for the wall sites of column c: every row
    /// j in [j0, j1) holds the sites [k0, k1) of `runs`, bands in increasing
    /// j and runs in increasing k. The wall sites are those within `n_wall`
    /// lattice steps (Chebyshev) of a mobile site of columns c-N..=c+N
    /// (wrapped when periodic, clipped at open ends) that are not mobile
    /// sites of column c. Rows between two edges of these rectangles are
    /// alike, so the work is per band, not per row.
    fn walls(&self, c: usize, mut emit: impl FnMut(i32, i32, &[(i32, i32)])) {
        let n = self.n_wall;
        if n == 0 {
            return;
        }
        let len = self.len as i64;
        let mut near: Vec<Rect> = Vec::with_capacity(4);
        for d in -(n as i64)..=(n as i64) {
            let cc = c as i64 + d;
            let cc = if self.periodic {
                cc.rem_euclid(len)
            } else if cc < 0 || cc >= len {
                continue;
            } else {
                cc
            };
            let r = self.run_of(cc as usize).rect.dilate(n, self.dim);
            if !near.contains(&r) {
                near.push(r);
            }
        }
        let own = self.run_of(c).rect;
        let mut edges: Vec<i32> = near
            .iter()
            .flat_map(|r| [r.j0, r.j1])
            .chain([own.j0, own.j1])
            .collect();
        edges.sort_unstable();
        edges.dedup();
        let mut runs: Vec<(i32, i32)> = Vec::with_capacity(near.len());
        let mut out: Vec<(i32, i32)> = Vec::with_capacity(2 * near.len());
        for band in edges.windows(2) {
            let j = band[0];
            runs.clear();
            runs.extend(
                near.iter()
                    .filter(|r| r.j0 <= j && j < r.j1)
                    .map(|r| (r.k0, r.k1)),
            );
            runs.sort_unstable();
            let inside = own.j0 <= j && j < own.j1;
            out.clear();
            let mut flush = |(a, b): (i32, i32)| {
                if inside {
                    // Remove the column's own fluid [own.k0, own.k1).
                    if a < own.k0.min(b) {
                        out.push((a, own.k0.min(b)));
                    }
                    if own.k1.max(a) < b {
                        out.push((own.k1.max(a), b));
                    }
                } else {
                    out.push((a, b));
                }
            };
            let mut cur: Option<(i32, i32)> = None;
            for &(a, b) in runs.iter() {
                cur = match cur {
                    Some((ca, cb)) if a <= cb => Some((ca, cb.max(b))),
                    Some(prev) => {
                        flush(prev);
                        Some((a, b))
                    }
                    None => Some((a, b)),
                };
            }
            if let Some(prev) = cur {
                flush(prev);
            }
            if !out.is_empty() {
                emit(band[0], band[1], &out);
            }
        }
    }

    /// Wall sites of column c.
    fn wall_count(&self, c: usize) -> usize {
        let mut n = 0usize;
        self.walls(c, |j0, j1, runs| {
            let row: usize = runs.iter().map(|&(a, b)| (b - a) as usize).sum();
            n = n.saturating_add((j1 - j0) as usize * row);
        });
        n
    }

    /// Wall sites of all columns. A column whose window c-N..=c+N lies in
    /// its own run has the walls of every such column of the run, so each
    /// run costs its 2N end columns and one inner one.
    fn count_walls(&self) -> usize {
        let n = self.n_wall.max(0) as usize;
        let single = self.periodic && self.runs.len() == 1;
        let mut total = 0usize;
        for r in self.runs {
            let (lo, hi) = if single {
                (r.c0, r.c1)
            } else {
                let lo = if !self.periodic && r.c0 == 0 {
                    r.c0
                } else {
                    r.c0 + n
                };
                let hi = if !self.periodic && r.c1 == self.len {
                    r.c1
                } else {
                    r.c1.saturating_sub(n)
                };
                (lo, hi)
            };
            let ends: Box<dyn Iterator<Item = usize>> = if lo < hi {
                total = total.saturating_add((hi - lo).saturating_mul(self.wall_count(lo)));
                Box::new((r.c0..lo).chain(hi..r.c1))
            } else {
                Box::new(r.c0..r.c1)
            };
            for c in ends {
                total = total.saturating_add(self.wall_count(c));
            }
        }
        total
    }
}

/// Probes must measure inside the built fluid: stations within the channel,
/// profile lines strictly inside the section.
fn check_probes(case: &Case, domain: &Domain) -> Result<(), GeometryError> {
    let (x0, x1b) = domain.channel_x();
    let x1 = x1b.max(case.x_end());
    let station = |x: f64, span: Span, what: &str| -> Result<&Region, GeometryError> {
        if !(x >= x0 && x <= x1) {
            return Err(GeometryError::new(
                format!(
                    "{what} station x = {} is outside the channel, which runs from x = {} to {}",
                    mm(x),
                    mm(x0),
                    mm(x1)
                ),
                Some(span),
                format!("choose a station between {} and {}", mm(x0), mm(x1)),
            ));
        }
        Ok(domain
            .segments
            .iter()
            .find(|r| x <= r.x.1)
            .unwrap_or(&domain.segments[domain.segments.len() - 1]))
    };
    for (i, p) in case.output.probes.iter().enumerate() {
        let at = |e: GeometryError| e.at(At::Probe(i));
        match p {
            Probe::Profile {
                x, through, span, ..
            } => {
                let r = station(*x, *span, "profile").map_err(at)?;
                if domain.dim == 3 {
                    if let Some((axis, pos)) = through {
                        let (name, (lo, hi)) = match axis {
                            Axis::Y => ("y", r.y),
                            Axis::Z => ("z", r.z),
                        };
                        if !(*pos > lo && *pos < hi) {
                            return Err(GeometryError::new(
                                format!(
                                    "the profile line at {name} = {} is not inside the fluid of segment `{}` at x = {}: \
                                     the fluid spans {name} = {} … {}, so the line runs through the wall",
                                    mm(*pos),
                                    r.name,
                                    mm(*x),
                                    mm(lo),
                                    mm(hi)
                                ),
                                Some(*span),
                                format!(
                                    "choose {name} strictly between {} and {} (the centre is {name} = {})",
                                    mm(lo),
                                    mm(hi),
                                    mm((lo + hi) / 2.0)
                                ),
                            )
                            .at(At::Probe(i)));
                        }
                    }
                }
            }
            Probe::FlowRate { stations, span } => {
                for &x in stations {
                    station(x, *span, "flow-rate").map_err(at)?;
                }
            }
            Probe::WallShear { x, span } => {
                station(*x, *span, "wall-shear").map_err(at)?;
            }
        }
    }
    Ok(())
}
