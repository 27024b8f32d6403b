//! BT.601 Y'CbCr -> RGB8 conversion shared by the MP4 and Y4M sources (fixed point, no per-pixel
//! dispatch).

/// How the chroma planes are subsampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ChromaLayout {
    /// 4:2:0: chroma halved in both directions (rounded up).
    Yuv420,
    /// 4:2:2: chroma halved horizontally.
    Yuv422,
    /// 4:4:4: full-resolution chroma.
    Yuv444,
    /// Luma only.
    Mono,
}

impl ChromaLayout {
    /// `(shift_x, shift_y)` from luma to chroma coordinates.
    fn shifts(self) -> (u32, u32) {
        match self {
            ChromaLayout::Yuv420 => (1, 1),
            ChromaLayout::Yuv422 => (1, 0),
            ChromaLayout::Yuv444 | ChromaLayout::Mono => (0, 0),
        }
    }

    /// Size of one chroma plane for a `width x height` frame (0 for mono).
    pub(crate) fn chroma_size(self, width: u32, height: u32) -> (usize, usize) {
        if self == ChromaLayout::Mono {
            return (0, 0);
        }
        let (sx, sy) = self.shifts();
        (
            (width as usize).div_ceil(1 << sx),
            (height as usize).div_ceil(1 << sy),
        )
    }
}

/// Quantisation range of the samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum YuvRange {
    /// Studio swing: Y 16..235, Cb/Cr 16..240 (H.264 and Y4M default).
    Limited,
    /// Full swing 0..255 (JPEG).
    Full,
}

/// Borrowed planes with their row strides in bytes.
#[derive(Debug, Clone, Copy)]
pub(crate) struct YuvPlanes<'a> {
    pub y: &'a [u8],
    pub u: &'a [u8],
    pub v: &'a [u8],
    pub y_stride: usize,
    pub uv_stride: usize,
}

const SHIFT: i32 = 14;
const HALF: i32 = 1 << (SHIFT - 1);

/// Fixed-point coefficients `(y_mul, y_off, rv, gu, gv, bu)` scaled by `2^SHIFT`.
fn coefficients(range: YuvRange) -> (i32, i32, i32, i32, i32, i32) {
    let s = f64::from(1 << SHIFT);
    // BT.601: Kr = 0.299, Kb = 0.114.
    let (y_mul, y_off, c_mul) = match range {
        YuvRange::Limited => (255.0 / 219.0, 16, 255.0 / 224.0),
        YuvRange::Full => (1.0, 0, 1.0),
    };
    let r = |v: f64| (v * s).round() as i32;
    (
        r(y_mul),
        y_off,
        r(c_mul * 1.402),
        r(c_mul * 1.772 * 0.114 / 0.587),
        r(c_mul * 1.402 * 0.299 / 0.587),
        r(c_mul * 1.772),
    )
}

#[inline(always)]
fn clamp_u8(v: i32) -> u8 {
    (v >> SHIFT).clamp(0, 255) as u8
}

/// Converts `planes` of a `width x height` frame to interleaved RGB8 in `out`.
///
/// Returns `false` (and writes nothing) when a plane or `out` is too small for the size and strides.
pub(crate) fn yuv_to_rgb(
    planes: &YuvPlanes<'_>,
    width: u32,
    height: u32,
    layout: ChromaLayout,
    range: YuvRange,
    out: &mut [u8],
) -> bool {
    let (w, h) = (width as usize, height as usize);
    let (cw, ch) = layout.chroma_size(width, height);
    let (sx, sy) = layout.shifts();
    let plane_ok = |p: &[u8], stride: usize, pw: usize, ph: usize| {
        ph == 0 || (stride >= pw && p.len() >= (ph - 1) * stride + pw)
    };
    if out.len() != w * h * 3
        || !plane_ok(planes.y, planes.y_stride, w, h)
        || (layout != ChromaLayout::Mono
            && (!plane_ok(planes.u, planes.uv_stride, cw, ch)
                || !plane_ok(planes.v, planes.uv_stride, cw, ch)))
    {
        return false;
    }
    let (y_mul, y_off, rv, gu, gv, bu) = coefficients(range);
    for (row, out_row) in out.chunks_exact_mut(w * 3).enumerate() {
        let y_row = &planes.y[row * planes.y_stride..row * planes.y_stride + w];
        if layout == ChromaLayout::Mono {
            for (px, &yv) in out_row.chunks_exact_mut(3).zip(y_row) {
                let g = clamp_u8((i32::from(yv) - y_off) * y_mul + HALF);
                px.copy_from_slice(&[g, g, g]);
            }
            continue;
        }
        let crow = row >> sy;
        let u_row = &planes.u[crow * planes.uv_stride..crow * planes.uv_stride + cw];
        let v_row = &planes.v[crow * planes.uv_stride..crow * planes.uv_stride + cw];
        // Chroma terms once per chroma sample: (R, G, B) offsets.
        let chroma = |uv: u8, vv: u8| {
            let d = i32::from(uv) - 128;
            let e = i32::from(vv) - 128;
            (rv * e, -gu * d - gv * e, bu * d)
        };
        let luma = |yv: u8| (i32::from(yv) - y_off) * y_mul + HALF;
        #[inline(always)]
        fn put(px: &mut [u8], yy: i32, (cr, cg, cb): (i32, i32, i32)) {
            if let [r, g, b] = px {
                *r = clamp_u8(yy + cr);
                *g = clamp_u8(yy + cg);
                *b = clamp_u8(yy + cb);
            }
        }
        if sx == 1 {
            // Two luma samples share one chroma sample.
            let mut out_pairs = out_row.chunks_exact_mut(6);
            let mut y_pairs = y_row.chunks_exact(2);
            for ((px, yp), (&uv, &vv)) in (&mut out_pairs)
                .zip(&mut y_pairs)
                .zip(u_row.iter().zip(v_row))
            {
                let c = chroma(uv, vv);
                let (a, b) = px.split_at_mut(3);
                put(a, luma(yp[0]), c);
                put(b, luma(yp[1]), c);
            }
            if let (Some(&yv), Some(px)) = (
                y_pairs.remainder().first(),
                out_pairs.into_remainder().get_mut(..3),
            ) {
                put(px, luma(yv), chroma(u_row[cw - 1], v_row[cw - 1]));
            }
        } else {
            for (((px, &yv), &uv), &vv) in
                out_row.chunks_exact_mut(3).zip(y_row).zip(u_row).zip(v_row)
            {
                put(px, luma(yv), chroma(uv, vv));
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook floating-point BT.601 formula, as a reference.
    fn reference(y: u8, u: u8, v: u8, range: YuvRange) -> [u8; 3] {
        let (y, u, v) = (f64::from(y), f64::from(u) - 128.0, f64::from(v) - 128.0);
        let (yy, c) = match range {
            YuvRange::Limited => ((y - 16.0) * 255.0 / 219.0, 255.0 / 224.0),
            YuvRange::Full => (y, 1.0),
        };
        let (u, v) = (u * c, v * c);
        let r = yy + 1.402 * v;
        let g = yy - 0.344136 * u - 0.714136 * v;
        let b = yy + 1.772 * u;
        [r, g, b].map(|x| x.round().clamp(0.0, 255.0) as u8)
    }

    #[test]
    fn matches_float_reference_within_one_level() {
        for range in [YuvRange::Limited, YuvRange::Full] {
            for y in (0..=255u8).step_by(5) {
                for u in (0..=255u8).step_by(15) {
                    for v in (0..=255u8).step_by(15) {
                        let planes = YuvPlanes {
                            y: &[y],
                            u: &[u],
                            v: &[v],
                            y_stride: 1,
                            uv_stride: 1,
                        };
                        let mut out = [0u8; 3];
                        assert!(yuv_to_rgb(
                            &planes,
                            1,
                            1,
                            ChromaLayout::Yuv444,
                            range,
                            &mut out
                        ));
                        let want = reference(y, u, v, range);
                        for c in 0..3 {
                            assert!(
                                out[c].abs_diff(want[c]) <= 1,
                                "{y} {u} {v} {range:?}: {out:?} vs {want:?}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn known_colours() {
        // Limited-range black, white and pure red.
        let cases = [
            ([16, 128, 128], [0, 0, 0]),
            ([235, 128, 128], [255, 255, 255]),
            ([81, 90, 240], [255, 0, 0]),
        ];
        for (yuv, rgb) in cases {
            let planes = YuvPlanes {
                y: &[yuv[0]],
                u: &[yuv[1]],
                v: &[yuv[2]],
                y_stride: 1,
                uv_stride: 1,
            };
            let mut out = [0u8; 3];
            assert!(yuv_to_rgb(
                &planes,
                1,
                1,
                ChromaLayout::Yuv444,
                YuvRange::Limited,
                &mut out
            ));
            for c in 0..3 {
                assert!(out[c].abs_diff(rgb[c]) <= 1, "{yuv:?}: {out:?}");
            }
        }
    }

    #[test]
    fn subsampled_chroma_is_shared_and_odd_sizes_work() {
        // 3x3 frame in 4:2:0: chroma 2x2. Left column pairs share chroma 0, right column uses chroma 1.
        let y = [100u8; 9];
        let u = [128u8, 128, 128, 128];
        let v = [128u8, 240, 128, 240];
        let planes = YuvPlanes {
            y: &y,
            u: &u,
            v: &v,
            y_stride: 3,
            uv_stride: 2,
        };
        let mut out = [0u8; 27];
        assert!(yuv_to_rgb(
            &planes,
            3,
            3,
            ChromaLayout::Yuv420,
            YuvRange::Limited,
            &mut out
        ));
        let grey = reference(100, 128, 128, YuvRange::Limited);
        let reddish = reference(100, 128, 240, YuvRange::Limited);
        for row in 0..3 {
            assert_eq!(&out[row * 9..row * 9 + 3], &grey);
            assert_eq!(&out[row * 9 + 3..row * 9 + 6], &grey);
            assert_eq!(&out[row * 9 + 6..row * 9 + 9], &reddish);
        }
    }

    #[test]
    fn mono_and_too_small_planes() {
        let planes = YuvPlanes {
            y: &[16, 235],
            u: &[],
            v: &[],
            y_stride: 2,
            uv_stride: 0,
        };
        let mut out = [9u8; 6];
        assert!(yuv_to_rgb(
            &planes,
            2,
            1,
            ChromaLayout::Mono,
            YuvRange::Limited,
            &mut out
        ));
        assert_eq!(out, [0, 0, 0, 255, 255, 255]);
        let mut out = [9u8; 12];
        assert!(!yuv_to_rgb(
            &planes,
            2,
            2,
            ChromaLayout::Mono,
            YuvRange::Limited,
            &mut out
        ));
        assert_eq!(out, [9u8; 12]);
    }
}
