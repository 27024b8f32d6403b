//! Cutting one object into parts along an axis: each part's box, mask, patch, area, centroid and
//! mean colour, as the segmentation would have made them for that part alone.

use super::Axis;
use crate::frame::{FrameError, Mask, RgbFrame};
use crate::object::{BBox, DetectedObject};

/// Foreground pixels of `mask` per row ([`Axis::Rows`]) or per column ([`Axis::Columns`]), into
/// `out` (cleared first).
pub(crate) fn profile(mask: &Mask, axis: Axis, out: &mut Vec<u32>) {
    out.clear();
    let (w, h) = mask.size();
    match axis {
        Axis::Rows => {
            out.extend((0..h).map(|y| mask.row(y).iter().map(|&v| v as u32).sum::<u32>()))
        }
        Axis::Columns => {
            out.resize(w as usize, 0);
            for y in 0..h {
                for (c, &v) in out.iter_mut().zip(mask.row(y)) {
                    *c += v as u32;
                }
            }
        }
    }
}

/// The two edges of each row (`Axis::Rows`: its first and last foreground columns) or column of
/// `mask`, interleaved (`[first, last, first, last, ...]`), an empty one taking its
/// predecessor's (the first ones the first non-empty one's).
pub(crate) fn edges(mask: &Mask, axis: Axis, out: &mut Vec<f32>) {
    out.clear();
    let (w, h) = mask.size();
    let n = match axis {
        Axis::Rows => h,
        Axis::Columns => w,
    } as usize;
    let mut span = vec![(u32::MAX, 0u32); n];
    for y in 0..h {
        for (x, &v) in mask.row(y).iter().enumerate() {
            if v != 0 {
                let (k, at) = match axis {
                    Axis::Rows => (y as usize, x as u32),
                    Axis::Columns => (x, y),
                };
                span[k] = (span[k].0.min(at), span[k].1.max(at));
            }
        }
    }
    let mut last = span
        .iter()
        .find(|s| s.0 != u32::MAX)
        .map_or((0.0, 0.0), |s| (s.0 as f32, s.1 as f32));
    for &(a, b) in &span {
        if a != u32::MAX {
            last = (a as f32, b as f32);
        }
        out.extend([last.0, last.1]);
    }
}

/// The centroids of `object`'s pixels in the first and in the second half of its box along
/// `axis`, in image coordinates (a half without pixels: the object's centroid).
pub(crate) fn half_centroids(object: &DetectedObject, axis: Axis) -> [(f32, f32); 2] {
    let (w, h) = object.mask.size();
    let mid = match axis {
        Axis::Rows => h / 2,
        Axis::Columns => w / 2,
    };
    let mut sums = [(0u64, 0u64, 0u64); 2];
    for y in 0..h {
        for (x, &v) in object.mask.row(y).iter().enumerate() {
            if v == 0 {
                continue;
            }
            let along = match axis {
                Axis::Rows => y,
                Axis::Columns => x as u32,
            };
            let s = &mut sums[usize::from(along >= mid)];
            s.0 += x as u64;
            s.1 += y as u64;
            s.2 += 1;
        }
    }
    sums.map(|(sx, sy, n)| {
        if n == 0 {
            object.centroid
        } else {
            (
                object.bbox.x as f32 + sx as f32 / n as f32,
                object.bbox.y as f32 + sy as f32 / n as f32,
            )
        }
    })
}

/// `object` cut along `axis` at the local offsets `cuts` (strictly increasing, inside the box):
/// the parts `[0, c1)`, `[c1, c2)`, ... `[ck, extent)`, each trimmed to its own pixels, in that
/// order, with `index` 0 (the caller numbers them). `None` if a part would have no pixel.
pub(crate) fn cut_object(
    object: &DetectedObject,
    axis: Axis,
    cuts: &[u32],
) -> Result<Option<Vec<DetectedObject>>, FrameError> {
    let (w, h) = object.mask.size();
    let extent = match axis {
        Axis::Rows => h,
        Axis::Columns => w,
    };
    let mut parts = Vec::with_capacity(cuts.len() + 1);
    let mut start = 0u32;
    for end in cuts.iter().copied().chain(std::iter::once(extent)) {
        if end <= start || end > extent {
            return Ok(None);
        }
        let (x0, y0, x1, y1) = match axis {
            Axis::Rows => (0, start, w, end),
            Axis::Columns => (start, 0, end, h),
        };
        match part(object, (x0, y0, x1, y1), |_, _| true)? {
            Some(p) => parts.push(p),
            None => return Ok(None),
        }
        start = end;
    }
    Ok(Some(parts))
}

/// `object` partitioned by `labels` (one per pixel of its box, row by row): part `k` holds the
/// object's pixels labelled `k`, for `k` in `0..parts`, in that order, with `index` 0 (the caller
/// numbers them). `None` if a part would have no pixel or `labels` is not the box's size.
pub(crate) fn partition_object(
    object: &DetectedObject,
    labels: &[u8],
    parts: usize,
) -> Result<Option<Vec<DetectedObject>>, FrameError> {
    let (w, h) = object.mask.size();
    if labels.len() != (w * h) as usize {
        return Ok(None);
    }
    let mut out = Vec::with_capacity(parts);
    for k in 0..parts {
        let keep = |x: u32, y: u32| labels[(y * w + x) as usize] as usize == k;
        match part(object, (0, 0, w, h), keep)? {
            Some(p) => out.push(p),
            None => return Ok(None),
        }
    }
    Ok(Some(out))
}

/// The pixels of `object` inside the local window `[x0, x1) x [y0, y1)` for which `keep(x, y)`
/// holds, as an object of their own.
fn part(
    object: &DetectedObject,
    (x0, y0, x1, y1): (u32, u32, u32, u32),
    keep: impl Fn(u32, u32) -> bool,
) -> Result<Option<DetectedObject>, FrameError> {
    let (mut lx, mut ly, mut hx, mut hy) = (u32::MAX, u32::MAX, 0u32, 0u32);
    let (mut area, mut sx, mut sy) = (0u64, 0u64, 0u64);
    let mut rgb = [0u64; 3];
    for y in y0..y1 {
        for x in x0..x1 {
            if object.mask.get(x, y) != 0 && keep(x, y) {
                lx = lx.min(x);
                ly = ly.min(y);
                hx = hx.max(x);
                hy = hy.max(y);
                area += 1;
                sx += x as u64;
                sy += y as u64;
                let p = object.patch.pixel(x, y);
                for (s, v) in rgb.iter_mut().zip(p) {
                    *s += v as u64;
                }
            }
        }
    }
    if area == 0 {
        return Ok(None);
    }
    let (bw, bh) = (hx - lx + 1, hy - ly + 1);
    let mut mask = vec![0u8; (bw * bh) as usize];
    let mut patch = vec![0u8; (bw * bh * 3) as usize];
    let pw = object.patch.width() as usize;
    for dy in 0..bh {
        let y = ly + dy;
        for dx in 0..bw {
            let x = lx + dx;
            mask[(dy * bw + dx) as usize] = u8::from(object.mask.get(x, y) != 0 && keep(x, y));
        }
        let src = 3 * (y as usize * pw + lx as usize);
        let dst = 3 * (dy * bw) as usize;
        patch[dst..dst + 3 * bw as usize]
            .copy_from_slice(&object.patch.as_raw()[src..src + 3 * bw as usize]);
    }
    let a = area as f64;
    let (ox, oy) = (object.bbox.x, object.bbox.y);
    Ok(Some(DetectedObject {
        index: 0,
        bbox: BBox {
            x: ox + lx,
            y: oy + ly,
            width: bw,
            height: bh,
        },
        centroid: (
            (ox as f64 + sx as f64 / a) as f32,
            (oy as f64 + sy as f64 / a) as f32,
        ),
        area_px: area as u32,
        mean_rgb: [
            (rgb[0] as f64 / a) as f32,
            (rgb[1] as f64 / a) as f32,
            (rgb[2] as f64 / a) as f32,
        ],
        mask: Mask::from_raw(bw, bh, mask)?,
        patch: RgbFrame::from_raw(bw, bh, patch)?,
    }))
}
