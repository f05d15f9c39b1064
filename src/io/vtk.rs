//! VTK XML output: particle sets and engine frames as PolyData (`.vtp`, one
//! vertex per particle, positions in f64), time series as a ParaView
//! collection (`.pvd`). Every file is written atomically: to a temporary file
//! in the same directory, then renamed over the target, so a reader
//! (ParaView polling a running case) never sees half a file.
//!
//! The `.vtp` layout is the one VTK's own writer uses by default: every array
//! zlib-compressed in 32 KiB blocks (UInt64 block headers), appended after the
//! XML as raw bytes (`<AppendedData encoding="raw">`). Against inline base64
//! of the uncompressed values this is ~4× smaller. chan writes this one
//! subset itself (no VTK library): it is small, and the crates that write VTK
//! XML either lack appended data or compression, or (vtkio 0.7's release
//! candidates) write an empty extra block when an array is a whole number of
//! blocks long, which VTK reads as a full one. The reader here reads what
//! chan writes, and the inline (base64) arrays chan wrote before.

use crate::geometry::{Kind, ParticleSet};
use base64::Engine as _;
use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum VtkError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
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
    /// VTK's type name and the number of components.
    fn vtk_type(&self) -> (&'static str, usize) {
        match self {
            Values::Kind(_) | Values::U8(_) => ("UInt8", 1),
            Values::U16(_) => ("UInt16", 1),
            Values::U32(_) => ("UInt32", 1),
            Values::I32(_) => ("Int32", 1),
            Values::F32(_) => ("Float32", 1),
            Values::F64(_) => ("Float64", 1),
            Values::Vec3(_) => ("Float64", 3),
        }
    }
    /// The values as little-endian bytes.
    fn bytes(&self) -> Vec<u8> {
        fn le<T: Copy, const N: usize>(v: &[T], f: impl Fn(T) -> [u8; N]) -> Vec<u8> {
            v.iter().flat_map(|&x| f(x)).collect()
        }
        match self {
            Values::Kind(v) => v.iter().map(|&k| k as u8).collect(),
            Values::U8(v) => v.to_vec(),
            Values::U16(v) => le(v, u16::to_le_bytes),
            Values::U32(v) => le(v, u32::to_le_bytes),
            Values::I32(v) => le(v, i32::to_le_bytes),
            Values::F32(v) => le(v, f32::to_le_bytes),
            Values::F64(v) => le(v, f64::to_le_bytes),
            Values::Vec3(v) => v.iter().flatten().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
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

/// Uncompressed bytes per compressed block: VTK's default.
const BLOCK: usize = 32768;

/// One array in VTK's compressed layout: the UInt64 header (number of
/// blocks, block size, size of the last block when partial — 0 when it is
/// full —, each block's compressed size), then the blocks.
fn compress(bytes: &[u8]) -> Vec<u8> {
    use rayon::prelude::*;
    let blocks: Vec<Vec<u8>> = bytes
        .par_chunks(BLOCK)
        .map(|chunk| {
            let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::new(6));
            // Writing to a Vec cannot fail.
            let _ = e.write_all(chunk);
            e.finish().unwrap_or_default()
        })
        .collect();
    let mut out =
        Vec::with_capacity(8 * (3 + blocks.len()) + blocks.iter().map(Vec::len).sum::<usize>());
    let header = [blocks.len(), BLOCK, bytes.len() % BLOCK]
        .into_iter()
        .chain(blocks.iter().map(Vec::len));
    for n in header {
        out.extend_from_slice(&(n as u64).to_le_bytes());
    }
    for b in &blocks {
        out.extend_from_slice(b);
    }
    out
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
    let n = points.len();
    let connectivity: Vec<u8> = (0..n as i64).flat_map(i64::to_le_bytes).collect();
    let offsets: Vec<u8> = (1..=n as i64).flat_map(i64::to_le_bytes).collect();
    let mut xml = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\" compressor=\"vtkZLibDataCompressor\">\n  <PolyData>\n    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n"
    );
    let mut appended: Vec<u8> = Vec::new();
    let mut array = |xml: &mut String,
                     indent: &str,
                     ty: &str,
                     name: &str,
                     comps: usize,
                     bytes: &[u8]| {
        xml.push_str(&format!(
            "{indent}<DataArray type=\"{ty}\" Name=\"{}\" NumberOfComponents=\"{comps}\" format=\"appended\" offset=\"{}\"/>\n",
            xml_escape(name),
            appended.len()
        ));
        appended.extend_from_slice(&compress(bytes));
    };
    xml.push_str("      <PointData>\n");
    for a in arrays {
        let (ty, comps) = a.values.vtk_type();
        array(&mut xml, "        ", ty, a.name, comps, &a.values.bytes());
    }
    xml.push_str("      </PointData>\n      <Points>\n");
    array(
        &mut xml,
        "        ",
        "Float64",
        "Points",
        3,
        &Values::Vec3(points).bytes(),
    );
    xml.push_str("      </Points>\n      <Verts>\n");
    array(
        &mut xml,
        "        ",
        "Int64",
        "connectivity",
        1,
        &connectivity,
    );
    array(&mut xml, "        ", "Int64", "offsets", 1, &offsets);
    xml.push_str(
        "      </Verts>\n    </Piece>\n  </PolyData>\n  <AppendedData encoding=\"raw\">\n   _",
    );
    write_atomic(path, |w| {
        w.write_all(xml.as_bytes())
            .and_then(|_| w.write_all(&appended))
            .and_then(|_| w.write_all(b"\n  </AppendedData>\n</VTKFile>\n"))
            .map_err(io_err(path))
    })
}

/// Writes through `f` atomically (see [`crate::output`]).
fn write_atomic(
    path: &Path,
    f: impl FnOnce(&mut BufWriter<File>) -> Result<(), VtkError>,
) -> Result<(), VtkError> {
    crate::io::atomic::write_atomic_with(path, f, |p, source| VtkError::Io {
        path: p.to_path_buf(),
        source,
    })
}

/// The values of an array read back, in the type they were written in.
#[derive(Debug, Clone, PartialEq)]
pub enum Data {
    U8(Vec<u8>),
    U16(Vec<u16>),
    U32(Vec<u32>),
    I32(Vec<i32>),
    I64(Vec<i64>),
    F32(Vec<f32>),
    F64(Vec<f64>),
}

/// A type [`Data::cast_into`] converts to: every value must be exact in it.
pub trait Scalar: Sized + Copy {
    fn from_f64(v: f64) -> Option<Self>;
}

macro_rules! scalar {
    ($($t:ty),*) => {$(
        impl Scalar for $t {
            fn from_f64(v: f64) -> Option<Self> {
                let x = v as $t;
                (x as f64 == v || (v.is_nan() && (x as f64).is_nan())).then_some(x)
            }
        }
    )*};
}
scalar!(u8, u16, u32, i32, i64, u64, usize, f32, f64);

impl Data {
    pub fn len(&self) -> usize {
        match self {
            Data::U8(v) => v.len(),
            Data::U16(v) => v.len(),
            Data::U32(v) => v.len(),
            Data::I32(v) => v.len(),
            Data::I64(v) => v.len(),
            Data::F32(v) => v.len(),
            Data::F64(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The values as `T`; None when one of them is not exact in `T`.
    pub fn cast_into<T: Scalar>(&self) -> Option<Vec<T>> {
        fn all<S: Copy, T: Scalar>(v: &[S], f: impl Fn(S) -> f64) -> Option<Vec<T>> {
            v.iter().map(|&x| T::from_f64(f(x))).collect()
        }
        match self {
            Data::U8(v) => all(v, f64::from),
            Data::U16(v) => all(v, f64::from),
            Data::U32(v) => all(v, f64::from),
            Data::I32(v) => all(v, f64::from),
            // Ids and offsets: exact below 2^53.
            Data::I64(v) => all(v, |x| x as f64),
            Data::F32(v) => all(v, f64::from),
            Data::F64(v) => all(v, |x| x),
        }
    }
    fn from_le(ty: &str, bytes: &[u8]) -> Option<Data> {
        fn le<T, const N: usize>(b: &[u8], f: impl Fn([u8; N]) -> T) -> Option<Vec<T>> {
            b.len().is_multiple_of(N).then(|| {
                b.chunks_exact(N)
                    .map(|c| f(c.try_into().expect("chunks of N")))
                    .collect()
            })
        }
        Some(match ty {
            "UInt8" => Data::U8(bytes.to_vec()),
            "UInt16" => Data::U16(le(bytes, u16::from_le_bytes)?),
            "UInt32" => Data::U32(le(bytes, u32::from_le_bytes)?),
            "Int32" => Data::I32(le(bytes, i32::from_le_bytes)?),
            "Int64" => Data::I64(le(bytes, i64::from_le_bytes)?),
            "Float32" => Data::F32(le(bytes, f32::from_le_bytes)?),
            "Float64" => Data::F64(le(bytes, f64::from_le_bytes)?),
            _ => return None,
        })
    }
}

/// A point-data array read back from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadArray {
    pub name: String,
    pub num_comp: usize,
    pub data: Data,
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

/// The value of attribute `name` in an XML start tag's text.
fn attr(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(xml_unescape(&tag[start..end]))
}

/// The file's header settings that decide how an array's bytes are laid out.
struct Layout {
    header64: bool,
    zlib: bool,
}

impl Layout {
    /// Reads one array starting at `b`: its header, then its (decompressed)
    /// bytes; also returns how many bytes of `b` it took.
    fn array(&self, b: &[u8]) -> Result<(Vec<u8>, usize), String> {
        let w = if self.header64 { 8 } else { 4 };
        let num = |k: usize| -> Result<usize, String> {
            let s = b
                .get(k * w..(k + 1) * w)
                .ok_or("data ends inside a header")?;
            Ok(if self.header64 {
                u64::from_le_bytes(s.try_into().unwrap()) as usize
            } else {
                u32::from_le_bytes(s.try_into().unwrap()) as usize
            })
        };
        if !self.zlib {
            let n = num(0)?;
            let data = b.get(w..w + n).ok_or("data ends inside an array")?;
            return Ok((data.to_vec(), w + n));
        }
        let (nb, nu, np) = (num(0)?, num(1)?, num(2)?);
        let mut at = (3 + nb) * w;
        let mut out = Vec::new();
        for k in 0..nb {
            let nc = num(3 + k)?;
            let block = b.get(at..at + nc).ok_or("data ends inside a block")?;
            let before = out.len();
            flate2::read::ZlibDecoder::new(block)
                .read_to_end(&mut out)
                .map_err(|e| format!("block {k} does not decompress: {e}"))?;
            let want = if k + 1 == nb && np != 0 { np } else { nu };
            if out.len() - before != want {
                return Err(format!(
                    "block {k} holds {} bytes, its header says {want}",
                    out.len() - before
                ));
            }
            at += nc;
        }
        Ok((out, at))
    }
}

/// Reads a VTK XML PolyData file as chan writes it: its first piece's points
/// and point data, appended (raw) or inline (base64), compressed with zlib or
/// not.
pub fn read_points(path: &Path) -> Result<PointFile, VtkError> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    let err = |m: String| format_err(path, m);
    // The XML ends where the raw appended data starts.
    let marker = b"<AppendedData";
    let (xml_end, appended) = match bytes.windows(marker.len()).position(|w| w == marker) {
        Some(p) => {
            let open = bytes[p..]
                .iter()
                .position(|&c| c == b'_')
                .ok_or_else(|| err("AppendedData without its `_` marker".into()))?;
            let tag = String::from_utf8_lossy(&bytes[p..p + open]);
            if attr(&tag, "encoding").as_deref() != Some("raw") {
                return Err(err("only raw appended data is read".into()));
            }
            (p, Some(&bytes[p + open + 1..]))
        }
        None => (bytes.len(), None),
    };
    let xml =
        std::str::from_utf8(&bytes[..xml_end]).map_err(|_| err("the XML is not UTF-8".into()))?;
    let root = xml
        .split('<')
        .find(|t| t.starts_with("VTKFile"))
        .ok_or_else(|| err("not a VTK XML file".into()))?;
    if attr(root, "type").as_deref() != Some("PolyData") {
        return Err(err("not a PolyData file".into()));
    }
    if attr(root, "byte_order").as_deref() != Some("LittleEndian") {
        return Err(err("only little-endian files are read".into()));
    }
    let layout = Layout {
        header64: attr(root, "header_type").as_deref() == Some("UInt64"),
        zlib: match attr(root, "compressor").as_deref() {
            None => false,
            Some("vtkZLibDataCompressor") => true,
            Some(c) => return Err(err(format!("compressor {c} is not read"))),
        },
    };
    let piece_start = xml
        .find("<Piece")
        .ok_or_else(|| err("PolyData without a piece".into()))?;
    let piece_end = xml[piece_start..]
        .find("</Piece>")
        .map_or(xml.len(), |e| e + piece_start);
    let piece = &xml[piece_start..piece_end];
    let n: usize = attr(piece, "NumberOfPoints")
        .and_then(|v| v.parse().ok())
        .ok_or_else(|| err("a piece without NumberOfPoints".into()))?;
    // Each DataArray: (section it is in, attributes' text, inline text).
    let mut points = None;
    let mut arrays = Vec::new();
    let mut section = "";
    let mut rest = piece;
    while let Some(lt) = rest.find('<') {
        rest = &rest[lt + 1..];
        let gt = rest
            .find('>')
            .ok_or_else(|| err("an unclosed tag".into()))?;
        let tag = &rest[..gt];
        let name = tag.split_whitespace().next().unwrap_or("");
        match name {
            "PointData" | "Points" | "Verts" | "CellData" => section = name,
            "/PointData" | "/Points" | "/Verts" | "/CellData" => section = "",
            "DataArray" if section == "PointData" || section == "Points" => {
                let ty =
                    attr(tag, "type").ok_or_else(|| err("a DataArray without a type".into()))?;
                let aname = attr(tag, "Name").unwrap_or_default();
                let comps: usize = attr(tag, "NumberOfComponents")
                    .map_or(Some(1), |v| v.parse().ok())
                    .ok_or_else(|| err(format!("`{aname}`: bad NumberOfComponents")))?;
                let at = |m: String| err(format!("`{aname}`: {m}"));
                let raw = match attr(tag, "format").as_deref() {
                    Some("appended") => {
                        let data =
                            appended.ok_or_else(|| at("appended, but no AppendedData".into()))?;
                        let off: usize = attr(tag, "offset")
                            .and_then(|v| v.parse().ok())
                            .ok_or_else(|| at("appended without an offset".into()))?;
                        let slice = data
                            .get(off..)
                            .ok_or_else(|| at("offset past the data".into()))?;
                        layout.array(slice).map_err(at)?.0
                    }
                    Some("binary") => {
                        let end = rest[gt..].find('<').map_or(rest.len(), |e| e + gt);
                        let text: String = rest[gt + 1..end].split_whitespace().collect();
                        binary_inline(&layout, &text).map_err(at)?
                    }
                    f => return Err(at(format!("format {f:?} is not read"))),
                };
                let data = Data::from_le(&ty, &raw).ok_or_else(|| {
                    at(format!("type {ty} is not read, or its bytes do not fit it"))
                })?;
                if data.len() != n * comps {
                    return Err(at(format!(
                        "{} values for {n} points of {comps} components",
                        data.len()
                    )));
                }
                if section == "Points" {
                    points = Some(data);
                } else {
                    arrays.push(ReadArray {
                        name: aname,
                        num_comp: comps,
                        data,
                    });
                }
            }
            _ => {}
        }
        rest = &rest[gt..];
    }
    let coords: Vec<f64> = points
        .ok_or_else(|| err("a piece without points".into()))?
        .cast_into()
        .ok_or_else(|| err("points are not numbers".into()))?;
    if coords.len() != 3 * n {
        return Err(err("point coordinates are not triples".into()));
    }
    let points = coords.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    Ok(PointFile { points, arrays })
}

/// An inline `format="binary"` array: base64 of the header and the data
/// (compressed: the header and the blocks are encoded separately).
fn binary_inline(layout: &Layout, text: &str) -> Result<Vec<u8>, String> {
    let b64 = base64::engine::general_purpose::STANDARD;
    let decode = |s: &str| b64.decode(s).map_err(|e| format!("bad base64: {e}"));
    let w = if layout.header64 { 8 } else { 4 };
    let chars = |bytes: usize| 4 * bytes.div_ceil(3);
    if !layout.zlib {
        let all = decode(text)?;
        return layout.array(&all).map(|(d, _)| d);
    }
    // The first three numbers give the block count, hence the header's size.
    let first = decode(text.get(..chars(3 * w)).ok_or("short header")?)?;
    let nb = if layout.header64 {
        u64::from_le_bytes(first[..8].try_into().unwrap()) as usize
    } else {
        u32::from_le_bytes(first[..4].try_into().unwrap()) as usize
    };
    let head_chars = chars((3 + nb) * w);
    let mut bytes = decode(text.get(..head_chars).ok_or("short header")?)?;
    bytes.extend(decode(&text[head_chars..])?);
    layout.array(&bytes).map(|(d, _)| d)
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
    fn cast<T: Scalar>(path: &Path, a: &ReadArray) -> Result<Vec<T>, VtkError> {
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
    /// A collection that already lists `entries` (a resumed run's frames),
    /// rewritten at the next push.
    pub fn with_entries(path: impl Into<PathBuf>, entries: Vec<(f64, String)>) -> Self {
        Collection {
            path: path.into(),
            entries,
        }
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
