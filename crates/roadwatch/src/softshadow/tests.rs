//! Tests of the soft-shadow model, its split guard and the vote of `enabled = "auto"`.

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
fn enabled_reads_true_false_and_auto_and_rejects_anything_else() {
    let read =
        |v: &str| serde_json::from_str::<SoftShadowConfig>(&format!(r#"{{"enabled": {v}}}"#));
    assert_eq!(read("true").unwrap().enabled, SoftShadowMode::On);
    assert_eq!(read("false").unwrap().enabled, SoftShadowMode::Off);
    assert_eq!(read(r#""auto""#).unwrap().enabled, SoftShadowMode::Auto);
    assert_eq!(SoftShadowConfig::default().enabled, DEFAULT_ENABLED);
    let e = read(r#""sometimes""#).unwrap_err().to_string();
    assert!(e.contains("auto"), "{e}");
    assert!(read("3").is_err());
    for mode in [
        SoftShadowMode::On,
        SoftShadowMode::Off,
        SoftShadowMode::Auto,
    ] {
        let c = SoftShadowConfig {
            enabled: mode,
            ..SoftShadowConfig::default()
        };
        let json = serde_json::to_string(&c).unwrap();
        assert_eq!(serde_json::from_str::<SoftShadowConfig>(&json).unwrap(), c);
    }
}

/// A 60x20 mask pair: a kept 10x10 block at x 5..15 and, removed, `shadow` (columns).
fn kept_and_removed(shadow: std::ops::Range<u32>) -> (Mask, Mask) {
    let (mut kept, mut removed) = (Mask::new(60, 20), Mask::new(60, 20));
    for y in 5..15 {
        for x in 5..15 {
            kept.set(x, y, 1);
        }
        for x in shadow.clone() {
            removed.set(x, y, 1);
        }
    }
    (kept, removed)
}

#[test]
fn the_vote_measures_how_long_and_on_which_side_the_shadows_are() {
    let mut s = SoftShadowScratch::new();
    let mut v = SoftShadowVote::default();
    // A shadow twice the vehicle beside it, on the right, in every frame.
    let (kept, removed) = kept_and_removed(15..35);
    for _ in 0..AUTO_FRAMES {
        assert_eq!(v.decide(0.15), None);
        v.add(&kept, &removed, &mut s).unwrap();
    }
    assert_eq!(v.frames, AUTO_FRAMES);
    assert!((v.share() - 200.0 / 300.0).abs() < 1e-9);
    assert_eq!((v.blobs, v.shadowed_blobs, v.offset_blobs), (60, 60, 60));
    assert!((v.side_consistency() - 1.0).abs() < 1e-9);
    assert!(v.offset_sum[0] > 59.9 && v.offset_sum[1].abs() < 1e-9);
    assert!((v.mean_offset_ratio() - 2.0).abs() < 1e-9);
    assert_eq!(v.decide(0.15), Some(true));
    // Too rare for a share of 0.7.
    assert_eq!(v.decide(0.7), Some(false));
    // A flat vehicle whose inside the test takes: the removed part has no side.
    let mut w = SoftShadowVote::default();
    let (mut kept, mut removed) = kept_and_removed(0..0);
    for y in 7..13 {
        for x in 7..13 {
            kept.set(x, y, 0);
            removed.set(x, y, 1);
        }
    }
    w.add(&kept, &removed, &mut s).unwrap();
    assert_eq!((w.shadowed_blobs, w.offset_blobs), (1, 0));
    // Empty frames are not counted.
    w.add(&Mask::new(60, 20), &Mask::new(60, 20), &mut s)
        .unwrap();
    assert_eq!(w.frames, 1);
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

/// A 100x30 road; from frame 1 a white 10x10 vehicle moving right half a pixel a frame with a
/// flat shadow at 60% of the road twice its length beside it (a low sun).
fn low_sun(frames: u32) -> Vec<RgbFrame> {
    (0..frames)
        .map(|t| {
            scene(100, 30, 0, |x, y| {
                let x0 = t / 2;
                Some(if t == 0 || !(10..20).contains(&y) {
                    [120, 118, 115]
                } else if (x0..x0 + 10).contains(&x) {
                    [250, 250, 250]
                } else if (x0 + 10..x0 + 30).contains(&x) {
                    [72, 71, 69]
                } else {
                    [120, 118, 115]
                })
            })
        })
        .collect()
}

/// The detector with exact edges (no smoothing, a fixed threshold of 40, no hysteresis or
/// cleaning, holes kept, the first frame as background) and soft shadows `mode`, over
/// [`low_sun`]: the mask pixels of the last frame, its value in the middle of the shadow, the
/// summary and whether the stage runs at the end.
fn detect_low_sun(mode: SoftShadowMode) -> (usize, u8, String, bool) {
    use crate::detect::{DetectionConfig, Detector};
    let mut cfg = DetectionConfig::default();
    cfg.background.bootstrap_frames = 1;
    cfg.filter.kind = crate::smooth::SmoothingFilter::None;
    cfg.threshold.method = crate::threshold::ThresholdMethod::Fixed;
    cfg.threshold.fixed_value = 40.0;
    cfg.threshold.hysteresis_low = 0.0;
    cfg.cleaning.radius_px = 0;
    cfg.segmentation.holes = crate::segment::HoleFilling::Keep;
    cfg.soft_shadow.enabled = mode;
    let mut d = Detector::new(cfg).unwrap();
    let (mut px, mut middle) = (0, 0);
    for f in low_sun(90) {
        let m = d.detect(&f).unwrap().mask;
        px = m.as_raw().iter().filter(|&&v| v != 0).count();
        // Frame 89: the vehicle at x 44..54, its shadow at 54..74.
        middle = m.get(64, 15);
    }
    (
        px,
        middle,
        d.soft_shadow_summary().unwrap(),
        d.soft_shadows_on(),
    )
}

#[test]
fn off_measures_the_shadows_without_removing_them_and_auto_removes_them() {
    let (px, middle, summary, on) = detect_low_sun(SoftShadowMode::Off);
    assert!(!on);
    assert_eq!((px, middle), (300, 1), "vehicle and shadow stay: {summary}");
    assert!(summary.contains("would turn them on"), "{summary}");
    let (px, middle, summary, on) = detect_low_sun(SoftShadowMode::Auto);
    assert!(on, "{summary}");
    assert!(summary.starts_with("soft shadows on"), "{summary}");
    // The shadow's inside (18 x 8) goes; its one-pixel rim, not flat, stays.
    assert_eq!(middle, 0, "{summary}");
    assert!(px < 200, "{px} pixels: {summary}");
}

/// A 40x12 road of grey 120 with a grain of up to ±4 per pixel (the same on the three
/// channels, from an LCG), and what `paint` puts at columns 10..30.
fn grainy(shade: impl Fn([u8; 3]) -> [u8; 3]) -> (RgbFrame, RgbFrame) {
    let mut seed = 7u32;
    let mut grain = Vec::new();
    for _ in 0..40 * 12 {
        seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12_345);
        grain.push(116 + ((seed >> 16) % 9) as u8);
    }
    let road = scene(40, 12, 0, |x, y| {
        let g = grain[(y * 40 + x) as usize];
        Some([g, g, g])
    });
    let frame = scene(40, 12, 0, |x, y| {
        let g = grain[(y * 40 + x) as usize];
        Some(if (10..30).contains(&x) {
            shade([g, g, g])
        } else {
            [g, g, g]
        })
    });
    (road, frame)
}

/// The pixel test then the texture guard, on a full mask.
fn textured(frame: &RgbFrame, bg: &Background, cfg: &SoftShadowConfig) -> (Mask, Mask) {
    let (w, h) = frame.size();
    let mut mask = full_mask(w, h);
    let mut removed = Mask::new(w, h);
    remove_soft_shadows(frame, bg, &mut mask, &mut removed, cfg).unwrap();
    let mut s = SoftShadowScratch::new();
    keep_untextured_regions(frame, bg, &mut mask, &mut removed, cfg, &mut s).unwrap();
    (mask, removed)
}

#[test]
fn the_texture_guard_keeps_a_flat_grey_side_and_lets_a_shadow_go() {
    // A shadow at 60% keeps the road's grain; a flat side as dark (72 = 0.6 x 120) hides it.
    // Both pass the pixel test (same colour, ratio flat within 0.04 over 3x3).
    let (road, shadow) = grainy(|p| p.map(|v| (f32::from(v) * 0.6).round() as u8));
    let (_, side) = grainy(|_| [72, 72, 72]);
    let bg = Background::from_frame(&road);
    let off = SoftShadowConfig {
        min_texture_correlation: -1.0,
        ..on()
    };
    let inside = |m: &Mask| (12..28).all(|x| (2..10).all(|y| m.get(x, y) == 1));
    // Without the guard both go.
    let (_, r) = textured(&side, &bg, &off);
    assert!(inside(&r), "the pixel test takes the flat side");
    let (_, r) = textured(&shadow, &bg, &off);
    assert!(inside(&r));
    // With it the shadow still goes and the side stays.
    let (m, r) = textured(&shadow, &bg, &on());
    assert!(inside(&r), "the shadow was kept");
    assert_eq!(m.get(20, 6), 0);
    let (m, r) = textured(&side, &bg, &on());
    assert!(inside(&m), "the flat side was removed");
    assert!(r.as_raw().iter().all(|&v| v == 0));
}

#[test]
fn on_a_road_without_texture_the_guard_leaves_the_pixel_test() {
    // The flat road of the other tests: nothing to compare, the shadow goes.
    let road = scene(30, 10, 0, |_, _| Some([120, 118, 115]));
    let shaded = scene(30, 10, 0, |x, _| {
        Some(if (5..25).contains(&x) {
            [72, 71, 69]
        } else {
            [120, 118, 115]
        })
    });
    let bg = Background::from_frame(&road);
    let (m, r) = textured(&shaded, &bg, &on());
    assert_eq!((m.get(15, 5), r.get(15, 5)), (0, 1));
}

#[test]
fn the_gradient_correlation_is_one_for_a_scaled_copy_and_zero_without_gradient() {
    let t: texture::TextureSums = [0.6 * 50.0, 0.36 * 50.0, 50.0, 10.0];
    assert!((texture::correlation(&t) - 1.0).abs() < 1e-9);
    assert_eq!(texture::correlation(&[0.0, 0.0, 50.0, 10.0]), 0.0);
}

#[test]
fn the_rim_of_a_removed_shadow_is_held_at_the_slow_rate() {
    // A 20x5 thresholded mask over x in 2..18; the removal took x in 5..12. The kept pixels
    // within RIM_PX of it (x 3..5 and 12..14) join the slow mask; those farther away do not,
    // nor do pixels outside the thresholded mask.
    let (w, h) = (20, 5);
    let kept = Mask::from_raw(
        w,
        h,
        (0..w * h)
            .map(|i| u8::from((2..18).contains(&(i % w)) && !(5..12).contains(&(i % w))))
            .collect(),
    )
    .unwrap();
    let removed = Mask::from_raw(
        w,
        h,
        (0..w * h)
            .map(|i| u8::from((5..12).contains(&(i % w))))
            .collect(),
    )
    .unwrap();
    let mut slow = Mask::new(w, h);
    let mut s = SoftShadowScratch::new();
    hold_shadow_rims(&kept, &removed, &mut slow, &mut s).unwrap();
    for x in 0..w {
        let held = (3..5).contains(&x) || (12..14).contains(&x);
        for y in 0..h {
            assert_eq!(slow.get(x, y), u8::from(held), "({x}, {y})");
        }
    }
    // Nothing removed: nothing held.
    let mut slow = Mask::new(w, h);
    hold_shadow_rims(&kept, &Mask::new(w, h), &mut slow, &mut s).unwrap();
    assert!(slow.as_raw().iter().all(|&v| v == 0));
}

/// A 40x20 mask: `fg` (the thresholded mask) and `rm` (the removed pixels, cleared from it).
fn masks(fg: impl Fn(u32, u32) -> bool, rm: impl Fn(u32, u32) -> bool) -> (Mask, Mask) {
    let (w, h) = (40, 20);
    let at = |f: &dyn Fn(u32, u32) -> bool| -> Vec<u8> {
        (0..w * h).map(|i| u8::from(f(i % w, i / w))).collect()
    };
    let kept = at(&|x, y| fg(x, y) && !rm(x, y));
    let removed = at(&|x, y| fg(x, y) && rm(x, y));
    (
        Mask::from_raw(w, h, kept).unwrap(),
        Mask::from_raw(w, h, removed).unwrap(),
    )
}

#[test]
fn the_enclosure_guard_puts_back_a_band_inside_a_vehicle_and_lets_a_shadow_beside_it_go() {
    let mut s = SoftShadowScratch::new();
    // A vehicle at x 3..23, y 2..18 whose middle band (x 8..18, y 8..12) the test took: every
    // pixel 3 and 4 px past the band is the vehicle.
    let vehicle = |x: u32, y: u32| (3..23).contains(&x) && (2..18).contains(&y);
    let band = |x: u32, y: u32| (8..18).contains(&x) && (8..12).contains(&y);
    for ring in [3, 4] {
        let (mut mask, mut removed) = masks(vehicle, band);
        keep_enclosed_regions(&mut mask, &mut removed, ring, 0.8, &mut s).unwrap();
        assert!(removed.as_raw().iter().all(|&v| v == 0), "ring {ring}");
        assert_eq!(mask.get(12, 10), 1);
    }
    // The same vehicle with a shadow beside it (x 24..38, y 3..17) and the shadow's rim of one
    // pixel around it in the thresholded mask: past the rim is the lit road.
    let with_shadow = |x, y| vehicle(x, y) || ((23..39).contains(&x) && (2..18).contains(&y));
    let shadow = |x: u32, y: u32| (24..38).contains(&x) && (3..17).contains(&y);
    let (mut mask, mut removed) = masks(with_shadow, shadow);
    let before = removed.clone();
    keep_enclosed_regions(&mut mask, &mut removed, 3, 0.8, &mut s).unwrap();
    assert_eq!(removed, before);
    assert_eq!(mask.get(30, 10), 0);
    // 1 switches the guard off: the band stays removed.
    let (mut mask, mut removed) = masks(vehicle, band);
    keep_enclosed_regions(&mut mask, &mut removed, 3, 1.0, &mut s).unwrap();
    assert_eq!(removed.get(12, 10), 1);
    assert_eq!(mask.get(12, 10), 0);
}
