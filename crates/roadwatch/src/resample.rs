//! Integer-factor resampling of RGB frames: box averaging down to the processing size
//! (`downscale_box`) and pixel replication back up for display ([`upscale_nearest`]).
//!
//! The pipeline's pixel defaults (minimum area, displacement gates, filter sizes) are calibrated for
//! frames about 320-480 pixels wide, like the paper's; a 1080p frame is processed after averaging
//! each `f x f` block into one pixel (see `InputConfig` in the pipeline module). Averaging is exact
//! integer arithmetic, rounded half up: `(sum + f*f/2) / (f*f)` per channel. The last
//! `width % f` columns and `height % f` rows (fewer than `f` pixels) are left out.
//!
//! Frames of at least `PARALLEL_MIN_PIXELS` input pixels are processed in horizontal bands on the
//! rayon pool; the result does not depend on the number of threads.

use crate::frame::{FrameError, Plane, RgbFrame, check_same_size};
use rayon::prelude::*;

/// Largest supported factor.
pub const MAX_FACTOR: u32 = 8;

/// Input size (pixels) from which [`downscale_box`] uses parallel bands (roadwatch choice: below
/// about 0.5 Mpixel one band takes well under a millisecond and threads cost more than they save).
pub(crate) const PARALLEL_MIN_PIXELS: usize = 500_000;

/// The size of a `width x height` frame box-averaged by `factor` (at least 1x1 when the frame is
/// at least `factor` pixels in each direction; 0 otherwise). `factor` is clamped to
/// 1..=[`MAX_FACTOR`].
pub(crate) fn downscaled_size(width: u32, height: u32, factor: u32) -> (u32, u32) {
    let f = factor.clamp(1, MAX_FACTOR);
    (width / f, height / f)
}

/// Box-averages `src` by `factor` (clamped to 1..=[`MAX_FACTOR`]) into `dst`, which must have the
/// size given by [`downscaled_size`]. Factor 1 copies.
///
/// # Errors
/// [`FrameError::SizeMismatch`] if `dst` has the wrong size.
pub(crate) fn downscale_box(
    src: &RgbFrame,
    factor: u32,
    dst: &mut RgbFrame,
) -> Result<(), FrameError> {
    let factor = factor.clamp(1, MAX_FACTOR);
    let (w, h) = downscaled_size(src.width(), src.height(), factor);
    check_same_size((w, h), dst.size())?;
    if w == 0 || h == 0 {
        return Ok(());
    }
    let src_stride = src.width() as usize * 3;
    let dst_stride = w as usize * 3;
    let f = factor as usize;
    let src = src.as_raw();
    let dst = dst.as_raw_mut();
    let band = |(oy, out): (usize, &mut [u8])| {
        let rows = &src[oy * f * src_stride..(oy * f + f) * src_stride];
        match f {
            1 => out.copy_from_slice(&rows[..dst_stride]),
            2 => box_row::<2>(rows, src_stride, out),
            3 => box_row::<3>(rows, src_stride, out),
            4 => box_row::<4>(rows, src_stride, out),
            5 => box_row::<5>(rows, src_stride, out),
            6 => box_row::<6>(rows, src_stride, out),
            7 => box_row::<7>(rows, src_stride, out),
            _ => box_row::<8>(rows, src_stride, out),
        }
    };
    if src.len() / 3 >= PARALLEL_MIN_PIXELS {
        dst.par_chunks_exact_mut(dst_stride)
            .enumerate()
            .for_each(band);
    } else {
        dst.chunks_exact_mut(dst_stride).enumerate().for_each(band);
    }
    Ok(())
}

/// One output row from the `F` input rows in `rows` (each `stride` bytes): the rows are first
/// summed column by column into 16-bit sums (a loop the compiler vectorises), then each output
/// pixel adds its `F` columns per channel.
#[inline(always)]
fn box_row<const F: usize>(rows: &[u8], stride: usize, out: &mut [u8]) {
    /// Output pixels per chunk, so that the column sums fit on the stack (12 KiB at F = 8).
    const CHUNK_PX: usize = 256;
    let n = (F * F) as u32;
    let mut acc = [0u16; CHUNK_PX * 3 * 8];
    for (chunk_index, out_chunk) in out.chunks_mut(CHUNK_PX * 3).enumerate() {
        let x0 = chunk_index * CHUNK_PX * 3 * F;
        let len = out_chunk.len() * F;
        let acc = &mut acc[..len];
        for (a, &v) in acc.iter_mut().zip(&rows[x0..x0 + len]) {
            *a = v as u16;
        }
        for r in 1..F {
            let row = &rows[r * stride + x0..r * stride + x0 + len];
            for (a, &v) in acc.iter_mut().zip(row) {
                *a += v as u16;
            }
        }
        for (o, block) in out_chunk.chunks_exact_mut(3).zip(acc.chunks_exact(3 * F)) {
            let mut s = [0u32; 3];
            for px in block.chunks_exact(3) {
                s[0] += px[0] as u32;
                s[1] += px[1] as u32;
                s[2] += px[2] as u32;
            }
            o[0] = ((s[0] + n / 2) / n) as u8;
            o[1] = ((s[1] + n / 2) / n) as u8;
            o[2] = ((s[2] + n / 2) / n) as u8;
        }
    }
}

/// Checks that `dst` is `factor` times `src` in each direction, plus at most `factor - 1` pixels (the
/// remainder [`downscale_box`] leaves out); returns the factor clamped to 1..=[`MAX_FACTOR`].
fn check_upscaled(src: (u32, u32), factor: u32, dst: (u32, u32)) -> Result<u32, FrameError> {
    let f = factor.clamp(1, MAX_FACTOR);
    let fits = |s: u32, d: u32| d >= s.saturating_mul(f) && d / f == s;
    if fits(src.0, dst.0) && fits(src.1, dst.1) {
        Ok(f)
    } else {
        check_same_size((src.0.saturating_mul(f), src.1.saturating_mul(f)), dst)?;
        Ok(f)
    }
}

/// Replicates every pixel of `src` into a `factor x factor` block of `dst` (for display of
/// processed-size images at the input size). `dst` may be up to `factor - 1` pixels bigger than
/// `factor` times `src` in each direction, like the input `src` was reduced from: the extra columns
/// and rows repeat the last ones. Factor 1 copies.
///
/// # Errors
/// [`FrameError::SizeMismatch`] if `dst` has another size.
pub fn upscale_nearest<T: Copy + Default>(
    src: &Plane<T>,
    factor: u32,
    dst: &mut Plane<T>,
) -> Result<(), FrameError> {
    let f = check_upscaled(src.size(), factor, dst.size())? as usize;
    let (sw, sh) = (src.width() as usize, src.height() as usize);
    let dw = dst.width() as usize;
    if sw == 0 || sh == 0 {
        return Ok(());
    }
    let src = src.as_raw();
    for (y, out) in dst.as_raw_mut().chunks_exact_mut(dw).enumerate() {
        let row = &src[(y / f).min(sh - 1) * sw..][..sw];
        for (x, o) in out.iter_mut().enumerate() {
            *o = row[(x / f).min(sw - 1)];
        }
    }
    Ok(())
}

/// [`upscale_nearest`] for RGB frames.
///
/// # Errors
/// [`FrameError::SizeMismatch`] if `dst` has the wrong size.
pub fn upscale_rgb_nearest(
    src: &RgbFrame,
    factor: u32,
    dst: &mut RgbFrame,
) -> Result<(), FrameError> {
    let f = check_upscaled(src.size(), factor, dst.size())? as usize;
    let (sw, sh) = (src.width() as usize, src.height() as usize);
    let dw = dst.width() as usize;
    let src = src.as_raw();
    for (y, out) in dst.as_raw_mut().chunks_exact_mut(dw * 3).enumerate() {
        let row = &src[(y / f).min(sh - 1) * sw * 3..][..sw * 3];
        for (x, o) in out.chunks_exact_mut(3).enumerate() {
            let i = (x / f).min(sw - 1) * 3;
            o.copy_from_slice(&row[i..i + 3]);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The obvious reference: per output pixel and channel, the rounded mean of its block.
    fn reference(src: &RgbFrame, f: u32) -> RgbFrame {
        let (w, h) = downscaled_size(src.width(), src.height(), f);
        let mut out = RgbFrame::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let mut s = [0u32; 3];
                for dy in 0..f {
                    for dx in 0..f {
                        let p = src.pixel(x * f + dx, y * f + dy);
                        for c in 0..3 {
                            s[c] += p[c] as u32;
                        }
                    }
                }
                let n = f * f;
                out.put_pixel(x, y, s.map(|v| ((v + n / 2) / n) as u8));
            }
        }
        out
    }

    #[test]
    fn two_by_two_average_rounds_half_up() {
        let mut src = RgbFrame::new(4, 2);
        // Block 0: 0, 1, 1, 1 -> 3/4 -> rounds to 1; block 1: 255 x4 -> 255.
        for (x, y, v) in [(0, 0, 0u8), (1, 0, 1), (0, 1, 1), (1, 1, 1)] {
            src.put_pixel(x, y, [v, 2 * v, 10]);
        }
        for (x, y) in [(2, 0), (3, 0), (2, 1), (3, 1)] {
            src.put_pixel(x, y, [255, 0, 128]);
        }
        let mut dst = RgbFrame::new(2, 1);
        downscale_box(&src, 2, &mut dst).unwrap();
        assert_eq!(dst.pixel(0, 0), [1, 2, 10]);
        assert_eq!(dst.pixel(1, 0), [255, 0, 128]);
        // Sum 2 of 4: exactly half, rounds up to 1 (0, 0, 1, 1).
        let mut half = RgbFrame::new(2, 2);
        half.put_pixel(0, 1, [1, 1, 1]);
        half.put_pixel(1, 1, [1, 1, 1]);
        let mut one = RgbFrame::new(1, 1);
        downscale_box(&half, 2, &mut one).unwrap();
        assert_eq!(one.pixel(0, 0), [1, 1, 1]);
    }

    #[test]
    fn remainder_is_dropped_and_sizes_checked() {
        assert_eq!(downscaled_size(1920, 1080, 4), (480, 270));
        assert_eq!(downscaled_size(1280, 720, 3), (426, 240));
        assert_eq!(downscaled_size(5, 5, 0), (5, 5));
        let src = RgbFrame::new(7, 5);
        let mut wrong = RgbFrame::new(4, 2);
        assert!(downscale_box(&src, 2, &mut wrong).is_err());
        let mut right = RgbFrame::new(3, 2);
        assert!(downscale_box(&src, 2, &mut right).is_ok());
        // Out-of-range factors are clamped: 0 acts as 1, 9 as 8.
        assert!(downscale_box(&src, 0, &mut right).is_err());
        let mut same = RgbFrame::new(7, 5);
        downscale_box(&src, 0, &mut same).unwrap();
        assert_eq!(same, src);
        assert_eq!(downscaled_size(64, 64, 9), (8, 8));
    }

    #[test]
    fn upscale_then_downscale_is_identity() {
        let mut src = RgbFrame::new(5, 3);
        for y in 0..3 {
            for x in 0..5 {
                src.put_pixel(x, y, [(x * 50) as u8, (y * 80) as u8, (x * y * 17) as u8]);
            }
        }
        for f in 1..=MAX_FACTOR {
            let mut up = RgbFrame::new(5 * f, 3 * f);
            upscale_rgb_nearest(&src, f, &mut up).unwrap();
            assert_eq!(up.pixel(4 * f + f - 1, 2 * f), src.pixel(4, 2));
            let mut down = RgbFrame::new(5, 3);
            downscale_box(&up, f, &mut down).unwrap();
            assert_eq!(down, src, "factor {f}");
        }
        let mut mask = Plane::<u8>::new(2, 1);
        mask.set(1, 0, 1);
        let mut big = Plane::<u8>::new(6, 3);
        upscale_nearest(&mask, 3, &mut big).unwrap();
        assert_eq!(big.row(2), &[0, 0, 0, 1, 1, 1]);
        assert!(upscale_nearest(&mask, 2, &mut big).is_err());
        // Up to factor - 1 extra columns and rows repeat the last ones.
        let mut bigger = Plane::<u8>::new(8, 5);
        upscale_nearest(&mask, 3, &mut bigger).unwrap();
        assert_eq!(bigger.row(4), &[0, 0, 0, 1, 1, 1, 1, 1]);
        assert!(upscale_nearest(&mask, 3, &mut Plane::<u8>::new(9, 3)).is_err());
        let mut rgb = RgbFrame::new(17, 11);
        upscale_rgb_nearest(&src, 3, &mut rgb).unwrap();
        assert_eq!(rgb.pixel(16, 10), src.pixel(4, 2));
    }

    #[test]
    fn wide_rows_cross_the_stack_chunk_and_parallel_bands_agree() {
        // 1100 px wide at factor 2: output rows of 550 px, more than one 256-px chunk; and more
        // than PARALLEL_MIN_PIXELS input pixels so the band path runs.
        let (w, h) = (1100u32, 460u32);
        let data: Vec<u8> = (0..w * h * 3)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect();
        let src = RgbFrame::from_raw(w, h, data).unwrap();
        assert!((w * h) as usize >= PARALLEL_MIN_PIXELS);
        for f in [2, 3, 8] {
            let (ow, oh) = downscaled_size(w, h, f);
            let mut dst = RgbFrame::new(ow, oh);
            downscale_box(&src, f, &mut dst).unwrap();
            assert_eq!(dst, reference(&src, f), "factor {f}");
        }
    }

    proptest! {
        #[test]
        fn downscale_matches_reference(w in 8u32..40, h in 8u32..20, f in 1u32..=8, seed in any::<u32>()) {
            let data: Vec<u8> = (0..w * h * 3)
                .map(|i| (i.wrapping_add(seed).wrapping_mul(2_654_435_761) >> 11) as u8)
                .collect();
            let src = RgbFrame::from_raw(w, h, data).unwrap();
            let (ow, oh) = downscaled_size(w, h, f);
            let mut dst = RgbFrame::new(ow, oh);
            downscale_box(&src, f, &mut dst).unwrap();
            prop_assert_eq!(dst, reference(&src, f));
        }
    }
}
