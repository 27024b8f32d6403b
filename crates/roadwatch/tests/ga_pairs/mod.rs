//! Vehicle pairs of the CDnet 2014 `highway` sequence, cut out with the published ground-truth
//! masks, each paired with itself in the previous frame; shared by `ga_highway.rs` and the
//! examples `ga_speed_report`, `ga_settings_sweep` and `dissimilarity_distribution` (which include
//! this file by its path).

use roadwatch::dissimilarity::DissimilarityConfig;
use roadwatch::{BBox, DetectedObject, Mask, RgbFrame};
use std::path::Path;

/// Smallest ground-truth object taken, pixels.
pub const MIN_AREA_PX: usize = 200;
/// Largest centroid distance between a vehicle and its previous-frame self, pixels.
pub const MAX_STEP_PX: f32 = 25.0;
/// Pairs wanted by [`highway_pairs`].
pub const WANTED_PAIRS: usize = 30;
/// Pixels compared per evaluation in these tests: fewer than the default to keep 30 exhaustive searches
/// (2^20 evaluations each) quick.
pub const TEST_MAX_SAMPLES: u32 = 128;

/// The dissimilarity settings of the tests: [`TEST_MAX_SAMPLES`] pixels compared.
pub fn test_dissimilarity() -> DissimilarityConfig {
    DissimilarityConfig {
        max_samples: TEST_MAX_SAMPLES,
        ..DissimilarityConfig::default()
    }
}

/// Input frame `index` (1-based) of the CDnet sequence in `dir` and its ground-truth mask.
pub fn load_frame(dir: &Path, index: u32) -> (RgbFrame, Vec<u8>) {
    let input = dir.join(format!("input/in{index:06}.jpg"));
    let gt = dir.join(format!("groundtruth/gt{index:06}.png"));
    let img = image::open(&input)
        .unwrap_or_else(|e| {
            panic!(
                "cannot read {}: {e} (is shared/data present?)",
                input.display()
            )
        })
        .to_rgb8();
    let mask = image::open(&gt)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", gt.display()))
        .to_luma8();
    assert_eq!(img.dimensions(), mask.dimensions());
    let (w, h) = img.dimensions();
    (
        RgbFrame::from_raw(w, h, img.into_raw()).unwrap(),
        mask.into_raw(),
    )
}

/// Connected components (4-neighbour flood fill) of `gt == 255` with at least `MIN_AREA_PX` pixels.
pub fn objects(frame: &RgbFrame, gt: &[u8]) -> Vec<DetectedObject> {
    let (w, h) = frame.size();
    let (wu, hu) = (w as usize, h as usize);
    let mut seen = vec![false; wu * hu];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    let mut pixels = Vec::new();
    for start in 0..wu * hu {
        if seen[start] || gt[start] != 255 {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        pixels.clear();
        while let Some(i) = stack.pop() {
            pixels.push(i);
            let (x, y) = (i % wu, i / wu);
            let mut visit = |j: usize| {
                if !seen[j] && gt[j] == 255 {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < wu {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - wu);
            }
            if y + 1 < hu {
                visit(i + wu);
            }
        }
        if pixels.len() < MIN_AREA_PX {
            continue;
        }
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        let (mut sx, mut sy) = (0.0f64, 0.0f64);
        let mut sum = [0.0f64; 3];
        for &i in &pixels {
            let (x, y) = (i % wu, i / wu);
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
            sx += x as f64;
            sy += y as f64;
            let c = frame.pixel(x as u32, y as u32);
            for k in 0..3 {
                sum[k] += c[k] as f64;
            }
        }
        let (bw, bh) = ((x1 - x0 + 1) as u32, (y1 - y0 + 1) as u32);
        let mut mask = Mask::new(bw, bh);
        let mut patch = RgbFrame::new(bw, bh);
        for y in 0..bh {
            for x in 0..bw {
                patch.put_pixel(x, y, frame.pixel(x0 as u32 + x, y0 as u32 + y));
            }
        }
        for &i in &pixels {
            mask.set((i % wu - x0) as u32, (i / wu - y0) as u32, 1);
        }
        let n = pixels.len() as f64;
        out.push(DetectedObject {
            index: out.len() as u32,
            bbox: BBox {
                x: x0 as u32,
                y: y0 as u32,
                width: bw,
                height: bh,
            },
            centroid: ((sx / n) as f32, (sy / n) as f32),
            area_px: pixels.len() as u32,
            mean_rgb: [
                (sum[0] / n) as f32,
                (sum[1] / n) as f32,
                (sum[2] / n) as f32,
            ],
            mask,
            patch,
        });
    }
    out
}

/// Up to `WANTED_PAIRS` (frame, current, previous) pairs: each object of a sampled frame with the
/// nearest-centroid object of the frame before (the same vehicle one frame earlier).
pub fn highway_pairs(dir: &Path) -> Vec<(u32, DetectedObject, DetectedObject)> {
    let mut pairs = Vec::new();
    // Every 37th frame of the scored range 470..=1700: spread over the whole sequence.
    for f in (471..=1700).step_by(37) {
        let (prev_frame, prev_gt) = load_frame(dir, f - 1);
        let (cur_frame, cur_gt) = load_frame(dir, f);
        let prev = objects(&prev_frame, &prev_gt);
        for cur in objects(&cur_frame, &cur_gt) {
            let nearest = prev
                .iter()
                .min_by(|a, b| dist(a, &cur).total_cmp(&dist(b, &cur)));
            if let Some(p) = nearest.filter(|p| dist(p, &cur) <= MAX_STEP_PX) {
                pairs.push((f, cur, p.clone()));
            }
        }
        if pairs.len() >= WANTED_PAIRS {
            break;
        }
    }
    pairs.truncate(WANTED_PAIRS);
    pairs
}

/// Distance between the centroids of two objects, pixels.
pub fn dist(a: &DetectedObject, b: &DetectedObject) -> f32 {
    let (dx, dy) = (a.centroid.0 - b.centroid.0, a.centroid.1 - b.centroid.1);
    (dx * dx + dy * dy).sqrt()
}
