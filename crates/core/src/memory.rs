//! Large allocations checked before they are made.
//!
//! A volume renderer allocates in proportion to its inputs (voxels, macrocells, pixels,
//! image layers), and inputs that are legal on their own can ask for more memory than
//! the machine has. Rust's allocator aborts the process when an allocation fails; here
//! such a request becomes an [`OutOfMemory`] error naming what needed the memory, so
//! that a library returns it and the command line prints one `error:` line.
//!
//! [`check`] compares a request with the memory the system says is available (through
//! the `sysinfo` crate, so it works on Linux, macOS and Windows, and within a Linux
//! cgroup's limit); [`vec()`] checks and then reserves with `try_reserve_exact`, so a
//! guess that was wrong still fails as an error. [`zeroed`] does the same for buffers
//! of zeros, which it takes from the allocator already zero: a large one is fresh pages
//! that the kernel zeroes when each is first touched, so the cost of touching them
//! falls on the threads that fill the buffer instead of on the one that allocates it.

use std::fmt;

/// Requests below this are not compared with the system's figure (querying it costs a
/// system call or a file read); they are still reserved fallibly by [`vec()`].
const SMALL: u64 = 64 << 20;

/// A request for more memory than the machine can give.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct OutOfMemory {
    /// What needed the memory, e.g. "macrocell grid of 512x512x512 cells".
    pub what: String,
    /// Bytes asked for (`u64::MAX` when the size itself overflows).
    pub needed: u64,
    /// Bytes the system said were available, when it says.
    pub available: Option<u64>,
}

impl fmt::Display for OutOfMemory {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.needed == u64::MAX {
            return write!(f, "{} needs more memory than can be addressed", self.what);
        }
        write!(f, "{} needs {}", self.what, human(self.needed))?;
        match self.available {
            Some(a) => write!(f, ", {} available", human(a)),
            None => write!(f, ", more than could be allocated"),
        }
    }
}

/// Bytes as GiB (or MiB below one GiB) with two decimals.
pub fn human(bytes: u64) -> String {
    const GIB: f64 = (1u64 << 30) as f64;
    const MIB: f64 = (1u64 << 20) as f64;
    let b = bytes as f64;
    if b >= GIB {
        format!("{:.2} GiB", b / GIB)
    } else {
        format!("{:.2} MiB", b / MIB)
    }
}

/// Bytes the system can give this process now: available memory, within the cgroup's
/// limit where there is one; `None` when the system does not say.
pub fn available() -> Option<u64> {
    let mut system = sysinfo::System::new().ok()?;
    system.refresh_memory();
    let host = Some(system.available_memory()).filter(|&a| a > 0);
    let cgroup = system.cgroup_limits().map(|c| c.free_memory);
    match (host, cgroup) {
        (Some(h), Some(c)) => Some(h.min(c)),
        (h, c) => h.or(c),
    }
}

/// `count · size` bytes, or `u64::MAX` when that overflows.
pub fn bytes_of(count: u64, size: u64) -> u64 {
    count.saturating_mul(size)
}

/// Refuses a request of `bytes` for `what` that the machine cannot give (or that does
/// not fit the address space).
pub fn check(what: impl FnOnce() -> String, bytes: u64) -> Result<(), OutOfMemory> {
    let refuse = |available| OutOfMemory {
        what: what(),
        needed: bytes,
        available,
    };
    if bytes > isize::MAX as u64 {
        return Err(refuse(None));
    }
    if bytes < SMALL {
        return Ok(());
    }
    match available() {
        Some(a) if bytes > a => Err(refuse(Some(a))),
        _ => Ok(()),
    }
}

/// [`check`] of `len` values of `size` bytes for `what`: the bytes, and `what`'s name
/// for an error after the check (computed at most once, on the first call).
fn checked(
    what: impl FnOnce() -> String,
    len: u64,
    size: u64,
) -> Result<(u64, impl FnMut() -> String), OutOfMemory> {
    let bytes = bytes_of(len, size);
    let mut what = Some(what);
    let mut name = move || what.take().map_or_else(String::new, |f| f());
    check(&mut name, bytes)?;
    Ok((bytes, name))
}

/// A vector of `len` copies of `value`, checked with [`check`] and reserved fallibly.
pub fn vec<T: Clone>(
    what: impl FnOnce() -> String,
    len: u64,
    value: T,
) -> Result<Vec<T>, OutOfMemory> {
    let (bytes, mut name) = checked(what, len, std::mem::size_of::<T>() as u64)?;
    let mut v = Vec::<T>::new();
    v.try_reserve_exact(len as usize).map_err(|_| OutOfMemory {
        what: name(),
        needed: bytes,
        available: None,
    })?;
    advise_huge_pages(v.as_ptr().cast(), bytes);
    v.resize(len as usize, value);
    Ok(v)
}

/// Buffers from this size on ask for transparent huge pages.
const HUGE: u64 = 4 << 20;

/// Asks Linux to back the fresh (not yet touched) allocation at `ptr` of `bytes` with
/// transparent huge pages (`madvise(MADV_HUGEPAGE)`, for systems whose THP mode is
/// `madvise`, the usual default): a render walks its grids and writes its sums all
/// over them, and with 2 MiB pages it takes 512 times fewer page faults and TLB
/// misses, and the process frees them faster at exit (the Mitsuba workload, 512²:
/// BENCHMARKS.md). Only whole pages inside the allocation are advised; a refusal
/// changes nothing, so it is ignored. Elsewhere, nothing.
fn advise_huge_pages(ptr: *const u8, bytes: u64) {
    #[cfg(target_os = "linux")]
    if bytes >= HUGE {
        const PAGE: usize = 4096;
        let start = (ptr as usize).next_multiple_of(PAGE);
        let end = (ptr as usize).saturating_add(bytes as usize) & !(PAGE - 1);
        if end > start {
            // SAFETY: `[start, end)` lies inside one live allocation of ours and is
            // page aligned; MADV_HUGEPAGE changes how its pages are backed, never
            // their contents.
            unsafe {
                libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = (ptr, bytes);
}

/// A vector of `len` zeros, checked with [`check`] and allocated fallibly with
/// `alloc_zeroed` (calloc): nothing is written to it here (see the module
/// documentation).
pub fn zeroed<T: bytemuck::Zeroable>(
    what: impl FnOnce() -> String,
    len: u64,
) -> Result<Vec<T>, OutOfMemory> {
    let (bytes, mut name) = checked(what, len, std::mem::size_of::<T>() as u64)?;
    let refuse = |what: String| OutOfMemory {
        what,
        needed: bytes,
        available: None,
    };
    let len = usize::try_from(len).map_err(|_| refuse(name()))?;
    let layout = std::alloc::Layout::array::<T>(len).map_err(|_| refuse(name()))?;
    if layout.size() == 0 {
        // SAFETY: nothing is allocated for no bytes (an empty vector, or values of a
        // zero-sized type, which a dangling pointer holds any number of); a zero-sized
        // `Zeroable` value needs no initialisation.
        return Ok(unsafe {
            Vec::from_raw_parts(std::ptr::NonNull::<T>::dangling().as_ptr(), len, len)
        });
    }
    // SAFETY: the layout has a non-zero size (checked above).
    let ptr = unsafe { std::alloc::alloc_zeroed(layout) }.cast::<T>();
    if ptr.is_null() {
        return Err(refuse(name()));
    }
    advise_huge_pages(ptr.cast(), bytes);
    // SAFETY: `ptr` was allocated by the global allocator with the layout of `len`
    // values of `T` (what a `Vec<T>` of capacity `len` holds), and all of its `len`
    // values are initialised: all-zero bytes are a valid `T` (`Zeroable`).
    Ok(unsafe { Vec::from_raw_parts(ptr, len, len) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zeroed_buffers_are_zeros_of_the_length_asked() {
        let v: Vec<[f64; 8]> = zeroed(|| "a test buffer".into(), 100_000).unwrap();
        assert_eq!(v.len(), 100_000);
        assert!(v.iter().all(|p| p.iter().all(|&x| x.to_bits() == 0)));
        let mut v = v;
        v.push([1.0; 8]);
        assert_eq!(v[100_000], [1.0; 8]);
        assert!(zeroed::<u32>(String::new, 0).unwrap().is_empty());
        assert!(zeroed::<()>(String::new, 3).unwrap().len() == 3);
        // Zero-sized values take no time however many.
        let many = zeroed::<()>(String::new, usize::MAX as u64).unwrap();
        assert_eq!(many.len(), usize::MAX);
        let e = zeroed::<u64>(|| "a test buffer".into(), u64::MAX / 2).unwrap_err();
        assert_eq!(e.what, "a test buffer");
    }

    #[test]
    fn absurd_requests_are_errors_not_aborts() {
        let e = vec(|| "a test buffer".into(), u64::MAX / 2, 0u64).unwrap_err();
        assert_eq!(e.needed, u64::MAX);
        assert!(
            e.to_string().starts_with("a test buffer needs more memory"),
            "{e}"
        );
        // Addressable, but more than any machine here has.
        let e = check(|| "a huge grid".into(), 1 << 60).unwrap_err();
        assert!(
            e.to_string()
                .contains("a huge grid needs 1073741824.00 GiB"),
            "{e}"
        );
        assert!(
            e.available.is_some(),
            "sysinfo reports available memory here"
        );
    }

    #[test]
    fn reasonable_requests_succeed() {
        assert_eq!(vec(|| unreachable!(), 3, 7u8).unwrap(), vec![7, 7, 7]);
        assert!(check(|| unreachable!(), 1 << 20).is_ok());
        assert_eq!(human(3 << 30), "3.00 GiB");
        assert_eq!(human(5 << 19), "2.50 MiB");
    }
}
