//! The entry points called as a C host calls them: status codes, the last error, NULL
//! pointers, borrowed buffers, live changes, abort, and no panic escaping.

use mdwt::*;
use std::ffi::{CStr, CString, c_char};
use std::ptr::{null, null_mut};

fn last_error() -> String {
    // SAFETY: `mdwt_last_error` returns a valid NUL-terminated string.
    unsafe { CStr::from_ptr(mdwt_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn settings() -> MdwtSettings {
    let mut s = std::mem::MaybeUninit::<MdwtSettings>::uninit();
    assert_eq!(mdwt_settings_default(s.as_mut_ptr()), MdwtStatus::Ok);
    // SAFETY: initialised by `mdwt_settings_default`.
    unsafe { s.assume_init() }
}

fn load_options() -> MdwtLoadOptions {
    let mut o = std::mem::MaybeUninit::<MdwtLoadOptions>::uninit();
    assert_eq!(mdwt_load_options_default(o.as_mut_ptr()), MdwtStatus::Ok);
    // SAFETY: initialised by `mdwt_load_options_default`.
    unsafe { o.assume_init() }
}

/// A smooth 8×6×5 `u16` bump, x fastest.
fn bump() -> Vec<u16> {
    let (nx, ny, nz) = (8usize, 6usize, 5usize);
    let mut v = Vec::with_capacity(nx * ny * nz);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let d = |i: usize, n: usize| (i as f32 + 0.5) / n as f32 - 0.5;
                let r2 = d(x, nx).powi(2) + d(y, ny).powi(2) + d(z, nz).powi(2);
                v.push((60000.0 * (-8.0 * r2).exp()) as u16);
            }
        }
    }
    v
}

const DIMS: [u32; 3] = [8, 6, 5];

fn scene_of(data: *const u16, options: Option<&MdwtLoadOptions>) -> (MdwtStatus, *mut MdwtScene) {
    let channel = MdwtChannel {
        data: data.cast(),
        scalar_type: MdwtScalarType::Uint16 as u32,
        name: null(),
    };
    let mut scene = null_mut();
    let s = mdwt_scene_from_channels(
        &channel,
        1,
        DIMS.as_ptr(),
        options.map_or(null(), |o| o as *const _),
        &mut scene,
    );
    (s, scene)
}

fn pixels(r: *const MdwtRenderer) -> Vec<f32> {
    let (mut w, mut h) = (0, 0);
    assert_eq!(mdwt_renderer_size(r, &mut w, &mut h), MdwtStatus::Ok);
    let mut out = vec![0f32; 4 * (w * h) as usize];
    assert_eq!(
        mdwt_renderer_image(r, out.as_mut_ptr(), out.len()),
        MdwtStatus::Ok
    );
    out
}

fn renderer(scene: *const MdwtScene, s: &MdwtSettings) -> *mut MdwtRenderer {
    let mut r = null_mut();
    assert_eq!(
        mdwt_renderer_create(scene, s, &mut r),
        MdwtStatus::Ok,
        "{}",
        last_error()
    );
    r
}

#[test]
fn buffers_render_as_the_same_voxels_in_a_raw_file() {
    let voxels = bump();
    let dir = tempfile::tempdir().unwrap();
    let raw = dir.path().join("bump_8x6x5_uint16.raw");
    let bytes: Vec<u8> = voxels.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(&raw, bytes).unwrap();

    let tf =
        CString::new(r#"{"color": [[0, 1, 0.5, 0], [1, 1, 1, 1]], "opacity": [[0, 0], [1, 1]]}"#)
            .unwrap();
    let tfs = [tf.as_ptr()];
    let mut o = load_options();
    o.spacing = [1.0, 2.0, 1.5];
    o.tfs = tfs.as_ptr();
    o.tf_count = 1;
    let mut s = settings();
    s.width = 24;
    s.spp = 3;
    s.seed = 5;

    let (status, from_buffer) = scene_of(voxels.as_ptr(), Some(&o));
    assert_eq!(status, MdwtStatus::Ok, "{}", last_error());
    let path = CString::new(raw.to_str().unwrap()).unwrap();
    let mut from_file = null_mut();
    assert_eq!(
        mdwt_scene_load(path.as_ptr(), &o, &mut from_file),
        MdwtStatus::Ok
    );

    let a = renderer(from_buffer, &s);
    let b = renderer(from_file, &s);
    // The scene may go before its renderers.
    assert_eq!(mdwt_scene_free(from_buffer), MdwtStatus::Ok);
    assert_eq!(mdwt_scene_free(from_file), MdwtStatus::Ok);
    assert_eq!(mdwt_renderer_render(a), MdwtStatus::Ok);
    assert_eq!(mdwt_renderer_render(b), MdwtStatus::Ok);
    let (pa, pb) = (pixels(a), pixels(b));
    assert!(pa.chunks(4).any(|p| p[3] > 0.0));
    assert_eq!(pa, pb, "the same voxels, the same pixels");
    let mut done = 0;
    assert_eq!(mdwt_renderer_samples_done(a, &mut done), MdwtStatus::Ok);
    assert_eq!(done, 3);

    // A misaligned buffer is copied once, with the same values.
    let mut shifted = vec![0u8; voxels.len() * 2 + 1];
    shifted[1..].copy_from_slice(
        &voxels
            .iter()
            .flat_map(|v| v.to_ne_bytes())
            .collect::<Vec<_>>(),
    );
    let (status, odd) = scene_of(shifted[1..].as_ptr().cast(), Some(&o));
    assert_eq!(status, MdwtStatus::Ok);
    let c = renderer(odd, &s);
    drop(shifted);
    mdwt_renderer_render(c);
    assert_eq!(pixels(c), pa);
    for r in [a, b, c] {
        assert_eq!(mdwt_renderer_free(r), MdwtStatus::Ok);
    }
    mdwt_scene_free(odd);
}

#[test]
fn failures_are_status_codes_with_a_message() {
    let mut scene = std::ptr::dangling_mut::<MdwtScene>();
    let missing = CString::new("no/such/brain.nii.gz").unwrap();
    assert_eq!(
        mdwt_scene_load(missing.as_ptr(), null(), &mut scene),
        MdwtStatus::NotFound
    );
    assert!(scene.is_null(), "*out is NULL on failure");
    assert!(
        last_error().starts_with("no/such/brain.nii.gz: "),
        "{}",
        last_error()
    );

    assert_eq!(
        mdwt_scene_load(null(), null(), &mut scene),
        MdwtStatus::InvalidArgument
    );
    assert_eq!(last_error(), "path is NULL");
    assert_eq!(
        mdwt_settings_default(null_mut()),
        MdwtStatus::InvalidArgument
    );
    assert_eq!(mdwt_renderer_render(null()), MdwtStatus::InvalidArgument);
    assert_eq!(mdwt_renderer_abort(null()), MdwtStatus::InvalidArgument);
    assert_eq!(mdwt_scene_free(null_mut()), MdwtStatus::Ok);
    assert_eq!(mdwt_renderer_free(null_mut()), MdwtStatus::Ok);

    let voxels = bump();
    let mut o = load_options();
    o.spacing = [1.0, -1.0, 1.0];
    assert_eq!(scene_of(voxels.as_ptr(), Some(&o)).0, MdwtStatus::Input);
    assert!(
        last_error().starts_with("spacing: [1, -1, 1] must be positive"),
        "{}",
        last_error()
    );
    let bad_tf = CString::new(r#"{"color": [[0, 3, 0, 0]], "opacity": [[0, 1]]}"#).unwrap();
    let tfs = [bad_tf.as_ptr()];
    let mut o = load_options();
    o.tfs = tfs.as_ptr();
    o.tf_count = 1;
    assert_eq!(scene_of(voxels.as_ptr(), Some(&o)).0, MdwtStatus::Input);
    assert!(last_error().starts_with("tfs[0]: "), "{}", last_error());
    let mut o = load_options();
    o.scalar_type = 99;
    assert_eq!(
        scene_of(voxels.as_ptr(), Some(&o)).0,
        MdwtStatus::InvalidArgument
    );
    assert!(last_error().contains("scalar_type: 99"), "{}", last_error());
    assert_eq!(scene_of(null(), None).0, MdwtStatus::InvalidArgument);

    let (status, scene) = scene_of(voxels.as_ptr(), None);
    assert_eq!(status, MdwtStatus::Ok);
    let mut s = settings();
    let method = CString::new("fastest").unwrap();
    s.method = method.as_ptr();
    let mut r = std::ptr::dangling_mut::<MdwtRenderer>();
    assert_eq!(mdwt_renderer_create(scene, &s, &mut r), MdwtStatus::Input);
    assert!(r.is_null());
    assert!(
        last_error().starts_with("method: unknown method `fastest`"),
        "{}",
        last_error()
    );
    let mut s = settings();
    s.has_camera = 1;
    s.camera.eye = s.camera.target;
    assert_eq!(mdwt_renderer_create(scene, &s, &mut r), MdwtStatus::Input);
    assert!(last_error().starts_with("camera: "), "{}", last_error());
    let mut s = settings();
    s.width = 16384;
    s.height = 16384;
    assert_eq!(mdwt_renderer_create(scene, &s, &mut r), MdwtStatus::Render);
    assert!(last_error().contains("too large"), "{}", last_error());

    let mut s = settings();
    s.width = 8;
    let r = renderer(scene, &s);
    let mut small = [0f32; 3];
    assert_eq!(
        mdwt_renderer_image(r, small.as_mut_ptr(), 3),
        MdwtStatus::InvalidArgument
    );
    assert!(last_error().contains("256"), "{}", last_error());
    assert_eq!(
        mdwt_renderer_set_transfer_function(r, 0, 4, c"viridis".as_ptr()),
        MdwtStatus::Render
    );
    assert!(last_error().contains("no channel 4"), "{}", last_error());
    assert_eq!(
        mdwt_renderer_set_method(r, c"nope".as_ptr()),
        MdwtStatus::Input
    );
    assert_eq!(
        mdwt_renderer_set_exposure(r, 7, 0.0),
        MdwtStatus::InvalidArgument
    );
    mdwt_renderer_free(r);
    mdwt_scene_free(scene);
}

#[test]
fn no_panic_unwinds_into_the_caller() {
    assert_eq!(mdwt_internal_check_panics(), MdwtStatus::Internal);
    assert!(last_error().contains("a bug in mdwt"), "{}", last_error());
    // The last error is per thread.
    std::thread::spawn(|| assert_eq!(last_error(), ""))
        .join()
        .unwrap();
}

#[test]
fn live_changes_and_abort() {
    let voxels = bump();
    let (_, scene) = scene_of(voxels.as_ptr(), None);
    let mut s = settings();
    s.width = 32;
    s.spp = 2;
    let r = renderer(scene, &s);
    assert_eq!(mdwt_renderer_render(r), MdwtStatus::Ok);
    let before = pixels(r);
    assert_eq!(
        mdwt_renderer_set_transfer_function(r, 0, 0, c"magma".as_ptr()),
        MdwtStatus::Ok
    );
    let mut done = 9;
    mdwt_renderer_samples_done(r, &mut done);
    assert_eq!(done, 0, "a change restarts accumulation");
    assert_eq!(mdwt_renderer_render_pass(r, 2), MdwtStatus::Ok);
    assert_ne!(pixels(r), before);
    let camera = MdwtCamera {
        eye: [4.0, 3.0, 30.0],
        target: [4.0, 3.0, 2.5],
        up: [0.0, 1.0, 0.0],
        fovy_degrees: 25.0,
    };
    assert_eq!(mdwt_renderer_set_camera(r, &camera), MdwtStatus::Ok);
    let light = MdwtLight {
        direction: [0.0, 0.0, -1.0],
        intensity: [2.0, 2.0, 2.0],
    };
    assert_eq!(mdwt_renderer_set_lights(r, &light, 1), MdwtStatus::Ok);
    assert_eq!(mdwt_renderer_set_shadows(r, 0), MdwtStatus::Ok);
    assert_eq!(mdwt_renderer_set_ambient(r, 0.3), MdwtStatus::Ok);
    assert_eq!(
        mdwt_renderer_set_background(r, null()),
        MdwtStatus::InvalidArgument
    );
    assert_eq!(
        mdwt_renderer_set_background(r, [0.1f32, 0.1, 0.1].as_ptr()),
        MdwtStatus::Ok
    );
    assert_eq!(
        mdwt_renderer_set_exposure(r, MdwtExposureMode::Fixed as u32, -1.0),
        MdwtStatus::Ok
    );
    assert_eq!(
        mdwt_renderer_set_method(r, c"ndda".as_ptr()),
        MdwtStatus::Ok
    );
    assert_eq!(mdwt_renderer_resize(r, 20, 10), MdwtStatus::Ok);
    assert_eq!(mdwt_renderer_render(r), MdwtStatus::Ok);
    assert_eq!(pixels(r).len(), 20 * 10 * 4);
    assert_eq!(mdwt_renderer_reset(r), MdwtStatus::Ok);

    // Abort from another thread stops a long pass; the renderer goes on afterwards.
    assert_eq!(mdwt_renderer_resize(r, 256, 256), MdwtStatus::Ok);
    let handle = r as usize;
    let aborter = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(100));
        mdwt_renderer_abort(handle as *const MdwtRenderer)
    });
    assert_eq!(mdwt_renderer_render_pass(r, 1_000_000), MdwtStatus::Aborted);
    assert_eq!(aborter.join().unwrap(), MdwtStatus::Ok);
    assert_eq!(mdwt_renderer_render_pass(r, 1), MdwtStatus::Ok);

    let dir = tempfile::tempdir().unwrap();
    let out = CString::new(dir.path().join("x.exr").to_str().unwrap()).unwrap();
    assert_eq!(mdwt_renderer_save(r, out.as_ptr()), MdwtStatus::Ok);
    let bad = CString::new(dir.path().join("x.bmp").to_str().unwrap()).unwrap();
    assert_eq!(mdwt_renderer_save(r, bad.as_ptr()), MdwtStatus::Input);
    mdwt_renderer_free(r);
    mdwt_scene_free(scene);
    let version = unsafe { CStr::from_ptr(mdwt_version() as *const c_char) };
    assert_eq!(version.to_str().unwrap(), env!("CARGO_PKG_VERSION"));
}
