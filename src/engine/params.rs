//! The engine's run parameters: kernel, equation of state, models, the
//! particle mass and lattice sum, the blow-up limits. Built from the `Domain`
//! and the case's settings by `crate::numerics` (the engine never sees the case).

use crate::case::{ContinuityForm, Integrator, PressureGradient, ViscosityModel, WallModel};
use crate::physics::eos::Eos;
use crate::physics::kernel::Kernel;
use crate::physics::shifting;

#[derive(Debug, Clone)]
pub struct Params {
    pub dim: usize,
    pub dp: f64,
    /// ρ0·dp^dim, kg (kg/m in 2D): the mass of every particle (the Domain's).
    pub particle_mass: f64,
    /// Σⱼ mⱼWᵢⱼ over a perfect lattice (the summation density of a full
    /// neighbourhood), for the shifting's relaxation.
    pub lattice_sum: f64,
    pub kernel: Kernel,
    pub eos: Eos,
    pub nu: f64,
    /// η² = 0.01 h².
    pub eta2: f64,
    /// Body force per unit mass, m/s².
    pub g: [f64; 3],
    pub cfl: f64,
    pub integrator: Integrator,
    pub viscosity: ViscosityModel,
    pub pressure: PressureGradient,
    pub continuity: ContinuityForm,
    pub wall: WallModel,
    /// δ of the density diffusion; 0 = off.
    pub delta: f64,
    /// Why the sound speed is what it is (printed and reported).
    pub sound_reason: String,
    /// The velocity scale the sound speed was chosen for, m/s.
    pub u_ref: f64,
    /// Inlet velocity and outlet pressure of an inlet/outlet case.
    pub inflow: Option<f64>,
    pub outlet_pressure: f64,
    /// Transport-velocity shifting and summation relaxation
    /// (physics/shifting.rs): on for inlet/outlet cases, whose inflow opens
    /// voids at the walls; periodic cases have none to fill.
    pub shifting: bool,
}

impl Params {
    pub fn h(&self) -> f64 {
        self.kernel.h
    }
    pub fn rho0(&self) -> f64 {
        self.eos.rho0
    }
    /// The slabs over which the shift's streamwise mean is removed, on the
    /// neighbour grid's cell columns (None: shifting off).
    pub fn slabs(&self, grid: &super::grid::Grid) -> Option<shifting::Slabs> {
        self.shifting
            .then(|| shifting::Slabs::new(grid.origin()[0], grid.size()[0], grid.n[0], self.dp))
    }
    /// The background pressure of the shifting, Pa (0: off).
    pub fn background_pressure(&self) -> f64 {
        if self.shifting {
            shifting::BACKGROUND * self.eos.rho0 * self.eos.c0 * self.eos.c0
        } else {
            0.0
        }
    }
    /// The neighbour lists' skin, m: a list is rebuilt once a particle has
    /// moved half of it.
    pub fn skin(&self) -> f64 {
        crate::physics::kernel::SKIN * self.h()
    }
    /// How far outside the fluid boxes a fluid particle counts as through a
    /// wall, m.
    pub fn wall_margin(&self) -> f64 {
        super::WALL_MARGIN_SPACINGS * self.dp
    }
}
