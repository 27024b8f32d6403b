//! CDnet 2014 `highway` (baseline): the detector with its DEFAULT configuration, scored like the
//! benchmark (temporal and spatial regions of interest, shadows negative, unknown pixels ignored).
//!
//! Needs `shared/data` (see its README) beside the checkout, or its path in `ROADWATCH_DATA`; fails
//! when it is missing.

use roadwatch::RgbFrame;
use roadwatch::detect::{DetectionConfig, Detector};
use roadwatch::eval::cdnet::{Confusion, Metrics};
use std::path::{Path, PathBuf};
use std::time::Instant;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data");

fn highway() -> PathBuf {
    let root =
        std::env::var_os("ROADWATCH_DATA").map_or_else(|| PathBuf::from(DATA), PathBuf::from);
    let dir = root.join("cdnet/highway");
    assert!(
        dir.join("input").is_dir(),
        "CDnet highway data missing at {} (see shared/data/README.md)",
        dir.display()
    );
    dir
}

fn read_frame(dir: &Path, i: u32) -> RgbFrame {
    let p = dir.join(format!("input/in{i:06}.jpg"));
    let img = image::open(&p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .to_rgb8();
    let (w, h) = img.dimensions();
    RgbFrame::from_raw(w, h, img.into_raw()).expect("decoded frame has a consistent size")
}

fn read_gray(p: &Path) -> Vec<u8> {
    image::open(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .to_luma8()
        .into_raw()
}

struct Sequence {
    frames: Vec<RgbFrame>,
    /// Ground truth of frames `first..=last` (1-based), in order.
    gt: Vec<Vec<u8>>,
    roi: Vec<u8>,
    first: u32,
    last: u32,
}

fn load() -> Sequence {
    let dir = highway();
    let troi = std::fs::read_to_string(dir.join("temporalROI.txt")).expect("temporalROI.txt");
    let mut it = troi
        .split_whitespace()
        .map(|s| s.parse::<u32>().expect("frame number"));
    let (first, last) = (it.next().expect("first"), it.next().expect("last"));
    let frames: Vec<RgbFrame> = (1..=last).map(|i| read_frame(&dir, i)).collect();
    let gt = (first..=last)
        .map(|i| read_gray(&dir.join(format!("groundtruth/gt{i:06}.png"))))
        .collect();
    let roi = read_gray(&dir.join("ROI.bmp"));
    assert_eq!(roi.len(), frames[0].as_raw().len() / 3, "ROI size");
    Sequence {
        frames,
        gt,
        roi,
        first,
        last,
    }
}

fn score(seq: &Sequence, cfg: &DetectionConfig) -> Confusion {
    let mut det = Detector::new(cfg.clone()).expect("valid config");
    let mut c = Confusion::default();
    for (i, f) in seq.frames.iter().enumerate() {
        let n = i as u32 + 1;
        let d = det.detect(f).expect("frame size");
        if n >= seq.first && n <= seq.last {
            c.add_frame(d.mask.as_raw(), &seq.gt[(n - seq.first) as usize], &seq.roi)
                .expect("same sizes");
        }
    }
    c
}

/// As [`score`], also counting the false positives on pixels labelled as shadow (50).
fn score_with_shadow_fp(seq: &Sequence, cfg: &DetectionConfig) -> (Confusion, u64) {
    let mut det = Detector::new(cfg.clone()).expect("valid config");
    let mut c = Confusion::default();
    let mut fp_shadow = 0u64;
    for (i, f) in seq.frames.iter().enumerate() {
        let n = i as u32 + 1;
        let d = det.detect(f).expect("frame size");
        if n >= seq.first && n <= seq.last {
            let gt = &seq.gt[(n - seq.first) as usize];
            c.add_frame(d.mask.as_raw(), gt, &seq.roi)
                .expect("same sizes");
            fp_shadow += d
                .mask
                .as_raw()
                .iter()
                .zip(gt)
                .zip(&seq.roi)
                .filter(|((m, g), r)| **m != 0 && **g == 50 && **r != 0)
                .count() as u64;
        }
    }
    (c, fp_shadow)
}

fn print(label: &str, c: &Confusion, m: &Metrics) {
    println!(
        "{label}: TP {} FP {} FN {} TN {} | recall {:.4} specificity {:.4} FPR {:.5} FNR {:.4} \
         PWC {:.4} precision {:.4} F {:.4}",
        c.tp,
        c.fp,
        c.fn_,
        c.tn,
        m.recall,
        m.specificity,
        m.fpr,
        m.fnr,
        m.pwc,
        m.precision,
        m.f_measure
    );
}

#[test]
fn highway_default_config_f_measure() {
    let seq = load();
    assert_eq!(seq.frames.len(), 1700);
    let (c, fp_shadow) = score_with_shadow_fp(&seq, &DetectionConfig::default());
    let m = c.metrics();
    print("highway default", &c, &m);
    let n_shadow = shadow_pixels(&seq);
    println!(
        "  labelled shadow pixels marked foreground: {fp_shadow} of {n_shadow} ({:.4})",
        fp_shadow as f64 / n_shadow as f64
    );
    assert!(m.f_measure >= 0.90, "F-measure {:.4} < 0.90", m.f_measure);
    assert!(m.f_measure >= 0.94, "F-measure {:.4} < 0.94", m.f_measure);
}

/// Labelled shadow (50) pixels inside the spatial region of interest over the scored frames.
fn shadow_pixels(seq: &Sequence) -> u64 {
    seq.gt
        .iter()
        .map(|gt| {
            gt.iter()
                .zip(&seq.roi)
                .filter(|(g, r)| **g == 50 && **r != 0)
                .count() as u64
        })
        .sum()
}

/// The texture test removes illumination changes (moving tree shadows, shadow fringes) from the
/// hysteresis growth: at least 10% fewer false positives than with the suppression off, at a
/// cost of under 0.2% of the true positives.
#[test]
fn highway_shadow_suppression_removes_false_positives() {
    let seq = load();
    let on = score(&seq, &DetectionConfig::default());
    let mut cfg = DetectionConfig::default();
    cfg.shadow.enabled = false;
    let off = score(&seq, &cfg);
    print("shadow suppression on", &on, &on.metrics());
    print("shadow suppression off", &off, &off.metrics());
    assert!(
        (on.fp as f64) <= 0.9 * off.fp as f64,
        "false positives {} vs {} without suppression",
        on.fp,
        off.fp
    );
    assert!(
        (on.tp as f64) >= 0.998 * off.tp as f64,
        "true positives {} vs {} without suppression",
        on.tp,
        off.tp
    );
    assert!(on.metrics().f_measure > off.metrics().f_measure);
}

/// Speed of `Detector::detect` alone on the decoded highway frames (single thread). Prints fps;
/// asserts nothing about time. `cargo test -p roadwatch --release --test cdnet_highway -- --ignored
/// --nocapture detect_speed`.
#[test]
#[ignore = "speed measurement, run on demand in release"]
fn detect_speed() {
    let seq = load();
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

/// Scores every configuration of a JSON-lines file named by `ROADWATCH_SWEEP` (one
/// `DetectionConfig` per line) on highway; for tuning the defaults.
#[test]
#[ignore = "tuning aid, needs ROADWATCH_SWEEP"]
fn sweep() {
    let Ok(path) = std::env::var("ROADWATCH_SWEEP") else {
        panic!("set ROADWATCH_SWEEP to a JSON-lines file of DetectionConfig");
    };
    let text = std::fs::read_to_string(&path).expect("sweep file");
    let seq = load();
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let cfg: DetectionConfig = serde_json::from_str(line).expect("config line");
        let (c, fp_shadow) = score_with_shadow_fp(&seq, &cfg);
        print(line, &c, &c.metrics());
        println!("  of which FP on labelled shadows: {fp_shadow}");
    }
}

/// Per-stage time of the default detection on highway frames 600..700 (single thread, wall clock,
/// prints only). `cargo test -p roadwatch --release --test cdnet_highway -- --ignored --nocapture
/// stage_times`.
#[test]
#[ignore = "speed measurement, run on demand in release"]
fn stage_times() {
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
    let dir = highway();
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
