//! The differential image (paper, step 2): per pixel the length of the RGB difference vector between
//! the frame and the background, `sqrt(dR^2 + dG^2 + dB^2)`, rounded, 0..=441.

use crate::background::Background;
use crate::frame::{DiffImage, FrameError, RgbFrame, check_same_size};
use crate::par::{PARALLEL_BAND_PX, simd_kernel};
use rayon::prelude::*;

/// Largest difference value: `sqrt(3) * 255 = 441.67`, clamped to 441 after rounding.
pub const MAX_DIFFERENCE: u16 = 441;

/// Writes `|frame - bg|` (rounded RGB vector length, at most [`MAX_DIFFERENCE`]) into `out`; all three
/// must have the same size.
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub fn difference(
    frame: &RgbFrame,
    bg: &Background,
    out: &mut DiffImage,
) -> Result<(), FrameError> {
    check_same_size(bg.size(), frame.size())?;
    check_same_size(bg.size(), out.size())?;
    let out = out.as_raw_mut();
    let (f, b) = (frame.as_raw(), bg.as_raw());
    if out.len() >= 2 * PARALLEL_BAND_PX {
        // Large frames: bands of rows on the rayon pool (same result, any thread count).
        out.par_chunks_mut(PARALLEL_BAND_PX)
            .zip(f.par_chunks(3 * PARALLEL_BAND_PX))
            .zip(b.par_chunks(3 * PARALLEL_BAND_PX))
            .for_each(|((o, f), b)| difference_band(o, f, b));
    } else {
        difference_band(out, f, b);
    }
    Ok(())
}

simd_kernel! {
    /// The difference of one run of pixels: `out[i] = |f[3i..3i+3] - b[3i..3i+3]|`.
    fn difference_band(out: &mut [u16], f: &[u8], b: &[f32]) {
        // Blocks of 64 pixels through fixed-size arrays: the squares are a contiguous loop, the sum
        // of each pixel's three squares a stride-3 loop, and the rounding a bit trick; all three
        // vectorise (no per-pixel branches).
        const P: usize = 64;
        let body = out.len() / P * P;
        let mut sq = [0f32; 3 * P];
        for ((o, fc), bc) in out[..body]
            .chunks_exact_mut(P)
            .zip(f.chunks_exact(3 * P))
            .zip(b.chunks_exact(3 * P))
        {
            for ((s, &fv), &bv) in sq.iter_mut().zip(fc).zip(bc) {
                let d = fv as f32 - bv;
                *s = d * d;
            }
            for (o, t) in o.iter_mut().zip(sq.chunks_exact(3)) {
                *o = pixel_length(t[0] + t[1] + t[2]);
            }
        }
        for i in body..out.len() {
            let mut s = 0.0;
            for c in 0..3 {
                let d = f[3 * i + c] as f32 - b[3 * i + c];
                s += d * d;
            }
            out[i] = pixel_length(s);
        }
    }
}

/// Square root of a squared RGB distance (at most 3 * 255^2), rounded to the nearest integer and
/// clamped to [`MAX_DIFFERENCE`]. Adding 2^23 leaves the rounded value in the low mantissa bits,
/// which avoids a branchy float-to-integer conversion.
#[inline(always)]
fn pixel_length(sq: f32) -> u16 {
    const MAGIC: f32 = 8_388_608.0; // 2^23
    let v = sq.max(0.0).sqrt() + MAGIC;
    (v.to_bits().wrapping_sub(MAGIC.to_bits())).min(MAX_DIFFERENCE as u32) as u16
}

#[cfg(test)]
mod tests {
    #[test]
    fn parallel_bands_equal_one_pass() {
        // 640x240 is above the parallel threshold; values from a simple LCG.
        let (w, h) = (640u32, 240u32);
        let mut x = 12345u32;
        let mut next = || {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            (x >> 16) as u8
        };
        let bg_frame = RgbFrame::from_raw(w, h, (0..w * h * 3).map(|_| next()).collect()).unwrap();
        let frame = RgbFrame::from_raw(w, h, (0..w * h * 3).map(|_| next()).collect()).unwrap();
        let bg = Background::from_frame(&bg_frame);
        let mut banded = DiffImage::new(w, h);
        difference(&frame, &bg, &mut banded).unwrap();
        let mut whole = vec![0u16; (w * h) as usize];
        difference_band(&mut whole, frame.as_raw(), bg.as_raw());
        assert_eq!(banded.as_raw(), &whole[..]);
        assert!(whole.iter().any(|&v| v > 100));
    }

    use super::*;
    use proptest::prelude::*;

    #[test]
    fn vector_length_by_hand() {
        let bg = Background::from_frame(
            &RgbFrame::from_raw(
                2,
                2,
                vec![10, 10, 10, 0, 0, 0, 255, 255, 255, 100, 100, 100],
            )
            .unwrap(),
        );
        let f = RgbFrame::from_raw(
            2,
            2,
            vec![13, 14, 10, 255, 255, 255, 0, 0, 0, 101, 101, 100],
        )
        .unwrap();
        let mut out = DiffImage::new(2, 2);
        difference(&f, &bg, &mut out).unwrap();
        // (3,4,0) -> 5; full white vs black -> 441.67 clamped to 441; (1,1,0) -> 1.414 -> 1.
        assert_eq!(out.as_raw(), &[5, 441, 441, 1]);
        // A 5x3 frame covers both the 8-pixel body and the remainder: compare with the formula.
        let fv: Vec<u8> = (0..45).map(|i| (i * 37 % 256) as u8).collect();
        let bv: Vec<u8> = (0..45).map(|i| (i * 91 % 256) as u8).collect();
        let bg = Background::from_frame(&RgbFrame::from_raw(5, 3, bv.clone()).unwrap());
        let mut out = DiffImage::new(5, 3);
        difference(
            &RgbFrame::from_raw(5, 3, fv.clone()).unwrap(),
            &bg,
            &mut out,
        )
        .unwrap();
        for i in 0..15 {
            let s: f64 = (0..3)
                .map(|c| (fv[3 * i + c] as f64 - bv[3 * i + c] as f64).powi(2))
                .sum();
            assert_eq!(
                out.as_raw()[i],
                (s.sqrt().round() as u16).min(441),
                "pixel {i}"
            );
        }
        assert!(difference(&f, &bg, &mut DiffImage::new(1, 1)).is_err());
    }

    /// The plain formula of one pixel, in the kernel's `f32` arithmetic (each channel's difference
    /// squared, the three squares added in channel order, the square root rounded half to even as
    /// the `2^23` trick does, clamped): [`difference_band`] promises exactly this, to the bit.
    fn formula(f: &[u8], b: &[f32]) -> u16 {
        let d = |c: usize| f[c] as f32 - b[c];
        let s = d(0) * d(0) + d(1) * d(1) + d(2) * d(2);
        (s.sqrt().round_ties_even() as u32).min(MAX_DIFFERENCE as u32) as u16
    }

    /// A frame of `w x h` pixels, any values.
    fn arb_frame(w: u32, h: u32) -> impl Strategy<Value = RgbFrame> {
        proptest::collection::vec(any::<u8>(), (w * h * 3) as usize)
            .prop_map(move |v| RgbFrame::from_raw(w, h, v).unwrap())
    }

    proptest! {
        /// Frames of up to 200x20 pixels (many 64-pixel blocks of the vector body, plus a tail)
        /// against [`formula`], exactly; the background is moved off integer values by one update
        /// at an arbitrary rate, so that the squares and the rounding see fractional differences.
        #[test]
        fn vector_body_and_tail_equal_the_formula(
            (bg0, bg1, frame) in (1u32..=200, 1u32..=20)
                .prop_flat_map(|(w, h)| (arb_frame(w, h), arb_frame(w, h), arb_frame(w, h))),
            rate in 0.0f32..=1.0,
        ) {
            use crate::background::BackgroundConfig;
            use crate::frame::Mask;
            let (w, h) = frame.size();
            let mut bg = Background::from_frame(&bg0);
            let cfg = BackgroundConfig {
                rate_off_objects: rate,
                mask_growth_px: 0,
                ..BackgroundConfig::default()
            };
            bg.update(&bg1, &Mask::new(w, h), &cfg).unwrap();
            let mut out = DiffImage::new(w, h);
            difference(&frame, &bg, &mut out).unwrap();
            let (f, b) = (frame.as_raw(), bg.as_raw());
            for (i, &o) in out.as_raw().iter().enumerate() {
                prop_assert_eq!(
                    o,
                    formula(&f[3 * i..3 * i + 3], &b[3 * i..3 * i + 3]),
                    "pixel {} of {}x{}", i, w, h
                );
            }
        }
    }
}
