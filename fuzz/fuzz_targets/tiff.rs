//! TIFF z-stacks (`mdwt_io::tiff_stack`): pages of every sample type, chunky and
//! planar, uncompressed, LZW or deflate, ImageJ hyperstacks. Input: the file's bytes,
//! loaded as `fuzz.tif` of the fixture directory.
//!
//! Checks: [`mdwt_fuzz::load_both`] (memory and file agree; the file is consistent and
//! renders); the stack is as wide and high as its first page says.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mdwt_fuzz::Reader;

const TIFF: Reader = Reader {
    from_bytes: mdwt_io::tiff_stack::load_from_bytes,
    from_path: mdwt_io::tiff_stack::load,
};

fuzz_target!(|input: &[u8]| {
    let Ok(file) = mdwt_fuzz::load_both(&TIFF, "fuzz.tif", input) else {
        return;
    };
    let first = tiff::decoder::Decoder::new(std::io::Cursor::new(input))
        .and_then(|mut d| d.dimensions())
        .expect("a stack that loads has a first page");
    for c in &file.channels {
        let d = c.channel.dims();
        assert_eq!((d.x, d.y), first, "the first page's size");
    }
});
