//! Merging of close objects (roadwatch addition): objects within a gap of each other are joined
//! into one, so that a vehicle split by the segmentation into pieces a few pixels apart
//! (windscreen, roof, bonnet) is one object again; see [`crate::segment::DEFAULT_MERGE_GAP_PX`].

use crate::frame::{FrameError, Mask, RgbFrame};
use crate::object::{BBox, DetectedObject};

/// Merges objects whose boxes, grown by `gap_px`, overlap (transitively) when they are pieces of
/// one vehicle: one box half inside the other, or the two one beyond the other along an axis
/// ([`stacked`]), or else a pixel of each within `gap_px` of the other along both axes. The
/// result is re-indexed `0..` in order of the first member. Masks are united inside the union box, the patch is cropped
/// from `frame`, and area, centroid and mean colour are the pixel-weighted combinations.
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub fn merge_close_objects(
    objects: Vec<DetectedObject>,
    frame: &RgbFrame,
    gap_px: u32,
) -> Result<Vec<DetectedObject>, FrameError> {
    let n = objects.len();
    if n < 2 || gap_px == 0 {
        return Ok(objects);
    }
    let near = |a: &DetectedObject, b: &DetectedObject| {
        boxes_near(&a.bbox, &b.bbox, gap_px)
            && (a.bbox.overlap_of_smaller(&b.bbox) >= MIN_NESTED_OVERLAP
                || stacked(&a.bbox, &b.bbox)
                || pixels_near(a, b, gap_px))
    };
    let mut group: Vec<usize> = (0..n).collect();
    fn root(g: &mut [usize], mut i: usize) -> usize {
        while g[i] != i {
            g[i] = g[g[i]];
            i = g[i];
        }
        i
    }
    let mut any = false;
    for i in 0..n {
        for j in i + 1..n {
            if near(&objects[i], &objects[j]) {
                let (ri, rj) = (root(&mut group, i), root(&mut group, j));
                if ri != rj {
                    group[ri.max(rj)] = ri.min(rj);
                    any = true;
                }
            }
        }
    }
    if !any {
        return Ok(objects);
    }
    let roots: Vec<usize> = (0..n).map(|i| root(&mut group, i)).collect();
    let mut out: Vec<DetectedObject> = Vec::with_capacity(n);
    let mut members: Vec<&DetectedObject> = Vec::new();
    for r in 0..n {
        if roots[r] != r {
            continue;
        }
        members.clear();
        members.extend((0..n).filter(|&i| roots[i] == r).map(|i| &objects[i]));
        if members.len() == 1 {
            let mut o = members[0].clone();
            o.index = out.len() as u32;
            out.push(o);
            continue;
        }
        let bbox = members[1..]
            .iter()
            .fold(members[0].bbox, |b, o| b.union(&o.bbox));
        let (x0, y0) = (bbox.x, bbox.y);
        let mut mask = Mask::new(bbox.width, bbox.height);
        for o in &members {
            for y in 0..o.bbox.height {
                for x in 0..o.bbox.width {
                    if o.mask.get(x, y) != 0 {
                        mask.set(o.bbox.x - x0 + x, o.bbox.y - y0 + y, 1);
                    }
                }
            }
        }
        let (fw, bw) = (frame.width() as usize, bbox.width as usize);
        let mut patch = vec![0u8; bw * bbox.height as usize * 3];
        for dy in 0..bbox.height as usize {
            let src = ((y0 as usize + dy) * fw + x0 as usize) * 3;
            patch[3 * dy * bw..3 * (dy + 1) * bw]
                .copy_from_slice(&frame.as_raw()[src..src + 3 * bw]);
        }
        let area: u32 = members.iter().map(|o| o.area_px).sum();
        let a = area.max(1) as f32;
        let wsum = |f: &dyn Fn(&DetectedObject) -> f32| {
            members.iter().map(|o| f(o) * o.area_px as f32).sum::<f32>() / a
        };
        out.push(DetectedObject {
            index: out.len() as u32,
            bbox,
            centroid: (wsum(&|o| o.centroid.0), wsum(&|o| o.centroid.1)),
            area_px: area,
            mean_rgb: [
                wsum(&|o| o.mean_rgb[0]),
                wsum(&|o| o.mean_rgb[1]),
                wsum(&|o| o.mean_rgb[2]),
            ],
            mask,
            patch: RgbFrame::from_raw(bbox.width, bbox.height, patch)?,
        });
    }
    Ok(out)
}

/// Least overlap of two objects' boxes, over the smaller box, for them to be pieces of one
/// vehicle however far apart their pixels (roadwatch choice: a piece lying half inside another's
/// box is a part of its outline, the windscreen and bonnet of one dark car; vehicles in
/// neighbouring lanes overlap their boxes at a corner).
pub const MIN_NESTED_OVERLAP: f32 = 0.5;

/// Whether boxes `a` and `b` lie one beyond the other along one axis (their extents along it
/// apart) while they share at least [`MIN_NESTED_OVERLAP`] of the smaller extent along the other:
/// the roof and bonnet of one car, or its two halves; two vehicles in neighbouring lanes, one a
/// little ahead, overlap their boxes at a corner instead.
fn stacked(a: &BBox, b: &BBox) -> bool {
    let shared = |a0: u32, al: u32, b0: u32, bl: u32| {
        let i = (a0 + al).min(b0 + bl).saturating_sub(a0.max(b0));
        (i, i as f32 / al.min(bl).max(1) as f32)
    };
    let (ix, fx) = shared(a.x, a.width, b.x, b.width);
    let (iy, fy) = shared(a.y, a.height, b.y, b.height);
    (iy == 0 && fx >= MIN_NESTED_OVERLAP) || (ix == 0 && fy >= MIN_NESTED_OVERLAP)
}

/// Whether boxes `a` and `b`, grown by `gap` pixels, overlap.
fn boxes_near(a: &BBox, b: &BBox, gap: u32) -> bool {
    let g = gap as i64;
    let (ax0, ay0) = (a.x as i64 - g, a.y as i64 - g);
    let (ax1, ay1) = ((a.x + a.width) as i64 + g, (a.y + a.height) as i64 + g);
    ax0 < (b.x + b.width) as i64
        && (b.x as i64) < ax1
        && ay0 < (b.y + b.height) as i64
        && (b.y as i64) < ay1
}

/// Whether a pixel of `a` lies within `gap` pixels (along each axis) of a pixel of `b`: pieces
/// of one vehicle are that close, while two vehicles in neighbouring lanes, one a little ahead,
/// have boxes that touch with the road between their pixels.
fn pixels_near(a: &DetectedObject, b: &DetectedObject, gap: u32) -> bool {
    let g = gap as i64;
    let (ab, bb) = (&a.bbox, &b.bbox);
    // The pixels of `b` inside `a`'s box grown by the gap, in image coordinates.
    let x0 = (ab.x as i64 - g).max(bb.x as i64);
    let y0 = (ab.y as i64 - g).max(bb.y as i64);
    let x1 = ((ab.x + ab.width) as i64 + g).min((bb.x + bb.width) as i64);
    let y1 = ((ab.y + ab.height) as i64 + g).min((bb.y + bb.height) as i64);
    let a_at = |x: i64, y: i64| {
        let (lx, ly) = (x - ab.x as i64, y - ab.y as i64);
        lx >= 0
            && ly >= 0
            && lx < ab.width as i64
            && ly < ab.height as i64
            && a.mask.get(lx as u32, ly as u32) != 0
    };
    for y in y0..y1 {
        for x in x0..x1 {
            if b.mask
                .get((x - bb.x as i64) as u32, (y - bb.y as i64) as u32)
                == 0
            {
                continue;
            }
            for v in y - g..=y + g {
                for u in x - g..=x + g {
                    if a_at(u, v) {
                        return true;
                    }
                }
            }
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::{HoleFilling, SegmentConfig, Segmenter};

    #[test]
    fn close_pieces_merge_and_far_objects_stay_apart() {
        // Rows 0-1 and 4-5 of columns 0-2 (a vehicle cut in two, 2 px apart), and column 9.
        let mut m = Mask::new(10, 6);
        for y in [0, 1, 4, 5] {
            for x in 0..3 {
                m.set(x, y, 1);
            }
        }
        for y in 0..6 {
            m.set(9, y, 1);
        }
        let f = RgbFrame::from_raw(10, 6, vec![90; 10 * 6 * 3]).unwrap();
        let mut s = Segmenter::new();
        let cfg = SegmentConfig {
            min_area_px: 1,
            holes: HoleFilling::Keep,
            merge_gap_px: 0,
            ..SegmentConfig::default()
        };
        let objs = s.segment(&m, &f, &cfg).unwrap();
        assert_eq!(objs.len(), 3);
        let merged = merge_close_objects(objs.clone(), &f, 3).unwrap();
        assert_eq!(merged.len(), 2);
        let v = &merged[0];
        assert_eq!(
            v.bbox,
            BBox {
                x: 0,
                y: 0,
                width: 3,
                height: 6
            }
        );
        assert_eq!(v.area_px, 12);
        assert_eq!(v.centroid, (1.0, 2.5));
        assert_eq!((v.mask.get(1, 2), v.mask.get(1, 4)), (0, 1));
        assert_eq!(merged[1].index, 1);
        assert_eq!(merged[1].bbox.x, 9);
        // A gap of 1 px does not reach across the 2-row hole.
        assert_eq!(merge_close_objects(objs, &f, 1).unwrap().len(), 3);
    }

    #[test]
    fn objects_whose_boxes_overlap_at_a_corner_merge_only_when_their_pixels_are_close() {
        // An L (column 0 and row 7 of an 8x8 box) and a block at columns 5-14, rows 0-3, whose
        // box overlaps the L's at a corner: 4 px from the L's nearest pixel (row 7).
        let mut m = Mask::new(16, 9);
        for i in 0..8 {
            m.set(0, i, 1);
            m.set(i, 7, 1);
        }
        for y in 0..4 {
            for x in 5..15 {
                m.set(x, y, 1);
            }
        }
        let f = RgbFrame::from_raw(16, 9, vec![90; 16 * 9 * 3]).unwrap();
        let cfg = SegmentConfig {
            min_area_px: 1,
            holes: HoleFilling::Keep,
            merge_gap_px: 0,
            ..SegmentConfig::default()
        };
        let objs = Segmenter::new().segment(&m, &f, &cfg).unwrap();
        assert_eq!(objs.len(), 2);
        assert_eq!(merge_close_objects(objs.clone(), &f, 3).unwrap().len(), 2);
        assert_eq!(merge_close_objects(objs, &f, 4).unwrap().len(), 1);
    }
}
