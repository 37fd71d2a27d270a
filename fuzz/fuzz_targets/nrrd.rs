//! NRRD files (`mdwt_io::nrrd`): attached data (`.nrrd`) in every encoding (raw, gzip,
//! ascii, hex), and detached data (`data file:`), which may name a file of the fixture
//! directory ([`mdwt_fuzz::fixture_dir`]) or `fuzz.nrrd`, the input itself. Input: the
//! file's bytes, loaded as `fuzz.nrrd` of the fixture directory. The reader itself
//! refuses data files outside the header's folder (an absolute path, `..`, a link out),
//! which keeps the fuzzer inside the fixture directory.
//!
//! Checks: [`mdwt_fuzz::load_both`] (memory and file agree; the file is consistent and
//! renders); the channels hold as many values as the header's `sizes` multiply to.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mdwt_fuzz::Reader;

const NRRD: Reader = Reader {
    from_bytes: mdwt_io::nrrd::load_from_bytes,
    from_path: mdwt_io::nrrd::load,
};

/// The product of the header's one `sizes` field, if it has exactly one that parses.
fn sizes_product(input: &[u8]) -> Option<u64> {
    let text = String::from_utf8_lossy(input);
    let header = text.split("\n\n").next()?;
    let mut sizes = header
        .lines()
        .filter_map(|l| l.strip_prefix("sizes:"))
        .collect::<Vec<_>>();
    if sizes.len() != 1 {
        return None;
    }
    sizes
        .pop()?
        .split_whitespace()
        .try_fold(1u64, |a, s| a.checked_mul(s.parse().ok()?))
}

fuzz_target!(|input: &[u8]| {
    let Ok(file) = mdwt_fuzz::load_both(&NRRD, "fuzz.nrrd", input) else {
        return;
    };
    if let Some(n) = sizes_product(input) {
        let values: u64 = file
            .channels
            .iter()
            .map(|c| c.channel.data().len() as u64)
            .sum();
        assert_eq!(values, n, "as many values as the sizes say");
    }
});
