//! A volume instance prepared for tracking, and the one interface trackers see of it.
//!
//! [`VolumeMedium`] owns what a placed volume needs: the grid-space transform, the baked
//! transfer functions, the macrocell value ranges (shared between instances of one
//! volume) and the majorants under the current TFs.
//!
//! Trackers never see the macrocell grid. A ray entering an instance becomes a
//! [`MediumRay`], which answers two questions, in the shape of pbrt-v4's
//! `Medium::SampleRay` and `RayMajorantIterator`:
//! - *which majorants hold where*: an iterator of [`MajorantSegment`]s `(t0, t1,
//!   majorant)` in ray order, for the kind of majorant a method needs
//!   ([`MediumRay::segments`] with [`MediumRay::per_channel`], [`MediumRay::one_channel`],
//!   [`MediumRay::blend_of`] or [`MediumRay::blend_in_cell`], whose segments carry
//!   their macrocell);
//! - *what the medium is at `t`*: [`MediumRay::sigma_exceeds`] (a collision test),
//!   [`MediumRay::color`],
//!   [`MediumRay::at`] for several channels at one point, and the blended extinction
//!   of every channel ([`MediumRay::blended_sigma_exceeds_in`],
//!   [`MediumRay::blended_sigma_in`], which fetch only the channels whose fine or
//!   macrocell majorant is not 0 at the point).
//!
//! How the segments are generated is private to this module, so a hierarchical or
//! empty-space-skipping traversal can replace it without a tracker changing. Today it
//! is one DDA over the macrocell grid, clipped to the box of occupied macrocells (those
//! with a non-zero majorant under the current TFs): outside it every majorant is zero,
//! so a tracker would only pass through, and the DDA need not step those cells.
//!
//! **Fine majorants.** Where memory allows ([`FINE_BUDGET`]) a medium also holds
//! majorants of 2-voxel cells ([`FineMajorants`]). The collision tests
//! ([`MediumRay::sigma_exceeds`], [`MediumRay::blended_sigma_exceeds_in`]) compare the
//! tracker's threshold `ξ·M` with the fine majorant first and evaluate the density only
//! where it cannot prove the collision null: the same random numbers, the same
//! decisions, far fewer fetches (the coarse grid stays what the DDA steps). Where
//! several channels are evaluated at one point, a channel whose majorant there is 0
//! (the fine one, or without a fine level the macrocell's, which holds the point
//! within its apron) is not fetched: its `σ` is exactly 0.
//!
//! **Units.** Everything a [`MediumRay`] answers is per *world* unit along the ray, so
//! trackers can compare and combine instances freely. Transfer functions give
//! extinction per unit of the volume's own frame (SPEC section 2: its spacing units,
//! before the instance transform `A`); along a unit world direction `ω` that is
//! `σ_world = σ · |A⁻¹ω|`, a per-ray factor (the ray's *density scale*) applied to
//! every extinction and majorant the ray hands out. It is exactly 1 for rigid
//! placements (orthonormal `A`), so an instance keeps its look when it is scaled.

use crate::error::MediumError;
use crate::settings::Blend;
use crate::tracking::{Counters, SegmentMajorant};
use glam::{Affine3A, Mat3A, Vec3};
use mdwt_accel::{Dda, FineMajorants, MacrocellGrid, MajorantGrid};
use mdwt_core::volume::ValueRange;
use mdwt_core::{Aabb, BakedTf, Ray, Shading, Stencil, TransferFunction, Volume};
use std::sync::Arc;

/// The most channels one instance may have: trackers keep one clock per channel on
/// the stack, so the hot loop never allocates.
pub const MAX_CHANNELS: usize = 64;

/// Edge in voxels of the fine majorant cells, the size at which the paper's
/// supplement finds method #3 fastest and at which our pre-test rejects the most.
pub const FINE_CELL: u32 = 2;

/// The most bytes a medium spends on fine majorants: a fine level is built only when
/// its ranges and majorants fit (3.4 M 2-voxel cells of one channel, about 300³
/// voxels; 1.2 M of four channels, about 210³). Larger volumes track on the coarse
/// grid alone, which keeps their memory close to the data: 2-voxel ranges and
/// majorants of four float32 channels would be 44 % of the voxels, and 4-voxel ones
/// were measured slower than none on the 4 × 512³ volume (BENCHMARKS.md).
pub const FINE_BUDGET: u64 = 64 << 20;

/// The macrocell edge (voxels) of a volume whose size nobody chose and whose fine
/// level does not fit in [`FINE_BUDGET`], which the size choice reads: the paper's
/// and the earlier default.
pub const FALLBACK_MACROCELL: u32 = 8;

/// One volume instance ready to be tracked. Rays are traced in the volume's *grid
/// space* (voxel units, box `[0, X] × [0, Y] × [0, Z]`): the world ray is mapped by the
/// inverse instance transform and the spacing, and its direction is not renormalised,
/// so the parameter `t` is world distance in every instance.
#[derive(Clone, Debug)]
pub struct VolumeMedium {
    volume: Arc<Volume>,
    world_to_grid: Affine3A,
    /// `A⁻¹` of the instance transform's linear part where `A` is not orthonormal;
    /// `None`: the density scale is 1.
    local_from_world: Option<Mat3A>,
    unit_distance: f32,
    grid_box: Aabb,
    world_bounds: Aabb,
    min_world_spacing: f32,
    tfs: Vec<BakedTf>,
    sources: Vec<TransferFunction>,
    shading: Vec<Shading>,
    cells: Arc<MacrocellGrid>,
    majorants: MajorantGrid,
    /// Where segments are generated: the grid-space box of the macrocells with a
    /// non-zero majorant.
    occupied_box: Occupied,
    /// Majorants of [`FINE_CELL`]-voxel cells for the collision pre-test, when they
    /// fit in [`FINE_BUDGET`] and are finer than the macrocells.
    fine: Option<FineMajorants>,
    /// Where the macrocell grid starts in the volume's grid (0 but for a brick).
    cells_origin: Vec3,
    /// Whether trackers prefetch the voxels of their next tentative collision: only
    /// for voxels that cannot stay in the caches, where the fetch is a wait on
    /// memory (on a volume that fits, the prefetch's own cost was measured to exceed
    /// its gain).
    prefetch: bool,
    /// The box gradient samples are clamped to: the grid box, or for a brick the whole
    /// volume's box in the brick's grid.
    clamp_box: Aabb,
    /// The finite value ranges the TFs' default domains come from: the channels' own,
    /// or for a brick the whole volume's.
    value_ranges: Vec<Option<ValueRange>>,
}

/// The part of a larger volume's grid a medium covers: a brick (see `crate::brick`),
/// whose volume holds the core voxels and an apron around them. Voxel coordinates are
/// the brick volume's own.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct GridRegion {
    /// First core voxel: the first macrocell starts here (the apron lies below it).
    pub core_lo: glam::UVec3,
    /// One past the last core voxel. The medium exists in `[core_lo, core_hi)` only.
    pub core_hi: glam::UVec3,
    /// The whole volume's grid box in the brick's voxel coordinates.
    pub whole: Aabb,
    /// The whole volume's finite value range per channel.
    pub value_ranges: Vec<Option<ValueRange>>,
}

/// What [`VolumeMedium::chosen_cells`] chose for a volume under its TFs.
#[derive(Clone, Debug)]
pub struct ChosenCells {
    /// The macrocell edge in voxels.
    pub size: u32,
    /// The macrocell ranges of that size, pooled from the fine ranges; `None` when the
    /// size is the fine ranges' own.
    pub cells: Option<MacrocellGrid>,
    /// The fine ranges' majorants under the TFs and unit distance of the choice
    /// (`None` when no size could be chosen from them): the medium's fine level, or
    /// its majorants at the fine size, computed once.
    pub fine_majorants: Option<MajorantGrid>,
}

impl VolumeMedium {
    /// Prepares `volume` placed by `transform` (local → world) with one TF per channel,
    /// TF opacity being the extinction per `unit_distance` of the volume's own units
    /// (SPEC section 2). Building the macrocell ranges is the expensive part; pass a
    /// cached grid through [`VolumeMedium::with_cells`] to share it between instances.
    ///
    /// Everything is checked first: one valid TF per channel, a positive finite unit
    /// distance, an invertible placement that keeps ray arithmetic finite, a medium not
    /// too dense to track ([`MAX_DEPTH_PER_VOXEL`]), grids that fit in memory.
    pub fn new(
        volume: Arc<Volume>,
        transform: Affine3A,
        tfs: &[TransferFunction],
        unit_distance: f32,
        macrocell_size: u32,
    ) -> Result<Self, MediumError> {
        check_channels(&volume, tfs)?;
        let cells = Arc::new(MacrocellGrid::build(&volume, macrocell_size)?);
        Self::with_cells(volume, transform, tfs, unit_distance, cells)
    }

    /// As a render prepares an instance: macrocells of `macrocell_size` voxels, or
    /// when that is `None` of the size chosen for the volume
    /// ([`VolumeMedium::chosen_cells`]) where its fine level fits in [`FINE_BUDGET`],
    /// else of [`FALLBACK_MACROCELL`].
    pub fn with_size(
        volume: Arc<Volume>,
        transform: Affine3A,
        tfs: &[TransferFunction],
        unit_distance: f32,
        macrocell_size: Option<u32>,
    ) -> Result<Self, MediumError> {
        let size = match macrocell_size {
            Some(size) => size,
            None => match Self::fine_cells(&volume)? {
                Some(fine) => {
                    let chosen = Self::chosen_cells(&volume, transform, tfs, unit_distance, &fine)?;
                    // Cells of the fine size are the fine ranges, with no finer level.
                    let (cells, fine) = match chosen.cells {
                        Some(cells) => (Arc::new(cells), Some(fine)),
                        None => (fine, None),
                    };
                    return Self::in_region(
                        volume,
                        transform,
                        tfs,
                        unit_distance,
                        (cells, fine),
                        None,
                        chosen.fine_majorants,
                    );
                }
                None => FALLBACK_MACROCELL,
            },
        };
        Self::new(volume, transform, tfs, unit_distance, size)
    }

    /// The fine value ranges a medium of `volume` on macrocells of `macrocell_size`
    /// voxels uses ([`FINE_CELL`]-voxel cells), or `None` when it has no fine level
    /// (they would not fit in [`FINE_BUDGET`], or the macrocells are not coarser).
    /// Build them once per volume and pass them to [`VolumeMedium::with_shared_cells`]
    /// to share them between instances.
    pub fn fine_cells_for(
        volume: &Volume,
        macrocell_size: u32,
    ) -> Result<Option<Arc<MacrocellGrid>>, MediumError> {
        if macrocell_size.max(1) > FINE_CELL {
            Self::fine_cells(volume)
        } else {
            Ok(None)
        }
    }

    /// The fine value ranges of `volume` ([`FINE_CELL`]-voxel cells) whatever the
    /// macrocell size, or `None` when they would not fit in [`FINE_BUDGET`]: the fine
    /// level of every macrocell size above [`FINE_CELL`], and what
    /// [`VolumeMedium::chosen_cells`] chooses a size from.
    pub fn fine_cells(volume: &Volume) -> Result<Option<Arc<MacrocellGrid>>, MediumError> {
        Ok(if Self::fine_fits(volume) {
            Some(Arc::new(MacrocellGrid::build(volume, FINE_CELL)?))
        } else {
            None
        })
    }

    /// Whether the fine level of `volume` fits in [`FINE_BUDGET`] (and so whether a
    /// size is chosen for it when nobody sets one, rather than [`FALLBACK_MACROCELL`]).
    pub fn fine_fits(volume: &Volume) -> bool {
        FineMajorants::bytes_for(volume.dims(), volume.num_channels(), FINE_CELL) <= FINE_BUDGET
    }

    /// The size ([`mdwt_accel::sizing::CANDIDATE_SIZES`]) that the traversal cost
    /// model of [`mdwt_accel::sizing`] finds cheapest for `volume` placed by
    /// `transform` under `tfs` and `unit_distance` (as [`VolumeMedium::new`] takes
    /// them), and its macrocell ranges, pooled from the fine ranges `fine`
    /// ([`VolumeMedium::fine_cells`]): the same ranges a build at that size reads,
    /// without reading a voxel (`None` when the size is that of `fine`, whose ranges
    /// are then the macrocells'), with the fine cells' majorants the model computed.
    pub fn chosen_cells(
        volume: &Volume,
        transform: Affine3A,
        tfs: &[TransferFunction],
        unit_distance: f32,
        fine: &MacrocellGrid,
    ) -> Result<ChosenCells, MediumError> {
        check_channels(volume, tfs)?;
        check_cells(volume, fine)?;
        let ranges: Vec<_> = volume.channels().iter().map(|c| c.range()).collect();
        let baked = bake(&ranges, tfs, unit_distance);
        let m = (transform * Affine3A::from_scale(volume.spacing())).matrix3;
        let voxel_length = (m.x_axis.length() + m.y_axis.length() + m.z_axis.length()) / 3.0;
        Ok(
            match mdwt_accel::sizing::choose_size(fine, &baked, voxel_length)? {
                Some(choice) => ChosenCells {
                    size: choice.size,
                    cells: choice.pooled,
                    fine_majorants: Some(choice.fine_majorants),
                },
                // Fine cells that divide no candidate (not the FINE_CELL level).
                None => ChosenCells {
                    size: FALLBACK_MACROCELL,
                    cells: Some(MacrocellGrid::build(volume, FALLBACK_MACROCELL)?),
                    fine_majorants: None,
                },
            },
        )
    }

    /// As [`VolumeMedium::new`] with macrocell ranges built beforehand (for `volume`,
    /// with any macrocell size); the fine ranges are built here.
    pub fn with_cells(
        volume: Arc<Volume>,
        transform: Affine3A,
        tfs: &[TransferFunction],
        unit_distance: f32,
        cells: Arc<MacrocellGrid>,
    ) -> Result<Self, MediumError> {
        check_channels(&volume, tfs)?;
        check_cells(&volume, &cells)?;
        let fine = Self::fine_cells_for(&volume, cells.size())?;
        Self::with_shared_cells(volume, transform, tfs, unit_distance, cells, fine)
    }

    /// As [`VolumeMedium::with_cells`] with the fine ranges built beforehand too (by
    /// [`VolumeMedium::fine_cells_for`] for the same volume and macrocell size; `None`:
    /// no fine level), so that instances of one volume share both.
    pub fn with_shared_cells(
        volume: Arc<Volume>,
        transform: Affine3A,
        tfs: &[TransferFunction],
        unit_distance: f32,
        cells: Arc<MacrocellGrid>,
        fine_cells: Option<Arc<MacrocellGrid>>,
    ) -> Result<Self, MediumError> {
        Self::in_region(
            volume,
            transform,
            tfs,
            unit_distance,
            (cells, fine_cells),
            None,
            None,
        )
    }

    /// As [`VolumeMedium::with_shared_cells`] (`grids`: the macrocell and the fine
    /// ranges), the medium restricted to `region` of the volume's grid when given (a
    /// brick: the macrocells then cover the region's core, the fine ranges the whole
    /// of `volume`, as for any volume). `fine_majorants`, when given, are the fine
    /// ranges' majorants under these TFs and unit distance
    /// ([`ChosenCells::fine_majorants`]), used instead of computing them again: for
    /// the fine level, or for the macrocells when there is no fine level (the
    /// macrocells are then the fine ranges).
    pub(crate) fn in_region(
        volume: Arc<Volume>,
        transform: Affine3A,
        tfs: &[TransferFunction],
        unit_distance: f32,
        grids: (Arc<MacrocellGrid>, Option<Arc<MacrocellGrid>>),
        region: Option<GridRegion>,
        fine_majorants: Option<MajorantGrid>,
    ) -> Result<Self, MediumError> {
        let (cells, fine_cells) = grids;
        check_channels(&volume, tfs)?;
        let full = Aabb::new(Vec3::ZERO, volume.dims().as_vec3());
        let (lo, hi, fine_cells) = match &region {
            None => {
                check_cells(&volume, &cells)?;
                if let Some(f) = &fine_cells {
                    check_cells(&volume, f)?;
                }
                (glam::UVec3::ZERO, volume.dims(), fine_cells)
            }
            Some(r) if r.core_lo.cmplt(r.core_hi).all() && r.core_hi.cmple(volume.dims()).all() => {
                let (d, m) = (r.core_hi - r.core_lo, cells.size());
                let expected = glam::UVec3::new(d.x.div_ceil(m), d.y.div_ceil(m), d.z.div_ceil(m));
                if cells.num_channels() != volume.num_channels() || cells.cell_dims() != expected {
                    return Err(MediumError::ForeignCells);
                }
                // The fine level is laid on the volume's own voxels (a brick's, apron
                // included), in whose grid space rays are traced: it bounds the density
                // at every point of the core as a whole volume's does.
                if let Some(f) = &fine_cells {
                    check_cells(&volume, f)?;
                }
                (r.core_lo, r.core_hi, fine_cells)
            }
            Some(_) => return Err(MediumError::ForeignCells),
        };
        let value_ranges = match region.as_ref() {
            Some(r) if r.value_ranges.len() == volume.num_channels() => r.value_ranges.clone(),
            Some(_) => return Err(MediumError::ForeignCells),
            None => volume.channels().iter().map(|c| c.range()).collect(),
        };
        if !(unit_distance.is_finite() && unit_distance > 0.0) {
            return Err(MediumError::UnitDistance(unit_distance));
        }
        let grid_to_world = transform * Affine3A::from_scale(volume.spacing());
        let world_to_grid = grid_to_world.inverse();
        let grid_box = Aabb::new(lo.as_vec3(), hi.as_vec3());
        let world_bounds = grid_box.transformed(&grid_to_world);
        check_placement(&transform, &grid_to_world, &world_to_grid, &world_bounds)?;
        let baked = bake(&value_ranges, tfs, unit_distance);
        // The majorants already computed serve where they are those of the grid.
        let fits = |m: &MajorantGrid, g: &MacrocellGrid| {
            m.num_cells() == g.num_cells() && m.num_channels() == g.num_channels()
        };
        let (known_cells, known_fine) = match (fine_majorants, &fine_cells) {
            (Some(m), Some(f)) if fits(&m, f) => (None, Some(m)),
            (Some(m), None) if cells.size() == FINE_CELL && fits(&m, &cells) => (Some(m), None),
            _ => (None, None),
        };
        let majorants = match known_cells {
            Some(m) => m,
            None => MajorantGrid::build(&cells, &baked)?,
        };
        check_density(&majorants, &volume)?;
        let fine = match (fine_cells, known_fine) {
            (Some(f), Some(m)) => Some(FineMajorants::with_majorants(f, m)),
            (Some(f), None) => Some(FineMajorants::from_cells(f, &baked)?),
            (None, _) => None,
        };
        let prefetch = voxel_bytes(&volume) > PREFETCH_ABOVE;
        let m = grid_to_world.matrix3;
        let min_world_spacing = m
            .x_axis
            .length()
            .min(m.y_axis.length())
            .min(m.z_axis.length());
        Ok(Self {
            occupied_box: occupied_box(&majorants, &cells, grid_box),
            grid_box,
            world_bounds,
            min_world_spacing,
            world_to_grid,
            local_from_world: (!is_orthonormal(transform.matrix3))
                .then(|| transform.matrix3.inverse()),
            unit_distance,
            volume,
            shading: tfs.iter().map(|t| t.shading.unwrap_or_default()).collect(),
            sources: tfs.to_vec(),
            tfs: baked,
            cells,
            majorants,
            fine,
            cells_origin: lo.as_vec3(),
            prefetch,
            clamp_box: region.as_ref().map_or(full, |r| r.whole),
            value_ranges,
        })
    }

    /// Turns the trackers' prefetching on or off whatever the volume's size (tests:
    /// the small volumes they build would never prefetch).
    #[cfg(test)]
    pub(crate) fn set_prefetch(&mut self, on: bool) {
        self.prefetch = on;
    }

    /// Drops the fine level, as for a volume whose fine level does not fit in
    /// [`FINE_BUDGET`] (tests: their small volumes always have one).
    #[cfg(test)]
    pub(crate) fn drop_fine(&mut self) {
        self.fine = None;
    }

    /// Replaces the transfer functions (one valid TF per channel) and recomputes the
    /// majorants from the cached macrocell ranges, without reading a voxel. On an error
    /// (including a medium too dense to track) nothing changes.
    pub fn set_transfer_functions(&mut self, tfs: &[TransferFunction]) -> Result<(), MediumError> {
        check_channels(&self.volume, tfs)?;
        let baked = bake(&self.value_ranges, tfs, self.unit_distance);
        let majorants = MajorantGrid::build(&self.cells, &baked)?;
        check_density(&majorants, &self.volume)?;
        if let Some(f) = &mut self.fine {
            // Before anything changes: a failure leaves the medium as it was.
            let mut g = f.clone();
            g.set_transfer_functions(&baked)?;
            *f = g;
        }
        self.occupied_box = occupied_box(&majorants, &self.cells, self.grid_box);
        self.tfs = baked;
        self.majorants = majorants;
        self.shading = tfs.iter().map(|t| t.shading.unwrap_or_default()).collect();
        self.sources = tfs.to_vec();
        Ok(())
    }

    /// The transfer functions as given, one per channel.
    pub fn transfer_function_sources(&self) -> &[TransferFunction] {
        &self.sources
    }

    /// The volume.
    pub fn volume(&self) -> &Arc<Volume> {
        &self.volume
    }

    /// Number of channels.
    #[inline(always)]
    pub fn num_channels(&self) -> usize {
        self.tfs.len()
    }

    /// The macrocell ranges.
    pub fn cells(&self) -> &MacrocellGrid {
        &self.cells
    }

    /// The majorants (per unit of the volume's own frame).
    pub fn majorants(&self) -> &MajorantGrid {
        &self.majorants
    }

    /// The unit distance of the transfer functions, in the volume's own units.
    pub fn unit_distance(&self) -> f32 {
        self.unit_distance
    }

    /// The largest optical depth across one voxel anywhere in the volume (along its
    /// shortest axis, in its own frame): how hard the medium is to track, whatever its
    /// placement.
    pub fn densest_per_voxel(&self) -> f32 {
        densest_per_voxel(&self.majorants, &self.volume)
    }

    /// The gradient-shading material of channel `n`.
    pub fn shading(&self, n: usize) -> Shading {
        self.shading[n]
    }

    /// The baked transfer functions.
    pub fn transfer_functions(&self) -> &[BakedTf] {
        &self.tfs
    }

    /// The world-space bounds of the instance's box.
    pub fn world_bounds(&self) -> Aabb {
        self.world_bounds
    }

    /// The smallest voxel spacing in world units (the length of the shortest grid axis
    /// after the instance transform).
    pub fn min_world_spacing(&self) -> f32 {
        self.min_world_spacing
    }

    /// Bytes of acceleration data: macrocell ranges, majorants and fine majorants.
    pub fn accel_bytes(&self) -> usize {
        self.cells.bytes() + self.majorants.bytes() + self.fine_bytes()
    }

    /// The fine level of ranges and majorants, if the medium has one.
    #[cfg(test)]
    pub(crate) fn fine_level(&self) -> Option<&FineMajorants> {
        self.fine.as_ref()
    }

    /// Bytes of the fine ranges and majorants (0 when there are none).
    pub fn fine_bytes(&self) -> usize {
        self.fine.as_ref().map_or(0, FineMajorants::bytes)
    }

    /// Bytes of the fine majorants alone, without the (shareable) fine ranges.
    pub fn fine_majorant_bytes(&self) -> usize {
        self.fine.as_ref().map_or(0, FineMajorants::majorant_bytes)
    }

    /// The edge in voxels of the fine majorant cells, if the medium has them.
    pub fn fine_cell(&self) -> Option<u32> {
        self.fine.as_ref().map(FineMajorants::size)
    }

    /// The world-space corners of the box of occupied macrocells (the grid box when
    /// they all are), outside which a ray meets no medium; `None` when no macrocell
    /// holds medium under the current TFs.
    pub(crate) fn occupied_world_corners(&self) -> Option<[Vec3; 8]> {
        let b = match self.occupied_box {
            Occupied::All => self.grid_box,
            Occupied::Part(b) => b,
            Occupied::Nothing => return None,
        };
        let grid_to_world = self.world_to_grid.inverse();
        Some(std::array::from_fn(|i| {
            let c = Vec3::new(
                if i & 1 == 0 { b.min.x } else { b.max.x },
                if i & 2 == 0 { b.min.y } else { b.max.y },
                if i & 4 == 0 { b.min.z } else { b.max.z },
            );
            grid_to_world.transform_point3(c)
        }))
    }

    /// `|A⁻¹ω|` for unit `ω` along `dir`: local length per world length.
    #[inline(always)]
    fn density_scale(&self, dir: Vec3) -> f32 {
        match &self.local_from_world {
            None => 1.0,
            Some(m) => (*m * dir).length() / dir.length(),
        }
    }

    /// The part of `[tmin, tmax]` of a world ray inside this instance, as a
    /// [`MediumRay`]; `None` when the ray misses the instance there. Always inlined:
    /// the `MediumRay` then reaches the tracker in registers, not through memory
    /// (measured: BENCHMARKS.md, "What each change bought").
    #[inline(always)]
    pub(crate) fn ray(&self, ray: &Ray, tmin: f32, tmax: f32) -> Option<MediumRay<'_>> {
        let grid = Ray::new(
            self.world_to_grid.transform_point3(ray.origin),
            self.world_to_grid.transform_vector3(ray.dir),
        );
        let (t0, t1) = self
            .grid_box
            .intersect(&grid, tmin, tmax)
            .filter(|(a, b)| a < b)?;
        // An empty interval (t0 ≥ t1) when the ray misses the occupied cells.
        let (c0, c1) = match &self.occupied_box {
            Occupied::All => (t0, t1),
            Occupied::Part(b) => b.intersect(&grid, t0, t1).unwrap_or((t1, t1)),
            Occupied::Nothing => (t1, t1),
        };
        Some(MediumRay {
            medium: self,
            grid,
            t0,
            t1,
            c0,
            c1,
            scale: self.density_scale(ray.dir),
        })
    }

    /// The medium at world point `p` seen along world direction `dir`, if `p` lies in
    /// the instance's box and the blended majorant of `blend` is not zero there (a
    /// lookup, not a fetch, for empty space).
    #[inline]
    pub(crate) fn point(&self, p: Vec3, dir: Vec3, blend: Blend) -> Option<MediumPoint<'_>> {
        let q = self.world_to_grid.transform_point3(p);
        let inside = q.cmpge(self.grid_box.min).all() && q.cmple(self.grid_box.max).all();
        if inside {
            self.occupied(q, blend, self.density_scale(dir))
        } else {
            None
        }
    }

    /// The medium at grid point `q` (its macrocell clamped into the grid) unless the
    /// blended majorant of `blend` is zero there.
    #[inline]
    fn occupied(&self, q: Vec3, blend: Blend, scale: f32) -> Option<MediumPoint<'_>> {
        let c = ((q - self.cells_origin) / self.cells.size() as f32)
            .floor()
            .as_ivec3();
        let c = c
            .clamp(glam::IVec3::ZERO, self.cells.cell_dims().as_ivec3() - 1)
            .as_uvec3();
        let cell = self.cells.linear(c);
        let majorant = match blend {
            Blend::Density => self.majorants.sum(cell),
            Blend::Max | Blend::Mix => self.majorants.max(cell),
        };
        (majorant > 0.0).then(|| MediumPoint {
            medium: self,
            stencil: self.volume.stencil(q),
            scale,
        })
    }

    /// Extinction of channel `n` at grid-space point `q`, per unit of the volume's own
    /// frame.
    #[inline(always)]
    fn sigma_at(&self, n: usize, q: Vec3) -> f32 {
        self.tfs[n].sigma(self.volume.channels()[n].sample(q))
    }

    /// Colour of channel `n` at grid-space point `q`.
    #[inline]
    fn color_at(&self, n: usize, q: Vec3) -> Vec3 {
        self.tfs[n].color(self.volume.channels()[n].sample(q))
    }

    /// Extinction of channel `n` at the point of `stencil` (one stencil serves all
    /// the channels evaluated at a point).
    #[inline(always)]
    fn sigma_of(&self, n: usize, stencil: &Stencil) -> f32 {
        self.tfs[n].sigma(self.volume.channels()[n].sample_stencil(stencil))
    }

    /// Colour of channel `n` at the point of `stencil`.
    #[inline]
    fn color_of(&self, n: usize, stencil: &Stencil) -> Vec3 {
        self.tfs[n].color(self.volume.channels()[n].sample_stencil(stencil))
    }

    /// Blended extinction of every channel at grid point `q`, per unit of the volume's
    /// own frame.
    #[cfg(test)]
    fn blended_sigma_at(&self, blend: Blend, q: Vec3, counters: &mut Counters) -> f32 {
        self.blended_sigma_of(blend, &self.volume.stencil(q), counters)
    }

    /// Blended extinction of every channel at the point of `stencil`, per unit of the
    /// volume's own frame (counted as `N` density samples).
    #[inline(always)]
    fn blended_sigma_of(&self, blend: Blend, stencil: &Stencil, counters: &mut Counters) -> f32 {
        let n = self.num_channels();
        counters.density_samples += n as u64;
        let sigma = (0..n).map(|k| self.sigma_of(k, stencil));
        match blend {
            Blend::Density => sigma.sum(),
            Blend::Max | Blend::Mix => sigma.fold(0.0, f32::max),
        }
    }

    /// World-space gradient of channel `n`'s extinction (per unit of the volume's own
    /// frame) at world point `p`: central differences one voxel apart, one-sided where
    /// a neighbour would leave the box.
    pub(crate) fn sigma_gradient(&self, n: usize, p: Vec3) -> Vec3 {
        let q = self.world_to_grid.transform_point3(p);
        let (lo, hi) = (self.clamp_box.min, self.clamp_box.max);
        let mut g = Vec3::ZERO;
        for axis in 0..3 {
            let mut e = Vec3::ZERO;
            e[axis] = 1.0;
            let (a, b) = ((q - e).max(lo), (q + e).min(hi));
            let h = b[axis] - a[axis];
            if h > 0.0 {
                g[axis] = (self.sigma_at(n, b) - self.sigma_at(n, a)) / h;
            }
        }
        // q = W·p + o, so ∂σ/∂p = Wᵀ ∂σ/∂q.
        self.world_to_grid.matrix3.transpose() * g
    }
}

/// Voxel bytes above which trackers prefetch: about the last-level cache of a
/// desktop or server CPU (32 MiB on the machine of BENCHMARKS.md).
const PREFETCH_ABOVE: u64 = 32 << 20;

/// Bytes of every channel's voxels.
fn voxel_bytes(volume: &Volume) -> u64 {
    volume
        .channels()
        .iter()
        .map(|c| c.data().len() as u64 * c.data().scalar_type().size() as u64)
        .sum()
}

/// Whether `cells` are ranges built for `volume`: as many channels, and the cell
/// count of their size.
fn check_cells(volume: &Volume, cells: &MacrocellGrid) -> Result<(), MediumError> {
    let (d, m) = (volume.dims(), cells.size());
    let expected = glam::UVec3::new(d.x.div_ceil(m), d.y.div_ceil(m), d.z.div_ceil(m));
    if cells.num_channels() != volume.num_channels() || cells.cell_dims() != expected {
        return Err(MediumError::ForeignCells);
    }
    Ok(())
}

/// Optical depth per voxel above which a medium is opaque at voxel resolution: tracking
/// it would take this many tentative collisions per voxel for no visible difference
/// (and, in `f32`, might not progress).
pub const MAX_DEPTH_PER_VOXEL: f32 = 1e4;

fn densest_per_voxel(majorants: &MajorantGrid, volume: &Volume) -> f32 {
    let densest = (0..majorants.num_cells() as u32)
        .map(|c| majorants.sum(c))
        .fold(0.0f32, f32::max);
    densest * volume.spacing().min_element()
}

/// Refuses media so dense that tracking could not finish (or, in `f32`, progress).
fn check_density(majorants: &MajorantGrid, volume: &Volume) -> Result<(), MediumError> {
    let per_voxel = densest_per_voxel(majorants, volume);
    // Written so that NaN fails.
    if per_voxel <= MAX_DEPTH_PER_VOXEL {
        Ok(())
    } else {
        Err(MediumError::TooDense {
            per_voxel,
            max: MAX_DEPTH_PER_VOXEL,
        })
    }
}

/// One valid TF per channel, and no more channels than the trackers keep clocks for.
fn check_channels(volume: &Volume, tfs: &[TransferFunction]) -> Result<(), MediumError> {
    let channels = volume.num_channels();
    if channels > MAX_CHANNELS {
        return Err(MediumError::TooManyChannels {
            channels,
            max: MAX_CHANNELS,
        });
    }
    if tfs.len() != channels {
        return Err(MediumError::TfCount {
            tfs: tfs.len(),
            channels,
        });
    }
    for (channel, tf) in tfs.iter().enumerate() {
        tf.validate()
            .map_err(|source| MediumError::TransferFunction { channel, source })?;
    }
    Ok(())
}

/// World coordinates beyond this get squared lengths that overflow `f32`.
const MAX_COORDINATE: f32 = 1e18;

/// A placement rays can be traced through in `f32`: finite and invertible both ways,
/// with world bounds whose squared lengths stay finite. Tiny spacings (1e-20) or
/// degenerate transforms would otherwise make NaN rays that "hit" everything.
fn check_placement(
    transform: &Affine3A,
    grid_to_world: &Affine3A,
    world_to_grid: &Affine3A,
    world_bounds: &Aabb,
) -> Result<(), MediumError> {
    let finite = |a: &Affine3A| a.to_cols_array().iter().all(|v| v.is_finite());
    if !finite(transform) {
        return Err(MediumError::Placement("the transform is not finite"));
    }
    if !finite(grid_to_world)
        || !finite(world_to_grid)
        || world_to_grid.matrix3.determinant() == 0.0
    {
        return Err(MediumError::Placement(
            "the transform and voxel spacing are not invertible in f32 (a zero, tiny or huge scale)",
        ));
    }
    let reach = world_bounds
        .min
        .abs()
        .max(world_bounds.max.abs())
        .max_element();
    if reach.is_nan() || reach > MAX_COORDINATE {
        return Err(MediumError::Placement(
            "the volume reaches beyond 1e18 world units, where f32 ray arithmetic overflows",
        ));
    }
    Ok(())
}

/// Whether `m` is a rotation (or reflection) to within rounding: then `|m⁻¹ω| = 1` for
/// every unit `ω`, and no density scale is needed.
fn is_orthonormal(m: Mat3A) -> bool {
    let e = m.transpose() * m - Mat3A::IDENTITY;
    [e.x_axis, e.y_axis, e.z_axis]
        .iter()
        .all(|c| c.abs().max_element() <= 1e-6)
}

/// The fine bound of the blended extinction of `blend` at grid point `q`.
#[inline(always)]
fn fine_blend(f: &FineMajorants, blend: Blend, q: Vec3) -> f32 {
    let cell = f.cell_at(q);
    match blend {
        Blend::Density => f.majorants().sum(cell),
        Blend::Max | Blend::Mix => f.majorants().max(cell),
    }
}

/// Which part of a volume's box holds medium.
#[derive(Clone, Copy, Debug)]
enum Occupied {
    /// Every face of the box touches an occupied macrocell: nothing to clip.
    All,
    /// The grid-space box of the occupied macrocells, smaller than the volume's.
    Part(Aabb),
    /// No macrocell holds medium.
    Nothing,
}

fn occupied_box(majorants: &MajorantGrid, cells: &MacrocellGrid, grid_box: Aabb) -> Occupied {
    let Some([lo, hi]) = majorants.occupied_cells() else {
        return Occupied::Nothing;
    };
    // The cells start at the grid box's corner (a brick's core, else 0).
    let (m, o) = (cells.size(), grid_box.min);
    let b = Aabb::new(
        o + (lo * m).as_vec3(),
        (o + ((hi + 1) * m).as_vec3()).min(grid_box.max),
    );
    if b.min == grid_box.min && b.max == grid_box.max {
        Occupied::All
    } else {
        Occupied::Part(b)
    }
}

fn bake(
    ranges: &[Option<ValueRange>],
    tfs: &[TransferFunction],
    unit_distance: f32,
) -> Vec<BakedTf> {
    ranges
        .iter()
        .zip(tfs)
        .map(|(&range, tf)| BakedTf::new(tf, range, unit_distance))
        .collect()
}

/// A world ray over the interval `[t0, t1)` where it is inside one instance, with
/// `t` world distance and every extinction per world unit: what a tracker walks.
#[derive(Clone, Copy, Debug)]
pub(crate) struct MediumRay<'a> {
    medium: &'a VolumeMedium,
    grid: Ray,
    /// Where the ray enters the instance (or the caller's start).
    pub t0: f32,
    /// Where it leaves (or the caller's end).
    pub t1: f32,
    /// The part of `[t0, t1]` inside the occupied macrocells (empty when `c0 ≥ c1`):
    /// segments are generated only there.
    c0: f32,
    c1: f32,
    /// World extinction per unit of TF extinction along this ray.
    scale: f32,
}

impl<'a> MediumRay<'a> {
    /// Number of channels.
    #[inline(always)]
    pub fn num_channels(&self) -> usize {
        self.medium.num_channels()
    }

    /// The majorant segments of `kind` over `[t0, t_end)` (`t_end` clipped to `t1`),
    /// in ray order, without gaps, except that the stretches before and after the
    /// occupied macrocells, where every majorant is zero, are left out.
    #[inline]
    pub fn segments<K: MajorantKind>(&self, kind: K, t_end: f32) -> Segments<K> {
        let cells = &self.medium.cells;
        Segments {
            dda: Dda::new(
                self.grid.origin - self.medium.cells_origin,
                self.grid.dir,
                self.c0,
                t_end.min(self.c1),
                cells.cell_dims(),
                cells.size() as f32,
            ),
            kind,
        }
    }

    /// The per-channel majorants, `N` per segment (1-DDA).
    #[inline(always)]
    pub fn per_channel(&self) -> PerChannel<'a> {
        PerChannel(&self.medium.majorants, self.scale)
    }

    /// Channel `n`'s majorant alone (N-DDA).
    #[inline(always)]
    pub fn one_channel(&self, n: usize) -> OneChannel<'a> {
        OneChannel(&self.medium.majorants, n, self.scale)
    }

    /// The bound of the extinction of `blend`.
    #[inline(always)]
    pub fn blend_of(&self, blend: Blend) -> BlendOf<'a> {
        BlendOf(&self.medium.majorants, blend, self.scale)
    }

    /// [`MediumRay::blend_of`], each segment with its macrocell (for
    /// [`MediumRay::blended_sigma_in`]).
    #[inline(always)]
    pub fn blend_in_cell(&self, blend: Blend) -> BlendInCell<'a> {
        BlendInCell(&self.medium.majorants, blend, self.scale)
    }

    /// Whether channel `n`'s extinction at `t` exceeds `threshold` (the test `ξ·m < σ`
    /// of a tentative collision), evaluating the density only where the fine majorant
    /// cannot already prove it does not; counts the evaluations it makes.
    #[inline(always)]
    pub fn sigma_exceeds(&self, n: usize, t: f32, threshold: f32, counters: &mut Counters) -> bool {
        let q = self.grid.at(t);
        if let Some(f) = &self.medium.fine {
            // σ ≤ m_fine, and scaling by the same positive factor keeps the order.
            if threshold >= f.majorants().channel(f.cell_at(q), n) * self.scale {
                return false;
            }
        }
        counters.density_samples += 1;
        self.medium.sigma_at(n, q) * self.scale > threshold
    }

    /// Starts loading the voxels of channel `n` at `t` (see [`Channel::prefetch`]):
    /// a tracker's next tentative collision, while it evaluates the current one.
    ///
    /// [`Channel::prefetch`]: mdwt_core::Channel::prefetch
    #[inline(always)]
    pub fn prefetch(&self, n: usize, t: f32) {
        if self.medium.prefetch {
            self.medium.volume.channels()[n].prefetch(self.grid.at(t));
        }
    }

    /// Whether [`MediumRay::prefetch`] does anything for this medium (its voxels do
    /// not fit in the caches), so that a tracker computes where to prefetch only then.
    #[inline(always)]
    pub fn prefetches(&self) -> bool {
        self.medium.prefetch
    }

    /// Whether the blended extinction of every channel at `t` exceeds `threshold`, as
    /// [`MediumRay::sigma_exceeds`] (counted as `N` density samples when evaluated).
    /// Trackers use [`MediumRay::blended_sigma_exceeds_in`], which knows the
    /// macrocell; tests compare media at a point with this.
    #[cfg(test)]
    pub fn blended_sigma_exceeds(
        &self,
        blend: Blend,
        t: f32,
        threshold: f32,
        counters: &mut Counters,
    ) -> bool {
        if self.fine_rules_out(blend, t, threshold) {
            return false;
        }
        self.medium
            .blended_sigma_at(blend, self.grid.at(t), counters)
            * self.scale
            > threshold
    }

    /// Whether the fine majorant alone proves the blended extinction of `blend` at `t`
    /// to be at most `threshold` (false when the medium has no fine majorants).
    #[inline(always)]
    pub fn fine_rules_out(&self, blend: Blend, t: f32, threshold: f32) -> bool {
        match &self.medium.fine {
            Some(f) => threshold >= fine_blend(f, blend, self.grid.at(t)) * self.scale,
            None => false,
        }
    }

    /// Blended extinction of every channel at `t`, a point of macrocell `cell`,
    /// fetching only the channels whose majorant is not 0 there (the others have
    /// `σ = 0` exactly): the fine majorant where the medium has a fine level, else the
    /// macrocell's own. Counted as one density sample per channel fetched.
    #[inline(always)]
    pub fn blended_sigma_in(
        &self,
        blend: Blend,
        t: f32,
        cell: u32,
        counters: &mut Counters,
    ) -> f32 {
        let q = self.grid.at(t);
        let (cell, majorants) = self.zero_test(q, cell);
        let stencil = self.medium.volume.stencil(q);
        let (mut sum, mut max) = (0.0f32, 0.0f32);
        for k in 0..self.num_channels() {
            if majorants.channel(cell, k) > 0.0 {
                counters.density_samples += 1;
                let s = self.medium.sigma_of(k, &stencil);
                sum += s;
                max = max.max(s);
            }
        }
        let blended = match blend {
            Blend::Density => sum,
            Blend::Max | Blend::Mix => max,
        };
        blended * self.scale
    }

    /// Whether the blended extinction of every channel at `t`, a point of macrocell
    /// `cell`, exceeds `threshold`, as [`MediumRay::sigma_exceeds`]: the fine majorant
    /// first, then fetching only the channels whose majorant is not 0 there (as
    /// [`MediumRay::blended_sigma_in`]).
    #[inline(always)]
    pub fn blended_sigma_exceeds_in(
        &self,
        blend: Blend,
        t: f32,
        cell: u32,
        threshold: f32,
        counters: &mut Counters,
    ) -> bool {
        !self.fine_rules_out(blend, t, threshold)
            && self.blended_sigma_in(blend, t, cell, counters) > threshold
    }

    /// The channels (bit `k` for channel `k`, up to [`MAX_CHANNELS`]) whose majorant is
    /// not 0 at `t`, a point of macrocell `cell`: the fine level's where there is one,
    /// else the macrocell's. Every other channel has `σ = 0` exactly there.
    #[inline(always)]
    pub fn nonzero_channels(&self, t: f32, cell: u32) -> u64 {
        const _: () = assert!(MAX_CHANNELS <= 64, "one bit per channel");
        let (cell, majorants) = self.zero_test(self.grid.at(t), cell);
        (0..self.num_channels())
            .filter(|&k| majorants.channel(cell, k) > 0.0)
            .fold(0, |mask, k| mask | 1 << k)
    }

    /// [`MediumRay::prefetch`] of the channels that [`MediumRay::blended_sigma_in`] at
    /// `t` (in macrocell `cell`) would fetch: a channel that is 0 there would take
    /// cache lines, and some of the few loads the CPU keeps in flight, for nothing.
    #[inline(always)]
    pub fn prefetch_in(&self, t: f32, cell: u32) {
        if self.medium.prefetch {
            let q = self.grid.at(t);
            let (cell, majorants) = self.zero_test(q, cell);
            let stencil = self.medium.volume.stencil(q);
            for (k, c) in self.medium.volume.channels().iter().enumerate() {
                if majorants.channel(cell, k) > 0.0 {
                    c.prefetch_stencil(&stencil);
                }
            }
        }
    }

    /// The cell and grid whose per-channel majorants prove channels 0 at grid point
    /// `q` of macrocell `cell`: the fine level's where there is one (tighter), else
    /// the macrocell's. A macrocell's majorant bounds every point within half a voxel
    /// of it (its range holds the one-voxel apron), so a `q` that rounding puts just
    /// past the segment's cell is still covered.
    #[inline(always)]
    fn zero_test(&self, q: Vec3, cell: u32) -> (u32, &'a MajorantGrid) {
        match &self.medium.fine {
            Some(f) => (f.cell_at(q), f.majorants()),
            None => (cell, &self.medium.majorants),
        }
    }

    /// Colour of channel `n` at `t`.
    #[inline]
    pub fn color(&self, n: usize, t: f32) -> Vec3 {
        self.medium.color_at(n, self.grid.at(t))
    }

    /// The medium at `t`, for evaluating several channels at one point.
    #[inline(always)]
    pub fn at(&self, t: f32) -> MediumPoint<'a> {
        MediumPoint {
            medium: self.medium,
            stencil: self.medium.volume.stencil(self.grid.at(t)),
            scale: self.scale,
        }
    }

    /// The medium at `t` unless the blended majorant of `blend` is zero there (empty
    /// space costs a lookup, not a fetch).
    #[inline]
    pub fn occupied_at(&self, t: f32, blend: Blend) -> Option<MediumPoint<'a>> {
        self.medium.occupied(self.grid.at(t), blend, self.scale)
    }
}

/// The medium at one point of an instance, seen along one ray (so per world unit).
#[derive(Clone, Copy, Debug)]
pub(crate) struct MediumPoint<'a> {
    medium: &'a VolumeMedium,
    /// Where every channel is sampled (the point's index arithmetic, done once).
    stencil: Stencil,
    scale: f32,
}

impl MediumPoint<'_> {
    /// Number of channels.
    #[inline(always)]
    pub fn num_channels(&self) -> usize {
        self.medium.num_channels()
    }

    /// Extinction of channel `n`.
    #[inline(always)]
    pub fn sigma(&self, n: usize) -> f32 {
        self.medium.sigma_of(n, &self.stencil) * self.scale
    }

    /// Colour of channel `n`.
    #[inline]
    pub fn color(&self, n: usize) -> Vec3 {
        self.medium.color_of(n, &self.stencil)
    }

    /// Blended extinction of every channel (counted as `N` density samples).
    #[inline(always)]
    pub fn blended_sigma(&self, blend: Blend, counters: &mut Counters) -> f32 {
        self.medium.blended_sigma_of(blend, &self.stencil, counters) * self.scale
    }
}

/// One stretch of a ray under one majorant: `t ∈ [t0, t1]`, consecutive segments
/// sharing endpoints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct MajorantSegment<M> {
    /// Entry parameter.
    pub t0: f32,
    /// Exit parameter.
    pub t1: f32,
    /// The majorant over the segment: one value, or `N` of them.
    pub majorant: M,
}

/// Which majorant a tracker reads per segment.
pub(crate) trait MajorantKind: Copy {
    /// One value, or the `N` per-channel values.
    type Majorant: Copy;
    /// The majorant of grid cell `cell` (private to the traversal).
    fn at(self, cell: u32) -> Self::Majorant;
}

/// `N` per-channel majorants, read with [`ChannelMajorants::get`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct PerChannel<'a>(&'a MajorantGrid, f32);
/// One channel's majorant.
#[derive(Clone, Copy, Debug)]
pub(crate) struct OneChannel<'a>(&'a MajorantGrid, usize, f32);
/// The majorant of a blend's extinction.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BlendOf<'a>(&'a MajorantGrid, Blend, f32);
/// A blend's majorant with the macrocell it holds in, whose per-channel majorants
/// tell which channels are 0 throughout the segment.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BlendInCell<'a>(&'a MajorantGrid, Blend, f32);

/// The majorant of one segment of [`BlendInCell`], and the segment's cell.
#[derive(Clone, Copy, Debug)]
pub(crate) struct InCell {
    /// The blend's majorant.
    pub m: f32,
    /// The macrocell (linear index).
    pub cell: u32,
}

/// The `N` majorants of one segment, per world unit.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ChannelMajorants<'a> {
    values: &'a [f32],
    scale: f32,
}

impl ChannelMajorants<'_> {
    /// The majorant of channel `n`.
    #[inline(always)]
    pub fn get(&self, n: usize) -> f32 {
        self.values[n] * self.scale
    }

    /// All `N` majorants at once, for trackers compiled for `N` channels (one bounds
    /// check instead of one per channel); `None` when the medium has another count.
    #[inline(always)]
    pub fn array<const N: usize>(&self) -> Option<[f32; N]> {
        let v: &[f32; N] = self.values.try_into().ok()?;
        Some(v.map(|m| m * self.scale))
    }
}

impl<'a> PerChannel<'a> {
    /// The majorant grid and the ray's density scale.
    #[inline(always)]
    pub fn parts(self) -> (&'a MajorantGrid, f32) {
        (self.0, self.1)
    }
}

impl<'a> MajorantKind for PerChannel<'a> {
    type Majorant = ChannelMajorants<'a>;
    #[inline(always)]
    fn at(self, cell: u32) -> ChannelMajorants<'a> {
        ChannelMajorants {
            values: self.0.channels(cell),
            scale: self.1,
        }
    }
}

impl MajorantKind for OneChannel<'_> {
    type Majorant = f32;
    #[inline(always)]
    fn at(self, cell: u32) -> f32 {
        self.0.channel(cell, self.1) * self.2
    }
}

impl MajorantKind for BlendInCell<'_> {
    type Majorant = InCell;
    #[inline(always)]
    fn at(self, cell: u32) -> InCell {
        InCell {
            m: BlendOf(self.0, self.1, self.2).at(cell),
            cell,
        }
    }
}

impl SegmentMajorant for InCell {
    #[inline(always)]
    fn value(self) -> f32 {
        self.m
    }
}

impl MajorantKind for BlendOf<'_> {
    type Majorant = f32;
    #[inline(always)]
    fn at(self, cell: u32) -> f32 {
        let m = match self.1 {
            Blend::Density => self.0.sum(cell),
            Blend::Max | Blend::Mix => self.0.max(cell),
        };
        m * self.2
    }
}

/// The majorant segments of one kind along a [`MediumRay`].
#[derive(Clone, Debug)]
pub(crate) struct Segments<K: MajorantKind> {
    dda: Dda,
    kind: K,
}

impl<K: MajorantKind> Segments<K> {
    /// The traversal and the majorants it reads, for a packet of walks.
    #[inline(always)]
    pub fn into_parts(self) -> (Dda, K) {
        (self.dda, self.kind)
    }
}

impl Segments<PerChannel<'_>> {
    /// Crosses the segments in which none of the `N` clocks runs out, charging each
    /// clock the optical depth crossed (the arithmetic of `track_segment`, which then
    /// finds the same collisions); returns the first segment in which one would run out
    /// (its clocks not yet charged), or `None` at the end of the walk or when the
    /// medium does not have `N` channels.
    ///
    /// Out of line: the loop makes no call, so the traversal's state stays in
    /// registers, where inside a tracker the calls of the collision path (which clobber
    /// every vector register) kept it on the stack (render time: NYX-size, 4 channels,
    /// −14 %; brain, 3 channels, −4 %). For one channel the call per ray costs more
    /// than that saves, and [`Segments::cross_free_inline`] is the same loop inlined.
    #[inline(never)]
    pub fn cross_free<const N: usize>(
        &mut self,
        tau: &mut [f32; N],
    ) -> Option<MajorantSegment<[f32; N]>> {
        self.cross_free_inline(tau)
    }

    /// [`Segments::cross_free`], inlined into its caller.
    #[inline(always)]
    pub fn cross_free_inline<const N: usize>(
        &mut self,
        tau: &mut [f32; N],
    ) -> Option<MajorantSegment<[f32; N]>> {
        for s in self.dda.by_ref() {
            let maj = self.kind.at(s.cell).array::<N>()?;
            let len = s.t1 - s.t0;
            let depth = maj.map(|m| len * m);
            if (0..N).all(|k| tau[k] >= depth[k]) {
                for k in 0..N {
                    tau[k] -= depth[k];
                }
            } else {
                return Some(MajorantSegment {
                    t0: s.t0,
                    t1: s.t1,
                    majorant: maj,
                });
            }
        }
        None
    }
}

impl<K: MajorantKind> Iterator for Segments<K> {
    type Item = MajorantSegment<K::Majorant>;

    #[inline(always)]
    fn next(&mut self) -> Option<Self::Item> {
        let s = self.dda.next()?;
        Some(MajorantSegment {
            t0: s.t0,
            t1: s.t1,
            majorant: self.kind.at(s.cell),
        })
    }
}
