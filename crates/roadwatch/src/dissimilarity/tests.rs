use super::*;
use crate::frame::{Mask, RgbFrame};
use crate::object::BBox;

/// Builds an object from a box origin, a mask and a colour function of the pixel's frame coordinates.
pub(crate) fn object(
    x0: u32,
    y0: u32,
    mask_rows: &[&[u8]],
    colour: impl Fn(u32, u32) -> [u8; 3],
) -> DetectedObject {
    let h = mask_rows.len() as u32;
    let w = mask_rows[0].len() as u32;
    let mut mask = Mask::new(w, h);
    let mut patch = RgbFrame::new(w, h);
    let (mut sx, mut sy, mut n) = (0.0f64, 0.0f64, 0u32);
    let mut sum = [0.0f64; 3];
    for y in 0..h {
        for x in 0..w {
            let c = colour(x0 + x, y0 + y);
            patch.put_pixel(x, y, c);
            if mask_rows[y as usize][x as usize] != 0 {
                mask.set(x, y, 1);
                sx += (x0 + x) as f64;
                sy += (y0 + y) as f64;
                n += 1;
                for i in 0..3 {
                    sum[i] += c[i] as f64;
                }
            }
        }
    }
    let nf = n.max(1) as f64;
    DetectedObject {
        index: 0,
        bbox: BBox {
            x: x0,
            y: y0,
            width: w,
            height: h,
        },
        centroid: ((sx / nf) as f32, (sy / nf) as f32),
        area_px: n,
        mean_rgb: [
            (sum[0] / nf) as f32,
            (sum[1] / nf) as f32,
            (sum[2] / nf) as f32,
        ],
        mask,
        patch,
    }
}

fn full(w: usize, h: usize) -> Vec<Vec<u8>> {
    vec![vec![1u8; w]; h]
}

fn rows(v: &[Vec<u8>]) -> Vec<&[u8]> {
    v.iter().map(|r| r.as_slice()).collect()
}

#[test]
fn identical_objects_score_zero_at_identity() {
    let m = full(3, 2);
    let a = object(10, 20, &rows(&m), |x, y| [x as u8 * 10, y as u8 * 5, 7]);
    let b = object(50, 60, &rows(&m), |x, y| {
        [(x - 40) as u8 * 10, (y - 40) as u8 * 5, 7]
    });
    let cfg = DissimilarityConfig::default();
    assert_eq!(dissimilarity(&a, &b, &Transform::IDENTITY, &cfg), 0.0);
}

#[test]
fn uniform_colour_difference_is_normalised_distance() {
    // Every pixel differs by (30, 40, 0): distance 50, RMS 50, normalised 50/441.67.
    let m = full(2, 2);
    let a = object(0, 0, &rows(&m), |_, _| [100, 100, 100]);
    let b = object(5, 5, &rows(&m), |_, _| [130, 140, 100]);
    let d = dissimilarity(
        &a,
        &b,
        &Transform::IDENTITY,
        &DissimilarityConfig::default(),
    );
    assert!((d - 50.0 / 441.672_96).abs() < 1e-6, "{d}");
}

#[test]
fn rms_over_mixed_pixels() {
    // 1x2 objects; pixel 0 identical, pixel 1 differs by 441.67 (black vs white): RMS = sqrt(1/2).
    let a = object(
        0,
        0,
        &[&[1, 1]],
        |x, _| if x == 0 { [9, 9, 9] } else { [0, 0, 0] },
    );
    let b = object(0, 0, &[&[1, 1]], |x, _| {
        if x == 0 { [9, 9, 9] } else { [255, 255, 255] }
    });
    let d = dissimilarity(
        &a,
        &b,
        &Transform::IDENTITY,
        &DissimilarityConfig::default(),
    );
    assert!((d - 0.5f32.sqrt()).abs() < 1e-5, "{d}");
}

#[test]
fn outside_pixels_cost_outside_cost() {
    // Same colours; shifting by 2 columns on a 1x2 object puts both pixels outside the box.
    let a = object(0, 0, &[&[1, 1]], |_, _| [50, 50, 50]);
    let b = object(0, 0, &[&[1, 1]], |_, _| [50, 50, 50]);
    let shift = Transform {
        dx: 2.0,
        ..Transform::IDENTITY
    };
    let cfg = DissimilarityConfig {
        outside_cost: 0.5,
        ..DissimilarityConfig::default()
    };
    assert!((dissimilarity(&a, &b, &shift, &cfg) - 0.5).abs() < 1e-6);
    // Shift by one: one pixel lands on the other, one leaves: sqrt((0 + 0.25) / 2).
    let one = Transform {
        dx: 1.0,
        ..Transform::IDENTITY
    };
    let d = dissimilarity(&a, &b, &one, &cfg);
    assert!((d - 0.125f32.sqrt()).abs() < 1e-6, "{d}");
}

#[test]
fn pixels_off_the_mask_cost_outside_cost() {
    // The bigger object's box has a hole where the smaller one's only pixel lands.
    let a = object(0, 0, &[&[1]], |_, _| [50, 50, 50]);
    let b = object(0, 0, &[&[1, 0, 1]], |_, _| [50, 50, 50]);
    // b's centroid is x = 1 (the hole); a maps its pixel onto it at identity.
    let d = dissimilarity(
        &a,
        &b,
        &Transform::IDENTITY,
        &DissimilarityConfig::default(),
    );
    assert_eq!(d, 1.0);
    let onto = Transform {
        dx: 1.0,
        ..Transform::IDENTITY
    };
    assert_eq!(
        dissimilarity(&a, &b, &onto, &DissimilarityConfig::default()),
        0.0
    );
}

#[test]
fn rounding_at_the_box_edges_and_extreme_transforms() {
    // One pixel mapped onto a 1x1 target: within half a pixel it lands, past that it leaves.
    let a = object(0, 0, &[&[1]], |_, _| [50, 50, 50]);
    let b = object(7, 3, &[&[1]], |_, _| [50, 50, 50]);
    let p = PairProblem::new(&a, &b, &DissimilarityConfig::default());
    let shifted = |dx: f32, dy: f32| Transform {
        dx,
        dy,
        ..Transform::IDENTITY
    };
    for (dx, dy, want) in [
        (0.4, 0.0, 0.0),
        (-0.4, 0.0, 0.0),
        (0.0, -0.4, 0.0),
        (0.6, 0.0, 1.0),
        (-0.6, 0.0, 1.0),
        (0.0, 0.6, 1.0),
        (0.0, -0.6, 1.0),
        (-1e9, 0.0, 1.0),
        (1e9, 1e9, 1.0),
        (f32::NAN, 0.0, 1.0),
    ] {
        assert_eq!(p.evaluate(&shifted(dx, dy)), want, "dx {dx} dy {dy}");
    }
    let huge = Transform {
        kx: 1e30,
        ky: -1e30,
        dx: 0.0,
        dy: 0.0,
    };
    // The pixel sits on the centroid (x = 0), so any scale keeps it there.
    assert_eq!(p.evaluate(&huge), 0.0);
    let two = object(0, 0, &[&[1, 1]], |_, _| [50, 50, 50]);
    let big = object(0, 0, &[&[1, 1, 1]], |_, _| [50, 50, 50]);
    let q = PairProblem::new(&two, &big, &DissimilarityConfig::default());
    assert_eq!(q.evaluate(&huge), 1.0);
}

#[test]
fn smaller_object_is_mapped_and_direction_reported() {
    let small = object(0, 0, &[&[1]], |_, _| [0, 0, 0]);
    let big = object(0, 0, &[&[1, 1, 1]], |_, _| [0, 0, 0]);
    let cfg = DissimilarityConfig::default();
    assert!(PairProblem::new(&small, &big, &cfg).first_is_smaller());
    assert!(!PairProblem::new(&big, &small, &cfg).first_is_smaller());
    assert_eq!(PairProblem::new(&big, &small, &cfg).samples(), 1);
}

#[test]
fn scale_maps_about_the_centroids() {
    // Small: 3 pixels at x = -1, 0, 1 around its centroid; big: 5 pixels; with kx = 2 the small
    // pixels land on big columns -2, 0, 2 (relative), whose colours we make equal to the small ones.
    let small = object(0, 0, &[&[1, 1, 1]], |x, _| [x as u8 * 100, 0, 0]);
    let big = object(10, 0, &[&[1, 1, 1, 1, 1]], |x, _| match x - 10 {
        0 => [0, 0, 0],
        2 => [100, 0, 0],
        4 => [200, 0, 0],
        _ => [255, 255, 255],
    });
    let cfg = DissimilarityConfig::default();
    let p = PairProblem::new(&small, &big, &cfg);
    let k2 = Transform {
        kx: 2.0,
        ..Transform::IDENTITY
    };
    assert_eq!(p.evaluate(&k2), 0.0);
    assert!(p.evaluate(&Transform::IDENTITY) > 0.3);
}

#[test]
fn sampling_is_strided_and_bounded() {
    let m = full(10, 10);
    let a = object(0, 0, &rows(&m), |x, y| [x as u8, y as u8, 0]);
    let b = object(0, 0, &rows(&full(12, 12)), |x, y| [x as u8, y as u8, 0]);
    let cfg = DissimilarityConfig {
        max_samples: 7,
        ..DissimilarityConfig::default()
    };
    let p = PairProblem::new(&a, &b, &cfg);
    assert_eq!(p.samples(), 7);
    // Ranks 0, 14, 28, ..., 85 of 100: the first sample is the top-left pixel, the last in row 8.
    assert_eq!((p.xs[0], p.ys[0]), (-4.5, -4.5));
    assert_eq!((p.xs[6], p.ys[6]), (0.5, 3.5));
    let all = PairProblem::new(&a, &b, &DissimilarityConfig::default());
    assert_eq!(all.samples(), 100);
}

/// The scalar loop, the reference of the SIMD one.
pub(crate) fn evaluate_scalar(p: &PairProblem, t: &Transform) -> f32 {
    p.dissimilarity_of(p.tally_scalar(t))
}

fn textured(x0: u32, y0: u32, w: usize, h: usize, seed: u32) -> DetectedObject {
    let m: Vec<Vec<u8>> = (0..h)
        .map(|y| {
            (0..w)
                .map(|x| ((x * 7 + y * 3 + seed as usize) % 5 != 0) as u8)
                .collect()
        })
        .collect();
    object(x0, y0, &rows(&m), |x, y| {
        let v = x
            .wrapping_mul(2_654_435_761)
            .wrapping_add(y.wrapping_mul(40_503) ^ seed);
        [(v >> 3) as u8, (v >> 11) as u8, (v >> 19) as u8]
    })
}

proptest::proptest! {
    #[test]
    fn simd_evaluate_is_bit_identical_to_scalar(
        sw in 1usize..19, sh in 1usize..13, bw in 1usize..40, bh in 1usize..30,
        kx in -3.0f32..3.0, ky in -3.0f32..3.0, dx in -40.0f32..40.0, dy in -40.0f32..40.0,
        seed in 0u32..1000, samples in 1u32..300,
    ) {
        let a = textured(3, 5, sw, sh, seed);
        let b = textured(40, 9, bw, bh, seed ^ 0x55);
        let cfg = DissimilarityConfig { max_samples: samples, outside_cost: 0.7 };
        let p = PairProblem::new(&a, &b, &cfg);
        let t = Transform { kx, ky, dx, dy };
        if p.samples() > 0 {
            proptest::prop_assert_eq!(p.evaluate(&t).to_bits(), evaluate_scalar(&p, &t).to_bits());
        }
    }
}

#[test]
fn evaluate_many_is_bit_identical_to_evaluate() {
    let a = textured(0, 0, 13, 7, 5);
    let b = textured(20, 20, 19, 11, 6);
    let p = PairProblem::new(&a, &b, &DissimilarityConfig::default());
    let ts: Vec<Transform> = (0..11)
        .map(|i| Transform {
            kx: 0.8 + 0.05 * i as f32,
            ky: 1.3 - 0.04 * i as f32,
            dx: i as f32 - 5.0,
            dy: if i == 7 {
                f32::NAN
            } else {
                2.0 - 0.5 * i as f32
            },
        })
        .collect();
    let mut out = vec![0.0f32; ts.len()];
    p.evaluate_many(&ts, &mut out);
    for (t, o) in ts.iter().zip(&out) {
        assert_eq!(o.to_bits(), evaluate_scalar(&p, t).to_bits(), "{t:?}");
    }
    let empty = PairProblem::empty();
    let mut one = [0.0f32; 5];
    empty.evaluate_many(&ts[..5], &mut one);
    assert_eq!(one, [1.0; 5]);
}

#[test]
fn simd_evaluate_handles_extreme_transforms_like_scalar() {
    let a = textured(0, 0, 11, 7, 3);
    let b = textured(20, 20, 17, 9, 4);
    let p = PairProblem::new(&a, &b, &DissimilarityConfig::default());
    for v in [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        1e30,
        -1e30,
        0.0,
        -0.0,
        0.49,
        0.5,
    ] {
        for t in [
            Transform {
                kx: v,
                ..Transform::IDENTITY
            },
            Transform {
                ky: v,
                ..Transform::IDENTITY
            },
            Transform {
                dx: v,
                dy: -v,
                ..Transform::IDENTITY
            },
        ] {
            assert_eq!(
                p.evaluate(&t).to_bits(),
                evaluate_scalar(&p, &t).to_bits(),
                "{t:?}"
            );
        }
    }
}

#[test]
fn prepare_reuses_buffers_like_new() {
    let a = textured(3, 5, 13, 9, 1);
    let b = textured(40, 9, 20, 14, 2);
    let c = textured(0, 0, 6, 4, 3);
    let cfg = DissimilarityConfig::default();
    let mut p = PairProblem::empty();
    assert_eq!(p.evaluate(&Transform::IDENTITY), 1.0);
    p.prepare(&a, &b, &cfg);
    assert_eq!(p, PairProblem::new(&a, &b, &cfg));
    p.prepare(&b, &c, &cfg);
    assert_eq!(p, PairProblem::new(&b, &c, &cfg));
}

#[test]
fn empty_object_costs_outside_cost() {
    let a = object(0, 0, &[&[0, 0]], |_, _| [0, 0, 0]);
    let b = object(0, 0, &[&[1, 1]], |_, _| [0, 0, 0]);
    let cfg = DissimilarityConfig {
        outside_cost: 0.75,
        ..DissimilarityConfig::default()
    };
    assert_eq!(dissimilarity(&a, &b, &Transform::IDENTITY, &cfg), 0.75);
}

#[test]
fn validate_rejects_bad_values() {
    assert!(DissimilarityConfig::default().validate().is_ok());
    let bad = DissimilarityConfig {
        outside_cost: 1.5,
        ..DissimilarityConfig::default()
    };
    assert!(bad.validate().is_err());
    let nan = DissimilarityConfig {
        outside_cost: f32::NAN,
        ..DissimilarityConfig::default()
    };
    assert!(nan.validate().is_err());
    let zero = DissimilarityConfig {
        max_samples: 0,
        ..DissimilarityConfig::default()
    };
    assert!(zero.validate().is_err());
}

#[test]
fn config_round_trips_through_json() {
    let cfg = DissimilarityConfig {
        outside_cost: 0.8,
        max_samples: 99,
    };
    let s = serde_json::to_string(&cfg).unwrap();
    assert_eq!(
        serde_json::from_str::<DissimilarityConfig>(&s).unwrap(),
        cfg
    );
    assert_eq!(
        serde_json::from_str::<DissimilarityConfig>("{}").unwrap(),
        DissimilarityConfig::default()
    );
    assert!(serde_json::from_str::<DissimilarityConfig>("{\"nope\":1}").is_err());
}

#[test]
fn floor_small_is_the_truncating_cast() {
    let check = |v: f32| {
        assert_eq!(super::kernel::floor_small(v), v as i32, "{v:?}");
    };
    // Every integer below 2^17 and the floats either side of it, halves and quarters.
    for n in 0..1u32 << 17 {
        let f = n as f32;
        check(f);
        check(f32::from_bits(f.to_bits() + 1));
        if n > 0 {
            check(f32::from_bits(f.to_bits() - 1));
        }
        check(f + 0.5);
        check(f + 0.25);
        check(f + 0.75);
    }
    // The top of the range and the small floats.
    for v in [
        4_194_302.5f32,
        4_194_301.5,
        4_194_303.0,
        4_194_303.5,
        1e-30,
        1e-45,
        0.0,
    ] {
        check(v);
    }
}

proptest::proptest! {
    #[test]
    fn floor_small_matches_the_cast_on_random_values(v in 0.0f32..4_194_303.0) {
        proptest::prop_assert_eq!(super::kernel::floor_small(v), v as i32);
    }
}
