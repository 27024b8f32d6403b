//! Pre-filtering of the differential image (paper, step 3: an averaging filter): mean, median or
//! Gaussian smoothing over a square window (see [`crate::filter`] for the window machinery they
//! share with the binary cleaning).

use crate::config::{ConfigError, check_range};
use crate::filter::{FilterScratch, MAX_RADIUS_PX, box_sums, clamp_idx, resize};
use crate::frame::{DiffImage, FrameError, check_same_size};
use crate::par::{for_row_bands, simd_kernel};
use serde::{Deserialize, Serialize};

/// Smoothing filter applied to the differential image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SmoothingFilter {
    /// No smoothing: the difference image is copied.
    None,
    /// Box (averaging) filter, rounded to the nearest integer: the paper's choice.
    #[default]
    Mean,
    /// Median of the window.
    Median,
    /// Integer binomial approximation of a Gaussian (kernel row `2 * radius_px` of Pascal's
    /// triangle, standard deviation `sqrt(radius_px / 2)`), rounded.
    Gaussian,
}

/// Default smoothing filter (paper, step 3: averaging filter).
pub const DEFAULT_SMOOTHING: SmoothingFilter = SmoothingFilter::Mean;
/// Default smoothing radius in pixels: a 3x3 window (paper, step 3; small enough to keep the
/// thin gaps between close vehicles at 320x240).
pub const DEFAULT_SMOOTHING_RADIUS_PX: u32 = 1;

/// Configuration of the smoothing filter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterConfig {
    /// Which filter.
    pub kind: SmoothingFilter,
    /// Window radius in pixels (window side `2 * radius_px + 1`), 0..=[`MAX_RADIUS_PX`]; 0 copies.
    pub radius_px: u32,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            kind: DEFAULT_SMOOTHING,
            radius_px: DEFAULT_SMOOTHING_RADIUS_PX,
        }
    }
}

impl FilterConfig {
    /// Checks the radius.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("filter.radius_px", self.radius_px, 0, MAX_RADIUS_PX)
    }
}

/// Smooths the differential image `src` into `dst` (same size) with the configured filter.
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub fn smooth(
    src: &DiffImage,
    dst: &mut DiffImage,
    cfg: &FilterConfig,
    scratch: &mut FilterScratch,
) -> Result<(), FrameError> {
    smooth_bounded(src, dst, cfg, scratch, None)
}

/// [`smooth`] for an image known to hold no value above `max_value` (e.g. a difference image,
/// at most [`crate::difference::MAX_DIFFERENCE`]), which saves a pass looking for its largest value.
pub(crate) fn smooth_bounded(
    src: &DiffImage,
    dst: &mut DiffImage,
    cfg: &FilterConfig,
    scratch: &mut FilterScratch,
    max_value: Option<u16>,
) -> Result<(), FrameError> {
    check_same_size(src.size(), dst.size())?;
    let (w, h) = (src.width() as usize, src.height() as usize);
    let r = cfg.radius_px.min(MAX_RADIUS_PX) as usize;
    if r == 0 || cfg.kind == SmoothingFilter::None {
        dst.as_raw_mut().copy_from_slice(src.as_raw());
        return Ok(());
    }
    match cfg.kind {
        SmoothingFilter::None => unreachable!("handled above"),
        SmoothingFilter::Mean => {
            // 3x3 window in 16-bit lanes when the sums cannot overflow (always, for differences).
            let max = max_value.unwrap_or_else(|| max_u16(src.as_raw()));
            if r == 1 && 9 * max as u32 + 4 <= MEAN3_MAX_SUM {
                let (src, dst) = (src.as_raw(), dst.as_raw_mut());
                for_row_bands(dst, w, |y0, band| mean3_u16(src, band, w, h, y0));
            } else {
                mean_filter(src.as_raw(), dst.as_raw_mut(), w, h, r, scratch)
            }
        }
        SmoothingFilter::Median => {
            if r == 1 {
                median3(src.as_raw(), dst.as_raw_mut(), w, h, scratch)
            } else {
                median_huang(src.as_raw(), dst.as_raw_mut(), w, h, r, scratch)
            }
        }
        SmoothingFilter::Gaussian => gaussian(src.as_raw(), dst.as_raw_mut(), w, h, r, scratch),
    }
    Ok(())
}

fn mean_filter(src: &[u16], dst: &mut [u16], w: usize, h: usize, r: usize, s: &mut FilterScratch) {
    let n = ((2 * r + 1) * (2 * r + 1)) as f32;
    // The window count is odd, so a mean is never exactly halfway between integers and f32 rounding is
    // exact for these magnitudes (sum < 2^20, distance from .5 at least 1/(2n)).
    // Rounding by adding 2^23 (the rounded value lands in the low mantissa bits) keeps the loop
    // free of the branchy saturating float-to-integer conversion; sums < 2^31 convert exactly.
    const MAGIC: f32 = 8_388_608.0;
    let inv = 1.0 / n;
    box_sums(src, w, h, r, &mut s.col, &mut s.row, |y, sums| {
        for (o, &v) in dst[y * w..y * w + w].iter_mut().zip(sums) {
            let q = v as i32 as f32 * inv + MAGIC;
            *o = q.to_bits().wrapping_sub(MAGIC.to_bits()) as u16;
        }
    });
}

simd_kernel! {
    /// Largest value (0 for an empty slice).
    fn max_u16(v: &[u16]) -> u16 {
        v.iter().fold(0, |a, &b| a.max(b))
    }
}

/// Largest `sum + 4` of a 3x3 window for which [`mean3_u16`]'s division by 9 is exact.
const MEAN3_MAX_SUM: u32 = 32_767;

/// `floor(x / 9)` for `x <= MEAN3_MAX_SUM` by a 16-bit multiply-high (`x * 7282 >> 16`; the error
/// `x * 2 / (9 * 65536) < 1/9` never crosses an integer).
#[inline(always)]
fn div9(x: u16) -> u16 {
    ((x as u32 * 7282) >> 16) as u16
}

simd_kernel! {
    /// 3x3 mean (replicated borders, rounded to nearest) in 16-bit lanes of the rows of `dst`, a
    /// band of whole rows of the `w x h` image starting at row `y0`; every `9 * v + 4` must be at
    /// most [`MEAN3_MAX_SUM`].
    fn mean3_u16(src: &[u16], dst: &mut [u16], w: usize, h: usize, y0: usize) {
        let mut buf = [0u16; crate::frame::MAX_FRAME_SIDE_PX as usize + 2];
        let col = &mut buf[..w + 2];
        for (dy, out) in dst.chunks_exact_mut(w).enumerate() {
            let y = y0 + dy;
            let a = &src[y.saturating_sub(1) * w..][..w];
            let b = &src[y * w..][..w];
            let c = &src[(y + 1).min(h - 1) * w..][..w];
            for (((o, &a), &b), &c) in col[1..w + 1].iter_mut().zip(a).zip(b).zip(c) {
                *o = a + b + c;
            }
            col[0] = col[1];
            col[w + 1] = col[w];
            for (((o, &l), &m), &r) in out
                .iter_mut()
                .zip(&col[..w])
                .zip(&col[1..w + 1])
                .zip(&col[2..w + 2])
            {
                *o = div9(l + m + r + 4);
            }
        }
    }
}

/// Median of nine values with the 19-exchange network (Devillard's `opt_med9`).
#[inline(always)]
fn median9(mut p: [u16; 9]) -> u16 {
    macro_rules! s {
        ($i:expr, $j:expr) => {{
            let (a, b) = (p[$i], p[$j]);
            p[$i] = a.min(b);
            p[$j] = a.max(b);
        }};
    }
    s!(1, 2);
    s!(4, 5);
    s!(7, 8);
    s!(0, 1);
    s!(3, 4);
    s!(6, 7);
    s!(1, 2);
    s!(4, 5);
    s!(7, 8);
    s!(0, 3);
    s!(5, 8);
    s!(4, 7);
    s!(3, 6);
    s!(1, 4);
    s!(2, 5);
    s!(4, 7);
    s!(4, 2);
    s!(6, 4);
    s!(4, 2);
    p[4]
}

fn median3(src: &[u16], dst: &mut [u16], w: usize, h: usize, s: &mut FilterScratch) {
    let pw = w + 2;
    resize(&mut s.rows16, 3 * pw);
    let pad = &mut s.rows16[..3 * pw];
    for y in 0..h {
        for (k, dy) in [-1isize, 0, 1].into_iter().enumerate() {
            let sy = clamp_idx(y as isize + dy, h);
            let p = &mut pad[k * pw..(k + 1) * pw];
            p[1..w + 1].copy_from_slice(&src[sy * w..sy * w + w]);
            p[0] = p[1];
            p[w + 1] = p[w];
        }
        let (a, rest) = pad.split_at(pw);
        let (b, c) = rest.split_at(pw);
        let out = &mut dst[y * w..y * w + w];
        for (x, o) in out.iter_mut().enumerate() {
            *o = median9([
                a[x],
                a[x + 1],
                a[x + 2],
                b[x],
                b[x + 1],
                b[x + 2],
                c[x],
                c[x + 1],
                c[x + 2],
            ]);
        }
    }
}

/// Huang's sliding-histogram median for any radius; values are clamped to 0..=441 for the histogram
/// (difference images never exceed 441).
fn median_huang(src: &[u16], dst: &mut [u16], w: usize, h: usize, r: usize, s: &mut FilterScratch) {
    const BINS: usize = 442;
    resize(&mut s.hist, BINS);
    let hist = &mut s.hist[..BINS];
    let n = (2 * r + 1) * (2 * r + 1);
    let half = n / 2;
    let at = |x: isize, y: isize| -> usize {
        let v = src[clamp_idx(y, h) * w + clamp_idx(x, w)] as usize;
        v.min(BINS - 1)
    };
    let ri = r as isize;
    for y in 0..h as isize {
        hist.fill(0);
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                hist[at(dx, y + dy)] += 1;
            }
        }
        // Median: the smallest m with count(<= m) > half; `below` = count(< med).
        let mut med = 0usize;
        let mut below = 0usize;
        while below + hist[med] as usize <= half {
            below += hist[med] as usize;
            med += 1;
        }
        dst[y as usize * w] = med as u16;
        for x in 1..w as isize {
            for dy in -ri..=ri {
                let old = at(x - 1 - ri, y + dy);
                hist[old] -= 1;
                if old < med {
                    below -= 1;
                }
                let new = at(x + ri, y + dy);
                hist[new] += 1;
                if new < med {
                    below += 1;
                }
            }
            while below > half {
                med -= 1;
                below -= hist[med] as usize;
            }
            while below + hist[med] as usize <= half {
                below += hist[med] as usize;
                med += 1;
            }
            dst[y as usize * w + x as usize] = med as u16;
        }
    }
}

fn gaussian(src: &[u16], dst: &mut [u16], w: usize, h: usize, r: usize, s: &mut FilterScratch) {
    let taps = 2 * r + 1;
    // Binomial coefficients C(2r, i), i = 0..=2r; their sum is 4^r.
    let mut k = [0u64; 2 * MAX_RADIUS_PX as usize + 1];
    k[0] = 1;
    for i in 1..taps {
        k[i] = k[i - 1] * (taps - i) as u64 / i as u64;
    }
    let shift = 4 * r as u32; // divide by (4^r)^2 = 2^(4r)
    let half = 1u64 << (shift - 1);
    let pw = w + 2 * r;
    resize(&mut s.col, pw);
    let col = &mut s.col[..pw];
    for y in 0..h {
        let inner = &mut col[r..r + w];
        inner.fill(0);
        for (i, &ki) in k[..taps].iter().enumerate() {
            let sy = clamp_idx(y as isize + i as isize - r as isize, h);
            let ki = ki as u32;
            for (c, &v) in inner.iter_mut().zip(&src[sy * w..sy * w + w]) {
                *c += ki * v as u32;
            }
        }
        let first = col[r];
        let last = col[r + w - 1];
        col[..r].fill(first);
        col[r + w..].fill(last);
        let out = &mut dst[y * w..y * w + w];
        for (x, o) in out.iter_mut().enumerate() {
            let mut acc = 0u64;
            for (i, &ki) in k[..taps].iter().enumerate() {
                acc += ki * col[x + i] as u64;
            }
            *o = ((acc + half) >> shift) as u16;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::tests::naive;
    use proptest::prelude::*;

    fn diff(w: u32, h: u32, v: &[u16]) -> DiffImage {
        DiffImage::from_raw(w, h, v.to_vec()).unwrap()
    }

    fn naive_mean(v: Vec<u16>) -> u16 {
        let n = v.len() as u32;
        let s: u32 = v.iter().map(|&x| x as u32).sum();
        ((s + n / 2) / n) as u16
    }

    fn naive_median(mut v: Vec<u16>) -> u16 {
        v.sort_unstable();
        v[v.len() / 2]
    }

    fn run(img: &DiffImage, kind: SmoothingFilter, r: u32) -> DiffImage {
        let mut out = DiffImage::new(img.width(), img.height());
        let cfg = FilterConfig { kind, radius_px: r };
        smooth(img, &mut out, &cfg, &mut FilterScratch::new()).unwrap();
        out
    }

    #[test]
    fn mean_3x3_by_hand() {
        // 3x2 image; replicated borders.
        let img = diff(3, 2, &[0, 9, 18, 9, 0, 0]);
        let out = run(&img, SmoothingFilter::Mean, 1);
        // (0,0): window rows y=-1,0,1 -> [0,0,9],[0,0,9],[9,9,0] = 36 / 9 = 4.
        assert_eq!(out.get(0, 0), 4);
        // (2,0): [9,18,18],[9,18,18],[0,0,0] = 90 / 9 = 10.
        assert_eq!(out.get(2, 0), 10);
        // (1,1): [0,9,18],[9,0,0],[9,0,0] = 45 / 9 = 5.
        assert_eq!(out.get(1, 1), 5);
    }

    #[test]
    fn median_removes_a_spike_and_gaussian_keeps_flat() {
        let mut v = vec![7u16; 25];
        v[12] = 400;
        let img = diff(5, 5, &v);
        assert_eq!(run(&img, SmoothingFilter::Median, 1).get(2, 2), 7);
        assert_eq!(run(&img, SmoothingFilter::Median, 2).get(2, 2), 7);
        let flat = diff(5, 5, &[100; 25]);
        assert_eq!(
            run(&flat, SmoothingFilter::Gaussian, 2).as_raw(),
            &[100; 25]
        );
        // Gaussian r=1 on the spike: kernel [1 2 1]^2 / 16; centre = (4*400 + 12*7) / 16 = 105.25.
        assert_eq!(run(&img, SmoothingFilter::Gaussian, 1).get(2, 2), 105);
        assert_eq!(run(&img, SmoothingFilter::None, 1), img);
    }

    fn arb_image() -> impl Strategy<Value = DiffImage> {
        (1u32..12, 1u32..12).prop_flat_map(|(w, h)| {
            proptest::collection::vec(0u16..=441, (w * h) as usize)
                .prop_map(move |v| DiffImage::from_raw(w, h, v).unwrap())
        })
    }

    #[test]
    fn row_bands_of_a_large_image_equal_the_naive_mean() {
        // 700x200 = 140000 pixels: split into row bands (of 93 rows) by the mean.
        let (w, h) = (700u32, 200u32);
        let mut x = 7u32;
        let mut next = || {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            x >> 16
        };
        let img =
            DiffImage::from_raw(w, h, (0..w * h).map(|_| (next() % 442) as u16).collect()).unwrap();
        assert_eq!(
            run(&img, SmoothingFilter::Mean, 1),
            naive(&img, 1, naive_mean)
        );
    }

    #[test]
    fn div9_is_exact_up_to_its_bound() {
        for x in 0..=MEAN3_MAX_SUM {
            assert_eq!(div9(x as u16) as u32, x / 9, "x = {x}");
        }
    }

    fn arb_wide_image() -> impl Strategy<Value = DiffImage> {
        (1u32..100, 1u32..9).prop_flat_map(|(w, h)| {
            proptest::collection::vec(0u16..=441, (w * h) as usize)
                .prop_map(move |v| DiffImage::from_raw(w, h, v).unwrap())
        })
    }

    proptest! {
        /// The 16-bit 3x3 mean, over rows wider than its vector blocks, and the 32-bit path it
        /// replaces (taken for values too large for 16 bits).
        #[test]
        fn mean3_fast_path_matches_naive(img in arb_wide_image(), big in any::<bool>()) {
            let img = if big {
                DiffImage::from_raw(img.width(), img.height(),
                    img.as_raw().iter().map(|&v| v * 100).collect()).unwrap()
            } else {
                img
            };
            prop_assert_eq!(run(&img, SmoothingFilter::Mean, 1), naive(&img, 1, naive_mean));
        }


        #[test]
        fn mean_matches_naive(img in arb_image(), r in 0u32..4) {
            prop_assert_eq!(run(&img, SmoothingFilter::Mean, r), naive(&img, r, naive_mean));
        }

        #[test]
        fn median_matches_naive(img in arb_image(), r in 0u32..4) {
            prop_assert_eq!(run(&img, SmoothingFilter::Median, r), naive(&img, r, naive_median));
        }

        #[test]
        fn gaussian_of_constant_is_constant(v in 0u16..=441, r in 1u32..=MAX_RADIUS_PX) {
            let img = diff(7, 5, &[v; 35]);
            let out = run(&img, SmoothingFilter::Gaussian, r);
            prop_assert_eq!(out.as_raw(), &[v; 35]);
        }

    }
}
