//! A volume instance prepared for tracking: grid-space transform, baked transfer
//! functions, macrocell ranges and majorants.

use glam::{Affine3A, Vec3};
use mdwt_accel::{Dda, MacrocellGrid, MajorantGrid};
use mdwt_core::{Aabb, BakedTf, Ray, Shading, TransferFunction, Volume};
use std::sync::Arc;

/// The most channels one instance may have: trackers keep one clock per channel on
/// the stack, so the hot loop never allocates.
pub const MAX_CHANNELS: usize = 64;

/// One volume instance ready to be tracked. Rays are traced in the volume's *grid
/// space* (voxel units, box `[0, X] × [0, Y] × [0, Z]`): the world ray is mapped by the
/// inverse instance transform and the spacing, and its direction is not renormalised,
/// so the parameter `t` is world distance in every instance and extinction per world
/// unit needs no rescaling.
#[derive(Clone, Debug)]
pub struct VolumeMedium {
    volume: Arc<Volume>,
    world_to_grid: Affine3A,
    grid_box: Aabb,
    world_bounds: Aabb,
    min_world_spacing: f32,
    tfs: Vec<BakedTf>,
    shading: Vec<Shading>,
    cells: Arc<MacrocellGrid>,
    majorants: MajorantGrid,
}

impl VolumeMedium {
    /// Prepares `volume` placed by `transform` (local → world) with one TF per channel.
    /// Building the macrocell ranges is the expensive part; pass a cached grid through
    /// [`VolumeMedium::with_cells`] to share it between instances of one volume.
    pub fn new(
        volume: Arc<Volume>,
        transform: Affine3A,
        tfs: &[TransferFunction],
        unit_distance: f32,
        macrocell_size: u32,
    ) -> Self {
        let cells = Arc::new(MacrocellGrid::build(&volume, macrocell_size));
        Self::with_cells(volume, transform, tfs, unit_distance, cells)
    }

    /// As [`VolumeMedium::new`] with macrocell ranges built beforehand.
    pub fn with_cells(
        volume: Arc<Volume>,
        transform: Affine3A,
        tfs: &[TransferFunction],
        unit_distance: f32,
        cells: Arc<MacrocellGrid>,
    ) -> Self {
        let grid_to_world = transform * Affine3A::from_scale(volume.spacing());
        let baked = bake(&volume, tfs, unit_distance);
        let majorants = MajorantGrid::build(&cells, &baked);
        let m = grid_to_world.matrix3;
        let min_world_spacing = m
            .x_axis
            .length()
            .min(m.y_axis.length())
            .min(m.z_axis.length());
        let grid_box = Aabb::new(Vec3::ZERO, volume.dims().as_vec3());
        let world_bounds = grid_box.transformed(&grid_to_world);
        Self {
            grid_box,
            world_bounds,
            min_world_spacing,
            world_to_grid: grid_to_world.inverse(),
            volume,
            shading: tfs.iter().map(|t| t.shading.unwrap_or_default()).collect(),
            tfs: baked,
            cells,
            majorants,
        }
    }

    /// Replaces the transfer functions and recomputes the majorants from the cached
    /// macrocell ranges, without reading a voxel.
    pub fn set_transfer_functions(&mut self, tfs: &[TransferFunction], unit_distance: f32) {
        self.tfs = bake(&self.volume, tfs, unit_distance);
        self.shading = tfs.iter().map(|t| t.shading.unwrap_or_default()).collect();
        self.majorants = MajorantGrid::build(&self.cells, &self.tfs);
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

    /// The majorants.
    #[inline(always)]
    pub fn majorants(&self) -> &MajorantGrid {
        &self.majorants
    }

    /// The gradient-shading material of channel `n`.
    pub fn shading(&self, n: usize) -> Shading {
        self.shading[n]
    }

    /// The baked transfer functions.
    pub fn transfer_functions(&self) -> &[BakedTf] {
        &self.tfs
    }

    /// The world ray in grid space (same `t`).
    #[inline]
    pub fn grid_ray(&self, ray: &Ray) -> Ray {
        Ray::new(
            self.world_to_grid.transform_point3(ray.origin),
            self.world_to_grid.transform_vector3(ray.dir),
        )
    }

    /// The world-space bounds of the instance's box.
    pub fn world_bounds(&self) -> Aabb {
        self.world_bounds
    }

    /// A world point in grid space.
    #[inline(always)]
    pub fn to_grid(&self, p: Vec3) -> Vec3 {
        self.world_to_grid.transform_point3(p)
    }

    /// Whether a grid-space point lies in the volume box.
    #[inline(always)]
    pub fn contains(&self, q: Vec3) -> bool {
        q.cmpge(self.grid_box.min).all() && q.cmple(self.grid_box.max).all()
    }

    /// Linear index of the macrocell holding grid-space point `q` (clamped to the grid).
    #[inline(always)]
    pub fn cell_at(&self, q: Vec3) -> u32 {
        let c = (q / self.cells.size() as f32).floor().as_ivec3();
        let c = c
            .clamp(glam::IVec3::ZERO, self.cells.cell_dims().as_ivec3() - 1)
            .as_uvec3();
        self.cells.linear(c)
    }

    /// The smallest voxel spacing in world units (the length of the shortest grid axis
    /// after the instance transform).
    pub fn min_world_spacing(&self) -> f32 {
        self.min_world_spacing
    }

    /// The part of `[tmin, tmax]` where the grid-space ray is inside the volume box.
    #[inline]
    pub fn interval(&self, grid_ray: &Ray, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        self.grid_box
            .intersect(grid_ray, tmin, tmax)
            .filter(|(a, b)| a < b)
    }

    /// The macrocell traversal of `[t0, t1]` of a grid-space ray.
    #[inline]
    pub fn dda(&self, grid_ray: &Ray, t0: f32, t1: f32) -> Dda {
        Dda::new(
            grid_ray.origin,
            grid_ray.dir,
            t0,
            t1,
            self.cells.cell_dims(),
            self.cells.size() as f32,
        )
    }

    /// Extinction of channel `n` at grid-space point `q` (per world unit).
    #[inline(always)]
    pub fn sigma(&self, n: usize, q: Vec3) -> f32 {
        self.tfs[n].sigma(self.volume.channels()[n].sample(q))
    }

    /// Colour of channel `n` at grid-space point `q`.
    #[inline]
    pub fn color(&self, n: usize, q: Vec3) -> Vec3 {
        self.tfs[n].color(self.volume.channels()[n].sample(q))
    }

    /// World-space gradient of channel `n`'s extinction at grid point `q`: central
    /// differences one voxel apart, one-sided where a neighbour would leave the box.
    pub fn sigma_gradient(&self, n: usize, q: Vec3) -> Vec3 {
        let hi = self.grid_box.max;
        let mut g = Vec3::ZERO;
        for axis in 0..3 {
            let mut e = Vec3::ZERO;
            e[axis] = 1.0;
            let (a, b) = ((q - e).max(Vec3::ZERO), (q + e).min(hi));
            let h = b[axis] - a[axis];
            if h > 0.0 {
                g[axis] = (self.sigma(n, b) - self.sigma(n, a)) / h;
            }
        }
        // q = W·p + o, so ∂σ/∂p = Wᵀ ∂σ/∂q.
        self.world_to_grid.matrix3.transpose() * g
    }

    /// Bytes of acceleration data: macrocell ranges and majorants.
    pub fn accel_bytes(&self) -> usize {
        self.cells.bytes() + self.majorants.bytes()
    }
}

fn bake(volume: &Volume, tfs: &[TransferFunction], unit_distance: f32) -> Vec<BakedTf> {
    volume
        .channels()
        .iter()
        .zip(tfs)
        .map(|(c, tf)| BakedTf::new(tf, c.range(), unit_distance))
        .collect()
}
