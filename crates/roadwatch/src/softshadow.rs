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
//! Pixel by pixel, too, the flat grey side of a truck hides the road where a shadow keeps it: a
//! texture guard (`min_texture_correlation`, in `softshadow/texture.rs`) follows the
//! pixel test and puts back every connected region of removed pixels whose luminance gradients
//! do not correlate with the background's (the correlation pooled over the region, so that the
//! noise of one pixel does not decide); a region whose background has no texture to compare
//! (`min_background_gradient`) keeps the pixel test's decision.
//!
//! Pixel by pixel, and under compression by texture too, the flat glass or body band of a grey
//! vehicle is what a shadow is; where it lies is not: an enclosure guard
//! (`softshadow/enclosure.rs`) puts back every region of removed pixels that the thresholded
//! mask surrounds a few pixels past its outline (a vehicle's band lies between the vehicle's
//! other parts; a shadow lies on the road, and past its rim is the lit road).
//!
//! The removed pixels are returned in a second mask so that the background update keeps them at
//! the slow rate on objects: a shadow passing over the road must not darken the background. So
//! does the shadow's rim, the thresholded pixels within [`RIM_PX`] of the removed ones that the
//! pixel test cannot take and the cleaning removes (`softshadow/rim.rs`).
//!
//! Whether a scene has long soft shadows is measured in its first seconds ([`SoftShadowVote`]:
//! the share of the thresholded foreground the test takes, and how the removed parts lie beside
//! the kept ones). With `enabled = "auto"` the stage runs while it measures, with
//! the enclosure guard's strict ring (`measuring_ring_px`), and from then on when that share is
//! at least `auto_min_share` (the default; see [`DEFAULT_ENABLED`] for the figures); with
//! `false` the measurement is only reported in the run's summary.

use crate::background::Background;
use crate::components::{Connectivity, RunComponents, label_components};
use crate::config::{ConfigError, check_range};
use crate::frame::{FrameError, LabelMap, Mask, RgbFrame, check_same_size};
use serde::{Deserialize, Serialize};

mod enclosure;
mod rim;
mod texture;
pub(crate) use enclosure::keep_enclosed_regions;
pub use rim::RIM_PX;
pub(crate) use rim::hold_shadow_rims;
pub(crate) use texture::keep_untextured_regions;

/// Default for [`SoftShadowConfig::enabled`]: off, with the scene measured and reported
/// (roadwatch choice, measured with the replay bootstrap and the other defaults).
///
/// `"auto"` ([`SoftShadowVote`]) tells the scenes apart by the share of the foreground the test
/// takes in the first frames: SBI HighwayI 0.212 (on), CDnet highway 0.001,
/// `highway_bgslibrary.avi` 0.002, `webcam_foreste.mp4` 0.064, `webcam_tunnelligure.mp4` 0.075
/// (off); the synthetic suites: plain, JPEG, sway, first frame, queue and distance at most 0.071
/// (off), the cast-shadow scenes (a flat shadow at 0.55 of the road beside each vehicle)
/// 0.236-0.311 (on). Running the stage while it measures cost one JPEG scene 5 identity switches
/// before the enclosure guard (a grey car's flat glass or body band taken for a shadow, so the car
/// fell in two after the cleaning); not running it costs SBI (F 0.8342). With the guard's strict
/// ring while measuring ([`DEFAULT_MEASURING_RING_PX`], [`DEFAULT_MEASURING_MAX_ENCLOSURE`]) and
/// the wider one after a decision for the stage ([`DEFAULT_ENCLOSURE_RING_PX`]), `"auto"` gives
/// SBI HighwayI F 0.8526 (0.735 off), CDnet highway 0.9580 (as off), and every passing
/// generalisation condition (plain, cast shadow, sway, JPEG, jitter, distance) 0 identity
/// switches; on the helper branch it was measured on, `webcam_foreste.mp4` counted 1 of 3 (event
/// F1 0.500) against 2 of 3 (0.800) off (the scene is decided off, but the stage ran while it was
/// measured). With the split of merged vehicles and the stopped-track margin (both defaults since
/// 2026-12-21) and `eval cdnet` detecting as `run` does, `"auto"` is the default: SBI HighwayI
/// F 0.7459 off -> **0.8671**, and every other scorecard row the same as off (CDnet highway
/// 0.9579; highway_bgslibrary.avi y110 26/28 F1 0.889, y170 26/27 F1 0.943; webcam_foreste 2/3
/// F1 0.800; webcam_tunnelligure 8/9 F1 0.824), with the generalisation suite's passing
/// conditions unchanged. Measuring without running the stage (`auto_while_measuring = false`)
/// gives SBI 0.8479.
///
/// `true` is not the default either: with it the JPEG condition has 8 identity switches (13
/// before the enclosure guard, 0 off), its vehicles being narrow enough (12 px) that the 4 px ring
/// reaches past their sides; SBI HighwayI F 0.8556 (0.8549 before the guard).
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

/// Default of [`SoftShadowConfig::min_texture_correlation`] (roadwatch choice, measured with
/// `enabled = true` and the other defaults; the guard off (-1) / 0.0 / 0.1 / 0.3: SBI HighwayI F
/// 0.8565 / **0.8528** / 0.8430 / 0.7828; at 0.0 CDnet highway F 0.9576 (0.9580 with the stage
/// off), `highway_bgslibrary.avi` y110 24 of 28 (event F1 0.846) and y170 26 of 27 (0.943),
/// `webcam_foreste.mp4` 2 of 3 (0.800), all as with the stage off, and `webcam_tunnelligure.mp4`
/// 9 of 9 at event F1 0.778 as off, against 0.667 with the guard off: the flat truck sides stay.
/// Tuned on SBI; the others held out. On SBI the regions the pixel test takes spread over the
/// whole range (over 440 frames, pixels of regions by correlation: below 0, 48k of which 57%
/// vehicle; 0-0.1, 96k, 29%; 0.1-0.3, 496k, 15%; above 0.3, 460k, 12%): its soft shadows keep
/// the road's streaks only weakly, so the bound stays low, where flat surfaces are).
pub const DEFAULT_MIN_TEXTURE_CORRELATION: f32 = 0.0;
/// Default of [`SoftShadowConfig::min_background_gradient`], grey levels of `R + G + B` per
/// pixel (roadwatch choice, not swept: on SBI HighwayI no region the pixel test takes is below 2
/// and 22 of 5,875 are below 4; the synthetic roads' grain is about 10).
pub const DEFAULT_MIN_BACKGROUND_GRADIENT: f32 = 4.0;

/// Default of [`SoftShadowConfig::enclosure_ring_px`] (roadwatch choice, measured with the
/// stage on). Over the regions the stage removed (without this guard), by the share of the
/// pixels 3 or 4 px past them that are in the thresholded mask, against the truth (a pixel in a
/// true vehicle box, or in SBI HighwayI's ground-truth foreground): the synthetic JPEG and
/// cast-shadow scenes (seeds 1, 5, 6, 8, 10 and 1-3) have sharp shadows, and a ring of 3 px at
/// more than 0.6 takes back 98-99% of the removed vehicle pixels and none of the shadows'; on
/// SBI HighwayI the soft shadows' penumbrae are wider, and the same ring also takes back 63% of
/// the shadow pixels (F 0.788); at 4 px and 0.5 it takes back 86% of SBI's removed vehicle
/// pixels and 9% of its shadow pixels (F 0.8556, 0.8549 without the guard), but only 70-89% of
/// the JPEG scenes' removed vehicle pixels (8 identity switches, 13 without the guard).
pub const DEFAULT_ENCLOSURE_RING_PX: u32 = 4;
/// Default of [`SoftShadowConfig::measuring_ring_px`] (roadwatch choice: one past a shadow's
/// rim, [`RIM_PX`]: before the scene has shown long soft shadows, nothing the foreground
/// surrounds goes; see [`DEFAULT_ENCLOSURE_RING_PX`]).
pub const DEFAULT_MEASURING_RING_PX: u32 = RIM_PX + 1;
/// Default of [`SoftShadowConfig::max_enclosure`] (roadwatch choice: SBI HighwayI F 0.8556 with
/// `enabled = true` at 0.5 and at 0.8, but at 0.8 one synthetic cast-shadow scene with `"auto"`
/// had 2 identity switches after the decision, 0 at 0.5).
pub const DEFAULT_MAX_ENCLOSURE: f32 = 0.5;
/// Default of [`SoftShadowConfig::measuring_max_enclosure`] (roadwatch choice; with `"auto"` and
/// the measuring ring of 3 px, SBI HighwayI F by this bound: 0.5: 0.8393, 0.6: 0.8430, 0.7:
/// 0.8495, 0.8: 0.8526 (with `max_enclosure` 0.8 as well); the JPEG condition 0 identity
/// switches at 0.5, 0.7 and 0.8).
pub const DEFAULT_MEASURING_MAX_ENCLOSURE: f32 = 0.8;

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
    /// Texture guard: a region of removed pixels whose gradient correlation with the background
    /// is at most this is put back (module documentation); -1 switches the guard off.
    pub min_texture_correlation: f32,
    /// Texture guard: the root mean square background gradient (`R + G + B`, central
    /// differences) a region needs for its texture to be compared; below it the pixel test
    /// stands.
    pub min_background_gradient: f32,
    /// Enclosure guard: the distance from a region of removed pixels of the ring it is judged
    /// by, pixels (1..=8).
    pub enclosure_ring_px: u32,
    /// Enclosure guard with `enabled = "auto"` while the scene is measured: the distance of the
    /// ring then, pixels (1..=8).
    pub measuring_ring_px: u32,
    /// Enclosure guard with `enabled = "auto"` while the scene is measured: the bound then,
    /// 0..=1 (as `max_enclosure`).
    pub measuring_max_enclosure: f32,
    /// Enclosure guard: a region of removed pixels whose ring is more than this share in the
    /// thresholded mask is put back (module documentation), 0..=1; 1 switches the guard off.
    pub max_enclosure: f32,
    /// With `enabled = "auto"`: the stage stays on when the soft-shadow test takes at least this
    /// share of the foreground pixels of the first frames ([`SoftShadowVote`]), 0..=1.
    pub auto_min_share: f32,
    /// With `enabled = "auto"`: whether the stage runs while the first frames are measured.
    pub auto_while_measuring: bool,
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
            min_texture_correlation: DEFAULT_MIN_TEXTURE_CORRELATION,
            min_background_gradient: DEFAULT_MIN_BACKGROUND_GRADIENT,
            enclosure_ring_px: DEFAULT_ENCLOSURE_RING_PX,
            measuring_ring_px: DEFAULT_MEASURING_RING_PX,
            measuring_max_enclosure: DEFAULT_MEASURING_MAX_ENCLOSURE,
            max_enclosure: DEFAULT_MAX_ENCLOSURE,
            auto_min_share: DEFAULT_AUTO_MIN_SHARE,
            auto_while_measuring: DEFAULT_AUTO_WHILE_MEASURING,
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
        check_range(
            "soft_shadow.min_texture_correlation",
            self.min_texture_correlation,
            -1.0,
            1.0,
        )?;
        check_range(
            "soft_shadow.min_background_gradient",
            self.min_background_gradient,
            0.0,
            1530.0,
        )?;
        check_range(
            "soft_shadow.enclosure_ring_px",
            self.enclosure_ring_px,
            1,
            8,
        )?;
        check_range(
            "soft_shadow.measuring_ring_px",
            self.measuring_ring_px,
            1,
            8,
        )?;
        check_range("soft_shadow.max_enclosure", self.max_enclosure, 0.0, 1.0)?;
        check_range(
            "soft_shadow.measuring_max_enclosure",
            self.measuring_max_enclosure,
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
    /// Per blob of the vote: sums of x and y and the count of its kept, then its removed pixels.
    sums: Vec<[f64; 6]>,
    /// Per region of the texture guard: its gradient sums.
    texture: Vec<texture::TextureSums>,
    /// The removed pixels grown by [`RIM_PX`] (`rim.rs`).
    rim: Option<Mask>,
    /// Per pixel near the removed ones, its distance from the nearest region (`enclosure.rs`).
    dist: Vec<u8>,
    /// Per pixel near the removed ones, the label of that region.
    nearest: Vec<u32>,
    /// Per region, its ring's pixels and those of them in the mask.
    ring: Vec<[u32; 2]>,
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
            sums: Vec::new(),
            texture: Vec::new(),
            rim: None,
            dist: Vec::new(),
            nearest: Vec::new(),
            ring: Vec::new(),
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

/// Frames with foreground that `enabled = "auto"` (or `false`, to report it) measures before it
/// decides (roadwatch choice: 2 s at 30 fps).
pub const AUTO_FRAMES: u32 = 60;
/// First frame (0-based, of the detector) the vote counts: before the bootstrap's first median
/// (7 samples) the background is the first frame and its vehicles' ghosts are foreground.
pub const AUTO_FIRST_FRAME: u64 = 8;
/// Smallest blob (component of the thresholded mask, shadow pixels included) the vote counts,
/// processing pixels.
pub const AUTO_MIN_BLOB_PX: u32 = 100;
/// Share of a blob the removal must take for the blob to count as mostly shadow.
pub const AUTO_SHADOWED_BLOB_SHARE: f64 = 1.0 / 3.0;
/// Default of [`SoftShadowConfig::auto_min_share`] (roadwatch choice: between the real scenes
/// without long shadows, at most 0.075, and SBI HighwayI's 0.212; figures at [`DEFAULT_ENABLED`]).
pub const DEFAULT_AUTO_MIN_SHARE: f32 = 0.15;
/// Default of [`SoftShadowConfig::auto_while_measuring`] (before the enclosure guard, SBI
/// HighwayI with `"auto"`: F 0.8565 running it, 0.8342 not; one synthetic JPEG scene: 5 identity
/// switches running it, 0 not; with the guard's measuring ring, 0 running it).
pub const DEFAULT_AUTO_WHILE_MEASURING: bool = true;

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
    /// Shadowed blobs whose removed part lies to one side of the kept part: the centre of the
    /// removed pixels at least [`AUTO_MIN_OFFSET`] times the square root of the blob's area from
    /// the centre of the kept ones.
    pub offset_blobs: u64,
    /// The sum over those blobs of the unit vectors from the kept centre to the removed centre
    /// (x right, y down).
    pub offset_sum: [f64; 2],
    /// The sum over those blobs of the removed pixels over the kept ones.
    pub offset_ratio_sum: f64,
}

/// Smallest distance between the centres of a blob's removed and kept pixels, relative to the
/// square root of its area, for the removed part to lie to one side ([`SoftShadowVote`]).
pub const AUTO_MIN_OFFSET: f64 = 0.25;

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
        s.sums.clear();
        s.sums.resize(n + 1, [0.0; 6]);
        let r = removed.as_raw();
        for (run, &l) in s.before.runs().iter().zip(s.before.labels()) {
            let i = run.y as usize * w as usize;
            let l = l as usize;
            s.area[l] += run.len();
            let y = f64::from(run.y);
            for x in run.start..run.end {
                let k = if r[i + x as usize] != 0 { 3 } else { 0 };
                let t = &mut s.sums[l];
                t[k] += f64::from(x);
                t[k + 1] += y;
                t[k + 2] += 1.0;
            }
            s.parts[l] = s.sums[l][5] as u32;
        }
        for ((&a, &p), t) in s.area.iter().zip(&s.parts).zip(&s.sums).skip(1) {
            if a < AUTO_MIN_BLOB_PX {
                continue;
            }
            self.blobs += 1;
            if f64::from(p) < AUTO_SHADOWED_BLOB_SHARE * f64::from(a) {
                continue;
            }
            self.shadowed_blobs += 1;
            if t[2] == 0.0 {
                continue;
            }
            let dx = t[3] / t[5] - t[0] / t[2];
            let dy = t[4] / t[5] - t[1] / t[2];
            let len = dx.hypot(dy);
            if len >= AUTO_MIN_OFFSET * f64::from(a).sqrt() {
                self.offset_blobs += 1;
                self.offset_sum[0] += dx / len;
                self.offset_sum[1] += dy / len;
                self.offset_ratio_sum += t[5] / t[2];
            }
        }
        Ok(())
    }

    /// The share of the foreground pixels the test took.
    pub fn share(&self) -> f64 {
        self.removed_px as f64 / self.foreground_px.max(1) as f64
    }

    /// How consistently the removed parts lie on one side of the kept ones: the length of the
    /// mean unit vector over [`SoftShadowVote::offset_blobs`], 0..=1 (1: every shadow on the same
    /// side, as a low sun casts them; near 0: no preferred side).
    pub fn side_consistency(&self) -> f64 {
        self.offset_sum[0].hypot(self.offset_sum[1]) / self.offset_blobs.max(1) as f64
    }

    /// The mean over [`SoftShadowVote::offset_blobs`] of the removed pixels over the kept ones:
    /// how long the shadows are beside the vehicles (a low sun: several times the vehicle).
    pub fn mean_offset_ratio(&self) -> f64 {
        self.offset_ratio_sum / self.offset_blobs.max(1) as f64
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
mod tests;
