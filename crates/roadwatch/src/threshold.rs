//! Thresholding of the (smoothed) differential image into a binary mask (paper, step 3).
//!
//! Convention: a pixel is foreground (1) when its value is **greater than or equal to** the threshold.

use crate::components::{Connectivity, RunComponents};
use crate::config::{ConfigError, check_range};
use crate::frame::{DiffImage, FrameError, Mask, check_same_size};
use serde::{Deserialize, Serialize};

/// Number of histogram bins: difference values 0..=441.
pub(crate) const HISTOGRAM_BINS: usize = 442;

/// How the threshold is chosen per frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThresholdMethod {
    /// Always `fixed_value`.
    Fixed,
    /// Otsu's method on the 442-bin histogram of the frame, never below `floor`.
    #[default]
    Otsu,
}

/// Default method (roadwatch choice, measured on CDnet highway: Otsu splits the vehicles themselves
/// into dark and light classes whenever traffic is present, raising the threshold to ~70-100 and
/// losing ~30% of the moving pixels (F 0.80 against 0.95 for a fixed threshold)).
pub const DEFAULT_THRESHOLD_METHOD: ThresholdMethod = ThresholdMethod::Fixed;
/// Default fixed threshold, in difference units (RGB vector length, 0..441) (roadwatch choice, tuned
/// on CDnet highway: about 9% of the range, above JPEG noise and swaying-tree shadows on a
/// 3x3-averaged difference; F is flat within 0.005 from 40 to 45, lower at 35 and 50).
pub const DEFAULT_FIXED_THRESHOLD: f32 = 40.0;
/// Default floor under Otsu's threshold, in difference units (roadwatch choice: sensor and
/// compression noise of a 3x3-averaged difference stays well below it, so an empty road stays empty
/// when Otsu has only noise to split).
pub const DEFAULT_THRESHOLD_FLOOR: f32 = 20.0;

/// Default lower threshold of the hysteresis, difference units.
///
/// roadwatch addition: a vehicle whose colour is close to the road's (dark grey on asphalt)
/// differs from the background by little more than the threshold over its body, so a single
/// threshold cuts it into pieces (windscreen, roof, bonnet) and its track into fragments. Pixels
/// down to 30 that touch a pixel over the threshold join it; isolated weak differences (noise)
/// stay background. Measured: on the synthetic scenes (dark-grey cars at a colour distance of 45
/// from the road) identity switches fall from 1-7 per scene to 0-1; on CDnet highway, where weak
/// pixels around vehicles are mostly the edges of their cast shadows, F falls from 0.951 (off)
/// to 0.931 (26 gives 0.911, 34 gives 0.941 but leaves switches). With the texture test of
/// [`crate::illumination`] on the growth (the default), which keeps it out of moving tree shadows
/// and shadow fringes: F 0.942 at 30 (0.934 at 26, 0.946 at 34, 0.951 with the hysteresis off).
pub const DEFAULT_HYSTERESIS_LOW: f32 = 30.0;

/// Configuration of the thresholding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ThresholdConfig {
    /// Fixed or Otsu.
    pub method: ThresholdMethod,
    /// Threshold used by [`ThresholdMethod::Fixed`], 0..=442 difference units.
    pub fixed_value: f32,
    /// Lowest threshold [`ThresholdMethod::Otsu`] may return, 0..=442 difference units.
    pub floor: f32,
    /// Hysteresis: pixels at or above this lower value are foreground too when 8-connected to a
    /// pixel at or above the threshold (0 = off, the paper's single threshold).
    pub hysteresis_low: f32,
}

impl Default for ThresholdConfig {
    fn default() -> Self {
        Self {
            method: DEFAULT_THRESHOLD_METHOD,
            fixed_value: DEFAULT_FIXED_THRESHOLD,
            floor: DEFAULT_THRESHOLD_FLOOR,
            hysteresis_low: DEFAULT_HYSTERESIS_LOW,
        }
    }
}

impl ThresholdConfig {
    /// Checks the values are within 0..=442 and, with a fixed threshold, that the hysteresis low
    /// threshold is below it (0 switches the hysteresis off; a low threshold at or above the high
    /// one would silently do nothing).
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("threshold.fixed_value", self.fixed_value, 0.0, 442.0)?;
        check_range("threshold.floor", self.floor, 0.0, 442.0)?;
        check_range("threshold.hysteresis_low", self.hysteresis_low, 0.0, 442.0)?;
        if self.method == ThresholdMethod::Fixed
            && self.hysteresis_low > 0.0
            && self.hysteresis_low >= self.fixed_value
        {
            return Err(ConfigError::invalid(
                "threshold.hysteresis_low",
                format!(
                    "{} is not below threshold.fixed_value = {} (set 0 to switch the hysteresis off)",
                    self.hysteresis_low, self.fixed_value
                ),
            ));
        }
        Ok(())
    }
}

/// The histogram of `img` over [`HISTOGRAM_BINS`] bins (values above 441 count as 441).
pub(crate) fn histogram(img: &DiffImage) -> [u32; HISTOGRAM_BINS] {
    // Four interleaved sub-histograms avoid store-to-load stalls on runs of equal values.
    let mut h = [[0u32; HISTOGRAM_BINS]; 4];
    let data = img.as_raw();
    let mut chunks = data.chunks_exact(4);
    for c in &mut chunks {
        h[0][(c[0] as usize).min(HISTOGRAM_BINS - 1)] += 1;
        h[1][(c[1] as usize).min(HISTOGRAM_BINS - 1)] += 1;
        h[2][(c[2] as usize).min(HISTOGRAM_BINS - 1)] += 1;
        h[3][(c[3] as usize).min(HISTOGRAM_BINS - 1)] += 1;
    }
    for &v in chunks.remainder() {
        h[0][(v as usize).min(HISTOGRAM_BINS - 1)] += 1;
    }
    let mut out = [0u32; HISTOGRAM_BINS];
    for (i, o) in out.iter_mut().enumerate() {
        *o = h[0][i] + h[1][i] + h[2][i] + h[3][i];
    }
    out
}

/// Otsu's threshold of a histogram: the `t` maximising the between-class variance of the classes
/// `< t` and `>= t`. When a range of `t` ties (empty bins between two modes) the middle of the range is
/// returned. `None` if the histogram holds fewer than two distinct values.
pub(crate) fn otsu(hist: &[u32]) -> Option<u32> {
    let total: f64 = hist.iter().map(|&c| c as f64).sum();
    if total == 0.0 {
        return None;
    }
    let sum_all: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| i as f64 * c as f64)
        .sum();
    let (mut w0, mut sum0) = (0.0f64, 0.0f64);
    let mut best = 0.0f64;
    let (mut first, mut last) = (None::<usize>, 0usize);
    // Split after bin k: class 0 = 0..=k, class 1 = k+1.. ; threshold = k + 1.
    for (k, &c) in hist.iter().enumerate().take(hist.len().saturating_sub(1)) {
        w0 += c as f64;
        sum0 += k as f64 * c as f64;
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let d = sum0 / w0 - (sum_all - sum0) / w1;
        let var = w0 * w1 * d * d;
        if var > best {
            best = var;
            first = Some(k);
            last = k;
        } else if var == best && first.is_some() && k == last + 1 {
            last = k;
        }
    }
    first.map(|f| ((f + last) / 2 + 1) as u32)
}

/// The threshold for `img`: `fixed_value`, or Otsu's threshold raised to at least `floor` (just
/// `floor` when the image has a single value).
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub fn choose_threshold(img: &DiffImage, cfg: &ThresholdConfig) -> f32 {
    match cfg.method {
        ThresholdMethod::Fixed => cfg.fixed_value,
        ThresholdMethod::Otsu => {
            let h = histogram(img);
            otsu(&h).map_or(cfg.floor, |t| (t as f32).max(cfg.floor))
        }
    }
}

/// Sets `out` to 1 where `img >= t`, else 0 (`t <= 0` selects everything, NaN nothing).
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub fn apply_threshold(img: &DiffImage, t: f32, out: &mut Mask) -> Result<(), FrameError> {
    check_same_size(img.size(), out.size())?;
    let ti = int_threshold(t);
    for (o, &v) in out.as_raw_mut().iter_mut().zip(img.as_raw()) {
        *o = (v as u32 >= ti) as u8;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_splits_two_modes_in_the_middle_of_the_gap() {
        let img = DiffImage::from_raw(4, 2, vec![0, 0, 2, 2, 100, 100, 100, 98]).unwrap();
        let h = histogram(&img);
        assert_eq!(h[0], 2);
        assert_eq!(h[100], 3);
        // Every split k in 2..=97 gives the same classes; middle k = 49, threshold 50.
        assert_eq!(otsu(&h), Some(50));
        let cfg = ThresholdConfig {
            method: ThresholdMethod::Otsu,
            ..Default::default()
        };
        assert_eq!(choose_threshold(&img, &cfg), 50.0);
        let mut m = Mask::new(4, 2);
        apply_threshold(&img, 50.0, &mut m).unwrap();
        assert_eq!(m.as_raw(), &[0, 0, 0, 0, 1, 1, 1, 1]);
        apply_threshold(&img, 2.0, &mut m).unwrap();
        assert_eq!(m.as_raw(), &[0, 0, 1, 1, 1, 1, 1, 1]);
        apply_threshold(&img, 2.5, &mut m).unwrap();
        assert_eq!(m.as_raw(), &[0, 0, 0, 0, 1, 1, 1, 1]);
    }

    #[test]
    fn floor_keeps_an_empty_road_empty() {
        // Noise only: values 0..=6.
        let img = DiffImage::from_raw(7, 1, (0..7).collect()).unwrap();
        let cfg = ThresholdConfig {
            method: ThresholdMethod::Otsu,
            ..Default::default()
        };
        let t = choose_threshold(&img, &cfg);
        assert_eq!(t, DEFAULT_THRESHOLD_FLOOR);
        let mut m = Mask::new(7, 1);
        apply_threshold(&img, t, &mut m).unwrap();
        assert!(m.as_raw().iter().all(|&v| v == 0));
        // A constant image has no Otsu split: the floor.
        let flat = DiffImage::from_raw(2, 1, vec![300, 300]).unwrap();
        assert_eq!(choose_threshold(&flat, &cfg), DEFAULT_THRESHOLD_FLOOR);
        let fixed = ThresholdConfig {
            method: ThresholdMethod::Fixed,
            ..cfg
        };
        assert_eq!(choose_threshold(&flat, &fixed), DEFAULT_FIXED_THRESHOLD);
        assert!(
            ThresholdConfig {
                floor: -1.0,
                ..Default::default()
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn otsu_matches_exhaustive_search() {
        // Brute force of the between-class variance on a small skewed histogram.
        let hist = [5u32, 9, 3, 0, 1, 7, 2, 0, 0, 4];
        let total: f64 = hist.iter().map(|&c| c as f64).sum();
        let mut best = (0.0, 0usize);
        for t in 1..hist.len() {
            let (lo, hi) = hist.split_at(t);
            let w0: f64 = lo.iter().map(|&c| c as f64).sum();
            let w1 = total - w0;
            let m0: f64 = lo
                .iter()
                .enumerate()
                .map(|(i, &c)| i as f64 * c as f64)
                .sum::<f64>()
                / w0;
            let m1: f64 = hi
                .iter()
                .enumerate()
                .map(|(i, &c)| (i + t) as f64 * c as f64)
                .sum::<f64>()
                / w1;
            let v = w0 * w1 * (m0 - m1) * (m0 - m1);
            if v > best.0 + 1e-9 {
                best = (v, t);
            }
        }
        assert_eq!(otsu(&hist), Some(best.1 as u32));
    }
}

/// Reusable buffers of [`apply_hysteresis`].
#[derive(Debug, Clone, Default)]
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub struct HysteresisScratch {
    comps: RunComponents,
    strong: Vec<bool>,
    keep: Vec<bool>,
}

impl HysteresisScratch {
    /// Empty buffers; they grow to the largest image seen.
    pub fn new() -> Self {
        Self::default()
    }
}

/// The integer form of the test `v >= t` for `u16` values: `v >= t` exactly when
/// `v as u32 >= int_threshold(t)` (`t <= 0` selects everything, NaN nothing).
fn int_threshold(t: f32) -> u32 {
    if t.is_nan() {
        u32::MAX
    } else if t <= 0.0 {
        0
    } else {
        t.ceil().min(65_536.0) as u32
    }
}

/// Hysteresis thresholding: `out` is 1 where `img >= low` and the pixel's 8-connected component
/// of such pixels holds at least one pixel `>= high` (with `low` lowered to `high` if above it).
///
/// Components are found on runs (see [`RunComponents`]): no label map is needed, and the mask is
/// painted run by run.
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub fn apply_hysteresis(
    img: &DiffImage,
    high: f32,
    low: f32,
    out: &mut Mask,
    scratch: &mut HysteresisScratch,
) -> Result<(), FrameError> {
    check_same_size(img.size(), out.size())?;
    let (lo, hi) = (int_threshold(low.min(high)), int_threshold(high));
    let m = out.as_raw_mut();
    crate::par::for_row_bands(m, 1, |_, band| band.fill(0));
    // lo <= hi; above every u16 no pixel is strong and nothing is kept.
    let (Ok(lo), Ok(hi)) = (u16::try_from(lo), u16::try_from(hi)) else {
        return Ok(());
    };
    let HysteresisScratch {
        comps,
        strong,
        keep,
    } = scratch;
    comps.scan_hysteresis(img, lo, hi, strong);
    let n = comps.connect(Connectivity::Eight);
    keep.clear();
    keep.resize(n as usize + 1, false);
    for (&l, &s) in comps.labels().iter().zip(strong.iter()) {
        keep[l as usize] |= s;
    }
    let w = img.width() as usize;
    for (r, &l) in comps.runs().iter().zip(comps.labels()) {
        if keep[l as usize] {
            let i = r.y as usize * w;
            m[i + r.start as usize..i + r.end as usize].fill(1);
        }
    }
    Ok(())
}

#[cfg(test)]
mod config_tests {
    use super::*;

    #[test]
    fn a_low_threshold_not_below_the_fixed_one_is_refused_naming_the_key() {
        let bad = ThresholdConfig {
            hysteresis_low: 50.0,
            ..ThresholdConfig::default()
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(
            e.contains("threshold.hysteresis_low") && e.contains("fixed_value"),
            "{e}"
        );
        let off = ThresholdConfig {
            hysteresis_low: 0.0,
            ..ThresholdConfig::default()
        };
        assert!(off.validate().is_ok());
        let otsu = ThresholdConfig {
            method: ThresholdMethod::Otsu,
            hysteresis_low: 50.0,
            ..ThresholdConfig::default()
        };
        assert!(
            otsu.validate().is_ok(),
            "Otsu chooses its own threshold per frame"
        );
        assert!(ThresholdConfig::default().validate().is_ok());
    }
}

#[cfg(test)]
mod hysteresis_tests {
    use super::*;

    #[test]
    fn weak_pixels_join_only_when_touching_a_strong_one() {
        // 6x1: [50 30 30 0 30 30] with high 40, low 25: the first run is kept, the second not.
        let img = DiffImage::from_raw(6, 1, vec![50, 30, 30, 0, 30, 30]).unwrap();
        let mut out = Mask::new(6, 1);
        let mut s = HysteresisScratch::new();
        apply_hysteresis(&img, 40.0, 25.0, &mut out, &mut s).unwrap();
        assert_eq!(out.as_raw(), &[1, 1, 1, 0, 0, 0]);
    }
}

#[cfg(test)]
mod hysteresis_props {
    use super::*;
    use proptest::prelude::*;

    /// The reference: threshold at `low`, flood-fill each 8-connected component, keep it when one
    /// of its pixels is `>= high`.
    fn reference(img: &DiffImage, high: f32, low: f32) -> Vec<u8> {
        let (w, h) = (img.width() as i64, img.height() as i64);
        let v = img.as_raw();
        let low = low.min(high);
        let on: Vec<bool> = v.iter().map(|&x| x as f32 >= low).collect();
        let mut out = vec![0u8; v.len()];
        let mut seen = vec![false; v.len()];
        for start in 0..v.len() {
            if !on[start] || seen[start] {
                continue;
            }
            seen[start] = true;
            let (mut comp, mut stack, mut strong) = (Vec::new(), vec![start], false);
            while let Some(i) = stack.pop() {
                comp.push(i);
                strong |= v[i] as f32 >= high;
                let (x, y) = (i as i64 % w, i as i64 / w);
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let (nx, ny) = (x + dx, y + dy);
                        if nx >= 0 && ny >= 0 && nx < w && ny < h {
                            let j = (ny * w + nx) as usize;
                            if on[j] && !seen[j] {
                                seen[j] = true;
                                stack.push(j);
                            }
                        }
                    }
                }
            }
            if strong {
                for i in comp {
                    out[i] = 1;
                }
            }
        }
        out
    }

    fn arb_image() -> impl Strategy<Value = DiffImage> {
        (1u32..150, 1u32..12).prop_flat_map(|(w, h)| {
            proptest::collection::vec(
                prop_oneof![0u16..20, 20u16..60, 60u16..=441],
                (w * h) as usize,
            )
            .prop_map(move |v| DiffImage::from_raw(w, h, v).unwrap())
        })
    }

    proptest! {
        #[test]
        fn hysteresis_equals_flood_fill(
            img in arb_image(),
            high in 0.0f32..80.0,
            low in 0.0f32..80.0,
        ) {
            let mut out = Mask::new(img.width(), img.height());
            let mut s = HysteresisScratch::new();
            // Twice with the same scratch, to cover reused buffers.
            for _ in 0..2 {
                apply_hysteresis(&img, high, low, &mut out, &mut s).unwrap();
                prop_assert_eq!(out.as_raw(), &reference(&img, high, low)[..]);
            }
        }
    }
}
