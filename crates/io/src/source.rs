//! Where a reader's bytes come from: an open file, memory-mapped where the mapping *is*
//! the result (uncompressed native-order voxels at an aligned offset), read through a
//! bounded buffer everywhere else, so a volume is never held twice.
//!
//! Why both: a mapping costs no copy and no allocation, and the operating system pages
//! it in as sampling touches it. But bytes that must be converted (swapped, scaled,
//! de-interleaved, realigned) end up in a new buffer anyway; reading those through a
//! small buffer instead of a mapping keeps the file's pages out of the process's
//! memory while the new buffer fills.

use crate::decode::{ArraySink, DecodeError, Endian, Layout, SrcType};
use crate::error::{IoError, Result};
use mdwt_core::volume::StableBytes;
use mdwt_core::{ScalarType, VoxelData};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A read-only memory map of a whole file, usable as the owner of voxel buffers.
pub struct MappedFile {
    map: memmap2::Mmap,
}

// SAFETY: the mapping is read-only and private to this value: its address and length
// are fixed from `mmap` to `munmap` (in `Drop`), moving the `MappedFile` moves only the
// handle, and mdwt never writes through it. The one way to break the promise is from
// outside: another process truncating or rewriting the file while it is mapped (then
// reads may fault or see new bytes). That is the documented caveat of every memory map
// (and why `Mmap::map` is `unsafe`); mdwt accepts it for the files a user asks it to
// render, as every viewer that maps its data does.
unsafe impl StableBytes for MappedFile {
    fn stable_bytes(&self) -> &[u8] {
        &self.map
    }
}

impl MappedFile {
    /// Maps `file` (whose name is `path`, for messages).
    pub fn map(path: &Path, file: &File) -> Result<Arc<Self>> {
        // SAFETY: see the `StableBytes` impl: the map is read-only, and changes to the
        // file by other processes while mapped are the accepted caveat.
        let map = unsafe { memmap2::Mmap::map(file) }.map_err(|e| IoError::file(path, e))?;
        Ok(Arc::new(Self { map }))
    }

    /// The mapped bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.map
    }
}

/// An open input file and its length.
pub struct InputFile {
    /// The file's name, for messages.
    pub path: PathBuf,
    file: File,
    /// Its length in bytes.
    pub len: u64,
}

impl InputFile {
    /// Opens `path` for reading; a directory is an error.
    pub fn open(path: &Path) -> Result<Self> {
        let file = File::open(path).map_err(|e| IoError::file(path, e))?;
        let meta = file.metadata().map_err(|e| IoError::file(path, e))?;
        if meta.is_dir() {
            let e = std::io::Error::new(std::io::ErrorKind::IsADirectory, "is a directory");
            return Err(IoError::file(path, e));
        }
        Ok(Self {
            path: path.to_path_buf(),
            file,
            len: meta.len(),
        })
    }

    /// The file, positioned at its start.
    pub fn reader(&mut self) -> Result<&mut File> {
        self.seek(0)?;
        Ok(&mut self.file)
    }

    fn seek(&mut self, offset: u64) -> Result<()> {
        self.file
            .seek(SeekFrom::Start(offset))
            .map(|_| ())
            .map_err(|e| IoError::file(&self.path, e))
    }

    /// Up to `n` bytes from the start (fewer for a shorter file).
    pub fn prefix(&mut self, n: usize) -> Result<Vec<u8>> {
        let n = (n as u64).min(self.len) as usize;
        let mut buf = vec![0u8; n];
        self.seek(0)?;
        self.file
            .read_exact(&mut buf)
            .map_err(|e| IoError::file(&self.path, e))?;
        Ok(buf)
    }

    /// Maps the whole file.
    pub fn map(&self) -> Result<Arc<MappedFile>> {
        MappedFile::map(&self.path, &self.file)
    }

    /// Fills `sink` from the bytes at `offset` on (the payload may go on past what the
    /// sink holds, as in a file with trailing bytes the caller has checked for).
    pub fn read_into(&mut self, offset: u64, sink: &mut ArraySink) -> Result<()> {
        self.seek(offset)?;
        let path = self.path.clone();
        sink.read_exact_from(&mut self.file)
            .map_err(|e| decode_error(&path, e))
    }

    /// `channels` consecutive planar arrays of `count` values of `ty` in `endian`
    /// order starting at `offset`: views of one mapping where no swap is needed and
    /// `offset` is aligned for `ty`, read into one buffer otherwise. The caller has
    /// checked the memory needed and that the bytes lie inside the file.
    pub fn planar_channels(
        &mut self,
        ty: ScalarType,
        endian: Endian,
        offset: u64,
        count: usize,
        channels: usize,
    ) -> Result<Vec<VoxelData>> {
        let aligned = offset % ty.size() as u64 == 0;
        if aligned && !(endian.needs_swap() && ty.size() > 1) {
            if let Ok(offset) = usize::try_from(offset) {
                let map = self.map()?;
                let owner: Arc<dyn StableBytes> = map;
                return (0..channels)
                    .map(|c| {
                        VoxelData::from_shared_bytes(
                            ty,
                            owner.clone(),
                            offset + c * count * ty.size(),
                            count,
                        )
                        .map_err(|e| IoError::Invalid {
                            origin: self.path.display().to_string(),
                            problem: e.to_string(),
                        })
                    })
                    .collect();
            }
        }
        let mut sink = ArraySink::new(
            SrcType::Spec(ty),
            endian,
            channels,
            count,
            Layout::Planar,
            None,
        );
        self.read_into(offset, &mut sink)?;
        sink.finish().map_err(|e| decode_error(&self.path, e))
    }
}

/// A decoding failure as an error about `path`.
pub fn decode_error(path: &Path, e: DecodeError) -> IoError {
    IoError::Invalid {
        origin: path.display().to_string(),
        problem: e.to_string(),
    }
}

/// Refuses a load of `needed` bytes of voxels when it exceeds the memory available (or
/// what `Vec` can hold): an absurd header must be an error, not an allocation failure
/// that aborts the process.
pub fn check_memory(path: &Path, needed: u64) -> Result<()> {
    if isize::try_from(needed).is_err() {
        return Err(IoError::Invalid {
            origin: path.display().to_string(),
            problem: format!("{needed} bytes of voxels exceed what this machine can address"),
        });
    }
    crate::raw::check_memory(path, needed, mdwt_core::memory::available())
}

/// `dims` product times `channels` times `size`, or an error naming `path` when it
/// overflows.
pub fn payload_bytes(path: &Path, voxels: &[u64], size: usize) -> Result<u64> {
    voxels
        .iter()
        .try_fold(size as u64, |a, &d| a.checked_mul(d))
        .ok_or_else(|| IoError::Invalid {
            origin: path.display().to_string(),
            problem: format!(
                "dimensions {} overflow the voxel count",
                voxels
                    .iter()
                    .map(|d| d.to_string())
                    .collect::<Vec<_>>()
                    .join("x")
            ),
        })
}
