//! The SPH step's uniform block: one `#[repr(C)]` struct with a named field
//! per constant, its WGSL declaration generated from the same definition,
//! and its one constructor from [`Params`] and the neighbour grid.
//!
//! The shaders see it as `P: Params` (the WGSL struct keeps the name it
//! always had). Fields are scalars, or `vec3`s for quantities that are
//! vectors; each `vec3` is followed by one scalar, so every field sits
//! where both Rust's `repr(C)` and WGSL's uniform layout rules put it
//! (`tests/gpu.rs` checks the offsets against naga's layout).

use crate::case::{ContinuityForm, Integrator, PressureGradient, ViscosityModel, WallModel};
use crate::engine::grid::Grid;
use crate::engine::Params;

/// `Uniforms::corrections`' bit for the laminar term's fourth moments.
pub const CORRECT_LAPLACIAN: u32 = 1;
/// `Uniforms::corrections`' bit for the pressure term's second moment.
pub const CORRECT_PRESSURE: u32 = 2;
/// `Uniforms::corrections`' bit for continuity's velocity moment.
pub const CORRECT_CONTINUITY: u32 = 4;

/// A Rust field type and the WGSL type it is uploaded as.
pub trait WgslType {
    const WGSL: &'static str;
}

impl WgslType for f32 {
    const WGSL: &'static str = "f32";
}
impl WgslType for u32 {
    const WGSL: &'static str = "u32";
}
impl WgslType for i32 {
    const WGSL: &'static str = "i32";
}
impl WgslType for [f32; 3] {
    const WGSL: &'static str = "vec3<f32>";
}
impl WgslType for [u32; 3] {
    const WGSL: &'static str = "vec3<u32>";
}

/// One field as the WGSL struct declares it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    pub name: &'static str,
    pub wgsl_type: &'static str,
    /// Byte offset in the Rust struct.
    pub offset: usize,
    pub doc: &'static str,
}

/// Defines the struct, its field table and its WGSL declaration at once,
/// so the two languages cannot disagree on names, types or order.
macro_rules! uniform_block {
    ($(#[$meta:meta])* pub struct $name:ident as $wgsl:literal {
        $($(#[doc = $doc:literal])* pub $field:ident: $ty:ty,)*
    }) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name {
            $($(#[doc = $doc])* pub $field: $ty,)*
        }

        impl $name {
            /// The WGSL struct's name.
            pub const WGSL_NAME: &'static str = $wgsl;
            /// The fields in declaration order.
            pub const FIELDS: &'static [Field] = &[$(Field {
                name: stringify!($field),
                wgsl_type: <$ty as WgslType>::WGSL,
                offset: std::mem::offset_of!($name, $field),
                doc: concat!($($doc),*),
            },)*];
        }
    };
}

uniform_block! {
    /// The constants every entry point of the SPH step reads. Flags are
    /// u32 1/0 (WGSL's bool cannot be uploaded).
    pub struct Uniforms as "Params" {
        /// The neighbour grid's cell size per axis, m.
        pub cell_size: [f32; 3],
        /// h, m.
        pub smoothing_length: f32,
        /// The grid's lower corner, m (for the wall check).
        pub grid_origin: [f32; 3],
        /// The period along x, m (0: not periodic).
        pub period_x: f32,
        /// Cells per axis.
        pub cells: [u32; 3],
        /// Particles the entry points run over.
        pub particle_count: u32,
        /// 2 or 3.
        pub dimension: u32,
        /// Periodic along x (1/0).
        pub periodic_x: u32,
        /// No-slip walls (1/0; 0: DBC).
        pub no_slip: u32,
        /// Artificial viscosity (1/0; 0: laminar).
        pub artificial_viscosity: u32,
        /// The kernel's α_D.
        pub kernel_alpha: f32,
        /// −5α_D/h²: the gradient factor's coefficient.
        pub kernel_gradient_coefficient: f32,
        /// 1/h, 1/m.
        pub inverse_h: f32,
        /// (2h)², the support radius squared, m².
        pub support_squared: f32,
        /// ρ0, kg/m³.
        pub rest_density: f32,
        /// B of the Tait equation, Pa.
        pub tait_b: f32,
        /// ν, m²/s.
        pub kinematic_viscosity: f32,
        /// η² of the pair terms' denominators, m².
        pub eta_squared: f32,
        /// Body force per unit mass, m/s².
        pub body_force: [f32; 3],
        /// c0, m/s.
        pub sound_speed: f32,
        /// The CFL number.
        pub cfl: f32,
        /// The viscous time step limit, s.
        pub viscous_dt_limit: f32,
        /// α of the artificial viscosity (0: laminar).
        pub artificial_alpha: f32,
        /// (2h + skin)², the neighbour lists' radius squared, m².
        pub list_radius_squared: f32,
        /// Workgroups per dispatch row (threads are laid out in rows of 256-thread groups).
        pub dispatch_row: u32,
        /// Fluid boxes in `regions` (for the wall check).
        pub region_count: u32,
        /// This Verlet step is a full one (1/0).
        pub verlet_full_step: u32,
        /// Neighbour lists are built (1; 0: every sum walks the 27 cells around it instead, for cases whose lists exceed the device's buffers).
        pub neighbour_lists: u32,
        /// The wall check's margin (`Params::wall_margin`), m.
        pub wall_margin: f32,
        /// The largest |ρ − ρ0|/ρ0 of a good step (`engine::DENSITY_LIMIT`).
        pub density_limit: f32,
        /// δ·h·c0 of the density diffusion, m²/s (0: off).
        pub diffusion_coefficient: f32,
        /// The shifting's background pressure, Pa (0: shifting off).
        pub background_pressure: f32,
        /// The x cell of the inlet plane.
        pub inlet_cell: u32,
        /// The x cell of the outlet plane.
        pub outlet_cell: u32,
        /// The x cell of the outlet buffer's end.
        pub outlet_end_cell: u32,
        /// The capacity of the particle arrays.
        pub capacity: u32,
        /// The inlet plane's offset in its cell, quanta.
        pub inlet_offset: i32,
        /// The outlet plane's offset in its cell, quanta.
        pub outlet_offset: i32,
        /// The outlet buffer end's offset in its cell, quanta.
        pub outlet_end_offset: i32,
        /// The inlet buffer's depth, quanta.
        pub inlet_depth: i32,
        /// The inlet velocity, m/s.
        pub inflow_velocity: f32,
        /// The outlet pressure, Pa.
        pub outlet_pressure: f32,
        /// A new inlet particle's mass, kg.
        pub new_particle_mass: f32,
        /// Σ m₀W over a perfect lattice (the summation density's reference).
        pub lattice_sum: f32,
        /// The id of the next particle created.
        pub next_id: u32,
        /// Slabs across the channel (0: shifting off).
        pub slab_count: u32,
        /// Slabs per cell column.
        pub slabs_per_cell: u32,
        /// The consistency corrections asked for, bits: CORRECT_LAPLACIAN
        /// (`viscosity laminar tensor`), CORRECT_PRESSURE (`pressure
        /// corrected`), CORRECT_CONTINUITY (`continuity corrected`). Also
        /// rounds the block to 16 bytes.
        pub corrections: u32,
        /// The quantum of the offsets per axis (cell size / 2^30), m.
        pub quantum: [f32; 3],
        /// The fraction of the density relaxed toward summation per second.
        pub relaxation_rate: f32,
    }
}

/// The sizes the block depends on besides the parameters.
#[derive(Debug, Clone, Copy)]
pub struct Counts {
    pub particles: u32,
    pub capacity: u32,
    /// Fluid boxes (each is two `regions` entries).
    pub regions: u32,
    pub next_id: u32,
}

impl Uniforms {
    /// The block for a run: everything from the parameters and the grid,
    /// the inlet/outlet planes zero (see [`Uniforms::set_planes`]).
    pub fn new(params: &Params, grid: &Grid, counts: Counts) -> Uniforms {
        let h = params.h();
        let k = params.kernel;
        let skin = params.skin();
        let origin = grid.origin();
        let size = grid.size();
        let verlet_every = match params.integrator {
            Integrator::Verlet { full_step_every } => Some(full_step_every),
            Integrator::Symplectic => None,
        };
        let slabs = params.slabs(grid);
        let f3 = |v: [f64; 3]| v.map(|x| x as f32);
        Uniforms {
            cell_size: f3(size),
            smoothing_length: h as f32,
            grid_origin: f3(origin),
            period_x: grid.period.unwrap_or(0.0) as f32,
            cells: grid.n.map(|c| c as u32),
            particle_count: counts.particles,
            dimension: params.dim as u32,
            periodic_x: grid.period.is_some() as u32,
            no_slip: (params.wall == WallModel::NoSlip) as u32,
            artificial_viscosity: matches!(params.viscosity, ViscosityModel::Artificial { .. })
                as u32,
            kernel_alpha: k.alpha as f32,
            kernel_gradient_coefficient: (-5.0 * k.alpha / (h * h)) as f32,
            inverse_h: (1.0 / h) as f32,
            support_squared: (k.support() * k.support()) as f32,
            rest_density: params.eos.rho0 as f32,
            tait_b: params.eos.b as f32,
            kinematic_viscosity: params.nu as f32,
            eta_squared: params.eta2 as f32,
            body_force: f3(params.g),
            sound_speed: params.eos.c0 as f32,
            cfl: params.cfl as f32,
            viscous_dt_limit: crate::physics::timestep::viscous_limit(h, params.nu, verlet_every)
                as f32,
            artificial_alpha: match params.viscosity {
                ViscosityModel::Artificial { alpha } => alpha as f32,
                ViscosityModel::Laminar | ViscosityModel::LaminarTensor => 0.0,
            },
            list_radius_squared: ((2.0 * h + skin) * (2.0 * h + skin)) as f32,
            dispatch_row: super::grid(counts.particles + 1).0,
            region_count: counts.regions,
            verlet_full_step: 0,
            neighbour_lists: 0,
            wall_margin: params.wall_margin() as f32,
            density_limit: crate::engine::DENSITY_LIMIT as f32,
            diffusion_coefficient: (params.delta * h * params.eos.c0) as f32,
            background_pressure: params.background_pressure() as f32,
            inlet_cell: 0,
            outlet_cell: 0,
            outlet_end_cell: 0,
            capacity: counts.capacity,
            inlet_offset: 0,
            outlet_offset: 0,
            outlet_end_offset: 0,
            inlet_depth: 0,
            inflow_velocity: params.inflow.unwrap_or(0.0) as f32,
            outlet_pressure: params.outlet_pressure as f32,
            new_particle_mass: params.particle_mass as f32,
            lattice_sum: params.lattice_sum as f32,
            next_id: counts.next_id,
            slab_count: slabs.map_or(0, |s| s.n as u32),
            slabs_per_cell: slabs.map_or(0, |s| s.per_cell as u32),
            corrections: if params.viscosity == ViscosityModel::LaminarTensor {
                CORRECT_LAPLACIAN
            } else {
                0
            } | if params.pressure == PressureGradient::Corrected {
                CORRECT_PRESSURE
            } else {
                0
            } | if params.continuity == ContinuityForm::Corrected {
                CORRECT_CONTINUITY
            } else {
                0
            },
            quantum: size.map(|s| (s / super::engine::QUANTA) as f32),
            // The relaxed fraction per second (shifting::rate / dt).
            relaxation_rate: crate::physics::shifting::rate(1.0, params.eos.c0, h) as f32,
        }
    }

    /// The inlet and outlet planes, each as (x cell, offset in it in
    /// quanta), and the inlet buffer's depth in quanta.
    pub fn set_planes(
        &mut self,
        inlet: (u32, i32),
        outlet: (u32, i32),
        outlet_end: (u32, i32),
        inlet_depth: i32,
    ) {
        (self.inlet_cell, self.inlet_offset) = inlet;
        (self.outlet_cell, self.outlet_offset) = outlet;
        (self.outlet_end_cell, self.outlet_end_offset) = outlet_end;
        self.inlet_depth = inlet_depth;
    }

    /// The particle count the entry points run over, and the dispatch row
    /// that covers it (plus one thread for the passes that run over n + 1).
    pub fn set_particle_count(&mut self, n: u32) {
        self.particle_count = n;
        self.dispatch_row = super::grid(n + 1).0;
    }

    /// `struct Params { … }` as the shaders declare it.
    pub fn wgsl() -> String {
        let mut s = format!(
            "// Generated from src/gpu/uniforms.rs (`Uniforms`).\nstruct {} {{\n",
            Self::WGSL_NAME
        );
        for f in Self::FIELDS {
            s += &format!(
                "    // {}\n    {}: {},\n",
                f.doc.trim(),
                f.name,
                f.wgsl_type
            );
        }
        s + &format!(
            "}}\nconst CORRECT_LAPLACIAN: u32 = {CORRECT_LAPLACIAN}u;\nconst CORRECT_PRESSURE: u32 = {CORRECT_PRESSURE}u;\nconst CORRECT_CONTINUITY: u32 = {CORRECT_CONTINUITY}u;\n"
        )
    }

    pub fn bytes(&self) -> &[u8] {
        bytemuck::bytes_of(self)
    }
}
