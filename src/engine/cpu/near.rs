//! The neighbours of one point inside the kernel's support, gathered from
//! its list before any physics is done with them.
//!
//! A pair's arithmetic waits on its distance's square root (~20 cycles of
//! latency) and its kernel factor; inside one long loop body the CPU cannot
//! start the next pair's root early enough to hide it, and the test
//! against the support mispredicts for the ~15% of list entries outside
//! it. Gathering first — separations and r² for the whole list, kept
//! without a branch, then r and the kernel factor in a short loop of their
//! own — takes both off the physics loops' critical path. The values are
//! the very ones the loops computed before (the same operations in the
//! same order), and the neighbours stay in list order, so every sum keeps
//! its last bits.

use crate::engine::grid::Grid;
use crate::physics::kernel::Kernel;

/// The neighbours of one point within the support 2h, in list order. The
/// vectors are padded to a multiple of four with copies of the last pair
/// (the pair loop reads them four at a time, without a bounds check per
/// lane); `len` is the pairs' count.
#[derive(Default)]
pub(super) struct Near {
    n: usize,
    /// The neighbour's index.
    pub(super) j: Vec<u32>,
    /// The separation r_point − r_j (minimum image).
    pub(super) d: Vec<[f64; 3]>,
    /// |d|² over the first D components.
    pub(super) r2: Vec<f64>,
    /// |d|.
    pub(super) r: Vec<f64>,
    /// The kernel's gradient factor F(|d|): ∇W = F d (`grad_factors`).
    pub(super) f: Vec<f64>,
    /// The kernel W(|d|) (`weights`).
    pub(super) w: Vec<f64>,
}

impl Near {
    /// The entries of `list` that `keep` accepts and that lie within the
    /// support of `x`, with D components in r² (D = 3 sums a zero z in 2D,
    /// which changes nothing).
    // Always inlined: into the pair loop's and the fits' AVX2 builds too.
    #[inline(always)]
    pub(super) fn gather<const D: usize>(
        &mut self,
        grid: &Grid,
        kernel: &Kernel,
        pos: &[[f64; 3]],
        x: [f64; 3],
        list: &[u32],
        keep: impl Fn(usize) -> bool,
    ) {
        let r2max = kernel.support() * kernel.support();
        let n = list.len();
        self.j.resize(n, 0);
        self.d.resize(n, [0.0; 3]);
        self.r2.resize(n, 0.0);
        // Plain slices and the period in locals: the loop's stores cannot
        // alias them, so nothing is reloaded per entry. Away from a periodic
        // seam no separation wraps, and the loop runs without the test.
        let (jo, dout, r2o) = (&mut self.j[..n], &mut self.d[..n], &mut self.r2[..n]);
        let period = grid.period_at(x);
        // Written at slot k, then kept by advancing k: no branch on the
        // support (the entries it drops are overwritten).
        let mut k = 0;
        for &j in list {
            if !keep(j as usize) {
                continue;
            }
            let p = pos[j as usize];
            let d = Grid::minimum_image(period, x, p);
            let mut r2 = 0.0;
            for c in 0..D {
                r2 += d[c] * d[c];
            }
            jo[k] = j;
            dout[k] = d;
            r2o[k] = r2;
            k += usize::from(r2 < r2max);
        }
        self.n = k;
        let padded = k.next_multiple_of(4);
        self.j.truncate(k);
        self.d.truncate(k);
        self.r2.truncate(k);
        if k > 0 {
            let (j, d, r2) = (self.j[k - 1], self.d[k - 1], self.r2[k - 1]);
            self.j.resize(padded, j);
            self.d.resize(padded, d);
            self.r2.resize(padded, r2);
        }
        self.r.clear();
        self.r.extend(self.r2.iter().map(|r2| r2.sqrt()));
    }

    /// The kernel's gradient factors F(r) of the gathered pairs, into `f`.
    #[inline(always)]
    pub(super) fn grad_factors(&mut self, kernel: &Kernel) {
        self.f.clear();
        self.f.extend(self.r.iter().map(|&r| kernel.grad_factor(r)));
    }

    /// The kernel's values W(r) of the gathered pairs, into `w`.
    #[inline(always)]
    pub(super) fn weights(&mut self, kernel: &Kernel) {
        self.w.clear();
        self.w.extend(self.r.iter().map(|&r| kernel.w(r)));
    }

    /// The pairs gathered (the vectors' padding left out).
    pub(super) fn len(&self) -> usize {
        self.n
    }

    /// Entries k0 .. k0 + 4 of a gathered field (padded past `len`).
    #[inline(always)]
    pub(super) fn four<T: Copy>(v: &[T], k0: usize) -> [T; 4] {
        let s: &[T; 4] = v[k0..k0 + 4].try_into().expect("four entries");
        *s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gathered pairs are the list's entries inside the support that
    /// `keep` accepts, in list order, with the values a pair loop computes
    /// one by one with the full minimum image: across the periodic seam, and
    /// away from it, where the gather skips the wrap (`Grid::period_at`).
    #[test]
    fn gathers_the_list_inside_the_support_in_order() {
        let kernel = Kernel::new(0.05, 3);
        let grid = Grid::new(3, [0.0; 3], [1.0, 0.5, 0.3], 0.11, Some((0.0, 1.0)));
        let pos: Vec<[f64; 3]> = (0..1200)
            .map(|k| {
                let t = k as f64;
                [
                    (t * 0.618).fract(),
                    (t * 0.414).fract() * 0.5,
                    (t * 0.732).fract() * 0.3,
                ]
            })
            .collect();
        let list: Vec<u32> = (0..1200).rev().collect();
        let keep = |j: usize| !j.is_multiple_of(3);
        let mut near = Near::default();
        // A longer gather first: the buffers must not keep its entries.
        near.gather::<3>(&grid, &kernel, &pos, [0.5; 3], &list, |_| true);
        near.grad_factors(&kernel);
        near.weights(&kernel);
        // Next to the seam at x = 1 and at 0 (the minimum image wraps), at
        // the edge of the two cells next to it and inside (no wrap needed).
        for x in [
            [0.99, 0.2, 0.1],
            [0.03, 0.3, 0.2],
            [0.7777, 0.25, 0.15],
            [0.2223, 0.1, 0.1],
            [0.5, 0.2, 0.1],
        ] {
            near.gather::<3>(&grid, &kernel, &pos, x, &list, keep);
            near.grad_factors(&kernel);
            near.weights(&kernel);
            let mut expect = Vec::new();
            for &j in &list {
                let d = grid.separation(x, pos[j as usize]);
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if keep(j as usize) && r2 < kernel.support() * kernel.support() {
                    let r = r2.sqrt();
                    expect.push((j, d, r2, r, kernel.grad_factor(r), kernel.w(r)));
                }
            }
            assert!(
                expect.len() > 5,
                "the test needs neighbours: {}",
                expect.len()
            );
            assert_eq!(near.len(), expect.len(), "at {x:?}");
            for (k, e) in expect.iter().enumerate() {
                assert_eq!((near.j[k], near.d[k], near.r2[k]), (e.0, e.1, e.2));
                assert_eq!((near.r[k], near.f[k], near.w[k]), (e.3, e.4, e.5));
            }
            // Padded to whole groups of four with the last pair.
            let (n, last) = (near.len(), expect.last().unwrap());
            assert_eq!(near.j.len(), n.next_multiple_of(4));
            for k in n..near.j.len() {
                assert_eq!((near.j[k], near.d[k], near.r2[k]), (last.0, last.1, last.2));
                assert_eq!((near.f[k], near.w[k]), (last.4, last.5));
                let four = Near::four(&near.f, k - k % 4);
                assert_eq!(four[k % 4], last.4);
            }
        }
        near.gather::<3>(&grid, &kernel, &pos, [0.99, 0.2, 0.1], &list, keep);
        // Some of the neighbours are across the seam at x = 1.
        assert!(near.d.iter().any(|d| d[0] < -0.01));
    }
}
