//! The MOTChallenge truth/prediction text of `roadwatch eval mot`, scored against itself.
#![no_main]

use libfuzzer_sys::fuzz_target;
use roadwatch::eval::mot::{DEFAULT_IOU_THRESHOLD, evaluate, parse_mot};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(boxes) = parse_mot(text) else {
        return;
    };
    let m = evaluate(&boxes, &boxes, DEFAULT_IOU_THRESHOLD);
    let _ = m.to_table();
});
