//! The case's settings as the engine's input: [`Params`] from a checked case
//! and the `Domain` geometry built for it, and the automatic sound speed.
//! The only place where `Case` meets the engine's types (the engine never
//! names `Case`).

use crate::analytic;
use crate::case::{Case, SoundSpeed, XBoundary};
use crate::engine::Params;
use crate::geometry::Domain;
use crate::io::format::{num, sig};
use crate::physics::eos::Eos;
use crate::physics::kernel::Kernel;
use crate::physics::shifting;

/// The sound speed a case runs with, why, and the velocity scale it was
/// chosen for.
#[derive(Debug, Clone, PartialEq)]
pub struct Sound {
    /// m/s.
    pub c0: f64,
    /// Printed and reported.
    pub reason: String,
    /// m/s.
    pub u_ref: f64,
}

/// The equation of state a case runs with (its density and sound speed).
pub fn eos(case: &Case) -> Eos {
    Eos::new(case.fluid.density, sound_speed(case).c0)
}

impl Params {
    /// The engine's parameters for a case built as `domain`: the spacing,
    /// smoothing length, density and particle mass are the Domain's.
    pub fn new(case: &Case, domain: &Domain) -> Self {
        let (h, dim, dp) = (domain.h, domain.dim, domain.dp);
        let Sound {
            c0,
            reason: sound_reason,
            u_ref,
        } = sound_speed(case);
        let kernel = Kernel::new(h, dim);
        Params {
            dim,
            dp,
            particle_mass: domain.particle_mass,
            lattice_sum: shifting::lattice_sum(&kernel, dp, dim, domain.particle_mass),
            kernel,
            eos: Eos::new(domain.rho0, c0),
            nu: case.fluid.viscosity,
            eta2: 0.01 * h * h,
            g: [case.body_force, 0.0, 0.0],
            cfl: case.time.cfl,
            integrator: case.time.integrator,
            viscosity: case.physics.viscosity,
            pressure: case.physics.pressure,
            continuity: case.physics.continuity,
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
            shifting: case.relaxes_density(),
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
pub fn sound_speed(case: &Case) -> Sound {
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
        SoundSpeed::Fixed(c) => Sound {
            c0: c,
            reason: format!(
                "sound speed {} m/s as given (Mach {} at u ≈ {} m/s; viscous Δp ≈ {} Pa = {} ρ0c²)",
                num(c),
                sig(u_ref / c, 3),
                num(u_ref),
                num(dp_visc),
                sig(dp_visc / (rho0 * c * c), 3)
            ),
            u_ref,
        },
        SoundSpeed::Auto => {
            let c = c_mach.max(c_visc);
            if c <= 0.0 {
                // Nothing drives the flow: any stiffness holds the fluid at rest.
                return Sound {
                    c0: 1e-3,
                    reason: "sound speed 1e-3 m/s (auto): no flow is expected".into(),
                    u_ref: 0.0,
                };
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
            Sound {
                c0: c,
                reason: format!("sound speed {} m/s (auto): {why}", num(c)),
                u_ref,
            }
        }
    }
}
