//! Speed of `Detector::detect` alone on the decoded CDnet highway frames (single thread): prints
//! fps; a measurement, not a check.
//!
//! ```sh
//! cargo run --release -p roadwatch --example cdnet_detect_speed
//! ```
//!
//! Needs `cdnet/highway` of the shared data (`roadwatch_testkit::shared_data`).

#[allow(dead_code)] // not every example uses every item
#[path = "../tests/cdnet_sequence/mod.rs"]
mod cdnet_sequence;

use cdnet_sequence::load;
use roadwatch::detect::{DetectionConfig, Detector};
use roadwatch_testkit::shared_data;
use std::time::Instant;

fn main() {
    let Some(dir) = shared_data::require("cdnet_detect_speed", "cdnet/highway") else {
        return;
    };
    let seq = load(&dir);
    let mut det = Detector::new(DetectionConfig::default()).expect("valid config");
    let mut objects = 0usize;
    // Warm-up pass (sizes the buffers), then timed passes.
    for f in &seq.frames {
        objects += det.detect(f).expect("frame").objects.len();
    }
    let passes = 3;
    let start = Instant::now();
    for _ in 0..passes {
        for f in &seq.frames {
            objects += det.detect(f).expect("frame").objects.len();
        }
    }
    let secs = start.elapsed().as_secs_f64();
    let n = (passes * seq.frames.len()) as f64;
    println!(
        "detect: {n} frames 320x240 in {secs:.3} s = {:.0} fps ({:.1} us/frame), {objects} objects",
        n / secs,
        1e6 * secs / n
    );
}
