//! Clusters of four fluid particles for the pair loop and the density
//! gradients: four fluid particles close together (consecutive in Morton
//! order), and the union of their neighbour lists, built with the lists.
//!
//! The pair loop takes a cluster's four particles as the four lanes and its
//! neighbours one at a time, each broadcast to every lane: a neighbour's
//! fields are read once for four particles, and each lane's sums stay in a
//! lane, so nothing is gathered into lanes or added lane after lane. A
//! lane's terms are those of its own pairs (the union's entries within its
//! support, the others masked), in index order; a particle's list is in
//! index order too wherever no separation wraps (its cells are visited in
//! increasing index), so a lane sums the very pairs of the particle's own
//! list in the same order, and every sum keeps its last bits. A group whose
//! lists are not in index order, or reach across the periodic seam, is not
//! a cluster: its particles keep the loop over their own lists.

use crate::geometry::Kind;
use crate::physics::kernel::Kernel;
use crate::physics::real::{F64x4, Real};
use rayon::prelude::*;

/// The clusters of one list build.
#[derive(Default)]
pub(super) struct Clusters {
    /// The four fluid particles of each cluster (consecutive in Morton
    /// order, not in the arrays' order).
    pub(super) members: Vec<[u32; 4]>,
    /// The union of the members' lists, in index order (CSR).
    start: Vec<u32>,
    nbr: Vec<u32>,
    /// Per particle: in a cluster.
    pub(super) clustered: Vec<bool>,
}

impl Clusters {
    /// Clusters from the lists `start`/`nbr` (each particle's neighbours
    /// within 2h + skin, CSR) of particles at `pos`; `period` is the
    /// periodic length along x, if any; `origin` and `dp` place the lattice
    /// the clusters are grouped on.
    pub(super) fn build(
        pos: &[[f64; 3]],
        kind: &[Kind],
        start: &[u32],
        nbr: &[u32],
        period: Option<f64>,
        origin: [f64; 3],
        dp: f64,
    ) -> Self {
        let list = |i: u32| &nbr[start[i as usize] as usize..start[i as usize + 1] as usize];
        // Four fluid particles close together make a cluster whose union
        // is little more than each one's list: the fluid in Morton order
        // (four consecutive in it are mostly a 2 × 2 block of the lattice).
        let mut fluid: Vec<(u64, u32)> = (0..pos.len() as u32)
            .filter(|&i| kind[i as usize] == Kind::Fluid)
            .map(|i| (morton(pos[i as usize], origin, dp), i))
            .collect();
        fluid.par_sort_unstable();
        let fluid: Vec<u32> = fluid.into_iter().map(|(_, i)| i).collect();
        let groups: Vec<[u32; 4]> = fluid
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect();
        let unions: Vec<Option<Vec<u32>>> = groups
            .par_iter()
            .map(|g| {
                for &i in g {
                    let l = list(i);
                    if !l.windows(2).all(|w| w[0] < w[1]) {
                        return None;
                    }
                    if let Some(p) = period {
                        let xi = pos[i as usize][0];
                        if l.iter().any(|&j| (xi - pos[j as usize][0]).abs() > 0.5 * p) {
                            return None;
                        }
                    }
                }
                let mut u: Vec<u32> = g.iter().flat_map(|&i| list(i).iter().copied()).collect();
                u.sort_unstable();
                u.dedup();
                Some(u)
            })
            .collect();
        let mut c = Clusters {
            clustered: vec![false; pos.len()],
            start: vec![0],
            ..Clusters::default()
        };
        for (g, u) in groups.into_iter().zip(unions) {
            if let Some(u) = u {
                for &i in &g {
                    c.clustered[i as usize] = true;
                }
                c.members.push(g);
                c.nbr.extend_from_slice(&u);
                c.start.push(c.nbr.len() as u32);
            }
        }
        c
    }

    /// Cluster k's neighbours: the union of its members' lists.
    #[inline]
    pub(super) fn list(&self, k: usize) -> &[u32] {
        &self.nbr[self.start[k] as usize..self.start[k + 1] as usize]
    }

    /// Entries of every cluster's list (benchmarks: the lanes the loop
    /// tests, four per entry).
    pub(super) fn entries(&self) -> usize {
        self.nbr.len()
    }
}

/// A cluster's neighbours with a pair in at least one lane, gathered
/// before any physics is done with them (as `near::Near` gathers one
/// particle's): the separations and r² of every union entry, kept without a
/// branch, then the roots and kernel factors in a loop of their own, off
/// the physics loop's critical path.
#[derive(Default)]
pub(super) struct Lanes {
    n: usize,
    pub(super) j: Vec<u32>,
    /// rᵢ − rⱼ per lane.
    pub(super) d: Vec<[F64x4; 3]>,
    pub(super) r2: Vec<F64x4>,
    /// The lanes the entry is a pair of: within the support, not itself.
    pub(super) mask: Vec<Mask>,
    /// ∇W = F d (`Kernel::grad_factor`'s value), 0 in the lanes outside
    /// `mask`.
    pub(super) f: Vec<F64x4>,
    /// W, 0 in the lanes outside `mask` (gathered where `weights` asks).
    pub(super) w: Vec<F64x4>,
}

impl Lanes {
    /// The entries of `list` that `keep` accepts with a pair in some lane
    /// of the cluster `m`, with D components in r².
    #[inline(always)]
    pub(super) fn gather<const D: usize>(
        &mut self,
        kernel: &Kernel,
        pos: &[[f64; 3]],
        m: [u32; 4],
        list: &[u32],
        weights: bool,
        keep: impl Fn(usize) -> bool,
    ) {
        let s = F64x4::splat;
        let xi = [0, 1, 2].map(|c| F64x4::from_fn(|l| pos[m[l] as usize][c]));
        let r2max = kernel.support() * kernel.support();
        let n = list.len();
        self.j.resize(n, 0);
        self.d.resize(n, [s(0.0); 3]);
        self.r2.resize(n, s(0.0));
        self.mask.resize(n, Mask([0; 4]));
        let (jo, dout, r2o, mo) = (
            &mut self.j[..n],
            &mut self.d[..n],
            &mut self.r2[..n],
            &mut self.mask[..n],
        );
        let mut k = 0;
        for &j in list {
            // Stored in any case and kept by advancing k: no branch on
            // `keep` (walls interleave with the fluid in the union).
            let kept = keep(j as usize);
            let xj = pos[j as usize];
            let d = [xi[0] - s(xj[0]), xi[1] - s(xj[1]), xi[2] - s(xj[2])];
            let mut r2 = s(0.0);
            for c in 0..D {
                r2 = r2 + d[c] * d[c];
            }
            let within = Mask::from_fn(|l| r2.0[l] < r2max);
            jo[k] = j;
            dout[k] = d;
            r2o[k] = r2;
            mo[k] = within.and(Mask::from_fn(|l| j != m[l]));
            k += usize::from(kept & !within.none());
        }
        self.n = k;
        let zero = s(0.0);
        self.f.clear();
        self.w.clear();
        for (&r2, &mask) in self.r2[..k].iter().zip(&self.mask[..k]) {
            let r = r2.sqrt();
            // 0 in a lane the entry is no pair of, and where r²'s rounding
            // puts q at 2 (as `grad_factor` gives): every term of a pair is
            // a product with F (or W), so such a lane adds zeros.
            let inside = mask.and(Mask::from_fn(|l| kernel.inside(r.0[l])));
            self.f
                .push(inside.select(kernel.grad_factor_inside(r), zero));
            if weights {
                self.w.push(inside.select(kernel.w_inside(r), zero));
            }
        }
    }

    /// The entries gathered.
    pub(super) fn len(&self) -> usize {
        self.n
    }
}

/// Which of a cluster's four lanes a neighbour is a pair of: all bits set
/// or none, per lane, so that choosing between two lanes is a bitwise
/// blend, not a branch.
#[derive(Clone, Copy)]
pub(super) struct Mask([u64; 4]);

impl Mask {
    #[inline(always)]
    pub(super) fn from_fn(f: impl Fn(usize) -> bool) -> Self {
        Mask(std::array::from_fn(|l| if f(l) { u64::MAX } else { 0 }))
    }

    #[inline(always)]
    pub(super) fn none(self) -> bool {
        (self.0[0] | self.0[1] | self.0[2] | self.0[3]) == 0
    }

    #[inline(always)]
    pub(super) fn and(self, o: Mask) -> Mask {
        Mask(std::array::from_fn(|l| self.0[l] & o.0[l]))
    }

    /// `t`'s lanes where set, +0 elsewhere.
    #[inline(always)]
    pub(super) fn keep(self, t: F64x4) -> F64x4 {
        F64x4::from_fn(|l| f64::from_bits(t.0[l].to_bits() & self.0[l]))
    }

    /// The lanes set, for the terms taken lane by lane.
    #[inline(always)]
    pub(super) fn lanes(self) -> impl Iterator<Item = usize> {
        (0..4).filter(move |&l| self.0[l] != 0)
    }

    /// `a`'s lanes where set, `b`'s elsewhere, bit for bit.
    #[inline(always)]
    pub(super) fn select(self, a: F64x4, b: F64x4) -> F64x4 {
        F64x4::from_fn(|l| {
            f64::from_bits((a.0[l].to_bits() & self.0[l]) | (b.0[l].to_bits() & !self.0[l]))
        })
    }
}

/// The Morton (Z-order) key of `p` on cells a quarter of the spacing `dp`
/// wide (one particle per cell, whatever the lattice's offset from
/// `origin`): 21 bits per axis, interleaved.
fn morton(p: [f64; 3], origin: [f64; 3], dp: f64) -> u64 {
    fn spread(v: u64) -> u64 {
        let mut x = v & 0x1f_ffff;
        x = (x | x << 32) & 0x1f_0000_0000_ffff;
        x = (x | x << 16) & 0x1f_0000_ff00_00ff;
        x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
        x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
        (x | x << 2) & 0x1249_2492_4924_9249
    }
    let cell = |c: usize| ((p[c] - origin[c]) / dp * 4.0).max(0.0) as u64;
    spread(cell(0)) | spread(cell(1)) << 1 | spread(cell(2)) << 2
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Nine fluid particles and a wall: two clusters of four close
    /// together, the ninth left to its own list; a group with a list out of
    /// index order, or one reaching across the periodic seam, is no cluster.
    #[test]
    fn groups_close_fluid_and_unites_their_lists_in_index_order() {
        let dp = 1.0;
        // A 3 × 3 block of fluid on the lattice (Morton order groups the
        // 2 × 2 blocks), and a wall particle at index 4.
        let mut pos = Vec::new();
        let mut kind = Vec::new();
        for k in 0..10 {
            if k == 4 {
                pos.push([0.5, -1.0, 0.5]);
                kind.push(Kind::Wall);
            } else {
                let f = if k > 4 { k - 1 } else { k };
                pos.push([0.5 + (f % 3) as f64, 0.5 + (f / 3) as f64, 0.5]);
                kind.push(Kind::Fluid);
            }
        }
        // Each particle's list: every other particle, in index order.
        let lists: Vec<Vec<u32>> = (0..10u32)
            .map(|i| (0..10u32).filter(|&j| j != i).collect())
            .collect();
        let csr = |lists: &[Vec<u32>]| {
            let mut start = vec![0u32];
            let mut nbr = Vec::new();
            for l in lists {
                nbr.extend_from_slice(l);
                start.push(nbr.len() as u32);
            }
            (start, nbr)
        };
        let (start, nbr) = csr(&lists);
        let c = Clusters::build(&pos, &kind, &start, &nbr, None, [0.0; 3], dp);
        assert_eq!(c.members.len(), 2);
        // The first cluster is the 2 × 2 block at the origin: fluid 0, 1, 3,
        // 4 (indices 0, 1, 3, 5), whatever their order in the arrays.
        let mut first = c.members[0];
        first.sort_unstable();
        assert_eq!(first, [0, 1, 3, 5]);
        for (k, m) in c.members.iter().enumerate() {
            let mut union: Vec<u32> = m.iter().flat_map(|&i| lists[i as usize].clone()).collect();
            union.sort_unstable();
            union.dedup();
            assert_eq!(c.list(k), &union[..]);
        }
        assert_eq!(c.clustered.iter().filter(|&&x| x).count(), 8);
        assert!(!c.clustered[4], "the wall");
        // A list out of index order: its group keeps its own lists.
        let mut shuffled = lists.clone();
        shuffled[0].swap(0, 1);
        let (start, nbr) = csr(&shuffled);
        let c = Clusters::build(&pos, &kind, &start, &nbr, None, [0.0; 3], dp);
        assert_eq!(c.members.len(), 1);
        assert!(!c.clustered[0] && !c.clustered[1]);
        // Along a periodic x of length 3 every particle's list reaches
        // across the seam (|dx| = 2 > 1.5): no cluster.
        let (start, nbr) = csr(&lists);
        let c = Clusters::build(&pos, &kind, &start, &nbr, Some(3.0), [0.0; 3], dp);
        assert!(c.members.is_empty() && c.entries() == 0);
    }
}
