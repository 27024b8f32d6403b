//! The CDnet highway sequence in memory and its scoring, shared by `cdnet_highway.rs` and the
//! examples `cdnet_detect_speed`, `cdnet_sweep` and `cdnet_stage_times` (which include this file by
//! its path).

use roadwatch::RgbFrame;
use roadwatch::detect::{DetectionConfig, Detector};
use roadwatch::eval::cdnet::{Confusion, Metrics};
use std::path::Path;

/// Input frame `i` (1-based) of the sequence in `dir`.
pub fn read_frame(dir: &Path, i: u32) -> RgbFrame {
    let p = dir.join(format!("input/in{i:06}.jpg"));
    let img = image::open(&p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .to_rgb8();
    let (w, h) = img.dimensions();
    RgbFrame::from_raw(w, h, img.into_raw()).expect("decoded frame has a consistent size")
}

/// A grey image (ground truth, ROI) as bytes.
pub fn read_gray(p: &Path) -> Vec<u8> {
    image::open(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .to_luma8()
        .into_raw()
}

/// The frames, ground truth and regions of interest of a CDnet sequence.
pub struct Sequence {
    pub frames: Vec<RgbFrame>,
    /// Ground truth of frames `first..=last` (1-based), in order.
    pub gt: Vec<Vec<u8>>,
    pub roi: Vec<u8>,
    pub first: u32,
    pub last: u32,
}

/// The whole sequence in `dir` (a CDnet layout: `input/`, `groundtruth/`, `temporalROI.txt`,
/// `ROI.bmp`).
pub fn load(dir: &Path) -> Sequence {
    let troi = std::fs::read_to_string(dir.join("temporalROI.txt")).expect("temporalROI.txt");
    let mut it = troi
        .split_whitespace()
        .map(|s| s.parse::<u32>().expect("frame number"));
    let (first, last) = (it.next().expect("first"), it.next().expect("last"));
    let frames: Vec<RgbFrame> = (1..=last).map(|i| read_frame(dir, i)).collect();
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

/// The confusion counts of the detector with `cfg` over the scored frames.
pub fn score(seq: &Sequence, cfg: &DetectionConfig) -> Confusion {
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
pub fn score_with_shadow_fp(seq: &Sequence, cfg: &DetectionConfig) -> (Confusion, u64) {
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

/// Prints one line of counts and metrics.
pub fn print(label: &str, c: &Confusion, m: &Metrics) {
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
