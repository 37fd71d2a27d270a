//! Shared pieces of the fuzz targets in `fuzz_targets/`: a directory of small fixture
//! files that scenes and manifests may refer to, a filter that keeps file references
//! inside it, and the invariants a successful load must satisfy.
//!
//! Each check panics (which libFuzzer reports as a crash, with the input saved under
//! `fuzz/artifacts/<target>/`) when a parser accepted something it must not have, or
//! returned something inconsistent. A new format's target usually needs only
//! [`check_volume`] (or [`check_scene`]) on what its from-bytes loader returns.

use glam::UVec3;
use mdwt_core::tf::BakedTf;
use mdwt_core::{Channel, Scene, TransferFunction, Volume, VoxelData};
use mdwt_io::volume_file::{VolumeFile, volume_from_files};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Raw voxel files in the fixture directory, by name and contents.
fn raw_fixtures() -> [(&'static str, VoxelData); 4] {
    [
        (
            "a_2x2x2_uint8.raw",
            VoxelData::from((0..8).collect::<Vec<u8>>()),
        ),
        (
            "b_2x2x2_float32.raw",
            VoxelData::from(vec![0.0f32, 0.5, 1.0, f32::NAN, 2.0, -1.0, 0.25, 3.0]),
        ),
        (
            "c_3x2x1_uint16.raw",
            VoxelData::from(vec![0u16, 9, 1000, 65535, 7, 7]),
        ),
        ("plain.raw", VoxelData::from((0..8).collect::<Vec<i16>>())),
    ]
}

/// A transfer-function file in the fixture directory.
pub const TF_FIXTURE: &str = r#"{"domain": [0, 7], "opacity_scale": 0.5,
 "color": [[0, 1, 0, 0], [1, 0, 0, 1]], "opacity": [[0, 0], [1, 1]]}"#;

/// A ParaView export in the fixture directory.
pub const PARAVIEW_FIXTURE: &str = r#"[{"Name": "pv", "ColorSpace": "Lab",
 "RGBPoints": [0, 0, 0, 1, 5, 1, 0, 0], "Points": [0, 0, 0.5, 0, 5, 1, 0.3, 0.4]}]"#;

/// The directory of fixture files, made once per process in the system temporary
/// directory: `a_2x2x2_uint8.raw`, `b_2x2x2_float32.raw`, `c_3x2x1_uint16.raw`,
/// `plain.raw` (16 bytes, no layout in the name), `t.json` (native TF), `pv.json`
/// (ParaView export), `tex.png` (2×2 RGBA), `buf.bin` ([`quad_buffer`]) and `d.raw.gz`
/// (the bytes 0 to 7, gzipped: an NRRD's detached gzip data). The format targets add
/// their own input there (`fuzz.nii`, `fuzz.img`, `fuzz.nrrd`, …, see [`load_both`]).
pub fn fixture_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("mdwt-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("fixture directory");
        for (name, data) in raw_fixtures() {
            mdwt_io::write_raw(&dir.join(name), &data).expect("raw fixture");
        }
        std::fs::write(dir.join("t.json"), TF_FIXTURE).expect("TF fixture");
        std::fs::write(dir.join("pv.json"), PARAVIEW_FIXTURE).expect("ParaView fixture");
        std::fs::write(dir.join("tex.png"), png_2x2()).expect("texture fixture");
        std::fs::write(dir.join("buf.bin"), quad_buffer()).expect("buffer fixture");
        std::fs::write(dir.join("d.raw.gz"), gzip(&[0, 1, 2, 3, 4, 5, 6, 7]))
            .expect("gzip fixture");
        dir
    })
}

/// `bytes` as a gzip stream.
pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    use std::io::Write;
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).expect("gzip into memory");
    e.finish().expect("gzip into memory")
}

/// A 2×2 RGBA PNG.
pub fn png_2x2() -> Vec<u8> {
    let rgba = vec![
        255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255, 255, 255, 128,
    ];
    let img = image::RgbaImage::from_raw(2, 2, rgba).expect("2x2 image");
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .expect("PNG encoding");
    out.into_inner()
}

/// The buffer of a unit quad (as `fuzz/make_seeds.py` lays it out): 4 `VEC3` float
/// positions at byte 0, 4 normals at 48, 4 `VEC2` UVs at 96 and 6 `u16` indices at
/// 128; 140 bytes.
pub fn quad_buffer() -> Vec<u8> {
    let floats: [f32; 32] = [
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0, // positions
        0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, // normals
        0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, // UVs
    ];
    let mut b: Vec<u8> = floats.iter().flat_map(|x| x.to_le_bytes()).collect();
    b.extend([0u16, 1, 2, 0, 2, 3].iter().flat_map(|x| x.to_le_bytes()));
    b
}

/// Whether the file references in `text` (a JSON document) can only name files inside
/// the fixture directory: no absolute path (`"/…`), no `..`, no JSON escape (`\/`,
/// `\u002f`) and no percent escape (`%2F`) that could spell one. Inputs that fail are
/// skipped, so the fuzzer never reads `/dev/zero` or the rest of the machine.
pub fn confined(text: &[u8]) -> bool {
    !(text.windows(2).any(|w| w == b"\"/" || w == b"..")
        || text.iter().any(|&b| b == b'\\' || b == b'%'))
}

/// A successfully loaded channel: its voxel count is its dims' product, and its range
/// and non-finite count agree with its data.
pub fn check_channel(c: &Channel) {
    let n = mdwt_core::volume::voxel_count(c.dims()).expect("a loaded channel has valid dims");
    assert_eq!(c.data().len(), n, "voxel count of {}", c.dims());
    assert_eq!(c.data().bytes(), n * c.data().scalar_type().size());
    let non_finite = (0..n).filter(|&i| !c.data().get(i).is_finite()).count() as u64;
    assert_eq!(c.non_finite(), non_finite);
    match c.range() {
        None => assert_eq!(non_finite, n as u64, "a finite voxel but no range"),
        Some(r) => assert!(r.min.is_finite() && r.max.is_finite() && r.min <= r.max),
    }
}

/// A successfully loaded volume: every channel on its grid, positive finite spacing.
pub fn check_volume(v: &Volume) {
    assert!(v.num_channels() > 0);
    assert!(v.spacing().is_finite() && v.spacing().min_element() > 0.0);
    for c in v.channels() {
        assert_eq!(c.dims(), v.dims());
        check_channel(c);
    }
}

/// A TF that a loader returned: it validates and bakes to finite tables whose overall
/// maximum bounds every lookup.
pub fn check_tf(tf: &TransferFunction) {
    tf.validate().expect("a loaded TF validates");
    let baked = BakedTf::new(tf, None, 1.0);
    let max = baked.max_sigma_overall();
    assert!(max.is_finite() && max >= 0.0, "max sigma {max}");
    for k in 0..=16 {
        let f = k as f32 / 16.0;
        let s = baked.sigma(f);
        assert!(
            s.is_finite() && (0.0..=max).contains(&s),
            "sigma({f}) = {s} of {max}"
        );
        assert!(baked.color(f).is_finite());
    }
}

/// A loaded scene: one TF per channel for every instance, each valid; invertible
/// instance transforms; meshes whose triangles index their vertices and whose
/// attributes match their vertex count; textures as large as their size says; and a
/// camera, lights and exposure that the renderer's own checks accept.
pub fn check_scene(scene: &Scene) {
    for inst in &scene.instances {
        check_volume(&inst.volume);
        assert_eq!(
            inst.transfer_functions.len(),
            inst.volume.num_channels(),
            "one TF per channel"
        );
        inst.transfer_functions.iter().for_each(check_tf);
        let det = inst.transform.matrix3.determinant();
        assert!(
            det.is_finite() && det != 0.0,
            "instance transform det {det}"
        );
        assert!(inst.transform.translation.is_finite());
        assert_ne!(inst.macrocell_size, Some(0));
        if let Some(d) = inst.unit_distance {
            assert!(d.is_finite() && d > 0.0, "unit distance {d}");
        }
    }
    for m in &scene.meshes {
        let n = m.positions.len();
        assert!(m.positions.iter().all(|p| p.is_finite()));
        assert!(m.triangles.iter().flatten().all(|&i| (i as usize) < n));
        if let Some(uv) = &m.uvs {
            assert_eq!(uv.len(), n, "one UV per vertex");
        }
        if let Some(normals) = &m.normals {
            assert_eq!(normals.len(), n, "one normal per vertex");
        }
        if let Some(t) = &m.material.texture {
            assert_eq!(t.texels.len() as u64, t.width as u64 * t.height as u64);
        }
    }
    if let Some(c) = &scene.camera {
        c.validate().expect("the loaded camera validates");
    }
    for l in &scene.lights {
        l.validate().expect("a loaded light validates");
    }
    if let Some(e) = &scene.exposure {
        e.validate().expect("the loaded exposure validates");
    }
    if let Some(b) = scene.background {
        assert!(b.is_finite(), "background {b}");
    }
}

/// The little-endian bytes of voxel values, as a raw file holds them.
pub fn voxel_bytes(data: &VoxelData) -> Vec<u8> {
    data.to_le_bytes().into_owned()
}

/// `X,Y,Z` as dims, `None` unless exactly three whole numbers.
pub fn parse_dims(s: &str) -> Option<UVec3> {
    mdwt_cli::value_parsers::parse_dims(s)
        .ok()
        .map(UVec3::from_array)
}

/// Prints what a load gave when `MDWT_FUZZ_VERBOSE` is set (to see what the seeds
/// do: `MDWT_FUZZ_VERBOSE=1 <fuzz binary> corpus/<target>/*`).
pub fn report<T, E: std::fmt::Display>(what: &str, result: &Result<T, E>) {
    static VERBOSE: OnceLock<bool> = OnceLock::new();
    if *VERBOSE.get_or_init(|| std::env::var_os("MDWT_FUZZ_VERBOSE").is_some()) {
        match result {
            Ok(_) => eprintln!("{what}: ok"),
            Err(e) => eprintln!("{what}: error: {e}"),
        }
    }
}

/// A reader of one volume format: its from-bytes entry point and its path version.
pub struct Reader {
    /// `load_from_bytes(path, bytes)`.
    pub from_bytes: fn(&Path, Vec<u8>) -> mdwt_io::Result<VolumeFile>,
    /// `load(path)`.
    pub from_path: fn(&Path) -> mdwt_io::Result<VolumeFile>,
}

/// Loads `input` with `reader` twice: from memory, standing for the file `name` of the
/// fixture directory, and from that very file, written there first (so a header's
/// detached data file, read from beside it, is the same for both). The two must agree
/// exactly, error messages included (but for the file's operating-system errors): the
/// from-bytes entry point is the path version's code. Returns the in-memory result, already held to [`check_volume_file`].
pub fn load_both(reader: &Reader, name: &str, input: &[u8]) -> mdwt_io::Result<VolumeFile> {
    let path = fixture_dir().join(name);
    // A full disk is the machine's problem, not the parser's: then only memory. (An
    // NRRD may name itself as its data file: the file is written before either load.)
    let written = std::fs::write(&path, input).is_ok();
    if !written {
        let _ = std::fs::remove_file(&path);
    }
    let from_bytes = (reader.from_bytes)(&path, input.to_vec());
    report(name, &from_bytes);
    if written {
        let from_file = (reader.from_path)(&path);
        match (&from_bytes, &from_file) {
            (Ok(a), Ok(b)) => assert_same_file(a, b),
            // An operating system error has no counterpart in memory (where the same
            // refusal has its own words); every other message is the same.
            (Err(_), Err(b)) if b.to_string().contains("(os error ") => {}
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
            (a, b) => panic!("bytes gave {a:?} but the file {b:?}"),
        }
    }
    if let Ok(f) = &from_bytes {
        check_volume_file(f);
    }
    from_bytes
}

/// Two loads of the same bytes: the same channels (names, types, dims, voxel bytes,
/// placement), encoding, units and warnings.
fn assert_same_file(a: &VolumeFile, b: &VolumeFile) {
    assert_eq!(a.format, b.format);
    assert_eq!(a.encoding, b.encoding);
    assert_eq!(a.units, b.units);
    assert_eq!(a.warnings, b.warnings);
    assert_eq!(a.channels.len(), b.channels.len());
    for (x, y) in a.channels.iter().zip(&b.channels) {
        assert_eq!(
            (&x.array, x.component, x.components, &x.stored_type),
            (&y.array, y.component, y.components, &y.stored_type)
        );
        assert_eq!(x.placement, y.placement);
        assert_eq!(x.channel.name(), y.channel.name());
        assert_eq!(x.channel.dims(), y.channel.dims());
        // Bytes, not values: NaN voxels compare unequal to themselves.
        assert_eq!(
            x.channel.data().to_le_bytes(),
            y.channel.data().to_le_bytes()
        );
    }
}

/// A loaded volume file: at least one channel, each consistent ([`check_channel`]),
/// with a component index below its count and a placement that is finite, of positive
/// spacing and an invertible transform; every channel on its own is a volume that
/// `mdwt` can render (as `--volume FILE --array NAME` assembles it), and so are all of
/// them where they share a grid.
pub fn check_volume_file(f: &VolumeFile) {
    assert!(!f.channels.is_empty(), "a loaded file has channels");
    for c in &f.channels {
        check_channel(&c.channel);
        assert!(c.components >= 1 && c.component < c.components);
        let p = &c.placement;
        assert!(
            p.spacing.is_finite() && p.spacing.min_element() > 0.0,
            "spacing {}",
            p.spacing
        );
        let t = p.local_to_world();
        let det = t.matrix3.determinant();
        assert!(det.is_finite() && det != 0.0, "transform det {det}");
        assert!(t.translation.is_finite(), "translation {}", t.translation);
        let one = volume_from_files(&[(f, vec![c])], None).expect("one channel is a volume");
        check_volume(&one.volume);
        assert_eq!(one.volume.dims(), c.channel.dims());
    }
    let all = f.select(None, None).expect("every channel is selectable");
    let shared = all
        .iter()
        .all(|c| c.channel.dims() == all[0].channel.dims());
    let joined = volume_from_files(&[(f, all)], None);
    assert_eq!(joined.is_ok(), shared, "{:?}", joined.err());
    if let Ok(v) = joined {
        check_volume(&v.volume);
        assert_eq!(v.volume.num_channels(), f.channels.len());
    }
}
