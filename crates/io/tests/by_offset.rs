//! Volume files read by offset (`open_volume_file`, `FileRows`) give exactly the values
//! of the whole-file load, for every format that stores voxels uncompressed at a known
//! offset; lying and truncated headers are errors naming the file.

use glam::UVec3;
use mdwt_io::manifest::{load_volume_path, open_volume_path};
use mdwt_io::raw::{RawOptions, write_raw};
use mdwt_io::volume_file::{
    ChannelLayout, ChannelVoxels, VolumeFileLayout, load_volume_file, open_volume_file,
};
use mdwt_io::{FileRows, IoError};
use mdwt_test_support::formats::{Elem, Nifti, write_nrrd};
use std::path::{Path, PathBuf};

fn rows(c: &ChannelLayout) -> FileRows {
    match &c.voxels {
        ChannelVoxels::Stored { voxels, index } => {
            FileRows::open(voxels.clone(), *index, &c.name).unwrap()
        }
        ChannelVoxels::Loaded(_) => panic!("{} was loaded whole", c.name),
    }
}

/// Opens `path` by offset and checks every channel against the whole-file load: the
/// same names, types, placement, and the same bytes read in one run, row by row and in
/// runs that start inside a row and go on into the next.
fn same_by_offset(path: &Path) -> VolumeFileLayout {
    let whole = load_volume_file(path, &RawOptions::default()).unwrap();
    let open = open_volume_file(path, &RawOptions::default()).unwrap();
    let what = path.display().to_string();
    assert_eq!(open.loaded_whole, None, "{what}");
    assert_eq!(open.format, whole.format, "{what}");
    assert_eq!(open.warnings, whole.warnings, "{what}");
    assert_eq!(open.channels.len(), whole.channels.len(), "{what}");
    for (w, l) in whole.channels.iter().zip(&open.channels) {
        assert_eq!(l.name, w.channel.name(), "{what}");
        assert_eq!(l.dims, w.channel.dims(), "{what}");
        assert_eq!(l.scalar_type, w.channel.data().scalar_type(), "{what}");
        assert_eq!(
            (&l.array, l.component, l.components, &l.stored_type),
            (&w.array, w.component, w.components, &w.stored_type),
            "{what}"
        );
        assert_eq!(l.placement, w.placement, "{what}");
        let r = rows(l);
        assert_eq!((r.dims(), r.scalar_type()), (l.dims, l.scalar_type));
        let expect = w.channel.data().to_le_bytes();
        let mut all = vec![0u8; expect.len()];
        r.read_voxels(0, 0, 0, &mut all).unwrap();
        assert!(all == *expect, "{what}: channel {} read in one run", l.name);
        let d = l.dims;
        let size = l.scalar_type.size();
        let at = |x: u32, y: u32, z: u32| {
            (x as usize + d.x as usize * (y as usize + d.y as usize * z as usize)) * size
        };
        for z in 0..d.z {
            for y in 0..d.y {
                let mut row = vec![0u8; d.x as usize * size];
                r.read_voxels(0, y, z, &mut row).unwrap();
                assert!(
                    row == expect[at(0, y, z)..at(0, y, z) + row.len()],
                    "{what}"
                );
            }
        }
        let total = d.as_u64vec3().element_product() as usize;
        for (x0, y, z, n) in [
            (d.x / 2, 0, 0, d.x as usize + 3),
            (d.x - 1, d.y - 1, d.z / 2, 1),
            (
                1.min(d.x - 1),
                d.y / 2,
                d.z - 1,
                d.x as usize - 1.min(d.x as usize - 1),
            ),
        ] {
            let start = at(x0, y, z) / size;
            let n = n.min(total - start).max(1);
            let mut run = vec![0u8; n * size];
            r.read_voxels(x0, y, z, &mut run).unwrap();
            assert!(
                run == expect[start * size..(start + n) * size],
                "{what}: run"
            );
        }
        // Past the grid: an error naming the data file.
        let mut two = vec![0u8; 2 * size];
        let e = r
            .read_voxels(d.x - 1, d.y - 1, d.z - 1, &mut two)
            .unwrap_err()
            .to_string();
        assert!(e.contains(&r.path().display().to_string()), "{e}");
    }
    open
}

#[test]
fn nifti_of_every_type_version_and_byte_order_reads_by_offset_as_whole() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [5i64, 4, 3];
    for version in [1u8, 2] {
        for big in [false, true] {
            for elem in Elem::ALL {
                let mut h = Nifti::new(&dims, elem);
                h.version = version;
                h.big = big;
                h.vox_offset = if version == 1 { 352 } else { 544 };
                let name = format!("v{version}_{}_{elem:?}.nii", if big { "be" } else { "le" });
                let p = h.write(dir.path(), &name, &elem.values(60, big));
                same_by_offset(&p);
            }
        }
    }
}

#[test]
fn scaled_4d_rgb_unaligned_and_paired_nifti_read_by_offset_as_whole() {
    let dir = tempfile::tempdir().unwrap();
    // Scaled: 8/16-bit integers and float32 become float32, the rest float64.
    for (elem, big) in [
        (Elem::U8, false),
        (Elem::I16, true),
        (Elem::F32, false),
        (Elem::I32, true),
        (Elem::U64, false),
        (Elem::F64, true),
    ] {
        let mut h = Nifti::new(&[6, 5, 4], elem);
        h.big = big;
        h.scale = (0.37, -12.5);
        let p = h.write(
            dir.path(),
            &format!("scaled_{elem:?}.nii"),
            &elem.values(120, big),
        );
        let open = same_by_offset(&p);
        assert!(open.channels[0].stored_type.is_some());
    }
    // 4-D: every volume a channel, one after another; 5-D flattened.
    let h = Nifti::new(&[7, 3, 2, 3], Elem::U16);
    let p = h.write(
        dir.path(),
        "four.nii",
        &Elem::U16.values(7 * 3 * 2 * 3, false),
    );
    assert_eq!(same_by_offset(&p).channels.len(), 3);
    let mut h = Nifti::new(&[4, 3, 2, 2, 2], Elem::F32);
    h.big = true;
    let p = h.write(
        dir.path(),
        "five.nii",
        &Elem::F32.values(4 * 3 * 2 * 4, true),
    );
    assert_eq!(same_by_offset(&p).channels.len(), 4);
    // RGB24: three interleaved uint8 channels, more than one conversion chunk (64 KiB).
    let mut h = Nifti::new(&[61, 40, 19], Elem::U8);
    h.datatype = 128;
    h.bitpix = 24;
    let p = h.write(
        dir.path(),
        "rgb.nii",
        &Elem::U8.values(61 * 40 * 19 * 3, false),
    );
    assert_eq!(same_by_offset(&p).channels.len(), 3);
    // An offset that does not align the voxels (extensions of odd length).
    let mut h = Nifti::new(&[5, 4, 3], Elem::F64);
    h.vox_offset = 357;
    let p = h.write(dir.path(), "odd.nii", &Elem::F64.values(60, false));
    same_by_offset(&p);
    // A .hdr/.img pair, voxels 16 bytes into the .img, big-endian, NIfTI-2 too.
    for version in [1u8, 2] {
        let mut h = Nifti::new(&[5, 4, 3], Elem::I16);
        h.version = version;
        h.pair = true;
        h.big = true;
        h.vox_offset = 16;
        let p = h.write(
            dir.path(),
            &format!("pair{version}.hdr"),
            &Elem::I16.values(60, true),
        );
        let open = same_by_offset(&p);
        let ChannelVoxels::Stored { voxels, .. } = &open.channels[0].voxels else {
            unreachable!()
        };
        assert_eq!(voxels.data_path, p.with_extension("img"));
    }
}

fn nrrd_fields(elem: Elem, sizes: &str, dimension: usize, big: bool) -> Vec<String> {
    vec![
        format!("type: {}", elem.nrrd_name()),
        format!("dimension: {dimension}"),
        format!("sizes: {sizes}"),
        format!("endian: {}", if big { "big" } else { "little" }),
        "encoding: raw".into(),
        "space: left-posterior-superior".into(),
    ]
}

#[test]
fn raw_nrrd_attached_detached_skipped_and_with_channels_reads_by_offset_as_whole() {
    let dir = tempfile::tempdir().unwrap();
    for big in [false, true] {
        for elem in Elem::ALL {
            let mut f = nrrd_fields(elem, "5 4 3", 3, big);
            f.push("space directions: (0,1.5,0) (-2,0,0) (0,0,0.5)".into());
            f.push("space origin: (1,2,3)".into());
            let name = format!("{elem:?}_{big}.nrrd");
            let p = write_nrrd(dir.path(), &name, &f, Some(&elem.values(60, big)));
            same_by_offset(&p);
        }
    }
    // Detached, after 2 lines and 7 bytes; at the end of its file (-1); a 2-D image.
    let mut data = b"line one\nline two\n1234567".to_vec();
    data.extend(Elem::I32.values(60, true));
    std::fs::write(dir.path().join("d.raw"), &data).unwrap();
    let mut f = nrrd_fields(Elem::I32, "5 4 3", 3, true);
    f.extend([
        "line skip: 2".into(),
        "byte skip: 7".into(),
        "data file: d.raw".into(),
    ]);
    let p = write_nrrd(dir.path(), "skips.nhdr", &f, None);
    same_by_offset(&p);
    let mut f = nrrd_fields(Elem::I32, "5 4 3", 3, true);
    f.extend(["byte skip: -1".into(), "data file: ./d.raw".into()]);
    let p = write_nrrd(dir.path(), "end.nhdr", &f, None);
    same_by_offset(&p);
    let mut f = nrrd_fields(Elem::U16, "9 7", 2, false);
    f.push("spacings: 0.5 2".into());
    let p = write_nrrd(
        dir.path(),
        "flat.nrrd",
        &f,
        Some(&Elem::U16.values(63, false)),
    );
    assert_eq!(same_by_offset(&p).channels[0].dims, UVec3::new(9, 7, 1));
    // Channels first (interleaved, as Teem writes vectors) and last (planar).
    let mut f = nrrd_fields(Elem::F32, "3 6 5 4", 4, true);
    f.push("kinds: vector domain domain domain".into());
    let p = write_nrrd(
        dir.path(),
        "first.nrrd",
        &f,
        Some(&Elem::F32.values(360, true)),
    );
    assert_eq!(same_by_offset(&p).channels.len(), 3);
    let mut f = nrrd_fields(Elem::I64, "6 5 4 2", 4, false);
    f.push("kinds: domain domain domain list".into());
    let p = write_nrrd(
        dir.path(),
        "last.nrrd",
        &f,
        Some(&Elem::I64.values(240, false)),
    );
    assert_eq!(same_by_offset(&p).channels.len(), 2);
    // Trailing bytes: the same warning both ways.
    let mut payload = Elem::U8.values(60, false);
    payload.extend_from_slice(b"xyz");
    let f = nrrd_fields(Elem::U8, "5 4 3", 3, false);
    let p = write_nrrd(dir.path(), "trail.nrrd", &f, Some(&payload));
    assert_eq!(same_by_offset(&p).warnings.len(), 1);
}

/// The fixtures of the format tests: every uncompressed NIfTI and raw NRRD reads by
/// offset as whole; compressed and text ones are loaded whole, saying why.
#[test]
fn format_fixtures_read_by_offset_or_say_why_not() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/formats");
    let mut by_offset = 0;
    for sub in ["nifti", "nrrd", "vtk", "tiff"] {
        let Ok(entries) = std::fs::read_dir(root.join(sub)) else {
            continue;
        };
        let mut paths: Vec<PathBuf> = entries.map(|e| e.unwrap().path()).collect();
        paths.sort();
        for p in paths {
            let ext = mdwt_io::volume_file::extension(&p);
            if !mdwt_io::volume_file::is_volume_file_name(&p) || ext == "raw" {
                continue;
            }
            let Ok(whole) = load_volume_file(&p, &RawOptions::default()) else {
                continue;
            };
            let open = open_volume_file(&p, &RawOptions::default()).unwrap();
            let plain = whole.encoding.starts_with("uncompressed")
                || whole.encoding.contains(".hdr/.img")
                || whole.encoding.starts_with("raw")
                || whole.encoding.starts_with("binary, big-endian")
                || whole.encoding.starts_with("appended raw, uncompressed");
            if plain {
                same_by_offset(&p);
                by_offset += 1;
            } else {
                let why = open.loaded_whole.as_deref().unwrap_or_default();
                assert!(!why.is_empty(), "{}: {}", p.display(), whole.encoding);
                assert_eq!(open.channels.len(), whole.channels.len());
            }
        }
    }
    assert!(by_offset >= 17, "{by_offset} fixtures read by offset");
}

#[test]
fn manifests_of_nifti_nrrd_and_raw_channels_open_as_they_load() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut h = Nifti::new(&[6, 5, 4, 2], Elem::I16);
    h.scale = (0.5, 1.0);
    h.write(d, "t1.nii", &Elem::I16.values(240, false));
    let mut f = nrrd_fields(Elem::F32, "6 5 4", 3, true);
    f.push("spacings: 1.5 2 0.75".into());
    write_nrrd(d, "seg.nrrd", &f, Some(&Elem::F32.values(120, true)));
    write_raw(
        &d.join("mask_6x5x4_uint8.raw"),
        &mdwt_core::VoxelData::from(Elem::U8.values(120, false)),
    )
    .unwrap();
    let json = r#"{ "macrocell_size": 4, "channels": [
        { "uri": "t1.nii", "component": 1,
          "transfer_function": { "color": [[0, 1, 0, 0]], "opacity": [[0, 0], [1, 0.5]] } },
        { "uri": "seg.nrrd" },
        { "uri": "t1.nii", "component": 0 },
        { "uri": "mask_6x5x4_uint8.raw" } ] }"#;
    std::fs::write(d.join("volume.json"), json).unwrap();
    let whole = load_volume_path(d).unwrap();
    let open = open_volume_path(d).unwrap();
    assert!(open.loaded_whole.is_empty());
    assert_eq!(open.warnings, whole.warnings);
    assert_eq!(open.macrocell_size, Some(4));
    assert_eq!(open.transfer_functions.len(), 4);
    assert!(open.transfer_functions[0].is_some() && open.transfer_functions[1].is_none());
    let l = &open.layout;
    assert_eq!(l.dims, whole.volume.dims());
    assert_eq!(l.transform, whole.transform);
    assert_eq!(l.placement.spacing, whole.volume.spacing());
    for (c, w) in l.channels.iter().zip(whole.volume.channels()) {
        assert_eq!(c.name, w.name());
        let mut all = vec![0u8; w.data().to_le_bytes().len()];
        rows(c).read_voxels(0, 0, 0, &mut all).unwrap();
        assert!(all == *w.data().to_le_bytes(), "{}", c.name);
    }
    // A gzip NIfTI in a manifest is loaded whole, and named.
    let gz = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/formats/nifti/n1_float32.nii.gz");
    std::fs::copy(&gz, d.join("g.nii.gz")).unwrap();
    std::fs::write(
        d.join("gz.json"),
        r#"{ "channels": [ { "uri": "g.nii.gz" } ] }"#,
    )
    .unwrap();
    let open = open_volume_path(&d.join("gz.json")).unwrap();
    assert_eq!(open.loaded_whole.len(), 1);
    assert!(open.loaded_whole[0].0.ends_with("g.nii.gz"));
    assert!(
        open.loaded_whole[0].1.contains("gzip"),
        "{:?}",
        open.loaded_whole
    );
    assert!(matches!(
        open.layout.channels[0].voxels,
        ChannelVoxels::Loaded(_)
    ));
}

#[test]
fn binary_legacy_vtk_reads_by_offset_as_whole() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = b"# vtk DataFile Version 3.0\ntest\nBINARY\nDATASET STRUCTURED_POINTS\n\
        DIMENSIONS 6 5 4\nSPACING 1 2 0.5\nORIGIN 3 2 1\nPOINT_DATA 120\n\
        SCALARS density float 1\nLOOKUP_TABLE default\n"
        .to_vec();
    b.extend(Elem::F32.values(120, true));
    b.extend(b"\nVECTORS v int\n");
    b.extend(Elem::I32.values(360, true));
    b.extend(b"\nFIELD extra 1\nw 2 120 double\n");
    b.extend(Elem::F64.values(240, true));
    b.extend(b"\nCELL_DATA 60\nSCALARS c unsigned_short 1\n");
    b.extend(Elem::U16.values(60, true));
    b.push(b'\n');
    let p = dir.path().join("b.vtk");
    std::fs::write(&p, &b).unwrap();
    assert_eq!(same_by_offset(&p).channels.len(), 7);
    // Cut inside the last array: an error naming the file.
    std::fs::write(&p, &b[..b.len() - 10]).unwrap();
    open_err(&p);
    // ASCII: loaded whole, saying why.
    let p = dir.path().join("a.vtk");
    std::fs::write(
        &p,
        "# vtk DataFile Version 3.0\nt\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 2 1 1\n\
         POINT_DATA 2\nSCALARS s float\nLOOKUP_TABLE default\n1 2\n",
    )
    .unwrap();
    let open = open_volume_file(&p, &RawOptions::default()).unwrap();
    assert!(open.loaded_whole.unwrap().contains("ASCII"));
}

/// A `.vti` with appended raw arrays: point data of three types and component
/// counts, cell data, either byte order, 32- or 64-bit headers.
fn vti(big: bool, header64: bool, arrays: &[(&str, &str, Elem, usize, bool)]) -> Vec<u8> {
    let (points, cells) = (6 * 5 * 4, 5 * 4 * 3);
    let mut xml = format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"{}\" header_type=\"{}\">\n\
         <ImageData WholeExtent=\"0 5 0 4 0 3\" Origin=\"3 2 1\" Spacing=\"1 2 0.5\">\n<Piece Extent=\"0 5 0 4 0 3\">\n",
        if big { "BigEndian" } else { "LittleEndian" },
        if header64 { "UInt64" } else { "UInt32" }
    );
    let mut payload = Vec::new();
    for section in ["PointData", "CellData"] {
        xml += &format!("<{section}>\n");
        for (name, ty, elem, comps, cell) in arrays {
            if *cell != (section == "CellData") {
                continue;
            }
            let n = comps * if *cell { cells } else { points };
            xml += &format!(
                "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"appended\" offset=\"{}\"/>\n",
                payload.len()
            );
            let values = elem.values(n, big);
            let len = values.len() as u64;
            let mut head = if header64 {
                len.to_le_bytes().to_vec()
            } else {
                (len as u32).to_le_bytes().to_vec()
            };
            if big {
                head.reverse();
            }
            payload.extend(head);
            payload.extend(values);
        }
        xml += &format!("</{section}>\n");
    }
    xml += "</Piece>\n</ImageData>\n<AppendedData encoding=\"raw\">\n   _";
    let mut b = xml.into_bytes();
    b.extend(payload);
    b.extend(b"\n</AppendedData>\n</VTKFile>\n");
    b
}

#[test]
fn appended_raw_vtk_xml_reads_by_offset_as_whole() {
    let dir = tempfile::tempdir().unwrap();
    let arrays = [
        ("density", "Float32", Elem::F32, 1, false),
        ("v", "Int32", Elem::I32, 3, false),
        ("w", "Float64", Elem::F64, 2, false),
        ("c", "UInt16", Elem::U16, 1, true),
    ];
    for (big, header64) in [(false, false), (true, true), (true, false)] {
        let b = vti(big, header64, &arrays);
        let p = dir.path().join(format!("a{big}{header64}.vti"));
        std::fs::write(&p, &b).unwrap();
        assert_eq!(same_by_offset(&p).channels.len(), 7);
        // Cut inside the last array: an error naming the file.
        let cut = b.len() - 40;
        std::fs::write(&p, &b[..cut]).unwrap();
        assert!(open_err(&p).contains("truncated"), "{}", open_err(&p));
    }
    // An array's header that lies about its size: an error, as for a whole load.
    let mut b = vti(false, false, &arrays[..1]);
    let head = b.windows(4).position(|w| w == b"   _").expect("header") + 4;
    b[head..head + 4].copy_from_slice(&127u32.to_le_bytes());
    let p = dir.path().join("lie.vti");
    std::fs::write(&p, &b).unwrap();
    assert!(open_err(&p).contains("holds 127 bytes"), "{}", open_err(&p));
    // Inline arrays: loaded whole, saying why.
    let p = dir.path().join("ascii.vti");
    std::fs::write(
        &p,
        "<VTKFile type=\"ImageData\"><ImageData WholeExtent=\"0 1 0 0 0 0\"><Piece Extent=\"0 1 0 0 0 0\">\
         <PointData><DataArray type=\"Float32\" Name=\"s\" format=\"ascii\">1 2</DataArray></PointData>\
         </Piece></ImageData></VTKFile>",
    )
    .unwrap();
    let open = open_volume_file(&p, &RawOptions::default()).unwrap();
    let why = open.loaded_whole.unwrap();
    assert!(
        why.contains("ascii") && why.contains("appended raw"),
        "{why}"
    );
}

fn open_err(p: &Path) -> String {
    let e = open_volume_file(p, &RawOptions::default()).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains(&*p.file_name().unwrap().to_string_lossy()),
        "{msg}"
    );
    msg
}

#[test]
fn truncated_and_lying_headers_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // One byte short.
    let h = Nifti::new(&[5, 4, 3], Elem::F32);
    let p = h.write(d, "short.nii", &Elem::F32.values(60, false)[..239]);
    assert!(open_err(&p).contains("truncated"), "{}", open_err(&p));
    // Dimensions no file holds (2^62 voxels, far beyond memory): an error before any
    // allocation, from the same checks as the whole-file load.
    let mut h = Nifti::new(&[1 << 31, 1 << 31, 1], Elem::U8);
    h.version = 2;
    h.vox_offset = 544;
    let p = h.write(d, "huge.nii", &[0u8; 16]);
    open_err(&p);
    let mut h = Nifti::new(&[5, 4, 3], Elem::U8);
    h.bitpix = 16;
    open_err(&h.write(d, "bitpix.nii", &[0u8; 60]));
    let mut h = Nifti::new(&[5, 4, 3], Elem::U8);
    h.vox_offset = 100;
    assert!(open_err(&h.write(d, "inside.nii", &[0u8; 400])).contains("inside"));
    // A pair without its .img, and with a short one.
    let mut h = Nifti::new(&[5, 4, 3], Elem::U8);
    h.pair = true;
    h.vox_offset = 0;
    let p = h.write(d, "lost.hdr", &[0u8; 60]);
    std::fs::remove_file(p.with_extension("img")).unwrap();
    let msg = open_err(&p);
    assert!(msg.contains("lost.img"), "{msg}");
    let p = h.write(d, "cut.hdr", &[0u8; 59]);
    assert!(open_err(&p).contains("cut.img"));
    // NRRD: short attached and detached payloads, a negative byte skip.
    let f = nrrd_fields(Elem::I16, "5 4 3", 3, false);
    open_err(&write_nrrd(d, "short.nrrd", &f, Some(&[0u8; 119])));
    let mut f = nrrd_fields(Elem::I16, "5 4 3", 3, false);
    f.push("data file: missing.raw".into());
    open_err(&write_nrrd(d, "gone.nhdr", &f, None));
    let mut f = nrrd_fields(Elem::I16, "5 4 3", 3, false);
    f.push("byte skip: -3".into());
    open_err(&write_nrrd(d, "skip.nrrd", &f, Some(&[0u8; 120])));
    let mut f = nrrd_fields(Elem::I16, "4294967296 4 3", 3, false);
    f.push("kinds: domain domain domain".into());
    open_err(&write_nrrd(d, "wide.nrrd", &f, Some(&[0u8; 120])));
    // A file cut after it was opened: the rows refuse it, naming it.
    let h = Nifti::new(&[5, 4, 3], Elem::F32);
    let p = h.write(d, "later.nii", &Elem::F32.values(60, false));
    let open = open_volume_file(&p, &RawOptions::default()).unwrap();
    std::fs::write(&p, &std::fs::read(&p).unwrap()[..400]).unwrap();
    let ChannelVoxels::Stored { voxels, .. } = &open.channels[0].voxels else {
        unreachable!()
    };
    let e = FileRows::open(voxels.clone(), 0, "x").unwrap_err();
    assert!(matches!(e, IoError::Invalid { .. }));
    assert!(e.to_string().contains("later.nii"), "{e}");
    assert!(FileRows::open(voxels.clone(), 1, "x").is_err());
}
