//! Transfer functions (`mdwt_io::tf_file`): native JSON, ParaView exports, and
//! built-in colour-map names. Input: the text of a TF file (or a `--tf` name).
//!
//! Checks: a TF that parses validates and bakes to finite tables; its native JSON
//! reads back as the same TF; parsing from a `serde_json::Value` (an inline TF of a
//! scene) agrees with parsing the text, except that a `Value` cannot see duplicate
//! keys, which the text parser refuses.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mdwt_io::{parse_tf_json, tf_from_value, tf_to_json};

fuzz_target!(|input: &[u8]| {
    let Ok(text) = std::str::from_utf8(input) else {
        return;
    };
    if text.len() <= 64
        && let Some(tf) = mdwt_core::colormap::transfer_function(text)
    {
        mdwt_fuzz::check_tf(&tf);
    }
    let parsed = parse_tf_json(text, "fuzz.json");
    mdwt_fuzz::report("tf", &parsed);
    if let Ok(value) = serde_json::from_str::<serde_json::Value>(text) {
        let inline = tf_from_value(&value, "fuzz.json");
        if let Ok(a) = &parsed {
            assert_eq!(Some(a), inline.as_ref().ok(), "text and value agree");
        }
        // A `Value` keeps the last of duplicate keys, where the text parser refuses
        // them: compare the two on the value's own text, which has none.
        let canonical = parse_tf_json(&value.to_string(), "fuzz.json");
        match (&canonical, &inline) {
            (Ok(a), Ok(b)) => assert_eq!(a, b, "text and value agree"),
            (Err(_), Err(_)) => {}
            (a, b) => panic!("text {a:?} but value {b:?}"),
        }
    }
    let Ok(load) = parsed else {
        return;
    };
    mdwt_fuzz::check_tf(&load.tf);
    let again = parse_tf_json(&tf_to_json(&load.tf), "round-trip.json")
        .expect("the native JSON of a valid TF parses");
    assert_eq!(again.tf, load.tf, "native JSON round trip");
    assert!(again.warnings.is_empty());
});
