//! `MdwtScene`: a scene loaded from a path, or built from channel buffers the caller
//! owns.

use crate::error::{Failure, MdwtStatus, entry};
use crate::types::{self, MdwtChannel, MdwtLoadOptions, c_slice, c_str, in_ptr, out_ptr};
use glam::UVec3;
use mdwt_core::volume::StableBytes;
use mdwt_core::{Channel, VoxelData};
use mdwt_setup::{Input, Options, Source};
use std::ffi::{CString, c_char};
use std::path::PathBuf;
use std::sync::Arc;

/// A loaded scene: volumes with their transfer functions, surfaces, camera and lights.
/// Create it with `mdwt_scene_load` or `mdwt_scene_from_channels`, free it with
/// `mdwt_scene_free`. Renderers made from it keep what they need: the scene may be
/// freed before them (but borrowed channel buffers must outlive both).
pub struct MdwtScene {
    pub(crate) input: Input,
    /// The load options, which the renderer's settings extend.
    pub(crate) options: Options,
    warnings: Vec<CString>,
}

/// Bytes the caller owns, borrowed for as long as the scene or a renderer holds them.
struct CallerBytes {
    ptr: *const u8,
    len: usize,
}

// SAFETY: the bytes are only read, and the header's contract makes them valid and
// unchanged on every thread for as long as a scene or renderer holds them.
unsafe impl Send for CallerBytes {}
// SAFETY: as for `Send`; nothing mutates through `&CallerBytes`.
unsafe impl Sync for CallerBytes {}

// SAFETY: `mdwt_scene_from_channels` documents (in the header) that each channel's
// `data` must point to `len` readable bytes that neither move nor change until the
// scene and every renderer created from it are freed; a `CallerBytes` is dropped no
// later than the last of those (the scene's volume and the renderers' media hold it
// through `Arc`s). The address and length are fixed at creation. A caller that breaks
// the contract (frees or writes the buffer early) breaks it for every C API that
// borrows memory; mdwt cannot detect it.
unsafe impl StableBytes for CallerBytes {
    fn stable_bytes(&self) -> &[u8] {
        // SAFETY: see the impl's note: `ptr` is non-null (checked at creation) and
        // valid for `len` bytes while `self` lives.
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
    }
}

fn finish(input: Input, options: Options, out: &mut *mut MdwtScene) -> MdwtStatus {
    let warnings = input
        .warnings
        .iter()
        .map(|w| CString::new(w.replace('\0', "")).unwrap_or_default())
        .collect();
    *out = Box::into_raw(Box::new(MdwtScene {
        input,
        options,
        warnings,
    }));
    MdwtStatus::Ok
}

/// Loads the scene at `path` exactly as `mdwt render PATH` does: a glTF scene
/// (`.gltf`, `.glb`), a volume directory or `volume.json` manifest, or a volume file
/// (raw, NIfTI `.nii`/`.nii.gz`, NRRD, VTK `.vti`/`.vtk`, TIFF stack). `options` may be
/// NULL for the defaults. On success `*out` is a new scene for `mdwt_scene_free`; on
/// failure `*out` is NULL.
///
/// Returns `MDWT_STATUS_NOT_FOUND` for a missing file, `MDWT_STATUS_IO`,
/// `MDWT_STATUS_INPUT` or `MDWT_STATUS_OUT_OF_MEMORY` for files that cannot be used,
/// `MDWT_STATUS_INVALID_ARGUMENT` for NULL `path` or `out`.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_scene_load(
    path: *const c_char,
    options: *const MdwtLoadOptions,
    out: *mut *mut MdwtScene,
) -> MdwtStatus {
    entry(|| {
        let out = out_ptr(out, "out")?;
        *out = std::ptr::null_mut();
        let path = c_str(path, "path")?.ok_or_else(|| Failure::invalid("path is NULL"))?;
        // SAFETY: `options` is NULL or a valid `MdwtLoadOptions` (the header's contract).
        let options = types::load_options(unsafe { options.as_ref() })?;
        let source = Source::from_paths(vec![PathBuf::from(path)], options.naming)?;
        let input = mdwt_setup::load_scene(&source, &options)?;
        Ok(finish(input, options, out))
    })
}

/// Builds a scene of one volume from `count` channel buffers the caller owns, all of
/// `dims` = {X, Y, Z} voxels, at the origin with the spacing of `options` (default
/// 1, 1, 1) and its transfer functions (`options` may be NULL): the scene `mdwt render
/// --raw …` makes of the same voxels in raw files.
///
/// **The buffers are borrowed, not copied**: each channel's `data` must stay valid and
/// unchanged until `mdwt_scene_free` has been called on this scene *and* every
/// renderer created from it has been freed with `mdwt_renderer_free`, whichever comes
/// last. Writing into a buffer meanwhile gives wrong pictures. A buffer whose address
/// is not aligned for its type is copied once instead (then it may be freed after this
/// call).
///
/// On success `*out` is a new scene for `mdwt_scene_free`; on failure `*out` is NULL.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_scene_from_channels(
    channels: *const MdwtChannel,
    count: usize,
    dims: *const u32,
    options: *const MdwtLoadOptions,
    out: *mut *mut MdwtScene,
) -> MdwtStatus {
    entry(|| {
        let out = out_ptr(out, "out")?;
        *out = std::ptr::null_mut();
        let dims = c_slice(dims, 3, "dims")?;
        let dims = UVec3::new(dims[0], dims[1], dims[2]);
        // SAFETY: `options` is NULL or a valid `MdwtLoadOptions` (the header's contract).
        let options = types::load_options(unsafe { options.as_ref() })?;
        let given = c_slice(channels, count, "channels")?;
        if given.is_empty() {
            return Err(Failure::input("channels: no channels given"));
        }
        let voxels = mdwt_core::volume::voxel_count(dims)
            .map_err(|e| Failure::input(format!("dims: {e}")))?;
        let mut list = Vec::with_capacity(given.len());
        for (i, c) in given.iter().enumerate() {
            let ty = types::scalar_type(c.scalar_type, &format!("channels[{i}].scalar_type"))?
                .ok_or_else(|| {
                    Failure::invalid(format!("channels[{i}].scalar_type: no type given"))
                })?;
            if c.data.is_null() {
                return Err(Failure::invalid(format!("channels[{i}].data is NULL")));
            }
            let len = voxels.checked_mul(ty.size()).ok_or_else(|| {
                Failure::input(format!("dims: {voxels} voxels do not fit in memory"))
            })?;
            let owner: Arc<dyn StableBytes> = Arc::new(CallerBytes {
                ptr: c.data.cast(),
                len,
            });
            let data = VoxelData::from_shared_bytes(ty, owner, 0, voxels)
                .map_err(|e| Failure::input(format!("channels[{i}]: {e}")))?;
            let name = match c_str(c.name, &format!("channels[{i}].name"))? {
                Some(n) => n.to_string(),
                None => format!("channel {i}"),
            };
            let channel = Channel::new(name, dims, data)
                .map_err(|e| Failure::input(format!("channels[{i}]: {e}")))?;
            list.push(Arc::new(channel));
        }
        let source = Source::Channels {
            label: "channels".into(),
            channels: list,
        };
        let input = mdwt_setup::load_scene(&source, &options)?;
        Ok(finish(input, options, out))
    })
}

/// The number of warnings loading gave (approximated TFs, non-finite voxels, …).
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_scene_warning_count(scene: *const MdwtScene, out: *mut usize) -> MdwtStatus {
    entry(|| {
        let scene = in_ptr(scene, "scene")?;
        *out_ptr(out, "out")? = scene.warnings.len();
        Ok(MdwtStatus::Ok)
    })
}

/// Warning `index` of the scene: `*out` points at NUL-terminated text that stays valid
/// until the scene is freed.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_scene_warning(
    scene: *const MdwtScene,
    index: usize,
    out: *mut *const c_char,
) -> MdwtStatus {
    entry(|| {
        let scene = in_ptr(scene, "scene")?;
        let out = out_ptr(out, "out")?;
        let w = scene.warnings.get(index).ok_or_else(|| {
            Failure::invalid(format!(
                "index: no warning {index} (the scene has {})",
                scene.warnings.len()
            ))
        })?;
        *out = w.as_ptr();
        Ok(MdwtStatus::Ok)
    })
}

/// Frees a scene (NULL is allowed and does nothing). Renderers made from it stay
/// usable.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_scene_free(scene: *mut MdwtScene) -> MdwtStatus {
    entry(|| {
        if !scene.is_null() {
            // SAFETY: a non-NULL `scene` came from `Box::into_raw` in this library and
            // is freed once (the header's contract).
            drop(unsafe { Box::from_raw(scene) });
        }
        Ok(MdwtStatus::Ok)
    })
}
