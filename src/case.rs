//! The checked case: everything a `.chan` file says, typed and in SI units.
//!
//! This is the only thing later stages (geometry, engine, outputs) see; none of
//! them reads the text again. Spans are kept only where a later stage may still
//! need to point back at the source (a segment, a probe), as byte ranges.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

pub use crate::lang::diagnostic::Span;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case {
    pub name: String,
    /// 2 or 3.
    pub dim: usize,
    pub fluid: Fluid,
    pub channel: Channel,
    pub x_boundary: XBoundary,
    /// Body force per unit mass along x, m/s².
    pub body_force: f64,
    pub particles: Particles,
    pub physics: Physics,
    pub time: Time,
    pub output: Output,
    pub sweep: Option<Sweep>,
    /// The state the run starts from (`initial`; rest when not written).
    pub initial: Initial,
    /// The `--set KEY=VALUE` overrides the case was checked with, as given
    /// (normalised to `key=value`), for the report; empty for the file alone.
    pub overrides: Vec<String>,
}

/// The run's initial state (`initial rest | developed | from "DIR" [scale K]`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub enum Initial {
    /// At rest at ρ0: the paper's start, and the default.
    #[default]
    Rest,
    /// The lubrication estimate of the channel: each segment's fully
    /// developed profile at the estimate's flow rate, its pressure in the
    /// densities (`crate::initial`).
    Developed,
    /// Another run's last frame, velocities and pressures times `scale`.
    From {
        /// The run's output directory (relative to the working directory,
        /// as `output` is).
        dir: PathBuf,
        scale: f64,
    },
}

impl Initial {
    /// The start in words, for `chan check`, the log and the report.
    pub fn describe(&self) -> String {
        match self {
            Initial::Rest => "rest".into(),
            Initial::Developed => "developed (the lubrication estimate)".into(),
            Initial::From { dir, scale } if *scale == 1.0 => {
                format!("from the last frame of {}", dir.display())
            }
            Initial::From { dir, scale } => format!(
                "from the last frame of {}, velocities and pressures × {}",
                dir.display(),
                crate::io::format::num(*scale)
            ),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fluid {
    pub name: String,
    /// Reference density ρ0, kg/m³.
    pub density: f64,
    /// Kinematic viscosity ν, m²/s.
    pub viscosity: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Channel {
    /// x of the upstream end of the first segment, m.
    pub start: f64,
    pub segments: Vec<Segment>,
    pub align: Align,
    /// Wall particle layers on every wall face.
    pub wall_layers: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Segment {
    pub name: String,
    /// Length along x, m.
    pub length: f64,
    pub section: Section,
    pub span: Span,
}

/// A cross-section, in m. `width` is along y; `height` along z (3D only).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Section {
    /// 2D: the gap between the two walls, along y.
    Gap(f64),
    /// 3D: width (y) by height (z); a square has both equal.
    Rect { width: f64, height: f64 },
}

impl Section {
    /// Extent across the channel: (along y, along z); z is 0 in 2D.
    pub fn extents(&self) -> (f64, f64) {
        match *self {
            Section::Gap(h) => (h, 0.0),
            Section::Rect { width, height } => (width, height),
        }
    }
    /// The smallest dimension of the section.
    pub fn narrowest(&self) -> f64 {
        match *self {
            Section::Gap(h) => h,
            Section::Rect { width, height } => width.min(height),
        }
    }
    /// Area (3D, m²) or gap (2D, m): what a flow rate is per.
    pub fn area(&self) -> f64 {
        match *self {
            Section::Gap(h) => h,
            Section::Rect { width, height } => width * height,
        }
    }
    /// Hydraulic diameter 4A/P (2D plates: 2H).
    pub fn hydraulic_diameter(&self) -> f64 {
        match *self {
            Section::Gap(h) => 2.0 * h,
            Section::Rect { width, height } => 2.0 * width * height / (width + height),
        }
    }
}

/// How sections of different size line up across the channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Align {
    /// Every section centred on the channel axis.
    Centre,
    /// Every section flush with the bottom wall (y = 0 in 2D, z = 0 in 3D):
    /// an expansion is then a backward-facing step. In 3D the sections stay
    /// centred in y.
    Bottom,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum XBoundary {
    Periodic,
    InletOutlet { inlet: Inlet, outlet: Outlet },
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Inlet {
    /// Uniform inflow velocity along x, m/s.
    pub velocity: f64,
    pub buffer_layers: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outlet {
    /// Imposed (gauge) pressure, Pa.
    pub pressure: f64,
    pub buffer_layers: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Particles {
    /// Initial inter-particle distance dp, m.
    pub spacing: f64,
    /// coefh in h = coefh·√dim·dp.
    pub smoothing: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Physics {
    pub viscosity: ViscosityModel,
    pub wall: WallModel,
    pub sound: SoundSpeed,
    /// Density diffusion coefficient δ (Molteni–Colagrossi); None = off.
    pub diffusion: Option<f64>,
    /// Particle shifting (transport velocity) with the density relaxed
    /// toward the kernel summation, as said; None = the case's default
    /// (`Case::relaxes_density`).
    pub shifting: Option<bool>,
    /// The pressure term's form (`pressure plain|corrected`).
    pub pressure: PressureGradient,
    /// Continuity's form (`continuity plain|corrected`).
    pub continuity: ContinuityForm,
}

/// The velocity divergence of the continuity equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ContinuityForm {
    /// Eq. (4): Σ Vⱼ vᵢⱼ·∇ᵢWᵢⱼ, the divergence times the neighbours' second
    /// moment, which reads a volume source in a divergence-free flow where
    /// the packing is strained.
    Plain,
    /// The velocity moment with the inverse second moment applied
    /// (`physics::continuity::VelocityMoments`): exact for a linear
    /// velocity in any packing.
    Corrected,
}

impl ContinuityForm {
    /// The item's word, as the language writes it and a report records it.
    pub fn words(&self) -> &'static str {
        match self {
            ContinuityForm::Plain => "plain",
            ContinuityForm::Corrected => "corrected",
        }
    }
}

/// The pressure term of the momentum equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum PressureGradient {
    /// The symmetric form of eq. (5), which conserves momentum pair by pair
    /// but gives the neighbours' second moment times ∇p (0.992 ∇p on the 2D
    /// lattice at smoothing 1.0), and pushes with the pressure itself where
    /// the volumes vary: a pressure-driven flow needs a steeper gradient
    /// than a force-driven one's force.
    Plain,
    /// The pressure differences summed (`momentum::pressure_difference`)
    /// with the inverse second moment applied
    /// (`physics::momentum::GradientMoments`): exact for a linear pressure
    /// in any packing, whatever constant is added to it.
    Corrected,
}

impl PressureGradient {
    /// The item's word, as the language writes it and a report records it.
    pub fn words(&self) -> &'static str {
        match self {
            PressureGradient::Plain => "plain",
            PressureGradient::Corrected => "corrected",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum ViscosityModel {
    /// Morris-type laminar viscosity of eq. (5), η² = 0.01h², renormalised
    /// by the trace of its second moment (exact for quadratic velocity where
    /// the neighbours' second moment is isotropic).
    Laminar,
    /// The same operator renormalised by its fourth moments (`viscosity
    /// laminar tensor`): exact for quadratic velocity in any packing, so
    /// also where rows slide past each other in a shear flow.
    LaminarTensor,
    /// Monaghan artificial viscosity with coefficient α.
    Artificial { alpha: f64 },
}

impl ViscosityModel {
    /// The item as the language writes it (`laminar tensor`,
    /// `artificial 0.02`): what a run's report records.
    pub fn words(&self) -> String {
        match self {
            ViscosityModel::Laminar => "laminar".to_string(),
            ViscosityModel::LaminarTensor => "laminar tensor".to_string(),
            ViscosityModel::Artificial { alpha } => format!("artificial {alpha}"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum WallModel {
    /// Generalised wall BC (Adami, Hu & Adams 2012): no slip at the geometric wall.
    NoSlip,
    /// DualSPHysics' dynamic boundary conditions, to reproduce the paper.
    Dbc,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum SoundSpeed {
    Auto,
    /// m/s.
    Fixed(f64),
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Time {
    pub integrator: Integrator,
    pub cfl: f64,
    /// End time, s.
    pub end: f64,
    pub steady: Option<SteadyStop>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Integrator {
    /// Verlet with a full (non-leapfrog) step every `full_step_every` steps.
    Verlet {
        full_step_every: usize,
    },
    Symplectic,
}

/// Stop once every monitored flow rate changes by less than `tolerance`
/// (relative) over the last `window` seconds of simulated time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SteadyStop {
    pub tolerance: f64,
    /// s; None lets the engine choose (a fraction of the viscous time).
    pub window: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Output {
    pub dir: PathBuf,
    /// VTK frame interval, s; None = no frames.
    pub vtk_every: Option<f64>,
    pub probes: Vec<Probe>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Axis {
    Y,
    Z,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Probe {
    /// u along `along` at station x; in 3D through `through` = (other axis, its position).
    Profile {
        x: f64,
        along: Axis,
        through: Option<(Axis, f64)>,
        span: Span,
    },
    /// Flow rate through the cross-section at each station.
    FlowRate { stations: Vec<f64>, span: Span },
    /// Wall shear (du/dn at the wall) at station x.
    WallShear { x: f64, span: Span },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum SweepParam {
    /// Body force, m/s².
    Force,
    /// Inlet velocity, m/s.
    Velocity,
    /// Particle spacing, m.
    Spacing,
    /// Kinematic viscosity, m²/s.
    Viscosity,
    /// Sound speed, m/s.
    Sound,
    /// Smoothing coefficient (dimensionless).
    Smoothing,
}

impl SweepParam {
    /// The parameter's word in the language (and in sweep directories).
    pub fn name(self) -> &'static str {
        match self {
            SweepParam::Force => "force",
            SweepParam::Velocity => "velocity",
            SweepParam::Spacing => "spacing",
            SweepParam::Viscosity => "viscosity",
            SweepParam::Sound => "sound",
            SweepParam::Smoothing => "smoothing",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sweep {
    pub param: SweepParam,
    pub values: Vec<f64>,
    /// `independent`: every point from the case's own start, never from
    /// the point before (a chain passes on the packing's history too).
    pub independent: bool,
}

impl Case {
    /// Smoothing length h = coefh·√dim·dp.
    pub fn smoothing_length(&self) -> f64 {
        self.particles.smoothing * (self.dim as f64).sqrt() * self.particles.spacing
    }
    /// Kernel support radius 2h.
    pub fn support(&self) -> f64 {
        2.0 * self.smoothing_length()
    }
    /// Total channel length, m.
    pub fn length(&self) -> f64 {
        self.channel.segments.iter().map(|s| s.length).sum()
    }
    /// x of the downstream end.
    pub fn x_end(&self) -> f64 {
        self.channel.start + self.length()
    }
    /// (x0, x1) of each segment.
    pub fn segment_ranges(&self) -> Vec<(f64, f64)> {
        let mut x = self.channel.start;
        self.channel
            .segments
            .iter()
            .map(|s| {
                let r = (x, x + s.length);
                x += s.length;
                r
            })
            .collect()
    }
    /// Index of the segment holding station x (the upstream one at a junction).
    pub fn segment_at(&self, x: f64) -> Option<usize> {
        self.segment_ranges()
            .iter()
            .position(|&(a, b)| x >= a && x <= b)
    }
    /// Largest extent of any section: (along y, along z). Coordinates across
    /// the channel run from 0 to these, the bottom-left corner of the fluid's
    /// bounding box at the origin.
    pub fn envelope(&self) -> (f64, f64) {
        self.channel
            .segments
            .iter()
            .fold((0.0f64, 0.0f64), |acc, s| {
                let (w, h) = s.section.extents();
                (acc.0.max(w), acc.1.max(h))
            })
    }
    /// Fluid bounds of segment i across the channel: ((y0, y1), (z0, z1)).
    /// In 2D the z range is (0, 0).
    pub fn section_bounds(&self, i: usize) -> ((f64, f64), (f64, f64)) {
        let (wmax, hmax) = self.envelope();
        let (w, h) = self.channel.segments[i].section.extents();
        let centred = |size: f64, max: f64| ((max - size) / 2.0, (max + size) / 2.0);
        if self.dim == 2 {
            let y = match self.channel.align {
                Align::Centre => centred(w, wmax),
                Align::Bottom => (0.0, w),
            };
            (y, (0.0, 0.0))
        } else {
            let y = centred(w, wmax);
            let z = match self.channel.align {
                Align::Centre => centred(h, hmax),
                Align::Bottom => (0.0, h),
            };
            (y, z)
        }
    }
    /// The steady-state test's tolerance and window, s: the window given,
    /// or the viscous time H²/(π²ν) of the narrowest section, over which a
    /// start-up's slowest mode decays by 1/e.
    pub fn steady_window(&self) -> Option<(f64, f64)> {
        self.time.steady.map(|s| {
            let w = s.window.unwrap_or_else(|| {
                let h = self.narrowest_section();
                h * h / (std::f64::consts::PI.powi(2) * self.fluid.viscosity)
            });
            (s.tolerance, w)
        })
    }

    /// The smallest section dimension over all segments, m.
    pub fn narrowest_section(&self) -> f64 {
        self.channel
            .segments
            .iter()
            .map(|s| s.section.narrowest())
            .fold(f64::INFINITY, f64::min)
    }
    /// Particles across the narrowest section (rounded to the lattice).
    pub fn particles_across(&self) -> usize {
        (self.narrowest_section() / self.particles.spacing).round() as usize
    }
    /// Wall layers the kernel support needs: layers·dp ≥ 2h.
    pub fn wall_layers_needed(&self) -> usize {
        // A hair below 1 keeps an exact fit (e.g. 2h = 3 dp) from asking one more.
        (self.support() / self.particles.spacing - 1e-9).ceil() as usize
    }
    /// Every `flowrate` probe's stations, in order.
    pub fn flow_rate_stations(&self) -> Vec<f64> {
        self.output
            .probes
            .iter()
            .filter_map(|p| match p {
                Probe::FlowRate { stations, .. } => Some(stations.clone()),
                _ => None,
            })
            .flatten()
            .collect()
    }
    pub fn is_periodic(&self) -> bool {
        matches!(self.x_boundary, XBoundary::Periodic)
    }
    /// Whether the run packs its particles (transport-velocity shifting) and
    /// relaxes its densities toward the kernel summation
    /// (physics/shifting.rs): as `physics { shifting on|off }` says, by
    /// default inlet/outlet cases, whose inflow opens voids.
    pub fn relaxes_density(&self) -> bool {
        self.physics.shifting.unwrap_or(!self.is_periodic())
    }

    /// Whether `sweep` runs its points one after another, each from the
    /// last frame of the one before scaled by the ratio of their values: a
    /// force or inflow sweep (Stokes flow is linear in its drive), not
    /// `independent`, whose case does not start at rest and writes frames.
    /// Any other runs its points side by side, each from the case's start.
    pub fn points_chain(&self, sweep: &Sweep) -> bool {
        !sweep.independent
            && matches!(sweep.param, SweepParam::Force | SweepParam::Velocity)
            && self.initial != Initial::Rest
            && self.output.vtk_every.is_some()
    }
}
