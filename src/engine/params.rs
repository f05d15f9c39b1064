//! Run parameters derived from the checked case: kernel, equation of state
//! (with the automatic sound speed), models, limits.

use crate::analytic;
use crate::case::{Case, Integrator, SoundSpeed, ViscosityModel, WallModel, XBoundary};
use crate::io::format::{num, sig};
use crate::physics::eos::Eos;
use crate::physics::kernel::Kernel;
use crate::physics::shifting;

#[derive(Debug, Clone)]
pub struct Params {
    pub dim: usize,
    pub dp: f64,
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
    pub fn new(case: &Case) -> Self {
        let h = case.smoothing_length();
        let (c0, sound_reason, u_ref) = sound_speed(case);
        Params {
            dim: case.dim,
            dp: case.particles.spacing,
            kernel: Kernel::new(h, case.dim),
            eos: Eos::new(case.fluid.density, c0),
            nu: case.fluid.viscosity,
            eta2: 0.01 * h * h,
            g: [case.body_force, 0.0, 0.0],
            cfl: case.time.cfl,
            integrator: case.time.integrator,
            viscosity: case.physics.viscosity,
            wall: case.physics.wall,
            delta: case.physics.diffusion.unwrap_or(0.0),
            sound_reason,
            u_ref,
            inflow: match &case.x_boundary {
                XBoundary::InletOutlet { inlet, .. } => Some(inlet.velocity),
                XBoundary::Periodic => None,
            },
            outlet_pressure: match &case.x_boundary {
                XBoundary::InletOutlet { outlet, .. } => outlet.pressure,
                XBoundary::Periodic => 0.0,
            },
            shifting: !case.is_periodic(),
        }
    }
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
}

/// The automatic sound speed: the smallest c0 with Mach ≤ 0.1 at the
/// expected peak velocity and the expected viscous pressure drop ≤ 1% of
/// ρ0c0² (so density stays within ~1% of ρ0). The "10 × u_max" rule alone
/// gives c0 ~ 1e-3 m/s here, far too soft for pressure-driven flow. With an
/// inlet and an outlet the whole drop stands as a static pressure at the
/// inlet (a periodic case balances its body force by shear instead), and
/// it is larger than the estimate (the entrance loss: measured 0.0169 Pa
/// against 0.0150 Pa on a 2D developing channel), and where the plug inflow
/// meets the no-slip walls the corner adds a density spike about as large
/// again (0.54% of ρ0 at the inlet with the drop at 0.25%). So there the drop
/// must stay below 0.2% to keep the density next to the inlet within 0.5%.
/// Returns (c0, reason, u_ref).
fn sound_speed(case: &Case) -> (f64, String, f64) {
    let (q, dp_visc) = analytic::lubrication(case);
    let a_min = case
        .channel
        .segments
        .iter()
        .map(|s| s.section.area())
        .fold(f64::INFINITY, f64::min);
    // Peak over mean is 1.5 for plates and ~2.1 for a square duct.
    let peak = if case.dim == 2 { 1.5 } else { 2.1 };
    let mut u_ref = peak * q / a_min;
    if let XBoundary::InletOutlet { inlet, .. } = &case.x_boundary {
        u_ref = u_ref.max(inlet.velocity);
    }
    let rho0 = case.fluid.density;
    let c_mach = 10.0 * u_ref;
    let fraction = if case.is_periodic() { 0.01 } else { 0.002 };
    let c_visc = (dp_visc / (fraction * rho0)).sqrt();
    match case.physics.sound {
        SoundSpeed::Fixed(c) => (
            c,
            format!(
                "sound speed {} m/s as given (Mach {} at u ≈ {} m/s; viscous Δp ≈ {} Pa = {} ρ0c²)",
                num(c),
                sig(u_ref / c, 3),
                num(u_ref),
                num(dp_visc),
                sig(dp_visc / (rho0 * c * c), 3)
            ),
            u_ref,
        ),
        SoundSpeed::Auto => {
            let c = c_mach.max(c_visc);
            if c <= 0.0 {
                // Nothing drives the flow: any stiffness holds the fluid at rest.
                return (
                    1e-3,
                    "sound speed 1e-3 m/s (auto): no flow is expected".into(),
                    0.0,
                );
            }
            let why = if c_visc >= c_mach {
                format!(
                    "viscous pressure drop ≈ {} Pa must stay below {}% of ρ0c² (Mach 0.1 would need only {} m/s)",
                    num(dp_visc),
                    num(fraction * 100.0),
                    num(c_mach)
                )
            } else {
                format!(
                    "Mach 0.1 at the expected peak velocity {} m/s (the viscous pressure drop would need only {} m/s)",
                    num(u_ref),
                    num(c_visc)
                )
            };
            (
                c,
                format!("sound speed {} m/s (auto): {why}", num(c)),
                u_ref,
            )
        }
    }
}
