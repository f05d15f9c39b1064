//! `initial from "DIR" [scale K]` (and `chan run --from DIR`): the run starts
//! from another run's last frame, its velocities and pressures times K
//! (Stokes flow is linear: a steady state scaled by the ratio of forces is
//! the next force's steady state to first order). The pressure, not the
//! density deviation, is what scales: `sound auto` picks c0 from the
//! pressure drop, so a sweep's points run at different sound speeds (c0²
//! goes as the force), and ρ − ρ0 times K would put K·c²/c0² of the
//! pressure in. The frame's pressures come from its own run's EOS (the
//! sound speed its `report.json` gives; without one, this run's).
//!
//! The frame must be of the same particles as the built set. The test, in
//! this order: the run's `report.json` (where there is one) names the same
//! dimension and spacing; every particle has the built particle mass
//! (ρ0·dp^dim: the spacing and the density); the walls, which never move,
//! are the built walls, id for id, each at its built y and z to 1e-6 dp and
//! its built x to half a spacing (that pins every section, length, step,
//! alignment and wall layer, which move walls by whole spacings on the same
//! lattice; an inlet/outlet run from the developed start moved its walls
//! along x by a fraction of one, see `developed`); a
//! periodic frame holds the built fluid ids and no buffers; an inlet/outlet
//! frame (whose buffers create and remove particles) has unique ids and
//! every mobile particle inside the built fluid region, to half a spacing.

use super::InitialError;
use crate::geometry::{Kind, ParticleSet};
use crate::io::format::num;
use crate::io::vtk;
use crate::physics::eos::Eos;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// How far a wall particle may sit from its built position across the
/// channel (y, z) and along it (x), in spacings.
const WALL_TOLERANCE: [f64; 2] = [1e-6, 0.5];

fn fix() -> String {
    "start from a run of this case's geometry and spacing (its output directory), or start \
     from `initial rest` or `initial developed`"
        .into()
}

/// The last frame a run wrote in `dir`: the last entry of the `.pvd` of
/// the case its `report.json` names, else of the only `.pvd` there.
pub fn last_frame(dir: &Path) -> Result<PathBuf, InitialError> {
    if !dir.is_dir() {
        return Err(InitialError::new(
            format!("cannot start from {}: no such directory", dir.display()),
            "name the output directory of a finished run (relative to the working directory)",
        ));
    }
    let named = report(dir)
        .and_then(|r| {
            r["case"]["name"]
                .as_str()
                .map(|n| dir.join(format!("{n}.pvd")))
        })
        .filter(|p| p.is_file());
    let pvd = match named {
        Some(p) => p,
        None => {
            let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
                .map_err(|e| {
                    InitialError::new(format!("cannot read {}: {e}", dir.display()), fix())
                })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "pvd"))
                .collect();
            found.sort();
            match found.len() {
                1 => found.remove(0),
                0 => {
                    return Err(InitialError::new(
                        format!("cannot start from {}: it holds no frames (no .pvd)", dir.display()),
                        "the run to start from must write frames: give it `vtk every <interval>` in `output`",
                    ))
                }
                n => {
                    return Err(InitialError::new(
                        format!(
                            "cannot start from {}: {n} frame collections (.pvd) and no report.json to say which run",
                            dir.display()
                        ),
                        "start from a directory that holds one run",
                    ))
                }
            }
        }
    };
    let entries = vtk::read_pvd(&pvd).map_err(|e| InitialError::new(e.to_string(), fix()))?;
    let Some((_, file)) = entries.last() else {
        return Err(InitialError::new(
            format!("cannot start from {}: it lists no frame", pvd.display()),
            "start from a run that wrote at least one frame",
        ));
    };
    Ok(pvd.parent().unwrap_or(dir).join(file))
}

/// The run's report, where there is one that reads.
fn report(dir: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("report.json")).ok()?;
    serde_json::from_str(&text).ok()
}

/// Why a warm start from `dir` will not start where `dir`'s run stopped:
/// `dir`'s run had the packing off and this case has it on. Such a run's
/// pressure lives in its densities, not in its packing (an uncompressed
/// one), and the relaxation toward the summation density erases it within
/// ~1000 steps: the module's resistance goes with it, and the flow surges
/// until a compressed packing carries the pressure again. None where the
/// packings agree, where this case has none, or where `dir` has no report
/// to say.
pub fn packing_change(dir: &Path, shifting_here: bool) -> Option<String> {
    let r = report(dir)?;
    let c = &r["case"];
    // Reports before `shifting` was recorded had it on with an inlet only.
    let there = c["shifting"]
        .as_bool()
        .or_else(|| c["periodic"].as_bool().map(|p| !p))?;
    (shifting_here && !there).then(|| {
        format!(
            "the run in {} had `shifting off`: its pressure lives in its densities, which this run's \
             relaxation toward the summation density erases within ~1000 steps, so the flow surges \
             before it settles (the 3D expansion/contraction module: the wide part's flow rate up 90% \
             at 0.15 s, within 1.3% of the narrow part's at 1.7 s); start from a run with \
             `shifting on`, or from `initial developed`, which lays a packing compressed to carry its \
             pressure",
            dir.display()
        )
    })
}

fn mismatch(dir: &Path, what: String) -> InitialError {
    InitialError::new(
        format!(
            "cannot start from {}: its particles are not this case's: {what}",
            dir.display()
        ),
        fix(),
    )
}

/// Replaces the built set's particles by `dir`'s last frame, scaled; `eos`
/// is this run's.
pub(super) fn apply(
    set: &mut ParticleSet,
    dir: &Path,
    scale: f64,
    eos: &Eos,
) -> Result<(), InitialError> {
    let frame_path = last_frame(dir)?;
    let d = &set.domain;
    let mut source = *eos;
    if let Some(r) = report(dir) {
        if let Some(c) = r["sound_speed"].as_f64().filter(|c| *c > 0.0) {
            source = Eos::new(eos.rho0, c);
        }
        let (rdim, rdp) = (r["case"]["dim"].as_u64(), r["case"]["dp"].as_f64());
        if let Some(rdim) = rdim.filter(|&n| n as usize != d.dim) {
            return Err(mismatch(
                dir,
                format!("it ran in {rdim}D, this case is {}D", d.dim),
            ));
        }
        if let Some(rdp) = rdp.filter(|&v| ((v - d.dp) / d.dp).abs() > 1e-9) {
            return Err(mismatch(
                dir,
                format!(
                    "it ran at spacing {} m, this case at {} m",
                    num(rdp),
                    num(d.dp)
                ),
            ));
        }
    }
    let f =
        vtk::read_particles(&frame_path).map_err(|e| InitialError::new(e.to_string(), fix()))?;
    let n = f.pos.len();
    if let Some(i) =
        (0..n).find(|&i| ((f.mass[i] - d.particle_mass) / d.particle_mass).abs() > 1e-9)
    {
        return Err(mismatch(
            dir,
            format!(
                "particle {} has mass {}, this case's particles {} (ρ0·dp^{}: the spacing or the density differs)",
                f.id[i],
                num(f.mass[i]),
                num(d.particle_mass),
                d.dim
            ),
        ));
    }
    // The walls, id for id.
    let built: HashMap<u32, [f64; 3]> = (0..set.len())
        .filter(|&i| set.kind[i] == Kind::Wall)
        .map(|i| (set.id[i], set.pos[i]))
        .collect();
    let walls: Vec<usize> = (0..n).filter(|&i| f.kind[i] == Kind::Wall).collect();
    if walls.len() != built.len() {
        return Err(mismatch(
            dir,
            format!(
                "{} wall particles there, {} here (the sections, lengths, wall layers or spacing differ)",
                walls.len(),
                built.len()
            ),
        ));
    }
    let [across, along] = WALL_TOLERANCE.map(|t| t * d.dp);
    for &i in &walls {
        let here = built.get(&f.id[i]);
        let off = here.map(|q| {
            let p = f.pos[i];
            (q[0] - p[0]).abs() > along || (1..3).any(|a| (q[a] - p[a]).abs() > across)
        });
        if off.unwrap_or(true) {
            let p = f.pos[i];
            return Err(mismatch(
                dir,
                format!(
                    "wall particle {} at ({:.6e}, {:.6e}, {:.6e}) m is {} here (the geometry differs)",
                    f.id[i],
                    p[0],
                    p[1],
                    p[2],
                    here.map_or("not a wall".into(), |q| format!(
                        "at ({:.6e}, {:.6e}, {:.6e}) m",
                        q[0], q[1], q[2]
                    ))
                ),
            ));
        }
    }
    let mobile = |k: Kind| k != Kind::Wall;
    if d.periodic_x.is_some() {
        let mut here: Vec<u32> = (0..set.len())
            .filter(|&i| mobile(set.kind[i]))
            .map(|i| set.id[i])
            .collect();
        let mut there: Vec<u32> = (0..n)
            .filter(|&i| mobile(f.kind[i]))
            .map(|i| f.id[i])
            .collect();
        here.sort_unstable();
        there.sort_unstable();
        if here != there || (0..n).any(|i| f.kind[i] != Kind::Wall && f.kind[i] != Kind::Fluid) {
            return Err(mismatch(
                dir,
                format!(
                    "{} fluid particles there, {} here, or other ids (the channel differs)",
                    there.len(),
                    here.len()
                ),
            ));
        }
    } else {
        let mut ids = f.id.clone();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(mismatch(dir, format!("id {} is there twice", w[0])));
        }
        let margin = 0.5 * d.dp;
        let inside = |p: [f64; 3]| {
            d.regions().any(|r| {
                p[0] >= r.x.0 - margin
                    && p[0] <= r.x.1 + margin
                    && p[1] >= r.y.0 - margin
                    && p[1] <= r.y.1 + margin
                    && (d.dim == 2 || (p[2] >= r.z.0 - margin && p[2] <= r.z.1 + margin))
            })
        };
        if let Some(i) = (0..n).find(|&i| mobile(f.kind[i]) && !inside(f.pos[i])) {
            let p = f.pos[i];
            return Err(mismatch(
                dir,
                format!(
                    "{} particle {} at ({:.6e}, {:.6e}, {:.6e}) m is outside this case's fluid (the geometry differs)",
                    f.kind[i].name(),
                    f.id[i],
                    p[0],
                    p[1],
                    p[2]
                ),
            ));
        }
    }
    // Walls first, then by id: the order geometry builds (a frame is in the
    // engine's cell-sorted order).
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_unstable_by_key(|&i| (f.kind[i] != Kind::Wall, f.id[i]));
    let rho0 = d.rho0;
    set.pos = order.iter().map(|&i| f.pos[i]).collect();
    set.vel = order.iter().map(|&i| f.vel[i].map(|v| v * scale)).collect();
    set.density = order
        .iter()
        .map(|&i| rho0 + density_deviation(f.density[i] - rho0, scale, &source, eos))
        .collect();
    set.mass = order.iter().map(|&i| f.mass[i]).collect();
    set.kind = order.iter().map(|&i| f.kind[i]).collect();
    set.id = order.iter().map(|&i| f.id[i]).collect();
    set.segment = order.iter().map(|&i| f.segment[i]).collect();
    Ok(())
}

/// ρ − ρ0 under `to` whose pressure is `scale` times the one `drho` has
/// under `from`; the deviation itself where nothing changes, so that a run
/// continued from its own frame starts bit for bit where it stopped.
fn density_deviation(drho: f64, scale: f64, from: &Eos, to: &Eos) -> f64 {
    if scale == 1.0 && from.c0 == to.c0 {
        drho
    } else {
        to.drho(scale * from.pressure(drho))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pressure_scales_not_the_density_deviation() {
        // A force twice as strong: `sound auto` gives c0² twice as large.
        let (from, to) = (Eos::new(1000.0, 0.03), Eos::new(1000.0, 0.03 * 2f64.sqrt()));
        for drho in [-2e-3, 1e-6, 0.5e-3] {
            let d = density_deviation(drho, 2.0, &from, &to);
            let want = 2.0 * from.pressure(drho);
            assert!(
                (to.pressure(d) - want).abs() <= 1e-12 * want.abs(),
                "{drho}"
            );
            // The density deviation stays about what it was: 2/2.
            assert!((d - drho).abs() < 1e-3 * drho.abs(), "{drho} → {d}");
        }
    }

    #[test]
    fn a_run_continued_from_its_own_frame_keeps_its_densities_bit_for_bit() {
        let e = Eos::new(1000.0, 0.05);
        for drho in [-1e-3, 0.0, 3.7e-7] {
            assert_eq!(
                density_deviation(drho, 1.0, &e, &e).to_bits(),
                drho.to_bits()
            );
        }
    }
}
