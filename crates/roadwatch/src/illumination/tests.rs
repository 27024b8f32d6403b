//! Tests of the illumination-change suppression.

use super::*;

/// A 9x9 road with a strong deterministic texture: luminance 120 +- 30 in a checker-like
/// pattern of varied amplitude.
fn textured_road() -> Vec<u8> {
    let mut v = Vec::new();
    for y in 0..9u32 {
        for x in 0..9u32 {
            let t = ((x * 7 + y * 13) % 11) as i32 * 6 - 30; // -30..=30
            let g = (120 + t) as u8;
            v.extend_from_slice(&[g, g, g.saturating_add(4)]);
        }
    }
    v
}

fn all_scope() -> IlluminationConfig {
    IlluminationConfig {
        scope: IlluminationScope::All,
        ..Default::default()
    }
}

#[test]
fn darkened_texture_is_removed_and_a_flat_dark_block_kept() {
    let road = textured_road();
    let bg = Background::from_frame(&RgbFrame::from_raw(9, 9, road.clone()).unwrap());
    let smoothed = DiffImage::new(9, 9);
    // The road darkened to 30% of its light: a shadow.
    let shadow: Vec<u8> = road
        .iter()
        .map(|&c| (c as f32 * 0.3).round() as u8)
        .collect();
    let shadow = RgbFrame::from_raw(9, 9, shadow).unwrap();
    let mut m = Mask::from_raw(9, 9, vec![1; 81]).unwrap();
    suppress_illumination_changes(&shadow, &bg, &smoothed, 40.0, &mut m, &all_scope()).unwrap();
    assert!(m.as_raw().iter().all(|&v| v == 0), "{:?}", m.as_raw());
    // The same brightness as a flat block (a dark vehicle): kept.
    let flat = RgbFrame::from_raw(9, 9, vec![36; 243]).unwrap();
    let mut m = Mask::from_raw(9, 9, vec![1; 81]).unwrap();
    suppress_illumination_changes(&flat, &bg, &smoothed, 40.0, &mut m, &all_scope()).unwrap();
    assert!(m.as_raw().iter().all(|&v| v == 1));
    // A flat block with its own texture, unrelated to the road's (a vehicle's details): kept.
    let own: Vec<u8> = (0..81u32)
        .flat_map(|i| {
            let g = (40 + ((i * 5) % 7) * 5) as u8;
            [g, g, g]
        })
        .collect();
    let own = RgbFrame::from_raw(9, 9, own).unwrap();
    let tm = texture_match(own.as_raw(), bg.as_raw(), 9, 9, 4, 4, 2);
    assert!(tm.correlation < 0.6, "{tm:?}");
    // Disabled: nothing changes.
    let mut m = Mask::from_raw(9, 9, vec![1; 81]).unwrap();
    let off = IlluminationConfig {
        enabled: false,
        ..all_scope()
    };
    suppress_illumination_changes(&shadow, &bg, &smoothed, 40.0, &mut m, &off).unwrap();
    assert!(m.as_raw().iter().all(|&v| v == 1));
}

#[test]
fn growth_scope_tests_only_weak_pixels_and_flat_roads_are_not_judged() {
    let road = textured_road();
    let bg = Background::from_frame(&RgbFrame::from_raw(9, 9, road.clone()).unwrap());
    let shadow: Vec<u8> = road
        .iter()
        .map(|&c| (c as f32 * 0.6).round() as u8)
        .collect();
    let shadow = RgbFrame::from_raw(9, 9, shadow).unwrap();
    // Left column strong (>= threshold 40), the rest weak.
    let smoothed: Vec<u16> = (0..81).map(|i| if i % 9 == 0 { 50 } else { 30 }).collect();
    let smoothed = DiffImage::from_raw(9, 9, smoothed).unwrap();
    let mut m = Mask::from_raw(9, 9, vec![1; 81]).unwrap();
    suppress_illumination_changes(
        &shadow,
        &bg,
        &smoothed,
        40.0,
        &mut m,
        &IlluminationConfig::default(),
    )
    .unwrap();
    for (i, &v) in m.as_raw().iter().enumerate() {
        assert_eq!(v, (i % 9 == 0) as u8, "pixel {i}");
    }
    // Over a flat background the correlation means nothing: nothing is removed.
    let flat_bg = Background::from_frame(&RgbFrame::from_raw(9, 9, vec![120; 243]).unwrap());
    let dark = RgbFrame::from_raw(9, 9, vec![72; 243]).unwrap();
    let mut m = Mask::from_raw(9, 9, vec![1; 81]).unwrap();
    suppress_illumination_changes(&dark, &flat_bg, &smoothed, 40.0, &mut m, &all_scope()).unwrap();
    assert!(m.as_raw().iter().all(|&v| v == 1));
}

#[test]
fn correlation_by_hand_and_config_checks() {
    // 3x1 window, background luminance 10, 20, 30; frame 5, 10, 15 (half): ncc 1, ratio 0.5,
    // sd(B) = sqrt(200/3) = 8.165.
    let bg = Background::from_frame(
        &RgbFrame::from_raw(3, 1, vec![10, 10, 10, 20, 20, 20, 30, 30, 30]).unwrap(),
    );
    let f = [5u8, 5, 5, 10, 10, 10, 15, 15, 15];
    let t = texture_match(&f, bg.as_raw(), 3, 1, 1, 0, 1);
    assert!((t.correlation - 1.0).abs() < 1e-4, "{t:?}");
    assert!((t.brightness_ratio - 0.5).abs() < 1e-6);
    assert!((t.background_sd - 8.165).abs() < 1e-3);
    // Reversed texture: ncc -1.
    let f = [15u8, 15, 15, 10, 10, 10, 5, 5, 5];
    let t = texture_match(&f, bg.as_raw(), 3, 1, 1, 0, 1);
    assert!((t.correlation + 1.0).abs() < 1e-4);
    assert!(!is_illumination_change(&t, &IlluminationConfig::default()));
    let cfg = IlluminationConfig::default();
    assert!(cfg.validate().is_ok());
    let bad = |c: IlluminationConfig| c.validate().is_err();
    assert!(bad(IlluminationConfig {
        min_brightness_ratio: 0.9,
        max_brightness_ratio: 0.5,
        ..cfg.clone()
    }));
    assert!(bad(IlluminationConfig {
        window_radius_px: 0,
        ..cfg.clone()
    }));
    assert!(bad(IlluminationConfig {
        min_correlation: 1.5,
        ..cfg.clone()
    }));
    let mut m = Mask::new(3, 1);
    let small = DiffImage::new(2, 1);
    assert!(
        suppress_illumination_changes(&RgbFrame::new(3, 1), &bg, &small, 40.0, &mut m, &cfg)
            .is_err()
    );
}

proptest::proptest! {
    /// The chunked scan tests exactly the weak foreground pixels, each with its own window; the
    /// fast path ([`suppress_illumination_changes_with`]) gives the same masks.
    #[test]
    fn chunked_scan_matches_the_per_pixel_reference(
        w in 1u32..80,
        h in 1u32..12,
        r in 1u32..=MAX_WINDOW_RADIUS_PX,
        seed in proptest::prelude::any::<u64>(),
    ) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let n = (w * h) as usize;
        let bgf: Vec<u8> = (0..3 * n).map(|_| rng.random_range(60..200)).collect();
        // Half the pixels a darkened copy of the background, half random.
        let fr: Vec<u8> = bgf
            .iter()
            .map(|&v| if rng.random_bool(0.5) { (v as f32 * 0.5) as u8 } else { rng.random() })
            .collect();
        let mask: Vec<u8> = (0..n).map(|_| rng.random_bool(0.7) as u8).collect();
        let sm: Vec<u16> = (0..n).map(|_| rng.random_range(20..60)).collect();
        let frame = RgbFrame::from_raw(w, h, fr).unwrap();
        let bg = Background::from_frame(&RgbFrame::from_raw(w, h, bgf.clone()).unwrap());
        let smoothed = DiffImage::from_raw(w, h, sm.clone()).unwrap();
        let cfg = IlluminationConfig {
            window_radius_px: r,
            min_texture: 2.0,
            ..Default::default()
        };
        let mut got = Mask::from_raw(w, h, mask.clone()).unwrap();
        suppress_illumination_changes(&frame, &bg, &smoothed, 40.0, &mut got, &cfg).unwrap();
        // The fast path gives the same mask, with a scratch reused across sizes and frames.
        let mut scratch = IlluminationScratch::new();
        for round in 0..3u32 {
            let (sw, sh) = if round == 1 { (w + 3, h + 1) } else { (w, h) };
            let sn = (sw * sh) as usize;
            let pick = |v: &[u8], k: usize| v[k % v.len()];
            let ff: Vec<u8> = (0..3 * sn).map(|k| pick(frame.as_raw(), k + round as usize)).collect();
            let bf: Vec<u8> = (0..3 * sn).map(|k| pick(&bgf, k)).collect();
            let mm: Vec<u8> = (0..sn).map(|k| mask[k % n]).collect();
            let ss: Vec<u16> = (0..sn).map(|k| sm[k % n]).collect();
            let f2 = RgbFrame::from_raw(sw, sh, ff).unwrap();
            let b2 = Background::from_frame(&RgbFrame::from_raw(sw, sh, bf).unwrap());
            let s2 = DiffImage::from_raw(sw, sh, ss).unwrap();
            for scope in [IlluminationScope::Growth, IlluminationScope::All] {
                let c2 = IlluminationConfig { scope, ..cfg.clone() };
                let mut reference = Mask::from_raw(sw, sh, mm.clone()).unwrap();
                suppress_illumination_changes(&f2, &b2, &s2, 40.0, &mut reference, &c2).unwrap();
                let mut fast = Mask::from_raw(sw, sh, mm.clone()).unwrap();
                suppress_illumination_changes_with(
                    &f2,
                    &b2,
                    &s2,
                    40.0,
                    &mut fast,
                    &c2,
                    &mut scratch,
                )
                .unwrap();
                proptest::prop_assert_eq!(fast.as_raw(), reference.as_raw());
            }
        }
        for k in 0..n {
            let (x, y) = (k % w as usize, k / w as usize);
            let t = texture_match(frame.as_raw(), bg.as_raw(), w as usize, h as usize, x, y, r as usize);
            let removed = mask[k] == 1 && sm[k] < 40 && is_illumination_change(&t, &cfg);
            proptest::prop_assert_eq!(got.as_raw()[k], (mask[k] == 1 && !removed) as u8, "pixel {}", k);
        }
    }
}
