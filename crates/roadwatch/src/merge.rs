//! Merging of close objects (roadwatch addition): objects whose boxes, grown by a gap, overlap are
//! joined into one, so that a vehicle split by the segmentation into pieces a few pixels apart
//! (windscreen, roof, bonnet) is one object again; see [`crate::segment::DEFAULT_MERGE_GAP_PX`].

use crate::frame::{FrameError, Mask, RgbFrame};
use crate::object::{BBox, DetectedObject};

/// Merges objects whose boxes, grown by `gap_px`, overlap (transitively), re-indexing the result
/// `0..` in order of the first member. Masks are united inside the union box, the patch is cropped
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
    let near = |a: &BBox, b: &BBox| {
        let g = gap_px as i64;
        let (ax0, ay0) = (a.x as i64 - g, a.y as i64 - g);
        let (ax1, ay1) = ((a.x + a.width) as i64 + g, (a.y + a.height) as i64 + g);
        ax0 < (b.x + b.width) as i64
            && (b.x as i64) < ax1
            && ay0 < (b.y + b.height) as i64
            && (b.y as i64) < ay1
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
            if near(&objects[i].bbox, &objects[j].bbox) {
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
        let x0 = members.iter().map(|o| o.bbox.x).min().unwrap_or(0);
        let y0 = members.iter().map(|o| o.bbox.y).min().unwrap_or(0);
        let x1 = members
            .iter()
            .map(|o| o.bbox.x + o.bbox.width)
            .max()
            .unwrap_or(1);
        let y1 = members
            .iter()
            .map(|o| o.bbox.y + o.bbox.height)
            .max()
            .unwrap_or(1);
        let bbox = BBox {
            x: x0,
            y: y0,
            width: x1 - x0,
            height: y1 - y0,
        };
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
}
