//! Cell lists for the neighbour search: cells of at least 2h (plus a skin),
//! periodic in x when the domain is; particles sorted by cell so that
//! neighbours are close in memory.
//!
//! Cells are numbered with z fastest, then y, then x, so the three cells
//! (x, y, z−1..z+1) — and in 2D (x, y−1..y+1) — are one contiguous range of
//! the sorted particles: a 3D particle visits 9 ranges instead of 27 cells.

use rayon::prelude::*;

/// Whole cells of at least `min_cell` a period [x0, x1) divides into.
pub fn periodic_cells(x0: f64, x1: f64, min_cell: f64) -> usize {
    let n = ((x1 - x0) / min_cell).floor();
    if n.is_finite() && n > 0.0 {
        n as usize
    } else {
        0
    }
}

#[derive(Debug, Clone)]
pub struct Grid {
    pub dim: usize,
    origin: [f64; 3],
    /// Cell size per axis.
    size: [f64; 3],
    pub n: [usize; 3],
    /// Period along x, when periodic.
    pub period: Option<f64>,
    /// Start of each cell in the sorted order; `cell_start[ncells]` = len.
    pub cell_start: Vec<u32>,
}

impl Grid {
    /// The grid a run's neighbour search uses: cells of the kernel's
    /// [`cell_size`](crate::physics::kernel::cell_size) over the domain's
    /// bounds, periodic in x where the domain is (both backends).
    pub fn for_run(params: &super::Params, domain: &crate::geometry::Domain) -> Grid {
        let (lo, hi) = domain.bounds;
        Grid::new(
            params.dim,
            lo,
            hi,
            crate::physics::kernel::cell_size(params.h()),
            domain.periodic_x,
        )
    }
    /// A grid over `lo..hi` with cells of at least `min_cell`. With a period
    /// `(x0, x1)`, x is divided into whole cells of the period; the period
    /// must hold at least 3 cells so the neighbour stencil does not wrap onto
    /// itself.
    pub fn new(
        dim: usize,
        lo: [f64; 3],
        hi: [f64; 3],
        min_cell: f64,
        period: Option<(f64, f64)>,
    ) -> Self {
        let mut origin = lo;
        let mut size = [min_cell; 3];
        let mut n = [1usize; 3];
        for a in 0..dim {
            n[a] = (((hi[a] - lo[a]) / min_cell).floor() as usize + 1).max(1);
        }
        if let Some((x0, x1)) = period {
            let nx = periodic_cells(x0, x1, min_cell);
            // geometry::runnable refuses a case with fewer, through the same
            // function, before a run starts.
            assert!(
                nx >= 3,
                "a periodic length must hold at least 3 cells of 2h"
            );
            origin[0] = x0;
            n[0] = nx;
            size[0] = (x1 - x0) / nx as f64;
        }
        if dim == 2 {
            n[2] = 1;
            origin[2] = 0.0;
        }
        Grid {
            dim,
            origin,
            size,
            n,
            period: period.map(|(a, b)| b - a),
            cell_start: Vec::new(),
        }
    }

    /// The lower corner of cell (0, 0, 0).
    pub fn origin(&self) -> [f64; 3] {
        self.origin
    }

    /// Cell size per axis.
    pub fn size(&self) -> [f64; 3] {
        self.size
    }

    pub fn ncells(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    /// Cell coordinates of a position (clamped into the grid).
    #[inline]
    pub fn coords(&self, p: [f64; 3]) -> [usize; 3] {
        let mut c = [0usize; 3];
        for a in 0..3 {
            let f = ((p[a] - self.origin[a]) / self.size[a]).floor();
            c[a] = if f <= 0.0 {
                0
            } else {
                (f as usize).min(self.n[a] - 1)
            };
        }
        if let Some(l) = self.period {
            let f = ((p[0] - self.origin[0]).rem_euclid(l) / self.size[0]).floor();
            c[0] = (f as usize).min(self.n[0] - 1);
        }
        c
    }

    #[inline]
    pub fn index(&self, c: [usize; 3]) -> usize {
        (c[0] * self.n[1] + c[1]) * self.n[2] + c[2]
    }

    /// The stable permutation that sorts particles by cell (counting sort),
    /// and fills `cell_start`. `order[k]` is the old index of the k-th
    /// particle in the new order.
    pub fn sort(&mut self, pos: &[[f64; 3]]) -> Vec<u32> {
        let nc = self.ncells();
        let cells: Vec<u32> = pos
            .par_iter()
            .map(|&p| self.index(self.coords(p)) as u32)
            .collect();
        let mut count = vec![0u32; nc + 1];
        for &c in &cells {
            count[c as usize + 1] += 1;
        }
        for i in 0..nc {
            count[i + 1] += count[i];
        }
        self.cell_start = count.clone();
        let mut order = vec![0u32; pos.len()];
        for (i, &c) in cells.iter().enumerate() {
            let slot = &mut count[c as usize];
            order[*slot as usize] = i as u32;
            *slot += 1;
        }
        order
    }

    /// Calls `f(range)` for each contiguous range of sorted particles that
    /// may hold neighbours of a particle at `p`.
    #[inline]
    pub fn for_each_range(&self, p: [f64; 3], mut f: impl FnMut(std::ops::Range<usize>)) {
        let c = self.coords(p);
        let nx = self.n[0] as isize;
        let xs: [isize; 3] = [c[0] as isize - 1, c[0] as isize, c[0] as isize + 1];
        for &x in &xs {
            let x = if self.period.is_some() {
                x.rem_euclid(nx)
            } else if x < 0 || x >= nx {
                continue;
            } else {
                x
            } as usize;
            if self.dim == 2 {
                let y0 = c[1].saturating_sub(1);
                let y1 = (c[1] + 1).min(self.n[1] - 1);
                let a = self.cell_start[self.index([x, y0, 0])] as usize;
                let b = self.cell_start[self.index([x, y1, 0]) + 1] as usize;
                f(a..b);
            } else {
                let y0 = c[1].saturating_sub(1);
                let y1 = (c[1] + 1).min(self.n[1] - 1);
                let z0 = c[2].saturating_sub(1);
                let z1 = (c[2] + 1).min(self.n[2] - 1);
                for y in y0..=y1 {
                    let a = self.cell_start[self.index([x, y, z0])] as usize;
                    let b = self.cell_start[self.index([x, y, z1]) + 1] as usize;
                    f(a..b);
                }
            }
        }
    }

    /// The period a separation from `x` to its list's entries may need: the
    /// grid's where x lies within two cells of the periodic seam, else none.
    /// A list reaches 2h + skin, at most a cell, and particles move less
    /// than a cell between re-sorts, so from farther inside no entry within
    /// the support is across the seam, and an entry the minimum image would
    /// wrap (|dx| > l/2 ≥ 1.5 cells) is outside the support unwrapped too:
    /// the pairs kept and their separations are the same either way.
    #[inline]
    pub fn period_at(&self, x: [f64; 3]) -> Option<f64> {
        let l = self.period?;
        let s = x[0] - self.origin[0];
        let reach = 2.0 * self.size[0];
        (s < reach || s > l - reach).then_some(l)
    }

    /// The separation rᵢ − rⱼ, with the minimum image along a periodic x.
    #[inline]
    pub fn separation(&self, pi: [f64; 3], pj: [f64; 3]) -> [f64; 3] {
        Self::minimum_image(self.period, pi, pj)
    }

    /// `separation` for a grid of this period (a caller's loop keeps the
    /// period in a register instead of reading it through the grid).
    #[inline(always)]
    pub fn minimum_image(period: Option<f64>, pi: [f64; 3], pj: [f64; 3]) -> [f64; 3] {
        let mut dx = pi[0] - pj[0];
        if let Some(l) = period {
            if dx > 0.5 * l {
                dx -= l;
            } else if dx < -0.5 * l {
                dx += l;
            }
        }
        [dx, pi[1] - pj[1], pi[2] - pj[2]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every pair within the radius is found through the ranges, including
    /// across the periodic seam, and each exactly once.
    #[test]
    fn finds_all_neighbours_brute_force() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for (dim, period) in [
            (2, Some((0.0, 1.0))),
            (3, Some((0.0, 1.0))),
            (3, None),
            (2, None),
        ] {
            let pos: Vec<[f64; 3]> = (0..600)
                .map(|_| [rnd(), rnd() * 0.5, if dim == 3 { rnd() * 0.3 } else { 0.0 }])
                .collect();
            let radius = 0.1;
            let mut g = Grid::new(dim, [0.0; 3], [1.0, 0.5, 0.3], radius, period);
            let order = g.sort(&pos);
            let sorted: Vec<[f64; 3]> = order.iter().map(|&i| pos[i as usize]).collect();
            for i in 0..sorted.len() {
                let mut found = Vec::new();
                g.for_each_range(sorted[i], |r| {
                    for j in r {
                        let d = g.separation(sorted[i], sorted[j]);
                        if d.iter().map(|x| x * x).sum::<f64>() < radius * radius {
                            found.push(j);
                        }
                    }
                });
                let mut brute: Vec<usize> = (0..sorted.len())
                    .filter(|&j| {
                        let d = g.separation(sorted[i], sorted[j]);
                        d.iter().map(|x| x * x).sum::<f64>() < radius * radius
                    })
                    .collect();
                found.sort_unstable();
                brute.sort_unstable();
                assert_eq!(found, brute, "dim {dim} periodic {period:?} particle {i}");
            }
        }
    }

    /// The period is kept within two cells of the seam (beyond either end
    /// too, where particles overshoot before a re-sort) and dropped inside
    /// and on a grid without one.
    #[test]
    fn period_at_covers_two_cells_each_side_of_the_seam() {
        // Nine cells of 1/9 over the period [2, 3).
        let g = Grid::new(3, [2.0, 0.0, 0.0], [3.0, 1.0, 1.0], 0.11, Some((2.0, 3.0)));
        assert_eq!(g.size()[0], 1.0 / 9.0);
        for x in [1.99, 2.0, 2.2, 2.8, 2.99, 3.01] {
            assert_eq!(g.period_at([x, 0.5, 0.5]), Some(1.0), "x = {x}");
        }
        for x in [2.23, 2.5, 2.77] {
            assert_eq!(g.period_at([x, 0.5, 0.5]), None, "x = {x}");
        }
        let open = Grid::new(3, [0.0; 3], [1.0; 3], 0.11, None);
        assert_eq!(open.period_at([0.0; 3]), None);
    }
}
