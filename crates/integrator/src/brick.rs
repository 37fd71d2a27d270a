//! Bricks (SPEC section 9): a volume too big for one process split into `P` boxes of
//! whole macrocells, one per process, each read with the one-voxel apron trilinear
//! sampling needs and tracked as a medium of its own.
//!
//! - [`BrickLayout::split`]: a k-d split of the macrocell grid, along the longest axis
//!   of the occupied cells of each box, balancing the cells that hold medium under the
//!   TFs ([`Occupancy`]) — the tracking work — while no brick takes more than
//!   [`MEMORY_SLACK`] above its share of the cells (the memory).
//! - [`scan_slab`]: what a process learns of the whole volume without holding it: it
//!   streams a slab of macrocell layers and returns their value ranges and the
//!   channels' finite ranges, from which every process computes the same occupancy and
//!   the same layout.
//! - [`read_brick`] reads a brick's voxels (core and apron) through [`VoxelRows`], row
//!   by row, and [`brick_medium`] makes it a [`VolumeMedium`] restricted to the core
//!   box, with the whole volume's macrocell ranges and TF domains: inside its core a
//!   brick samples, and bounds, exactly as the whole volume does there. So the bricks
//!   tile the volume's box without overlap, and the sum of their media is the volume.
//!
//! Voxel coordinates here are the whole volume's unless a name says otherwise.

use crate::error::MediumError;
use crate::medium::{GridRegion, VolumeMedium};
use glam::{Affine3A, UVec3, Vec3};
use mdwt_accel::MacrocellGrid;
use mdwt_core::memory::{self, OutOfMemory};
use mdwt_core::volume::{StableBytes, ValueRange, voxel_count};
use mdwt_core::{Aabb, BakedTf, Channel, ScalarType, TransferFunction, Volume, VoxelData};
use rayon::prelude::*;
use std::ops::Range;
use std::sync::Arc;

/// How far above its share of the macrocells (`cells / P`) a brick may grow when the
/// split balances occupied cells: the bound on memory per process that balancing the
/// work may cost.
pub const MEMORY_SLACK: f64 = 0.25;

/// Bytes per read when whole rows are streamed (the layout's scan): few system calls,
/// little memory per thread.
const READ_BYTES: usize = 1 << 20;

/// Voxels around a brick's core that sampling needs: one for trilinear interpolation,
/// two when gradient shading takes central differences one voxel out.
pub fn apron(gradient_shading: bool) -> u32 {
    if gradient_shading { 2 } else { 1 }
}

/// Why bricks cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BrickError {
    /// A source could not give its voxels.
    #[error("{source_name}: {message}")]
    Read {
        /// The source (file) name.
        source_name: String,
        /// What went wrong.
        message: String,
    },
    /// Sources or grids that do not fit together.
    #[error("{0}")]
    Shape(String),
    /// The machine cannot hold it.
    #[error(transparent)]
    Memory(#[from] OutOfMemory),
    /// The brick is not a valid volume.
    #[error(transparent)]
    Volume(#[from] mdwt_core::VolumeError),
    /// The brick's medium cannot be prepared.
    #[error(transparent)]
    Medium(#[from] MediumError),
}

/// Which macrocells of a whole volume hold medium under its transfer functions (a
/// summed majorant above zero): where tracking has work to do.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Occupancy {
    cell_dims: UVec3,
    cells: Vec<bool>,
}

impl Occupancy {
    /// Occupancy of `cell_dims` cells, x fastest; `None` when the count differs.
    pub fn new(cell_dims: UVec3, cells: Vec<bool>) -> Option<Self> {
        (cells.len() as u64 == cell_dims.as_u64vec3().element_product())
            .then_some(Self { cell_dims, cells })
    }

    /// The occupied cells of a prepared (whole) medium.
    pub fn of_medium(medium: &VolumeMedium) -> Self {
        let m = medium.majorants();
        Self {
            cell_dims: medium.cells().cell_dims(),
            cells: (0..m.num_cells() as u32).map(|c| m.sum(c) > 0.0).collect(),
        }
    }

    /// Whether each cell of `ranges` (`[min, max]` per cell per channel, cell-major)
    /// holds medium under `tfs` (baked with the whole volume's value ranges).
    pub fn of_ranges(ranges: &[[f32; 2]], tfs: &[BakedTf]) -> Vec<bool> {
        let n = tfs.len().max(1);
        ranges
            .chunks(n)
            .map(|cell| {
                cell.iter()
                    .zip(tfs)
                    .any(|(&[lo, hi], tf)| tf.max_sigma(lo, hi) > 0.0)
            })
            .collect()
    }

    /// Cells per axis.
    pub fn cell_dims(&self) -> UVec3 {
        self.cell_dims
    }

    /// Occupied cells in the box `[lo, hi)` of cells.
    pub fn count(&self, lo: UVec3, hi: UVec3) -> u64 {
        let d = self.cell_dims;
        let mut n = 0;
        for z in lo.z..hi.z {
            for y in lo.y..hi.y {
                let row = (x_index(0, y, z, d)) as usize;
                n += self.cells[row + lo.x as usize..row + hi.x as usize]
                    .iter()
                    .filter(|&&o| o)
                    .count() as u64;
            }
        }
        n
    }

    /// Occupied cells per slice along `axis` of the box `[lo, hi)`.
    fn slices(&self, lo: UVec3, hi: UVec3, axis: usize) -> Vec<u64> {
        let d = self.cell_dims;
        let mut out = vec![0u64; (hi[axis] - lo[axis]) as usize];
        for z in lo.z..hi.z {
            for y in lo.y..hi.y {
                let row = x_index(0, y, z, d) as usize;
                for x in lo.x..hi.x {
                    if self.cells[row + x as usize] {
                        let c = UVec3::new(x, y, z);
                        out[(c[axis] - lo[axis]) as usize] += 1;
                    }
                }
            }
        }
        out
    }
}

fn x_index(x: u32, y: u32, z: u32, d: UVec3) -> u64 {
    x as u64 + d.x as u64 * (y as u64 + d.y as u64 * z as u64)
}

/// One brick: a box of whole macrocells `[cells_lo, cells_hi)` and the voxels
/// `[voxels_lo, voxels_hi)` it covers (its *core*; the last cells may be partial).
/// An empty brick (a volume with fewer cells than processes) covers nothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Brick {
    /// First macrocell.
    pub cells_lo: UVec3,
    /// One past the last macrocell.
    pub cells_hi: UVec3,
    /// First core voxel.
    pub voxels_lo: UVec3,
    /// One past the last core voxel.
    pub voxels_hi: UVec3,
    /// Macrocells in the brick that hold medium.
    pub occupied: u64,
}

impl Brick {
    /// Whether the brick covers no voxel.
    pub fn is_empty(&self) -> bool {
        !self.voxels_lo.cmplt(self.voxels_hi).all()
    }

    /// Macrocells in the brick.
    pub fn cells(&self) -> u64 {
        if self.is_empty() {
            0
        } else {
            (self.cells_hi - self.cells_lo)
                .as_u64vec3()
                .element_product()
        }
    }

    /// Core voxels.
    pub fn voxels(&self) -> u64 {
        if self.is_empty() {
            0
        } else {
            (self.voxels_hi - self.voxels_lo)
                .as_u64vec3()
                .element_product()
        }
    }

    /// The voxels a process holds for this brick: the core and `apron` voxels around
    /// it, within the volume's `dims`.
    pub fn data_box(&self, dims: UVec3, apron: u32) -> (UVec3, UVec3) {
        if self.is_empty() {
            return (UVec3::ZERO, UVec3::ZERO);
        }
        (
            self.voxels_lo.saturating_sub(UVec3::splat(apron)),
            (self.voxels_hi + apron).min(dims),
        )
    }

    /// Voxels of [`data_box`](Self::data_box).
    pub fn data_voxels(&self, dims: UVec3, apron: u32) -> u64 {
        let (lo, hi) = self.data_box(dims, apron);
        (hi - lo).as_u64vec3().element_product()
    }
}

/// A volume's bricks, one per process, in process order.
#[derive(Clone, Debug, PartialEq)]
pub struct BrickLayout {
    /// The whole volume's voxels per axis.
    pub dims: UVec3,
    /// Macrocell edge in voxels.
    pub macrocell: u32,
    /// Macrocells per axis.
    pub cell_dims: UVec3,
    /// Brick `r` belongs to process `r`.
    pub bricks: Vec<Brick>,
}

impl BrickLayout {
    /// Splits a `dims` volume with `macrocell`-voxel cells occupied as `occupancy` says
    /// into `parts` bricks: recursively, each box into two along the longest axis of
    /// its occupied cells (of the box itself when none is), the halves taking
    /// `⌊n/2⌋` and `⌈n/2⌉` of its `n` processes. The plane balances occupied cells in
    /// that ratio among the planes that keep both halves within [`MEMORY_SLACK`] of
    /// their share of the cells (the plane that best keeps them there when none does).
    /// Deterministic: every process computes the same layout.
    pub fn split(
        occupancy: &Occupancy,
        dims: UVec3,
        macrocell: u32,
        parts: usize,
    ) -> Result<Self, BrickError> {
        let macrocell = macrocell.max(1);
        let cell_dims = MacrocellGrid::cells_for(dims, macrocell)
            .map_err(|e| BrickError::Shape(e.to_string()))?;
        if occupancy.cell_dims() != cell_dims {
            return Err(BrickError::Shape(format!(
                "occupancy of {} cells for a grid of {} cells",
                occupancy.cell_dims(),
                cell_dims
            )));
        }
        if parts == 0 {
            return Err(BrickError::Shape("no process to give bricks to".into()));
        }
        let total = cell_dims.as_u64vec3().element_product() as f64;
        let cap = (1.0 + MEMORY_SLACK) * total / parts as f64;
        let mut boxes = Vec::with_capacity(parts);
        split_box(occupancy, UVec3::ZERO, cell_dims, parts, cap, &mut boxes);
        let bricks = boxes
            .into_iter()
            .map(|(lo, hi)| {
                if lo.cmplt(hi).all() {
                    Brick {
                        cells_lo: lo,
                        cells_hi: hi,
                        voxels_lo: lo * macrocell,
                        voxels_hi: (hi * macrocell).min(dims),
                        occupied: occupancy.count(lo, hi),
                    }
                } else {
                    Brick {
                        cells_lo: lo,
                        cells_hi: lo,
                        voxels_lo: UVec3::ZERO,
                        voxels_hi: UVec3::ZERO,
                        occupied: 0,
                    }
                }
            })
            .collect();
        Ok(Self {
            dims,
            macrocell,
            cell_dims,
            bricks,
        })
    }
}

/// Splits the cell box `[lo, hi)` among `parts` processes, appending their boxes in
/// order. Each brick should hold at most `cap` cells.
fn split_box(
    occ: &Occupancy,
    lo: UVec3,
    hi: UVec3,
    parts: usize,
    cap: f64,
    out: &mut Vec<(UVec3, UVec3)>,
) {
    if parts == 1 {
        out.push((lo, hi));
        return;
    }
    let (left, right) = (parts / 2, parts - parts / 2);
    let extent = hi.saturating_sub(lo);
    if extent.cmple(UVec3::ONE).all() {
        // One cell (or none): it cannot be split; the first process takes it.
        split_box(occ, lo, hi, left, cap, out);
        for _ in 0..right {
            out.push((hi, hi));
        }
        return;
    }
    // The longest axis of the occupied cells (of the box when none is), among the
    // axes that can be cut.
    let (olo, ohi) = occupied_bounds(occ, lo, hi).unwrap_or((lo, hi));
    let oext = ohi - olo;
    let axis = (0..3)
        .filter(|&a| extent[a] > 1)
        .max_by_key(|&a| (oext[a], extent[a], std::cmp::Reverse(a)))
        .unwrap_or(0);
    let slices = occ.slices(lo, hi, axis);
    let area = (extent.as_u64vec3().element_product() / extent[axis] as u64) as f64;
    let occupied: u64 = slices.iter().sum();
    let share = left as f64 / parts as f64;
    let n = extent[axis] as usize;
    // Planes at 1..n cells along the axis; score by (memory excess, work imbalance,
    // cell imbalance).
    let mut best: Option<(usize, (f64, f64, f64))> = None;
    let mut below = 0u64;
    for cut in 1..n {
        below += slices[cut - 1];
        let cells_left = area * cut as f64;
        let cells_right = area * (n - cut) as f64;
        let excess = (cells_left / left as f64 - cap)
            .max(cells_right / right as f64 - cap)
            .max(0.0);
        let work = if occupied > 0 {
            (below as f64 - share * occupied as f64).abs()
        } else {
            0.0
        };
        let size = (cells_left - share * (cells_left + cells_right)).abs();
        let score = (excess, work, size);
        if best.is_none_or(|(_, b)| score < b) {
            best = Some((cut, score));
        }
    }
    let cut = best.map_or(1, |(c, _)| c) as u32;
    let mut mid_hi = hi;
    mid_hi[axis] = lo[axis] + cut;
    let mut mid_lo = lo;
    mid_lo[axis] = lo[axis] + cut;
    split_box(occ, lo, mid_hi, left, cap, out);
    split_box(occ, mid_lo, hi, right, cap, out);
}

/// The bounding box of the occupied cells in `[lo, hi)`, `None` when none is.
fn occupied_bounds(occ: &Occupancy, lo: UVec3, hi: UVec3) -> Option<(UVec3, UVec3)> {
    let mut b: Option<(UVec3, UVec3)> = None;
    for axis in 0..3 {
        let s = occ.slices(lo, hi, axis);
        let first = s.iter().position(|&n| n > 0)?;
        let last = s.iter().rposition(|&n| n > 0)?;
        let (mut a, mut z) = b.unwrap_or((lo, hi));
        a[axis] = lo[axis] + first as u32;
        z[axis] = lo[axis] + last as u32 + 1;
        b = Some((a, z));
    }
    b
}

/// Rows of voxels of one channel of a whole volume, as little-endian bytes (the raw
/// file layout): how bricks are read without holding the volume. A raw file reads
/// them by offset; a volume in memory copies them ([`ChannelRows`]).
pub trait VoxelRows: Send + Sync {
    /// The source's name, for messages.
    fn name(&self) -> &str;
    /// Voxels per axis.
    fn dims(&self) -> UVec3;
    /// The stored type.
    fn scalar_type(&self) -> ScalarType;
    /// Fills `out` (a whole number of voxels) with the voxels from `(x0, y, z)` on in
    /// the volume's order (x fastest, then y, then z: a run may go on into the rows
    /// after), little-endian.
    fn read_voxels(&self, x0: u32, y: u32, z: u32, out: &mut [u8]) -> Result<(), String>;
}

/// A channel in memory as [`VoxelRows`].
pub struct ChannelRows(pub Arc<Channel>);

impl VoxelRows for ChannelRows {
    fn name(&self) -> &str {
        self.0.name()
    }

    fn dims(&self) -> UVec3 {
        self.0.dims()
    }

    fn scalar_type(&self) -> ScalarType {
        self.0.data().scalar_type()
    }

    fn read_voxels(&self, x0: u32, y: u32, z: u32, out: &mut [u8]) -> Result<(), String> {
        let size = self.scalar_type().size();
        let start = x_index(x0, y, z, self.dims()) as usize;
        let row = self
            .0
            .data()
            .slice(start, out.len() / size)
            .ok_or("voxels out of bounds")?;
        out.copy_from_slice(&row.to_le_bytes());
        Ok(())
    }
}

/// What a process learns of a whole volume from one slab of macrocell layers.
#[derive(Clone, Debug, PartialEq)]
pub struct SlabScan {
    /// The macrocell layers (along z) scanned.
    pub z_cells: Range<u32>,
    /// `[min, max]` per cell per channel of those layers, cell-major (x fastest), as
    /// [`MacrocellGrid`] computes them (the one-voxel apron included).
    pub ranges: Vec<[f32; 2]>,
    /// Per channel, the finite value range of the slab's voxels (its layers' own
    /// voxels, apron excluded), `None` when none is finite.
    pub value_ranges: Vec<Option<ValueRange>>,
    /// Per channel, non-finite voxels among them.
    pub non_finite: Vec<u64>,
}

/// The macrocell layers along z that process `part` of `parts` scans: an even split.
pub fn slab_cells(z_cells: u32, part: usize, parts: usize) -> Range<u32> {
    let at = |p: usize| (z_cells as u64 * p as u64 / parts.max(1) as u64) as u32;
    at(part)..at(part + 1)
}

/// Streams the voxels of macrocell layers `z_cells` (and the apron around them) of
/// `channels` (one volume's channels, same dims) row by row, holding one layer at a
/// time per thread, and returns what the layout needs of them.
pub fn scan_slab(
    channels: &[&dyn VoxelRows],
    macrocell: u32,
    z_cells: Range<u32>,
) -> Result<SlabScan, BrickError> {
    let dims = same_dims(channels)?;
    let m = macrocell.max(1);
    let cd = MacrocellGrid::cells_for(dims, m).map_err(|e| BrickError::Shape(e.to_string()))?;
    let z_cells = z_cells.start.min(cd.z)..z_cells.end.min(cd.z);
    let nc = channels.len();
    let layer_cells = (cd.x * cd.y) as usize;
    let slab_cells = layer_cells * z_cells.len();
    let empty = [f32::INFINITY, f32::NEG_INFINITY];
    let what = || format!("macrocell ranges of {} layers", z_cells.len());
    let mut ranges = memory::vec(what, (slab_cells * nc) as u64, empty)?;
    let mut value_ranges = vec![None; nc];
    let mut non_finite = vec![0u64; nc];
    if z_cells.is_empty() {
        return Ok(SlabScan {
            z_cells,
            ranges,
            value_ranges,
            non_finite,
        });
    }
    // Voxel layers whose stencils reach the slab's cells, and those the slab owns.
    let z_lo = (z_cells.start * m).saturating_sub(1);
    let z_hi = (z_cells.end * m).min(dims.z - 1);
    let own = z_cells.start * m..(z_cells.end * m).min(dims.z);
    for (n, ch) in channels.iter().enumerate() {
        let layers: Vec<LayerScan> = (z_lo..=z_hi)
            .into_par_iter()
            .map(|z| scan_layer(*ch, dims, cd, m, z, own.contains(&z)))
            .collect::<Result<_, _>>()?;
        for (z, layer) in (z_lo..=z_hi).zip(&layers) {
            non_finite[n] += layer.non_finite;
            value_ranges[n] = union(value_ranges[n], layer.range);
            for cz in cells_reached(z, m, cd.z) {
                if !z_cells.contains(&cz) {
                    continue;
                }
                let base = (cz - z_cells.start) as usize * layer_cells;
                for (c, r) in layer.cells.iter().enumerate() {
                    let out = &mut ranges[(base + c) * nc + n];
                    out[0] = out[0].min(r[0]);
                    out[1] = out[1].max(r[1]);
                }
            }
        }
    }
    Ok(SlabScan {
        z_cells,
        ranges,
        value_ranges,
        non_finite,
    })
}

/// One voxel layer's contribution: per (x, y) cell the range of the voxels of the
/// layer its stencils touch, and (for owned layers) the finite range and non-finite
/// count.
struct LayerScan {
    cells: Vec<[f32; 2]>,
    range: Option<ValueRange>,
    non_finite: u64,
}

fn scan_layer(
    ch: &dyn VoxelRows,
    dims: UVec3,
    cd: UVec3,
    m: u32,
    z: u32,
    owned: bool,
) -> Result<LayerScan, BrickError> {
    let ty = ch.scalar_type();
    let float = matches!(ty, ScalarType::F32 | ScalarType::F64);
    let row_bytes = dims.x as usize * ty.size();
    // Rows are read a block at a time (one read of about `READ_BYTES`), decoded one
    // at a time.
    let block_rows = (READ_BYTES / row_bytes).clamp(1, dims.y as usize);
    let mut block = vec![0u8; block_rows * row_bytes];
    let mut values = Vec::with_capacity(dims.x as usize);
    let empty = [f32::INFINITY, f32::NEG_INFINITY];
    let mut cells = vec![empty; (cd.x * cd.y) as usize];
    let (mut lo, mut hi, mut bad) = (f64::INFINITY, f64::NEG_INFINITY, 0u64);
    let mut row_cells = vec![empty; cd.x as usize];
    for y in 0..dims.y {
        let in_block = y as usize % block_rows;
        if in_block == 0 {
            let rows = block_rows.min((dims.y - y) as usize);
            ch.read_voxels(0, y, z, &mut block[..rows * row_bytes])
                .map_err(|message| BrickError::Read {
                    source_name: ch.name().to_string(),
                    message,
                })?;
        }
        let bytes = &block[in_block * row_bytes..(in_block + 1) * row_bytes];
        decode(ty, bytes, &mut values);
        if owned {
            for &v in &values {
                if float && !v.is_finite() {
                    bad += 1;
                } else {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
        }
        for (cx, r) in row_cells.iter_mut().enumerate() {
            let a = (cx as u32 * m).saturating_sub(1) as usize;
            let b = (((cx as u32 + 1) * m).min(dims.x - 1)) as usize;
            let (mut mn, mut mx) = (f32::INFINITY, f32::NEG_INFINITY);
            for &v in &values[a..=b] {
                let v = v as f32;
                // As `Channel::block_range`: non-finite values take no part.
                if !float || v.is_finite() {
                    mn = mn.min(v);
                    mx = mx.max(v);
                }
            }
            *r = [mn, mx];
        }
        for cy in cells_reached(y, m, cd.y) {
            let row = &mut cells[(cy * cd.x) as usize..((cy + 1) * cd.x) as usize];
            for (o, r) in row.iter_mut().zip(&row_cells) {
                o[0] = o[0].min(r[0]);
                o[1] = o[1].max(r[1]);
            }
        }
    }
    Ok(LayerScan {
        cells,
        range: (lo <= hi).then_some(ValueRange { min: lo, max: hi }),
        non_finite: bad,
    })
}

/// The cells `c < cells` whose stencil range `[c·m − 1, (c+1)·m]` holds voxel `v`.
fn cells_reached(v: u32, m: u32, cells: u32) -> Range<u32> {
    let first = v.div_ceil(m).saturating_sub(1);
    let last = ((v + 1) / m).min(cells - 1);
    first..last + 1
}

/// The union of two finite ranges.
pub fn union(a: Option<ValueRange>, b: Option<ValueRange>) -> Option<ValueRange> {
    match (a, b) {
        (Some(a), Some(b)) => Some(ValueRange {
            min: a.min.min(b.min),
            max: a.max.max(b.max),
        }),
        (a, b) => a.or(b),
    }
}

/// Little-endian voxels of `ty` as `f64` (exact for every type).
fn decode(ty: ScalarType, bytes: &[u8], out: &mut Vec<f64>) {
    out.clear();
    macro_rules! each {
        ($t:ty, $n:expr) => {
            out.extend(
                bytes
                    .chunks_exact($n)
                    .map(|b| <$t>::from_le_bytes(b.try_into().expect("chunk of $n")) as f64),
            )
        };
    }
    match ty {
        ScalarType::U8 => out.extend(bytes.iter().map(|&b| b as f64)),
        ScalarType::I8 => out.extend(bytes.iter().map(|&b| b as i8 as f64)),
        ScalarType::U16 => each!(u16, 2),
        ScalarType::I16 => each!(i16, 2),
        ScalarType::U32 => each!(u32, 4),
        ScalarType::I32 => each!(i32, 4),
        ScalarType::F32 => each!(f32, 4),
        ScalarType::F64 => each!(f64, 8),
    }
}

fn same_dims(channels: &[&dyn VoxelRows]) -> Result<UVec3, BrickError> {
    let first = channels
        .first()
        .ok_or_else(|| BrickError::Shape("a volume needs at least one channel".into()))?;
    let dims = first.dims();
    voxel_count(dims)?;
    if let Some(c) = channels.iter().find(|c| c.dims() != dims) {
        return Err(BrickError::Shape(format!(
            "{} has {} voxels, {} has {}",
            c.name(),
            c.dims(),
            first.name(),
            dims
        )));
    }
    Ok(dims)
}

/// Reads brick `brick` of `channels` (core and `apron`) into a volume of its own with
/// voxel `spacing`, row by row in parallel; nothing outside the brick's box is read.
/// An empty brick is an error (it holds no volume).
pub fn read_brick(
    channels: &[&dyn VoxelRows],
    brick: &Brick,
    apron: u32,
    spacing: Vec3,
) -> Result<Volume, BrickError> {
    let dims = same_dims(channels)?;
    if brick.is_empty() {
        return Err(BrickError::Shape("an empty brick holds no voxels".into()));
    }
    let (lo, hi) = brick.data_box(dims, apron);
    let bdims = hi - lo;
    let count = bdims.as_u64vec3().element_product();
    let mut out = Vec::with_capacity(channels.len());
    for ch in channels {
        let size = ch.scalar_type().size();
        let row = bdims.x as usize * size;
        let what = || format!("a brick of {bdims} voxels of {}", ch.name());
        let mut bytes = memory::vec(what, count * size as u64, 0u8)?;
        bytes
            .par_chunks_mut(row * bdims.y as usize)
            .enumerate()
            .try_for_each(|(k, layer)| {
                if lo.x == 0 && hi.x == dims.x {
                    // Whole rows: the layer's rows follow each other in the source.
                    ch.read_voxels(0, lo.y, lo.z + k as u32, layer)
                } else {
                    for (j, r) in layer.chunks_exact_mut(row).enumerate() {
                        ch.read_voxels(lo.x, lo.y + j as u32, lo.z + k as u32, r)?;
                    }
                    Ok(())
                }
            })
            .map_err(|message: String| BrickError::Read {
                source_name: ch.name().to_string(),
                message,
            })?;
        if cfg!(target_endian = "big") {
            bytes.chunks_exact_mut(size).for_each(<[u8]>::reverse);
        }
        let owner: Arc<dyn StableBytes> = Arc::new(bytes);
        let data = VoxelData::from_shared_bytes(ch.scalar_type(), owner, 0, count as usize)
            .map_err(|e| BrickError::Shape(e.to_string()))?;
        out.push(Arc::new(Channel::new(ch.name(), bdims, data)?));
    }
    Ok(Volume::new(bdims, spacing, out)?)
}

/// What a brick's medium needs of the whole volume it comes from.
#[derive(Clone, Debug)]
pub struct WholeVolume {
    /// Voxels per axis.
    pub dims: UVec3,
    /// Voxel spacing.
    pub spacing: Vec3,
    /// The instance transform (local → world).
    pub transform: Affine3A,
    /// The finite value range of each channel (the TFs' default domains).
    pub value_ranges: Vec<Option<ValueRange>>,
}

impl WholeVolume {
    /// World bounds of the whole instance.
    pub fn world_bounds(&self) -> Aabb {
        Aabb::new(Vec3::ZERO, self.dims.as_vec3() * self.spacing).transformed(&self.transform)
    }
}

/// The medium of brick `brick` of `whole`, from its voxels `volume` (as
/// [`read_brick`] returns them, with `apron`): placed where the whole volume's voxels
/// are, restricted to the brick's core box, with macrocell ranges over the brick's
/// cells computed from its voxels (the apron makes them the whole volume's) and TFs
/// over the whole volume's value ranges.
pub fn brick_medium(
    volume: Arc<Volume>,
    brick: &Brick,
    apron: u32,
    whole: &WholeVolume,
    macrocell: u32,
    tfs: &[TransferFunction],
    unit_distance: f32,
) -> Result<VolumeMedium, BrickError> {
    let (g0, g1) = brick.data_box(whole.dims, apron);
    if volume.dims() != g1 - g0 || brick.is_empty() {
        return Err(BrickError::Shape(format!(
            "a brick of {} voxels read for a box of {}",
            volume.dims(),
            g1 - g0
        )));
    }
    let m = macrocell.max(1);
    let cells_dims = brick.cells_hi - brick.cells_lo;
    let core_lo = brick.voxels_lo - g0;
    let core_hi = brick.voxels_hi - g0;
    let nc = volume.num_channels();
    let count = cells_dims.as_u64vec3().element_product();
    let what = || format!("macrocell ranges of a brick of {cells_dims} cells");
    let mut ranges = memory::vec(what, count * nc as u64, [0.0f32; 2])?;
    let bdims = volume.dims();
    ranges
        .par_chunks_mut(nc)
        .enumerate()
        .for_each(|(cell, out)| {
            let c = UVec3::new(
                cell as u32 % cells_dims.x,
                (cell as u32 / cells_dims.x) % cells_dims.y,
                cell as u32 / (cells_dims.x * cells_dims.y),
            );
            // The whole grid's stencil range of this cell, in brick voxels.
            let lo = (core_lo + c * m).saturating_sub(UVec3::ONE);
            let hi = (core_lo + (c + 1) * m).min(bdims - 1);
            for (n, ch) in volume.channels().iter().enumerate() {
                out[n] = ch
                    .block_range(lo, hi)
                    .map_or([f32::INFINITY, f32::NEG_INFINITY], |(a, b)| [a, b]);
            }
        });
    let cells = MacrocellGrid::from_ranges(cells_dims, m, nc, ranges)
        .ok_or_else(|| BrickError::Shape("brick macrocell grid".into()))?;
    let g0f = g0.as_vec3();
    let region = GridRegion {
        core_lo,
        core_hi,
        whole: Aabb::new(-g0f, whole.dims.as_vec3() - g0f),
        value_ranges: whole.value_ranges.clone(),
    };
    let transform = whole.transform * Affine3A::from_translation(g0f * whole.spacing);
    // The fine level of a single-process medium, within the same budget, on the
    // brick's voxels (its ranges use the apron as the whole volume's use neighbours).
    let fine = VolumeMedium::fine_cells_for(&volume, m)?;
    Ok(VolumeMedium::in_region(
        volume,
        transform,
        tfs,
        unit_distance,
        (Arc::new(cells), fine),
        Some(region),
        None,
    )?)
}

/// Bytes of the fine level a brick medium of `dims` voxels (apron included) of
/// `channels` channels on macrocells of `macrocell` voxels holds: a single-process
/// medium's of that size (as [`VolumeMedium::fine_cells_for`] decides), 0 where it has
/// none (over [`FINE_BUDGET`](crate::FINE_BUDGET)).
pub fn fine_bytes(dims: UVec3, channels: usize, macrocell: u32) -> u64 {
    let bytes = mdwt_accel::FineMajorants::bytes_for(dims, channels, crate::FINE_CELL);
    if macrocell.max(1) > crate::FINE_CELL && bytes <= crate::FINE_BUDGET {
        bytes
    } else {
        0
    }
}

/// SplitMix64's finaliser.
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

/// The seed of brick `brick`'s random streams for `purpose` (0: camera tracking,
/// `1 + l`: shadow rays towards light `l`) under the user's `seed`: streams
/// `Rng::for_sample(brick_seed(..), pixel, sample)` of different bricks, purposes and
/// samples are independent, and none is a camera sample's own stream.
pub fn brick_seed(seed: u64, brick: u64, purpose: u64) -> u64 {
    mix64(
        seed ^ mix64(
            0x6a09e667f3bcc909
                ^ mix64(brick.wrapping_add(1))
                ^ purpose.wrapping_mul(0x9e3779b97f4a7c15),
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use mdwt_core::Rng;

    fn volume(dims: UVec3, seed: u64, hole: bool) -> Volume {
        let mut rng = Rng::new(seed, 7);
        let n = (dims.x * dims.y * dims.z) as usize;
        let a: Vec<f32> = (0..n)
            .map(|i| {
                let x = (i as u32 % dims.x) as f32 / dims.x as f32;
                if hole && x < 0.25 {
                    0.0
                } else {
                    rng.next_f32() * 10.0
                }
            })
            .collect();
        let b: Vec<u16> = (0..n)
            .map(|i| {
                let x = (i as u32 % dims.x) as f32 / dims.x as f32;
                if hole && x < 0.25 {
                    0
                } else {
                    1 + (rng.next_u32() % 1000) as u16
                }
            })
            .collect();
        let ca = Channel::new("a", dims, VoxelData::from(a)).unwrap();
        let cb = Channel::new("b", dims, VoxelData::from(b)).unwrap();
        Volume::new(
            dims,
            Vec3::new(1.0, 0.5, 2.0),
            vec![Arc::new(ca), Arc::new(cb)],
        )
        .unwrap()
    }

    fn tfs() -> Vec<TransferFunction> {
        vec![
            TransferFunction::new(
                vec![[0.0, 1.0, 0.5, 0.2]],
                vec![[0.0, 0.0], [0.3, 0.0], [1.0, 0.9]],
            ),
            TransferFunction::new(
                vec![[0.0, 0.2, 0.5, 1.0]],
                vec![[0.0, 0.0], [0.001, 0.2], [1.0, 0.4]],
            ),
        ]
    }

    #[test]
    fn slab_scans_are_the_macrocell_grid() {
        let dims = UVec3::new(13, 9, 22);
        let v = volume(dims, 3, false);
        let rows: Vec<ChannelRows> = v
            .channels()
            .iter()
            .map(|c| ChannelRows(c.clone()))
            .collect();
        let rows: Vec<&dyn VoxelRows> = rows.iter().map(|r| r as &dyn VoxelRows).collect();
        for m in [1, 4, 5] {
            let grid = MacrocellGrid::build(&v, m).unwrap();
            let cz = grid.cell_dims().z;
            let mut ranges = Vec::new();
            let (mut vr, mut bad) = (vec![None; 2], vec![0; 2]);
            for part in 0..3 {
                let s = scan_slab(&rows, m, slab_cells(cz, part, 3)).unwrap();
                ranges.extend(s.ranges);
                for n in 0..2 {
                    vr[n] = union(vr[n], s.value_ranges[n]);
                    bad[n] += s.non_finite[n];
                }
            }
            let expect: Vec<[f32; 2]> = (0..grid.num_cells())
                .flat_map(|c| (0..2).map(move |n| (c, n)))
                .map(|(c, n)| grid.range(c, n))
                .collect();
            assert_eq!(ranges, expect, "macrocell {m}");
            for (r, c) in vr.iter().zip(v.channels()) {
                assert_eq!(*r, c.range());
            }
            assert_eq!(bad, [0, 0]);
        }
    }

    #[test]
    fn splits_balance_occupied_cells_within_the_memory_slack() {
        let dims = UVec3::new(96, 24, 24);
        let v = volume(dims, 5, true);
        let medium = VolumeMedium::new(Arc::new(v), Affine3A::IDENTITY, &tfs(), 1.0, 4).unwrap();
        let occ = Occupancy::of_medium(&medium);
        let total_occ = occ.count(UVec3::ZERO, occ.cell_dims());
        for parts in 1..=7 {
            let layout = BrickLayout::split(&occ, dims, 4, parts).unwrap();
            assert_eq!(layout.bricks.len(), parts);
            // The bricks tile the grid: every cell in exactly one.
            let cd = layout.cell_dims;
            let mut seen = vec![0u8; cd.as_u64vec3().element_product() as usize];
            for b in &layout.bricks {
                for z in b.cells_lo.z..b.cells_hi.z {
                    for y in b.cells_lo.y..b.cells_hi.y {
                        for x in b.cells_lo.x..b.cells_hi.x {
                            seen[x_index(x, y, z, cd) as usize] += 1;
                        }
                    }
                }
            }
            assert!(seen.iter().all(|&s| s == 1), "{parts}");
            let cells = cd.as_u64vec3().element_product() as f64;
            let occupied: u64 = layout.bricks.iter().map(|b| b.occupied).sum();
            assert_eq!(occupied, total_occ);
            for b in &layout.bricks {
                assert!(
                    b.cells() as f64 <= (1.0 + MEMORY_SLACK) * cells / parts as f64 * 1.15,
                    "{parts}: {b:?}"
                );
            }
            if parts == 2 {
                // A quarter of the volume is empty: the occupied cells, not the size,
                // are split evenly, as far as the slack lets.
                let [a, b] = [layout.bricks[0], layout.bricks[1]];
                assert!(a.cells() > b.cells(), "{a:?} {b:?}");
                assert!(a.occupied.abs_diff(b.occupied) < total_occ / 2);
            }
        }
        // More processes than cells: the extra bricks are empty.
        let tiny = Occupancy::new(UVec3::new(2, 1, 1), vec![true, true]).unwrap();
        let l = BrickLayout::split(&tiny, UVec3::new(8, 4, 4), 4, 3).unwrap();
        assert_eq!(l.bricks.iter().filter(|b| b.is_empty()).count(), 1);
        assert_eq!(l.bricks.iter().map(|b| b.voxels()).sum::<u64>(), 8 * 16);
    }

    /// Inside its core box a brick samples exactly as the whole volume (same voxels,
    /// same weights), and its majorants are the whole volume's of those cells.
    #[test]
    fn bricks_sample_and_bound_as_the_whole_volume() {
        let dims = UVec3::new(23, 17, 30);
        let v = Arc::new(volume(dims, 11, false));
        let transform =
            Affine3A::from_rotation_z(0.3) * Affine3A::from_translation(Vec3::new(2.0, -1.0, 0.5));
        let whole_medium = VolumeMedium::new(v.clone(), transform, &tfs(), 1.5, 4).unwrap();
        let occ = Occupancy::of_medium(&whole_medium);
        let whole = WholeVolume {
            dims,
            spacing: v.spacing(),
            transform,
            value_ranges: v.channels().iter().map(|c| c.range()).collect(),
        };
        let rows: Vec<ChannelRows> = v
            .channels()
            .iter()
            .map(|c| ChannelRows(c.clone()))
            .collect();
        let rows: Vec<&dyn VoxelRows> = rows.iter().map(|r| r as &dyn VoxelRows).collect();
        let layout = BrickLayout::split(&occ, dims, 4, 4).unwrap();
        let mut rng = Rng::new(1, 2);
        let mut bounds = Aabb::EMPTY;
        for gradient in [false, true] {
            let apron = apron(gradient);
            for b in &layout.bricks {
                let bv = Arc::new(read_brick(&rows, b, apron, v.spacing()).unwrap());
                let (g0, _) = b.data_box(dims, apron);
                let medium = brick_medium(bv.clone(), b, apron, &whole, 4, &tfs(), 1.5).unwrap();
                bounds = bounds.union(&medium.world_bounds());
                for _ in 0..500 {
                    // Points with few fraction bits, so q − g0 is exact.
                    let t = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
                    let q = b.voxels_lo.as_vec3()
                        + ((b.voxels_hi - b.voxels_lo).as_vec3() * t * 64.0).floor() / 64.0;
                    for n in 0..2 {
                        let full = v.channels()[n].sample(q);
                        let part = bv.channels()[n].sample(q - g0.as_vec3());
                        assert_eq!(full.to_bits(), part.to_bits(), "brick {b:?} at {q}");
                    }
                    let p = transform.transform_point3(q * v.spacing());
                    if gradient {
                        for n in 0..2 {
                            let (a, g) = (
                                whole_medium.sigma_gradient(n, p),
                                medium.sigma_gradient(n, p),
                            );
                            assert!((a - g).length() <= 1e-3 * (1.0 + a.length()), "{a} {g}");
                        }
                    }
                }
                let wm = whole_medium.majorants();
                let bm = medium.majorants();
                let cd = b.cells_hi - b.cells_lo;
                for c in 0..bm.num_cells() as u32 {
                    let l = UVec3::new(c % cd.x, (c / cd.x) % cd.y, c / (cd.x * cd.y)) + b.cells_lo;
                    let w = whole_medium.cells().linear(l);
                    assert_eq!(bm.channels(c), wm.channels(w));
                }
            }
        }
        let wb = whole_medium.world_bounds();
        assert!(
            (bounds.min - wb.min).abs().max_element() < 1e-4
                && (bounds.max - wb.max).abs().max_element() < 1e-4
        );
    }

    /// A brick medium carries the fine level a single-process medium of its size has,
    /// and its pre-test changes no decision: at the same points (dyadic, so both media
    /// compute the same grid points bit for bit) every tentative-collision test gives
    /// the whole volume's answer, while the fine level spares density evaluations.
    #[test]
    fn bricks_carry_the_fine_level_and_it_changes_no_decision() {
        use crate::settings::Blend;
        use crate::tracking::Counters;
        use mdwt_core::Ray;
        let dims = UVec3::new(23, 17, 30);
        let v = Arc::new(volume(dims, 5, true));
        let whole_medium =
            VolumeMedium::new(v.clone(), Affine3A::IDENTITY, &tfs(), 1.5, 4).unwrap();
        assert_eq!(whole_medium.fine_cell(), Some(crate::medium::FINE_CELL));
        let whole = WholeVolume {
            dims,
            spacing: v.spacing(),
            transform: Affine3A::IDENTITY,
            value_ranges: v.channels().iter().map(|c| c.range()).collect(),
        };
        let rows: Vec<ChannelRows> = v
            .channels()
            .iter()
            .map(|c| ChannelRows(c.clone()))
            .collect();
        let rows: Vec<&dyn VoxelRows> = rows.iter().map(|r| r as &dyn VoxelRows).collect();
        let layout = BrickLayout::split(&Occupancy::of_medium(&whole_medium), dims, 4, 3).unwrap();
        let mut rng = Rng::new(3, 4);
        let (mut yes, mut no) = (0u32, 0u32);
        for apron in [1, 2] {
            for b in layout.bricks.iter().filter(|b| !b.is_empty()) {
                let bv = Arc::new(read_brick(&rows, b, apron, v.spacing()).unwrap());
                let medium = brick_medium(bv, b, apron, &whole, 4, &tfs(), 1.5).unwrap();
                assert_eq!(medium.fine_cell(), Some(crate::medium::FINE_CELL));
                let (g0, g1) = b.data_box(dims, apron);
                assert_eq!(
                    medium.accel_bytes() - medium.cells().bytes() - medium.majorants().bytes(),
                    fine_bytes(g1 - g0, 2, 4) as usize
                );
                let (mut cw, mut cb) = (Counters::default(), Counters::default());
                let mut tests = 0u64;
                for _ in 0..400 {
                    let t = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
                    // Strictly inside the core (a ray along its face may miss it).
                    let q = b.voxels_lo.as_vec3()
                        + (((b.voxels_hi - b.voxels_lo).as_vec3() * t * 64.0).floor() + 0.5) / 64.0;
                    let p = q * v.spacing();
                    // Along x, from 64 world units before the point.
                    let ray = Ray::new(p - Vec3::X * 64.0, Vec3::X);
                    let (Some(wr), Some(br)) = (
                        whole_medium.ray(&ray, 0.0, f32::INFINITY),
                        medium.ray(&ray, 0.0, f32::INFINITY),
                    ) else {
                        panic!("a ray through {q} misses the brick {b:?}");
                    };
                    for k in 0..3 {
                        let threshold = rng.next_f32() * 2.0;
                        let (a, c) = if k < 2 {
                            (
                                wr.sigma_exceeds(k, 64.0, threshold, &mut cw),
                                br.sigma_exceeds(k, 64.0, threshold, &mut cb),
                            )
                        } else {
                            (
                                wr.blended_sigma_exceeds(Blend::Density, 64.0, threshold, &mut cw),
                                br.blended_sigma_exceeds(Blend::Density, 64.0, threshold, &mut cb),
                            )
                        };
                        assert_eq!(a, c, "brick {b:?} at {q}, test {k}, threshold {threshold}");
                        tests += if k < 2 { 1 } else { 2 };
                        if a {
                            yes += 1;
                        } else {
                            no += 1;
                        }
                    }
                }
                assert!(
                    cb.density_samples < tests,
                    "{} of {tests}",
                    cb.density_samples
                );
            }
        }
        assert!(yes > 100 && no > 100, "{yes} real, {no} null");
    }

    #[test]
    fn brick_streams_differ() {
        let a = brick_seed(1, 0, 0);
        assert_ne!(a, brick_seed(1, 1, 0));
        assert_ne!(a, brick_seed(1, 0, 1));
        assert_ne!(a, brick_seed(2, 0, 0));
        assert_eq!(cells_reached(0, 4, 3), 0..1);
        assert_eq!(cells_reached(3, 4, 3), 0..2);
        assert_eq!(cells_reached(4, 4, 3), 0..2);
        assert_eq!(cells_reached(11, 4, 3), 2..3);
    }
}
