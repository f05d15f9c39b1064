//! The pair loop on the CPU (the GPU's `interaction` stage): each
//! particle's continuity and momentum over its neighbours, one named
//! physics term per pair contribution, and the removal of the shift's mean
//! streamwise part (the GPU's `slab_sum` and `slab_remove`).
//!
//! A fluid particle's wall neighbours are summed in the same loop as its
//! fluid neighbours, in the cell-sorted order: a separate wall loop would
//! change the order of the sums, so the results' last bits. A DBC wall
//! particle's own density rate is its own function.

use super::buffers::is_buffer;
use super::near::Near;
use super::{CpuBackend, Limits};
use crate::case::{PressureGradient, ViscosityModel, WallModel};
use crate::engine::grid::Grid;
use crate::geometry::Kind;
use crate::physics::{continuity, diffusion, momentum, shifting, viscosity};
use rayon::prelude::*;

/// What a neighbour contributes, gathered once per evaluation.
#[derive(Clone, Copy)]
struct Props {
    v: [f64; 3],
    /// The velocity the viscous term sees: a no-slip wall's ghost velocity.
    vv: [f64; 3],
    rho: f64,
    inv_rho: f64,
    vol: f64,
    p: f64,
    m: f64,
    drho: f64,
    /// Renormalised density gradient (fluid, with density diffusion on).
    grad: [f64; 3],
    wall: bool,
    buffer: bool,
}

/// Everything the pair loop reads.
struct Interaction<'a> {
    grid: &'a Grid,
    nbr_start: &'a [u32],
    nbr: &'a [u32],
    active_wall: &'a [bool],
    pos: &'a [[f64; 3]],
    props: &'a [Props],
    kernel: crate::physics::kernel::Kernel,
    nu: f64,
    eta2: f64,
    g: [f64; 3],
    /// δ·h·c0 of the density diffusion (0 = off).
    dhc: f64,
    c0: f64,
    viscous: ViscosityModel,
    pressure: PressureGradient,
    noslip: bool,
    /// Background pressure of the transport velocity (0 = off).
    pb: f64,
}

impl Interaction<'_> {
    /// The neighbours of particle i, in sorted order.
    #[inline]
    fn list(&self, i: usize) -> &[u32] {
        &self.nbr[self.nbr_start[i] as usize..self.nbr_start[i + 1] as usize]
    }

    /// The rates of particle i: a fluid particle's continuity and momentum,
    /// an active DBC wall particle's density rate; nothing for a buffer
    /// particle or another wall particle. D is the dimension, so the 2D loop
    /// does no z arithmetic.
    #[inline]
    fn particle<const D: usize>(
        &self,
        i: usize,
        near: &mut Near,
        acc_i: &mut [f64; 3],
        ddrho_i: &mut f64,
        shift_i: &mut [f64; 3],
        sum_i: &mut f64,
    ) -> Limits {
        let pi = &self.props[i];
        *shift_i = [0.0; 3];
        *sum_i = 0.0;
        if pi.buffer || (pi.wall && (self.noslip || !self.active_wall[i])) {
            *acc_i = [0.0; 3];
            *ddrho_i = 0.0;
            return Limits::default();
        }
        if pi.wall {
            *acc_i = [0.0; 3];
            *ddrho_i = self.wall_density_rate::<D>(i, near);
            return Limits::default();
        }
        self.fluid::<D>(i, near, acc_i, ddrho_i, shift_i, sum_i)
    }

    /// A DBC wall particle's density rate: continuity over its non-wall
    /// neighbours (wall–wall pairs do nothing: walls are at rest), no
    /// diffusion term.
    #[inline]
    fn wall_density_rate<const D: usize>(&self, i: usize, near: &mut Near) -> f64 {
        let pi = &self.props[i];
        let props = self.props;
        near.gather::<D>(
            self.grid,
            &self.kernel,
            self.pos,
            self.pos[i],
            self.list(i),
            |j| !props[j].wall,
        );
        near.grad_factors(&self.kernel);
        let mut dr = 0.0f64;
        for k in 0..near.len() {
            let (d, f) = (near.d[k], near.f[k]);
            let pj = &props[near.j[k] as usize];
            // The prescribed wall velocity (0) in continuity.
            let mut vij_d = 0.0;
            for c in 0..D {
                vij_d += (pi.v[c] - pj.v[c]) * d[c];
            }
            dr += continuity::rate(pj.vol, vij_d * f);
        }
        density_rate(pi.rho, dr, 0.0)
    }

    /// Continuity and momentum for fluid particle i over its neighbours
    /// (fluid, wall and buffer ones alike, in sorted order), with the
    /// transport-velocity shift and the summation density Σⱼ mⱼWᵢⱼ when
    /// shifting is on.
    #[inline]
    fn fluid<const D: usize>(
        &self,
        i: usize,
        near: &mut Near,
        acc_i: &mut [f64; 3],
        ddrho_i: &mut f64,
        shift_i: &mut [f64; 3],
        sum_i: &mut f64,
    ) -> Limits {
        let pi = &self.props[i];
        let kernel = self.kernel;
        let h = kernel.h;
        near.gather::<D>(
            self.grid,
            &kernel,
            self.pos,
            self.pos[i],
            self.list(i),
            |_| true,
        );
        near.grad_factors(&kernel);
        if self.pb > 0.0 {
            near.weights(&kernel);
        }
        let mut a = [0.0f64; 3];
        let mut visc = [0.0f64; 3];
        let mut lap_norm = 0.0f64;
        // Only the tensor form accumulates its moments (the default's pair
        // loop zeroes none of them).
        let mut moments = (self.viscous == ViscosityModel::LaminarTensor)
            .then(viscosity::LaplacianMoments::default);
        // `pressure corrected`: the pressure term summed apart with its
        // second moment, to be corrected after the loop.
        let mut pressure = (self.pressure == PressureGradient::Corrected)
            .then(|| (momentum::GradientMoments::default(), [0.0f64; 3]));
        let mut dr = 0.0f64;
        let mut diff = 0.0f64;
        let mut mu_max = 0.0f64;
        let mut sh = [0.0f64; 3];
        let mut mw = 0.0f64;
        let p_over_i = pi.p * pi.inv_rho;
        for k in 0..near.len() {
            let (d, r2, f) = (near.d[k], near.r2[k], near.f[k]);
            let pj = &self.props[near.j[k] as usize];
            // The prescribed wall velocity (0) in continuity.
            let mut vij_d = 0.0;
            for c in 0..D {
                vij_d += (pi.v[c] - pj.v[c]) * d[c];
            }
            dr += continuity::rate(pj.vol, vij_d * f);
            if self.pb > 0.0 {
                let ws = shifting::pair(pi.vol, pj.vol, f);
                for c in 0..D {
                    sh[c] += ws * d[c];
                }
                mw += pj.m * near.w[k];
            }
            let r2e = r2 + self.eta2;
            let rho_sum = pi.rho + pj.rho;
            let inv_den = 1.0 / (rho_sum * r2e);
            let inv_r2e = inv_den * rho_sum;
            // Fluid–fluid pairs only: walls and buffers hold extrapolated
            // densities that the fluid's term must not leak into.
            if self.dhc > 0.0 && !pj.wall && !pj.buffer {
                let psi = diffusion::psi(pi.drho - pj.drho, pi.grad, pj.grad, d);
                diff += diffusion::rate(self.dhc, psi, f * r2, r2e, pj.vol);
            }
            let sp = momentum::pressure_split(
                pj.m,
                p_over_i,
                pj.p * pj.inv_rho,
                pi.inv_rho,
                pj.inv_rho,
                f,
            );
            // The pressure term of the sums below: all of it, or none where
            // it is summed apart.
            let sp = match pressure.as_mut() {
                Some((m, ap)) => {
                    m.add::<D>(pj.vol, f, d);
                    for c in 0..D {
                        ap[c] += sp * d[c];
                    }
                    0.0
                }
                None => sp,
            };
            let mut vv = [0.0f64; 3];
            let mut vv_d = 0.0;
            for c in 0..D {
                vv[c] = pi.v[c] - pj.vv[c];
                vv_d += vv[c] * d[c];
            }
            match self.viscous {
                ViscosityModel::Laminar | ViscosityModel::LaminarTensor => {
                    let k = viscosity::laminar(pj.m, self.nu, f * r2, inv_den);
                    let ln = viscosity::laplacian_norm(pj.vol, f, r2, inv_r2e);
                    lap_norm += ln;
                    if let Some(m) = moments.as_mut() {
                        m.add::<D>(ln, d, r2, k, vv);
                    }
                    for c in 0..D {
                        a[c] += sp * d[c];
                        visc[c] += k * vv[c];
                    }
                }
                ViscosityModel::Artificial { alpha } => {
                    let sv = viscosity::artificial(
                        pj.m, alpha, self.c0, h, vv_d, r2e, pi.rho, pj.rho, f,
                    );
                    for c in 0..D {
                        a[c] += (sp + sv) * d[c];
                    }
                }
            }
            mu_max = mu_max.max((h * vv_d * inv_r2e).abs());
        }
        *ddrho_i = density_rate(pi.rho, dr, diff);
        // The tensor form where its moments are well conditioned, else
        // (a particle with few neighbours) the trace's.
        let scale = viscosity::renormalisation(lap_norm, D);
        let fixed = moments.and_then(|m| m.finish(D));
        if let Some((m, ap)) = pressure {
            // The plain sum where the moment is ill-conditioned.
            let ap = m.correct(ap, D).unwrap_or(ap);
            for c in 0..D {
                a[c] += ap[c];
            }
        }
        for c in 0..3 {
            a[c] += self.g[c] + fixed.map_or(visc[c] * scale, |v| v[c]);
        }
        *acc_i = a;
        if self.pb > 0.0 {
            *shift_i = shifting::acceleration(self.pb, pi.m, sh);
            *sum_i = mw;
        }
        Limits {
            force: (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt(),
            mu: mu_max,
        }
    }
}

/// dρᵢ/dt = ρᵢ Σⱼ (mⱼ/ρⱼ) vᵢⱼ·∇ᵢWᵢⱼ + the diffusion term: `continuity` is
/// the sum, `diffusion` the term's sum (0 at a wall).
#[inline]
fn density_rate(rho: f64, continuity: f64, diffusion: f64) -> f64 {
    rho * continuity + diffusion
}

impl CpuBackend {
    /// Continuity and momentum for every particle, with the per-particle
    /// quantities every neighbour needs gathered once (one division each,
    /// not per pair); `grad_drho` from `gradients`. Returns the time-step
    /// limits.
    pub(super) fn interaction(&mut self, grad_drho: &[[f64; 3]]) -> Limits {
        let prm = &self.params;
        let eos = prm.eos;
        let noslip = prm.wall == WallModel::NoSlip;
        let s = &self.state;
        let props: Vec<Props> = self.pool.install(|| {
            (0..s.len())
                .into_par_iter()
                .map(|j| {
                    let rho = eos.rho0 + s.drho[j];
                    let wall = s.kind[j] == Kind::Wall;
                    Props {
                        v: s.vel[j],
                        vv: if wall && noslip {
                            self.wall_v[j]
                        } else {
                            s.vel[j]
                        },
                        rho,
                        inv_rho: 1.0 / rho,
                        vol: s.mass[j] / rho,
                        p: s.pressure[j],
                        m: s.mass[j],
                        drho: s.drho[j],
                        grad: grad_drho.get(j).copied().unwrap_or([0.0; 3]),
                        wall,
                        buffer: is_buffer(s.kind[j]),
                    }
                })
                .collect()
        });
        let cx = Interaction {
            grid: &self.grid,
            nbr_start: &self.nbr_start,
            nbr: &self.nbr,
            active_wall: &self.active_wall,
            pos: &s.pos,
            props: &props,
            kernel: prm.kernel,
            nu: prm.nu,
            eta2: prm.eta2,
            g: prm.g,
            dhc: prm.delta * prm.kernel.h * eos.c0,
            c0: eos.c0,
            viscous: prm.viscosity,
            pressure: prm.pressure,
            noslip,
            pb: prm.background_pressure(),
        };
        let acc = &mut self.acc;
        let ddrho = &mut self.ddrho;
        let shift = &mut self.shift;
        let wsum = &mut self.wsum;
        let dim = prm.dim;
        self.pool.install(|| {
            acc.par_iter_mut()
                .zip(ddrho.par_iter_mut())
                .zip(shift.par_iter_mut())
                .zip(wsum.par_iter_mut())
                .enumerate()
                .map_init(
                    Near::default,
                    |near, (i, (((acc_i, ddrho_i), shift_i), sum_i))| {
                        if dim == 2 {
                            cx.particle::<2>(i, near, acc_i, ddrho_i, shift_i, sum_i)
                        } else {
                            cx.particle::<3>(i, near, acc_i, ddrho_i, shift_i, sum_i)
                        }
                    },
                )
                .reduce(Limits::default, |x, y| Limits {
                    force: x.force.max(y.force),
                    mu: x.mu.max(y.mu),
                })
        })
    }

    /// Shifting on: remove the shift's mass-weighted mean streamwise part
    /// per slab along x.
    pub(super) fn slab_remove(&mut self) {
        if let Some(sl) = &self.slabs {
            let s = &self.state;
            let shift = &mut self.shift;
            self.pool.install(|| {
                sl.remove_mean(
                    |i| s.kind[i] == Kind::Fluid,
                    |i| s.pos[i][0],
                    &s.mass,
                    shift,
                )
            });
        }
    }
}
