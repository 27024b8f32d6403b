//! The differential image (paper, step 2): per pixel the length of the RGB difference vector between
//! the frame and the background, `sqrt(dR^2 + dG^2 + dB^2)`, rounded, 0..=441.

use crate::background::Background;
use crate::frame::{DiffImage, FrameError, RgbFrame, check_same_size};

/// Largest difference value: `sqrt(3) * 255 = 441.67`, clamped to 441 after rounding.
pub const MAX_DIFFERENCE: u16 = 441;

/// Writes `|frame - bg|` (rounded RGB vector length, at most [`MAX_DIFFERENCE`]) into `out`; all three
/// must have the same size.
pub fn difference(
    frame: &RgbFrame,
    bg: &Background,
    out: &mut DiffImage,
) -> Result<(), FrameError> {
    check_same_size(bg.size(), frame.size())?;
    check_same_size(bg.size(), out.size())?;
    // Blocks of 64 pixels through fixed-size arrays: the squares are a contiguous loop, the sum
    // of each pixel's three squares a stride-3 loop, and the rounding a bit trick; all three
    // vectorise (no per-pixel branches).
    const P: usize = 64;
    let out = out.as_raw_mut();
    let (f, b) = (frame.as_raw(), bg.as_raw());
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
    Ok(())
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
    use super::*;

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
}
