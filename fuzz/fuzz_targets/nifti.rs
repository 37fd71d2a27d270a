//! NIfTI-1 and NIfTI-2 files (`mdwt_io::nifti`): `.nii`, `.nii.gz`, and the `.hdr` of an
//! `.hdr`/`.img` pair. Input: the file's bytes, loaded as `fuzz.nii` of the fixture
//! directory; when the header says it is one of a pair (`ni1`, `ni2`), the bytes after
//! the header are written as the `fuzz.img` beside it, so the fuzzer controls those too
//! (a gzipped pair header gets an empty one).
//!
//! Checks: [`mdwt_fuzz::load_both`] (memory and file agree; the file is consistent and
//! renders); the channels have the header's grid (`dim[1..=3]`), and there are as many
//! as its other dimensions and the datatype's components make.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mdwt_fuzz::Reader;
use std::io::Read;

const NIFTI: Reader = Reader {
    from_bytes: mdwt_io::nifti::load_from_bytes,
    from_path: mdwt_io::nifti::load,
};

/// The header as the reader sees it: the start of the gzip stream or of the file.
fn header(input: &[u8]) -> Vec<u8> {
    if input.starts_with(&[0x1f, 0x8b]) {
        let mut b = Vec::new();
        let _ = flate2::read::MultiGzDecoder::new(input)
            .take(540)
            .read_to_end(&mut b);
        b
    } else {
        input[..input.len().min(540)].to_vec()
    }
}

/// `dim[0..8]` and the bytes per voxel's components of a header that parses far enough.
fn dims_of(h: &[u8]) -> Option<([i64; 8], usize)> {
    let le = |n: i32| h.get(..4) == Some(&n.to_le_bytes()[..]);
    let be = |n: i32| h.get(..4) == Some(&n.to_be_bytes()[..]);
    let big = !(le(348) || le(540));
    let v2 = le(540) || be(540);
    let int = |at: usize, n: usize| -> Option<i64> {
        let mut b = h.get(at..at + n)?.to_vec();
        if big {
            b.reverse();
        }
        b.resize(8, if b[n - 1] & 0x80 != 0 { 0xff } else { 0 });
        Some(i64::from_le_bytes(b.try_into().ok()?))
    };
    let (dim_at, dim_size, type_at) = if v2 { (16, 8, 12) } else { (40, 2, 70) };
    let dim: [i64; 8] = std::array::from_fn(|i| int(dim_at + dim_size * i, dim_size).unwrap_or(0));
    let comps = match int(type_at, 2)? {
        128 => 3,
        2304 => 4,
        _ => 1,
    };
    Some((dim, comps))
}

fuzz_target!(|input: &[u8]| {
    let dir = mdwt_fuzz::fixture_dir();
    let h = header(input);
    let header_len = match (h.get(344..348), h.get(4..8)) {
        (Some(b"ni1\0"), _) => Some(348),
        (_, Some(b"ni2\0")) => Some(540),
        _ => None,
    };
    if let Some(n) = header_len {
        // (A gzipped pair header gets an empty `.img`: each input's outcome must not
        // depend on the inputs before it.)
        let img = match input.starts_with(&[0x1f, 0x8b]) {
            true => &[][..],
            false => input.get(n..).unwrap_or(&[]),
        };
        let _ = std::fs::write(dir.join("fuzz.img"), img);
    }
    let Ok(file) = mdwt_fuzz::load_both(&NIFTI, "fuzz.nii", input) else {
        return;
    };
    let Some((dim, comps)) = dims_of(&h) else {
        panic!("a file that loads has a header");
    };
    let nd = dim[0] as usize;
    let d = |i: usize| if i <= nd { dim[i] as u32 } else { 1 };
    let grid = glam::UVec3::new(d(1), d(2), d(3));
    let volumes: i64 = (4..=nd).map(|i| dim[i]).product();
    assert_eq!(file.channels.len() as i64, volumes * comps as i64);
    for c in &file.channels {
        assert_eq!(c.channel.dims(), grid, "the header's grid");
    }
});
