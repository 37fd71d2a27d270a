//! [`VoxelBuf`]: the voxel values of one channel, owned by a `Vec` or borrowed without a
//! copy from bytes someone else keeps alive (a memory-mapped file, a host's array).
//!
//! A `VoxelBuf<T>` is a pointer, a length and an owner. Reading it is a plain slice
//! access (no branch on where the values live), so sampling costs what it cost on a
//! `Vec<T>`. Several buffers may share one owner: the volumes of a 4-D NIfTI file are
//! slices of one mapping, an MPI rank maps only its brick, a Python binding lends a
//! numpy array.

use super::Voxel;
use std::fmt;
use std::ops::Deref;
use std::ptr::NonNull;
use std::sync::Arc;

/// Bytes that never move or change while their owner lives.
///
/// # Safety
///
/// An implementation promises that, from the moment a value is created until it is
/// dropped, every call of [`stable_bytes`](Self::stable_bytes) returns the same
/// pointer and length, even after the value itself is moved (the bytes live on the
/// heap or in a mapping, not inline in the value), and that nothing writes those bytes
/// in that time (no interior mutability, no other writer). [`VoxelBuf`] keeps a
/// pointer into them for as long as it holds the owner, relying on exactly this.
///
/// A memory-mapped file can break the promise from outside: another process that
/// truncates or rewrites the file while it is mapped. That is the caveat of every
/// memory map (it is why `memmap2`'s `Mmap::map` is `unsafe`); whoever implements this
/// trait for a mapping accepts it on the user's behalf and says so.
pub unsafe trait StableBytes: Send + Sync + 'static {
    /// The bytes.
    fn stable_bytes(&self) -> &[u8];
}

// SAFETY: a `Vec`'s elements live in its heap allocation, which moving the `Vec` does
// not move. Behind the `Arc` a `VoxelBuf` holds, nobody has `&mut` access to the `Vec`
// (`Arc::get_mut` fails while our clone lives), so it is neither reallocated nor
// written.
unsafe impl StableBytes for Vec<u8> {
    fn stable_bytes(&self) -> &[u8] {
        self
    }
}

// SAFETY: as for `Vec<u8>`: the boxed slice's heap allocation does not move with the
// box, and shared ownership rules out writes.
unsafe impl StableBytes for Box<[u8]> {
    fn stable_bytes(&self) -> &[u8] {
        self
    }
}

/// Anything a buffer may keep alive: it is only held, never looked at again.
trait Keep: Send + Sync {}
impl<T: Send + Sync + ?Sized> Keep for T {}

/// What keeps a buffer's memory alive.
#[derive(Clone)]
enum Owner {
    /// A `Vec<T>` this buffer (and its clones and slices) owns.
    Vec(Arc<dyn Keep>),
    /// Bytes from outside; only held.
    Shared(#[allow(dead_code)] Arc<dyn StableBytes>),
}

/// Why a [`VoxelBuf`] cannot view shared bytes.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BufError {
    /// `offset + count · size` lies past the end of the bytes (or overflows).
    #[error("{count} values of {size} bytes at offset {offset} do not fit in {available} bytes")]
    OutOfBounds {
        /// Start of the values, in bytes.
        offset: usize,
        /// Number of values.
        count: usize,
        /// Bytes per value.
        size: usize,
        /// Length of the shared bytes.
        available: usize,
    },
}

/// The values of one channel: a slice of `T` whose memory is kept alive by an owner.
///
/// Cloning shares the owner (no copy). Values are immutable for the buffer's whole
/// life.
pub struct VoxelBuf<T> {
    ptr: NonNull<T>,
    len: usize,
    /// Keeps the memory behind `ptr` alive; never read by `deref`.
    owner: Owner,
}

// SAFETY: a `VoxelBuf` is a shared, immutable view of `T`s (`T: Voxel` is `Send + Sync`
// plain data) whose owner is `Send + Sync`; sending or sharing it across threads is
// sharing `&[T]`, which is sound.
unsafe impl<T: Voxel> Send for VoxelBuf<T> {}
// SAFETY: see `Send`; no method mutates through `&self`.
unsafe impl<T: Voxel> Sync for VoxelBuf<T> {}

impl<T: Voxel> VoxelBuf<T> {
    /// Views `count` values of `T` in native byte order starting `offset` bytes into
    /// `owner`'s bytes, without a copy. Where the start is not aligned for `T` the
    /// values are copied once into an owned buffer instead (a slice of `T` must be
    /// aligned). Fails when the values do not fit in the bytes.
    pub fn from_shared_bytes(
        owner: Arc<dyn StableBytes>,
        offset: usize,
        count: usize,
    ) -> Result<Self, BufError> {
        let size = std::mem::size_of::<T>();
        let bytes = owner.stable_bytes();
        let oob = || BufError::OutOfBounds {
            offset,
            count,
            size,
            available: bytes.len(),
        };
        let len_bytes = count.checked_mul(size).ok_or_else(oob)?;
        let end = offset.checked_add(len_bytes).ok_or_else(oob)?;
        let view = bytes.get(offset..end).ok_or_else(oob)?;
        if view.as_ptr() as usize % std::mem::align_of::<T>() != 0 {
            let mut v = vec![T::ZERO; count];
            // SAFETY: `v` holds exactly `len_bytes` bytes of initialised `T`s, and every
            // bit pattern is a valid `T` (the sealed `Voxel` types are plain integers
            // and floats), so overwriting them with arbitrary bytes is sound.
            let dst =
                unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr().cast::<u8>(), len_bytes) };
            dst.copy_from_slice(view);
            return Ok(v.into());
        }
        let ptr = NonNull::new(view.as_ptr().cast_mut().cast::<T>()).unwrap_or(NonNull::dangling());
        Ok(Self {
            ptr,
            len: count,
            // SAFETY (of the later reads through `ptr`): `StableBytes` promises the
            // bytes stay at this address, unchanged, while `owner` lives, and we hold
            // `owner` for as long as `ptr` is used. The view is in bounds (checked
            // above), aligned for `T` (checked above), and any bit pattern is a valid
            // `T`.
            owner: Owner::Shared(owner),
        })
    }

    /// The `count` values starting at value `start`, sharing this buffer's owner (no
    /// copy); `None` when they do not fit.
    pub fn slice(&self, start: usize, count: usize) -> Option<Self> {
        let end = start.checked_add(count)?;
        if end > self.len {
            return None;
        }
        Some(Self {
            // SAFETY: `start <= len`, so the offset stays inside (or one past the end
            // of) the allocation the owner keeps alive.
            ptr: unsafe { self.ptr.add(start) },
            len: count,
            owner: self.owner.clone(),
        })
    }

    /// Whether the values are shared with other buffers or an outside owner, rather
    /// than owned by this buffer alone.
    pub fn is_shared(&self) -> bool {
        match &self.owner {
            Owner::Vec(v) => Arc::strong_count(v) > 1,
            Owner::Shared(_) => true,
        }
    }
}

impl<T: Voxel> From<Vec<T>> for VoxelBuf<T> {
    fn from(v: Vec<T>) -> Self {
        let v = Arc::new(v);
        let len = v.len();
        // An empty `Vec`'s pointer is dangling but non-null and aligned, which is what
        // a zero-length slice needs.
        let ptr = NonNull::new(v.as_ptr().cast_mut()).unwrap_or(NonNull::dangling());
        Self {
            ptr,
            len,
            // SAFETY (of the later reads through `ptr`): the `Vec`'s heap buffer does not
            // move when the `Vec` moves into the `Arc`, and no one can reach the `Vec`
            // mutably any more (this `Arc` is its only handle), so the elements stay put
            // and unchanged while the buffer holds it.
            owner: Owner::Vec(v),
        }
    }
}

impl<T: Voxel> Deref for VoxelBuf<T> {
    type Target = [T];

    #[inline(always)]
    fn deref(&self) -> &[T] {
        // SAFETY: `ptr` points at `len` initialised, aligned, immutable `T`s kept alive
        // by `owner` (see the constructors).
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }
}

impl<T: Voxel> Clone for VoxelBuf<T> {
    fn clone(&self) -> Self {
        Self {
            ptr: self.ptr,
            len: self.len,
            owner: self.owner.clone(),
        }
    }
}

impl<T: Voxel> PartialEq for VoxelBuf<T> {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl<T: Voxel + fmt::Debug> fmt::Debug for VoxelBuf<T> {
    /// The length and the first few values: a volume has millions.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const SHOWN: usize = 16;
        write!(f, "VoxelBuf(len {}, ", self.len)?;
        f.debug_list().entries(self.iter().take(SHOWN)).finish()?;
        if self.len > SHOWN {
            f.write_str(" …")?;
        }
        f.write_str(")")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vec_buffers_read_their_values() {
        let b: VoxelBuf<u16> = vec![1, 2, 3].into();
        assert_eq!(&*b, &[1, 2, 3]);
        assert!(!b.is_shared());
        let c = b.clone();
        assert!(b.is_shared() && c == b);
        assert_eq!(&*b.slice(1, 2).unwrap(), &[2, 3]);
        assert!(b.slice(2, 2).is_none() && b.slice(usize::MAX, 2).is_none());
        let empty: VoxelBuf<f64> = Vec::new().into();
        assert!(empty.is_empty());
        assert!(format!("{b:?}").contains("len 3"));
    }

    #[test]
    fn shared_bytes_are_viewed_in_place_and_checked() {
        let bytes: Vec<u8> = (0u8..16).collect();
        let owner: Arc<dyn StableBytes> = Arc::new(bytes);
        let base = owner.stable_bytes().as_ptr() as usize;
        // Several channels on one owner.
        let a = VoxelBuf::<u8>::from_shared_bytes(owner.clone(), 0, 8).unwrap();
        let b = VoxelBuf::<u8>::from_shared_bytes(owner.clone(), 8, 8).unwrap();
        assert_eq!(a.as_ptr() as usize, base);
        assert_eq!(b.as_ptr() as usize, base + 8);
        assert_eq!(&*b, &[8, 9, 10, 11, 12, 13, 14, 15]);
        let words = VoxelBuf::<u32>::from_shared_bytes(owner.clone(), 4, 2);
        let words = words.unwrap();
        assert_eq!(
            words[0],
            u32::from_ne_bytes([4, 5, 6, 7]),
            "native byte order"
        );
        // Out of bounds, or overflowing, is an error, not a panic.
        for (off, n) in [(0, 5), (12, 2), (usize::MAX, 1), (0, usize::MAX)] {
            assert!(
                VoxelBuf::<u32>::from_shared_bytes(owner.clone(), off, n).is_err(),
                "{off} {n}"
            );
        }
        // Misaligned starts are copied once, with the same values.
        let odd = if (base + 1) % 4 == 0 { 2 } else { 1 };
        let m = VoxelBuf::<u32>::from_shared_bytes(owner.clone(), odd, 3).unwrap();
        let expect: Vec<u32> = (0..3)
            .map(|i| {
                let s = odd + 4 * i;
                u32::from_ne_bytes([s as u8, s as u8 + 1, s as u8 + 2, s as u8 + 3])
            })
            .collect();
        assert_eq!(&*m, &expect[..]);
        assert_ne!(
            m.as_ptr() as usize,
            base + odd,
            "a misaligned view is a copy"
        );
        let boxed: Arc<dyn StableBytes> = Arc::new(vec![7u8; 3].into_boxed_slice());
        let c = VoxelBuf::<i8>::from_shared_bytes(boxed, 1, 2).unwrap();
        assert_eq!(&*c, &[7, 7]);
    }

    #[test]
    fn buffers_outlive_their_creators_handles() {
        let owner: Arc<dyn StableBytes> = Arc::new(vec![1u8, 2, 3, 4]);
        let b = VoxelBuf::<u8>::from_shared_bytes(owner, 1, 3).unwrap();
        let s = b.slice(1, 2).unwrap();
        drop(b);
        std::thread::spawn(move || assert_eq!(&*s, &[3, 4]))
            .join()
            .unwrap();
    }
}
