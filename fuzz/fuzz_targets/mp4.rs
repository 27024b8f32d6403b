//! The MP4 demuxer and the H.264 decoding behind it: open, then read up to 16 frames.
#![no_main]

use libfuzzer_sys::fuzz_target;
use roadwatch_io::source::{FrameSource, Mp4Source};

fuzz_target!(|data: &[u8]| {
    if let Ok(mut src) = Mp4Source::from_bytes("fuzz.mp4", data.to_vec()) {
        for _ in 0..16 {
            match src.next_frame() {
                Ok(Some(_)) => {}
                Ok(None) => break,
                Err(e) if e.is_recoverable() => {}
                Err(_) => break,
            }
        }
    }
});
