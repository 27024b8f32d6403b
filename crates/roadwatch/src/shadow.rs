//! Cast-shadow suppression: a foreground pixel whose colour is a darker copy of the background is
//! a shadow, not an object (CDnet labels cast shadows as negatives).
//!
//! After Horprasert, Harwood and Davis (1999): with `F` the frame colour and `B` the background colour,
//! the brightness ratio is `alpha = F.B / B.B` (the scale of `B` closest to `F`) and the chromaticity
//! distortion is `|F - alpha B| / |B|` (how far `F` is from the line through `B`, relative to the
//! background's brightness). A pixel is a shadow when
//! `min_brightness_ratio <= alpha <= max_brightness_ratio` and the distortion is at most
//! `max_chroma_distortion`.

use crate::background::Background;
use crate::config::{ConfigError, check_range};
use crate::frame::{FrameError, Mask, RgbFrame, check_same_size};
use serde::{Deserialize, Serialize};

/// Default: shadow suppression off (roadwatch choice, measured on CDnet highway: its hard shadows
/// keep only 10-25% of the road's brightness, as dark as the dark vehicles and windows, so every
/// colour test tried (brightness ratio, chromaticity distortion, blue shift) removed more vehicle
/// pixels than shadow pixels; enabling the values below lowers F from 0.951 to 0.842).
pub const DEFAULT_SHADOW_ENABLED: bool = false;
/// Default lowest brightness ratio of a shadow, 0..=1 (roadwatch choice: hard shadows on asphalt
/// keep about half of the light; darker pixels are left to be objects).
pub const DEFAULT_MIN_BRIGHTNESS_RATIO: f32 = 0.45;
/// Default highest brightness ratio of a shadow, 0..=1 (roadwatch choice: a pixel must be at least
/// 10% darker than the background to count as a shadow).
pub const DEFAULT_MAX_BRIGHTNESS_RATIO: f32 = 0.9;
/// Default largest relative chromaticity distortion of a shadow, dimensionless (roadwatch choice:
/// a shadow keeps the hue of grey asphalt within a few percent; coloured vehicles do not).
pub const DEFAULT_MAX_CHROMA_DISTORTION: f32 = 0.06;

/// Configuration of shadow suppression.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShadowConfig {
    /// Whether shadows are removed from the mask.
    pub enabled: bool,
    /// Lowest brightness ratio `alpha` of a shadow, 0..=1.
    pub min_brightness_ratio: f32,
    /// Highest brightness ratio `alpha` of a shadow, `min_brightness_ratio..=1`.
    pub max_brightness_ratio: f32,
    /// Largest chromaticity distortion `|F - alpha B| / |B|` of a shadow, 0..=1.
    pub max_chroma_distortion: f32,
}

impl Default for ShadowConfig {
    fn default() -> Self {
        Self {
            enabled: DEFAULT_SHADOW_ENABLED,
            min_brightness_ratio: DEFAULT_MIN_BRIGHTNESS_RATIO,
            max_brightness_ratio: DEFAULT_MAX_BRIGHTNESS_RATIO,
            max_chroma_distortion: DEFAULT_MAX_CHROMA_DISTORTION,
        }
    }
}

impl ShadowConfig {
    /// Checks the ranges and that the brightness bounds are ordered.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "shadow.min_brightness_ratio",
            self.min_brightness_ratio,
            0.0,
            1.0,
        )?;
        check_range(
            "shadow.max_brightness_ratio",
            self.max_brightness_ratio,
            self.min_brightness_ratio,
            1.0,
        )?;
        check_range(
            "shadow.max_chroma_distortion",
            self.max_chroma_distortion,
            0.0,
            1.0,
        )
    }
}

/// Whether the colour `f` over the background colour `b` looks like a cast shadow.
#[inline]
pub fn is_shadow(f: [f32; 3], b: [f32; 3], cfg: &ShadowConfig) -> bool {
    let bb = b[0] * b[0] + b[1] * b[1] + b[2] * b[2];
    if bb < 1.0 {
        return false; // a black background cannot get darker
    }
    let alpha = (f[0] * b[0] + f[1] * b[1] + f[2] * b[2]) / bb;
    if !(alpha >= cfg.min_brightness_ratio && alpha <= cfg.max_brightness_ratio) {
        return false;
    }
    let e = [
        f[0] - alpha * b[0],
        f[1] - alpha * b[1],
        f[2] - alpha * b[2],
    ];
    let ee = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    let t = cfg.max_chroma_distortion;
    ee <= t * t * bb
}

/// Clears the mask pixels of `mask` that [`is_shadow`] says are shadows; does nothing unless
/// `cfg.enabled`. `frame`, `bg` and `mask` must have the same size.
pub fn suppress_shadows(
    frame: &RgbFrame,
    bg: &Background,
    mask: &mut Mask,
    cfg: &ShadowConfig,
) -> Result<(), FrameError> {
    check_same_size(bg.size(), frame.size())?;
    check_same_size(bg.size(), mask.size())?;
    if !cfg.enabled {
        return Ok(());
    }
    let f = frame.as_raw();
    let b = bg.as_raw();
    for (i, m) in mask.as_raw_mut().iter_mut().enumerate() {
        if *m == 0 {
            continue;
        }
        let fp = [f[3 * i] as f32, f[3 * i + 1] as f32, f[3 * i + 2] as f32];
        let bp = [b[3 * i], b[3 * i + 1], b[3 * i + 2]];
        if is_shadow(fp, bp, cfg) {
            *m = 0;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn darker_copy_is_removed_and_coloured_object_kept() {
        let bg = Background::from_frame(&RgbFrame::from_raw(4, 1, vec![120; 12]).unwrap());
        #[rustfmt::skip]
        let f = RgbFrame::from_raw(4, 1, vec![
            72, 72, 72,    // alpha 0.6, no distortion: shadow
            30, 30, 30,    // alpha 0.25: too dark, an object
            120, 40, 40,   // alpha 0.556 but red: distortion 0.31, an object
            72, 72, 72,    // shadow colour but not in the mask: stays 0
        ]).unwrap();
        let mut m = Mask::from_raw(4, 1, vec![1, 1, 1, 0]).unwrap();
        let on = ShadowConfig {
            enabled: true,
            ..Default::default()
        };
        suppress_shadows(&f, &bg, &mut m, &on).unwrap();
        assert_eq!(m.as_raw(), &[0, 1, 1, 0]);
        let mut m2 = Mask::from_raw(4, 1, vec![1, 1, 1, 0]).unwrap();
        let off = ShadowConfig {
            enabled: false,
            ..Default::default()
        };
        suppress_shadows(&f, &bg, &mut m2, &off).unwrap();
        assert_eq!(m2.as_raw(), &[1, 1, 1, 0]);
    }

    #[test]
    fn brightness_and_distortion_by_hand() {
        let cfg = ShadowConfig::default();
        // F = (60, 66, 60) over B = (100, 100, 100): alpha = 186/300 = 0.62;
        // e = (-2, 4, -2), |e|^2 = 24, |B|^2 = 30000 -> distortion sqrt(0.0008) = 0.028 <= 0.06.
        assert!(is_shadow([60.0, 66.0, 60.0], [100.0; 3], &cfg));
        // F = (60, 80, 60): alpha = 0.6667, e = (-6.67, 13.33, -6.67), |e|^2 = 266.7,
        // distortion sqrt(266.7/30000) = 0.094 > 0.06.
        assert!(!is_shadow([60.0, 80.0, 60.0], [100.0; 3], &cfg));
        // Brighter than the background: never a shadow.
        assert!(!is_shadow([110.0; 3], [100.0; 3], &cfg));
        assert!(
            ShadowConfig {
                min_brightness_ratio: 0.9,
                max_brightness_ratio: 0.5,
                ..cfg
            }
            .validate()
            .is_err()
        );
    }
}
