//! A decoded H.264 picture (I420 planes borrowed from the decoder) and its conversion to RGB8, bit
//! for bit the conversion of openh264's `DecodedYUV::write_rgb8`, which the MP4 source used before
//! it decoded through [`super::h264_decoder`] (that method exists only on the crate's own picture
//! type).
//!
//! openh264 0.9 converts with limited-range BT.601 in one of three ways, and so does this module:
//! - width divisible by 8 and at least 2 rows, on a CPU with AVX2: a fixed-point formula (the
//!   coefficients scaled by 64, 16-bit saturating sums) over 16 pixels at a time, the float formula
//!   below for a last group of 8;
//! - the same sizes without AVX2: the float formula `c * x + y` (a multiply, then an add);
//! - other sizes: the float formula with fused multiply-adds.
//!
//! Keeping its exact output keeps the decoded frames, and with them every result, unchanged.

/// Limited-range BT.601 factors of openh264's float conversion.
const Y_MUL: f32 = 255.0 / 219.0;
const RV_MUL: f32 = 255.0 / 224.0 * 1.402;
const GV_MUL: f32 = -255.0 / 224.0 * 1.402 * 0.299 / 0.587;
const GU_MUL: f32 = -255.0 / 224.0 * 1.772 * 0.114 / 0.587;
const BU_MUL: f32 = 255.0 / 224.0 * 1.772;

/// The same factors scaled by 64 (openh264's AVX2 conversion; `y` also adds `y / 2`, `rv` `v / 4`).
const FIXED_Y: i16 = 74;
const FIXED_RV: i16 = 102;
const FIXED_GU: i16 = -25;
const FIXED_GV: i16 = -52;
const FIXED_BU: i16 = 129;

/// An I420 picture borrowed from the decoder: luma `width x height`, each chroma plane
/// `ceil(width / 2) x ceil(height / 2)`, rows `y_stride` / `uv_stride` bytes apart.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Planes<'a> {
    width: usize,
    height: usize,
    y: &'a [u8],
    u: &'a [u8],
    v: &'a [u8],
    y_stride: usize,
    uv_stride: usize,
}

impl<'a> Planes<'a> {
    /// The planes of a `width x height` picture, each given as `(bytes, stride)`; `None` unless
    /// the sides are positive, each stride at least its row width and each plane long enough
    /// for its rows.
    pub(crate) fn new(
        width: usize,
        height: usize,
        (y, y_stride): (&'a [u8], usize),
        (u, uv_stride): (&'a [u8], usize),
        v: &'a [u8],
    ) -> Option<Self> {
        let (cw, ch) = (width.div_ceil(2), height.div_ceil(2));
        let fits = |len: usize, stride: usize, row: usize, rows: usize| {
            rows > 0
                && stride >= row
                && stride
                    .checked_mul(rows - 1)
                    .and_then(|n| n.checked_add(row))
                    .is_some_and(|n| n <= len)
        };
        (width > 0
            && fits(y.len(), y_stride, width, height)
            && fits(u.len(), uv_stride, cw, ch)
            && fits(v.len(), uv_stride, cw, ch))
        .then_some(Self {
            width,
            height,
            y,
            u,
            v,
            y_stride,
            uv_stride,
        })
    }

    /// Width and height in pixels.
    pub(crate) fn dimensions(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Writes the picture as RGB8 into `target` (`width * height * 3` bytes), as openh264's
    /// `write_rgb8` does.
    ///
    /// # Panics
    /// If `target` has another length.
    pub(crate) fn write_rgb8(&self, target: &mut [u8]) {
        assert_eq!(
            target.len(),
            self.width * self.height * 3,
            "RGB target size"
        );
        if self.width % 8 == 0 && self.height >= 2 {
            convert_rows(self, target, avx2());
        } else {
            convert_fused(self, target);
        }
    }
}

/// Whether openh264 picks its AVX2 conversion on this CPU (it asks at every call, as here).
fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Widths divisible by 8, at least 2 rows: fixed point over groups of 16 when `fixed`, float
/// (multiply, then add) for the rest.
fn convert_rows(p: &Planes<'_>, target: &mut [u8], fixed: bool) {
    let w = p.width;
    // Pixels of each row the fixed-point formula converts; the float one does the rest.
    let fixed_px = if fixed { w / 16 * 16 } else { 0 };
    for (row, out) in target.chunks_exact_mut(w * 3).enumerate() {
        let y_row = &p.y[row * p.y_stride..][..w];
        let c = (row / 2) * p.uv_stride;
        let (u_row, v_row) = (&p.u[c..][..w / 2], &p.v[c..][..w / 2]);
        let (out_fixed, out_float) = out.split_at_mut(fixed_px * 3);
        fixed_row(
            &y_row[..fixed_px],
            &u_row[..fixed_px / 2],
            &v_row[..fixed_px / 2],
            out_fixed,
        );
        for (x, px) in out_float.chunks_exact_mut(24).enumerate() {
            let x = fixed_px + x * 8;
            float_8(
                &y_row[x..x + 8],
                &u_row[x / 2..x / 2 + 4],
                &v_row[x / 2..x / 2 + 4],
                px,
            );
        }
    }
}

/// openh264's AVX2 formula over a row of whole groups of 16 pixels:
/// `(y * 74 + y / 2 + c_u + (c_v + 32)) >> 6` with 16-bit wrapping products and saturating sums,
/// clamped to 0..=255. Written over fixed-size arrays so that the compiler vectorises it.
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn fixed_row(y: &[u8], u: &[u8], v: &[u8], out: &mut [u8]) {
    for (((yb, ub), vb), ob) in y
        .chunks_exact(16)
        .zip(u.chunks_exact(8))
        .zip(v.chunks_exact(8))
        .zip(out.chunks_exact_mut(48))
    {
        let (Ok(yb), Ok(ub), Ok(vb), Ok(ob)) = (
            <&[u8; 16]>::try_from(yb),
            <&[u8; 8]>::try_from(ub),
            <&[u8; 8]>::try_from(vb),
            <&mut [u8; 48]>::try_from(ob),
        ) else {
            continue;
        };
        let (r, g, b) = fixed_16(yb, ub, vb);
        // Interleaved with constant indices, which the compiler turns into byte shuffles.
        let rgb: [u8; 48] = std::array::from_fn(|j| match j % 3 {
            0 => r[j / 3],
            1 => g[j / 3],
            _ => b[j / 3],
        });
        *ob = rgb;
    }
}

/// 16 pixels of the fixed-point formula: red, green and blue.
#[inline(always)]
fn fixed_16(y: &[u8; 16], u: &[u8; 8], v: &[u8; 8]) -> ([u8; 16], [u8; 16], [u8; 16]) {
    let uu: [i16; 16] = std::array::from_fn(|i| i16::from(u[i / 2]) - 128);
    let vv: [i16; 16] = std::array::from_fn(|i| i16::from(v[i / 2]) - 128);
    let (mut r, mut g, mut b) = ([0u8; 16], [0u8; 16], [0u8; 16]);
    for i in 0..16 {
        let yy = i16::from(y[i]) - 16;
        let (uu, vv) = (uu[i], vv[i]);
        let yy = yy.wrapping_mul(FIXED_Y).wrapping_add(yy >> 1);
        let rv = vv.wrapping_mul(FIXED_RV).wrapping_add(vv >> 2);
        r[i] = to_u8(yy.saturating_add(rv.saturating_add(32)) >> 6);
        g[i] = to_u8(
            yy.saturating_add(uu.wrapping_mul(FIXED_GU))
                .saturating_add(vv.wrapping_mul(FIXED_GV).saturating_add(32))
                >> 6,
        );
        b[i] = to_u8(
            yy.saturating_add(uu.wrapping_mul(FIXED_BU))
                .saturating_add(32)
                >> 6,
        );
    }
    (r, g, b)
}

#[inline(always)]
fn to_u8(v: i16) -> u8 {
    v.clamp(0, 255) as u8
}

/// openh264's float formula on 8 pixels, as its portable SIMD path computes it without FMA:
/// products and sums rounded separately, clamped, truncated.
#[inline(always)]
fn float_8(y: &[u8], u: &[u8], v: &[u8], out: &mut [u8]) {
    for (i, px) in out.chunks_exact_mut(3).enumerate() {
        let yy = (f32::from(y[i]) - 16.0) * Y_MUL;
        let uu = f32::from(u[i / 2]) - 128.0;
        let vv = f32::from(v[i / 2]) - 128.0;
        let r = vv * RV_MUL + yy;
        let g = vv * GV_MUL + (uu * GU_MUL + yy);
        let b = uu * BU_MUL + yy;
        px[0] = r.clamp(0.0, 255.0) as u8;
        px[1] = g.clamp(0.0, 255.0) as u8;
        px[2] = b.clamp(0.0, 255.0) as u8;
    }
}

/// openh264's scalar conversion (any size): the float formula with fused multiply-adds.
fn convert_fused(p: &Planes<'_>, target: &mut [u8]) {
    for row in 0..p.height {
        for x in 0..p.width {
            let yy = Y_MUL * (f32::from(p.y[row * p.y_stride + x]) - 16.0);
            let c = (row / 2) * p.uv_stride + x / 2;
            let uu = f32::from(p.u[c]) - 128.0;
            let vv = f32::from(p.v[c]) - 128.0;
            let r = RV_MUL.mul_add(vv, yy);
            let g = GV_MUL.mul_add(vv, GU_MUL.mul_add(uu, yy));
            let b = BU_MUL.mul_add(uu, yy);
            let px = &mut target[(row * p.width + x) * 3..][..3];
            px[0] = r.clamp(0.0, 255.0) as u8;
            px[1] = g.clamp(0.0, 255.0) as u8;
            px[2] = b.clamp(0.0, 255.0) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strides_are_followed_and_short_planes_refused() {
        // 3x3 luma with stride 5, 2x2 chroma with stride 3; the padding bytes are never read.
        let y = [16, 16, 16, 0, 0, 235, 235, 235, 0, 0, 16, 16, 16];
        let c = [128, 128, 0, 128, 128];
        let p = Planes::new(3, 3, (&y, 5), (&c, 3), &c).unwrap();
        assert_eq!(p.dimensions(), (3, 3));
        let mut rgb = vec![7; 27];
        p.write_rgb8(&mut rgb);
        let rows: Vec<u8> = [0u8, 255, 0].iter().flat_map(|&v| [v; 9]).collect();
        assert_eq!(rgb, rows);
        assert!(Planes::new(3, 3, (&y[..12], 5), (&c, 3), &c).is_none());
        assert!(Planes::new(3, 3, (&y, 2), (&c, 3), &c).is_none());
        assert!(Planes::new(3, 3, (&y, 5), (&c[..4], 3), &c).is_none());
        assert!(Planes::new(0, 3, (&y, 5), (&c, 3), &c).is_none());
    }

    #[test]
    fn black_white_and_saturated_colours() {
        // 16 pixels wide: the fixed-point path on AVX2 CPUs, the float one elsewhere; both give
        // these values (openh264's own tests pin black and white).
        let y: Vec<u8> = (0..32).map(|i| if i % 2 == 0 { 16 } else { 235 }).collect();
        let p = Planes::new(16, 2, (&y, 16), (&[128; 16], 8), &[128; 16]).unwrap();
        let mut rgb = vec![0; 16 * 2 * 3];
        p.write_rgb8(&mut rgb);
        for (i, px) in rgb.chunks_exact(3).enumerate() {
            let want = if i % 2 == 0 { 0 } else { 255 };
            assert_eq!(px, [want; 3], "pixel {i}");
        }
        // Full red chroma saturates red and clears green and blue (the 16-bit sums saturate).
        let p = Planes::new(16, 2, (&[235; 32], 16), (&[128; 8], 8), &[255; 8]).unwrap();
        p.write_rgb8(&mut rgb);
        assert!(rgb.chunks_exact(3).all(|px| px[0] == 255 && px[1] < 255));
    }

    #[test]
    fn the_three_paths_agree_within_one_level() {
        let (w, h) = (48, 4);
        let y: Vec<u8> = (0..w * h).map(|i| (i * 37 % 256) as u8).collect();
        let u: Vec<u8> = (0..w * h / 4).map(|i| (i * 59 % 256) as u8).collect();
        let v: Vec<u8> = (0..w * h / 4).map(|i| (i * 83 % 256) as u8).collect();
        let p = Planes::new(w, h, (&y, w), (&u, w / 2), &v).unwrap();
        let run = |f: &dyn Fn(&mut [u8])| {
            let mut t = vec![0; w * h * 3];
            f(&mut t);
            t
        };
        let fixed = run(&|t| convert_rows(&p, t, true));
        let float = run(&|t| convert_rows(&p, t, false));
        let fused = run(&|t| convert_fused(&p, t));
        for (a, b) in [(&fixed, &fused), (&float, &fused)] {
            for (i, (x, y)) in a.iter().zip(b.iter()).enumerate() {
                assert!(x.abs_diff(*y) <= 1, "byte {i}: {x} vs {y}");
            }
        }
        assert_ne!(fixed, float, "the fixed-point path is not the float one");
    }
}
