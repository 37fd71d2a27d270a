//! Small NIfTI and NRRD files written from their specifications (not with mdwt's
//! readers), for the tests that read them whole and by offset.

use std::path::{Path, PathBuf};

/// An element type as files store it, with its NIfTI datatype code and NRRD name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Elem {
    /// `uint8`.
    U8,
    /// `int8`.
    I8,
    /// `uint16`.
    U16,
    /// `int16`.
    I16,
    /// `uint32`.
    U32,
    /// `int32`.
    I32,
    /// `int64`.
    I64,
    /// `uint64`.
    U64,
    /// `float32`.
    F32,
    /// `float64`.
    F64,
}

impl Elem {
    /// Every type.
    pub const ALL: [Elem; 10] = [
        Elem::U8,
        Elem::I8,
        Elem::U16,
        Elem::I16,
        Elem::U32,
        Elem::I32,
        Elem::I64,
        Elem::U64,
        Elem::F32,
        Elem::F64,
    ];

    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            Elem::U8 | Elem::I8 => 1,
            Elem::U16 | Elem::I16 => 2,
            Elem::U32 | Elem::I32 | Elem::F32 => 4,
            Elem::I64 | Elem::U64 | Elem::F64 => 8,
        }
    }

    /// The NIfTI datatype code.
    pub fn nifti_code(self) -> i16 {
        match self {
            Elem::U8 => 2,
            Elem::I16 => 4,
            Elem::I32 => 8,
            Elem::F32 => 16,
            Elem::F64 => 64,
            Elem::I8 => 256,
            Elem::U16 => 512,
            Elem::U32 => 768,
            Elem::I64 => 1024,
            Elem::U64 => 1280,
        }
    }

    /// The NRRD type name.
    pub fn nrrd_name(self) -> &'static str {
        match self {
            Elem::U8 => "uchar",
            Elem::I8 => "signed char",
            Elem::U16 => "ushort",
            Elem::I16 => "short",
            Elem::U32 => "uint",
            Elem::I32 => "int",
            Elem::I64 => "longlong",
            Elem::U64 => "ulonglong",
            Elem::F32 => "float",
            Elem::F64 => "double",
        }
    }

    /// `n` varied values of this type (negative, large, fractional where the type
    /// holds them), stored big- or little-endian.
    pub fn values(self, n: usize, big: bool) -> Vec<u8> {
        let mut out = Vec::with_capacity(n * self.size());
        for i in 0..n {
            let k = (i * 37 % 251) as i64 - 100;
            macro_rules! put {
                ($v:expr) => {{
                    let v = $v;
                    out.extend(if big {
                        v.to_be_bytes()
                    } else {
                        v.to_le_bytes()
                    })
                }};
            }
            match self {
                Elem::U8 => out.push((k + 100) as u8),
                Elem::I8 => out.push(k as i8 as u8),
                Elem::U16 => put!((k + 100) as u16 * 257),
                Elem::I16 => put!(k as i16 * 200),
                Elem::U32 => put!((k + 100) as u32 * 16_000_001),
                Elem::I32 => put!(k as i32 * 10_000_001),
                Elem::I64 => put!(k * 1_000_000_000_007),
                Elem::U64 => put!((k + 100) as u64 * 1_000_000_000_007),
                Elem::F32 => put!(k as f32 * 0.37 + 1e-3),
                Elem::F64 => put!(k as f64 * 1.3e-7 - 2.5),
            }
        }
        out
    }
}

/// A NIfTI header's fields as the tests set them.
#[derive(Clone, Debug)]
pub struct Nifti {
    /// 1 or 2.
    pub version: u8,
    /// Big-endian header and voxels.
    pub big: bool,
    /// `dim[1..]` (1 to 7 entries).
    pub dims: Vec<i64>,
    /// The datatype code.
    pub datatype: i16,
    /// Bits per voxel.
    pub bitpix: i16,
    /// Where the voxels start (in the `.nii`, or in the `.img` of a pair).
    pub vox_offset: u64,
    /// `scl_slope`, `scl_inter`.
    pub scale: (f64, f64),
    /// `pixdim[1..4]`.
    pub pixdim: [f64; 3],
    /// Whether the voxels go into a separate `.img`.
    pub pair: bool,
}

impl Nifti {
    /// A header for `dims` voxels of `elem` (one component each), little-endian
    /// NIfTI-1, voxels right after the header and 4 bytes of extension flags.
    pub fn new(dims: &[i64], elem: Elem) -> Self {
        Self {
            version: 1,
            big: false,
            dims: dims.to_vec(),
            datatype: elem.nifti_code(),
            bitpix: elem.size() as i16 * 8,
            vox_offset: 352,
            scale: (0.0, 0.0),
            pixdim: [1.5, 2.0, 0.75],
            pair: false,
        }
    }

    /// The header bytes (up to `vox_offset` for a single file, the bare header for a
    /// pair).
    pub fn header(&self) -> Vec<u8> {
        let len = if self.version == 1 { 348 } else { 540 };
        let mut b = vec![0u8; len];
        let big = self.big;
        let put = |b: &mut Vec<u8>, at: usize, bytes: &[u8]| {
            b[at..at + bytes.len()].copy_from_slice(bytes);
        };
        macro_rules! num {
            ($v:expr) => {
                if big {
                    $v.to_be_bytes()
                } else {
                    $v.to_le_bytes()
                }
            };
        }
        let mut dim = [1i64; 8];
        dim[0] = self.dims.len() as i64;
        dim[1..=self.dims.len()].copy_from_slice(&self.dims);
        let pix = [
            1.0,
            self.pixdim[0],
            self.pixdim[1],
            self.pixdim[2],
            1.0,
            1.0,
            1.0,
            1.0,
        ];
        if self.version == 1 {
            put(&mut b, 0, &num!(348i32));
            for (i, d) in dim.iter().enumerate() {
                put(&mut b, 40 + 2 * i, &num!(*d as i16));
            }
            put(&mut b, 70, &num!(self.datatype));
            put(&mut b, 72, &num!(self.bitpix));
            for (i, p) in pix.iter().enumerate() {
                put(&mut b, 76 + 4 * i, &num!(*p as f32));
            }
            put(&mut b, 108, &num!(self.vox_offset as f32));
            put(&mut b, 112, &num!(self.scale.0 as f32));
            put(&mut b, 116, &num!(self.scale.1 as f32));
            b[123] = 2; // millimetres
            put(&mut b, 344, if self.pair { b"ni1\0" } else { b"n+1\0" });
        } else {
            put(&mut b, 0, &num!(540i32));
            put(
                &mut b,
                4,
                if self.pair {
                    b"ni2\0\r\n\x1a\n"
                } else {
                    b"n+2\0\r\n\x1a\n"
                },
            );
            put(&mut b, 12, &num!(self.datatype));
            put(&mut b, 14, &num!(self.bitpix));
            for (i, d) in dim.iter().enumerate() {
                put(&mut b, 16 + 8 * i, &num!(*d));
            }
            for (i, p) in pix.iter().enumerate() {
                put(&mut b, 104 + 8 * i, &num!(*p));
            }
            put(&mut b, 168, &num!(self.vox_offset as i64));
            put(&mut b, 176, &num!(self.scale.0));
            put(&mut b, 184, &num!(self.scale.1));
            put(&mut b, 500, &num!(2i32));
        }
        if !self.pair && (self.vox_offset as usize) > b.len() {
            b.resize(self.vox_offset as usize, 0);
        }
        b
    }

    /// Writes `dir/name` (`.nii`, or `.hdr` with its `.img`) with `payload` after the
    /// header (or at `vox_offset` of the `.img`); returns the header's path.
    pub fn write(&self, dir: &Path, name: &str, payload: &[u8]) -> PathBuf {
        let path = dir.join(name);
        let mut head = self.header();
        if self.pair {
            std::fs::write(&path, &head).expect("write .hdr");
            let mut img = vec![0u8; self.vox_offset as usize];
            img.extend_from_slice(payload);
            std::fs::write(path.with_extension("img"), img).expect("write .img");
        } else {
            head.extend_from_slice(payload);
            std::fs::write(&path, head).expect("write .nii");
        }
        path
    }
}

/// Writes an NRRD header `fields` (one `key: value` each, after the magic) to
/// `dir/name`, followed by a blank line and `payload` when `attached`; returns its path.
pub fn write_nrrd(dir: &Path, name: &str, fields: &[String], payload: Option<&[u8]>) -> PathBuf {
    let mut text = String::from("NRRD0004\n# written by mdwt's tests\n");
    for f in fields {
        text.push_str(f);
        text.push('\n');
    }
    let mut bytes = text.into_bytes();
    if let Some(p) = payload {
        bytes.push(b'\n');
        bytes.extend_from_slice(p);
    }
    let path = dir.join(name);
    std::fs::write(&path, bytes).expect("write .nrrd");
    path
}
