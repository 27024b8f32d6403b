//! The `avcC` parser and the length-prefixed to Annex-B conversion with resynchronisation.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    roadwatch_io::source::fuzz_nal(data);
});
