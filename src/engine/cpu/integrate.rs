//! Time integration on the CPU: the time step from the rates' limits, the
//! symplectic and Verlet steps (the GPU's `predict`, `correct` and
//! `verlet`), the density relaxation of the transport velocity, and the
//! blow-up check a step is undone by.

use super::buffers::is_buffer;
use super::{CpuBackend, Limits};
use crate::case::{Integrator, WallModel};
use crate::engine::{first_failure, Failure, Params, State};
use crate::geometry::Kind;
use crate::physics::{shifting, timestep};
use rayon::prelude::*;

/// One step's relaxation of the fluid densities toward the summation
/// density of the last evaluation, before the step is checked.
struct Relaxation<'a> {
    on: bool,
    a: f64,
    rho0: f64,
    lattice: f64,
    wsum: &'a [f64],
}

impl<'a> Relaxation<'a> {
    fn new(p: &Params, wsum: &'a [f64], dt: f64) -> Self {
        Relaxation {
            on: p.shifting,
            a: shifting::rate(dt, p.eos.c0, p.h()),
            rho0: p.rho0(),
            lattice: p.lattice_sum,
            wsum,
        }
    }

    fn apply(&self, pool: &rayon::ThreadPool, s: &mut State) {
        if !self.on {
            return;
        }
        pool.install(|| {
            s.drho
                .par_iter_mut()
                .zip(s.kind.par_iter())
                .zip(self.wsum.par_iter())
                .for_each(|((d, &k), &mw)| {
                    if k == Kind::Fluid {
                        *d = shifting::relax(*d, mw, self.lattice, self.rho0, self.a);
                    }
                });
        });
    }
}

impl CpuBackend {
    fn dt(&self, lim: Limits) -> f64 {
        let p = &self.params;
        let verlet = match p.integrator {
            Integrator::Verlet { full_step_every } => Some(full_step_every),
            Integrator::Symplectic => None,
        };
        let visc = timestep::viscous_limit(p.h(), p.nu, verlet);
        timestep::dt(p.cfl, p.h(), p.eos.c0, visc, lim.force, lim.mu)
    }

    /// The first (lowest id) particle that is no longer physical, if any.
    fn check(&self) -> Option<Failure> {
        self.pool
            .install(|| first_failure(&self.state, &self.params, &self.domain))
    }

    /// A symplectic step (predictor–corrector, two rate evaluations);
    /// undone when the check finds a blow-up.
    pub(super) fn symplectic(&mut self) -> Result<f64, Failure> {
        let lim = self.rates();
        let dt = self.dt(lim);
        self.pos0.clone_from(&self.state.pos);
        self.vel0.clone_from(&self.state.vel);
        self.drho0.clone_from(&self.state.drho);
        self.predict(dt);
        // Corrector with the rates at n + ½.
        self.rates();
        let vmax = self.correct(dt);
        let (time0, moved0) = (self.state.time, self.moved);
        self.moved += vmax * dt;
        self.state.time += dt;
        self.state.step += 1;
        Relaxation::new(&self.params, &self.wsum, dt).apply(&self.pool, &mut self.state);
        if let Some(f) = self.check() {
            std::mem::swap(&mut self.state.pos, &mut self.pos0);
            std::mem::swap(&mut self.state.vel, &mut self.vel0);
            std::mem::swap(&mut self.state.drho, &mut self.drho0);
            // The exact time of the last good state (t + dt − dt need not be t).
            self.state.time = time0;
            self.moved = moved0;
            self.state.step -= 1;
            return Err(f);
        }
        Ok(dt)
    }

    /// Predictor: half a step with the rates at n.
    fn predict(&mut self, dt: f64) {
        let dbc = self.params.wall == WallModel::Dbc;
        let half = 0.5 * dt;
        let s = &mut self.state;
        let (acc, ddrho) = (&self.acc, &self.ddrho);
        self.pool.install(|| {
            s.pos
                .par_iter_mut()
                .zip(s.vel.par_iter_mut())
                .zip(s.drho.par_iter_mut())
                .zip(s.kind.par_iter())
                .enumerate()
                .for_each(|(i, (((p, v), d), &k))| {
                    if k == Kind::Wall {
                        if dbc {
                            *d += half * ddrho[i];
                        }
                        return;
                    }
                    if is_buffer(k) {
                        // Prescribed motion; density set by the extrapolation.
                        for c in 0..3 {
                            p[c] += half * v[c];
                        }
                        return;
                    }
                    *d += half * ddrho[i];
                    for c in 0..3 {
                        p[c] += half * v[c];
                        v[c] += half * acc[i][c];
                    }
                });
        });
    }

    /// Corrector: the full step from the start-of-step state with the rates
    /// at n + ½. Returns a bound on the particles' speed over the step.
    fn correct(&mut self, dt: f64) -> f64 {
        let dbc = self.params.wall == WallModel::Dbc;
        let half = 0.5 * dt;
        let rho0 = self.params.rho0();
        let s = &mut self.state;
        let (acc, ddrho, vel0, drho0, shift) =
            (&self.acc, &self.ddrho, &self.vel0, &self.drho0, &self.shift);
        self.pool.install(|| {
            s.pos
                .par_iter_mut()
                .zip(s.vel.par_iter_mut())
                .zip(s.drho.par_iter_mut())
                .zip(s.kind.par_iter())
                .enumerate()
                .map(|(i, (((p, v), d), &k))| {
                    let wall = k == Kind::Wall;
                    if is_buffer(k) {
                        for c in 0..3 {
                            p[c] += half * v[c];
                        }
                        return v.iter().fold(0.0f64, |m, x| m.max(x.abs())) * 3f64.sqrt();
                    }
                    if !wall || dbc {
                        // ρ^{n+1} = ρ^n (2 − ε)/(2 + ε), ε = −(dρ/dt / ρ)^{n+½} dt,
                        // written for the deviation to avoid cancellation.
                        let rho_half = rho0 + *d;
                        let eps = -ddrho[i] / rho_half * dt;
                        let rho_n = rho0 + drho0[i];
                        *d = drho0[i] - rho_n * 2.0 * eps / (2.0 + eps);
                    }
                    if wall {
                        return 0.0;
                    }
                    let mut vm = 0.0f64;
                    for c in 0..3 {
                        v[c] = vel0[i][c] + dt * acc[i][c];
                        p[c] += half * v[c] + half * dt * shift[i][c];
                        vm = vm
                            .max(v[c].abs() + (half * shift[i][c]).abs())
                            .max(vel0[i][c].abs());
                    }
                    vm * 3f64.sqrt()
                })
                .reduce(|| 0.0, f64::max)
        })
    }

    pub(super) fn verlet(&mut self, full_every: usize) -> Result<f64, Failure> {
        let lim = self.rates();
        let dt = self.dt(lim);
        let dbc = self.params.wall == WallModel::Dbc;
        self.verlet_count += 1;
        let full = self.verlet_count >= full_every;
        if full {
            self.verlet_count = 0;
        }
        let s = &self.state;
        let (acc, ddrho, vel_prev, drho_prev, shift) = (
            &self.acc,
            &self.ddrho,
            &self.vel_prev,
            &self.drho_prev,
            &self.shift,
        );
        // New state into fresh arrays, so a failed step leaves the old one;
        // written in parallel (with a clone of the whole state and a serial
        // scatter, integration was 13.5% of a 2D DBC step; 10% without).
        let n = s.len();
        let mut pos = vec![[0.0; 3]; n];
        let mut vel = vec![[0.0; 3]; n];
        let mut drho = vec![0.0; n];
        let vmax = self.pool.install(|| {
            pos.par_iter_mut()
                .zip(vel.par_iter_mut())
                .zip(drho.par_iter_mut())
                .enumerate()
                .map(|(i, ((np, nv), nd))| {
                    let (p, v, d) = (s.pos[i], s.vel[i], s.drho[i]);
                    let wall = s.kind[i] == Kind::Wall;
                    if is_buffer(s.kind[i]) {
                        *np = [p[0] + dt * v[0], p[1] + dt * v[1], p[2] + dt * v[2]];
                        *nv = v;
                        *nd = d;
                        return v.iter().fold(0.0f64, |m, x| m.max(x.abs())) * 3f64.sqrt();
                    }
                    let (base_v, base_d, k) = if full {
                        (v, d, dt)
                    } else {
                        (vel_prev[i], drho_prev[i], 2.0 * dt)
                    };
                    *nd = if !wall || dbc {
                        base_d + k * ddrho[i]
                    } else {
                        d
                    };
                    *np = p;
                    *nv = v;
                    if wall {
                        return 0.0;
                    }
                    let mut vm = 0.0f64;
                    for c in 0..3 {
                        np[c] = p[c] + dt * v[c] + 0.5 * dt * dt * (acc[i][c] + shift[i][c]);
                        nv[c] = base_v[c] + k * acc[i][c];
                        vm = vm
                            .max(nv[c].abs())
                            .max(v[c].abs() + (0.5 * dt * (acc[i][c] + shift[i][c])).abs());
                    }
                    vm * 3f64.sqrt()
                })
                .reduce(|| 0.0, f64::max)
        });
        let (time, step) = (self.state.time, self.state.step);
        let old_pos = std::mem::replace(&mut self.state.pos, pos);
        let old_vel = std::mem::replace(&mut self.state.vel, vel);
        let old_drho = std::mem::replace(&mut self.state.drho, drho);
        self.state.time += dt;
        self.state.step += 1;
        Relaxation::new(&self.params, &self.wsum, dt).apply(&self.pool, &mut self.state);
        if let Some(f) = self.check() {
            self.state.pos = old_pos;
            self.state.vel = old_vel;
            self.state.drho = old_drho;
            (self.state.time, self.state.step) = (time, step);
            return Err(f);
        }
        self.vel_prev = old_vel;
        self.drho_prev = old_drho;
        self.moved += vmax * dt;
        Ok(dt)
    }
}
