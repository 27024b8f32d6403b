//! Cast-shadow peeling (roadwatch addition): removes the hard shadow a vehicle casts on the road
//! from the side of its blob the shadows fall on, a direction the camera's config gives.
//!
//! Deep cast shadows (on CDnet highway the band under each vehicle keeps 10-25% of the road's
//! light) have lost the road's texture under the noise, so the texture test of [`crate::shadow`]
//! cannot see them, and pixel by pixel they are as dark as a dark vehicle. What tells them apart is
//! where they are: the sun puts every vehicle's shadow on the same side of it. Walking into each
//! blob from that side (in `direction`, along every column or row), the stage skips at most
//! `rim_px` pixels that are not dark (the rim of road the smoothing and cleaning spread around the
//! blob), then removes the run of *dark* pixels that follows (frame luminance below
//! `max_brightness_ratio` times the background's) up to `max_depth_px`, together with the rim
//! before it; the rest of the blob is kept. A blob whose edge on that side is not dark loses
//! nothing.
//!
//! The peeled pixels leave the object mask (segmentation, objects, the reported mask) but the
//! background update keeps them at the rate on objects: were they updated at the rate off objects,
//! every passing shadow would darken the background and leave a ghost behind.
//!
//! Off by default (`direction = "none"`): the direction depends on the camera and the sun, so it
//! belongs to a camera's config (`configs/highway.toml` sets `"down"`). Measured on CDnet highway
//! with `direction = "down"` and the other defaults: see [`DEFAULT_MAX_DEPTH_PX`].

use crate::background::Background;
use crate::config::{ConfigError, check_range};
use crate::frame::{FrameError, Mask, RgbFrame, check_same_size};
use serde::{Deserialize, Serialize};

/// The side of the vehicles their shadows fall on, in the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CastDirection {
    /// No peeling.
    #[default]
    None,
    /// Shadows below the vehicles (towards the bottom of the image): blobs are entered from the
    /// bottom.
    Down,
    /// Shadows above the vehicles.
    Up,
    /// Shadows to the left of the vehicles.
    Left,
    /// Shadows to the right of the vehicles.
    Right,
}

/// Default direction: none (roadwatch choice: it is a property of the camera and the time of day,
/// set in the camera's config).
pub const DEFAULT_DIRECTION: CastDirection = CastDirection::None;
/// Default highest brightness ratio `(R+G+B)_frame / (R+G+B)_background` of a shadow pixel, 0..=1
/// (roadwatch choice: CDnet highway's labelled hard shadows keep 8-35% of the road's light, half of
/// them below 13%, while three quarters of the vehicle pixels keep more than 32%. Measured there
/// at a depth of 6 px: F 0.9613 at 0.2, 0.9595 at 0.25, 0.9587 at 0.3).
pub const DEFAULT_MAX_BRIGHTNESS_RATIO: f32 = 0.25;
/// Default deepest run of shadow removed, pixels (roadwatch choice, measured on CDnet highway with
/// `direction = "down"` and the other defaults, `roadwatch eval cdnet -c configs/highway.toml`:
/// F 0.9616 at 4 px with 38% of the labelled shadow pixels still marked foreground, 0.9611 at
/// 5 px with 31%, 0.9595 at 6 px with 25%, 0.9542 at 8 px with 19%: deeper runs eat into the
/// dark lower part of dark vehicles, recall 0.976 at 4 px, 0.970 at 5, 0.950 at 8. Without the
/// stage: F 0.9514 with 99.98% of them marked. On the synthetic scenes, which have no cast
/// shadows, `direction = "down"` keeps exact counts and no identity switches).
pub const DEFAULT_MAX_DEPTH_PX: u32 = 5;
/// Default widest rim of non-dark pixels skipped before the shadow, pixels (roadwatch choice: the
/// 3x3 mean filter and the 7x7 majority vote of the defaults spread a blob by up to 4 pixels.
/// Measured on highway at a depth of 6 px: F 0.9565 with 3, 0.9595 with 4 and with 6).
pub const DEFAULT_RIM_PX: u32 = 4;
/// Largest supported depth and rim, pixels.
pub const MAX_PEEL_PX: u32 = 64;

/// Configuration of the cast-shadow peeling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CastShadowConfig {
    /// The side of the vehicles their shadows fall on; `none` turns the stage off.
    pub direction: CastDirection,
    /// Highest brightness ratio of a shadow pixel to the background, 0..=1.
    pub max_brightness_ratio: f32,
    /// Deepest run of shadow pixels removed, 1..=[`MAX_PEEL_PX`] pixels.
    pub max_depth_px: u32,
    /// Widest rim of non-dark pixels skipped before the shadow, 0..=[`MAX_PEEL_PX`] pixels.
    pub rim_px: u32,
}

impl Default for CastShadowConfig {
    fn default() -> Self {
        Self {
            direction: DEFAULT_DIRECTION,
            max_brightness_ratio: DEFAULT_MAX_BRIGHTNESS_RATIO,
            max_depth_px: DEFAULT_MAX_DEPTH_PX,
            rim_px: DEFAULT_RIM_PX,
        }
    }
}

impl CastShadowConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "cast_shadow.max_brightness_ratio",
            self.max_brightness_ratio,
            0.0,
            1.0,
        )?;
        check_range(
            "cast_shadow.max_depth_px",
            self.max_depth_px,
            1,
            MAX_PEEL_PX,
        )?;
        check_range("cast_shadow.rim_px", self.rim_px, 0, MAX_PEEL_PX)
    }

    /// Whether the stage does anything.
    pub fn enabled(&self) -> bool {
        self.direction != CastDirection::None
    }
}

/// The first pixel of line `i` of a `w x h` image, from `(i, w, h)`.
type LineStart = fn(usize, usize, usize) -> usize;

/// Removes the cast shadows from `mask` (see the module doc) and marks them in `peeled` (1 =
/// peeled, every other pixel 0); does nothing but clear `peeled` unless a direction is set.
/// `frame`, `bg`, `mask` and `peeled` must have the same size.
pub fn peel_cast_shadows(
    frame: &RgbFrame,
    bg: &Background,
    mask: &mut Mask,
    peeled: &mut Mask,
    cfg: &CastShadowConfig,
) -> Result<(), FrameError> {
    check_same_size(bg.size(), frame.size())?;
    check_same_size(bg.size(), mask.size())?;
    check_same_size(bg.size(), peeled.size())?;
    peeled.fill(0);
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    // Each line walked into the blobs: (first pixel, step between pixels, length), as signed
    // offsets; `w` and `h` are at most 16,384 (frame::MAX_FRAME_SIDE_PX).
    let (lines, start, step, len): (usize, LineStart, isize, usize) = match cfg.direction {
        CastDirection::None => return Ok(()),
        CastDirection::Down => (w, |x, w, h| (h - 1) * w + x, -(w as isize), h),
        CastDirection::Up => (w, |x, _, _| x, w as isize, h),
        CastDirection::Right => (h, |y, w, _| y * w + w - 1, -1, w),
        CastDirection::Left => (h, |y, w, _| y * w, 1, w),
    };
    let (f, b) = (frame.as_raw(), bg.as_raw());
    let m = mask.as_raw_mut();
    let p = peeled.as_raw_mut();
    let ratio = cfg.max_brightness_ratio;
    let dark = |k: usize| {
        let lf = f[3 * k] as f32 + f[3 * k + 1] as f32 + f[3 * k + 2] as f32;
        let lb = b[3 * k] + b[3 * k + 1] + b[3 * k + 2];
        lf < ratio * lb
    };
    let (rim, depth) = (cfg.rim_px as usize, cfg.max_depth_px as usize);
    for line in 0..lines {
        let first = start(line, w, h);
        let at = |i: usize| (first as isize + i as isize * step) as usize;
        let mut i = 0;
        let mut outside = true;
        while i < len {
            let k = at(i);
            if m[k] == 0 {
                outside = true;
                i += 1;
                continue;
            }
            if !outside {
                i += 1;
                continue;
            }
            outside = false;
            // Entering a blob at `i`: the rim, then the dark run.
            let mut j = i;
            while j < len && j - i < rim && m[at(j)] != 0 && !dark(at(j)) {
                j += 1;
            }
            let dark_start = j;
            while j < len && j - dark_start < depth && m[at(j)] != 0 && dark(at(j)) {
                j += 1;
            }
            if j > dark_start {
                for q in i..j {
                    p[at(q)] = 1;
                }
            }
            i = j.max(i + 1);
        }
    }
    for (mv, &pv) in m.iter_mut().zip(p.iter()) {
        *mv &= pv ^ 1;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `w x h` scene from rows of characters: `.` road (grey 120, outside the mask), `r` rim
    /// (road colour, in the mask), `s` shadow (grey 20, in the mask), `v` vehicle (grey 200, in
    /// the mask), `d` a dark vehicle part (grey 20, in the mask).
    fn scene(rows: &[&str]) -> (RgbFrame, Background, Mask) {
        let (w, h) = (rows[0].len() as u32, rows.len() as u32);
        let mut f = RgbFrame::new(w, h);
        let mut m = Mask::new(w, h);
        for (y, row) in rows.iter().enumerate() {
            for (x, c) in row.bytes().enumerate() {
                let v = match c {
                    b'.' | b'r' => 120,
                    b's' | b'd' => 20,
                    _ => 200,
                };
                f.put_pixel(x as u32, y as u32, [v, v, v]);
                m.set(x as u32, y as u32, u8::from(c != b'.'));
            }
        }
        let bg = Background::from_frame(
            &RgbFrame::from_raw(w, h, vec![120; (3 * w * h) as usize]).unwrap(),
        );
        (f, bg, m)
    }

    fn show(m: &Mask) -> Vec<String> {
        m.as_raw()
            .chunks(m.width() as usize)
            .map(|r| r.iter().map(|&v| if v == 1 { '#' } else { '.' }).collect())
            .collect()
    }

    fn peel(rows: &[&str], direction: CastDirection) -> (Vec<String>, Vec<String>) {
        let (f, bg, mut m) = scene(rows);
        let mut p = Mask::new(m.width(), m.height());
        let cfg = CastShadowConfig {
            direction,
            max_depth_px: 3,
            rim_px: 1,
            ..Default::default()
        };
        peel_cast_shadows(&f, &bg, &mut m, &mut p, &cfg).unwrap();
        (show(&m), show(&p))
    }

    #[test]
    fn the_shadow_below_a_vehicle_is_peeled_with_its_rim() {
        let rows = [
            "......", //
            ".vvvv.", //
            ".vvvv.", //
            ".vddv.", // a dark part inside the vehicle
            ".vvvv.", //
            ".ssss.", //
            ".ssss.", //
            ".rrrr.", // the rim below the shadow
            "......",
        ];
        let (kept, peeled) = peel(&rows, CastDirection::Down);
        assert_eq!(
            kept,
            [
                "......", ".####.", ".####.", ".####.", ".####.", "......", "......", "......",
                "......"
            ]
        );
        assert_eq!(
            peeled,
            [
                "......", "......", "......", "......", "......", ".####.", ".####.", ".####.",
                "......"
            ]
        );
        // Entered from the top instead, the vehicle's top edge is not dark (and the dark part is
        // past the rim allowance): nothing is peeled.
        let (kept_up, peeled_up) = peel(&rows, CastDirection::Up);
        assert_eq!(kept_up, show(&scene(&rows).2));
        assert!(peeled_up.iter().all(|r| !r.contains('#')));
    }

    #[test]
    fn depth_and_rim_are_limited() {
        // Shadow 4 deep, depth limit 3: the pixel next to the vehicle stays. Rim 2 wide, rim
        // limit 1: the dark run starts after a second rim pixel, so nothing is peeled.
        let rows = ["vssssr", "vsssrr"];
        let (kept, peeled) = peel(&rows, CastDirection::Right);
        assert_eq!(kept, ["##....", "######"]);
        assert_eq!(peeled, ["..####", "......"]);
        let (kept, _) = peel(&["ssssv."], CastDirection::Left);
        assert_eq!(kept, ["...##."]);
    }

    #[test]
    fn each_blob_on_a_line_is_entered_once() {
        // Two blobs on one row, entered from the left: each loses its leading dark run; the dark
        // pixels after the first vehicle part are inside the blob and stay.
        let (kept, _) = peel(&["svsv.ssv"], CastDirection::Left);
        assert_eq!(kept, [".###...#"]);
    }

    #[test]
    fn none_only_clears_the_peeled_mask_and_config_is_checked() {
        let rows = ["ss", "vv"];
        let (f, bg, mut m) = scene(&rows);
        let before = m.clone();
        let mut p = Mask::new(2, 2);
        p.fill(1);
        let cfg = CastShadowConfig::default();
        assert!(!cfg.enabled());
        peel_cast_shadows(&f, &bg, &mut m, &mut p, &cfg).unwrap();
        assert_eq!(m, before);
        assert!(p.as_raw().iter().all(|&v| v == 0));
        assert!(peel_cast_shadows(&f, &bg, &mut m, &mut Mask::new(1, 2), &cfg).is_err());
        for bad in [
            CastShadowConfig {
                max_brightness_ratio: 1.5,
                ..Default::default()
            },
            CastShadowConfig {
                max_depth_px: 0,
                ..Default::default()
            },
            CastShadowConfig {
                rim_px: 65,
                ..Default::default()
            },
        ] {
            assert!(bad.validate().is_err());
        }
        assert!(CastShadowConfig::default().validate().is_ok());
    }
}
