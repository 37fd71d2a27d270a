//! Voxels read by offset: a file's uncompressed voxels at a known place, read a few
//! rows at a time without reading the rest, converted as the whole-file readers
//! convert them. How a process of a distributed render reads only its brick (SPEC
//! section 9).
//!
//! A format's reader says where its voxels are ([`StoredVoxels`], from the same header
//! code that loads the file whole: [`open_volume_file`](crate::volume_file::open_volume_file));
//! [`FileRows`] reads runs of one channel's voxels from there, byte-swapped, scaled and
//! widened by [`Conversion`], the code [`ArraySink`](crate::decode::ArraySink) converts
//! whole payloads with, so both give the same bits.

use crate::decode::{Conversion, Endian, Layout, SrcType};
use crate::error::{IoError, Result};
use crate::raw::{RawLayout, RawOptions, resolve_layout};
use glam::UVec3;
use mdwt_core::ScalarType;
use mdwt_core::volume::voxel_count;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Source bytes converted per step (a bounded buffer, whatever the run's length).
const CHUNK_BYTES: usize = 1 << 16;

/// Where a file keeps its voxels uncompressed, as its header says.
#[derive(Clone, Debug, PartialEq)]
pub struct StoredVoxels {
    /// The file the voxels are in (the file itself, a pair's `.img`, an NRRD's data
    /// file).
    pub data_path: PathBuf,
    /// Byte offset of the first element.
    pub offset: u64,
    /// Voxels along x, y and z.
    pub dims: UVec3,
    /// Components (channels) per voxel.
    pub comps: usize,
    /// How the components are laid out.
    pub layout: Layout,
    /// How stored elements become the kept values.
    pub conversion: Conversion,
}

impl StoredVoxels {
    /// Bytes of the whole payload, `None` when it overflows.
    pub fn payload_bytes(&self) -> Option<u64> {
        self.dims
            .as_u64vec3()
            .element_product()
            .checked_mul(self.comps as u64)?
            .checked_mul(self.conversion.src.size() as u64)
    }
}

impl StoredVoxels {
    /// The voxels of a raw file (SPEC section 1) with the layout `opts` and its name
    /// give; its length must be what the layout needs, as for a whole load.
    pub fn raw(path: &Path, opts: &RawOptions) -> Result<Self> {
        let RawLayout { dims, scalar_type } = resolve_layout(path, opts)?;
        let count = voxel_count(dims).map_err(|source| IoError::BadDims {
            path: path.to_path_buf(),
            source,
        })? as u64;
        let bytes = count
            .checked_mul(scalar_type.size() as u64)
            .ok_or_else(|| IoError::Overflow {
                path: path.to_path_buf(),
                dims,
                scalar_type,
            })?;
        let meta = std::fs::metadata(path).map_err(|e| IoError::file(path, e))?;
        if meta.is_dir() {
            let e = std::io::Error::new(std::io::ErrorKind::IsADirectory, "is a directory");
            return Err(IoError::file(path, e));
        }
        if meta.len() != bytes {
            return Err(IoError::SizeMismatch {
                path: path.to_path_buf(),
                actual: meta.len(),
                expected: bytes,
                dims,
                scalar_type,
            });
        }
        Ok(Self {
            data_path: path.to_path_buf(),
            offset: 0,
            dims,
            comps: 1,
            layout: Layout::Planar,
            conversion: Conversion {
                src: SrcType::Spec(scalar_type),
                endian: Endian::Little,
                scale: None,
            },
        })
    }
}

/// One channel of a file's voxels, opened for reading by offset.
#[derive(Debug)]
pub struct FileRows {
    stored: Arc<StoredVoxels>,
    channel: usize,
    name: String,
    file: File,
}

impl FileRows {
    /// Opens channel `channel` (named `name`) of `stored`; the data file must hold the
    /// whole payload.
    pub fn open(stored: Arc<StoredVoxels>, channel: usize, name: &str) -> Result<Self> {
        let path = &stored.data_path;
        let bad = |problem: String| IoError::Invalid {
            origin: path.display().to_string(),
            problem,
        };
        if channel >= stored.comps {
            return Err(bad(format!(
                "channel {channel} of a file with {} channels",
                stored.comps
            )));
        }
        let payload = stored
            .payload_bytes()
            .ok_or_else(|| bad("the dimensions overflow the voxel count".into()))?;
        let file = File::open(path).map_err(|e| IoError::file(path, e))?;
        let len = file.metadata().map_err(|e| IoError::file(path, e))?.len();
        match stored.offset.checked_add(payload) {
            Some(end) if end <= len => {}
            _ => {
                return Err(bad(format!(
                    "the header promises {payload} bytes of voxels at offset {}, but the file has only {len} bytes (truncated file or wrong dimensions)",
                    stored.offset
                )));
            }
        }
        Ok(Self {
            stored,
            channel,
            name: name.to_string(),
            file,
        })
    }

    /// A raw file (SPEC section 1) with the layout `opts` and its name give; its length
    /// must be what the layout needs.
    pub fn raw(path: &Path, opts: &RawOptions) -> Result<Self> {
        let stored = StoredVoxels::raw(path, opts)?;
        Self::open(Arc::new(stored), 0, &crate::raw::channel_name(path))
    }

    /// The file the voxels are read from.
    pub fn path(&self) -> &Path {
        &self.stored.data_path
    }

    /// The channel's name (as the whole-file load names it).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Voxels along x, y and z.
    pub fn dims(&self) -> UVec3 {
        self.stored.dims
    }

    /// The type the values are kept in (after conversion).
    pub fn scalar_type(&self) -> ScalarType {
        self.stored.conversion.out_type()
    }

    /// Where the voxels are.
    pub fn stored(&self) -> &StoredVoxels {
        &self.stored
    }

    /// Fills `out` (whole voxels of [`Self::scalar_type`], little-endian) with the
    /// voxels from `(x0, y, z)` on in file order (x fastest; a run may go on into the
    /// next rows), converted as the whole-file load converts them.
    pub fn read_voxels(&self, x0: u32, y: u32, z: u32, out: &mut [u8]) -> Result<()> {
        let s = &*self.stored;
        let d = s.dims;
        let size = self.scalar_type().size();
        let n = (out.len() / size) as u64;
        let voxel = x0 as u64 + d.x as u64 * (y as u64 + d.y as u64 * z as u64);
        let total = d.as_u64vec3().element_product();
        if out.len() % size != 0 || x0 >= d.x || y >= d.y || z >= d.z || voxel + n > total {
            return Err(IoError::Invalid {
                origin: s.data_path.display().to_string(),
                problem: format!("{n} voxels from ({x0}, {y}, {z}) on pass the end of the grid"),
            });
        }
        let io = |e| IoError::file(&s.data_path, e);
        let elem = s.conversion.src.size() as u64;
        let comps = s.comps as u64;
        let c = self.channel as u64;
        let interleaved = s.layout == Layout::Interleaved && s.comps > 1;
        // Element index of the run's first voxel, and elements per voxel read.
        let (first, step) = if interleaved {
            (voxel * comps, comps)
        } else {
            (c * total + voxel, 1)
        };
        let at = s.offset + first * elem;
        if !interleaved && s.conversion.is_identity() {
            return read_at(&self.file, out, at).map_err(io);
        }
        let per_voxel = (step * elem) as usize;
        let chunk_voxels = (CHUNK_BYTES / per_voxel).max(1);
        let mut buf = vec![0u8; chunk_voxels.min(n as usize) * per_voxel];
        for (k, o) in out.chunks_mut(chunk_voxels * size).enumerate() {
            let m = o.len() / size;
            let src = &mut buf[..m * per_voxel];
            read_at(&self.file, src, at + (k * chunk_voxels * per_voxel) as u64).map_err(io)?;
            let first = if interleaved { self.channel } else { 0 };
            s.conversion.convert(src, step as usize, first, o);
        }
        Ok(())
    }
}

#[cfg(unix)]
fn read_at(file: &File, out: &mut [u8], offset: u64) -> std::io::Result<()> {
    std::os::unix::fs::FileExt::read_exact_at(file, out, offset)
}

#[cfg(windows)]
fn read_at(file: &File, mut out: &mut [u8], mut offset: u64) -> std::io::Result<()> {
    use std::os::windows::fs::FileExt;
    while !out.is_empty() {
        match file.seek_read(out, offset)? {
            0 => return Err(std::io::ErrorKind::UnexpectedEof.into()),
            n => {
                out = &mut out[n..];
                offset += n as u64;
            }
        }
    }
    Ok(())
}
