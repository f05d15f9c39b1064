//! Geometry compiler: a checked [`Case`] becomes the initial [`ParticleSet`].
//!
//! Every particle sits on one lattice of spacing dp: site (i, j, k) is at
//! `(start + (i+½)dp, (j+½)dp, (k+½)dp)` (z = 0 in 2D). Fluid fills whole lattice
//! cells, so a wall surface lies on a lattice plane, halfway between the outermost
//! fluid layer and the innermost wall layer, and a gap of n·dp holds n layers.
//! Sizes that are not whole multiples of dp are snapped (see `docs/geometry.md`
//! and [`ParticleSet::notes`]). Walls are the sites within `wall_layers` lattice
//! steps (Chebyshev distance) of the fluid that are not fluid themselves, which
//! gives exactly N layers on every face, edge, corner and step face.
//!
//! The stages, one module each: `lattice` fits the sections and columns
//! to the lattice and records the regions as built in the [`Domain`]
//! (`model`); `probes` refuses a probe outside the built fluid; `fill`
//! counts (for [`plan`]) and places (for [`build`]) the particles of every
//! run of equal columns. Downstream asks the domain about the sections as
//! built ([`Domain::section`], [`as_built`]) rather than re-deriving them.
//!
//! The fill is analytic per lattice column (each column's fluid is a rectangle
//! in (j, k)); [`Domain::fluid_shape`] gives the same region as a parry compound,
//! and the tests check that both agree on every lattice site.

mod error;
mod fill;
mod lattice;
mod model;
mod probes;

pub use error::{At, GeometryError};
pub use lattice::{at_spacing, sweep_point};
pub use model::{parry_point, Domain, Kind, KindCounts, Lattice, ParticleSet, Region};
pub use probes::{FLUX_REACH, FLUX_SIGMA, FLUX_TAPER};

use crate::case::Case;
use crate::io::format::mm;
use fill::Run;
use lattice::{mm_on_lattice, periodic_lengths, Ends};

/// A case laid out on the lattice ([`plan`]): what [`build`] fills.
#[derive(Debug, Clone)]
pub struct Plan {
    pub domain: Domain,
    /// The particles the build will place, per kind.
    pub counts: KindCounts,
    /// Where the built geometry will differ from the asked one.
    pub notes: Vec<String>,
    runs: Vec<Run>,
    inlet_velocity: f64,
}

/// Lays out a checked case on the lattice without placing a particle:
/// every refusal [`build`] can give (sections, lengths, probes, tags), the
/// domain, and the particle counts, computed per run of equal columns
/// rather than per particle, so a case of 1e12 particles costs no more
/// than one of 1e3. `chan check` calls it, so what compile refuses, check
/// refuses first.
pub fn plan(case: &Case) -> Result<Plan, GeometryError> {
    check_buildable(case)?;
    let mut notes = Vec::new();
    let rects = lattice::fit_sections(case, &mut notes)?;
    let columns = lattice::fit_columns(case, &mut notes)?;
    let ends = Ends::of(case);
    if case.channel.wall_layers < case.wall_layers_needed() {
        notes.push(format!(
            "{} wall layers are fewer than the {} the kernel support (2h) needs",
            case.channel.wall_layers,
            case.wall_layers_needed()
        ));
    }
    let domain = lattice::lay_out(case, &rects, &columns, ends);
    probes::check_probes(case, &domain)?;
    let runs = fill::runs(&domain);
    let counts = fill::count(&domain, &runs);
    check_ids(&counts, case)?;
    Ok(Plan {
        domain,
        counts,
        notes,
        runs,
        inlet_velocity: ends.inlet_velocity,
    })
}

/// The refusals before any fitting: something to build, a spacing, a
/// dimension, and segments the u16 tags can hold.
fn check_buildable(case: &Case) -> Result<(), GeometryError> {
    let dp = case.particles.spacing;
    let dim = case.dim;
    let segs = &case.channel.segments;
    if segs.is_empty() {
        return Err(GeometryError::new(
            "the channel has no segments".into(),
            None,
            "add at least one `segment` to the channel".into(),
        ));
    }
    if !(dp.is_finite() && dp > 0.0) {
        return Err(GeometryError::new(
            format!("particle spacing {dp} m is not a positive length"),
            None,
            "set `particles { spacing ... }` to a positive length".into(),
        ));
    }
    if dim != 2 && dim != 3 {
        return Err(GeometryError::new(
            format!("dimensions {dim}: only 2 and 3 can be built"),
            None,
            "use `dimensions 2` or `dimensions 3`".into(),
        ));
    }
    if segs.len() > u16::MAX as usize {
        return Err(GeometryError::new(
            format!(
                "{} segments; at most {} can be tagged",
                segs.len(),
                u16::MAX
            ),
            Some(segs[u16::MAX as usize].span),
            "merge segments".into(),
        )
        .at(At::Segment(u16::MAX as usize)));
    }
    Ok(())
}

/// Every particle needs a u32 id.
fn check_ids(counts: &KindCounts, case: &Case) -> Result<(), GeometryError> {
    let dp = case.particles.spacing;
    let dim = case.dim;
    let total = [counts.wall, counts.inlet_buffer, counts.outlet_buffer]
        .iter()
        .fold(counts.fluid, |a, &b| a.saturating_add(b));
    if total > u32::MAX as usize {
        return Err(GeometryError::new(
            format!(
                "{} particles exceed the 32-bit id range ({} at most)",
                crate::io::format::num(total as f64),
                u32::MAX
            ),
            None,
            format!(
                "use a spacing of at least {} m (the count scales as dp^-{dim}), or a smaller channel",
                crate::io::format::sig(
                    dp * (total as f64 / u32::MAX as f64).powf(1.0 / dim as f64) * 1.01,
                    3
                )
            ),
        )
        .at(At::Spacing));
    }
    Ok(())
}

/// Bytes of a [`ParticleSet`] per particle (its seven arrays).
pub const SET_BYTES_PER_PARTICLE: usize = 2 * std::mem::size_of::<[f64; 3]>()
    + 2 * std::mem::size_of::<f64>()
    + std::mem::size_of::<Kind>()
    + std::mem::size_of::<u32>()
    + std::mem::size_of::<u16>();

/// Builds the initial particle set of a checked case: its [`plan`], a
/// check that the machine holds it, and the fill.
pub fn build(case: &Case) -> Result<ParticleSet, GeometryError> {
    let Plan {
        domain,
        counts,
        notes,
        runs,
        inlet_velocity,
    } = plan(case)?;
    let total = counts.total();
    check_memory(total)?;
    let fill::Arrays {
        pos,
        vel,
        density,
        mass,
        kind,
        id,
        segment,
    } = fill::particles(&domain, &runs, total, inlet_velocity);
    Ok(ParticleSet {
        pos,
        vel,
        density,
        mass,
        kind,
        id,
        segment,
        domain,
        notes,
    })
}

/// Refuses what the machine cannot hold rather than abort in the allocator.
fn check_memory(total: usize) -> Result<(), GeometryError> {
    let bytes = total as f64 * SET_BYTES_PER_PARTICLE as f64;
    let memory = crate::estimate::machine_memory();
    if bytes > memory.available as f64 {
        return Err(GeometryError::new(
            format!(
                "{} particles need {} for the particle set alone; {} has {} available",
                crate::io::format::num(total as f64),
                crate::estimate::bytes(bytes),
                memory.source,
                crate::estimate::bytes(memory.available as f64)
            ),
            None,
            "use a coarser spacing or a smaller channel (`chan check` gives the size of a run)"
                .into(),
        )
        .at(At::Spacing));
    }
    Ok(())
}

/// The case with every section as built: what the analytic references of
/// the report and of validation take, asked of the same [`plan`] the build
/// follows (so a centred section built n±1 layers is described as built).
pub fn as_built(case: &Case) -> Result<Case, GeometryError> {
    Ok(plan(case)?.domain.as_built(case))
}

/// Whether the engine can run the case on top of building it: the
/// neighbour grid divides a periodic channel into whole cells and needs
/// three, so that a particle never sees its own periodic image.
pub fn runnable(case: &Case) -> Result<(), GeometryError> {
    let h = case.smoothing_length();
    let cell = crate::physics::kernel::cell_size(h);
    let Some(last) = case.channel.segments.last() else {
        return Ok(());
    };
    if !case.is_periodic() {
        return Ok(());
    }
    // The period as the build lays it out and the grid divides it.
    let dp = case.particles.spacing;
    let x0 = case.channel.start;
    let x1 = x0 + (case.length() / dp).round() * dp;
    if crate::engine::grid::periodic_cells(x0, x1, cell) < 3 {
        let s = case.channel.segments.len() - 1;
        let n = periodic_lengths(case)
            .into_iter()
            .fold(0.0f64, f64::max)
            .max((3.0 * cell / dp - 1e-9).ceil());
        let grow = n * dp - case.length();
        return Err(GeometryError::new(
            format!(
                "a periodic channel must be at least three neighbour cells (3 × 2.1h = {}) long to run; it is {}",
                mm(3.0 * cell),
                mm(case.length())
            ),
            Some(last.span),
            format!(
                "make segment `{}` {} long ({} longer: the channel is then {n:.0} dp = {}), or use a finer spacing",
                last.name,
                mm_on_lattice(last.length + grow, dp, case.length() - last.length),
                mm(grow),
                mm_on_lattice(n * dp, dp, 0.0)
            ),
        )
        .at(At::Length(s)));
    }
    Ok(())
}
