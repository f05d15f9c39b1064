//! The run's VTK frames: one particle file per output and the `.pvd`
//! collection that lists them with their times.

use super::RunError;
use crate::engine::State;
use crate::geometry::Domain;
use crate::io::vtk::{self, Collection, PointArray, Values};
use std::path::{Path, PathBuf};

/// VTK frames and their `.pvd` collection, rewritten after every frame.
pub(super) struct Frames {
    dir: PathBuf,
    name: String,
    pvd: Collection,
    /// (time label, file name) of each frame written.
    pub written: Vec<(f64, String)>,
    /// The step of the last frame, so that the final state is not written
    /// twice.
    pub last_step: Option<u64>,
}

impl Frames {
    /// No frame yet; frames of case `name` go to `dir`.
    pub fn new(dir: &Path, name: &str) -> Self {
        Frames {
            dir: dir.to_path_buf(),
            name: name.to_string(),
            pvd: Collection::new(dir.join(format!("{name}.pvd"))),
            written: Vec::new(),
            last_step: None,
        }
    }

    /// Continue after the frames `written` (the last at step `last_step`),
    /// as a checkpoint recorded them.
    pub fn restore(&mut self, written: Vec<(f64, String)>, last_step: Option<u64>) {
        self.pvd = Collection::with_entries(self.pvd.path().to_path_buf(), written.clone());
        self.written = written;
        self.last_step = last_step;
    }

    /// Write the state as the next frame, labelled `time` in the `.pvd`.
    pub fn emit(&mut self, s: &State, time: f64, domain: &Domain) -> Result<(), RunError> {
        let file = format!("{}_{:05}.vtp", self.name, self.written.len());
        let path = self.dir.join(&file);
        write_frame(&path, s, domain)?;
        self.pvd.push(time, &path)?;
        self.written.push((time, file));
        self.last_step = Some(s.step);
        Ok(())
    }
}

/// The segment whose x-range holds x (x wrapped in a periodic domain),
/// clamped to the first/last: the `segment` tag of the particle files.
fn segment_at(domain: &Domain, x: f64) -> u16 {
    let x = domain.wrap_x(x);
    let last = domain.segments.len().saturating_sub(1);
    domain
        .segments
        .iter()
        .position(|r| x < r.x.1)
        .unwrap_or(last) as u16
}

/// Frame arrays of a state: what the particle files carry (kind, velocity,
/// density, mass, id, segment), then pressure and the smoothing length h,
/// which VTK's SPH filters need beside the mass.
fn write_frame(path: &Path, s: &State, domain: &Domain) -> Result<(), RunError> {
    let density: Vec<f64> = s.drho.iter().map(|d| domain.rho0 + d).collect();
    let segment: Vec<u16> = s.pos.iter().map(|p| segment_at(domain, p[0])).collect();
    let h = vec![domain.h; s.len()];
    let arrays = [
        PointArray::new("kind", Values::Kind(&s.kind)),
        PointArray::new("velocity", Values::Vec3(&s.vel)),
        PointArray::new("density", Values::F64(&density)),
        PointArray::new("mass", Values::F64(&s.mass)),
        PointArray::new("id", Values::U32(&s.id)),
        PointArray::new("segment", Values::U16(&segment)),
        PointArray::new("pressure", Values::F64(&s.pressure)),
        PointArray::new("h", Values::F64(&h)),
    ];
    vtk::write_points(path, &s.pos, &arrays)?;
    Ok(())
}
