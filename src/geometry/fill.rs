//! The lattice fill: the mobile sites of each run of equal columns (fluid
//! and buffers) and the wall sites around them, counted per run (for the
//! plan) and placed per column in parallel (for the build).

use super::lattice::Rect;
use super::model::{Domain, Kind, KindCounts};
use rayon::prelude::*;

/// A run of consecutive lattice columns that hold the same fluid rectangle:
/// a segment or a buffer.
#[derive(Debug, Clone, Copy)]
pub(super) struct Run {
    /// Column indices [c0, c1), counted from the upstream end.
    c0: usize,
    c1: usize,
    kind: Kind,
    segment: u16,
    rect: Rect,
}

/// The domain's regions as runs of columns, upstream to downstream, column
/// index c = i - i_lo.
pub(super) fn runs(domain: &Domain) -> Vec<Run> {
    let i_lo = domain.lattice.i.0;
    let c_of = |i: i32| (i - i_lo) as usize;
    domain
        .regions()
        .map(|r| Run {
            c0: c_of(r.columns.0),
            c1: c_of(r.columns.1),
            kind: r.kind,
            segment: r.segment as u16,
            rect: Rect {
                j0: r.rows.0,
                j1: r.rows.1,
                k0: r.layers.0,
                k1: r.layers.1,
            },
        })
        .collect()
}

/// The particles the fill places, per kind, counted per run rather than
/// per particle (saturating: the caller refuses what does not fit).
pub(super) fn count(domain: &Domain, runs: &[Run]) -> KindCounts {
    let fill = Fill::new(domain, runs);
    let mut counts = KindCounts {
        wall: fill.count_walls(),
        ..KindCounts::default()
    };
    for r in runs {
        let n = (r.c1 - r.c0).saturating_mul(r.rect.area());
        let slot = match r.kind {
            Kind::Fluid => &mut counts.fluid,
            Kind::Wall => &mut counts.wall,
            Kind::InletBuffer => &mut counts.inlet_buffer,
            Kind::OutletBuffer => &mut counts.outlet_buffer,
        };
        *slot = slot.saturating_add(n);
    }
    counts
}

/// Places the `total` particles of the runs on the domain's lattice, in the
/// [`ParticleSet`](super::ParticleSet) order: every column's walls, then
/// every column's mobile particles (the inlet buffer moving at
/// `inlet_velocity`).
pub(super) fn particles(
    domain: &Domain,
    runs: &[Run],
    total: usize,
    inlet_velocity: f64,
) -> Arrays {
    let fill = Fill::new(domain, runs);
    let len = fill.len;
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
    arrays
        .chunks(&tasks)
        .into_par_iter()
        .for_each(|mut ch| fill.place(&mut ch, domain, inlet_velocity));
    arrays
}

/// The particle arrays while they are being filled.
pub(super) struct Arrays {
    pub(super) pos: Vec<[f64; 3]>,
    pub(super) vel: Vec<[f64; 3]>,
    pub(super) density: Vec<f64>,
    pub(super) mass: Vec<f64>,
    pub(super) kind: Vec<Kind>,
    pub(super) id: Vec<u32>,
    pub(super) segment: Vec<u16>,
}

/// The part of a [`ParticleSet`](super::ParticleSet) one column writes: its walls or its mobile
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

impl<'a> Fill<'a> {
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
    fn new(domain: &Domain, runs: &'a [Run]) -> Fill<'a> {
        Fill {
            runs,
            len: runs.last().map_or(0, |r| r.c1),
            n_wall: domain.wall_layers as i32,
            dim: domain.dim,
            periodic: domain.periodic_x.is_some(),
        }
    }

    /// Writes one chunk: the sites of its column's walls or mobile
    /// particles, in order, and their initial state.
    fn place(&self, ch: &mut Chunk<'_>, domain: &Domain, inlet_velocity: f64) {
        let lattice = &domain.lattice;
        let col = self.run_of(ch.column);
        let i = ch.column as i32 + lattice.i.0;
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
            self.walls(ch.column, |j0, j1, runs| {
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
        ch.density.fill(domain.rho0);
        ch.mass.fill(domain.particle_mass);
        ch.kind.fill(kind);
        ch.segment.fill(col.segment);
        for (m, id) in ch.id.iter_mut().enumerate() {
            *id = (ch.first + m) as u32;
        }
    }
}
