//! What geometry builds: the particle set, its kinds, the lattice they sit
//! on, and the domain (the regions as built) the engine, the run and the
//! report ask about.

use crate::case::{Case, Section};
use crate::io::format::mm;
use parry3d::math::{Isometry, Point, Real};
use parry3d::shape::{Compound, SharedShape};
use serde::Serialize;
use std::fmt::Write as _;

/// What a particle is. The numeric values are the `kind` array written to VTK.
#[repr(u8)]
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, serde::Deserialize,
)]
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
    /// Segment s's section as built: the whole layers of dp the fill laid
    /// across it, n±1 where a centred section needs an even difference to
    /// the envelope (docs/geometry.md, "Gap rounding"). The references of
    /// the report and of validation describe this section, the simulated one.
    pub fn section(&self, s: usize) -> Section {
        let (rows, layers) = self.segments[s].across();
        let width = rows as f64 * self.dp;
        if self.dim == 2 {
            Section::Gap(width)
        } else {
            Section::Rect {
                width,
                height: layers as f64 * self.dp,
            }
        }
    }
    /// The case with every segment's section as built ([`Domain::section`]),
    /// for the analytic references that take a case (the lubrication
    /// estimate goes as the narrow gap cubed, so one layer moves it by ~10%).
    pub fn as_built(&self, case: &Case) -> Case {
        let mut c = case.clone();
        for (s, seg) in c.channel.segments.iter_mut().enumerate() {
            seg.section = self.section(s);
        }
        c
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
