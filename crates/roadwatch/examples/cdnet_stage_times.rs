//! Per-stage time of the default detection on CDnet highway frames 600..700 (single thread, wall
//! clock): prints only.
//!
//! ```sh
//! cargo run --release -p roadwatch --example cdnet_stage_times
//! ```
//!
//! Needs `cdnet/highway` of the shared data (`roadwatch_testkit::shared_data`).

#[allow(dead_code)] // not every example uses every item
#[path = "../tests/cdnet_sequence/mod.rs"]
mod cdnet_sequence;

use cdnet_sequence::read_frame;
use roadwatch::RgbFrame;
use roadwatch::detect::{DetectionConfig, Detector};
use roadwatch::difference::difference;
use roadwatch::filter::FilterScratch;
use roadwatch::merge::merge_close_objects;
use roadwatch::morphology::clean;
use roadwatch::segment::Segmenter;
use roadwatch::smooth::smooth;
use roadwatch::threshold::{
    HysteresisScratch, apply_hysteresis, apply_threshold, choose_threshold,
};
use roadwatch::{DiffImage, Mask};
use roadwatch_testkit::shared_data;
use std::time::Instant;

fn main() {
    let Some(dir) = shared_data::require("cdnet_stage_times", "cdnet/highway") else {
        return;
    };
    let frames: Vec<RgbFrame> = (1..=700).map(|i| read_frame(&dir, i)).collect();
    let cfg = DetectionConfig::default();
    // A settled background from the detector itself.
    let mut det = Detector::new(cfg.clone()).expect("valid config");
    for f in &frames[..600] {
        det.detect(f).expect("frame");
    }
    let mut bg = det.background().expect("background").clone();
    let (w, h) = frames[0].size();
    let (mut diff, mut smoothed) = (DiffImage::new(w, h), DiffImage::new(w, h));
    let (mut raw, mut mask) = (Mask::new(w, h), Mask::new(w, h));
    let mut scratch = FilterScratch::new();
    let mut seg = Segmenter::new();
    let mut hyst = HysteresisScratch::new();
    let mut t = [0f64; 6];
    let reps = 10;
    for _ in 0..reps {
        for f in &frames[600..] {
            let s0 = Instant::now();
            difference(f, &bg, &mut diff).expect("size");
            let s1 = Instant::now();
            smooth(&diff, &mut smoothed, &cfg.filter, &mut scratch).expect("size");
            let s2 = Instant::now();
            // As the detector: hysteresis when its lower value is below the threshold.
            let th = choose_threshold(&smoothed, &cfg.threshold);
            let low = cfg.threshold.hysteresis_low;
            if low > 0.0 && low < th {
                apply_hysteresis(&smoothed, th, low, &mut raw, &mut hyst).expect("size");
            } else {
                apply_threshold(&smoothed, th, &mut raw).expect("size");
            }
            let s3 = Instant::now();
            clean(&raw, &mut mask, &cfg.cleaning, &mut scratch).expect("size");
            let s4 = Instant::now();
            let objects = seg.segment(&mask, f, &cfg.segmentation).expect("size");
            let objects =
                merge_close_objects(objects, f, cfg.segmentation.merge_gap_px).expect("size");
            std::hint::black_box(&objects);
            let s5 = Instant::now();
            bg.update(f, &mask, &cfg.background).expect("size");
            let s6 = Instant::now();
            for (k, (a, b)) in [(s0, s1), (s1, s2), (s2, s3), (s3, s4), (s4, s5), (s5, s6)]
                .into_iter()
                .enumerate()
            {
                t[k] += (b - a).as_secs_f64();
            }
        }
    }
    let n = (reps * 100) as f64;
    let names = [
        "difference",
        "smooth",
        "threshold",
        "clean",
        "segment",
        "update",
    ];
    for (name, s) in names.iter().zip(t) {
        println!("{name:>10}: {:7.1} us/frame", 1e6 * s / n);
    }
    let total: f64 = t.iter().sum();
    println!(
        "{:>10}: {:7.1} us/frame = {:.0} fps",
        "total",
        1e6 * total / n,
        n / total
    );
}
