//! Soft-shadow removal (roadwatch's addition to step 3): foreground pixels that are the background
//! seen through a shadow leave the mask, however long the shadow.
//!
//! A shadow on the road darkens it without changing its colour or its texture: where the frame
//! `F` is the background `B` in shade, `F ≈ k B` with one factor `k < 1` over a neighbourhood. A
//! pixel of the mask is a shadow pixel when
//! - its brightness ratio `r = (F_r + F_g + F_b + 1) / (B_r + B_g + B_b + 1)` is within
//!   `min_brightness_ratio..max_brightness_ratio` (darker, but not black);
//! - its chromaticity is the background's: `sum_c |F_c / (ΣF + 1) - B_c / (ΣB + 1)|` is at most
//!   `max_chroma_distance` (normalised rgb, so brightness cancels);
//! - the ratio is flat around it: the standard deviation of `r` over its 3x3 neighbourhood (the
//!   neighbours inside the frame) is at most `max_ratio_deviation`. This is what keeps grey and
//!   dark vehicles, whose colour is the road's: a vehicle's edges, windows and lights make the
//!   ratio vary from pixel to pixel; a shadow's interior does not.
//!
//! This complements the cast-shadow peeling of [`crate::castshadow`], which removes the hard,
//! black rim under a vehicle from a known side (its ratio is below this model's range), and the
//! illumination test of [`crate::illumination`], which drops pixels grown by the hysteresis where the
//! texture of the frame and the background correlate. Long soft shadows of a low sun (SBI
//! HighwayI: two to three vehicle widths to the side) are left to this model. Holes it leaves in a
//! vehicle are filled by the segmentation (`holes = "fill"`).
//!
//! Pixel by pixel, the flat grey side of a truck on grey asphalt is what a shadow is. What gives it
//! away is what its removal does to the blob: the truck's cab and rear are left as separate
//! objects, counted apart. So a split guard (`keep_split_blobs`) follows the pixel test: a blob
//! (a connected component of the thresholded mask, shadow pixels included) that the removal breaks
//! into two or more parts of at least `min_split_part_px` pixels keeps all its pixels. A shadow cast
//! beside a vehicle leaves one part and goes; two vehicles joined only by a shadow stay one blob,
//! as they were without this stage.
//!
//! The removed pixels are returned in a second mask so that the background update keeps them at
//! the slow rate on objects: a shadow passing over the road must not darken the background.

use crate::background::Background;
use crate::components::{Connectivity, RunComponents, label_components};
use crate::config::{ConfigError, check_range};
use crate::frame::{FrameError, LabelMap, Mask, RgbFrame, check_same_size};
use serde::{Deserialize, Serialize};

/// Default for [`SoftShadowConfig::enabled`]: off (roadwatch choice, measured with the median
/// bootstrap and the other defaults). On, SBI HighwayI's long soft shadows go (F 0.735 -> 0.871
/// without the split guard, 0.857 with it) and CDnet highway keeps F 0.9504 (0.9510 off), but the
/// counts of the real webcam clip `webcam_tunnelligure.mp4` get worse (9 true; counted 10 off, 12
/// on without the guard): the flat grey side of a truck is, pixel by pixel, what a shadow on grey
/// asphalt is, so trucks fall apart into pieces that are counted apart. The split guard brings the
/// count back to 10, but its event F1 stays below (0.842 against 0.947 off: a dark car in lane 2
/// is lost, a merged pair counted twice), and on the synthetic separated scenes seed 3 counts 23
/// of 24 with 2 identity switches (0 off). Counts come first; set `enabled = true` for a camera
/// with long soft shadows.
pub const DEFAULT_ENABLED: SoftShadowMode = SoftShadowMode::Auto;
/// Default lower bound of the brightness ratio (roadwatch choice: below a quarter of the road's
/// brightness a pixel is a hard cast shadow or a dark vehicle, left to the other stages).
pub const DEFAULT_MIN_BRIGHTNESS_RATIO: f32 = 0.25;
/// Default upper bound of the brightness ratio (roadwatch choice: a shadow darkens by at least 5%).
pub const DEFAULT_MAX_BRIGHTNESS_RATIO: f32 = 0.95;
/// Default bound of the chromaticity distance (sum of the three normalised-rgb differences).
///
/// Measured with the median bootstrap and the other defaults (`roadwatch eval cdnet`, F on SBI
/// HighwayI / CDnet highway; without this stage 0.737 / 0.9510), by chroma bound and ratio
/// deviation: 0.06 and 0.035: 0.860 / 0.9507; **0.06 and 0.04: 0.873 / 0.9504**; 0.06 and 0.045:
/// 0.881 / 0.9501; 0.08 and 0.04: 0.887 / 0.9501; 0.1 and 0.04: 0.888 / 0.9499. Looser bounds take
/// more of SBI's long shadows and more of highway's grey vehicles; the default keeps the margin on
/// both. Both sequences were used to choose it, so both are tuning data. (Measured with the
/// bootstrap reseeding at 1, 2, 4, ... samples; with today's 7, 15, 31 the default gives 0.871 /
/// 0.9504.)
pub const DEFAULT_MAX_CHROMA_DISTANCE: f32 = 0.06;
/// Default bound of the 3x3 standard deviation of the brightness ratio (with
/// [`DEFAULT_MAX_CHROMA_DISTANCE`]'s measurements; 0.03 took SBI to 0.84).
pub const DEFAULT_MAX_RATIO_DEVIATION: f32 = 0.04;

/// Default of [`SoftShadowConfig::min_split_part_px`], processing pixels (roadwatch choice,
/// measured with soft shadows on and the other defaults; SBI HighwayI F / `webcam_tunnelligure.mp4`
/// count of 9 / its event F1: guard off 0.871 / 12 / 0.762; 40 px: 0.843 / 10 / 0.737; 70 px:
/// 0.852 / 10 / 0.737; **100 px: 0.857 / 10 / 0.842**; 140 px: 0.862 / 10 / 0.842; 200 px and
/// 400 px: 0.865 and 0.869 / 12 / 0.762. CDnet highway F 0.9504 throughout. Smaller parts keep
/// more of the shadows that join two vehicles; larger ones let trucks fall apart again).
pub const DEFAULT_MIN_SPLIT_PART_PX: u32 = 100;

/// Whether the soft-shadow stage runs: `false` (never), `true` (always) or `"auto"` (when the
/// first seconds of the scene show long soft shadows, [`SoftShadowVote`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SoftShadowMode {
    /// Never (`enabled = false`).
    Off,
    /// Always (`enabled = true`).
    On,
    /// Decided from the scene (`enabled = "auto"`).
    #[default]
    Auto,
}

impl SoftShadowMode {
    /// The value as written in config files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Off => "false",
            Self::On => "true",
            Self::Auto => "\"auto\"",
        }
    }
}

impl Serialize for SoftShadowMode {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Self::Off => s.serialize_bool(false),
            Self::On => s.serialize_bool(true),
            Self::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for SoftShadowMode {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = SoftShadowMode;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("true, false or \"auto\"")
            }
            fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<Self::Value, E> {
                Ok(if v {
                    SoftShadowMode::On
                } else {
                    SoftShadowMode::Off
                })
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Self::Value, E> {
                if v == "auto" {
                    Ok(SoftShadowMode::Auto)
                } else {
                    Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// Parameters of the soft-shadow model (module documentation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SoftShadowConfig {
    /// Whether the stage runs: `true`, `false` or `"auto"` ([`SoftShadowMode`]).
    pub enabled: SoftShadowMode,
    /// Lowest brightness ratio of a shadow pixel, frame over background.
    pub min_brightness_ratio: f32,
    /// Highest brightness ratio of a shadow pixel.
    pub max_brightness_ratio: f32,
    /// Largest chromaticity distance of a shadow pixel from the background.
    pub max_chroma_distance: f32,
    /// Largest standard deviation of the ratio over the 3x3 neighbourhood.
    pub max_ratio_deviation: f32,
    /// Split guard: when removing the shadow pixels of a blob (a connected component of the
    /// thresholded mask) leaves two or more parts of at least this many pixels, the blob keeps
    /// them (module documentation); 0 switches the guard off.
    pub min_split_part_px: u32,
    /// With `enabled = "auto"`: the stage stays on when the soft-shadow test takes at least this
    /// share of the foreground pixels of the first frames ([`SoftShadowVote`]), 0..=1.
    pub auto_min_share: f32,
}

impl Default for SoftShadowConfig {
    fn default() -> Self {
        Self {
            enabled: DEFAULT_ENABLED,
            min_brightness_ratio: DEFAULT_MIN_BRIGHTNESS_RATIO,
            max_brightness_ratio: DEFAULT_MAX_BRIGHTNESS_RATIO,
            max_chroma_distance: DEFAULT_MAX_CHROMA_DISTANCE,
            max_ratio_deviation: DEFAULT_MAX_RATIO_DEVIATION,
            min_split_part_px: DEFAULT_MIN_SPLIT_PART_PX,
            auto_min_share: DEFAULT_AUTO_MIN_SHARE,
        }
    }
}

impl SoftShadowConfig {
    /// Checks the ranges (ratios in 0..=1 with min < max, distances non-negative).
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "soft_shadow.min_brightness_ratio",
            self.min_brightness_ratio,
            0.0,
            1.0,
        )?;
        check_range(
            "soft_shadow.max_brightness_ratio",
            self.max_brightness_ratio,
            self.min_brightness_ratio,
            1.0,
        )?;
        check_range(
            "soft_shadow.max_chroma_distance",
            self.max_chroma_distance,
            0.0,
            2.0,
        )?;
        check_range(
            "soft_shadow.max_ratio_deviation",
            self.max_ratio_deviation,
            0.0,
            1.0,
        )?;
        check_range("soft_shadow.auto_min_share", self.auto_min_share, 0.0, 1.0)
    }
}

/// Brightness of one pixel plus one (so that black has no zero division).
#[inline]
fn brightness(p: &[u8]) -> f32 {
    f32::from(p[0]) + f32::from(p[1]) + f32::from(p[2]) + 1.0
}

/// Brightness of one background pixel plus one.
#[inline]
fn brightness_bg(p: &[f32]) -> f32 {
    p[0] + p[1] + p[2] + 1.0
}

/// Whether one pixel (frame `f`, background `b`) passes the ratio and chromaticity tests.
#[inline]
fn is_shaded_road(f: &[u8], b: &[f32], cfg: &SoftShadowConfig) -> bool {
    let (lf, lb) = (brightness(f), brightness_bg(b));
    let r = lf / lb;
    if r < cfg.min_brightness_ratio || r > cfg.max_brightness_ratio {
        return false;
    }
    let chroma: f32 = (0..3)
        .map(|c| (f32::from(f[c]) / lf - b[c] / lb).abs())
        .sum();
    chroma <= cfg.max_chroma_distance
}

/// Buffers of the split guard, reused between frames.
#[derive(Debug, Clone)]
pub(crate) struct SoftShadowScratch {
    union: Option<(Mask, LabelMap)>,
    before: RunComponents,
    after: RunComponents,
    area: Vec<u32>,
    parts: Vec<u32>,
}

impl SoftShadowScratch {
    /// Empty buffers.
    pub fn new() -> Self {
        Self {
            union: None,
            before: RunComponents::new(),
            after: RunComponents::new(),
            area: Vec::new(),
            parts: Vec::new(),
        }
    }
}

/// Puts back the removed pixels of every blob (component of `mask | removed`) that the removal
/// split into two or more parts of at least `min_part_px` pixels.
pub(crate) fn keep_split_blobs(
    mask: &mut Mask,
    removed: &mut Mask,
    min_part_px: u32,
    s: &mut SoftShadowScratch,
) -> Result<(), FrameError> {
    if min_part_px == 0 || removed.as_raw().iter().all(|&v| v == 0) {
        return Ok(());
    }
    let (w, h) = mask.size();
    if !matches!(&s.union, Some((u, _)) if u.size() == (w, h)) {
        s.union = Some((Mask::new(w, h), LabelMap::new(w, h)));
    }
    let Some((union, labels)) = s.union.as_mut() else {
        unreachable!("just set")
    };
    for ((u, &m), &r) in union
        .as_raw_mut()
        .iter_mut()
        .zip(mask.as_raw())
        .zip(removed.as_raw())
    {
        *u = m | r;
    }
    let n0 = label_components(union, labels, Connectivity::Eight, &mut s.before)?;
    let n1 = s.after.label_mask(mask, Connectivity::Eight);
    s.area.clear();
    s.area.resize(n1 as usize + 1, 0);
    for (r, &l) in s.after.runs().iter().zip(s.after.labels()) {
        s.area[l as usize] += r.len();
    }
    s.parts.clear();
    s.parts.resize(n0 as usize + 1, 0);
    let lab = labels.as_raw();
    for (r, &l) in s.after.runs().iter().zip(s.after.labels()) {
        let a = &mut s.area[l as usize];
        if *a >= min_part_px {
            // Counted once, at the component's first run.
            *a = 0;
            s.parts[lab[r.y as usize * w as usize + r.start as usize] as usize] += 1;
        }
    }
    if s.parts.iter().all(|&p| p < 2) {
        return Ok(());
    }
    for ((m, r), &l) in mask
        .as_raw_mut()
        .iter_mut()
        .zip(removed.as_raw_mut())
        .zip(lab)
    {
        if *r != 0 && s.parts[l as usize] >= 2 {
            *m = 1;
            *r = 0;
        }
    }
    Ok(())
}

/// Frames with foreground that `enabled = "auto"` measures before it decides (roadwatch choice:
/// 2 s at 30 fps; the stage runs while it measures).
pub const AUTO_FRAMES: u32 = 60;
/// First frame (0-based, of the detector) the vote counts: before the bootstrap's first median
/// (7 samples) the background is the first frame and its vehicles' ghosts are foreground.
pub const AUTO_FIRST_FRAME: u64 = 8;
/// Smallest blob (component of the thresholded mask, shadow pixels included) the vote counts,
/// processing pixels.
pub const AUTO_MIN_BLOB_PX: u32 = 100;
/// Share of a blob the removal must take for the blob to count as mostly shadow.
pub const AUTO_SHADOWED_BLOB_SHARE: f64 = 1.0 / 3.0;
/// Default of [`SoftShadowConfig::auto_min_share`].
pub const DEFAULT_AUTO_MIN_SHARE: f32 = 0.15;

/// The measurement of `enabled = "auto"`: over the first [`AUTO_FRAMES`] frames with foreground
/// (from [`AUTO_FIRST_FRAME`] on), how much of the thresholded foreground the soft-shadow test
/// (with its split guard) takes, by pixels and by blobs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SoftShadowVote {
    /// Frames with foreground counted.
    pub frames: u32,
    /// Foreground pixels (kept and removed).
    pub foreground_px: u64,
    /// Removed pixels.
    pub removed_px: u64,
    /// Blobs of at least [`AUTO_MIN_BLOB_PX`] pixels.
    pub blobs: u64,
    /// Those of them the removal took at least [`AUTO_SHADOWED_BLOB_SHARE`] of.
    pub shadowed_blobs: u64,
}

impl SoftShadowVote {
    /// Adds one frame: `kept` the mask after the removal, `removed` the removed pixels.
    pub(crate) fn add(
        &mut self,
        kept: &Mask,
        removed: &Mask,
        s: &mut SoftShadowScratch,
    ) -> Result<(), FrameError> {
        check_same_size(kept.size(), removed.size())?;
        let (w, h) = kept.size();
        if !matches!(&s.union, Some((u, _)) if u.size() == (w, h)) {
            s.union = Some((Mask::new(w, h), LabelMap::new(w, h)));
        }
        let Some((union, _)) = s.union.as_mut() else {
            unreachable!("just set")
        };
        let (mut fg, mut rm) = (0u64, 0u64);
        for ((u, &k), &r) in union
            .as_raw_mut()
            .iter_mut()
            .zip(kept.as_raw())
            .zip(removed.as_raw())
        {
            *u = k | r;
            fg += u64::from(*u != 0);
            rm += u64::from(r != 0);
        }
        if fg == 0 {
            return Ok(());
        }
        self.frames += 1;
        self.foreground_px += fg;
        self.removed_px += rm;
        let n = s.before.label_mask(union, Connectivity::Eight) as usize;
        s.area.clear();
        s.area.resize(n + 1, 0);
        s.parts.clear();
        s.parts.resize(n + 1, 0);
        let r = removed.as_raw();
        for (run, &l) in s.before.runs().iter().zip(s.before.labels()) {
            let i = run.y as usize * w as usize;
            s.area[l as usize] += run.len();
            s.parts[l as usize] += r[i + run.start as usize..i + run.end as usize]
                .iter()
                .map(|&v| u32::from(v != 0))
                .sum::<u32>();
        }
        for (&a, &p) in s.area.iter().zip(&s.parts).skip(1) {
            if a >= AUTO_MIN_BLOB_PX {
                self.blobs += 1;
                if f64::from(p) >= AUTO_SHADOWED_BLOB_SHARE * f64::from(a) {
                    self.shadowed_blobs += 1;
                }
            }
        }
        Ok(())
    }

    /// The share of the foreground pixels the test took.
    pub fn share(&self) -> f64 {
        self.removed_px as f64 / self.foreground_px.max(1) as f64
    }

    /// The share of the blobs that were mostly shadow.
    pub fn blob_share(&self) -> f64 {
        self.shadowed_blobs as f64 / self.blobs.max(1) as f64
    }

    /// The decision once [`AUTO_FRAMES`] frames have been counted (`None` before): on when the
    /// share of the foreground pixels the test took is at least `min_share`.
    pub fn decide(&self, min_share: f32) -> Option<bool> {
        (self.frames >= AUTO_FRAMES).then(|| self.share() >= f64::from(min_share))
    }
}

/// Removes the soft-shadow pixels from `mask` and marks them in `removed` (cleared first), both
/// of the frame's size.
pub fn remove_soft_shadows(
    frame: &RgbFrame,
    bg: &Background,
    mask: &mut Mask,
    removed: &mut Mask,
    cfg: &SoftShadowConfig,
) -> Result<(), FrameError> {
    check_same_size(frame.size(), bg.size())?;
    check_same_size(frame.size(), mask.size())?;
    check_same_size(frame.size(), removed.size())?;
    removed.fill(0);
    if cfg.enabled == SoftShadowMode::Off {
        return Ok(());
    }
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let f = frame.as_raw();
    let b = bg.as_raw();
    let ratio = |x: usize, y: usize| {
        let i = 3 * (y * w + x);
        brightness(&f[i..i + 3]) / brightness_bg(&b[i..i + 3])
    };
    let max_var = cfg.max_ratio_deviation * cfg.max_ratio_deviation;
    let m = mask.as_raw_mut();
    let out = removed.as_raw_mut();
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(1), (y + 1).min(h - 1));
        for x in 0..w {
            let i = y * w + x;
            if m[i] == 0 {
                continue;
            }
            if !is_shaded_road(&f[3 * i..3 * i + 3], &b[3 * i..3 * i + 3], cfg) {
                continue;
            }
            let (x0, x1) = (x.saturating_sub(1), (x + 1).min(w - 1));
            let (mut sum, mut sum2, mut n) = (0f32, 0f32, 0f32);
            for yy in y0..=y1 {
                for xx in x0..=x1 {
                    let r = ratio(xx, yy);
                    sum += r;
                    sum2 += r * r;
                    n += 1.0;
                }
            }
            let mean = sum / n;
            let var = (sum2 / n - mean * mean).max(0.0);
            if var <= max_var {
                m[i] = 0;
                out[i] = 1;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame of `w x h` grey `v` with the rectangle `[x0, x1) x [y0, y1)` painted by `paint`.
    fn scene(w: u32, h: u32, v: u8, paint: impl Fn(u32, u32) -> Option<[u8; 3]>) -> RgbFrame {
        let mut f = RgbFrame::from_raw(w, h, vec![v; (w * h * 3) as usize]).unwrap();
        for y in 0..h {
            for x in 0..w {
                if let Some(p) = paint(x, y) {
                    f.put_pixel(x, y, p);
                }
            }
        }
        f
    }

    /// The default bounds, switched on.
    fn on() -> SoftShadowConfig {
        SoftShadowConfig {
            enabled: SoftShadowMode::On,
            ..SoftShadowConfig::default()
        }
    }

    fn full_mask(w: u32, h: u32) -> Mask {
        Mask::from_raw(w, h, vec![1; (w * h) as usize]).unwrap()
    }

    #[test]
    fn a_long_flat_shadow_leaves_the_mask_and_is_marked() {
        // Road of (120, 118, 115); a shadow at 60% brightness over x in 5..25 of a 30x10 frame.
        let road = scene(30, 10, 0, |_, _| Some([120, 118, 115]));
        let shaded = scene(30, 10, 0, |x, _| {
            Some(if (5..25).contains(&x) {
                [72, 71, 69]
            } else {
                [120, 118, 115]
            })
        });
        let bg = Background::from_frame(&road);
        let mut mask = full_mask(30, 10);
        let mut removed = Mask::new(30, 10);
        remove_soft_shadows(&shaded, &bg, &mut mask, &mut removed, &on()).unwrap();
        for y in 0..10 {
            for x in 6..24 {
                assert_eq!(mask.get(x, y), 0, "shadow pixel ({x}, {y}) kept");
                assert_eq!(removed.get(x, y), 1);
            }
            // Unshaded pixels fail the ratio test and stay.
            assert_eq!(mask.get(0, y), 1);
            assert_eq!(mask.get(29, y), 1);
        }
    }

    #[test]
    fn a_grey_vehicle_with_texture_stays() {
        // A grey "vehicle" as dark as a shadow on average, with the road's colour, but striped
        // (windows, panels): the ratio varies from pixel to pixel.
        let road = scene(30, 10, 0, |_, _| Some([120, 118, 115]));
        let car = scene(30, 10, 0, |x, y| {
            Some(if (5..25).contains(&x) {
                if (x + y) % 2 == 0 {
                    [90, 88, 86]
                } else {
                    [60, 59, 57]
                }
            } else {
                [120, 118, 115]
            })
        });
        let bg = Background::from_frame(&road);
        let mut mask = full_mask(30, 10);
        let mut removed = Mask::new(30, 10);
        remove_soft_shadows(&car, &bg, &mut mask, &mut removed, &on()).unwrap();
        for y in 0..10 {
            for x in 5..25 {
                assert_eq!(mask.get(x, y), 1, "vehicle pixel ({x}, {y}) removed");
            }
        }
        assert!(removed.as_raw().iter().all(|&v| v == 0));
    }

    #[test]
    fn a_coloured_vehicle_stays_and_a_black_one_too() {
        let road = scene(20, 6, 0, |_, _| Some([120, 118, 115]));
        let bg = Background::from_frame(&road);
        for colour in [[110, 40, 30], [10, 10, 10]] {
            let car = scene(20, 6, 0, |_, _| Some(colour));
            let mut mask = full_mask(20, 6);
            let mut removed = Mask::new(20, 6);
            remove_soft_shadows(&car, &bg, &mut mask, &mut removed, &on()).unwrap();
            assert!(mask.as_raw().iter().all(|&v| v == 1), "{colour:?} removed");
        }
    }

    #[test]
    fn pixels_outside_the_mask_are_never_marked_and_disabled_does_nothing() {
        let road = scene(10, 4, 0, |_, _| Some([120, 118, 115]));
        let shaded = scene(10, 4, 0, |_, _| Some([72, 71, 69]));
        let bg = Background::from_frame(&road);
        let mut mask = Mask::new(10, 4);
        mask.set(3, 2, 1);
        let mut removed = Mask::new(10, 4);
        remove_soft_shadows(&shaded, &bg, &mut mask, &mut removed, &on()).unwrap();
        assert_eq!(removed.as_raw().iter().filter(|&&v| v == 1).count(), 1);
        assert_eq!(removed.get(3, 2), 1);
        let mut mask = full_mask(10, 4);
        let off = SoftShadowConfig {
            enabled: SoftShadowMode::Off,
            ..SoftShadowConfig::default()
        };
        remove_soft_shadows(&shaded, &bg, &mut mask, &mut removed, &off).unwrap();
        assert!(mask.as_raw().iter().all(|&v| v == 1));
        assert!(removed.as_raw().iter().all(|&v| v == 0));
    }

    /// Runs the pixel test and the split guard with parts of at least `min_part` pixels.
    fn guarded(frame: &RgbFrame, bg: &Background, min_part: u32) -> (Mask, Mask) {
        let (w, h) = frame.size();
        let mut mask = full_mask(w, h);
        let mut removed = Mask::new(w, h);
        remove_soft_shadows(frame, bg, &mut mask, &mut removed, &on()).unwrap();
        let mut s = SoftShadowScratch::new();
        keep_split_blobs(&mut mask, &mut removed, min_part, &mut s).unwrap();
        (mask, removed)
    }

    /// A 40x10 road, white blocks (vehicles) where `vehicle(x)`, flat 60% shadow elsewhere on
    /// `x in shade`.
    fn vehicles_and_shade(vehicle: impl Fn(u32) -> bool, shade: std::ops::Range<u32>) -> RgbFrame {
        scene(40, 10, 0, |x, _| {
            Some(if vehicle(x) {
                [250, 250, 250]
            } else if shade.contains(&x) {
                [72, 71, 69]
            } else {
                [120, 118, 115]
            })
        })
    }

    #[test]
    fn the_split_guard_keeps_a_blob_that_removal_would_break() {
        let road = scene(40, 10, 0, |_, _| Some([120, 118, 115]));
        let bg = Background::from_frame(&road);
        // Two 10x10 "cab" and "rear" blocks joined by a flat grey 20-pixel body: removing the
        // body would leave two parts of 100 pixels.
        let truck = vehicles_and_shade(|x| !(10..30).contains(&x), 10..30);
        let (mask, removed) = guarded(&truck, &bg, 50);
        assert!(
            mask.as_raw().iter().all(|&v| v == 1),
            "the truck fell apart"
        );
        assert!(removed.as_raw().iter().all(|&v| v == 0));
        // Parts (110 pixels: the body's edge columns fail the flat-ratio test) smaller than the
        // guard's size: the removal stands.
        let (mask, removed) = guarded(&truck, &bg, 200);
        assert_eq!(mask.get(20, 5), 0);
        assert_eq!(removed.get(20, 5), 1);
        // One vehicle with its shadow beside it: one part is left, the shadow goes.
        let (mask, removed) = guarded(&vehicles_and_shade(|x| x < 10, 10..40), &bg, 50);
        assert_eq!(mask.get(5, 5), 1);
        assert_eq!((mask.get(20, 5), removed.get(20, 5)), (0, 1));
        // The guard switched off (0): the truck's body goes.
        let (mask, _) = guarded(&truck, &bg, 0);
        assert_eq!(mask.get(20, 5), 0);
    }

    #[test]
    fn ranges_are_checked_naming_the_key() {
        let bad = SoftShadowConfig {
            max_brightness_ratio: 0.1,
            ..SoftShadowConfig::default()
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("soft_shadow.max_brightness_ratio"), "{e}");
        assert!(SoftShadowConfig::default().validate().is_ok());
    }
}
