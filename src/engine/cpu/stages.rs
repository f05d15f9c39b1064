//! The stages of a rate evaluation before the pair loop, named as the GPU
//! backend's entry points: `eos`, `buffer_fits`, `wall_fits`, `gradients`.

use super::buffers::{is_buffer, plane_mirror};
use super::clusters::Lanes;
use super::near::Near;
use super::{CpuBackend, CHUNK};
use crate::case::WallModel;
use crate::engine::grid::Grid;
use crate::geometry::Kind;
use crate::physics::boundary::MirrorFit;
use crate::physics::diffusion;
use crate::physics::kernel::Kernel;
use crate::physics::real::{F64x4, Real};
use rayon::prelude::*;

/// What a fit at a mirror point reads: the particles' state and the kernel.
struct FitSource<'a> {
    grid: &'a Grid,
    kernel: Kernel,
    pos: &'a [[f64; 3]],
    /// Each particle's volume m/ρ, once per evaluation (not per pair).
    vol: Vec<f64>,
    /// Each particle's (p, u, v, w), packed once per evaluation: one load
    /// per neighbour in the fit's sums.
    fields: Vec<F64x4>,
    kind: &'a [Kind],
    /// The CPU has AVX2: the fit's sums run their AVX build.
    #[cfg(target_arch = "x86_64")]
    avx2: bool,
}

impl FitSource<'_> {
    /// The kernel-weighted sums, at mirror point m, of the particles of
    /// `list` within the kernel's support (fluid only, if `fluid_only`), in
    /// the list's order: compiled for AVX where the CPU has it (the same
    /// operations, so the same bits).
    fn fit(&self, near: &mut Near, m: [f64; 3], list: &[u32], fluid_only: bool) -> MirrorFit {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU reports AVX2.
            return unsafe { self.fit_avx2(near, m, list, fluid_only) };
        }
        self.fit_sums(near, m, list, fluid_only)
    }

    /// `fit_sums` compiled with AVX2 (no FMA: the same roundings).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn fit_avx2(&self, near: &mut Near, m: [f64; 3], list: &[u32], fluid_only: bool) -> MirrorFit {
        self.fit_sums(near, m, list, fluid_only)
    }

    /// `fit`'s sums, inlined into both builds.
    #[inline(always)]
    fn fit_sums(&self, near: &mut Near, m: [f64; 3], list: &[u32], fluid_only: bool) -> MirrorFit {
        let kind = self.kind;
        near.gather::<3>(self.grid, &self.kernel, self.pos, m, list, |f| {
            !fluid_only || kind[f] == Kind::Fluid
        });
        near.weights(&self.kernel);
        let mut fit = MirrorFit::default();
        let n = near.len();
        let pairs = near.j[..n].iter().zip(&near.d[..n]).zip(&near.w[..n]);
        for ((&f, d), &w) in pairs {
            let f = f as usize;
            // The gathered separation m − r_f as it is: negated here, the
            // compiler folded the negations into subtractions blended with
            // the row's first lane (the fits counted a fifth more
            // instructions).
            fit.add_fields(w * self.vol[f], *d, self.fields[f]);
        }
        fit
    }
}

impl CpuBackend {
    /// Pressure from the EOS: fluid, and walls under DBC (a no-slip wall's
    /// comes from `wall_fits`, a buffer's from `buffer_fits`).
    pub(super) fn eos(&mut self) {
        let eos = self.params.eos;
        let noslip = self.params.wall == WallModel::NoSlip;
        let s = &mut self.state;
        self.pool.install(|| {
            s.pressure
                .par_iter_mut()
                .zip(s.drho.par_iter())
                .zip(s.kind.par_iter())
                .for_each(|((p, &d), &k)| {
                    if k == Kind::Fluid || (k == Kind::Wall && !noslip) {
                        *p = eos.pressure(d);
                    }
                });
        });
    }

    /// The mirror-point fit of the particles' state, for `buffer_fits` and
    /// `wall_fits`.
    fn fit_source(&self) -> FitSource<'_> {
        let kernel = self.params.kernel;
        let rho0 = self.params.eos.rho0;
        let s = &self.state;
        let vol = self.pool.install(|| {
            s.mass
                .par_iter()
                .zip(s.drho.par_iter())
                .map(|(&m, &d)| m / (rho0 + d))
                .collect()
        });
        let fields = self.pool.install(|| {
            s.pressure
                .par_iter()
                .zip(s.vel.par_iter())
                .map(|(&p, v)| F64x4([p, v[0], v[1], v[2]]))
                .collect()
        });
        FitSource {
            grid: &self.grid,
            kernel,
            pos: &s.pos,
            vol,
            fields,
            kind: &s.kind,
            #[cfg(target_arch = "x86_64")]
            avx2: super::use_avx2(),
        }
    }

    /// Buffers: the inlet imposes the velocity and continues the fluid's
    /// pressure field linearly (fitted at its mirror point across the
    /// plane), so the fluid next to the plane feels the full pressure
    /// gradient (zero gradient halved it there; the density spike at the
    /// wall corners was 0.58% of ρ0 with it, 0.54% linear); the outlet
    /// imposes the pressure and takes the kernel-weighted mean velocity of
    /// the fluid around its mirror point (a linear fit there overshot at the
    /// wall corners, the outlet particles next to the wall ran backwards
    /// into the fluid and a run blew up at t = 0.78 s).
    pub(super) fn buffer_fits(&mut self) {
        let Some(buf) = &self.buffers else {
            return;
        };
        let dim = self.params.dim;
        let source = self.fit_source();
        let (grid, pos, kind) = (source.grid, source.pos, source.kind);
        let (mstart, mlist) = (&self.mirror_start, &self.mirror_nbr);
        let ids = indices_where(pos.len(), |b| is_buffer(kind[b]));
        let out = self.pool.install(|| {
            in_chunks(&ids, |near, b| {
                let inlet = kind[b] == Kind::InletBuffer;
                let m = plane_mirror(pos[b], if inlet { buf.inlet_x } else { buf.outlet_x });
                let list = &mlist[mstart[b] as usize..mstart[b + 1] as usize];
                let fit = source.fit(near, m, list, true);
                // The fluid's pressure field continued linearly to the buffer particle.
                let off = grid.separation(pos[b], m);
                if inlet {
                    (fit.finish(dim, off).0, [buf.velocity, 0.0, 0.0])
                } else {
                    (buf.pressure, fit.mean_velocity())
                }
            })
        });
        let eos = self.params.eos;
        let s = &mut self.state;
        for (b, (p, v)) in out {
            s.pressure[b] = p;
            s.drho[b] = eos.drho(p);
            s.vel[b] = v;
        }
    }

    /// No-slip walls: pressure and velocity extrapolated from the fluid
    /// (and buffers) around each active wall particle's mirror point.
    pub(super) fn wall_fits(&mut self) {
        if self.params.wall != WallModel::NoSlip {
            return;
        }
        let dim = self.params.dim;
        let source = self.fit_source();
        let (grid, pos) = (source.grid, source.pos);
        let mirror = &self.mirror;
        let (mstart, mlist) = (&self.mirror_start, &self.mirror_nbr);
        let active = &self.active_wall;
        let ids = indices_where(pos.len(), |w| active[w]);
        let wall = self.pool.install(|| {
            in_chunks(&ids, |near, w| {
                let m = mirror[w];
                let list = &mlist[mstart[w] as usize..mstart[w + 1] as usize];
                let fit = source.fit(near, m, list, false);
                fit.finish(dim, grid.separation(pos[w], m))
            })
        });
        let eos = self.params.eos;
        let s = &mut self.state;
        for (w, (p, v)) in wall {
            s.pressure[w] = p;
            s.drho[w] = eos.drho(p);
            self.wall_v[w] = v;
        }
    }

    /// Renormalised density gradients for the diffusion term (fluid over
    /// fluid), by particle; empty when the diffusion term is off.
    pub(super) fn gradients(&self) -> Vec<[f64; 3]> {
        let prm = &self.params;
        if prm.delta > 0.0 {
            self.density_gradients()
        } else {
            Vec::new()
        }
    }

    /// `gradients`, with the diffusion term on.
    fn density_gradients(&self) -> Vec<[f64; 3]> {
        if self.params.dim == 2 {
            self.density_gradients_in::<2>()
        } else {
            self.density_gradients_in::<3>()
        }
    }

    /// `density_gradients` in D dimensions: the sums over D components only
    /// (in 2D the third's terms are zeros, which the 2 × 2 solve never read).
    fn density_gradients_in<const D: usize>(&self) -> Vec<[f64; 3]> {
        let prm = &self.params;
        let s = &self.state;
        let rho0 = prm.eos.rho0;
        let (drho, mass, kind) = (&s.drho, &s.mass, &s.kind);
        let clusters = &self.clusters;
        let use_clusters = super::use_clusters();
        self.pool.install(|| {
            // Each neighbour's volume once, not once per pair (a division).
            let vol: Vec<f64> = mass
                .par_iter()
                .zip(drho.par_iter())
                .map(|(&m, &d)| m / (rho0 + d))
                .collect();
            let src = GradientSource {
                grid: &self.grid,
                kernel: prm.kernel,
                pos: &s.pos,
                drho,
                kind,
                vol: &vol,
                start: &self.nbr_start,
                list: &self.nbr,
                #[cfg(target_arch = "x86_64")]
                avx2: super::use_avx2(),
            };
            // The clusters' particles four lanes at a time, the rest below.
            let n_lanes = if use_clusters {
                clusters.members.len()
            } else {
                0
            };
            let mut lanes = vec![[[0.0; 3]; 4]; n_lanes];
            lanes.par_chunks_mut(CHUNK).enumerate().for_each_init(
                Lanes::default,
                |ln, (c, out)| {
                    for (k, out) in out.iter_mut().enumerate() {
                        let k = c * CHUNK + k;
                        *out = src.cluster::<D>(ln, clusters.members[k], clusters.list(k));
                    }
                },
            );
            let mut out = vec![[0.0; 3]; s.len()];
            out.par_chunks_mut(CHUNK)
                .enumerate()
                .for_each_init(Near::default, |near, (c, out)| {
                    for (k, out) in out.iter_mut().enumerate() {
                        let i = c * CHUNK + k;
                        if kind[i] == Kind::Fluid && !(use_clusters && clusters.clustered[i]) {
                            *out = src.particle::<D>(near, i);
                        }
                    }
                });
            for (m, g) in clusters.members.iter().zip(&lanes) {
                for (l, &i) in m.iter().enumerate() {
                    // A member no longer fluid keeps its 0.
                    if kind[i as usize] == Kind::Fluid {
                        out[i as usize] = g[l];
                    }
                }
            }
            out
        })
    }
}

/// The indices below `n` that `pick` takes, in increasing order.
fn indices_where(n: usize, pick: impl Fn(usize) -> bool) -> Vec<u32> {
    (0..n as u32).filter(|&i| pick(i as usize)).collect()
}

/// `f` for each of `ids` in parallel, in chunks of `CHUNK` sharing one
/// `Near`; the results paired with their index, in `ids`' order.
fn in_chunks<'a, T: Send + 'a>(
    ids: &'a [u32],
    f: impl Fn(&mut Near, usize) -> T + Sync,
) -> impl Iterator<Item = (usize, T)> + 'a {
    let parts: Vec<Vec<T>> = ids
        .par_chunks(CHUNK)
        .map_init(Near::default, |near, ch| {
            ch.iter().map(|&i| f(near, i as usize)).collect()
        })
        .collect();
    ids.iter()
        .map(|&i| i as usize)
        .zip(parts.into_iter().flatten())
}

/// What the density gradients read.
struct GradientSource<'a> {
    grid: &'a Grid,
    kernel: Kernel,
    pos: &'a [[f64; 3]],
    drho: &'a [f64],
    kind: &'a [Kind],
    vol: &'a [f64],
    start: &'a [u32],
    list: &'a [u32],
    /// The CPU has AVX2: the clusters' sums run their AVX build.
    #[cfg(target_arch = "x86_64")]
    avx2: bool,
}

impl GradientSource<'_> {
    /// Fluid particle i's gradient over its own list's fluid neighbours.
    fn particle<const D: usize>(&self, near: &mut Near, i: usize) -> [f64; 3] {
        let (kernel, pos, drho, kind, vol) =
            (&self.kernel, self.pos, self.drho, self.kind, self.vol);
        let list = &self.list[self.start[i] as usize..self.start[i + 1] as usize];
        near.gather::<D>(self.grid, kernel, pos, pos[i], list, |j| {
            kind[j] == Kind::Fluid
        });
        near.grad_factors(kernel);
        let mut g = diffusion::GradientSum::default();
        for k in 0..near.len() {
            let (j, d, f) = (near.j[k] as usize, near.d[k], near.f[k]);
            g.add::<D>([f * d[0], f * d[1], f * d[2]], d, drho[j] - drho[i], vol[j]);
        }
        g.finish(D)
    }

    /// The gradients of a cluster's four particles: the AVX2 build where
    /// the CPU has it.
    fn cluster<const D: usize>(&self, ln: &mut Lanes, m: [u32; 4], list: &[u32]) -> [[f64; 3]; 4] {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU reports AVX2.
            return unsafe { self.cluster_avx2::<D>(ln, m, list) };
        }
        self.cluster_sums::<D>(ln, m, list)
    }

    /// `cluster_sums` compiled with AVX2 (no FMA: the same roundings).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn cluster_avx2<const D: usize>(
        &self,
        ln: &mut Lanes,
        m: [u32; 4],
        list: &[u32],
    ) -> [[f64; 3]; 4] {
        self.cluster_sums::<D>(ln, m, list)
    }

    /// The gradients of a cluster's four particles (module `clusters`),
    /// each lane summing its own fluid neighbours in its own list's order
    /// by the operations the one-particle loop does: the same bits.
    #[inline(always)]
    fn cluster_sums<const D: usize>(
        &self,
        ln: &mut Lanes,
        m: [u32; 4],
        list: &[u32],
    ) -> [[f64; 3]; 4] {
        let s = F64x4::splat;
        let (pos, drho, kind, vol) = (self.pos, self.drho, self.kind, self.vol);
        let drho_i = F64x4::from_fn(|l| drho[m[l] as usize]);
        ln.gather::<D>(&self.kernel, pos, m, list, false, |j| {
            kind[j] == Kind::Fluid
        });
        let mut g = diffusion::GradientSum::<F64x4>::default();
        let n = ln.len();
        let entries = || ln.j[..n].iter().zip(&ln.d[..n]).zip(&ln.f[..n]);
        // In 3D two passes over the entries, six of the twelve packed sums
        // in each: with all twelve live the compiler spilled them and
        // shuffled the lanes (a third of a 3D expansion's step in one
        // build). In 2D the six sums fit one pass (in two, one build packed
        // them across the matrix instead of the lanes).
        let first = if D == 2 { 2 } else { 1 };
        for ((&j, d), &f) in entries() {
            // A lane the entry is no pair of has F = 0 and adds zeros.
            let (j, grad) = (j as usize, [f * d[0], f * d[1], f * d[2]]);
            g.add_g::<D>(grad, s(drho[j]) - drho_i, s(vol[j]));
            for a in 0..first {
                g.add_m_row::<D>(a, grad[a], *d, s(vol[j]));
            }
        }
        if first < D {
            for ((&j, d), &f) in entries() {
                for a in first..D {
                    g.add_m_row::<D>(a, f * d[a], *d, s(vol[j as usize]));
                }
            }
        }
        std::array::from_fn(|l| g.lane(l).finish(D))
    }
}
