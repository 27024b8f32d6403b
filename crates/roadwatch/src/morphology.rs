//! Binary cleaning of the thresholded mask (majority vote, opening/closing), plus the dilation the
//! background update uses and the erosion; square windows with replicated borders (see
//! [`crate::filter`] for the window machinery they share with the smoothing).

use crate::config::{ConfigError, check_range};
use crate::filter::{FilterScratch, MAX_RADIUS_PX, box_sums, clamp_idx, resize};
use crate::frame::{FrameError, Mask, check_same_size};
use crate::par::{for_row_bands, simd_kernel};
use serde::{Deserialize, Serialize};

/// Binary cleaning of the thresholded mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CleaningMethod {
    /// The mask is copied.
    None,
    /// A pixel is set when more than half of its window is set (fills pinholes, removes specks).
    #[default]
    Majority,
    /// Morphological opening (erode then dilate) followed by closing (dilate then erode), square
    /// structuring element.
    OpenClose,
}

/// Default cleaning method (roadwatch choice: a majority vote both removes isolated noise pixels and
/// fills small holes, in one pass).
pub const DEFAULT_CLEANING: CleaningMethod = CleaningMethod::Majority;
/// Default cleaning radius in pixels (roadwatch choice, tuned on CDnet highway: a 7x7 vote closes the
/// gaps inside vehicles at 320x240 (F 0.944 at 5x5, 0.951 at 7x7, 0.955 at 11x11) while staying
/// narrower than the gap between lanes).
pub const DEFAULT_CLEANING_RADIUS_PX: u32 = 3;

/// Configuration of the binary cleaning.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CleaningConfig {
    /// Which cleaning.
    pub method: CleaningMethod,
    /// Window radius in pixels, 0..=[`MAX_RADIUS_PX`]; 0 copies.
    pub radius_px: u32,
}

impl Default for CleaningConfig {
    fn default() -> Self {
        Self {
            method: DEFAULT_CLEANING,
            radius_px: DEFAULT_CLEANING_RADIUS_PX,
        }
    }
}

impl CleaningConfig {
    /// Checks the radius.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("cleaning.radius_px", self.radius_px, 0, MAX_RADIUS_PX)
    }
}

simd_kernel! {
    /// Largest value (0 for an empty slice).
    fn max_u8(v: &[u8]) -> u8 {
        v.iter().fold(0, |a, &b| a.max(b))
    }
}

/// Largest radius of [`majority_u8`]: a 15x15 window counts at most 225, within a byte.
const MAJORITY_U8_MAX_RADIUS: usize = 7;

simd_kernel! {
    /// Majority vote of a 0/1 mask (replicated borders) in 8-bit lanes: a pixel is set when more
    /// than half of its `(2r+1)^2` window is set; `r <= MAJORITY_U8_MAX_RADIUS`. Writes the rows of
    /// `dst`, a band of whole rows of the `w x h` image starting at row `y0`.
    fn majority_u8(src: &[u8], dst: &mut [u8], w: usize, h: usize, r: usize, y0: usize) {
        const L: usize = 32;
        let k = 2 * r + 1;
        let half = (k * k / 2) as u8;
        let mut buf = [0u8; crate::frame::MAX_FRAME_SIDE_PX as usize + 2 * MAJORITY_U8_MAX_RADIUS];
        let col = &mut buf[..w + 2 * r];
        let row = |y: isize| &src[clamp_idx(y, h) * w..][..w];
        for (dy, out) in dst.chunks_exact_mut(w).enumerate() {
            let y = y0 + dy;
            let inner = &mut col[r..r + w];
            if dy == 0 {
                inner.fill(0);
                for sy in y as isize - r as isize..=y as isize + r as isize {
                    for (c, &v) in inner.iter_mut().zip(row(sy)) {
                        *c += v;
                    }
                }
            } else {
                let (add, sub) = (y as isize + r as isize, y as isize - 1 - r as isize);
                if clamp_idx(add, h) != clamp_idx(sub, h) {
                    for ((c, &a), &s) in inner.iter_mut().zip(row(add)).zip(row(sub)) {
                        *c = *c + a - s;
                    }
                }
            }
            let (first, last) = (col[r], col[r + w - 1]);
            col[..r].fill(first);
            col[r + w..].fill(last);
            let body = w / L * L;
            for (x0, o) in (0..body).step_by(L).zip(out[..body].chunks_exact_mut(L)) {
                let seg = &col[x0..x0 + L + k - 1];
                let mut s = [0u8; L];
                for dx in 0..k {
                    for (s, &v) in s.iter_mut().zip(&seg[dx..dx + L]) {
                        *s += v;
                    }
                }
                for (o, &s) in o.iter_mut().zip(&s) {
                    *o = (s > half) as u8;
                }
            }
            for (x, o) in out.iter_mut().enumerate().skip(body) {
                let s: u32 = col[x..x + k].iter().map(|&v| v as u32).sum();
                *o = (s > half as u32) as u8;
            }
        }
    }
}

/// Cleans the binary mask `src` into `dst` (same size) with the configured method.
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub fn clean(
    src: &Mask,
    dst: &mut Mask,
    cfg: &CleaningConfig,
    scratch: &mut FilterScratch,
) -> Result<(), FrameError> {
    check_same_size(src.size(), dst.size())?;
    let (w, h) = (src.width() as usize, src.height() as usize);
    let r = cfg.radius_px.min(MAX_RADIUS_PX) as usize;
    if r == 0 || cfg.method == CleaningMethod::None {
        dst.as_raw_mut().copy_from_slice(src.as_raw());
        return Ok(());
    }
    match cfg.method {
        CleaningMethod::None => unreachable!("handled above"),
        CleaningMethod::Majority if r <= MAJORITY_U8_MAX_RADIUS && max_u8(src.as_raw()) <= 1 => {
            let (src, dst) = (src.as_raw(), dst.as_raw_mut());
            for_row_bands(dst, w, |y0, band| majority_u8(src, band, w, h, r, y0));
        }
        CleaningMethod::Majority => {
            let half = (((2 * r + 1) * (2 * r + 1)) / 2) as u32;
            let out = dst.as_raw_mut();
            box_sums(
                src.as_raw(),
                w,
                h,
                r,
                &mut scratch.col,
                &mut scratch.row,
                |y, sums| {
                    for (o, &v) in out[y * w..y * w + w].iter_mut().zip(sums) {
                        *o = (v > half) as u8;
                    }
                },
            );
        }
        CleaningMethod::OpenClose => {
            resize(&mut scratch.mask, w * h);
            let tmp = &mut scratch.mask[..w * h];
            let out = dst.as_raw_mut();
            morph::<false>(src.as_raw(), tmp, w, h, r);
            morph::<true>(tmp, out, w, h, r);
            tmp.copy_from_slice(out);
            morph::<true>(tmp, out, w, h, r);
            tmp.copy_from_slice(out);
            morph::<false>(tmp, out, w, h, r);
        }
    }
    Ok(())
}

/// Dilates the binary mask `src` into `dst` (same size) by a square of side `2 * radius_px + 1`;
/// `radius_px` is clamped to [`MAX_RADIUS_PX`]; 0 copies.
pub fn dilate(src: &Mask, dst: &mut Mask, radius_px: u32) -> Result<(), FrameError> {
    check_same_size(src.size(), dst.size())?;
    let (w, h) = (src.width() as usize, src.height() as usize);
    if radius_px == 0 {
        // A copy (the background update's default), in row bands for large frames.
        let src = src.as_raw();
        for_row_bands(dst.as_raw_mut(), w, |y0, band| {
            band.copy_from_slice(&src[y0 * w..y0 * w + band.len()])
        });
        return Ok(());
    }
    morph::<true>(
        src.as_raw(),
        dst.as_raw_mut(),
        w,
        h,
        radius_px.min(MAX_RADIUS_PX) as usize,
    );
    Ok(())
}

/// Erodes the binary mask `src` into `dst` (same size) by a square of side `2 * radius_px + 1`;
/// `radius_px` is clamped to [`MAX_RADIUS_PX`]; 0 copies.
pub fn erode(src: &Mask, dst: &mut Mask, radius_px: u32) -> Result<(), FrameError> {
    check_same_size(src.size(), dst.size())?;
    let (w, h) = (src.width() as usize, src.height() as usize);
    morph::<false>(
        src.as_raw(),
        dst.as_raw_mut(),
        w,
        h,
        radius_px.min(MAX_RADIUS_PX) as usize,
    );
    Ok(())
}

/// Square dilation (`DILATE`, max) or erosion (min) of a 0/1 mask, separable: rows of `src` are
/// combined vertically into `dst`, then each `dst` row horizontally in place through a stack copy.
fn morph<const DILATE: bool>(src: &[u8], dst: &mut [u8], w: usize, h: usize, r: usize) {
    const PAD: usize = MAX_RADIUS_PX as usize;
    let op = |a: u8, b: u8| if DILATE { a | b } else { a & b };
    for y in 0..h {
        let out = &mut dst[y * w..y * w + w];
        let y0 = clamp_idx(y as isize - r as isize, h);
        let y1 = clamp_idx(y as isize + r as isize, h);
        out.copy_from_slice(&src[y0 * w..y0 * w + w]);
        for sy in y0 + 1..=y1 {
            for (o, &v) in out.iter_mut().zip(&src[sy * w..sy * w + w]) {
                *o = op(*o, v);
            }
        }
    }
    if r == 0 {
        return;
    }
    let mut buf = [0u8; crate::frame::MAX_FRAME_SIDE_PX as usize + 2 * PAD];
    for y in 0..h {
        let row = &mut dst[y * w..y * w + w];
        let b = &mut buf[..w + 2 * r];
        b[r..r + w].copy_from_slice(row);
        let (first, last) = (row[0], row[w - 1]);
        b[..r].fill(first);
        b[r + w..].fill(last);
        row.copy_from_slice(&b[..w]);
        for k in 1..=2 * r {
            for (o, &v) in row.iter_mut().zip(&b[k..k + w]) {
                *o = op(*o, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::tests::naive;
    use crate::frame::DiffImage;
    use proptest::prelude::*;

    fn mask(w: u32, h: u32, v: &[u8]) -> Mask {
        Mask::from_raw(w, h, v.to_vec()).unwrap()
    }

    /// Strict majority of ones in the window (the majority vote's definition).
    fn naive_majority(v: Vec<u16>) -> u16 {
        (v.iter().filter(|&&x| x == 1).count() > v.len() / 2) as u16
    }

    /// A 0/1 mask as a difference image, to compare with [`naive`].
    fn as_diff(m: &Mask) -> DiffImage {
        DiffImage::from_raw(
            m.width(),
            m.height(),
            m.as_raw().iter().map(|&v| v as u16).collect(),
        )
        .unwrap()
    }

    #[test]
    fn majority_and_morphology_by_hand() {
        #[rustfmt::skip]
        let m = mask(5, 4, &[
            0, 1, 1, 1, 0,
            0, 1, 0, 1, 0,
            0, 1, 1, 1, 0,
            1, 0, 0, 0, 0,
        ]);
        let mut out = Mask::new(5, 4);
        let mut s = FilterScratch::new();
        let cfg = CleaningConfig {
            method: CleaningMethod::Majority,
            radius_px: 1,
        };
        clean(&m, &mut out, &cfg, &mut s).unwrap();
        // The hole at (2,1) has 8 set neighbours: filled. The corner pixel (0,3) counts itself
        // four times through the replicated border: rows y=2,3,3 x=0,0,1 ->
        // [0,0,1],[1,1,0],[1,1,0] = 5 of 9: kept. (1,3): [0,1,1],[1,0,0],[1,0,0] = 4: cleared.
        assert_eq!(out.get(2, 1), 1);
        assert_eq!(out.get(0, 3), 1);
        assert_eq!(out.get(1, 3), 0);
        // (0,0): rows y=0,0,1 x=0,0,1 -> [0,0,1],[0,0,1],[0,0,1] = 3: cleared.
        assert_eq!(out.get(0, 0), 0);

        let mut d = Mask::new(5, 4);
        dilate(
            &mask(5, 4, &{
                let mut v = [0u8; 20];
                v[7] = 1; // (2,1)
                v
            }),
            &mut d,
            1,
        )
        .unwrap();
        #[rustfmt::skip]
        let expected = [
            0, 1, 1, 1, 0,
            0, 1, 1, 1, 0,
            0, 1, 1, 1, 0,
            0, 0, 0, 0, 0,
        ];
        assert_eq!(d.as_raw(), &expected);
        let mut e = Mask::new(5, 4);
        erode(&d, &mut e, 1).unwrap();
        // Erosion with replicated borders: (2,1) survives; (2,0) too since row -1 replicates row 0.
        #[rustfmt::skip]
        let eroded = [
            0, 0, 1, 0, 0,
            0, 0, 1, 0, 0,
            0, 0, 0, 0, 0,
            0, 0, 0, 0, 0,
        ];
        assert_eq!(e.as_raw(), &eroded);

        // Open-close removes a lone pixel and keeps a 3x3 block (away from the border, where the
        // replicated edge would let the closing grow it).
        let mut v = [0u8; 81];
        v[0] = 1;
        for y in 3..6 {
            for x in 3..6 {
                v[y * 9 + x] = 1;
            }
        }
        let m = mask(9, 9, &v);
        let mut out = Mask::new(9, 9);
        let cfg = CleaningConfig {
            method: CleaningMethod::OpenClose,
            radius_px: 1,
        };
        clean(&m, &mut out, &cfg, &mut s).unwrap();
        let mut expected = v;
        expected[0] = 0;
        assert_eq!(out.as_raw(), &expected);
        assert!(clean(&m, &mut Mask::new(6, 9), &cfg, &mut s).is_err());
    }

    fn arb_mask() -> impl Strategy<Value = Mask> {
        (1u32..12, 1u32..12).prop_flat_map(|(w, h)| {
            proptest::collection::vec(0u8..=1, (w * h) as usize)
                .prop_map(move |v| Mask::from_raw(w, h, v).unwrap())
        })
    }

    #[test]
    fn row_bands_of_a_large_image_equal_the_naive_vote() {
        // 700x200 = 140000 pixels: split into row bands (of 93 rows) by the vote.
        let (w, h) = (700u32, 200u32);
        let mut x = 7u32;
        let mut next = || {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            x >> 16
        };
        // The values the smoothing's twin test draws first (the same mask as before the split).
        for _ in 0..w * h {
            next();
        }
        let m = Mask::from_raw(w, h, (0..w * h).map(|_| (next() % 2) as u8).collect()).unwrap();
        let mut d = Mask::new(w, h);
        let cfg = CleaningConfig {
            method: CleaningMethod::Majority,
            radius_px: 3,
        };
        clean(&m, &mut d, &cfg, &mut FilterScratch::new()).unwrap();
        let as16 =
            DiffImage::from_raw(w, h, m.as_raw().iter().map(|&v| v as u16).collect()).unwrap();
        let nm = naive(&as16, 3, |v| {
            (v.iter().filter(|&&x| x == 1).count() > 24) as u16
        });
        assert_eq!(
            d.as_raw().iter().map(|&v| v as u16).collect::<Vec<_>>(),
            nm.into_raw()
        );
    }

    fn arb_wide_mask() -> impl Strategy<Value = Mask> {
        (1u32..100, 1u32..24, 0.3f64..0.7).prop_flat_map(|(w, h, p)| {
            proptest::collection::vec(proptest::bool::weighted(p), (w * h) as usize).prop_map(
                move |v| Mask::from_raw(w, h, v.into_iter().map(u8::from).collect()).unwrap(),
            )
        })
    }

    proptest! {
        /// The 8-bit majority vote (radius up to 7) over rows wider than its 32-pixel blocks, and
        /// the 32-bit path above it.
        #[test]
        fn majority_fast_path_matches_naive(m in arb_wide_mask(), r in 0u32..=8) {
            let img = as_diff(&m);
            let mut d = Mask::new(m.width(), m.height());
            let cfg = CleaningConfig { method: CleaningMethod::Majority, radius_px: r };
            clean(&m, &mut d, &cfg, &mut FilterScratch::new()).unwrap();
            let nm = naive(&img, r, naive_majority);
            prop_assert_eq!(as_diff(&d), nm);
        }


        #[test]
        fn morphology_matches_naive(m in arb_mask(), r in 0u32..4) {
            let img = as_diff(&m);
            let mut d = Mask::new(m.width(), m.height());
            dilate(&m, &mut d, r).unwrap();
            let nd = naive(&img, r, |v| *v.iter().max().unwrap());
            prop_assert_eq!(as_diff(&d), nd);
            erode(&m, &mut d, r).unwrap();
            let ne = naive(&img, r, |v| *v.iter().min().unwrap());
            prop_assert_eq!(as_diff(&d), ne);
            let cfg = CleaningConfig { method: CleaningMethod::Majority, radius_px: r };
            clean(&m, &mut d, &cfg, &mut FilterScratch::new()).unwrap();
            let nm = naive(&img, r, naive_majority);
            prop_assert_eq!(as_diff(&d), nm);
        }
    }
}
