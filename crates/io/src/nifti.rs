//! NIfTI-1 and NIfTI-2 volumes (`.nii`, `.nii.gz`, and `.hdr` + `.img` pairs), read
//! by our own code.
//!
//! Why not the `nifti` crate: it reads a volume into an `ndarray` (a copy of the whole
//! payload, more for type conversion) and pulls in `ndarray`, `nalgebra` and `num`; the
//! header is a fixed 348- or 540-byte record, and reading it ourselves lets an
//! uncompressed `.nii` be memory-mapped in place and a `.nii.gz` be inflated straight
//! into the one buffer the voxels live in.
//!
//! - **Types**: `uint8, int8, uint16, int16, uint32, int32, float32, float64` are kept as
//!   they are; `int64`/`uint64` become `float64` (exact up to 2⁵³); `RGB24` and
//!   `RGBA32` give 3 or 4 `uint8` channels. Complex, `float128` and bit types are
//!   refused. Both byte orders are read (the header's `sizeof_hdr` tells).
//! - **Scaling**: where `scl_slope` is neither 0 nor (1 with `scl_inter` 0), values are
//!   `stored · scl_slope + scl_inter`, kept as `float32` for 8- and 16-bit integer and
//!   `float32` storage, and as `float64` for 32- and 64-bit integer and `float64` storage
//!   (the type that holds the scaled values without loss).
//! - **Channels**: every volume of a 4-D file (and of higher dimensions, flattened) is one
//!   channel, in file order; they are slices of one buffer (or one mapping).
//! - **Placement**: the `sform` where `sform_code > 0`, else the `qform` where
//!   `qform_code > 0`, else `pixdim` scaling (NIfTI's "method 1"). The affine maps voxel
//!   index `(i, j, k)` to `affine · (i, j, k, 1)`, the centre of that voxel; mdwt's voxel
//!   centre is at local `((i+½)·sx, …)`, so the instance transform is
//!   `affine · diag(1/s) · (p − s/2)` with `s` the column lengths of the affine (see
//!   [`volume_file`](crate::volume_file)). World units are the file's (`xyzt_units`:
//!   metres, millimetres or microns), RAS+.

use crate::decode::{ArraySink, Conversion, Endian, Layout, Scale, SrcType};
use crate::error::{IoError, Result};
use crate::rows::StoredVoxels;
use crate::source::{InputFile, check_memory, decode_error, payload_bytes};
use crate::volume_file::{
    Frame, Placement, VolumeFile, VolumeFileLayout, VolumeFormat, array_channels, array_layouts,
};
use glam::{Mat3, Quat, UVec3, Vec3};
use mdwt_core::ScalarType;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Header length of NIfTI-1.
const N1_LEN: usize = 348;
/// Header length of NIfTI-2.
const N2_LEN: usize = 540;
/// Deflate cannot expand data by more than about 1032:1, so a `.nii.gz` promising more
/// than this many bytes per compressed byte is truncated or lying.
const MAX_DEFLATE_RATIO: u64 = 1032;

/// The NIfTI version a header's first bytes announce, if any.
pub fn sniff(head: &[u8]) -> Option<VolumeFormat> {
    let size = |e: Endian| head.get(..4).map(|b| read_i32(b, e));
    for e in [Endian::Little, Endian::Big] {
        match size(e) {
            Some(348) if head.len() >= N1_LEN && matches!(&head[344..348], b"n+1\0" | b"ni1\0") => {
                return Some(VolumeFormat::Nifti1);
            }
            Some(540) if head.len() >= 12 && matches!(&head[4..8], b"n+2\0" | b"ni2\0") => {
                return Some(VolumeFormat::Nifti2);
            }
            _ => {}
        }
    }
    None
}

fn read_i32(b: &[u8], e: Endian) -> i32 {
    let a = [b[0], b[1], b[2], b[3]];
    match e {
        Endian::Little => i32::from_le_bytes(a),
        Endian::Big => i32::from_be_bytes(a),
    }
}

/// The fields of either header version that reading needs, widened.
#[derive(Debug)]
struct Header {
    version: u8,
    endian: Endian,
    /// Whether the data is in a separate `.img` file.
    pair: bool,
    dim: [i64; 8],
    datatype: i16,
    bitpix: i16,
    pixdim: [f64; 8],
    vox_offset: f64,
    scl_slope: f64,
    scl_inter: f64,
    qform_code: i32,
    sform_code: i32,
    quatern: [f64; 3],
    qoffset: [f64; 3],
    srow: [[f64; 4]; 3],
    xyzt_units: u8,
}

struct Fields<'a> {
    b: &'a [u8],
    e: Endian,
}

impl Fields<'_> {
    fn bytes<const N: usize>(&self, at: usize) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.b[at..at + N]);
        if self.e == Endian::Big {
            a.reverse();
        }
        a
    }
    fn i16(&self, at: usize) -> i16 {
        i16::from_le_bytes(self.bytes(at))
    }
    fn i32(&self, at: usize) -> i32 {
        i32::from_le_bytes(self.bytes(at))
    }
    fn i64(&self, at: usize) -> i64 {
        i64::from_le_bytes(self.bytes(at))
    }
    fn f32(&self, at: usize) -> f64 {
        f32::from_le_bytes(self.bytes(at)) as f64
    }
    fn f64(&self, at: usize) -> f64 {
        f64::from_le_bytes(self.bytes(at))
    }
}

fn bad(path: &Path, problem: impl Into<String>) -> IoError {
    IoError::Invalid {
        origin: path.display().to_string(),
        problem: problem.into(),
    }
}

/// Parses a header from its first bytes (`b` holds at least the header's length).
fn parse_header(path: &Path, b: &[u8]) -> Result<Header> {
    let Some(format) = sniff(b) else {
        return Err(bad(
            path,
            "not a NIfTI file (sizeof_hdr is neither 348 nor 540, or the magic is wrong)",
        ));
    };
    let e = if b.len() >= 4 && matches!(read_i32(b, Endian::Little), 348 | 540) {
        Endian::Little
    } else {
        Endian::Big
    };
    let need = if format == VolumeFormat::Nifti1 {
        N1_LEN
    } else {
        N2_LEN
    };
    if b.len() < need {
        return Err(bad(
            path,
            format!("the header is cut short ({} of {need} bytes)", b.len()),
        ));
    }
    let f = Fields { b, e };
    let h = if format == VolumeFormat::Nifti1 {
        Header {
            version: 1,
            endian: e,
            pair: &b[344..348] == b"ni1\0",
            dim: std::array::from_fn(|i| f.i16(40 + 2 * i) as i64),
            datatype: f.i16(70),
            bitpix: f.i16(72),
            pixdim: std::array::from_fn(|i| f.f32(76 + 4 * i)),
            vox_offset: f.f32(108),
            scl_slope: f.f32(112),
            scl_inter: f.f32(116),
            xyzt_units: b[123],
            qform_code: f.i16(252) as i32,
            sform_code: f.i16(254) as i32,
            quatern: [f.f32(256), f.f32(260), f.f32(264)],
            qoffset: [f.f32(268), f.f32(272), f.f32(276)],
            srow: std::array::from_fn(|r| std::array::from_fn(|c| f.f32(280 + 16 * r + 4 * c))),
        }
    } else {
        Header {
            version: 2,
            endian: e,
            pair: &b[4..8] == b"ni2\0",
            datatype: f.i16(12),
            bitpix: f.i16(14),
            dim: std::array::from_fn(|i| f.i64(16 + 8 * i)),
            pixdim: std::array::from_fn(|i| f.f64(104 + 8 * i)),
            vox_offset: f.i64(168) as f64,
            scl_slope: f.f64(176),
            scl_inter: f.f64(184),
            qform_code: f.i32(344),
            sform_code: f.i32(348),
            quatern: [f.f64(352), f.f64(360), f.f64(368)],
            qoffset: [f.f64(376), f.f64(384), f.f64(392)],
            srow: std::array::from_fn(|r| std::array::from_fn(|c| f.f64(400 + 32 * r + 8 * c))),
            xyzt_units: f.i32(500) as u8,
        }
    };
    Ok(h)
}

/// The stored element type and components per voxel of a NIfTI datatype code.
fn datatype(path: &Path, code: i16) -> Result<(SrcType, usize)> {
    use ScalarType::*;
    Ok(match code {
        2 => (SrcType::Spec(U8), 1),
        4 => (SrcType::Spec(I16), 1),
        8 => (SrcType::Spec(I32), 1),
        16 => (SrcType::Spec(F32), 1),
        64 => (SrcType::Spec(F64), 1),
        256 => (SrcType::Spec(I8), 1),
        512 => (SrcType::Spec(U16), 1),
        768 => (SrcType::Spec(U32), 1),
        1024 => (SrcType::I64, 1),
        1280 => (SrcType::U64, 1),
        128 => (SrcType::Spec(U8), 3),
        2304 => (SrcType::Spec(U8), 4),
        other => {
            let name = match other {
                1 => "binary",
                32 => "complex64",
                1536 => "float128",
                1792 => "complex128",
                2048 => "complex256",
                0 => "unknown",
                _ => "an unknown code",
            };
            return Err(bad(
                path,
                format!(
                    "datatype {other} ({name}) is not supported (accepted: integers of 8 to 64 bits, float32, float64, RGB24, RGBA32)"
                ),
            ));
        }
    })
}

/// The index-to-world affine and where it came from.
fn affine(h: &Header, warnings: &mut Vec<String>, path: &Path) -> (Mat3, Vec3, String) {
    let v = |a: [f64; 3]| Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32);
    if h.sform_code > 0 {
        let r = h.srow;
        let m = Mat3::from_cols(
            v([r[0][0], r[1][0], r[2][0]]),
            v([r[0][1], r[1][1], r[2][1]]),
            v([r[0][2], r[1][2], r[2][2]]),
        );
        return (
            m,
            v([r[0][3], r[1][3], r[2][3]]),
            format!("sform (code {})", h.sform_code),
        );
    }
    let mut pix = [h.pixdim[1], h.pixdim[2], h.pixdim[3]];
    for (axis, p) in pix.iter_mut().enumerate() {
        if !(p.is_finite() && *p != 0.0) {
            if h.dim[0] > axis as i64 {
                warnings.push(format!(
                    "{}: pixdim[{}] is {p}; 1 is used",
                    path.display(),
                    axis + 1
                ));
            }
            *p = 1.0;
        }
        *p = p.abs();
    }
    if h.qform_code > 0 {
        let [b, c, d] = h.quatern;
        let a = (1.0 - (b * b + c * c + d * d)).max(0.0).sqrt();
        let q = Quat::from_xyzw(b as f32, c as f32, d as f32, a as f32).normalize();
        let qfac = if h.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let r = Mat3::from_quat(q);
        let m = r * Mat3::from_diagonal(Vec3::new(
            pix[0] as f32,
            pix[1] as f32,
            (qfac * pix[2]) as f32,
        ));
        return (m, v(h.qoffset), format!("qform (code {})", h.qform_code));
    }
    (
        Mat3::from_diagonal(v(pix)),
        Vec3::ZERO,
        "pixdim (no sform or qform)".into(),
    )
}

fn units(code: u8) -> Option<String> {
    match code & 7 {
        1 => Some("m".into()),
        2 => Some("mm".into()),
        3 => Some("micron".into()),
        _ => None,
    }
}

/// The file name without `.nii`, `.nii.gz`, `.hdr`.
fn stem(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let lower = name.to_ascii_lowercase();
    for ext in [".nii.gz", ".nii", ".hdr", ".img"] {
        if lower.ends_with(ext) {
            return name[..name.len() - ext.len()].to_string();
        }
    }
    name
}

/// Loads a NIfTI file (see the module docs).
pub fn load(path: &Path) -> Result<VolumeFile> {
    load_input(InputFile::open(path)?)
}

/// Loads a NIfTI file's bytes already in memory (`.nii`, `.nii.gz` or the `.hdr` of a
/// pair) as [`load`] loads the file `path`: `path` names the input in messages, and the
/// `.img` of a pair is read from beside it.
pub fn load_from_bytes(path: &Path, bytes: Vec<u8>) -> Result<VolumeFile> {
    load_input(InputFile::from_bytes(path, bytes))
}

fn load_input(input: InputFile) -> Result<VolumeFile> {
    // Errors about a detached data file also name the header that points to it.
    let path = input.path.clone();
    load_file(input).map_err(|e| crate::error::in_file(&path, e))
}

type GzReader = flate2::read::MultiGzDecoder<std::io::BufReader<InputFile>>;

/// What a NIfTI header says of its voxels and their placement: the part of loading
/// that reading by offset ([`open`]) shares with the whole-file load.
struct Described {
    h: Header,
    header_len: usize,
    /// The open gzip stream, positioned after the header, of a `.nii.gz`.
    decoder: Option<GzReader>,
    src: SrcType,
    per_voxel: usize,
    comps: usize,
    dims: UVec3,
    count: usize,
    layout: Layout,
    scale: Option<(Scale, ScalarType)>,
    payload: u64,
    out_bytes: u64,
    vox_offset: u64,
    placement: Placement,
    warnings: Vec<String>,
}

fn describe(input: &mut InputFile) -> Result<Described> {
    let path = input.path.clone();
    let path = path.as_path();
    let head = input.prefix(2)?;
    let gz = head.starts_with(&[0x1f, 0x8b]);
    let mut warnings = Vec::new();
    // The header, from the file or the start of its gzip stream.
    let mut decoder = None;
    let header_bytes = if gz {
        let reader = std::io::BufReader::new(input.reopen()?);
        let mut d = flate2::read::MultiGzDecoder::new(reader);
        let mut b = Vec::with_capacity(N2_LEN);
        (&mut d)
            .take(N1_LEN as u64)
            .read_to_end(&mut b)
            .map_err(|e| bad(path, format!("gzip data: {e}")))?;
        if b.len() >= 4
            && [Endian::Little, Endian::Big]
                .iter()
                .any(|&e| read_i32(&b, e) == 540)
        {
            (&mut d)
                .take((N2_LEN - N1_LEN) as u64)
                .read_to_end(&mut b)
                .map_err(|e| bad(path, format!("gzip data: {e}")))?;
        }
        decoder = Some(d);
        b
    } else {
        input.prefix(N2_LEN)?
    };
    let h = parse_header(path, &header_bytes)?;
    let header_len = if h.version == 1 { N1_LEN } else { N2_LEN };
    // Dimensions: every listed one at least 1; x, y, z the grid, the rest channels.
    let nd = h.dim[0];
    if !(1..=7).contains(&nd) {
        return Err(bad(path, format!("dim[0] is {nd}; it must be 1 to 7")));
    }
    let nd = nd as usize;
    let dim = |i: usize| if i <= nd { h.dim[i] } else { 1 };
    if let Some(i) = (1..=nd).find(|&i| h.dim[i] < 1) {
        return Err(bad(
            path,
            format!("dim[{i}] is {}; dimensions must be at least 1", h.dim[i]),
        ));
    }
    let grid: [u64; 3] = [dim(1) as u64, dim(2) as u64, dim(3) as u64];
    let volumes: u64 = (4..=nd)
        .try_fold(1u64, |a, i| a.checked_mul(h.dim[i] as u64))
        .ok_or_else(|| bad(path, "the dimensions overflow"))?;
    if grid.iter().any(|&d| d > u32::MAX as u64) {
        return Err(bad(
            path,
            format!(
                "dimensions {}x{}x{} are too large",
                grid[0], grid[1], grid[2]
            ),
        ));
    }
    let (src, per_voxel) = datatype(path, h.datatype)?;
    if h.bitpix as usize != src.size() * per_voxel * 8 {
        return Err(bad(
            path,
            format!(
                "bitpix is {} but datatype {} has {} bits per voxel",
                h.bitpix,
                h.datatype,
                src.size() * per_voxel * 8
            ),
        ));
    }
    if per_voxel > 1 && volumes > 1 {
        return Err(bad(path, "4-D RGB files are not supported"));
    }
    let comps = (volumes as usize)
        .checked_mul(per_voxel)
        .filter(|&c| c <= 4096)
        .ok_or_else(|| {
            bad(
                path,
                format!("{volumes} volumes are more channels than mdwt can render"),
            )
        })?;
    let payload = payload_bytes(path, &[grid[0], grid[1], grid[2], comps as u64], src.size())?;
    let dims = UVec3::new(grid[0] as u32, grid[1] as u32, grid[2] as u32);
    let count = (grid[0] * grid[1] * grid[2]) as usize;

    let scale = (h.scl_slope.is_finite()
        && h.scl_slope != 0.0
        && h.scl_inter.is_finite()
        && !(h.scl_slope == 1.0 && h.scl_inter == 0.0)
        && per_voxel == 1)
        .then(|| {
            let out = match src {
                SrcType::Spec(
                    ScalarType::U8
                    | ScalarType::I8
                    | ScalarType::U16
                    | ScalarType::I16
                    | ScalarType::F32,
                ) => ScalarType::F32,
                _ => ScalarType::F64,
            };
            (
                Scale {
                    slope: h.scl_slope,
                    inter: h.scl_inter,
                },
                out,
            )
        });
    let out_type = scale.map_or(src.out_type(), |(_, t)| t);
    // Scaling widens (uint8 to float32 is 4 times the bytes): a payload that fits in u64
    // may not once converted.
    let values = payload / src.size() as u64;
    let out_bytes = values.checked_mul(out_type.size() as u64).ok_or_else(|| {
        bad(
            path,
            format!(
                "{values} values as {} exceed what this machine can address",
                out_type.name()
            ),
        )
    })?;
    if !(h.vox_offset.is_finite() && h.vox_offset >= 0.0 && h.vox_offset < 9.0e18) {
        return Err(bad(
            path,
            format!("vox_offset {} is not a byte offset", h.vox_offset),
        ));
    }
    let vox_offset = h.vox_offset as u64;
    let layout = if per_voxel > 1 {
        Layout::Interleaved
    } else {
        Layout::Planar
    };
    let (m, t, source) = affine(&h, &mut warnings, path);
    let (frame, spacing) = Frame::from_index_affine(m, t).ok_or_else(|| {
        bad(
            path,
            format!("the {source} affine is singular or not finite"),
        )
    })?;
    let placement = Placement {
        spacing,
        frame: Some(frame),
        spacing_in_file: true,
        source,
    };
    Ok(Described {
        h,
        header_len,
        decoder,
        src,
        per_voxel,
        comps,
        dims,
        count,
        layout,
        scale,
        payload,
        out_bytes,
        vox_offset,
        placement,
        warnings,
    })
}

impl Described {
    /// The type stored where it differs from the kept one, for `mdwt info`.
    fn stored_type(&self) -> Option<String> {
        match self.scale {
            Some((s, _)) => Some(format!(
                "{} scaled by {} + {}",
                self.src.name(),
                s.slope,
                s.inter
            )),
            None if !self.src.is_native() => Some(self.src.name().to_string()),
            None => None,
        }
    }

    fn format(&self) -> VolumeFormat {
        if self.h.version == 1 {
            VolumeFormat::Nifti1
        } else {
            VolumeFormat::Nifti2
        }
    }

    /// The data file and the voxels' offset in it, checked to hold the payload
    /// (uncompressed files only).
    fn data_file(&self, path: &Path, input: &InputFile) -> Result<(Option<InputFile>, u64)> {
        let vox_offset = self.vox_offset;
        if self.h.pair {
            let img = data_file_of_pair(path);
            let data_in = InputFile::open(&img)?;
            check_fits(&img, vox_offset, self.payload, data_in.len)?;
            Ok((Some(data_in), vox_offset))
        } else {
            if vox_offset < self.header_len as u64 {
                return Err(bad(
                    path,
                    format!(
                        "vox_offset {vox_offset} lies inside the {}-byte header",
                        self.header_len
                    ),
                ));
            }
            check_fits(path, vox_offset, self.payload, input.len)?;
            Ok((None, vox_offset))
        }
    }
}

/// Opens a NIfTI file for reading by offset: an uncompressed `.nii` or `.hdr`/`.img`
/// pair keeps its voxels in the file (see [`crate::rows`]); a `.nii.gz` is loaded whole.
pub(crate) fn open(path: &Path) -> Result<VolumeFileLayout> {
    let mut input = InputFile::open(path)?;
    let d = describe(&mut input).map_err(|e| crate::error::in_file(path, e))?;
    if d.decoder.is_some() {
        drop(d);
        return Ok(VolumeFileLayout::loaded(
            load_input(input)?,
            "gzip-compressed NIfTI: a deflate stream cannot be read from the middle",
        ));
    }
    let (data, offset) = d
        .data_file(path, &input)
        .map_err(|e| crate::error::in_file(path, e))?;
    let data_path = data.map_or_else(|| path.to_path_buf(), |f| f.path);
    let voxels = Arc::new(StoredVoxels {
        data_path,
        offset,
        dims: d.dims,
        comps: d.comps,
        layout: d.layout,
        conversion: Conversion {
            src: d.src,
            endian: d.h.endian,
            scale: d.scale,
        },
    });
    Ok(VolumeFileLayout {
        path: path.to_path_buf(),
        format: d.format(),
        channels: array_layouts(&stem(path), voxels, d.stored_type(), &d.placement),
        warnings: d.warnings,
        loaded_whole: None,
    })
}

fn load_file(mut input: InputFile) -> Result<VolumeFile> {
    let path = input.path.clone();
    let path = path.as_path();
    let mut d = describe(&mut input)?;
    let (src, comps, count, layout, scale, payload, out_bytes) = (
        d.src,
        d.comps,
        d.count,
        d.layout,
        d.scale,
        d.payload,
        d.out_bytes,
    );
    let (h, vox_offset, header_len) = (&d.h, d.vox_offset, d.header_len);
    let per_voxel = d.per_voxel;
    // The data: in the `.img` beside a pair's header, else after the header.
    let (data, encoding) = if let Some(mut dec) = d.decoder.take() {
        if vox_offset < header_len as u64 {
            return Err(bad(
                path,
                format!("vox_offset {vox_offset} lies inside the {header_len}-byte header"),
            ));
        }
        let bound = input.len.saturating_mul(MAX_DEFLATE_RATIO);
        if vox_offset.saturating_add(payload) > bound {
            return Err(bad(
                path,
                format!(
                    "the header promises {payload} bytes of voxels, more than {} compressed bytes can hold (truncated file or wrong header)",
                    input.len
                ),
            ));
        }
        check_memory(path, out_bytes)?;
        // Skip extensions up to the voxels.
        let skip = vox_offset - header_len as u64;
        let skipped = std::io::copy(&mut (&mut dec).take(skip), &mut std::io::sink())
            .map_err(|e| bad(path, format!("gzip data: {e}")))?;
        if skipped < skip {
            return Err(bad(
                path,
                format!("the data ends before vox_offset {vox_offset}"),
            ));
        }
        let mut sink = ArraySink::new(src, h.endian, comps, count, layout, scale);
        sink.read_exact_from(&mut dec)
            .map_err(|e| decode_error(path, e))?;
        // Bytes after the promised payload would mean the header is wrong.
        let mut extra = [0u8; 1];
        if matches!(dec.read(&mut extra), Ok(1)) {
            return Err(decode_error(
                path,
                crate::decode::DecodeError::TooLong { expected: payload },
            ));
        }
        let data = sink.finish().map_err(|e| decode_error(path, e))?;
        (data, format!("gzip, {}", endian_name(h.endian)))
    } else {
        let (data_in, offset) = d.data_file(path, &input)?;
        check_memory(path, out_bytes)?;
        match data_in {
            Some(mut data_in) => {
                let data = read_plain(
                    &mut data_in,
                    src,
                    h.endian,
                    offset,
                    count,
                    comps,
                    layout,
                    scale,
                )?;
                (data, format!("{} .hdr/.img pair", endian_name(h.endian)))
            }
            None => {
                let mapped = scale.is_none()
                    && per_voxel == 1
                    && src.is_native()
                    && !h.endian.needs_swap()
                    && offset % src.size() as u64 == 0;
                let data = read_plain(
                    &mut input, src, h.endian, offset, count, comps, layout, scale,
                )?;
                (
                    data,
                    format!(
                        "uncompressed, {}{}",
                        endian_name(h.endian),
                        if mapped { ", memory-mapped" } else { "" }
                    ),
                )
            }
        }
    };
    let name = stem(path);
    let stored_type = d.stored_type();
    let channels = array_channels(path, &name, d.dims, data, comps, stored_type, &d.placement)?;
    Ok(VolumeFile {
        path: path.to_path_buf(),
        format: d.format(),
        encoding,
        channels,
        units: units(d.h.xyzt_units),
        warnings: std::mem::take(&mut d.warnings),
    })
}

fn endian_name(e: Endian) -> &'static str {
    match e {
        Endian::Little => "little-endian",
        Endian::Big => "big-endian",
    }
}

/// The `.img` of a `.hdr` (same folder, same stem; `.IMG` for `.HDR`).
fn data_file_of_pair(path: &Path) -> PathBuf {
    let upper = path.extension().is_some_and(|e| e == "HDR");
    path.with_extension(if upper { "IMG" } else { "img" })
}

/// An error unless `payload` bytes at `offset` lie inside a file of `len` bytes.
fn check_fits(path: &Path, offset: u64, payload: u64, len: u64) -> Result<()> {
    match offset.checked_add(payload) {
        Some(end) if end <= len => Ok(()),
        _ => Err(bad(
            path,
            format!(
                "the header promises {payload} bytes of voxels at offset {offset}, but the file has only {len} bytes (truncated file or wrong dimensions)"
            ),
        )),
    }
}

/// Voxels stored uncompressed at `offset`: mapped where they can be used as they are,
/// converted through a bounded buffer otherwise.
#[allow(clippy::too_many_arguments)]
fn read_plain(
    input: &mut InputFile,
    src: SrcType,
    endian: Endian,
    offset: u64,
    count: usize,
    comps: usize,
    layout: Layout,
    scale: Option<(Scale, ScalarType)>,
) -> Result<Vec<mdwt_core::VoxelData>> {
    match src {
        SrcType::Spec(ty) if scale.is_none() && layout == Layout::Planar => {
            input.planar_channels(ty, endian, offset, count, comps)
        }
        _ => {
            let mut sink = ArraySink::new(src, endian, comps, count, layout, scale);
            input.read_into(offset, &mut sink)?;
            let path = input.path.clone();
            sink.finish().map_err(|e| decode_error(&path, e))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(name: &str) -> Vec<u8> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/formats/nifti");
        std::fs::read(dir.join(name)).unwrap()
    }

    /// A scaled uint16 NIfTI-2 of 2^31 x 2^31 x 1 voxels: 2^63 bytes stored fit in u64,
    /// but 2^64 bytes as float32 do not (found by the nifti fuzz target: an overflow
    /// panic computing the converted size).
    #[test]
    fn a_size_that_overflows_once_scaled_is_an_error() {
        let mut b = fixture("n2_uint16.nii");
        assert_eq!(i16::from_le_bytes([b[12], b[13]]), 512, "uint16");
        for (i, d) in [3i64, 1 << 31, 1 << 31, 1].iter().enumerate() {
            b[16 + 8 * i..24 + 8 * i].copy_from_slice(&d.to_le_bytes());
        }
        b[176..184].copy_from_slice(&2.0f64.to_le_bytes());
        let e = load_from_bytes(Path::new("big.nii"), b).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("big.nii: ") && msg.contains("exceed what this machine can address"),
            "{msg}"
        );
    }
}
