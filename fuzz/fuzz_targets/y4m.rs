//! The YUV4MPEG2 parser: open, then read up to 16 frames.
#![no_main]

use libfuzzer_sys::fuzz_target;
use roadwatch_io::source::{FrameSource, Y4mSource};

fuzz_target!(|data: &[u8]| {
    if let Ok(mut src) = Y4mSource::from_bytes("fuzz.y4m", data.to_vec()) {
        for _ in 0..16 {
            match src.next_frame() {
                Ok(Some(_)) => {}
                Ok(None) | Err(_) => break,
            }
        }
    }
});
