//! Where a reader's bytes come from: an open file, memory-mapped where the mapping *is*
//! the result (uncompressed native-order voxels at an aligned offset), read through a
//! bounded buffer everywhere else, so a volume is never held twice; or bytes already in
//! memory (an embedding host's buffer, a fuzzer's input), which every reader accepts
//! through the same code as a file ([`InputFile::from_bytes`]).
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

/// A read-only memory map of a whole file (or bytes already in memory, which serve as
/// their own mapping), usable as the owner of voxel buffers.
pub struct MappedFile {
    map: Mapping,
}

enum Mapping {
    File(memmap2::Mmap),
    Memory(Vec<u8>),
}

// SAFETY: the mapping is read-only and private to this value: its address and length
// are fixed from `mmap` to `munmap` (in `Drop`), moving the `MappedFile` moves only the
// handle, and mdwt never writes through it. The one way to break the promise is from
// outside: another process truncating or rewriting the file while it is mapped (then
// reads may fault or see new bytes). That is the documented caveat of every memory map
// (and why `Mmap::map` is `unsafe`); mdwt accepts it for the files a user asks it to
// render, as every viewer that maps its data does. An in-memory `Vec` is never
// modified after it is wrapped here (no method hands out `&mut`), and its heap buffer
// stays where it is when the `MappedFile` moves.
unsafe impl StableBytes for MappedFile {
    fn stable_bytes(&self) -> &[u8] {
        self.bytes()
    }
}

impl MappedFile {
    /// Maps `file` (whose name is `path`, for messages).
    pub fn map(path: &Path, file: &File) -> Result<Arc<Self>> {
        // SAFETY: see the `StableBytes` impl: the map is read-only, and changes to the
        // file by other processes while mapped are the accepted caveat.
        let map = unsafe { memmap2::Mmap::map(file) }.map_err(|e| IoError::file(path, e))?;
        Ok(Arc::new(Self {
            map: Mapping::File(map),
        }))
    }

    /// The mapped bytes.
    pub fn bytes(&self) -> &[u8] {
        match &self.map {
            Mapping::File(m) => m,
            Mapping::Memory(v) => v,
        }
    }
}

/// An open input file (or bytes standing for one) and its length.
pub struct InputFile {
    /// The file's name, for messages (and, for bytes in memory, the name they stand
    /// for: detached data files are looked for beside it).
    pub path: PathBuf,
    backing: Backing,
    /// Its length in bytes.
    pub len: u64,
}

enum Backing {
    File(File),
    Memory { bytes: Arc<MappedFile>, pos: u64 },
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
            backing: Backing::File(file),
            len: meta.len(),
        })
    }

    /// Bytes already in memory, read as the file `path` would be (which is not opened):
    /// voxels that a file would map are views of `bytes`, without a copy.
    pub fn from_bytes(path: &Path, bytes: Vec<u8>) -> Self {
        Self {
            path: path.to_path_buf(),
            len: bytes.len() as u64,
            backing: Backing::Memory {
                bytes: Arc::new(MappedFile {
                    map: Mapping::Memory(bytes),
                }),
                pos: 0,
            },
        }
    }

    /// A second reader of the same bytes with a position of its own, at the start (a
    /// file is opened again by its name).
    pub fn reopen(&self) -> Result<Self> {
        match &self.backing {
            Backing::File(_) => Self::open(&self.path),
            Backing::Memory { bytes, .. } => Ok(Self {
                path: self.path.clone(),
                len: self.len,
                backing: Backing::Memory {
                    bytes: bytes.clone(),
                    pos: 0,
                },
            }),
        }
    }

    /// The input, positioned at its start.
    pub fn reader(&mut self) -> Result<&mut Self> {
        self.seek_to(0)?;
        Ok(self)
    }

    fn seek_to(&mut self, offset: u64) -> Result<()> {
        self.seek(SeekFrom::Start(offset))
            .map(|_| ())
            .map_err(|e| IoError::file(&self.path, e))
    }

    /// Up to `n` bytes from the start (fewer for a shorter file).
    pub fn prefix(&mut self, n: usize) -> Result<Vec<u8>> {
        let n = (n as u64).min(self.len) as usize;
        let mut buf = vec![0u8; n];
        self.seek_to(0)?;
        self.read_exact(&mut buf)
            .map_err(|e| IoError::file(&self.path, e))?;
        Ok(buf)
    }

    /// Maps the whole file (bytes in memory are their own mapping).
    pub fn map(&self) -> Result<Arc<MappedFile>> {
        match &self.backing {
            Backing::File(file) => MappedFile::map(&self.path, file),
            Backing::Memory { bytes, .. } => Ok(bytes.clone()),
        }
    }

    /// Fills `sink` from the bytes at `offset` on (the payload may go on past what the
    /// sink holds, as in a file with trailing bytes the caller has checked for).
    pub fn read_into(&mut self, offset: u64, sink: &mut ArraySink) -> Result<()> {
        self.seek_to(offset)?;
        let path = self.path.clone();
        sink.read_exact_from(self)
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

impl Read for InputFile {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        match &mut self.backing {
            Backing::File(f) => f.read(buf),
            Backing::Memory { bytes, pos } => {
                let b = bytes.bytes();
                let start = usize::try_from(*pos).unwrap_or(usize::MAX).min(b.len());
                let n = buf.len().min(b.len() - start);
                buf[..n].copy_from_slice(&b[start..start + n]);
                *pos += n as u64;
                Ok(n)
            }
        }
    }
}

impl Seek for InputFile {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        match &mut self.backing {
            Backing::File(f) => f.seek(to),
            Backing::Memory { pos, .. } => {
                // As a file does: any position at or past the end reads nothing; before
                // the start, or past what a file offset (an `i64`) holds, is an error.
                let new = match to {
                    SeekFrom::Start(n) => Some(n),
                    SeekFrom::End(d) => self.len.checked_add_signed(d),
                    SeekFrom::Current(d) => pos.checked_add_signed(d),
                };
                let new = new.filter(|&n| i64::try_from(n).is_ok()).ok_or_else(|| {
                    std::io::Error::new(
                        std::io::ErrorKind::InvalidInput,
                        "seek before the start of the data or past 2^63 bytes",
                    )
                })?;
                *pos = new;
                Ok(new)
            }
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn both(bytes: &[u8]) -> (tempfile::TempDir, InputFile, InputFile) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.bin");
        std::fs::write(&path, bytes).unwrap();
        let file = InputFile::open(&path).unwrap();
        let mem = InputFile::from_bytes(&path, bytes.to_vec());
        (dir, file, mem)
    }

    proptest! {
        /// Bytes in memory read as the same file does: prefixes, seeks (past the end
        /// included), reads into a sink, planar channels (mapped or converted), a
        /// second reader of its own.
        #[test]
        fn memory_reads_as_the_file(
            bytes in proptest::collection::vec(any::<u8>(), 0..300),
            n in 0usize..400,
            at in 0u64..400,
            count in 0usize..40,
            big in any::<bool>(),
        ) {
            let (_dir, mut file, mut mem) = both(&bytes);
            prop_assert_eq!(file.len, mem.len);
            prop_assert_eq!(file.prefix(n).unwrap(), mem.prefix(n).unwrap());
            let mut a = Vec::new();
            let mut b = Vec::new();
            file.seek(SeekFrom::Start(at)).unwrap();
            mem.seek(SeekFrom::Start(at)).unwrap();
            file.read_to_end(&mut a).unwrap();
            mem.read_to_end(&mut b).unwrap();
            prop_assert_eq!(&a, &b);
            let map = mem.map().unwrap();
            prop_assert_eq!(map.bytes(), &bytes[..]);
            let endian = if big { Endian::Big } else { Endian::Little };
            let planar = |f: &mut InputFile| {
                f.planar_channels(ScalarType::U16, endian, at, count, 2)
                    .map(|v| v.iter().map(|d| d.to_le_bytes().into_owned()).collect::<Vec<_>>())
                    .map_err(|e| e.to_string())
            };
            prop_assert_eq!(planar(&mut file), planar(&mut mem));
            let mut again = mem.reopen().unwrap();
            let mut c = Vec::new();
            again.read_to_end(&mut c).unwrap();
            prop_assert_eq!(c, bytes);
        }
    }

    #[test]
    fn memory_refuses_seeks_before_the_start() {
        let mut mem = InputFile::from_bytes(Path::new("m"), vec![1, 2, 3]);
        assert_eq!(mem.seek(SeekFrom::End(-1)).unwrap(), 2);
        assert!(mem.seek(SeekFrom::Current(-5)).is_err());
        assert!(mem.seek(SeekFrom::End(-4)).is_err());
        let mut b = [0u8; 4];
        assert_eq!(mem.read(&mut b).unwrap(), 1);
        assert_eq!(b[0], 3);
    }

    /// A file refuses offsets past `i64::MAX` (EINVAL); so do bytes in memory, which
    /// accepted them (noticed while reading a tiff fuzz finding that compared the two:
    /// a first page at 256 TiB, which the file system refuses to seek to while memory
    /// seeks there and reads nothing; both are errors, in other words).
    #[test]
    fn memory_refuses_seeks_a_file_refuses() {
        let (_dir, mut file, mut mem) = both(&[1, 2, 3]);
        for to in [
            SeekFrom::Start(u64::MAX - 7),
            SeekFrom::Start(1 << 63),
            SeekFrom::Current(i64::MIN),
        ] {
            assert!(file.seek(to).is_err(), "{to:?}");
            assert!(mem.seek(to).is_err(), "{to:?}");
        }
        // (How far a file may seek below that is the file system's limit; in memory
        // every position up to 2^63 - 1 may be sought and reads nothing.)
        assert_eq!(file.seek(SeekFrom::Start(10)).unwrap(), 10);
        assert_eq!(mem.seek(SeekFrom::Start(10)).unwrap(), 10);
        assert_eq!(
            mem.seek(SeekFrom::Start(i64::MAX as u64)).unwrap(),
            i64::MAX as u64
        );
    }
}
