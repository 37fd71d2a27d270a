//! Structured multi-channel volumes and their trilinear sampling (SPEC section 1).

mod buf;

use crate::math::Aabb;
use glam::{UVec3, Vec3};
use std::sync::Arc;

pub use buf::{BufError, StableBytes, VoxelBuf};

/// A voxel value type of SPEC section 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ScalarType {
    /// `uint8`
    U8,
    /// `int8`
    I8,
    /// `uint16`
    U16,
    /// `int16`
    I16,
    /// `uint32`
    U32,
    /// `int32`
    I32,
    /// `float32`
    F32,
    /// `float64` (alias `double64`)
    F64,
}

impl ScalarType {
    /// Every type, in SPEC order.
    pub const ALL: [ScalarType; 8] = [
        ScalarType::U8,
        ScalarType::I8,
        ScalarType::U16,
        ScalarType::I16,
        ScalarType::U32,
        ScalarType::I32,
        ScalarType::F32,
        ScalarType::F64,
    ];

    /// Parses a SPEC type name (`double64` is accepted for `float64`).
    pub fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "uint8" => Self::U8,
            "int8" => Self::I8,
            "uint16" => Self::U16,
            "int16" => Self::I16,
            "uint32" => Self::U32,
            "int32" => Self::I32,
            "float32" => Self::F32,
            "float64" | "double64" => Self::F64,
            _ => return None,
        })
    }

    /// The SPEC name.
    pub fn name(self) -> &'static str {
        match self {
            Self::U8 => "uint8",
            Self::I8 => "int8",
            Self::U16 => "uint16",
            Self::I16 => "int16",
            Self::U32 => "uint32",
            Self::I32 => "int32",
            Self::F32 => "float32",
            Self::F64 => "float64",
        }
    }

    /// Bytes per voxel.
    pub fn size(self) -> usize {
        match self {
            Self::U8 | Self::I8 => 1,
            Self::U16 | Self::I16 => 2,
            Self::U32 | Self::I32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }
}

impl std::fmt::Display for ScalarType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Voxel values of one channel, in their stored type (no normalisation). Each variant
/// holds a [`VoxelBuf`]: values owned by a `Vec`, or borrowed from shared bytes (a
/// memory-mapped file, a host's array) without a copy.
#[derive(Clone, Debug, PartialEq)]
pub enum VoxelData {
    /// `uint8` values.
    U8(VoxelBuf<u8>),
    /// `int8` values.
    I8(VoxelBuf<i8>),
    /// `uint16` values.
    U16(VoxelBuf<u16>),
    /// `int16` values.
    I16(VoxelBuf<i16>),
    /// `uint32` values.
    U32(VoxelBuf<u32>),
    /// `int32` values.
    I32(VoxelBuf<i32>),
    /// `float32` values.
    F32(VoxelBuf<f32>),
    /// `float64` values.
    F64(VoxelBuf<f64>),
}

/// Dispatches `$body` over the typed slice inside a [`VoxelData`]: `$v` is bound to
/// the variant's buffer, so `$body` is compiled once per voxel type. For the crates
/// above that scan voxels in their native type (macrocell ranges).
#[macro_export]
macro_rules! with_voxel_slice {
    ($data:expr, $v:ident => $body:expr) => {
        match $data {
            $crate::VoxelData::U8($v) => $body,
            $crate::VoxelData::I8($v) => $body,
            $crate::VoxelData::U16($v) => $body,
            $crate::VoxelData::I16($v) => $body,
            $crate::VoxelData::U32($v) => $body,
            $crate::VoxelData::I32($v) => $body,
            $crate::VoxelData::F32($v) => $body,
            $crate::VoxelData::F64($v) => $body,
        }
    };
}

impl VoxelData {
    /// The stored type.
    pub fn scalar_type(&self) -> ScalarType {
        match self {
            Self::U8(_) => ScalarType::U8,
            Self::I8(_) => ScalarType::I8,
            Self::U16(_) => ScalarType::U16,
            Self::I16(_) => ScalarType::I16,
            Self::U32(_) => ScalarType::U32,
            Self::I32(_) => ScalarType::I32,
            Self::F32(_) => ScalarType::F32,
            Self::F64(_) => ScalarType::F64,
        }
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        with_voxel_slice!(self, v => v.len())
    }

    /// Whether there are no voxels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bytes of voxel storage.
    pub fn bytes(&self) -> usize {
        self.len() * self.scalar_type().size()
    }

    /// Value of voxel `index` as `f64`.
    pub fn get(&self, index: usize) -> f64 {
        with_voxel_slice!(self, v => v[index].to_f64())
    }

    /// `count` values of type `ty` in native byte order, `offset` bytes into `owner`'s
    /// bytes, viewed without a copy (copied once where the start is misaligned for
    /// `ty`); see [`VoxelBuf::from_shared_bytes`].
    pub fn from_shared_bytes(
        ty: ScalarType,
        owner: Arc<dyn StableBytes>,
        offset: usize,
        count: usize,
    ) -> Result<Self, BufError> {
        fn view<T: Voxel>(
            o: Arc<dyn StableBytes>,
            offset: usize,
            count: usize,
        ) -> Result<VoxelData, BufError> {
            VoxelBuf::<T>::from_shared_bytes(o, offset, count).map(T::wrap)
        }
        match ty {
            ScalarType::U8 => view::<u8>(owner, offset, count),
            ScalarType::I8 => view::<i8>(owner, offset, count),
            ScalarType::U16 => view::<u16>(owner, offset, count),
            ScalarType::I16 => view::<i16>(owner, offset, count),
            ScalarType::U32 => view::<u32>(owner, offset, count),
            ScalarType::I32 => view::<i32>(owner, offset, count),
            ScalarType::F32 => view::<f32>(owner, offset, count),
            ScalarType::F64 => view::<f64>(owner, offset, count),
        }
    }

    /// The `count` values from value `start` on, sharing this data's owner (no copy);
    /// `None` when they do not fit.
    pub fn slice(&self, start: usize, count: usize) -> Option<Self> {
        with_voxel_slice!(self, v => v.slice(start, count).map(Voxel::wrap))
    }

    /// The values as little-endian bytes, as raw files store them: borrowed on
    /// little-endian hosts, converted on others.
    pub fn to_le_bytes(&self) -> std::borrow::Cow<'_, [u8]> {
        fn bytes<T: Voxel>(v: &[T]) -> &[u8] {
            // SAFETY: the `Voxel` types are plain integers and floats without padding,
            // so their memory is `size_of_val(v)` initialised bytes.
            unsafe { std::slice::from_raw_parts(v.as_ptr().cast::<u8>(), std::mem::size_of_val(v)) }
        }
        let native = with_voxel_slice!(self, v => bytes(v));
        if cfg!(target_endian = "little") {
            return std::borrow::Cow::Borrowed(native);
        }
        let size = self.scalar_type().size();
        let mut out = native.to_vec();
        out.chunks_exact_mut(size).for_each(<[u8]>::reverse);
        std::borrow::Cow::Owned(out)
    }
}

mod sealed {
    /// Only the eight SPEC types are voxels: [`VoxelBuf`](super::VoxelBuf) reinterprets
    /// raw bytes as them, which is sound only for plain integers and floats.
    pub trait Sealed {}
}

/// The stored voxel value types (exactly the eight of SPEC section 1): plain integers
/// and floats, for which every bit pattern is a valid value.
pub trait Voxel: sealed::Sealed + Copy + PartialEq + Send + Sync + 'static {
    /// Whether the type can hold non-finite values.
    const FLOAT: bool;
    /// The SPEC type.
    const TYPE: ScalarType;
    /// Zero.
    const ZERO: Self;
    /// The value as `f32` (sampling precision).
    fn to_f32(self) -> f32;
    /// The value as `f64`.
    fn to_f64(self) -> f64;
    /// Wraps a buffer of this type as [`VoxelData`].
    fn wrap(buf: VoxelBuf<Self>) -> VoxelData;
}

macro_rules! impl_voxel {
    ($t:ty, $float:expr, $variant:ident, $zero:expr) => {
        impl sealed::Sealed for $t {}
        impl Voxel for $t {
            const FLOAT: bool = $float;
            const TYPE: ScalarType = ScalarType::$variant;
            const ZERO: Self = $zero;
            #[inline(always)]
            fn to_f32(self) -> f32 {
                self as f32
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            fn wrap(buf: VoxelBuf<Self>) -> VoxelData {
                VoxelData::$variant(buf)
            }
        }

        impl From<Vec<$t>> for VoxelData {
            fn from(v: Vec<$t>) -> Self {
                VoxelData::$variant(v.into())
            }
        }
    };
}
impl_voxel!(u8, false, U8, 0);
impl_voxel!(i8, false, I8, 0);
impl_voxel!(u16, false, U16, 0);
impl_voxel!(i16, false, I16, 0);
impl_voxel!(u32, false, U32, 0);
impl_voxel!(i32, false, I32, 0);
impl_voxel!(f32, true, F32, 0.0);
impl_voxel!(f64, true, F64, 0.0);

/// The finite minimum and maximum of a channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValueRange {
    /// Smallest finite value.
    pub min: f64,
    /// Largest finite value.
    pub max: f64,
}

/// Why a volume cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VolumeError {
    /// A dimension is zero.
    #[error("volume dimensions {0}x{1}x{2} must all be at least 1")]
    ZeroDims(u32, u32, u32),
    /// `X·Y·Z` does not fit in memory addressing.
    #[error("volume dimensions {0}x{1}x{2} overflow the voxel count")]
    Overflow(u32, u32, u32),
    /// A channel's voxel count differs from `X·Y·Z`.
    #[error("channel {channel} has {got} voxels but the dimensions need {expected}")]
    WrongLength {
        /// Channel index.
        channel: usize,
        /// `X·Y·Z`.
        expected: usize,
        /// Voxels supplied.
        got: usize,
    },
    /// Spacing is not positive and finite.
    #[error("voxel spacing must be positive and finite, got {0:?}")]
    BadSpacing([f32; 3]),
    /// No channel.
    #[error("a volume needs at least one channel")]
    NoChannels,
}

/// `X·Y·Z`, or an error when a dimension is 0 or the product overflows.
pub fn voxel_count(dims: UVec3) -> Result<usize, VolumeError> {
    if dims.min_element() == 0 {
        return Err(VolumeError::ZeroDims(dims.x, dims.y, dims.z));
    }
    (dims.x as usize)
        .checked_mul(dims.y as usize)
        .and_then(|n| n.checked_mul(dims.z as usize))
        .ok_or(VolumeError::Overflow(dims.x, dims.y, dims.z))
}

/// One scalar field on a volume's grid, with its finite value range.
#[derive(Clone, Debug)]
pub struct Channel {
    name: String,
    dims: UVec3,
    data: VoxelData,
    range: Option<ValueRange>,
    non_finite: u64,
}

impl Channel {
    /// Wraps voxel values of a `dims` grid; scans them once for the finite range and
    /// the count of non-finite voxels.
    pub fn new(name: impl Into<String>, dims: UVec3, data: VoxelData) -> Result<Self, VolumeError> {
        let expected = voxel_count(dims)?;
        if data.len() != expected {
            return Err(VolumeError::WrongLength {
                channel: 0,
                expected,
                got: data.len(),
            });
        }
        let (range, non_finite) = with_voxel_slice!(&data, v => scan(v));
        Ok(Self {
            name: name.into(),
            dims,
            data,
            range,
            non_finite,
        })
    }

    /// The channel's name (file stem or user label).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Grid dimensions.
    pub fn dims(&self) -> UVec3 {
        self.dims
    }

    /// The voxel values.
    pub fn data(&self) -> &VoxelData {
        &self.data
    }

    /// The finite min/max, `None` when no voxel is finite.
    pub fn range(&self) -> Option<ValueRange> {
        self.range
    }

    /// How many voxels are NaN or infinite.
    pub fn non_finite(&self) -> u64 {
        self.non_finite
    }

    /// Value of voxel `(i, j, k)`.
    pub fn voxel(&self, i: u32, j: u32, k: u32) -> f64 {
        let d = self.dims;
        self.data
            .get(i as usize + d.x as usize * (j as usize + d.y as usize * k as usize))
    }

    /// The finite min/max of the voxels in the inclusive index box `[lo, hi]` (clamped
    /// to the grid), as the `f32` values sampling sees; `None` when none is finite.
    pub fn block_range(&self, lo: UVec3, hi: UVec3) -> Option<(f32, f32)> {
        let hi = hi.min(self.dims - 1);
        with_voxel_slice!(&self.data, v => block_range(v, self.dims, lo, hi))
    }

    /// The field at a point `q` in *voxel units* (`q = p / spacing`, so the box is
    /// `[0, X] × [0, Y] × [0, Z]`): trilinear interpolation at continuous index
    /// `q − ½`, clamped to the edge. A non-finite voxel in the stencil makes the
    /// result non-finite, which transfer functions map to no medium.
    #[inline]
    pub fn sample(&self, q: Vec3) -> f32 {
        self.sample_stencil(&Stencil::new(self.dims, q))
    }

    /// [`Channel::sample`] at the point `stencil` was made for, with the index
    /// arithmetic already done: the channels of a volume share their grid, so a
    /// point's stencil serves every channel sampled there.
    ///
    /// # Panics
    ///
    /// When `stencil` was made for a grid larger than this channel's (never for a
    /// stencil of [`Volume::stencil`] on the channel's own volume).
    #[inline]
    pub fn sample_stencil(&self, stencil: &Stencil) -> f32 {
        with_voxel_slice!(&self.data, v => stencil.interpolate(v))
    }

    /// Asks the CPU to start loading the cache lines that [`Channel::sample`] at `q`
    /// will read, and returns at once. A tracker calls it for its next tentative
    /// collision before it evaluates the current one, so that two fetches from memory
    /// overlap instead of following each other; it changes no result.
    #[inline(always)]
    pub fn prefetch(&self, q: Vec3) {
        self.prefetch_stencil(&Stencil::new(self.dims, q))
    }

    /// [`Channel::prefetch`] at the point `stencil` was made for.
    #[inline(always)]
    pub fn prefetch_stencil(&self, stencil: &Stencil) {
        with_voxel_slice!(&self.data, v => stencil.prefetch(v))
    }
}

/// The voxels and weights of the trilinear interpolation at one point of a grid: the
/// stencil's first voxel, the offsets to its neighbours along `x`, `y` and `z` (0 at
/// the far edge, which clamps) and the fractional position inside it. Made once per
/// point by [`Volume::stencil`] (or [`Stencil::new`]), it samples any channel of that
/// grid ([`Channel::sample_stencil`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stencil {
    base: usize,
    dx: usize,
    dy: usize,
    dz: usize,
    w: Vec3,
}

impl Stencil {
    /// The stencil at `q` (in voxel units, as [`Channel::sample`]) on a `dims` grid.
    #[inline(always)]
    pub fn new(dims: UVec3, q: Vec3) -> Self {
        let max = (dims - 1).as_vec3();
        // The clamp also maps NaN to 0, so every index is inside the grid.
        let u = (q - 0.5).clamp(Vec3::ZERO, max);
        // `u ≥ 0`, so truncation is floor: no library call on targets without SSE4.1.
        let i0 = u.as_uvec3().min(dims - 1);
        let (nx, nxy) = (dims.x as usize, dims.x as usize * dims.y as usize);
        Self {
            base: i0.x as usize + i0.y as usize * nx + i0.z as usize * nxy,
            dx: (i0.x + 1 < dims.x) as usize,
            dy: if i0.y + 1 < dims.y { nx } else { 0 },
            dz: if i0.z + 1 < dims.z { nxy } else { 0 },
            w: u - i0.as_vec3(),
        }
    }

    /// The trilinear interpolation of `v` over the stencil.
    #[inline(always)]
    fn interpolate<T: Voxel>(&self, v: &[T]) -> f32 {
        let Self {
            base,
            dx,
            dy,
            dz,
            w,
        } = *self;
        // One bounds check for the stencil's last voxel instead of eight; for a
        // stencil of the channel's own grid `i0 < dims` and `v.len() = X·Y·Z`
        // (checked when the channel is made) keep it from failing.
        let last = base + dx + dy + dz;
        assert!(last < v.len(), "stencil outside the channel");
        // SAFETY: every index below is at most `last`, which is in bounds.
        let f = |i: usize| unsafe { v.get_unchecked(i) }.to_f32();
        let c00 = lerp(f(base), f(base + dx), w.x);
        let c10 = lerp(f(base + dy), f(base + dy + dx), w.x);
        let c01 = lerp(f(base + dz), f(base + dz + dx), w.x);
        let c11 = lerp(f(base + dz + dy), f(last), w.x);
        lerp(lerp(c00, c10, w.y), lerp(c01, c11, w.y), w.z)
    }

    /// The four rows (`y`, `y + 1` at `z` and `z + 1`) of the stencil in `v`,
    /// prefetched. A row's two voxels almost always share a cache line.
    #[inline(always)]
    fn prefetch<T: Voxel>(&self, v: &[T]) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
            let p = v.as_ptr();
            let (base, dy, dz) = (self.base, self.dy, self.dz);
            for i in [base, base + dy, base + dz, base + dy + dz] {
                // SAFETY: a prefetch is a hint that never faults nor reads into the
                // program, and `wrapping_add` keeps even an address outside `v` (a
                // stencil of another grid) from being undefined behaviour.
                unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(i).cast::<i8>()) };
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = v;
    }
}

/// The finite range and non-finite count of `v`, in parallel over rayon's threads for
/// large channels: the scan is a memory-bound pass (and, for a mapped file, the pass
/// that pages it in), the one serial part of loading a large volume.
fn scan<T: Voxel + PartialOrd>(v: &[T]) -> (Option<ValueRange>, u64) {
    use rayon::prelude::*;
    // Large enough that a chunk's start-up cost vanishes, small enough to balance.
    const CHUNK: usize = 1 << 20;
    if v.len() <= CHUNK {
        return scan_chunk(v);
    }
    v.par_chunks(CHUNK).map(scan_chunk).reduce(
        || (None, 0),
        |(a, na), (b, nb)| {
            let range = match (a, b) {
                (Some(a), Some(b)) => Some(ValueRange {
                    min: a.min.min(b.min),
                    max: a.max.max(b.max),
                }),
                (a, b) => a.or(b),
            };
            (range, na + nb)
        },
    )
}

/// [`scan`] of one chunk, with the vector instructions the CPU has (AVX2 where
/// available: the lane-wise loop below is 4 to 8 times shorter).
fn scan_chunk<T: Voxel + PartialOrd>(v: &[T]) -> (Option<ValueRange>, u64) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        fn scan_avx2<T: Voxel + PartialOrd>(v: &[T]) -> (Option<ValueRange>, u64) {
            scan_lanes(v)
        }
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { scan_avx2(v) };
    }
    scan_lanes(v)
}

#[inline(always)]
fn scan_lanes<T: Voxel + PartialOrd>(v: &[T]) -> (Option<ValueRange>, u64) {
    let finite = |x: T| {
        !T::FLOAT
            || if std::mem::size_of::<T>() == 8 {
                x.to_f64().is_finite()
            } else {
                x.to_f32().is_finite()
            }
    };
    let Some(first) = v.iter().position(|&x| finite(x)) else {
        return (None, v.len() as u64);
    };
    // Lane-wise accumulators in the stored type, started at a finite value: each
    // lane's min/max is a plain select the compiler vectorises (a single NaN-aware
    // f64 accumulator is a serial chain of conversions and compares).
    // The selects take `ok & …`, not `ok && …`: the short circuit became a branch
    // that the vectoriser turned into masked stores to the stack, each reloaded at
    // once (a store-forwarding stall per lane group). Counts per lane are `u32`,
    // summed per block of `BLOCK` values so that they cannot overflow.
    const L: usize = 16;
    const BLOCK: usize = L << 24;
    let (mut lo, mut hi) = ([v[first]; L], [v[first]; L]);
    let rest = &v[first..];
    let (body, tail) = rest.split_at(rest.len() / L * L);
    let mut total_bad = first as u64;
    for block in body.chunks(BLOCK) {
        let mut bad = [0u32; L];
        for c in block.chunks_exact(L) {
            for i in 0..L {
                let x = c[i];
                let ok = finite(x);
                lo[i] = if ok & (x < lo[i]) { x } else { lo[i] };
                hi[i] = if ok & (x > hi[i]) { x } else { hi[i] };
                bad[i] += (!ok) as u32;
            }
        }
        total_bad += bad.iter().map(|&b| b as u64).sum::<u64>();
    }
    for &x in tail {
        if finite(x) {
            lo[0] = if x < lo[0] { x } else { lo[0] };
            hi[0] = if x > hi[0] { x } else { hi[0] };
        } else {
            total_bad += 1;
        }
    }
    let lo = lo.iter().fold(f64::INFINITY, |a, &b| a.min(b.to_f64()));
    let hi = hi.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b.to_f64()));
    (Some(ValueRange { min: lo, max: hi }), total_bad)
}

fn block_range<T: Voxel>(v: &[T], dims: UVec3, lo: UVec3, hi: UVec3) -> Option<(f32, f32)> {
    let (mut a, mut b) = (f32::INFINITY, f32::NEG_INFINITY);
    let (nx, nxy) = (dims.x as usize, dims.x as usize * dims.y as usize);
    for k in lo.z..=hi.z {
        for j in lo.y..=hi.y {
            let row = j as usize * nx + k as usize * nxy;
            for &x in &v[row + lo.x as usize..=row + hi.x as usize] {
                let x = x.to_f32();
                // Non-finite voxels carry no medium, so they take no part in ranges.
                if !T::FLOAT || x.is_finite() {
                    a = a.min(x);
                    b = b.max(x);
                }
            }
        }
    }
    (a <= b).then_some((a, b))
}

#[inline(always)]
fn lerp(a: f32, b: f32, w: f32) -> f32 {
    // `a + w·(b − a)` returns `a` exactly when `a == b`, so a constant field samples
    // to its value and not to a neighbour one ulp off.
    a + w * (b - a)
}

/// A structured grid of `X × Y × Z` voxels with one or more channels.
#[derive(Clone, Debug)]
pub struct Volume {
    dims: UVec3,
    spacing: Vec3,
    channels: Vec<Arc<Channel>>,
}

impl Volume {
    /// A volume from channels that all have `dims` voxels.
    pub fn new(
        dims: UVec3,
        spacing: Vec3,
        channels: Vec<Arc<Channel>>,
    ) -> Result<Self, VolumeError> {
        let expected = voxel_count(dims)?;
        if !(spacing.is_finite() && spacing.min_element() > 0.0) {
            return Err(VolumeError::BadSpacing(spacing.to_array()));
        }
        if channels.is_empty() {
            return Err(VolumeError::NoChannels);
        }
        for (channel, c) in channels.iter().enumerate() {
            if c.dims() != dims {
                return Err(VolumeError::WrongLength {
                    channel,
                    expected,
                    got: c.data().len(),
                });
            }
        }
        Ok(Self {
            dims,
            spacing,
            channels,
        })
    }

    /// Grid dimensions `(X, Y, Z)`.
    pub fn dims(&self) -> UVec3 {
        self.dims
    }

    /// Voxel spacing.
    pub fn spacing(&self) -> Vec3 {
        self.spacing
    }

    /// The stencil of the point `q` (in voxel units) on the volume's grid, which
    /// samples every channel there ([`Channel::sample_stencil`]).
    #[inline(always)]
    pub fn stencil(&self, q: Vec3) -> Stencil {
        Stencil::new(self.dims, q)
    }

    /// The channels.
    pub fn channels(&self) -> &[Arc<Channel>] {
        &self.channels
    }

    /// Number of channels.
    pub fn num_channels(&self) -> usize {
        self.channels.len()
    }

    /// The local box `[0, X·sx] × [0, Y·sy] × [0, Z·sz]`.
    pub fn bounds(&self) -> Aabb {
        Aabb::new(Vec3::ZERO, self.dims.as_vec3() * self.spacing)
    }

    /// The field of `channel` at local point `p` (SPEC section 1).
    pub fn sample(&self, channel: usize, p: Vec3) -> f32 {
        self.channels[channel].sample(p / self.spacing)
    }

    /// Bytes of voxel data over all channels.
    pub fn data_bytes(&self) -> usize {
        self.channels.iter().map(|c| c.data().bytes()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Channel {
        // f = i + 10 j + 100 k on a 3×3×3 grid.
        let d = UVec3::splat(3);
        let v: Vec<f32> = (0..27)
            .map(|n| ((n % 3) + 10 * ((n / 3) % 3) + 100 * (n / 9)) as f32)
            .collect();
        Channel::new("ramp", d, VoxelData::from(v)).unwrap()
    }

    #[test]
    fn samples_voxel_centres_and_interpolates_linearly() {
        let c = ramp();
        assert_eq!(c.sample(Vec3::new(0.5, 0.5, 0.5)), 0.0);
        assert_eq!(c.sample(Vec3::new(2.5, 1.5, 0.5)), 12.0);
        assert!((c.sample(Vec3::new(1.0, 2.0, 1.25)) - (0.5 + 15.0 + 75.0)).abs() < 1e-4);
        // Clamp to edge.
        assert_eq!(c.sample(Vec3::new(0.0, 0.0, 0.0)), 0.0);
        assert_eq!(c.sample(Vec3::new(3.0, 3.0, 3.0)), 222.0);
    }

    #[test]
    fn non_finite_voxels_are_counted_and_poison_their_stencil() {
        let v = vec![1.0f32, 1.0, f32::NAN, 1.0, f32::INFINITY];
        let c = Channel::new("x", UVec3::new(5, 1, 1), VoxelData::from(v)).unwrap();
        assert_eq!(c.non_finite(), 2);
        assert_eq!(c.range(), Some(ValueRange { min: 1.0, max: 1.0 }));
        assert_eq!(c.sample(Vec3::new(0.75, 0.5, 0.5)), 1.0);
        assert!(!c.sample(Vec3::new(2.0, 0.5, 0.5)).is_finite());
        assert!(!c.sample(Vec3::new(4.2, 0.5, 0.5)).is_finite());
    }

    #[test]
    fn range_scan_matches_a_plain_fold() {
        let mut rng = crate::Rng::new(11, 2);
        for n in [1usize, 7, 8, 9, 100, 1001] {
            let v: Vec<f32> = (0..n)
                .map(|_| match rng.next_u32() % 10 {
                    0 => f32::NAN,
                    1 => f32::NEG_INFINITY,
                    _ => rng.next_f32() * 20.0 - 10.0,
                })
                .collect();
            let finite: Vec<f64> = v
                .iter()
                .filter(|x| x.is_finite())
                .map(|&x| x as f64)
                .collect();
            let expect = (!finite.is_empty()).then(|| ValueRange {
                min: finite.iter().fold(f64::INFINITY, |a, &b| a.min(b)),
                max: finite.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b)),
            });
            assert_eq!(scan(&v), (expect, (n - finite.len()) as u64), "n = {n}");
        }
    }

    /// The parallel scan of a large channel: a chunk of nothing but NaN, the extremes
    /// in later chunks, non-finite voxels counted across chunk boundaries.
    #[test]
    fn parallel_range_scan_merges_its_chunks() {
        let n = (1 << 20) * 3 + 12345;
        let mut v = vec![0.5f32; n];
        v[..1 << 20].fill(f32::NAN);
        v[(1 << 20) - 1 + 2] = f32::INFINITY;
        v[n - 1] = -3.0;
        v[2 << 20] = 7.0;
        v[(2 << 20) - 1] = f32::NEG_INFINITY;
        let expect = ValueRange {
            min: -3.0,
            max: 7.0,
        };
        assert_eq!(scan(&v), (Some(expect), (1 << 20) + 2));
        assert_eq!(scan(&vec![f32::NAN; n]), (None, n as u64));
    }

    #[test]
    fn volume_checks_dims_and_spacing() {
        let c = Arc::new(ramp());
        assert!(Volume::new(UVec3::splat(3), Vec3::ONE, vec![c.clone()]).is_ok());
        assert!(Volume::new(UVec3::splat(2), Vec3::ONE, vec![c.clone()]).is_err());
        assert!(Volume::new(UVec3::splat(3), Vec3::new(1.0, 0.0, 1.0), vec![c]).is_err());
        assert!(voxel_count(UVec3::new(u32::MAX, u32::MAX, u32::MAX)).is_err());
        assert!(voxel_count(UVec3::new(0, 1, 1)).is_err());
    }

    /// Prefetching any point, however absurd, touches nothing and changes nothing.
    #[test]
    fn prefetch_takes_any_point() {
        let c = Channel::new("x", UVec3::new(1, 1, 2), VoxelData::from(vec![0u8, 100])).unwrap();
        for q in [
            Vec3::splat(f32::NAN),
            Vec3::splat(f32::INFINITY),
            Vec3::splat(f32::NEG_INFINITY),
            Vec3::new(-1e30, 3e38, 0.5),
            Vec3::new(0.3, 0.9, 1.0),
        ] {
            c.prefetch(q);
        }
        assert_eq!(c.sample(Vec3::new(0.3, 0.9, 1.0)), 50.0);
    }

    /// A volume's stencil samples each of its channels, whatever their voxel type, to
    /// what the channel's own `sample` gives, edges and absurd points included.
    #[test]
    fn one_stencil_samples_every_channel_of_its_volume() {
        let d = UVec3::new(3, 2, 2);
        let f: Vec<f32> = (0..12).map(|n| (n * n) as f32 * 0.5 - 7.0).collect();
        let u: Vec<u16> = (0..12).map(|n| 1000 - 37 * n).collect();
        let c = |data: VoxelData| Arc::new(Channel::new("c", d, data).unwrap());
        let volume = Volume::new(d, Vec3::ONE, vec![c(f.into()), c(u.into())]).unwrap();
        for q in [
            Vec3::new(0.5, 0.5, 0.5),
            Vec3::new(1.7, 1.2, 0.9),
            Vec3::new(3.0, 2.0, 2.0),
            Vec3::new(-4.0, 9.0, 0.6),
            Vec3::splat(f32::NAN),
        ] {
            let stencil = volume.stencil(q);
            for channel in volume.channels() {
                assert_eq!(channel.sample_stencil(&stencil), channel.sample(q), "{q}");
                channel.prefetch_stencil(&stencil);
            }
        }
    }

    /// A stencil of a larger grid on a smaller channel stops at its bounds check.
    #[test]
    #[should_panic(expected = "stencil outside the channel")]
    fn a_stencil_of_a_larger_grid_is_refused() {
        let small = Channel::new("x", UVec3::splat(2), VoxelData::from(vec![0u8; 8])).unwrap();
        small.sample_stencil(&Stencil::new(UVec3::splat(4), Vec3::splat(3.9)));
    }

    #[test]
    fn one_voxel_thick_grids_sample() {
        let c = Channel::new("x", UVec3::new(1, 1, 2), VoxelData::from(vec![0u8, 100])).unwrap();
        assert_eq!(c.sample(Vec3::new(0.3, 0.9, 1.0)), 50.0);
    }
}
