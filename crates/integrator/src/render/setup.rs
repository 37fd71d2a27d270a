//! From a scene and settings to what the per-sample code reads: the thread pool, the
//! prepared media (macrocell ranges built once per distinct volume and macrocell size),
//! the world with its BVHs, the camera, the shader and the marching parameters.

use super::RenderStats;
use crate::error::RenderError;
use crate::march::MarchParams;
use crate::medium::VolumeMedium;
use crate::settings::{Method, RenderSettings, Technique};
use crate::shade::Shader;
use crate::world::World;
use glam::Vec3;
use mdwt_accel::MacrocellGrid;
use mdwt_core::{Aabb, Camera, Exposure, Light, Scene, TransferFunction, colormap};
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

/// Everything [`Renderer`](super::Renderer) holds besides its accumulation.
pub(super) struct Prepared {
    pub pool: rayon::ThreadPool,
    pub world: World,
    pub camera: Camera,
    pub bounds: mdwt_core::Aabb,
    pub exposure: Option<Exposure>,
    pub scene_lights: Vec<Light>,
    pub shader: Shader,
    pub background: Vec3,
    pub march: MarchParams,
    pub stats: RenderStats,
}

/// Validates `settings` and the scene's own settings, then builds every acceleration
/// structure in parallel on a pool of the requested size.
pub(super) fn prepare(scene: &Scene, settings: &RenderSettings) -> Result<Prepared, RenderError> {
    settings.validate()?;
    let threads = settings.threads.unwrap_or_else(rayon::current_num_threads);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| RenderError::Threads {
            threads,
            message: e.to_string(),
        })?;
    let background = settings
        .background
        .or(scene.background)
        .unwrap_or(Vec3::ZERO);
    let start = Instant::now();
    // Per volume: the fine ranges; per volume and macrocell size: the macrocell
    // ranges. Each is built once and shared by every instance of the volume.
    let mut fine_of: HashMap<usize, Option<Arc<MacrocellGrid>>> = HashMap::new();
    let mut cells_of: HashMap<(usize, u32), Arc<MacrocellGrid>> = HashMap::new();
    let mut media = Vec::with_capacity(scene.instances.len());
    let mut accel_bytes = 0;
    for (i, inst) in scene.instances.iter().enumerate() {
        let medium_error = |source| RenderError::Medium {
            instance: i,
            source,
        };
        let tfs = complete_tfs(i, inst.volume.num_channels(), &inst.transfer_functions)?;
        // SPEC section 2: the unit distance belongs to each volume.
        let unit_distance =
            inst.resolved_unit_distance(settings.unit_distance, scene.unit_distance);
        let volume = Arc::as_ptr(&inst.volume) as usize;
        let chosen = inst.macrocell_size.or(settings.macrocell_size);
        let needs_fine = chosen.is_none_or(|s| s > crate::medium::FINE_CELL);
        let fine_all = match fine_of.get(&volume) {
            _ if !needs_fine => None,
            Some(f) => f.clone(),
            None => {
                let f = pool.install(|| VolumeMedium::fine_cells(&inst.volume));
                let f = f.map_err(medium_error)?;
                accel_bytes += f.as_ref().map_or(0, |f| f.bytes());
                fine_of.insert(volume, f.clone());
                f
            }
        };
        let (size, pooled, fine_majorants) = match (chosen, &fine_all) {
            (Some(size), _) => (size.max(1), None, None),
            (None, None) => (crate::medium::FALLBACK_MACROCELL, None, None),
            (None, Some(fine)) => {
                let c = pool.install(|| {
                    VolumeMedium::chosen_cells(
                        &inst.volume,
                        inst.transform,
                        &tfs,
                        unit_distance,
                        fine,
                    )
                });
                let c = c.map_err(medium_error)?;
                (c.size, c.cells, c.fine_majorants)
            }
        };
        let cells = match (cells_of.get(&(volume, size)), &fine_all) {
            (Some(c), _) => c.clone(),
            // Cells of the fine size are the fine ranges (counted once).
            (None, Some(f)) if f.size() == size => {
                cells_of.insert((volume, size), f.clone());
                f.clone()
            }
            (None, _) => {
                let c = match pooled {
                    Some(c) => c,
                    None => pool
                        .install(|| MacrocellGrid::build(&inst.volume, size))
                        .map_err(|e| medium_error(e.into()))?,
                };
                let c = Arc::new(c);
                accel_bytes += c.bytes();
                cells_of.insert((volume, size), c.clone());
                c
            }
        };
        // The fine level serves macrocells coarser than its cells.
        let fine = fine_all.filter(|_| size > crate::medium::FINE_CELL);
        // The size model's fine majorants are this medium's (same TFs and unit
        // distance): not computed twice.
        let medium = pool.install(|| {
            VolumeMedium::in_region(
                inst.volume.clone(),
                inst.transform,
                &tfs,
                unit_distance,
                (cells, fine),
                None,
                fine_majorants,
            )
        });
        let medium = medium.map_err(medium_error)?;
        accel_bytes += medium.majorants().bytes() + medium.fine_majorant_bytes();
        media.push(medium);
    }
    // The camera and lights are checked once the media are: a volume placed beyond
    // what f32 can trace is the cause to report, not the camera that cannot frame it.
    let aspect = settings.width as f32 / settings.height as f32;
    // An empty scene still gets a valid view (of the unit box): it renders its
    // background.
    let bounds = Some(scene.bounds())
        .filter(|b| !b.is_empty())
        .unwrap_or(mdwt_core::Aabb::new(Vec3::ZERO, Vec3::ONE));
    let camera = scene
        .camera
        .unwrap_or_else(|| Camera::frame(&bounds, aspect));
    camera.validate()?;
    let exposure = settings.exposure.or(scene.exposure);
    let lights = exposed_lights(&scene.lights, exposure, &bounds)?;
    if let Some(a) = scene.ambient.filter(|a| !(a.is_finite() && *a >= 0.0)) {
        return Err(RenderError::SceneAmbient(a));
    }

    let world = pool.install(|| World::new(media, scene.meshes.clone()));
    let stats = RenderStats {
        threads,
        build_seconds: start.elapsed().as_secs_f64(),
        bvh_seconds: world.bvh_seconds,
        accel_bytes,
        macrocell_sizes: world.media.iter().map(|m| m.cells().size()).collect(),
        ..Default::default()
    };
    let nyquist = world
        .media
        .iter()
        .map(|m| 0.5 * m.min_world_spacing())
        .fold(f32::INFINITY, f32::min);
    let march = MarchParams {
        blend: settings.method.blend(),
        step: settings
            .step
            .unwrap_or(if nyquist.is_finite() { nyquist } else { 1.0 }),
        termination: settings.early_termination,
    };
    check_march_step(settings.method, march.step, &bounds)?;
    let shader = Shader {
        lights,
        ambient: settings.ambient.or(scene.ambient).unwrap_or(0.1),
        shadows: settings.shadows,
        gradient: settings.gradient_shading,
    };
    Ok(Prepared {
        pool,
        world,
        camera,
        bounds,
        exposure,
        scene_lights: scene.lights.clone(),
        shader,
        background,
        march,
        stats,
    })
}

/// `lights` scaled by `2^EV` of `exposure` (SPEC section 3; none: as given), checked
/// after scaling so that an overflow is an error, not an infinite light.
pub(super) fn exposed_lights(
    lights: &[Light],
    exposure: Option<Exposure>,
    bounds: &Aabb,
) -> Result<Vec<Light>, RenderError> {
    let gain = exposure.map_or(1.0, |e| e.gain(lights, bounds));
    let exposed: Vec<Light> = lights.iter().map(|l| l.scaled(gain)).collect();
    for (index, light) in exposed.iter().enumerate() {
        light
            .validate()
            .map_err(|source| RenderError::Light { index, source })?;
    }
    Ok(exposed)
}

/// Steps a marched ray may take across the scene: beyond this a single pixel would take
/// minutes, and the `f32` lattice positions stop being exact.
const MAX_MARCH_STEPS: f64 = (1u64 << 24) as f64;

/// Refuses a ray-marching step so small that a ray across the scene's bounds would take
/// more than [`MAX_MARCH_STEPS`] (only for the marchers, which are the ones to use it).
pub(super) fn check_march_step(
    method: Method,
    step: f32,
    bounds: &Aabb,
) -> Result<(), RenderError> {
    if method.technique() != Technique::March {
        return Ok(());
    }
    let diagonal = bounds.extent().length();
    let steps = diagonal as f64 / step as f64;
    if steps <= MAX_MARCH_STEPS {
        return Ok(());
    }
    Err(RenderError::StepTooSmall {
        step,
        steps,
        diagonal,
        max: MAX_MARCH_STEPS,
    })
}

/// Checks the given TFs and fills channels without one with distinct colour maps.
pub(super) fn complete_tfs(
    instance: usize,
    channels: usize,
    given: &[TransferFunction],
) -> Result<Vec<TransferFunction>, RenderError> {
    if given.len() > channels {
        return Err(RenderError::TooManyTfs {
            instance,
            tfs: given.len(),
            channels,
        });
    }
    for (channel, tf) in given.iter().enumerate() {
        tf.validate()
            .map_err(|source| RenderError::TransferFunction {
                instance,
                channel,
                source,
            })?;
    }
    Ok((0..channels)
        .map(|c| {
            given
                .get(c)
                .cloned()
                .unwrap_or_else(|| colormap::default_for_channel(c))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::medium::FINE_CELL;
    use glam::{Affine3A, UVec3};
    use mdwt_accel::MajorantGrid;
    use mdwt_core::{Channel, Volume, VoxelData};

    /// Two channels on a 40³ grid: a ball and a slab, smooth, 0 around them.
    fn volume() -> Arc<Volume> {
        let d = UVec3::splat(40);
        let field = |f: &dyn Fn(Vec3) -> f32| {
            let v: Vec<u8> = (0..d.x * d.y * d.z)
                .map(|i| {
                    let p = Vec3::new((i % 40) as f32, (i / 40 % 40) as f32, (i / 1600) as f32);
                    (255.0 * f(p / 40.0 - 0.5).clamp(0.0, 1.0)) as u8
                })
                .collect();
            Arc::new(Channel::new("c", d, VoxelData::U8(v.into())).unwrap())
        };
        let ball = field(&|p| 1.0 - p.length() / 0.4);
        let slab = field(&|p| 1.0 - (p.x + 0.3 * p.y).abs() / 0.1);
        Arc::new(Volume::new(d, Vec3::ONE, vec![ball, slab]).unwrap())
    }

    fn same_majorants(a: &MajorantGrid, b: &MajorantGrid) {
        assert_eq!(a.num_cells(), b.num_cells());
        for c in 0..a.num_cells() as u32 {
            assert_eq!(a.channels(c), b.channels(c), "cell {c}");
            assert_eq!((a.sum(c), a.max(c)), (b.sum(c), b.max(c)), "cell {c}");
        }
    }

    /// A medium whose size is chosen (by `with_size` or by a render's preparation,
    /// which both keep the size model's fine majorants) holds exactly the majorants,
    /// fine level included, of a medium built from nothing at that size.
    #[test]
    fn chosen_media_keep_the_majorants_a_fresh_build_computes() {
        let vol = volume();
        // Thin media choose large cells (with a fine level), dense ones 2-voxel cells.
        let mut sizes = Vec::new();
        for opacity in [0.002, 0.05, 5.0] {
            let tfs = vec![
                TransferFunction::new(vec![[0.0, 1.0, 0.2, 0.1]], vec![[0.0, 0.0], [1.0, 1.0]])
                    .with_opacity_scale(opacity),
                TransferFunction::new(vec![[0.0, 0.1, 0.3, 1.0]], vec![[0.0, 0.0], [1.0, 0.5]])
                    .with_opacity_scale(opacity),
            ];
            let chosen =
                VolumeMedium::with_size(vol.clone(), Affine3A::IDENTITY, &tfs, 1.0, None).unwrap();
            let size = chosen.cells().size();
            let fresh =
                VolumeMedium::new(vol.clone(), Affine3A::IDENTITY, &tfs, 1.0, size).unwrap();
            let scene = Scene::from_volume(vol.clone(), tfs.clone());
            let prepared = prepare(&scene, &RenderSettings::default()).unwrap();
            let rendered = &prepared.world.media[0];
            assert_eq!(rendered.cells().size(), size);
            for m in [&chosen, rendered] {
                same_majorants(m.majorants(), fresh.majorants());
                match (m.fine_level(), fresh.fine_level()) {
                    (Some(a), Some(b)) => same_majorants(a.majorants(), b.majorants()),
                    (None, None) => {}
                    _ => panic!("size {size}: one medium has a fine level, the other not"),
                }
            }
            sizes.push(size);
        }
        // Both paths were taken: a grid at the fine size and one above it.
        assert!(sizes.contains(&FINE_CELL), "{sizes:?}");
        assert!(sizes.iter().any(|&s| s > FINE_CELL), "{sizes:?}");
    }
}
