//! NRRD volumes (`.nrrd` with attached data, `.nhdr` with a detached data file), read
//! by our own code: no well-kept crate exists, and the format is a text header over a
//! payload mdwt already knows how to decode.
//!
//! - **Encodings**: `raw` (memory-mapped where the voxels can be used in place), `gzip`
//!   (`gz`), `ascii` (`text`, `txt`) and `hex`; `bzip2` and others are refused by name.
//!   `line skip` and `byte skip` (including `-1`, data at the end) are honoured.
//! - **Types**: every NRRD integer and float type; 64-bit integers become `float64`.
//! - **Axes**: `dimension` 2 to 4. A non-spatial axis (by `kinds`, or `none` in
//!   `space directions`; without either, the first axis of a 4-D file) holds channels:
//!   first (interleaved, as Teem writes vectors and colours) or last (one volume after
//!   another). The other axes are x, y, z (a 2-D image is one slice thick).
//! - **Placement**: `space directions` and `space origin` give the frame (NRRD's origin
//!   is the centre of the first sample, whatever the centering): sample `n` lies at
//!   `origin + Σ nᵢ·dᵢ`, and the instance transform puts mdwt's voxel centres there (see
//!   [`volume_file`](crate::volume_file)). `LPS` and `LAS` spaces are turned into RAS+
//!   (x, and y for LPS, negated) so that an NRRD and a NIfTI of one head line up. Without
//!   directions, `spacings` give the voxel size and the volume sits at the origin.
//! - **Detached data** (`data file`) resolves inside the header's folder only: absolute
//!   paths and `..` are refused, as for glTF URIs. `LIST` and formatted multi-file data
//!   are refused.

use crate::decode::{ArraySink, Conversion, DecodeError, Endian, Layout, SrcType};
use crate::error::{IoError, Result};
use crate::rows::StoredVoxels;
use crate::source::{InputFile, check_memory, decode_error, payload_bytes};
use crate::volume_file::{
    Frame, Placement, VolumeFile, VolumeFileLayout, VolumeFormat, array_channels, array_layouts,
};
use glam::{Mat3, UVec3, Vec3};
use mdwt_core::ScalarType;
use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

/// Longest header read before giving up on finding its end.
const MAX_HEADER: usize = 1 << 20;
const MAX_DEFLATE_RATIO: u64 = 1032;

fn bad(path: &Path, problem: impl Into<String>) -> IoError {
    IoError::Invalid {
        origin: path.display().to_string(),
        problem: problem.into(),
    }
}

/// A parsed header: its fields (keys lower-case) and where the attached data starts.
struct Header {
    fields: HashMap<String, String>,
    /// Byte offset just after the blank line; `None` when the header runs to the end.
    data_start: Option<u64>,
}

fn parse_header(path: &Path, bytes: &[u8], file_len: u64) -> Result<Header> {
    let mut fields = HashMap::new();
    let mut pos = 0usize;
    let mut first = true;
    let mut data_start = None;
    while pos < bytes.len() {
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map(|i| pos + i);
        let line_end = end.unwrap_or(bytes.len());
        let raw = &bytes[pos..line_end];
        let next = end.map_or(bytes.len(), |e| e + 1);
        let line = std::str::from_utf8(raw)
            .map_err(|_| bad(path, "the header is not text"))?
            .trim_end_matches('\r');
        if first {
            if !line.starts_with("NRRD000") {
                return Err(bad(path, "not an NRRD file (no NRRD000x magic)"));
            }
            first = false;
        } else if line.is_empty() {
            data_start = Some(next as u64);
            break;
        } else if line.starts_with('#') {
        } else if let Some((k, v)) = line.split_once(": ") {
            fields.insert(k.trim().to_ascii_lowercase(), v.trim().to_string());
        } else if line.contains(":=") {
            // key/value pairs: not needed to read the voxels.
        } else {
            return Err(bad(
                path,
                format!("header line `{line}` is not `field: value`"),
            ));
        }
        if end.is_none() {
            break;
        }
        pos = next;
    }
    if first {
        return Err(bad(path, "not an NRRD file (empty)"));
    }
    if data_start.is_none()
        && bytes.len() as u64 >= MAX_HEADER as u64
        && file_len > MAX_HEADER as u64
    {
        return Err(bad(
            path,
            format!("no end of header within {MAX_HEADER} bytes"),
        ));
    }
    Ok(Header { fields, data_start })
}

fn src_type(path: &Path, name: &str) -> Result<SrcType> {
    use ScalarType::*;
    let n = name.to_ascii_lowercase();
    Ok(match n.as_str() {
        "signed char" | "int8" | "int8_t" => SrcType::Spec(I8),
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => SrcType::Spec(U8),
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            SrcType::Spec(I16)
        }
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => {
            SrcType::Spec(U16)
        }
        "int" | "signed int" | "int32" | "int32_t" => SrcType::Spec(I32),
        "uint" | "unsigned int" | "uint32" | "uint32_t" => SrcType::Spec(U32),
        "longlong"
        | "long long"
        | "long long int"
        | "signed long long"
        | "signed long long int"
        | "int64"
        | "int64_t" => SrcType::I64,
        "ulonglong" | "unsigned long long" | "unsigned long long int" | "uint64" | "uint64_t" => {
            SrcType::U64
        }
        "float" => SrcType::Spec(F32),
        "double" => SrcType::Spec(F64),
        _ => return Err(bad(path, format!("type `{name}` is not supported"))),
    })
}

/// `(a,b,c)` as numbers.
fn parse_vector(s: &str) -> Option<Vec<f64>> {
    let inner = s.trim().strip_prefix('(')?.strip_suffix(')')?;
    inner
        .split(',')
        .map(|x| x.trim().parse::<f64>().ok())
        .collect()
}

/// The space-direction entries: one per axis, `None` for `none`.
fn parse_directions(path: &Path, s: &str, n: usize) -> Result<Vec<Option<Vec<f64>>>> {
    let mut out = Vec::new();
    let mut rest = s.trim();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("none") {
            out.push(None);
            rest = r.trim_start();
        } else if rest.starts_with('(') {
            let close = rest
                .find(')')
                .ok_or_else(|| bad(path, format!("space directions `{s}`: unclosed vector")))?;
            let v = parse_vector(&rest[..=close])
                .ok_or_else(|| bad(path, format!("space directions `{s}`: bad vector")))?;
            out.push(Some(v));
            rest = rest[close + 1..].trim_start();
        } else {
            return Err(bad(path, format!("space directions `{s}` is malformed")));
        }
    }
    if out.len() != n {
        return Err(bad(
            path,
            format!("space directions has {} entries for {n} axes", out.len()),
        ));
    }
    Ok(out)
}

fn is_spatial_kind(k: &str) -> bool {
    matches!(
        k.to_ascii_lowercase().as_str(),
        "domain" | "space" | "???" | "none"
    )
}

/// Resolves a detached data file inside the header's folder.
fn data_path(path: &Path, name: &str) -> Result<PathBuf> {
    let rel = Path::new(name);
    if rel.is_absolute()
        || rel
            .components()
            .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(bad(
            path,
            format!(
                "data file `{name}` lies outside the header's folder; only paths inside it are read"
            ),
        ));
    }
    let dir = path.parent().unwrap_or(Path::new("."));
    let full = dir.join(rel);
    // A symbolic link may still lead out of the folder.
    if let (Ok(d), Ok(f)) = (dir.canonicalize(), full.canonicalize()) {
        if !f.starts_with(&d) {
            return Err(bad(
                path,
                format!(
                    "data file `{name}` lies outside the header's folder; only paths inside it are read"
                ),
            ));
        }
    }
    Ok(full)
}

/// Loads an NRRD file (see the module docs).
pub fn load(path: &Path) -> Result<VolumeFile> {
    load_input(InputFile::open(path)?)
}

/// Loads an NRRD file's bytes already in memory (`.nrrd`, or the `.nhdr` of detached
/// data) as [`load`] loads the file `path`: `path` names the input in messages, and a
/// `data file` is read from its folder (only from inside it, as for a file).
pub fn load_from_bytes(path: &Path, bytes: Vec<u8>) -> Result<VolumeFile> {
    load_input(InputFile::from_bytes(path, bytes))
}

fn load_input(input: InputFile) -> Result<VolumeFile> {
    // Errors about a detached data file also name the header that points to it.
    let path = input.path.clone();
    load_file(input).map_err(|e| crate::error::in_file(&path, e))
}

/// What an NRRD header says of its voxels and their placement: the part of loading
/// that reading by offset ([`open`]) shares with the whole-file load.
struct Described {
    src: SrcType,
    endian: Endian,
    encoding: String,
    comps: usize,
    count: usize,
    dims: UVec3,
    layout: Layout,
    payload: u64,
    out_bytes: u64,
    placement: Placement,
    /// The file holding the payload (the header's own, or its `data file`).
    data_in: InputFile,
    data_name: PathBuf,
    detached: bool,
    /// Where the payload starts, `line skip` applied (not yet `byte skip`).
    offset: u64,
    byte_skip: i64,
    units: Option<String>,
    warnings: Vec<String>,
}

fn describe(mut input: InputFile) -> Result<Described> {
    let path = input.path.clone();
    let path = path.as_path();
    let head = input.prefix(MAX_HEADER)?;
    let h = parse_header(path, &head, input.len)?;
    let get = |k: &str| h.fields.get(k).map(String::as_str);
    let need = |k: &str| get(k).ok_or_else(|| bad(path, format!("the header has no `{k}` field")));
    let warnings = Vec::new();

    let d: usize = need("dimension")?
        .parse()
        .map_err(|_| bad(path, "dimension is not a number"))?;
    if !(2..=4).contains(&d) {
        return Err(bad(
            path,
            format!("dimension {d} is not supported (2 to 4)"),
        ));
    }
    let sizes: Vec<u64> = need("sizes")?
        .split_whitespace()
        .map(|s| s.parse::<u64>().ok().filter(|&v| v >= 1))
        .collect::<Option<_>>()
        .ok_or_else(|| bad(path, "sizes must be whole numbers of at least 1"))?;
    if sizes.len() != d {
        return Err(bad(
            path,
            format!("sizes lists {} axes for dimension {d}", sizes.len()),
        ));
    }
    let src = src_type(path, need("type")?)?;
    let encoding = need("encoding")?.to_ascii_lowercase();
    let endian = match get("endian").map(str::to_ascii_lowercase).as_deref() {
        Some("little") => Endian::Little,
        Some("big") => Endian::Big,
        None if src.size() == 1 || matches!(encoding.as_str(), "ascii" | "text" | "txt") => {
            Endian::Little
        }
        None => return Err(bad(path, "the header has no `endian` field")),
        Some(e) => return Err(bad(path, format!("endian `{e}` is neither little nor big"))),
    };
    let kinds: Option<Vec<String>> =
        get("kinds").map(|k| k.split_whitespace().map(String::from).collect());
    if kinds.as_ref().is_some_and(|k| k.len() != d) {
        return Err(bad(
            path,
            format!(
                "kinds lists {} axes for dimension {d}",
                kinds.as_ref().map_or(0, Vec::len)
            ),
        ));
    }
    let dirs = get("space directions")
        .map(|s| parse_directions(path, s, d))
        .transpose()?;

    // Which axis holds channels.
    let non_spatial = |a: usize| {
        kinds.as_ref().is_some_and(|k| !is_spatial_kind(&k[a]))
            || dirs.as_ref().is_some_and(|v| v[a].is_none())
    };
    let mut channel_axis = (0..d).filter(|&a| non_spatial(a)).collect::<Vec<_>>();
    if channel_axis.is_empty() && d == 4 {
        channel_axis.push(0);
    }
    if channel_axis.len() > 1 || channel_axis.first().is_some_and(|&a| a != 0 && a != d - 1) {
        return Err(bad(
            path,
            "only the first or the last axis may be non-spatial (channels)",
        ));
    }
    let channel_axis = channel_axis.first().copied();
    let spatial: Vec<usize> = (0..d).filter(|&a| Some(a) != channel_axis).collect();
    if spatial.len() > 3 {
        return Err(bad(
            path,
            "a 4-D file needs one non-spatial axis for its channels",
        ));
    }
    let comps = channel_axis.map_or(1, |a| sizes[a]);
    if comps > 4096 {
        return Err(bad(
            path,
            format!("{comps} channels are more than mdwt can render"),
        ));
    }
    let mut grid = [1u64; 3];
    for (g, &a) in grid.iter_mut().zip(&spatial) {
        *g = sizes[a];
    }
    if grid.iter().any(|&g| g > u32::MAX as u64) {
        return Err(bad(path, "a dimension is too large"));
    }
    let payload = payload_bytes(path, &sizes, src.size())?;
    let count = (grid[0] * grid[1] * grid[2]) as usize;
    let comps = comps as usize;
    let layout = if channel_axis == Some(0) && comps > 1 {
        Layout::Interleaved
    } else {
        Layout::Planar
    };
    let out_bytes = payload / src.size() as u64 * src.out_type().size() as u64;

    // Placement.
    let space = get("space").map(str::to_ascii_lowercase);
    let flip = match space.as_deref() {
        Some("left-posterior-superior" | "lps" | "left-posterior-superior-time" | "lpst") => {
            Vec3::new(-1.0, -1.0, 1.0)
        }
        Some("left-anterior-superior" | "las" | "left-anterior-superior-time" | "last") => {
            Vec3::new(-1.0, 1.0, 1.0)
        }
        _ => Vec3::ONE,
    };
    let v3 = |v: &[f64]| {
        Vec3::new(
            v[0] as f32,
            *v.get(1).unwrap_or(&0.0) as f32,
            *v.get(2).unwrap_or(&0.0) as f32,
        )
    };
    let placement = if let Some(dirs) = &dirs {
        let mut cols = [Vec3::ZERO; 3];
        for (c, &a) in cols.iter_mut().zip(&spatial) {
            let v = dirs[a]
                .as_ref()
                .ok_or_else(|| bad(path, "a spatial axis has direction `none`"))?;
            if v.is_empty() || v.len() > 3 {
                return Err(bad(path, "space directions must have 1 to 3 components"));
            }
            *c = v3(v) * flip;
        }
        // Axes the file does not have (a 2-D image): unit length, perpendicular.
        if spatial.len() < 3 {
            let n = cols[0].cross(cols[1]).normalize_or(Vec3::Z);
            cols[2] = if spatial.len() == 2 { n } else { Vec3::Z };
            if spatial.len() == 1 {
                cols[1] = Vec3::Y;
            }
        }
        let origin = match get("space origin") {
            Some(o) => {
                v3(&parse_vector(o)
                    .ok_or_else(|| bad(path, format!("space origin `{o}` is malformed")))?)
                    * flip
            }
            None => Vec3::ZERO,
        };
        let (frame, spacing) =
            Frame::from_index_affine(Mat3::from_cols(cols[0], cols[1], cols[2]), origin)
                .ok_or_else(|| bad(path, "space directions are singular or not finite"))?;
        Placement {
            spacing,
            frame: Some(frame),
            spacing_in_file: true,
            source: format!(
                "space directions{}",
                space
                    .as_deref()
                    .map(|s| format!(
                        " ({s}{})",
                        if flip != Vec3::ONE {
                            ", turned into RAS"
                        } else {
                            ""
                        }
                    ))
                    .unwrap_or_default()
            ),
        }
    } else if let Some(s) = get("spacings") {
        let v: Vec<f64> = s
            .split_whitespace()
            .map(|x| x.parse::<f64>().unwrap_or(f64::NAN))
            .collect();
        if v.len() != d {
            return Err(bad(
                path,
                format!("spacings lists {} axes for dimension {d}", v.len()),
            ));
        }
        let mut sp = Vec3::ONE;
        for (i, &a) in spatial.iter().enumerate() {
            let x = v[a].abs();
            if x.is_finite() && x > 0.0 {
                sp[i] = x as f32;
            }
        }
        Placement {
            spacing: sp,
            frame: None,
            spacing_in_file: true,
            source: "spacings (no space directions: the local box at the origin)".into(),
        }
    } else {
        Placement::local(Vec3::ONE)
    };

    // Where the payload is.
    let (data_in, data_name, detached) = match get("data file").or(get("datafile")) {
        Some(name) => {
            if name.starts_with("LIST") || name.split_whitespace().count() > 1 {
                return Err(bad(
                    path,
                    format!("data file `{name}`: lists and formatted file names are not supported"),
                ));
            }
            let p = data_path(path, name)?;
            (InputFile::open(&p)?, p, true)
        }
        None => {
            if h.data_start.is_none() {
                return Err(bad(
                    path,
                    "the header has no blank line before the data and no `data file`",
                ));
            }
            (input, path.to_path_buf(), false)
        }
    };
    let base = if detached {
        0
    } else {
        h.data_start.unwrap_or(0)
    };
    let line_skip: u64 = get("line skip")
        .or(get("lineskip"))
        .map_or(Ok(0), |s| s.parse())
        .map_err(|_| bad(path, "line skip is not a whole number"))?;
    let byte_skip: i64 = get("byte skip")
        .or(get("byteskip"))
        .map_or(Ok(0), |s| s.parse())
        .map_err(|_| bad(path, "byte skip is not a whole number"))?;
    let mut offset = base;
    if line_skip > 0 {
        let map = data_in.map()?;
        let bytes = map.bytes();
        let mut skipped = 0;
        while skipped < line_skip {
            let Some(i) = bytes
                .get(offset as usize..)
                .and_then(|b| b.iter().position(|&c| c == b'\n'))
            else {
                return Err(bad(
                    &data_name,
                    format!("fewer than {line_skip} lines to skip"),
                ));
            };
            offset += i as u64 + 1;
            skipped += 1;
        }
    }
    let dims = UVec3::new(grid[0] as u32, grid[1] as u32, grid[2] as u32);
    let units = get("space units")
        .map(|u| {
            u.replace('"', "")
                .split_whitespace()
                .next()
                .unwrap_or("")
                .to_string()
        })
        .filter(|u| !u.is_empty());
    Ok(Described {
        src,
        endian,
        encoding,
        comps,
        count,
        dims,
        layout,
        payload,
        out_bytes,
        placement,
        data_in,
        data_name,
        detached,
        offset,
        byte_skip,
        units,
        warnings,
    })
}

/// The payload of `payload` bytes is cut short: `have` bytes in `name`.
fn truncated(name: &Path, payload: u64, have: u64) -> IoError {
    bad(
        name,
        format!(
            "the header promises {payload} bytes of voxels but the data has only {have} bytes (truncated file or wrong sizes)"
        ),
    )
}

impl Described {
    fn truncated(&self, have: u64) -> IoError {
        truncated(&self.data_name, self.payload, have)
    }

    /// The offset of the voxels of a `raw` encoding (`byte skip` applied), checked to
    /// lie inside the data file; trailing bytes get a warning.
    fn raw_offset(&mut self, path: &Path) -> Result<u64> {
        let (payload, len) = (self.payload, self.data_in.len);
        let offset = if self.byte_skip == -1 {
            if len < payload {
                return Err(self.truncated(len));
            }
            len - payload
        } else if self.byte_skip < -1 {
            return Err(bad(
                path,
                format!("byte skip {} is not -1 or a byte count", self.byte_skip),
            ));
        } else {
            self.offset.saturating_add(self.byte_skip as u64)
        };
        let have = len.saturating_sub(offset);
        if have < payload {
            return Err(self.truncated(have));
        }
        if have > payload {
            self.warnings.push(format!(
                "{}: {} bytes after the voxels are ignored",
                self.data_name.display(),
                have - payload
            ));
        }
        Ok(offset)
    }

    fn stored_type(&self) -> Option<String> {
        (!self.src.is_native()).then(|| self.src.name().to_string())
    }
}

/// Opens an NRRD file for reading by offset: `encoding: raw` keeps its voxels in the
/// file (see [`crate::rows`]); the other encodings are loaded whole.
pub(crate) fn open(path: &Path) -> Result<VolumeFileLayout> {
    let input = InputFile::open(path)?;
    let mut d = describe(input).map_err(|e| crate::error::in_file(path, e))?;
    if d.encoding != "raw" {
        let why = format!(
            "NRRD `encoding: {}`: only `raw` voxels lie at a known offset",
            d.encoding
        );
        drop(d);
        return Ok(VolumeFileLayout::loaded(load(path)?, why));
    }
    let offset = d
        .raw_offset(path)
        .map_err(|e| crate::error::in_file(path, e))?;
    let voxels = Arc::new(StoredVoxels {
        data_path: d.data_name.clone(),
        offset,
        dims: d.dims,
        comps: d.comps,
        layout: d.layout,
        conversion: Conversion {
            src: d.src,
            endian: d.endian,
            scale: None,
        },
    });
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stored_type = d.stored_type();
    Ok(VolumeFileLayout {
        path: path.to_path_buf(),
        format: VolumeFormat::Nrrd,
        channels: array_layouts(&name, voxels, stored_type, &d.placement),
        warnings: d.warnings,
        loaded_whole: None,
    })
}

fn load_file(input: InputFile) -> Result<VolumeFile> {
    let path = input.path.clone();
    let path = path.as_path();
    let mut d = describe(input)?;
    let (src, endian, comps, count, layout, payload, out_bytes, byte_skip) = (
        d.src,
        d.endian,
        d.comps,
        d.count,
        d.layout,
        d.payload,
        d.out_bytes,
        d.byte_skip,
    );
    let encoding = d.encoding.clone();
    let data_name = d.data_name.clone();
    let detached = d.detached;
    let mut offset = d.offset;
    check_memory(path, out_bytes)?;
    let sink_for = || ArraySink::new(src, endian, comps, count, layout, None);
    let mut mapped = false;
    let remaining = |offset: u64, len: u64| len.saturating_sub(offset);
    let (data, enc_text) = match encoding.as_str() {
        "raw" => {
            offset = d.raw_offset(path)?;
            let data_in = &mut d.data_in;
            let data = match src {
                SrcType::Spec(ty) if layout == Layout::Planar => {
                    if offset % ty.size() as u64 == 0 && !(endian.needs_swap() && ty.size() > 1) {
                        mapped = true;
                    }
                    data_in.planar_channels(ty, endian, offset, count, comps)?
                }
                _ => {
                    let mut sink = sink_for();
                    data_in.read_into(offset, &mut sink)?;
                    sink.finish().map_err(|e| decode_error(&data_name, e))?
                }
            };
            (data, "raw")
        }
        "gzip" | "gz" => {
            let data_in = &mut d.data_in;
            let have = remaining(offset, data_in.len);
            let skip = u64::try_from(byte_skip)
                .map_err(|_| bad(path, "byte skip -1 is only allowed with raw encoding"))?;
            if payload.saturating_add(skip) > have.saturating_mul(MAX_DEFLATE_RATIO) {
                return Err(bad(
                    &data_name,
                    format!(
                        "the header promises {payload} bytes of voxels, more than {have} compressed bytes can hold (truncated file or wrong sizes)"
                    ),
                ));
            }
            let f = data_in.reader()?;
            use std::io::{Read, Seek, SeekFrom};
            f.seek(SeekFrom::Start(offset))
                .map_err(|e| IoError::file(&data_name, e))?;
            let mut dec = flate2::read::MultiGzDecoder::new(std::io::BufReader::new(f));
            if skip > 0 {
                let n = std::io::copy(&mut (&mut dec).take(skip), &mut std::io::sink())
                    .map_err(|e| bad(&data_name, format!("gzip data: {e}")))?;
                if n < skip {
                    return Err(truncated(&data_name, payload, 0));
                }
            }
            let mut sink = sink_for();
            sink.read_all(&mut dec).map_err(|e| match e {
                DecodeError::Corrupt(m) => bad(&data_name, format!("gzip data: {m}")),
                e => decode_error(&data_name, e),
            })?;
            (
                sink.finish().map_err(|e| decode_error(&data_name, e))?,
                "gzip",
            )
        }
        "ascii" | "text" | "txt" | "hex" => {
            let map = d.data_in.map()?;
            let text = map.bytes().get(offset as usize..).unwrap_or(&[]);
            let values = (comps * count) as u64;
            // Two hex digits a byte; a text value takes a character and a separator.
            if encoding == "hex" && (text.len() as u64) < payload * 2 {
                return Err(truncated(&data_name, payload, text.len() as u64 / 2));
            }
            if encoding != "hex" && values > (text.len() as u64).div_ceil(2) {
                return Err(bad(
                    &data_name,
                    format!(
                        "the header promises {values} values but the text can hold at most {}",
                        text.len().div_ceil(2)
                    ),
                ));
            }
            let mut sink = sink_for();
            if encoding == "hex" {
                push_hex(&mut sink, text).map_err(|e| decode_error(&data_name, e))?;
            } else {
                crate::decode::push_text_values(&mut sink, text)
                    .map_err(|e| decode_error(&data_name, e))?;
            }
            (
                sink.finish().map_err(|e| decode_error(&data_name, e))?,
                if encoding == "hex" { "hex" } else { "ascii" },
            )
        }
        other => {
            return Err(bad(
                path,
                format!("encoding `{other}` is not supported (accepted: raw, gzip, ascii, hex)"),
            ));
        }
    };
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let dims = d.dims;
    let stored_type = d.stored_type();
    let channels = array_channels(path, &name, dims, data, comps, stored_type, &d.placement)?;
    let endian_text = if src.size() > 1 && enc_text != "ascii" {
        match endian {
            Endian::Little => ", little-endian",
            Endian::Big => ", big-endian",
        }
    } else {
        ""
    };
    Ok(VolumeFile {
        path: path.to_path_buf(),
        format: VolumeFormat::Nrrd,
        encoding: format!(
            "{enc_text}{endian_text}{}{}",
            if mapped { ", memory-mapped" } else { "" },
            if detached {
                format!(", data in {}", data_name.display())
            } else {
                String::new()
            }
        ),
        channels,
        units: d.units,
        warnings: d.warnings,
    })
}

/// Hex text (two digits a byte, whitespace anywhere) into `sink`.
fn push_hex(sink: &mut ArraySink, text: &[u8]) -> std::result::Result<(), DecodeError> {
    let mut chunk = Vec::with_capacity(1 << 16);
    let mut high: Option<u8> = None;
    for &c in text {
        if c.is_ascii_whitespace() {
            continue;
        }
        let v = (c as char)
            .to_digit(16)
            .ok_or_else(|| DecodeError::BadNumber((c as char).to_string()))? as u8;
        match high.take() {
            None => high = Some(v),
            Some(h) => {
                chunk.push(h << 4 | v);
                if chunk.len() == chunk.capacity() {
                    sink.push(&chunk)?;
                    chunk.clear();
                }
            }
        }
    }
    sink.push(&chunk)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    #[test]
    fn hex_byte_skip_and_line_skip_are_read() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            dir.path(),
            "h.nrrd",
            b"NRRD0004\ntype: uint16\ndimension: 3\nsizes: 2 1 1\nendian: big\nencoding: hex\n\n01 02\n0a0B\n",
        );
        let v = load(&p).unwrap();
        assert_eq!(
            v.channels[0].channel.data(),
            &mdwt_core::VoxelData::from(vec![0x0102u16, 0x0a0b])
        );
        // Detached raw data after two junk lines, then at the end of a file (-1).
        write(dir.path(), "d.raw", b"junk\nmore\n\x01\x02\x03");
        let p = write(
            dir.path(),
            "l.nhdr",
            b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 3 1 1\nencoding: raw\nline skip: 2\ndata file: d.raw\n",
        );
        assert_eq!(load(&p).unwrap().channels[0].channel.data().get(2), 3.0);
        let p = write(
            dir.path(),
            "e.nhdr",
            b"NRRD0004\ntype: uchar\ndimension: 2\nsizes: 2 1\nencoding: raw\nbyte skip: -1\ndata file: ./d.raw\n",
        );
        let v = load(&p).unwrap();
        assert_eq!(v.channels[0].channel.dims(), UVec3::new(2, 1, 1));
        assert_eq!(v.channels[0].channel.data().get(0), 2.0);
    }

    #[test]
    fn malformed_headers_name_the_problem() {
        let dir = tempfile::tempdir().unwrap();
        for (text, needle) in [
            (&b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2\nencoding: raw\n\n"[..], "sizes lists 2"),
            (b"NRRD0004\ntype: quad\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n", "`quad`"),
            (b"NRRD0004\ntype: short\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n\0\0", "endian"),
            (b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: raw\nspace directions: (1,0,0) (0,1,0)\n\n\0", "2 entries"),
            (b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 1 1\nencoding: raw\ndata file: LIST\n", "lists"),
            (b"NRRD0004\ndimension: 3\nsizes: 1 1 1\nencoding: raw\n\n\0", "`type`"),
            (b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 1 0 1\nencoding: raw\n\n", "at least 1"),
        ] {
            let p = write(dir.path(), "bad.nrrd", text);
            let e = load(&p).unwrap_err().to_string();
            assert!(e.contains("bad.nrrd") && e.contains(needle), "{needle}: {e}");
        }
    }
}
