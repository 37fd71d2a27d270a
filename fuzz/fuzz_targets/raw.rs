//! Raw volume names and loading (`mdwt_io::raw`). Input: a header line, then the voxel
//! bytes. The header is a file name (`<name>_<X>x<Y>x<Z>_<type>.raw`), optionally
//! followed by `|X,Y,Z` (a `--dims` override) and `|type` (a `--type` override).
//!
//! Checks: the name parser and the layout resolution never panic; a channel loads
//! from the slice exactly when the bytes are as many as the layout needs, and then
//! holds those very bytes; loading the same bytes from a file gives the same result.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mdwt_io::raw::{RawOptions, channel_name, resolve_layout};
use mdwt_io::{load_raw_channel, load_raw_from_slice, parse_raw_name, parse_scalar_type};
use std::path::Path;

fuzz_target!(|input: &[u8]| {
    let split = input
        .iter()
        .position(|&b| b == b'\n')
        .unwrap_or(input.len());
    let Ok(header) = std::str::from_utf8(&input[..split]) else {
        return;
    };
    let bytes = input.get(split + 1..).unwrap_or(&[]);
    let mut fields = header.split('|');
    let name = fields.next().unwrap_or("");
    let opts = RawOptions {
        dims: fields.next().and_then(mdwt_fuzz::parse_dims),
        scalar_type: fields
            .next()
            .and_then(|t| parse_scalar_type(t, "--type").ok()),
    };
    let path = Path::new(name);
    let named = parse_raw_name(path);
    let _ = channel_name(path);
    let Ok(layout) = resolve_layout(path, &opts) else {
        // Overrides only override: a name with a layout always resolves.
        assert!(named.is_none(), "{named:?} did not resolve");
        return;
    };
    if opts == RawOptions::default() {
        assert_eq!(Some(layout), named, "the layout is the name's");
    }
    let from_slice = load_raw_from_slice(bytes, layout, name);
    mdwt_fuzz::report("raw", &from_slice);
    let needed = mdwt_core::volume::voxel_count(layout.dims)
        .ok()
        .and_then(|n| n.checked_mul(layout.scalar_type.size()));
    assert_eq!(
        from_slice.is_ok(),
        needed == Some(bytes.len()),
        "{layout:?}"
    );
    if let Ok(c) = &from_slice {
        mdwt_fuzz::check_channel(c);
        assert_eq!(c.dims(), layout.dims);
        assert_eq!(c.data().scalar_type(), layout.scalar_type);
        assert_eq!(
            mdwt_fuzz::voxel_bytes(c.data()),
            bytes,
            "the bytes read back"
        );
    }
    // The file path must agree; only for names that are one plain file name.
    let plain = !name.is_empty() && name.len() <= 200 && !name.contains(['/', '\0']);
    if plain && name != "." && name != ".." {
        let dir = mdwt_fuzz::fixture_dir().join("raw");
        let file = dir.join(name);
        // A full disk is the machine's problem, not the parser's.
        if std::fs::create_dir_all(&dir)
            .and_then(|()| std::fs::write(&file, bytes))
            .is_err()
        {
            return;
        }
        let from_file = load_raw_channel(&file, &opts);
        std::fs::remove_file(&file).unwrap();
        match (&from_slice, &from_file) {
            (Ok(a), Ok(b)) => {
                // Bytes, not values: NaN voxels compare unequal to themselves.
                let bytes = mdwt_fuzz::voxel_bytes;
                assert_eq!(bytes(a.data()), bytes(b.data()));
                assert_eq!(a.name(), b.name());
            }
            (Err(_), Err(_)) => {}
            (a, b) => panic!("slice {a:?} but file {b:?}"),
        }
    }
});
