//! Raw voxel files (SPEC section 1): little-endian, no header, x fastest, with the
//! layout in the name (`<name>_<X>x<Y>x<Z>_<type>.raw`) or given explicitly.

use crate::decode::Endian;
use crate::error::{IoError, Result};
use crate::source::InputFile;
use glam::{UVec3, Vec3};
use mdwt_core::volume::voxel_count;
use mdwt_core::{Channel, ScalarType, Volume, VolumeError, VoxelData};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Dimensions and voxel type of a raw file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RawLayout {
    /// Voxels along x, y and z.
    pub dims: UVec3,
    /// The stored value type.
    pub scalar_type: ScalarType,
}

/// Layout given by the scene or the command line; each field set here overrides what
/// the file name says.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct RawOptions {
    /// `--dims X,Y,Z`.
    pub dims: Option<UVec3>,
    /// `--type T`.
    pub scalar_type: Option<ScalarType>,
}

/// A file name split as `<name>_<X>x<Y>x<Z>_<type>.raw`, the type not yet checked.
struct NameParts<'a> {
    name: &'a str,
    dims: UVec3,
    type_name: &'a str,
}

fn split_raw_name(path: &Path) -> Option<NameParts<'_>> {
    let file = path.file_name()?.to_str()?;
    let split = file.len().checked_sub(4)?;
    let (stem, ext) = (file.get(..split)?, file.get(split..)?);
    if !ext.eq_ignore_ascii_case(".raw") {
        return None;
    }
    // Splitting from the right lets the name itself contain underscores.
    let (rest, type_name) = stem.rsplit_once('_')?;
    let (name, dims) = rest.rsplit_once('_')?;
    let mut parts = dims.split('x').map(|s| {
        // `u32::from_str` would accept a leading `+`, which no layout carries.
        s.bytes()
            .all(|b| b.is_ascii_digit())
            .then(|| s.parse::<u32>().ok())
            .flatten()
    });
    let dims = UVec3::new(parts.next()??, parts.next()??, parts.next()??);
    if parts.next().is_some() {
        return None;
    }
    Some(NameParts {
        name,
        dims,
        type_name,
    })
}

/// The layout a file name carries, `None` when the name does not follow
/// `<name>_<X>x<Y>x<Z>_<type>.raw` with a SPEC type name (`double64` included).
pub fn parse_raw_name(path: &Path) -> Option<RawLayout> {
    let parts = split_raw_name(path)?;
    Some(RawLayout {
        dims: parts.dims,
        scalar_type: ScalarType::parse(parts.type_name)?,
    })
}

/// The channel name of a raw file: the name before the layout suffix, or the whole
/// file stem when the name carries no layout.
pub fn channel_name(path: &Path) -> String {
    match split_raw_name(path) {
        Some(parts) if !parts.name.is_empty() => parts.name.to_string(),
        _ => path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
    }
}

/// Parses a voxel type name (as `--type` or a scene's `type` gives it), with an error
/// that lists the accepted names; `origin` says where the name came from.
pub fn parse_scalar_type(name: &str, origin: &str) -> Result<ScalarType> {
    ScalarType::parse(name).ok_or_else(|| IoError::UnknownType {
        origin: origin.to_string(),
        name: name.to_string(),
    })
}

/// The layout of `path`: each field of `opts` that is set, else what the name says.
pub fn resolve_layout(path: &Path, opts: &RawOptions) -> Result<RawLayout> {
    let parts = split_raw_name(path);
    let dims = opts.dims.or(parts.as_ref().map(|p| p.dims));
    let scalar_type = match (opts.scalar_type, &parts) {
        (Some(t), _) => Some(t),
        // A name with a layout but a misspelt type deserves the list of types, not the
        // advice to pass --type.
        (None, Some(p)) => Some(parse_scalar_type(p.type_name, &path.display().to_string())?),
        (None, None) => None,
    };
    match (dims, scalar_type) {
        (Some(dims), Some(scalar_type)) => Ok(RawLayout { dims, scalar_type }),
        (dims, _) => Err(IoError::MissingLayout {
            path: path.to_path_buf(),
            missing: match (dims, scalar_type) {
                (None, None) => "dimensions and voxel type",
                (None, Some(_)) => "dimensions",
                _ => "voxel type",
            },
        }),
    }
}

/// Loads one raw file as a channel. The file's length must be exactly what the layout
/// needs; that and the available memory are checked before any voxel is allocated.
pub fn load_raw_channel(path: &Path, opts: &RawOptions) -> Result<Channel> {
    let layout = resolve_layout(path, opts)?;
    load_with_layout(path, layout)
}

fn load_with_layout(path: &Path, layout: RawLayout) -> Result<Channel> {
    load_input(InputFile::open(path)?, layout)
}

/// A raw channel from bytes already in memory (an embedding host's buffer, a fuzzer's
/// input), checked exactly as [`load_raw_channel`] checks a file: `origin` stands for
/// the file name, in messages and for the channel name (the part before the layout
/// suffix, as [`channel_name`] takes it), and `bytes` must be exactly what `layout`
/// needs.
pub fn load_raw_from_slice(bytes: &[u8], layout: RawLayout, origin: &str) -> Result<Channel> {
    load_input(
        InputFile::from_bytes(Path::new(origin), bytes.to_vec()),
        layout,
    )
}

fn load_input(mut file: InputFile, layout: RawLayout) -> Result<Channel> {
    let path = file.path.clone();
    let path = path.as_path();
    let RawLayout { dims, scalar_type } = layout;
    let count = voxel_count(dims).map_err(|source| IoError::BadDims {
        path: path.to_path_buf(),
        source,
    })?;
    // `Vec` cannot hold more than `isize::MAX` bytes.
    let bytes = count
        .checked_mul(scalar_type.size())
        .filter(|&b| isize::try_from(b).is_ok())
        .ok_or_else(|| IoError::Overflow {
            path: path.to_path_buf(),
            dims,
            scalar_type,
        })? as u64;
    if file.len != bytes {
        return Err(IoError::SizeMismatch {
            path: path.to_path_buf(),
            actual: file.len,
            expected: bytes,
            dims,
            scalar_type,
        });
    }
    // A mapping needs no memory up front, but rendering touches every page: a volume
    // larger than the memory available would thrash, so it is refused all the same.
    check_memory(path, bytes, mdwt_core::memory::available())?;
    // Little-endian hosts view the file's pages in place (no copy); others read and
    // swap.
    let data = file
        .planar_channels(scalar_type, Endian::Little, 0, count, 1)?
        .pop()
        .expect("one channel asked for");
    Channel::new(channel_name(path), dims, data).map_err(|source| IoError::Volume {
        origin: path.display().to_string(),
        source,
    })
}

/// Loads raw files as the channels of one volume. Every layout is resolved first, so
/// channels with different dimensions are refused before gigabytes are read.
pub fn load_raw_volume(paths: &[PathBuf], opts: &RawOptions, spacing: Vec3) -> Result<Volume> {
    let layouts = paths
        .iter()
        .map(|p| resolve_layout(p, opts))
        .collect::<Result<Vec<_>>>()?;
    let Some(first) = layouts.first() else {
        return Err(IoError::Volume {
            origin: "raw volume".to_string(),
            source: VolumeError::NoChannels,
        });
    };
    if let Some(i) = layouts.iter().position(|l| l.dims != first.dims) {
        return Err(IoError::ChannelDims {
            path: paths[i].clone(),
            dims: layouts[i].dims,
            first: paths[0].clone(),
            first_dims: first.dims,
        });
    }
    let channels = paths
        .iter()
        .zip(&layouts)
        .map(|(p, &l)| load_with_layout(p, l).map(Arc::new))
        .collect::<Result<Vec<_>>>()?;
    Volume::new(first.dims, spacing, channels).map_err(|source| IoError::Volume {
        origin: paths[0].display().to_string(),
        source,
    })
}

/// Writes voxel values as a little-endian raw file (for fixtures and conversions).
pub fn write_raw(path: &Path, data: &VoxelData) -> Result<()> {
    let mut file = File::create(path).map_err(|e| IoError::file(path, e))?;
    file.write_all(&data.to_le_bytes())
        .and_then(|()| file.sync_all())
        .map_err(|e| IoError::file(path, e))
}

/// Refuses loads larger than the available memory (`available`, from
/// [`mdwt_core::memory::available`]): an absurd size must be an error, not an allocation
/// failure that aborts the process.
pub(crate) fn check_memory(path: &Path, needed: u64, available: Option<u64>) -> Result<()> {
    match available {
        Some(available) if needed > available => Err(IoError::TooLarge {
            path: path.to_path_buf(),
            needed,
            available,
        }),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tempfile::TempDir;

    fn layout(x: u32, y: u32, z: u32, t: ScalarType) -> Option<RawLayout> {
        Some(RawLayout {
            dims: UVec3::new(x, y, z),
            scalar_type: t,
        })
    }

    fn sample_data(t: ScalarType, n: usize) -> VoxelData {
        let k = |i: usize| (i * 37 % 251) as i64 - 100;
        match t {
            ScalarType::U8 => {
                VoxelData::from((0..n).map(|i| (k(i) + 100) as u8).collect::<Vec<_>>())
            }
            ScalarType::I8 => VoxelData::from((0..n).map(|i| k(i) as i8).collect::<Vec<_>>()),
            ScalarType::U16 => VoxelData::from(
                (0..n)
                    .map(|i| (k(i) + 100) as u16 * 257)
                    .collect::<Vec<_>>(),
            ),
            ScalarType::I16 => {
                VoxelData::from((0..n).map(|i| k(i) as i16 * 200).collect::<Vec<_>>())
            }
            ScalarType::U32 => VoxelData::from(
                (0..n)
                    .map(|i| (k(i) + 100) as u32 * 16_000_001)
                    .collect::<Vec<_>>(),
            ),
            ScalarType::I32 => {
                VoxelData::from((0..n).map(|i| k(i) as i32 * 10_000_001).collect::<Vec<_>>())
            }
            ScalarType::F32 => {
                VoxelData::from((0..n).map(|i| k(i) as f32 * 0.37).collect::<Vec<_>>())
            }
            ScalarType::F64 => {
                VoxelData::from((0..n).map(|i| k(i) as f64 * 1e-300).collect::<Vec<_>>())
            }
        }
    }

    fn touch(dir: &TempDir, name: &str, len: u64) -> PathBuf {
        let p = dir.path().join(name);
        File::create(&p).unwrap().set_len(len).unwrap();
        p
    }

    #[test]
    fn names_carry_layouts() {
        let p = |s: &str| parse_raw_name(Path::new(s));
        assert_eq!(
            p("baryon_512x512x512_float32.raw"),
            layout(512, 512, 512, ScalarType::F32)
        );
        assert_eq!(
            p("/data/dark_matter_density_64x32x16_uint16.raw"),
            layout(64, 32, 16, ScalarType::U16)
        );
        assert_eq!(p("t_1x2x3_double64.raw"), layout(1, 2, 3, ScalarType::F64));
        assert_eq!(p("t_1x2x3_float64.RAW"), layout(1, 2, 3, ScalarType::F64));
        assert_eq!(p("_1x2x3_int8.raw"), layout(1, 2, 3, ScalarType::I8));
        for bad in [
            "baryon.raw",
            "baryon_512x512_float32.raw",
            "baryon_512x512x512x2_float32.raw",
            "baryon_512x512x+512_float32.raw",
            "baryon_512x512x99999999999_float32.raw",
            "baryon_512x512x512_float16.raw",
            "baryon_512x512x512_float32.bin",
            "baryon_512x512x512_float32",
            "512x512x512_float32.raw",
            ".raw",
        ] {
            assert_eq!(p(bad), None, "{bad}");
        }
        assert_eq!(
            channel_name(Path::new("a/dark_matter_4x4x4_uint8.raw")),
            "dark_matter"
        );
        assert_eq!(channel_name(Path::new("a/brain.raw")), "brain");
        assert_eq!(channel_name(Path::new("_4x4x4_uint8.raw")), "_4x4x4_uint8");
    }

    #[test]
    fn rows_are_read_by_offset() {
        let dir = TempDir::new().unwrap();
        for t in [ScalarType::U8, ScalarType::I16, ScalarType::F64] {
            let data = sample_data(t, 5 * 3 * 4);
            let path = dir.path().join(format!("v_5x3x4_{}.raw", t.name()));
            write_raw(&path, &data).unwrap();
            let rows = crate::rows::FileRows::raw(&path, &RawOptions::default()).unwrap();
            assert_eq!(rows.name(), "v");
            let bytes = data.to_le_bytes();
            let size = t.size();
            let mut out = vec![0u8; 3 * size];
            rows.read_voxels(2, 1, 3, &mut out).unwrap();
            let at = (2 + 5 * (1 + 3 * 3)) * size;
            assert_eq!(out, bytes[at..at + 3 * size], "{t}");
            // A run into the next row.
            let mut run = vec![0u8; 7 * size];
            rows.read_voxels(4, 0, 1, &mut run).unwrap();
            let at = (4 + 5 * 3) * size;
            assert_eq!(run, bytes[at..at + 7 * size], "{t}");
            // Past the grid's end, or outside it: an error naming the file.
            let e = rows.read_voxels(3, 2, 3, &mut out).unwrap_err().to_string();
            assert!(e.contains("v_5x3x4"), "{e}");
            assert!(rows.read_voxels(0, 0, 4, &mut out).is_err());
        }
        // A file whose length is not the layout's.
        let path = dir.path().join("w_4x4x4_uint8.raw");
        std::fs::write(&path, [0u8; 63]).unwrap();
        assert!(matches!(
            crate::rows::FileRows::raw(&path, &RawOptions::default()),
            Err(IoError::SizeMismatch { .. })
        ));
    }

    #[test]
    fn every_type_round_trips() {
        let dir = TempDir::new().unwrap();
        for t in ScalarType::ALL {
            let data = sample_data(t, 3 * 2 * 4);
            let path = dir.path().join(format!("vol_ume_3x2x4_{}.raw", t.name()));
            write_raw(&path, &data).unwrap();
            assert_eq!(
                std::fs::metadata(&path).unwrap().len(),
                24 * t.size() as u64
            );
            let c = load_raw_channel(&path, &RawOptions::default()).unwrap();
            assert_eq!(c.name(), "vol_ume");
            assert_eq!(c.dims(), UVec3::new(3, 2, 4));
            assert_eq!(c.data(), &data, "{t}");
            assert_eq!(c.non_finite(), 0);
        }
    }

    #[test]
    fn bytes_are_little_endian_x_fastest() {
        let dir = TempDir::new().unwrap();
        let path = dir.path().join("le_2x1x1_uint16.raw");
        std::fs::write(&path, [0x01, 0x02, 0x03, 0x04]).unwrap();
        let c = load_raw_channel(&path, &RawOptions::default()).unwrap();
        assert_eq!(c.data(), &VoxelData::from(vec![0x0201u16, 0x0403]));
    }

    #[test]
    fn slices_load_like_files() {
        let dir = TempDir::new().unwrap();
        for t in ScalarType::ALL {
            let data = sample_data(t, 6);
            let name = format!("s_3x2x1_{}.raw", t.name());
            let path = dir.path().join(&name);
            write_raw(&path, &data).unwrap();
            let bytes = std::fs::read(&path).unwrap();
            let layout = parse_raw_name(&path).unwrap();
            let c = load_raw_from_slice(&bytes, layout, &name).unwrap();
            assert_eq!(
                c.data(),
                load_raw_channel(&path, &RawOptions::default())
                    .unwrap()
                    .data()
            );
            assert_eq!((c.name(), c.dims()), ("s", UVec3::new(3, 2, 1)));
            let e = load_raw_from_slice(&bytes[1..], layout, &name).unwrap_err();
            let msg = e.to_string();
            assert!(
                msg.starts_with(&format!("{name}: file is {} bytes", bytes.len() - 1)),
                "{msg}"
            );
        }
        let huge = RawLayout {
            dims: UVec3::splat(u32::MAX),
            scalar_type: ScalarType::U8,
        };
        let e = load_raw_from_slice(&[], huge, "h.raw").unwrap_err();
        assert!(matches!(e, IoError::BadDims { .. }), "{e}");
    }

    #[test]
    fn wrong_sizes_name_the_file_and_both_sizes() {
        let dir = TempDir::new().unwrap();
        let short = touch(&dir, "brain_99x117x95_uint8.raw", 1_100_384);
        let e = load_raw_channel(&short, &RawOptions::default()).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("brain_99x117x95_uint8.raw"), "{msg}");
        assert!(
            msg.ends_with("file is 1100384 bytes but 99x117x95 uint8 needs 1100385"),
            "{msg}"
        );
        let long = touch(&dir, "brain_2x2x2_float32.raw", 33);
        let msg = load_raw_channel(&long, &RawOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("file is 33 bytes but 2x2x2 float32 needs 32"),
            "{msg}"
        );
    }

    #[test]
    fn explicit_layout_overrides_the_name() {
        let dir = TempDir::new().unwrap();
        let path = dir.path().join("x_2x2x2_uint8.raw");
        write_raw(&path, &VoxelData::from((0..8).collect::<Vec<u16>>())).unwrap();
        // The name is wrong about the type: the override fixes it.
        let opts = RawOptions {
            dims: None,
            scalar_type: Some(ScalarType::U16),
        };
        let c = load_raw_channel(&path, &opts).unwrap();
        assert_eq!(c.data(), &VoxelData::from((0..8).collect::<Vec<u16>>()));
        // A wrong dims override is a size error that shows the override.
        let opts = RawOptions {
            dims: Some(UVec3::new(3, 3, 3)),
            scalar_type: None,
        };
        let msg = load_raw_channel(&path, &opts).unwrap_err().to_string();
        assert!(
            msg.contains("file is 16 bytes but 3x3x3 uint8 needs 27"),
            "{msg}"
        );
        let opts = RawOptions {
            dims: Some(UVec3::new(4, 2, 1)),
            scalar_type: Some(ScalarType::U16),
        };
        assert_eq!(
            load_raw_channel(&path, &opts).unwrap().dims(),
            UVec3::new(4, 2, 1)
        );
    }

    #[test]
    fn missing_layout_and_unknown_types_are_explained() {
        let dir = TempDir::new().unwrap();
        let plain = touch(&dir, "plain.raw", 8);
        let msg = load_raw_channel(&plain, &RawOptions::default())
            .unwrap_err()
            .to_string();
        assert!(msg.contains("plain.raw") && msg.contains("--dims"), "{msg}");
        assert!(msg.contains("dimensions and voxel type"), "{msg}");
        let opts = RawOptions {
            dims: Some(UVec3::new(2, 2, 2)),
            scalar_type: None,
        };
        let msg = load_raw_channel(&plain, &opts).unwrap_err().to_string();
        assert!(
            msg.contains("no voxel type") && msg.contains("--type"),
            "{msg}"
        );
        assert!(
            load_raw_channel(
                &plain,
                &RawOptions {
                    scalar_type: Some(ScalarType::U8),
                    ..opts
                }
            )
            .is_ok()
        );

        let typo = touch(&dir, "v_2x2x2_flaot32.raw", 32);
        let e = load_raw_channel(&typo, &RawOptions::default()).unwrap_err();
        assert!(matches!(e, IoError::UnknownType { .. }), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("v_2x2x2_flaot32.raw") && msg.contains("`flaot32`"),
            "{msg}"
        );
        assert!(msg.contains("float32") && msg.contains("double64"), "{msg}");

        let msg = parse_scalar_type("uint12", "--type")
            .unwrap_err()
            .to_string();
        assert!(
            msg.starts_with("--type: unknown voxel type `uint12` (accepted: uint8"),
            "{msg}"
        );
        assert_eq!(
            parse_scalar_type("double64", "--type").unwrap(),
            ScalarType::F64
        );
    }

    #[test]
    fn missing_files_and_directories_are_errors() {
        let dir = TempDir::new().unwrap();
        let path = dir.path().join("gone_2x2x2_uint8.raw");
        let e = load_raw_channel(&path, &RawOptions::default()).unwrap_err();
        assert!(matches!(&e, IoError::File { source, .. }
            if source.kind() == std::io::ErrorKind::NotFound));
        assert!(e.to_string().contains("gone_2x2x2_uint8.raw"));
        let sub = dir.path().join("d_1x1x1_uint8.raw");
        std::fs::create_dir(&sub).unwrap();
        assert!(matches!(
            load_raw_channel(&sub, &RawOptions::default()),
            Err(IoError::File { .. })
        ));
    }

    #[test]
    fn absurd_dims_fail_before_allocating() {
        let dir = TempDir::new().unwrap();
        let m = u32::MAX;
        let path = touch(&dir, &format!("huge_{m}x{m}x{m}_uint8.raw"), 0);
        let e = load_raw_channel(&path, &RawOptions::default()).unwrap_err();
        assert!(matches!(e, IoError::BadDims { .. }), "{e}");
        assert!(e.to_string().contains("huge_"), "{e}");
        // The voxel count fits but the bytes do not.
        let opts = RawOptions {
            dims: Some(UVec3::new(m, m, 1)),
            scalar_type: Some(ScalarType::F64),
        };
        let e = load_raw_channel(&path, &opts).unwrap_err();
        assert!(matches!(e, IoError::Overflow { .. }), "{e}");
        let opts = RawOptions {
            dims: Some(UVec3::new(0, 4, 4)),
            ..opts
        };
        let e = load_raw_channel(&path, &opts).unwrap_err();
        assert!(matches!(e, IoError::BadDims { .. }), "{e}");
    }

    #[test]
    fn loads_beyond_available_memory_are_refused() {
        let e = check_memory(Path::new("big.raw"), 1 << 40, Some(1 << 30)).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with("big.raw: loading needs 1099511627776 bytes"),
            "{msg}"
        );
        assert!(check_memory(Path::new("x"), 1 << 40, None).is_ok());
        assert!(check_memory(Path::new("x"), 10, Some(10)).is_ok());

        // A sparse 1 TiB file of the right size: loading it must fail on the memory
        // check, not abort on allocation. Skipped where the filesystem refuses.
        let Some(avail) = mdwt_core::memory::available() else {
            return;
        };
        let dir = TempDir::new().unwrap();
        let path = dir.path().join("sparse_16384x16384x4096_uint8.raw");
        let file = File::create(&path).unwrap();
        if avail >= 1 << 40 || file.set_len(1 << 40).is_err() {
            return;
        }
        let e = load_raw_channel(&path, &RawOptions::default()).unwrap_err();
        assert!(matches!(e, IoError::TooLarge { .. }), "{e}");
    }

    #[test]
    fn non_finite_voxels_are_counted() {
        let dir = TempDir::new().unwrap();
        let path = dir.path().join("nan_5x1x1_float32.raw");
        let v = vec![1.0, f32::NAN, 2.0, f32::NEG_INFINITY, f32::INFINITY];
        write_raw(&path, &VoxelData::from(v)).unwrap();
        let c = load_raw_channel(&path, &RawOptions::default()).unwrap();
        assert_eq!(c.non_finite(), 3);
        let r = c.range().unwrap();
        assert_eq!((r.min, r.max), (1.0, 2.0));
    }

    #[test]
    fn volumes_need_matching_channels() {
        let dir = TempDir::new().unwrap();
        let a = dir.path().join("a_2x2x2_uint8.raw");
        let b = dir.path().join("b_2x2x2_float32.raw");
        let c = dir.path().join("c_2x2x3_uint8.raw");
        write_raw(&a, &VoxelData::from(vec![1u8; 8])).unwrap();
        write_raw(&b, &VoxelData::from(vec![0.5f32; 8])).unwrap();
        write_raw(&c, &VoxelData::from(vec![1u8; 12])).unwrap();
        let spacing = Vec3::new(1.0, 2.0, 0.5);
        let v = load_raw_volume(&[a.clone(), b.clone()], &RawOptions::default(), spacing).unwrap();
        assert_eq!(v.num_channels(), 2);
        assert_eq!(v.spacing(), spacing);
        assert_eq!(v.channels()[1].name(), "b");

        let e = load_raw_volume(&[a.clone(), c], &RawOptions::default(), spacing).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!(
                "{}: channel is 2x2x3",
                dir.path().join("c_2x2x3_uint8.raw").display()
            )),
            "{msg}"
        );
        assert!(msg.contains("a_2x2x2_uint8.raw is 2x2x2"), "{msg}");

        let e = load_raw_volume(&[], &RawOptions::default(), spacing).unwrap_err();
        assert!(matches!(
            e,
            IoError::Volume {
                source: VolumeError::NoChannels,
                ..
            }
        ));
        let e = load_raw_volume(&[a], &RawOptions::default(), Vec3::ZERO).unwrap_err();
        assert!(matches!(
            e,
            IoError::Volume {
                source: VolumeError::BadSpacing(_),
                ..
            }
        ));
    }

    mod prop {
        use super::*;
        use proptest::prelude::*;

        fn scalar_type() -> impl Strategy<Value = ScalarType> {
            proptest::sample::select(ScalarType::ALL.to_vec())
        }

        proptest! {
            /// Every layout written as a name parses back; any other file name gives
            /// `None` or a layout, never a panic.
            #[test]
            fn names_round_trip(
                stem in "[a-z_]{0,8}",
                dims in proptest::array::uniform3(1u32..),
                t in scalar_type(),
                junk in "\\PC{0,40}",
            ) {
                let name = format!("{stem}_{}x{}x{}_{}.raw", dims[0], dims[1], dims[2], t.name());
                let layout = RawLayout { dims: UVec3::from_array(dims), scalar_type: t };
                prop_assert_eq!(parse_raw_name(Path::new(&name)), Some(layout));
                let _ = parse_raw_name(Path::new(&junk));
                let _ = channel_name(Path::new(&junk));
            }

            /// Bytes load exactly when they are as many as the layout needs, and then
            /// read back as the same bytes.
            #[test]
            fn slices_load_iff_their_length_fits(
                dims in proptest::array::uniform3(1u32..5),
                t in scalar_type(),
                bytes in proptest::collection::vec(any::<u8>(), 0..600),
            ) {
                let layout = RawLayout { dims: UVec3::from_array(dims), scalar_type: t };
                let needed = (dims[0] * dims[1] * dims[2]) as usize * t.size();
                let bytes = if bytes.len() >= needed && bytes.len() % 2 == 0 {
                    &bytes[..needed]
                } else {
                    &bytes[..]
                };
                let loaded = load_raw_from_slice(bytes, layout, "p_1x1x1_uint8.raw");
                prop_assert_eq!(loaded.is_ok(), bytes.len() == needed);
                if let Ok(c) = loaded {
                    let dir = TempDir::new().unwrap();
                    let path = dir.path().join("p.raw");
                    write_raw(&path, c.data()).unwrap();
                    prop_assert_eq!(std::fs::read(&path).unwrap(), bytes);
                }
            }
        }
    }
}
