//! The plain structs and enums of the header, their defaults, and their conversion
//! into [`mdwt_setup::Options`] (the options `mdwt render`'s flags give).

use crate::error::{Failure, MdwtStatus, entry};
use glam::{UVec3, Vec3};
use mdwt_core::{Camera, Exposure, Light, ScalarType};
use mdwt_setup::{Naming, Options, TfSpec};
use std::ffi::{CStr, c_char, c_void};

/// A voxel type of SPEC section 1 (the `scalar_type` fields hold one of these).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MdwtScalarType {
    /// No type given: raw files take theirs from their names.
    Unset = 0,
    /// `uint8_t`
    Uint8 = 1,
    /// `int8_t`
    Int8 = 2,
    /// `uint16_t`
    Uint16 = 3,
    /// `int16_t`
    Int16 = 4,
    /// `uint32_t`
    Uint32 = 5,
    /// `int32_t`
    Int32 = 6,
    /// `float`
    Float32 = 7,
    /// `double`
    Float64 = 8,
}

/// The voxel type a `scalar_type` field holds; `Ok(None)` for unset.
pub(crate) fn scalar_type(value: u32, field: &str) -> Result<Option<ScalarType>, Failure> {
    Ok(Some(match value {
        0 => return Ok(None),
        1 => ScalarType::U8,
        2 => ScalarType::I8,
        3 => ScalarType::U16,
        4 => ScalarType::I16,
        5 => ScalarType::U32,
        6 => ScalarType::I32,
        7 => ScalarType::F32,
        8 => ScalarType::F64,
        other => {
            return Err(Failure::invalid(format!(
                "{field}: {other} is not an MdwtScalarType"
            )));
        }
    }))
}

/// How `MdwtSettings.exposure` is used (the `exposure_mode` field holds one of these).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MdwtExposureMode {
    /// The scene's: `auto` for a glTF scene's own lights, else 0 EV.
    Scene = 0,
    /// `exposure` stops (EV): every light is scaled by 2^EV.
    Fixed = 1,
    /// The brightest light's irradiance at the centre of the scene becomes 1.
    Auto = 2,
}

/// A perspective camera, as `--camera` gives it.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MdwtCamera {
    /// Eye position.
    pub eye: [f32; 3],
    /// The point looked at.
    pub target: [f32; 3],
    /// Up direction (made orthogonal to the view direction).
    pub up: [f32; 3],
    /// Vertical field of view in degrees, in (0, 180).
    pub fovy_degrees: f32,
}

impl MdwtCamera {
    pub(crate) fn camera(&self) -> Camera {
        Camera::look_at(
            Vec3::from_array(self.eye),
            Vec3::from_array(self.target),
            Vec3::from_array(self.up),
            self.fovy_degrees,
        )
    }
}

/// A directional light, as `--light` gives it.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MdwtLight {
    /// The direction the light travels (from the light into the scene).
    pub direction: [f32; 3],
    /// Its irradiance per colour channel (1, 1, 1: `--light DX,DY,DZ`).
    pub intensity: [f32; 3],
}

impl MdwtLight {
    pub(crate) fn light(&self) -> Light {
        Light::directional(
            Vec3::from_array(self.direction),
            Vec3::from_array(self.intensity),
        )
    }
}

/// One channel of a volume in memory, for `mdwt_scene_from_channels`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct MdwtChannel {
    /// `dims[0]·dims[1]·dims[2]` values of `scalar_type` in native byte order, x
    /// fastest (`data[x + X·(y + Y·z)]`, a C array `[Z][Y][X]`). Borrowed, not copied:
    /// see `mdwt_scene_from_channels` for how long it must stay valid.
    pub data: *const c_void,
    /// An `MdwtScalarType` other than `MDWT_SCALAR_TYPE_UNSET`.
    pub scalar_type: u32,
    /// A NUL-terminated name for messages, or NULL (`channel N`).
    pub name: *const c_char,
}

/// How to load a volume: what `mdwt render`'s `--dims`, `--type`, `--spacing`,
/// `--macrocell` and `--tf` say. Start from `mdwt_load_options_default`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct MdwtLoadOptions {
    /// Grid dimensions of raw files (x, y, z), over their names; all 0: from the names.
    pub dims: [u32; 3],
    /// Voxel type of raw files (an `MdwtScalarType`), over their names.
    pub scalar_type: u32,
    /// Voxel spacing, over the files' own; all 0: the files' own (else 1, 1, 1).
    pub spacing: [f32; 3],
    /// Macrocell edge in voxels, over a scene's own; 0: the scene's, else chosen per
    /// volume by the renderer.
    pub macrocell: u32,
    /// `tf_count` transfer functions, paired with the channels in order (channels past
    /// the end get distinct built-in colour maps). Each is NUL-terminated: TF JSON text
    /// (native or a ParaView export) when it starts with `{` or `[`, else a TF file if
    /// one of that name exists, else a built-in colour-map name (`viridis`, `magma`,
    /// `inferno`, `plasma`, `cividis`, `coolwarm`, `grayscale`). Read during the call
    /// only. May be NULL when `tf_count` is 0.
    pub tfs: *const *const c_char,
    /// Entries of `tfs`.
    pub tf_count: usize,
}

/// How to render: what `mdwt render`'s other flags say. Start from
/// `mdwt_settings_default`, which gives the command's defaults.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct MdwtSettings {
    /// Image width; 0: 512, or what `height` and the camera's aspect ratio give.
    pub width: u32,
    /// Image height; 0: the width over the camera's aspect ratio (square without one).
    pub height: u32,
    /// Samples per pixel that `mdwt_renderer_render` takes (16).
    pub spp: u32,
    /// NUL-terminated method name (`1dda`, `ndda`, `1dda-clocks`, `cumulative`,
    /// `blend-max`, `blend-mix`, `rm-density`, `rm-max`, `rm-mix`), or NULL for `1dda`.
    /// Read during the call only.
    pub method: *const c_char,
    /// Random seed: the same seed, the same pixels as `mdwt render --seed`.
    pub seed: u64,
    /// Nonzero: `camera` replaces the scene's camera (`--camera`).
    pub has_camera: i32,
    /// The camera used when `has_camera` is nonzero.
    pub camera: MdwtCamera,
    /// `light_count` directional lights replacing the scene's (`--light`); with any,
    /// shadows are on unless `shadows` is 0, and they are not auto-exposed. Read
    /// during the call only. May be NULL when `light_count` is 0.
    pub lights: *const MdwtLight,
    /// Entries of `lights`; 0 keeps the scene's lights.
    pub light_count: usize,
    /// Nonzero: `ambient` replaces the scene's ambient term (else 0.1).
    pub has_ambient: i32,
    /// Ambient term of the shading with lights.
    pub ambient: f32,
    /// Nonzero: `background` replaces the scene's background (else black).
    pub has_background: i32,
    /// Background colour (r, g, b).
    pub background: [f32; 3],
    /// An `MdwtExposureMode`.
    pub exposure_mode: u32,
    /// Stops (EV) for `MDWT_EXPOSURE_MODE_FIXED`.
    pub exposure: f32,
    /// Unit distance of every volume, over the scene's; 0: the scene's (else 1).
    pub unit_distance: f32,
    /// Ray-marching step in world units; 0: half the smallest voxel spacing.
    pub step: f32,
    /// Nonzero: trace shadow rays to the lights (1).
    pub shadows: i32,
    /// NUL-terminated shadow-ray estimator, `delta` or `ratio`, or NULL for `delta`.
    pub shadow_estimator: *const c_char,
    /// Nonzero: Blinn–Phong shading on the normal of the collided channel (0).
    pub gradient_shading: i32,
    /// Render threads; 0: every core.
    pub threads: u32,
}

/// Fills `*out` with the defaults: nothing over the files.
///
/// Returns `MDWT_STATUS_INVALID_ARGUMENT` when `out` is NULL.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_load_options_default(out: *mut MdwtLoadOptions) -> MdwtStatus {
    entry(|| {
        let out = out_ptr(out, "out")?;
        *out = MdwtLoadOptions {
            dims: [0; 3],
            scalar_type: MdwtScalarType::Unset as u32,
            spacing: [0.0; 3],
            macrocell: 0,
            tfs: std::ptr::null(),
            tf_count: 0,
        };
        Ok(MdwtStatus::Ok)
    })
}

/// Fills `*out` with the defaults of `mdwt render` (16 spp, `1dda`, seed 0, the
/// scene's camera, lights and exposure, shadows on, every core).
///
/// Returns `MDWT_STATUS_INVALID_ARGUMENT` when `out` is NULL.
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_settings_default(out: *mut MdwtSettings) -> MdwtStatus {
    entry(|| {
        *out_ptr(out, "out")? = default_settings();
        Ok(MdwtStatus::Ok)
    })
}

/// The defaults of `mdwt render`.
pub(crate) fn default_settings() -> MdwtSettings {
    let o = Options::default();
    MdwtSettings {
        width: 0,
        height: 0,
        spp: o.spp,
        method: std::ptr::null(),
        seed: o.seed,
        has_camera: 0,
        camera: MdwtCamera {
            eye: [0.0, 0.0, 1.0],
            target: [0.0; 3],
            up: [0.0, 1.0, 0.0],
            fovy_degrees: 30.0,
        },
        lights: std::ptr::null(),
        light_count: 0,
        has_ambient: 0,
        ambient: 0.1,
        has_background: 0,
        background: [0.0; 3],
        exposure_mode: MdwtExposureMode::Scene as u32,
        exposure: 0.0,
        unit_distance: 0.0,
        step: 0.0,
        shadows: i32::from(o.shadows),
        shadow_estimator: std::ptr::null(),
        gradient_shading: 0,
        threads: 0,
    }
}

/// The library's version, e.g. `0.1.0` (static, NUL-terminated).
#[unsafe(no_mangle)]
pub extern "C" fn mdwt_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// `*out`, or an error naming `what` when it is NULL.
pub(crate) fn out_ptr<'a, T>(out: *mut T, what: &str) -> Result<&'a mut T, Failure> {
    // SAFETY: the caller passes a pointer to a writable `T` or NULL (the header's
    // contract); NULL is refused here.
    unsafe { out.as_mut() }.ok_or_else(|| Failure::invalid(format!("{what} is NULL")))
}

/// `*p`, or an error naming `what` when it is NULL.
pub(crate) fn in_ptr<'a, T>(p: *const T, what: &str) -> Result<&'a T, Failure> {
    // SAFETY: the caller passes a pointer to a valid `T` or NULL (the header's
    // contract); NULL is refused here.
    unsafe { p.as_ref() }.ok_or_else(|| Failure::invalid(format!("{what} is NULL")))
}

/// The NUL-terminated UTF-8 string at `p` (`None` for NULL).
pub(crate) fn c_str<'a>(p: *const c_char, what: &str) -> Result<Option<&'a str>, Failure> {
    if p.is_null() {
        return Ok(None);
    }
    // SAFETY: the caller passes a NUL-terminated string that stays valid during the
    // call (the header's contract).
    let s = unsafe { CStr::from_ptr(p) };
    s.to_str()
        .map(Some)
        .map_err(|_| Failure::invalid(format!("{what} is not UTF-8")))
}

/// The `count` values at `p` (NULL allowed when `count` is 0).
pub(crate) fn c_slice<'a, T>(p: *const T, count: usize, what: &str) -> Result<&'a [T], Failure> {
    if count == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Failure::invalid(format!(
            "{what} is NULL but its count is {count}"
        )));
    }
    // SAFETY: the caller passes `count` valid values at `p`, valid during the call (the
    // header's contract); NULL is refused above.
    Ok(unsafe { std::slice::from_raw_parts(p, count) })
}

/// The TF of one `tfs` entry.
pub(crate) fn tf_arg(text: &str) -> TfSpec {
    let t = text.trim_start();
    if t.starts_with('{') || t.starts_with('[') {
        TfSpec::Json(text.to_string())
    } else {
        TfSpec::Arg(text.to_string())
    }
}

/// The load options as [`Options`] (`None`: the defaults).
pub(crate) fn load_options(o: Option<&MdwtLoadOptions>) -> Result<Options, Failure> {
    let mut options = Options::with_naming(Naming::Fields);
    let Some(o) = o else {
        return Ok(options);
    };
    if o.dims != [0; 3] {
        options.dims = Some(UVec3::from_array(o.dims));
    }
    options.scalar_type = scalar_type(o.scalar_type, "scalar_type")?;
    if o.spacing != [0.0; 3] {
        options.spacing = Some(Vec3::from_array(o.spacing));
    }
    if o.macrocell != 0 {
        options.macrocell = Some(o.macrocell);
    }
    let tfs = c_slice(o.tfs, o.tf_count, "tfs")?;
    for (i, &p) in tfs.iter().enumerate() {
        let text = c_str(p, &format!("tfs[{i}]"))?
            .ok_or_else(|| Failure::invalid(format!("tfs[{i}] is NULL")))?;
        options.tfs.push(tf_arg(text));
    }
    Ok(options)
}

/// Applies the render settings to `options` (the load options of the scene).
pub(crate) fn apply_settings(options: &mut Options, s: &MdwtSettings) -> Result<(), Failure> {
    let naming = Naming::Fields;
    options.width = (s.width != 0).then_some(s.width);
    options.height = (s.height != 0).then_some(s.height);
    if s.spp == 0 {
        return Err(Failure::input("spp: must be at least 1"));
    }
    options.spp = s.spp;
    if let Some(m) = c_str(s.method, "method")? {
        options.method = mdwt_setup::parse_method(m, naming)?;
    }
    options.seed = s.seed;
    options.camera = (s.has_camera != 0).then(|| s.camera.camera());
    options.lights = c_slice(s.lights, s.light_count, "lights")?
        .iter()
        .map(MdwtLight::light)
        .collect();
    options.ambient = (s.has_ambient != 0).then_some(s.ambient);
    options.background = (s.has_background != 0).then(|| Vec3::from_array(s.background));
    options.exposure = exposure(s.exposure_mode, s.exposure)?;
    options.unit_distance = (s.unit_distance != 0.0).then_some(s.unit_distance);
    options.step = (s.step != 0.0).then_some(s.step);
    options.shadows = s.shadows != 0;
    if let Some(e) = c_str(s.shadow_estimator, "shadow_estimator")? {
        options.shadow_estimator = mdwt_setup::parse_shadow_estimator(e, naming)?;
    }
    options.gradient_shading = s.gradient_shading != 0;
    options.threads = (s.threads != 0).then_some(s.threads as usize);
    Ok(())
}

/// The exposure of an `exposure_mode` and `exposure` pair.
pub(crate) fn exposure(mode: u32, ev: f32) -> Result<Option<Exposure>, Failure> {
    let e = match mode {
        0 => return Ok(None),
        1 => Exposure::Ev(ev),
        2 => Exposure::Auto,
        other => {
            return Err(Failure::invalid(format!(
                "exposure_mode: {other} is not an MdwtExposureMode"
            )));
        }
    };
    e.validate()
        .map_err(|e| Failure::input(format!("exposure: {e}")))?;
    Ok(Some(e))
}
