//! Where a track's last object fits a blob best ([`Placer::place`]), for case 1 of the splitter
//! (tracks merged into one blob, [module docs](super)): the track's own pixels, not its velocity,
//! place its part of the blob.
//!
//! The search compares the last object's pixels with the blob's under each shift. Both are laid
//! out once per call as planes (mask, red, green, blue), so that the comparison of a row is one
//! branch-free pass over contiguous bytes that vectorises; a row's pixels that fall off the blob's
//! box are counted from per-row prefix sums of the last object's mask.

use super::{OFF_BLOB_COST, PLACE_RADIUS_PX};
use crate::frame::{Mask, RgbFrame};
use crate::object::DetectedObject;
use crate::par::simd_kernel;

/// A box of pixels as planes, row-major: the mask (0 or 1) and the three colours.
#[derive(Debug, Clone, Default)]
struct Planes {
    width: usize,
    mask: Vec<u8>,
    red: Vec<u8>,
    green: Vec<u8>,
    blue: Vec<u8>,
}

impl Planes {
    /// Lays out the `w x h` pixels of `mask` and `patch` from `(x0, y0)`.
    fn fill(&mut self, mask: &Mask, patch: &RgbFrame, (x0, y0): (u32, u32), (w, h): (u32, u32)) {
        let n = (w * h) as usize;
        self.width = w as usize;
        for p in [
            &mut self.mask,
            &mut self.red,
            &mut self.green,
            &mut self.blue,
        ] {
            p.clear();
            p.reserve(n);
        }
        let (x0, w) = (x0 as usize, w as usize);
        for y in y0..y0 + h {
            self.mask.extend_from_slice(&mask.row(y)[x0..x0 + w]);
            let colours = &patch.as_raw()[(y * patch.width()) as usize * 3..][x0 * 3..(x0 + w) * 3];
            for c in colours.chunks_exact(3) {
                self.red.push(c[0]);
                self.green.push(c[1]);
                self.blue.push(c[2]);
            }
        }
    }

    /// Row `y`'s columns `x0..x1` of each plane: mask, red, green, blue.
    fn row(&self, y: usize, x0: usize, x1: usize) -> [&[u8]; 4] {
        let (a, b) = (y * self.width + x0, y * self.width + x1);
        [
            &self.mask[a..b],
            &self.red[a..b],
            &self.green[a..b],
            &self.blue[a..b],
        ]
    }
}

/// Places a track's part of a blob ([`Placer::place`]), with its buffers kept from call to call.
#[derive(Debug, Clone, Default)]
pub(super) struct Placer {
    /// The shifts within [`PLACE_RADIUS_PX`], nearest first (filled on first use).
    shifts: Vec<(i32, i32)>,
    /// The last object's box.
    last: Planes,
    /// Per row of the last object, the prefix sums of its mask (`width + 1` a row).
    prefix: Vec<u32>,
    /// The blob's box.
    blob: Planes,
}

impl Placer {
    /// Where the last object `last` of a track fits blob `o` best: the shift, whole pixels within
    /// [`PLACE_RADIUS_PX`] of `(bx, by)` (its box's top-left corner at the predicted place,
    /// rounded), of the least mean colour difference over the last object's pixels, a pixel that
    /// falls off the blob costing [`OFF_BLOB_COST`]; nearer shifts win ties. The track's own
    /// pixels, not its velocity, place its part of a blob, so a cut kept frame after frame does
    /// not drift with the predicted boxes.
    pub(super) fn place(
        &mut self,
        o: &DetectedObject,
        last: &DetectedObject,
        (bx, by): (i32, i32),
    ) -> (i32, i32) {
        if self.shifts.is_empty() {
            let r = PLACE_RADIUS_PX;
            self.shifts
                .extend((-r..=r).flat_map(|sy| (-r..=r).map(move |sx| (sx, sy))));
            self.shifts
                .sort_by_key(|&(sx, sy)| (sx.abs() + sy.abs(), sy, sx));
        }
        let (w, h) = o.mask.size();
        let last_size = last.mask.size();
        if last_size.0 == 0 || last_size.1 == 0 {
            return (0, 0); // no pixels: every shift costs nothing, the nearest wins
        }
        // Only the part of the blob some shift of the last object reaches is laid out.
        let r = PLACE_RADIUS_PX;
        let origin = (bx - o.bbox.x as i32, by - o.bbox.y as i32);
        let span = |o: i32, len: u32, side: u32| {
            let lo = (o - r).clamp(0, side as i32);
            let hi = (o + r + len as i32).clamp(lo, side as i32);
            (lo as u32, (hi - lo) as u32)
        };
        let ((x0, ww), (y0, wh)) = (
            span(origin.0, last_size.0, w),
            span(origin.1, last_size.1, h),
        );
        self.blob.fill(&o.mask, &o.patch, (x0, y0), (ww, wh));
        self.last.fill(&last.mask, &last.patch, (0, 0), last_size);
        let lw = last_size.0 as usize;
        self.prefix.clear();
        for row in self
            .last
            .mask
            .chunks_exact(lw.max(1))
            .take(last_size.1 as usize)
        {
            let mut sum = 0u32;
            self.prefix.push(0);
            for &m in row {
                sum += u32::from(m);
                self.prefix.push(sum);
            }
        }
        search(
            self,
            (origin.0 - x0 as i32, origin.1 - y0 as i32),
            (ww, wh),
            last_size,
        )
    }
}

simd_kernel! {
    /// The search of [`Placer::place`]: the first shift of `p.shifts` of the least cost, the last
    /// object's box at `origin` plus the shift in the blob's box of `size` (the last object's
    /// `last_size`). A shift's cost is summed row by row and dropped once it reaches the best so far
    /// (it cannot win: ties go to the earlier shift), which gives the same choice as summing it all.
    fn search(p: &Placer, origin: (i32, i32), size: (u32, u32), last_size: (u32, u32)) -> (i32, i32) {
        let (w, h) = (size.0 as i32, size.1 as i32);
        let (lw, lh) = (last_size.0 as i32, last_size.1 as i32);
        let stride = lw as usize + 1;
        let mut best = ((0, 0), u64::MAX);
        for &(sx, sy) in &p.shifts {
            let (ox, oy) = (origin.0 + sx, origin.1 + sy);
            // The last object's columns that land inside the blob's box.
            let u0 = (-ox).clamp(0, lw);
            let u1 = (w - ox).clamp(u0, lw);
            let mut cost = 0u64;
            for v in 0..lh {
                let prefix = &p.prefix[v as usize * stride..][..stride];
                let on_row = u64::from(prefix[lw as usize]);
                let y = oy + v;
                if y < 0 || y >= h {
                    cost += OFF_BLOB_COST * on_row;
                } else {
                    let inside = u64::from(prefix[u1 as usize] - prefix[u0 as usize]);
                    cost += OFF_BLOB_COST * (on_row - inside);
                    if inside > 0 {
                        let a = p.last.row(v as usize, u0 as usize, u1 as usize);
                        let b = p
                            .blob
                            .row(y as usize, (ox + u0) as usize, (ox + u1) as usize);
                        cost += u64::from(row_cost(a, b));
                    }
                }
                if cost >= best.1 {
                    break;
                }
            }
            if cost < best.1 {
                best = ((sx, sy), cost);
            }
        }
        best.0
    }
}

/// The cost of one row: over the pixels on the last object's mask (`a`: mask, red, green,
/// blue), the colour difference (summed over the channels) from the blob's pixel under it
/// (`b`), or [`OFF_BLOB_COST`] where the blob's mask is off.
#[inline(always)]
fn row_cost(a: [&[u8]; 4], b: [&[u8]; 4]) -> u32 {
    let [am, ar, ag, ab] = a;
    let [bm, br, bg, bb] = b;
    let n = am.len();
    let (ar, ag, ab) = (&ar[..n], &ag[..n], &ab[..n]);
    let (bm, br, bg, bb) = (&bm[..n], &br[..n], &bg[..n], &bb[..n]);
    let mut sum = 0u32;
    for k in 0..n {
        let d = u32::from(ar[k].abs_diff(br[k]))
            + u32::from(ag[k].abs_diff(bg[k]))
            + u32::from(ab[k].abs_diff(bb[k]));
        let cost = if bm[k] != 0 { d } else { OFF_BLOB_COST as u32 };
        sum += u32::from(am[k]) * cost;
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::BBox;
    use proptest::prelude::*;

    /// The plain definition of [`Placer::place`]: every shift's whole cost, the first least.
    fn reference(o: &DetectedObject, last: &DetectedObject, (bx, by): (i32, i32)) -> (i32, i32) {
        let r = PLACE_RADIUS_PX;
        let mut shifts: Vec<(i32, i32)> = (-r..=r)
            .flat_map(|sy| (-r..=r).map(move |sx| (sx, sy)))
            .collect();
        shifts.sort_by_key(|&(sx, sy)| (sx.abs() + sy.abs(), sy, sx));
        let (w, h) = o.mask.size();
        let (lw, lh) = last.mask.size();
        let mut best = ((0, 0), u64::MAX);
        for (sx, sy) in shifts {
            let mut cost = 0u64;
            for v in 0..lh {
                for u in 0..lw {
                    if last.mask.get(u, v) == 0 {
                        continue;
                    }
                    let x = bx + sx - o.bbox.x as i32 + u as i32;
                    let y = by + sy - o.bbox.y as i32 + v as i32;
                    if x < 0 || y < 0 || x >= w as i32 || y >= h as i32 {
                        cost += OFF_BLOB_COST;
                        continue;
                    }
                    if o.mask.get(x as u32, y as u32) == 0 {
                        cost += OFF_BLOB_COST;
                        continue;
                    }
                    let a = last.patch.pixel(u, v);
                    let b = o.patch.pixel(x as u32, y as u32);
                    cost += (0..3).map(|c| u64::from(a[c].abs_diff(b[c]))).sum::<u64>();
                }
            }
            if cost < best.1 {
                best = ((sx, sy), cost);
            }
        }
        best.0
    }

    /// An object at `(x, y)` of `w x h` pixels with the given mask bits and colours.
    fn object(x: u32, y: u32, w: u32, h: u32, bits: &[bool], colours: &[u8]) -> DetectedObject {
        let mask = Mask::from_raw(w, h, bits.iter().map(|&b| u8::from(b)).collect()).unwrap();
        let patch = RgbFrame::from_raw(w, h, colours.to_vec()).unwrap();
        DetectedObject {
            index: 0,
            bbox: BBox {
                x,
                y,
                width: w,
                height: h,
            },
            centroid: (x as f32, y as f32),
            area_px: bits.iter().filter(|&&b| b).count() as u32,
            mean_rgb: [0.0; 3],
            mask,
            patch,
        }
    }

    /// An object of any size up to `max` a side, anywhere in the first 20 pixels, any mask
    /// (mostly on) and colours drawn from a few levels (so that ties happen).
    fn arb_object(max: u32) -> impl Strategy<Value = DetectedObject> {
        (1..=max, 1..=max, 0u32..20, 0u32..20).prop_flat_map(|(w, h, x, y)| {
            let n = (w * h) as usize;
            (
                proptest::collection::vec(prop::bool::weighted(0.8), n),
                proptest::collection::vec(prop::sample::select(vec![0u8, 60, 61, 200, 255]), 3 * n),
            )
                .prop_map(move |(bits, colours)| object(x, y, w, h, &bits, &colours))
        })
    }

    proptest! {
        /// The planar, row-pruned search chooses the shift the plain definition does.
        #[test]
        fn the_search_chooses_the_plain_definitions_shift(
            blob in arb_object(24),
            last in arb_object(16),
            bx in -8i32..40,
            by in -8i32..40,
        ) {
            let mut p = Placer::default();
            prop_assert_eq!(p.place(&blob, &last, (bx, by)), reference(&blob, &last, (bx, by)));
            // Buffers kept from an earlier call change nothing.
            prop_assert_eq!(p.place(&blob, &last, (bx, by)), reference(&blob, &last, (bx, by)));
        }
    }
}
