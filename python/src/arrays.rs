//! numpy arrays as channels, lent to the renderer without a copy.

use crate::errors;
use glam::UVec3;
use mdwt_core::volume::StableBytes;
use mdwt_core::{Channel, ScalarType, VoxelData};
use numpy::{PyArrayDescrMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::sync::Arc;

/// The voxel bytes of a numpy array, kept alive by a reference to the array.
struct NumpyBytes {
    /// A view made for this owner alone (see the SAFETY note of `stable_bytes`); only
    /// held, so that the memory stays alive.
    _array: Py<PyAny>,
    ptr: *const u8,
    len: usize,
}

// SAFETY: `Py<PyAny>` is `Send + Sync` (PyO3 defers the decref of a reference dropped
// without the interpreter attached), and the pointer only ever serves reads of plain
// bytes (`StableBytes`).
unsafe impl Send for NumpyBytes {}
// SAFETY: see `Send`; nothing mutates through `&NumpyBytes`.
unsafe impl Sync for NumpyBytes {}

// SAFETY: what `StableBytes` asks, and why it holds:
//
// - The bytes stay at one address, alive, while we hold `_array`. `_array` is a view
//   (`arr.view()`) that this owner created and that no Python code can reach: nobody
//   can `resize` it or assign its `.data`, the only ways to move an array's buffer.
//   Its buffer belongs to the array it views (through the view's `.base` chain, which
//   the view keeps alive: an array that owns its data, a `bytes` or `bytearray` whose
//   buffer export numpy holds, an `mmap` that refuses to close while exported, …), and
//   numpy never frees or moves the buffer of an array that is still referenced. The
//   user's own array may be resized only by `ndarray.resize`, which refuses while our
//   view references it.
// - Nothing writes the bytes: this is the one promise numpy cannot make for us.
//   The user's array (or another view of the same memory) stays writable, and a
//   Python thread could write into it while a render runs with the GIL released. mdwt
//   documents that the arrays must not be written while a `Renderer` that borrows
//   them exists (pass `copy=True` to render from a private copy instead). If a user
//   writes anyway, that is a data race on plain integers and floats: a render may see
//   old or new values, the majorants computed from the old ones may no longer bound
//   the new ones, and the picture is wrong; every voxel read stays inside the buffer
//   (reads are bounds-checked by the slice length, TF lookups clamp their index), so
//   no memory outside the array is touched.
unsafe impl StableBytes for NumpyBytes {
    fn stable_bytes(&self) -> &[u8] {
        // SAFETY: `ptr` and `len` describe the view's buffer (C-contiguous, `len` bytes),
        // alive and in place while `_array` is held (see above).
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
    }
}

/// The SPEC voxel type of a numpy dtype (`kind`, `itemsize`), if it is one.
fn scalar_type(kind: u8, size: usize) -> Option<ScalarType> {
    Some(match (kind, size) {
        (b'u', 1) => ScalarType::U8,
        (b'i', 1) => ScalarType::I8,
        (b'u', 2) => ScalarType::U16,
        (b'i', 2) => ScalarType::I16,
        (b'u', 4) => ScalarType::U32,
        (b'i', 4) => ScalarType::I32,
        (b'f', 4) => ScalarType::F32,
        (b'f', 8) => ScalarType::F64,
        _ => return None,
    })
}

/// One channel of the source: how it was stored.
pub struct Lent {
    /// The channel.
    pub channel: Arc<Channel>,
    /// Whether mdwt had to copy the array (not C-contiguous, another byte order,
    /// misaligned, not an ndarray, or `copy=True`).
    pub copied: bool,
}

/// Channel `index` of the source from the 3-D array-like `obj` indexed `[z, y, x]`:
/// borrowed where it is a C-contiguous, aligned ndarray of a supported dtype in native
/// byte order (or `copy` is false), copied once otherwise.
pub fn channel(py: Python<'_>, obj: &Bound<'_, PyAny>, index: usize, copy: bool) -> PyResult<Lent> {
    let np = py.import("numpy")?;
    let what = format!("arrays[{index}]");
    let given_ndarray = obj.is_instance_of::<PyUntypedArray>();
    let arr = np.call_method1("asarray", (obj,))?;
    let arr = arr
        .cast_into::<PyUntypedArray>()
        .map_err(|_| errors::input(py, format!("{what}: not convertible to a numpy array")))?;
    let dtype = arr.dtype();
    let Some(ty) = scalar_type(dtype.kind(), dtype.itemsize()) else {
        return Err(errors::input(
            py,
            format!(
                "{what}: dtype {} is not a voxel type mdwt reads (uint8, int8, uint16, int16, \
                 uint32, int32, float32, float64); convert it with .astype(...)",
                dtype.str()?
            ),
        ));
    };
    if arr.ndim() != 3 {
        return Err(errors::input(
            py,
            format!(
                "{what}: a 3-D array indexed [z, y, x] is needed, got shape {:?}",
                arr.shape()
            ),
        ));
    }
    let shape = arr.shape().to_vec();
    let side = |n: usize| u32::try_from(n).ok().filter(|&n| n > 0);
    let (Some(z), Some(y), Some(x)) = (side(shape[0]), side(shape[1]), side(shape[2])) else {
        return Err(errors::input(
            py,
            format!("{what}: shape {shape:?} must have sides from 1 to 2^32 - 1"),
        ));
    };
    let dims = UVec3::new(x, y, z);
    // Same object back when no copy is needed: contiguous, native order, this dtype.
    let native = np.call_method1("dtype", (ty.name(),))?;
    let contiguous = if copy {
        let kwargs = pyo3::types::PyDict::new(py);
        kwargs.set_item("dtype", &native)?;
        kwargs.set_item("order", "C")?;
        np.getattr("array")?.call((&arr,), Some(&kwargs))?
    } else {
        np.call_method1("ascontiguousarray", (&arr, &native))?
    };
    // Borrowed means reading the caller's memory itself: numpy may return a new view
    // object of the same buffer, which is no copy.
    let copied = copy || !given_ndarray || address(&contiguous)? != address(arr.as_any())?;
    // Our own view: no Python code holds it, so nobody can resize it or swap its
    // buffer (see `NumpyBytes`).
    let view = contiguous
        .call_method0("view")?
        .cast_into::<PyUntypedArray>()
        .map_err(|_| errors::internal(py, "numpy's view() is not an ndarray"))?;
    let count = shape.iter().product::<usize>();
    let len = count * ty.size();
    let ptr = address(view.as_any())? as *const u8;
    let owner = Arc::new(NumpyBytes {
        _array: view.into_any().unbind(),
        ptr,
        len,
    });
    let data = VoxelData::from_shared_bytes(ty, owner, 0, count)
        .map_err(|e| errors::internal(py, format!("{what}: {e}")))?;
    let misaligned = !data_is_shared(&data);
    let channel = Channel::new(format!("array {index}"), dims, data)
        .map_err(|e| errors::input(py, format!("{what}: {e}")))?;
    Ok(Lent {
        channel: Arc::new(channel),
        copied: copied || misaligned,
    })
}

/// The address of an ndarray's first element, as numpy reports it.
fn address(a: &Bound<'_, PyAny>) -> PyResult<usize> {
    a.getattr("__array_interface__")?
        .get_item("data")?
        .get_item(0)?
        .extract::<usize>()
}

/// Whether a channel's values are borrowed from outside (not copied into a `Vec`).
pub fn data_is_shared(d: &VoxelData) -> bool {
    match d {
        VoxelData::U8(v) => v.is_shared(),
        VoxelData::I8(v) => v.is_shared(),
        VoxelData::U16(v) => v.is_shared(),
        VoxelData::I16(v) => v.is_shared(),
        VoxelData::U32(v) => v.is_shared(),
        VoxelData::I32(v) => v.is_shared(),
        VoxelData::F32(v) => v.is_shared(),
        VoxelData::F64(v) => v.is_shared(),
    }
}

/// The address of a channel's first value.
pub fn data_address(d: &VoxelData) -> usize {
    match d {
        VoxelData::U8(v) => v.as_ptr() as usize,
        VoxelData::I8(v) => v.as_ptr() as usize,
        VoxelData::U16(v) => v.as_ptr() as usize,
        VoxelData::I16(v) => v.as_ptr() as usize,
        VoxelData::U32(v) => v.as_ptr() as usize,
        VoxelData::I32(v) => v.as_ptr() as usize,
        VoxelData::F32(v) => v.as_ptr() as usize,
        VoxelData::F64(v) => v.as_ptr() as usize,
    }
}
