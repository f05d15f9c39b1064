//! VTK XML output: particle sets and engine frames as PolyData (`.vtp`, one
//! vertex per particle, base64 binary, positions in f64), time series as a
//! ParaView collection (`.pvd`). Every file is written atomically: to a
//! temporary file in the same directory, then renamed over the target, so a
//! reader (ParaView polling a running case) never sees half a file.

use crate::geometry::{Kind, ParticleSet};
use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, DataArray, DataSet, ElementType, PolyDataPiece, Version,
    VertexNumbers, Vtk,
};
use vtkio::IOBuffer;

#[derive(Debug, thiserror::Error)]
pub enum VtkError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {source}", path.display())]
    Vtk { path: PathBuf, source: vtkio::Error },
    #[error("{}: {message}", path.display())]
    Format { path: PathBuf, message: String },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> VtkError + '_ {
    move |source| VtkError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn format_err(path: &Path, message: impl Into<String>) -> VtkError {
    VtkError::Format {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Borrowed values of one point-data array, one entry (or one triple) per point.
#[derive(Debug, Clone, Copy)]
pub enum Values<'a> {
    Kind(&'a [Kind]),
    U8(&'a [u8]),
    U16(&'a [u16]),
    U32(&'a [u32]),
    I32(&'a [i32]),
    F32(&'a [f32]),
    F64(&'a [f64]),
    /// Three components (a vector: velocity, force, ...).
    Vec3(&'a [[f64; 3]]),
}

impl Values<'_> {
    /// Number of points covered.
    pub fn len(&self) -> usize {
        match self {
            Values::Kind(v) => v.len(),
            Values::U8(v) => v.len(),
            Values::U16(v) => v.len(),
            Values::U32(v) => v.len(),
            Values::I32(v) => v.len(),
            Values::F32(v) => v.len(),
            Values::F64(v) => v.len(),
            Values::Vec3(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn to_data_array(self, name: &str) -> DataArray {
        let scalars = DataArray::scalars(name, 1);
        match self {
            Values::Kind(v) => scalars.with_data(v.iter().map(|&k| k as u8).collect::<Vec<u8>>()),
            Values::U8(v) => scalars.with_data(v.to_vec()),
            Values::U16(v) => scalars.with_data(v.to_vec()),
            Values::U32(v) => scalars.with_data(v.to_vec()),
            Values::I32(v) => scalars.with_data(v.to_vec()),
            Values::F32(v) => scalars.with_data(v.to_vec()),
            Values::F64(v) => scalars.with_data(v.to_vec()),
            Values::Vec3(v) => DataArray::vectors(name).with_data(flatten(v)),
        }
    }
}

fn flatten(v: &[[f64; 3]]) -> Vec<f64> {
    v.iter().flatten().copied().collect()
}

/// A named point-data array to write.
#[derive(Debug, Clone, Copy)]
pub struct PointArray<'a> {
    pub name: &'a str,
    pub values: Values<'a>,
}

impl<'a> PointArray<'a> {
    pub fn new(name: &'a str, values: Values<'a>) -> Self {
        PointArray { name, values }
    }
}

/// The arrays every particle file carries: kind, velocity, density, mass, id,
/// segment. A frame writer appends its own (pressure, ...) to these.
pub fn particle_arrays(set: &ParticleSet) -> Vec<PointArray<'_>> {
    vec![
        PointArray::new("kind", Values::Kind(&set.kind)),
        PointArray::new("velocity", Values::Vec3(&set.vel)),
        PointArray::new("density", Values::F64(&set.density)),
        PointArray::new("mass", Values::F64(&set.mass)),
        PointArray::new("id", Values::U32(&set.id)),
        PointArray::new("segment", Values::U16(&set.segment)),
    ]
}

/// Writes the particle set as `.vtp`.
pub fn write_particles(path: &Path, set: &ParticleSet) -> Result<(), VtkError> {
    write_points(path, &set.pos, &particle_arrays(set))
}

/// Writes points as vertices with the given point-data arrays, as VTK XML
/// PolyData. Every array must have one entry per point.
pub fn write_points(
    path: &Path,
    points: &[[f64; 3]],
    arrays: &[PointArray<'_>],
) -> Result<(), VtkError> {
    for a in arrays {
        if a.values.len() != points.len() {
            return Err(format_err(
                path,
                format!(
                    "array `{}` has {} values for {} points",
                    a.name,
                    a.values.len(),
                    points.len()
                ),
            ));
        }
    }
    let n = points.len() as u64;
    let piece = PolyDataPiece {
        points: IOBuffer::F64(flatten(points)),
        verts: Some(VertexNumbers::XML {
            connectivity: (0..n).collect(),
            offsets: (1..=n).collect(),
        }),
        data: Attributes {
            point: arrays
                .iter()
                .map(|a| Attribute::DataArray(a.values.to_data_array(a.name)))
                .collect(),
            cell: Vec::new(),
        },
        ..Default::default()
    };
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        title: String::new(),
        byte_order: ByteOrder::LittleEndian,
        data: DataSet::inline(piece),
        file_path: None,
    };
    write_atomic(path, |w| {
        vtk.write_xml(w).map_err(|source| VtkError::Vtk {
            path: path.to_path_buf(),
            source,
        })
    })
}

/// Writes through `f` atomically (see [`crate::output`]).
fn write_atomic(
    path: &Path,
    f: impl FnOnce(&mut BufWriter<File>) -> Result<(), VtkError>,
) -> Result<(), VtkError> {
    crate::output::write_atomic_with(path, f, |p, source| VtkError::Io {
        path: p.to_path_buf(),
        source,
    })
}

/// A point-data array read back from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadArray {
    pub name: String,
    pub num_comp: usize,
    pub data: IOBuffer,
}

/// Points and point-data arrays of a `.vtp` file.
#[derive(Debug, Clone, PartialEq)]
pub struct PointFile {
    pub points: Vec<[f64; 3]>,
    pub arrays: Vec<ReadArray>,
}

impl PointFile {
    pub fn array(&self, name: &str) -> Option<&ReadArray> {
        self.arrays.iter().find(|a| a.name == name)
    }
}

/// Reads a VTK XML PolyData file: its first piece's points and point data.
pub fn read_points(path: &Path) -> Result<PointFile, VtkError> {
    let file = File::open(path).map_err(io_err(path))?;
    let vtk = Vtk::parse_xml(BufReader::new(file)).map_err(|source| VtkError::Vtk {
        path: path.to_path_buf(),
        source,
    })?;
    let piece = match vtk.data {
        DataSet::PolyData { pieces, .. } => pieces
            .into_iter()
            .next()
            .ok_or_else(|| format_err(path, "PolyData without a piece"))?,
        _ => return Err(format_err(path, "not a PolyData file")),
    };
    let piece = piece
        .into_loaded_piece_data(None)
        .map_err(|e| VtkError::Vtk {
            path: path.to_path_buf(),
            source: vtkio::Error::Load(e),
        })?;
    let coords = piece
        .points
        .cast_into::<f64>()
        .ok_or_else(|| format_err(path, "points are not numbers"))?;
    if coords.len() % 3 != 0 {
        return Err(format_err(path, "point coordinates are not triples"));
    }
    let points = coords.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let arrays = piece
        .data
        .point
        .into_iter()
        .filter_map(|a| match a {
            Attribute::DataArray(DataArray { name, elem, data }) => Some(ReadArray {
                name,
                num_comp: ElementType::num_comp(&elem) as usize,
                data,
            }),
            Attribute::Field { .. } => None,
        })
        .collect();
    Ok(PointFile { points, arrays })
}

/// The particle arrays of a `.vtp` file written by [`write_particles`].
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleArrays {
    pub pos: Vec<[f64; 3]>,
    pub vel: Vec<[f64; 3]>,
    pub density: Vec<f64>,
    pub mass: Vec<f64>,
    pub kind: Vec<Kind>,
    pub id: Vec<u32>,
    pub segment: Vec<u16>,
}

/// Reads back a file written by [`write_particles`] (or a frame with the
/// same arrays plus others, which are ignored here).
pub fn read_particles(path: &Path) -> Result<ParticleArrays, VtkError> {
    let f = read_points(path)?;
    let n = f.points.len();
    let get = |name: &str, comp: usize| -> Result<&ReadArray, VtkError> {
        let a = f
            .array(name)
            .ok_or_else(|| format_err(path, format!("no `{name}` array")))?;
        if a.num_comp != comp || a.data.len() != n * comp {
            return Err(format_err(
                path,
                format!(
                    "`{name}` has {} values of {} components for {n} points",
                    a.data.len(),
                    a.num_comp
                ),
            ));
        }
        Ok(a)
    };
    fn cast<T: vtkio::model::Scalar>(path: &Path, a: &ReadArray) -> Result<Vec<T>, VtkError> {
        a.data
            .cast_into::<T>()
            .ok_or_else(|| format_err(path, format!("`{}` does not fit its type", a.name)))
    }
    let vel: Vec<f64> = cast(path, get("velocity", 3)?)?;
    let kind = cast::<u8>(path, get("kind", 1)?)?
        .into_iter()
        .map(|k| Kind::from_u8(k).ok_or_else(|| format_err(path, format!("unknown kind {k}"))))
        .collect::<Result<_, _>>()?;
    Ok(ParticleArrays {
        vel: vel.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        density: cast(path, get("density", 1)?)?,
        mass: cast(path, get("mass", 1)?)?,
        kind,
        id: cast(path, get("id", 1)?)?,
        segment: cast(path, get("segment", 1)?)?,
        pos: f.points,
    })
}

/// A ParaView collection (`.pvd`): simulated time → frame file. Each
/// [`push`](Collection::push) rewrites the file atomically, so it is valid
/// after every frame, also when a run is interrupted.
#[derive(Debug, Clone, PartialEq)]
pub struct Collection {
    path: PathBuf,
    entries: Vec<(f64, String)>,
}

impl Collection {
    /// A new, empty collection at `path` (nothing is written until a push).
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Collection {
            path: path.into(),
            entries: Vec::new(),
        }
    }
    /// Records a frame written at `file` for time `time` (s) and rewrites the
    /// collection. A file inside the collection's directory is recorded
    /// relative to it, so the output directory can be moved as a whole.
    pub fn push(&mut self, time: f64, file: &Path) -> Result<(), VtkError> {
        let dir = self.path.parent().unwrap_or(Path::new(""));
        let rel = file.strip_prefix(dir).unwrap_or(file);
        self.entries
            .push((time, rel.to_string_lossy().into_owned()));
        write_pvd(&self.path, &self.entries)
    }
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Writes a `.pvd` collection of (time, file) entries, files as given
/// (normally relative to the `.pvd`).
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<(), VtkError> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, file) in entries {
        if !t.is_finite() {
            return Err(format_err(
                path,
                format!("time {t} of `{file}` is not finite"),
            ));
        }
        // `{}` of an f64 is its shortest exact decimal, so times read back equal.
        s.push_str(&format!(
            "    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
            xml_escape(file)
        ));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    write_atomic(path, |w| w.write_all(s.as_bytes()).map_err(io_err(path)))
}

/// Reads the (time, file) entries of a `.pvd` written by [`write_pvd`].
pub fn read_pvd(path: &Path) -> Result<Vec<(f64, String)>, VtkError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let attr = |tag: &str, name: &str| -> Option<String> {
        let key = format!(" {name}=\"");
        let start = tag.find(&key)? + key.len();
        let end = tag[start..].find('"')? + start;
        Some(xml_unescape(&tag[start..end]))
    };
    let mut out = Vec::new();
    for tag in text.split('<').filter(|t| t.starts_with("DataSet ")) {
        let t = attr(tag, "timestep")
            .and_then(|t| t.parse::<f64>().ok())
            .ok_or_else(|| format_err(path, "DataSet without a numeric timestep"))?;
        let file = attr(tag, "file").ok_or_else(|| format_err(path, "DataSet without a file"))?;
        out.push((t, file));
    }
    Ok(out)
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

fn xml_unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}
