//! `MdwtRenderer`: the live renderer of a scene.

use crate::error::{Failure, MdwtStatus, entry};
use crate::scene::MdwtScene;
use crate::types::{self, MdwtCamera, MdwtLight, MdwtSettings, c_slice, c_str, in_ptr, out_ptr};
use glam::Vec3;
use mdwt_integrator::{AbortHandle, PassOutcome, RenderError, Renderer};
use std::ffi::c_char;
use std::path::Path;
use std::sync::{Mutex, MutexGuard};

/// A renderer over one scene: it accumulates samples progressively, and its camera,
/// lights, transfer functions, method and size change in place (each restarting the
/// accumulation and rebuilding only what depends on it). Calls on one renderer from
/// several threads are serialised; `mdwt_renderer_abort` may be called from any thread
/// at any time, to stop a pass in flight.
pub struct MdwtRenderer {
    inner: Mutex<Renderer>,
    abort: AbortHandle,
    /// Samples per pixel `mdwt_renderer_render` takes.
    spp: u32,
    /// Whether PNG output keeps straight alpha, as `mdwt render` decides it (a black
    /// background).
    alpha: bool,
}

const POISONED: &str = "an earlier internal error left this renderer unusable; free it";

impl MdwtRenderer {
    fn lock(&self) -> Result<MutexGuard<'_, Renderer>, Failure> {
        self.inner
            .lock()
            .map_err(|_| Failure::new(MdwtStatus::Internal, POISONED))
    }
}

fn renderer<'a>(r: *const MdwtRenderer) -> Result<&'a MdwtRenderer, Failure> {
    in_ptr(r, "renderer")
}

/// Runs `f` on the locked renderer.
fn change(
    r: *const MdwtRenderer,
    f: impl FnOnce(&mut Renderer) -> Result<(), RenderError>,
) -> MdwtStatus {
    entry(|| {
        let r = renderer(r)?;
        f(&mut *r.lock()?)?;
        Ok(MdwtStatus::Ok)
    })
}

/// Creates a renderer for `scene` with `settings` (NULL: `mdwt_settings_default`):
/// the camera and lights of the settings are applied to the scene, the image size is
/// completed from the camera's aspect ratio, and the acceleration structures are built,
/// exactly as `mdwt render` does with the same flags. On success `*out` is a new
/// renderer for `mdwt_renderer_free`; on failure `*out` is NULL.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_create(
    scene: *const MdwtScene,
    settings: *const MdwtSettings,
    out: *mut *mut MdwtRenderer,
) -> MdwtStatus {
    entry(|| {
        let out = out_ptr(out, "out")?;
        *out = std::ptr::null_mut();
        let scene = in_ptr(scene, "scene")?;
        let mut options = scene.options.clone();
        // SAFETY: `settings` is NULL or a valid `MdwtSettings` (the header's contract).
        match unsafe { settings.as_ref() } {
            Some(s) => types::apply_settings(&mut options, s)?,
            None => types::apply_settings(&mut options, &types::default_settings())?,
        }
        mdwt_setup::check_view(&options)?;
        let mut view = scene.input.scene.clone();
        mdwt_setup::apply_view(&mut view, &options)?;
        let settings = mdwt_setup::settings_for(&options, &view);
        let r = Renderer::new(&view, settings).map_err(|e| {
            let mut f = Failure::from(e);
            f.message = format!("{}: {}", scene.input.label, f.message);
            f
        })?;
        let background = r.settings().background.or(view.background);
        *out = Box::into_raw(Box::new(MdwtRenderer {
            abort: r.abort_handle(),
            spp: options.spp,
            alpha: background.is_none_or(|b| b == Vec3::ZERO),
            inner: Mutex::new(r),
        }));
        Ok(MdwtStatus::Ok)
    })
}

/// Frees a renderer (NULL is allowed and does nothing). No other call on it may be in
/// flight.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_free(renderer: *mut MdwtRenderer) -> MdwtStatus {
    entry(|| {
        if !renderer.is_null() {
            // SAFETY: a non-NULL `renderer` came from `Box::into_raw` in this library and
            // is freed once, with no call on it in flight (the header's contract).
            drop(unsafe { Box::from_raw(renderer) });
        }
        Ok(MdwtStatus::Ok)
    })
}

/// Accumulates samples until the settings' `spp` per pixel are done. Returns
/// `MDWT_STATUS_ABORTED` when `mdwt_renderer_abort` stopped it (the samples so far are
/// kept; calling it again goes on).
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_render(renderer: *const MdwtRenderer) -> MdwtStatus {
    entry(|| {
        let r = self::renderer(renderer)?;
        let mut inner = r.lock()?;
        let missing = r.spp.saturating_sub(inner.samples_done());
        Ok(outcome(inner.render_pass(missing)))
    })
}

/// Adds `samples` samples to every pixel in one pass. Sample `s` of a pixel always
/// uses the same random numbers, so any split into passes gives the same picture.
/// Returns `MDWT_STATUS_ABORTED` when `mdwt_renderer_abort` stopped it.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_render_pass(
    renderer: *const MdwtRenderer,
    samples: u32,
) -> MdwtStatus {
    entry(|| {
        let r = self::renderer(renderer)?;
        Ok(outcome(r.lock()?.render_pass(samples)))
    })
}

fn outcome(o: PassOutcome) -> MdwtStatus {
    match o {
        PassOutcome::Complete => MdwtStatus::Ok,
        PassOutcome::Aborted => MdwtStatus::Aborted,
    }
}

/// Asks the pass in flight (or the next one) to stop after the rounds of samples
/// each band of rows is on (at most 16). Safe to call from any thread while another renders.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_abort(renderer: *const MdwtRenderer) -> MdwtStatus {
    entry(|| {
        self::renderer(renderer)?.abort.abort();
        Ok(MdwtStatus::Ok)
    })
}

/// `*out` = samples per pixel accumulated so far.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_samples_done(
    renderer: *const MdwtRenderer,
    out: *mut u32,
) -> MdwtStatus {
    entry(|| {
        let done = self::renderer(renderer)?.lock()?.samples_done();
        *out_ptr(out, "out")? = done;
        Ok(MdwtStatus::Ok)
    })
}

/// `*width`, `*height` = the image size in pixels.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_size(
    renderer: *const MdwtRenderer,
    width: *mut u32,
    height: *mut u32,
) -> MdwtStatus {
    entry(|| {
        let r = self::renderer(renderer)?.lock()?;
        let (w, h) = (r.settings().width, r.settings().height);
        *out_ptr(width, "width")? = w;
        *out_ptr(height, "height")? = h;
        Ok(MdwtStatus::Ok)
    })
}

/// Copies the picture so far into `out`: `count` must be `4 · width · height` floats,
/// RGBA per pixel, row 0 at the top, premultiplied (the estimate over black, and
/// alpha) as the EXR files of `mdwt render` hold it. Allocates nothing.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_image(
    renderer: *const MdwtRenderer,
    out: *mut f32,
    count: usize,
) -> MdwtStatus {
    entry(|| {
        let r = self::renderer(renderer)?.lock()?;
        if out.is_null() {
            return Err(Failure::invalid("out is NULL"));
        }
        // SAFETY: the caller passes `count` writable floats at `out` (the header's
        // contract); NULL is refused above, and `image_into` checks `count`.
        let buf = unsafe { std::slice::from_raw_parts_mut(out, count) };
        r.image_into(buf)
            .map_err(|e| Failure::invalid(e.to_string()))?;
        Ok(MdwtStatus::Ok)
    })
}

/// Writes the picture so far to `path` (`.png` or `.exr`) exactly as `mdwt render -o
/// PATH` writes it.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_save(
    renderer: *const MdwtRenderer,
    path: *const c_char,
) -> MdwtStatus {
    entry(|| {
        let r = self::renderer(renderer)?;
        let path = c_str(path, "path")?.ok_or_else(|| Failure::invalid("path is NULL"))?;
        let image = r.lock()?.image();
        mdwt_io::write_image(Path::new(path), &image, r.alpha)?;
        Ok(MdwtStatus::Ok)
    })
}

/// Looks through `camera` from now on. Restarts accumulation.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_set_camera(
    renderer: *const MdwtRenderer,
    camera: *const MdwtCamera,
) -> MdwtStatus {
    entry(|| {
        let camera = in_ptr(camera, "camera")?.camera();
        let r = self::renderer(renderer)?;
        r.lock()?.set_camera(camera)?;
        Ok(MdwtStatus::Ok)
    })
}

/// Replaces the lights with `count` directional lights (0: none, unshaded emission),
/// under the exposure in force. Read during the call only. Restarts accumulation.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_set_lights(
    renderer: *const MdwtRenderer,
    lights: *const MdwtLight,
    count: usize,
) -> MdwtStatus {
    entry(|| {
        let lights: Vec<_> = c_slice(lights, count, "lights")?
            .iter()
            .map(MdwtLight::light)
            .collect();
        let r = self::renderer(renderer)?;
        r.lock()?.set_lights(lights)?;
        Ok(MdwtStatus::Ok)
    })
}

/// Replaces the transfer function of channel `channel` of volume instance `instance`
/// with `tf` (NUL-terminated: JSON text, a TF file or a colour-map name, as in
/// `MdwtLoadOptions.tfs`). Recomputes only that instance's majorants; restarts
/// accumulation.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_set_transfer_function(
    renderer: *const MdwtRenderer,
    instance: usize,
    channel: usize,
    tf: *const c_char,
) -> MdwtStatus {
    entry(|| {
        let text = c_str(tf, "tf")?.ok_or_else(|| Failure::invalid("tf is NULL"))?;
        let spec = crate::types::tf_arg(text);
        let loaded = mdwt_setup::resolve_tf(&spec, channel, mdwt_setup::Naming::Fields)?;
        let r = self::renderer(renderer)?;
        r.lock()?
            .set_transfer_function(instance, channel, loaded.tf)?;
        Ok(MdwtStatus::Ok)
    })
}

/// Sets the exposure of the lights (an `MdwtExposureMode` and, for
/// `MDWT_EXPOSURE_MODE_FIXED`, the stops). Restarts accumulation.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_set_exposure(
    renderer: *const MdwtRenderer,
    mode: u32,
    ev: f32,
) -> MdwtStatus {
    entry(|| {
        let e = types::exposure(mode, ev)?;
        let r = self::renderer(renderer)?;
        r.lock()?.set_exposure(e)?;
        Ok(MdwtStatus::Ok)
    })
}

/// Sets the ambient term of the shading with lights. Restarts accumulation.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_set_ambient(
    renderer: *const MdwtRenderer,
    ambient: f32,
) -> MdwtStatus {
    change(renderer, |r| r.set_ambient(ambient))
}

/// Sets the background colour (`rgb`: 3 floats). Restarts accumulation.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_set_background(
    renderer: *const MdwtRenderer,
    rgb: *const f32,
) -> MdwtStatus {
    entry(|| {
        let c = c_slice(rgb, 3, "rgb")?;
        let b = Vec3::new(c[0], c[1], c[2]);
        let r = self::renderer(renderer)?;
        r.lock()?.set_background(b)?;
        Ok(MdwtStatus::Ok)
    })
}

/// Switches the method (a NUL-terminated name, as `MdwtSettings.method`). Restarts
/// accumulation.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_set_method(
    renderer: *const MdwtRenderer,
    method: *const c_char,
) -> MdwtStatus {
    entry(|| {
        let name = c_str(method, "method")?.ok_or_else(|| Failure::invalid("method is NULL"))?;
        let m = mdwt_setup::parse_method(name, mdwt_setup::Naming::Fields)?;
        let r = self::renderer(renderer)?;
        r.lock()?.set_method(m)?;
        Ok(MdwtStatus::Ok)
    })
}

/// Turns shadow rays on (nonzero) or off. Restarts accumulation.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_set_shadows(
    renderer: *const MdwtRenderer,
    shadows: i32,
) -> MdwtStatus {
    change(renderer, |r| {
        r.set_shadows(shadows != 0);
        Ok(())
    })
}

/// Renders `width × height` pixels from now on. Restarts accumulation.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_resize(
    renderer: *const MdwtRenderer,
    width: u32,
    height: u32,
) -> MdwtStatus {
    change(renderer, |r| r.resize(width, height))
}

/// Discards the samples accumulated so far.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_renderer_reset(renderer: *const MdwtRenderer) -> MdwtStatus {
    change(renderer, |r| {
        r.reset();
        Ok(())
    })
}
