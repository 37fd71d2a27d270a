//! The volume manifest (`volume.json`, the `MDWT_volume` object; `mdwt_io::manifest`).
//! Input: the manifest's text, loaded against the fixture directory of
//! [`mdwt_fuzz::fixture_dir`] (small raw files, TF files).
//!
//! Checks: a loaded volume is consistent, has one TF slot per channel, and every TF
//! given validates and bakes; a spec that parses loads the same from a
//! `serde_json::Value` (as a glTF node carries it).
#![no_main]

use libfuzzer_sys::fuzz_target;
use mdwt_io::manifest::{
    ChannelCache, VolumeSpec, load_volume_json, load_volume_spec, parse_volume_spec,
};

fuzz_target!(|input: &[u8]| {
    let Ok(text) = std::str::from_utf8(input) else {
        return;
    };
    if !mdwt_fuzz::confined(input) {
        return;
    }
    let dir = mdwt_fuzz::fixture_dir();
    let loaded = load_volume_json(text, dir, "volume.json");
    mdwt_fuzz::report("manifest", &loaded);
    if let Ok(spec) = parse_volume_spec(text, "volume.json") {
        let value: serde_json::Value = serde_json::from_str(text).unwrap();
        let spec2: VolumeSpec = serde_json::from_value(value)
            .expect("a spec that parses from text parses from a value");
        let again = load_volume_spec(&spec2, dir, "volume.json", &mut ChannelCache::default());
        assert_eq!(again.is_ok(), loaded.is_ok(), "{spec:?}");
    }
    let Ok(v) = loaded else {
        return;
    };
    mdwt_fuzz::check_volume(&v.volume);
    assert_eq!(v.transfer_functions.len(), v.volume.num_channels());
    v.transfer_functions
        .iter()
        .flatten()
        .for_each(mdwt_fuzz::check_tf);
    assert_ne!(v.macrocell_size, Some(0));
    if let Some(d) = v.unit_distance {
        assert!(d.is_finite() && d > 0.0);
    }
});
