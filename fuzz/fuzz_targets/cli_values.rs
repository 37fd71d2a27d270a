//! The command line's value parsers (`--camera`, `--eye`/`--spacing`/…, `--light`,
//! `--dims`, `--exposure`; `mdwt_core::Exposure::parse`) and voxel type names.
//! Input: the value text.
//!
//! Checks: no panic; what parses is finite (and an exposure validates); numbers
//! printed back parse to the same values.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mdwt_cli::value_parsers::{parse_camera, parse_dims, parse_exposure, parse_light, parse_vec3};
use mdwt_core::{Exposure, ScalarType};

fn join(v: &[f32]) -> String {
    v.iter().map(f32::to_string).collect::<Vec<_>>().join(",")
}

fuzz_target!(|input: &[u8]| {
    let Ok(s) = std::str::from_utf8(input) else {
        return;
    };
    if let Ok(v) = parse_vec3(s) {
        assert!(v.iter().all(|x| x.is_finite()));
        assert_eq!(parse_vec3(&join(&v)), Ok(v));
    }
    if let Ok(v) = parse_light(s) {
        assert!(v.iter().all(|x| x.is_finite()));
        assert_eq!(parse_light(&join(&v)), Ok(v));
    }
    if let Ok(v) = parse_camera(s) {
        assert!(v.iter().all(|x| x.is_finite()));
        assert_eq!(parse_camera(&join(&v)), Ok(v));
    }
    if let Ok(d) = parse_dims(s) {
        let text = format!("{},{},{}", d[0], d[1], d[2]);
        assert_eq!(parse_dims(&text), Ok(d));
    }
    let e = Exposure::parse(s);
    assert_eq!(parse_exposure(s).ok(), e.clone().ok());
    if let Ok(e) = e {
        e.validate().expect("a parsed exposure validates");
        if let Exposure::Ev(ev) = e {
            assert_eq!(Exposure::parse(&ev.to_string()), Ok(e));
        }
    }
    if let Some(t) = ScalarType::parse(s) {
        assert_eq!(ScalarType::parse(t.name()), Some(t));
    }
});
