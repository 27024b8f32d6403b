//! Segmentation (paper, step 4): iterative connected-component labelling of the cleaned mask, a
//! minimum area, and per-object statistics and colour patches.
//!
//! Labelling is the classic two-pass union-find (Rosenfeld and Pfaltz) with a decision tree on the
//! already-scanned neighbours (Wu, Otoo and Suzuki); no recursion, no per-pixel allocation.

use crate::config::{ConfigError, check_range};
use crate::frame::{FrameError, LabelMap, Mask, RgbFrame, check_same_size};
use crate::object::{BBox, DetectedObject};
use serde::{Deserialize, Serialize};

/// Pixel adjacency used to join foreground pixels into components.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Connectivity {
    /// Left, right, up, down.
    Four,
    /// The four plus the diagonals.
    #[default]
    Eight,
}

/// Default connectivity (roadwatch choice: 8-connectivity keeps thin diagonal vehicle parts
/// together).
pub const DEFAULT_CONNECTIVITY: Connectivity = Connectivity::Eight;
/// Default minimum object area in pixels (roadwatch choice for 320x240: the smallest far-away car
/// on CDnet highway covers about 60 px; blobs below 40 px are noise or leftover shadow).
pub const DEFAULT_MIN_AREA_PX: u32 = 40;

/// What to do with background pixels enclosed by an object (e.g. a vehicle roof the colour of the
/// road).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HoleFilling {
    /// Holes stay background.
    Keep,
    /// Background pixels that cannot reach the object's bounding-box border without crossing the
    /// object join it (pixels of other objects are never taken).
    #[default]
    Fill,
}

/// Default hole handling (roadwatch choice, measured on CDnet highway: uniform vehicle roofs and
/// windows leave holes that the ground truth counts as motion).
pub const DEFAULT_HOLE_FILLING: HoleFilling = HoleFilling::Fill;

/// Default largest gap between two objects' boxes that still merges them, pixels.
///
/// roadwatch addition: a vehicle whose colour is close to the road's (dark grey on asphalt) can
/// fall apart into its windscreen, roof and bonnet; the pieces lie a few pixels apart, in the same
/// box. 3 px re-joins them while vehicles a car-gap apart stay separate.
pub const DEFAULT_MERGE_GAP_PX: u32 = 3;

/// Configuration of the segmentation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentConfig {
    /// Smallest component kept, in pixels (at least 1).
    pub min_area_px: u32,
    /// Four or eight neighbours.
    pub connectivity: Connectivity,
    /// Whether enclosed holes join their object (before the area test).
    pub holes: HoleFilling,
    /// Objects whose boxes come within this many pixels of each other are merged into one
    /// (0 = off, the paper).
    pub merge_gap_px: u32,
}

impl Default for SegmentConfig {
    fn default() -> Self {
        Self {
            min_area_px: DEFAULT_MIN_AREA_PX,
            connectivity: DEFAULT_CONNECTIVITY,
            holes: DEFAULT_HOLE_FILLING,
            merge_gap_px: DEFAULT_MERGE_GAP_PX,
        }
    }
}

impl SegmentConfig {
    /// Checks that the minimum area is at least 1.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("segmentation.min_area_px", self.min_area_px, 1, u32::MAX)
    }
}

#[inline]
fn find(parent: &mut [u32], mut l: u32) -> u32 {
    while parent[l as usize] != l {
        let p = parent[l as usize];
        let gp = parent[p as usize];
        parent[l as usize] = gp; // path halving
        l = gp;
    }
    l
}

/// Joins the sets of `a` and `b`; the smaller root becomes the root, so `parent[l] <= l` always.
#[inline]
fn union(parent: &mut [u32], a: u32, b: u32) -> u32 {
    let ra = find(parent, a);
    let rb = find(parent, b);
    let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
    parent[hi as usize] = lo;
    lo
}

/// Labels the connected components of `mask` (nonzero = foreground) into `labels`: 0 for
/// background, `1..=n` for components numbered in raster order of their first pixel. Returns `n`.
/// `parent` is scratch space (reused to avoid allocation).
pub fn label_components(
    mask: &Mask,
    labels: &mut LabelMap,
    connectivity: Connectivity,
    parent: &mut Vec<u32>,
) -> Result<u32, FrameError> {
    check_same_size(mask.size(), labels.size())?;
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let m = mask.as_raw();
    let lab = labels.as_raw_mut();
    parent.clear();
    parent.push(0);
    let eight = connectivity == Connectivity::Eight;
    for y in 0..h {
        let (done, cur) = lab.split_at_mut(y * w);
        let up: &[u32] = if y > 0 { &done[(y - 1) * w..] } else { &[] };
        let cur = &mut cur[..w];
        let mrow = &m[y * w..y * w + w];
        for x in 0..w {
            if mrow[x] == 0 {
                cur[x] = 0;
                continue;
            }
            let left = if x > 0 { cur[x - 1] } else { 0 };
            let (u, ul, ur) = if y > 0 {
                (
                    up[x],
                    if eight && x > 0 { up[x - 1] } else { 0 },
                    if eight && x + 1 < w { up[x + 1] } else { 0 },
                )
            } else {
                (0, 0, 0)
            };
            let l = if u != 0 {
                // Up is adjacent to left, up-left and up-right (8-connectivity): they are already
                // joined with it. With 4-connectivity left still has to be joined.
                if !eight && left != 0 && left != u {
                    union(parent, u, left);
                }
                u
            } else if eight && ur != 0 {
                let other = if left != 0 { left } else { ul };
                if other != 0 && other != ur {
                    union(parent, ur, other);
                }
                ur
            } else if left != 0 {
                left
            } else if ul != 0 {
                ul
            } else {
                let n = parent.len() as u32;
                parent.push(n);
                n
            };
            cur[x] = l;
        }
    }
    // Resolve: parent[l] <= l, so one increasing sweep gives every label its root, and roots come in
    // raster order of their components' first pixels.
    let mut next = 0u32;
    for l in 1..parent.len() {
        let p = parent[l] as usize;
        if p == l {
            next += 1;
            parent[l] = next;
        } else {
            // p < l is already resolved to its final number.
            parent[l] = parent[p];
        }
    }
    for v in lab.iter_mut() {
        *v = parent[*v as usize];
    }
    Ok(next)
}

#[derive(Debug, Clone, Copy, Default)]
struct Stats {
    area: u32,
    sum_x: u64,
    sum_y: u64,
    min_x: u32,
    min_y: u32,
    max_x: u32,
    max_y: u32,
    sum_rgb: [u64; 3],
}

/// Connected-component segmentation with reusable buffers.
///
/// Per frame: label, optionally fill each component's holes, drop components below the minimum
/// area, then describe the rest.
#[derive(Debug, Clone)]
pub struct Segmenter {
    labels: LabelMap,
    parent: Vec<u32>,
    stats: Vec<Stats>,
    keep: Vec<u32>,
    stack: Vec<u32>,
    outside: Vec<u8>,
}

impl Default for Segmenter {
    fn default() -> Self {
        Self::new()
    }
}

impl Segmenter {
    /// A segmenter; its buffers are sized on first use and re-made when the frame size changes.
    pub fn new() -> Self {
        Self {
            labels: LabelMap::new(1, 1),
            parent: Vec::new(),
            stats: Vec::new(),
            keep: Vec::new(),
            stack: Vec::new(),
            outside: Vec::new(),
        }
    }

    /// The label map of the last [`Segmenter::segment`]: 0 for background and dropped components,
    /// `k + 1` for the pixels of object `k`.
    pub fn labels(&self) -> &LabelMap {
        &self.labels
    }

    /// Gives component `l` the background pixels of its bounding box that the box border cannot
    /// reach through non-`l` pixels (background adjacency is the dual of `conn`).
    fn fill_holes(&mut self, l: u32, frame: &RgbFrame, conn: Connectivity) {
        let s = self.stats[l as usize];
        if s.area == 0 {
            return;
        }
        let (bw, bh) = (
            (s.max_x - s.min_x + 1) as usize,
            (s.max_y - s.min_y + 1) as usize,
        );
        if bw < 3 || bh < 3 {
            return;
        }
        let w = self.labels.width() as usize;
        let (x0, y0) = (s.min_x as usize, s.min_y as usize);
        let labels = self.labels.as_raw_mut();
        let at = |x: usize, y: usize| (y0 + y) * w + x0 + x;
        self.outside.clear();
        self.outside.resize(bw * bh, 0);
        self.stack.clear();
        for y in 0..bh {
            for x in 0..bw {
                let border = x == 0 || y == 0 || x == bw - 1 || y == bh - 1;
                if border && labels[at(x, y)] != l {
                    self.outside[y * bw + x] = 1;
                    self.stack.push((y * bw + x) as u32);
                }
            }
        }
        let diag = conn == Connectivity::Four;
        while let Some(i) = self.stack.pop() {
            let (x, y) = (i as usize % bw, i as usize / bw);
            let mut visit = |nx: usize, ny: usize| {
                let j = ny * bw + nx;
                if self.outside[j] == 0 && labels[at(nx, ny)] != l {
                    self.outside[j] = 1;
                    self.stack.push(j as u32);
                }
            };
            if x > 0 {
                visit(x - 1, y);
            }
            if x + 1 < bw {
                visit(x + 1, y);
            }
            if y > 0 {
                visit(x, y - 1);
            }
            if y + 1 < bh {
                visit(x, y + 1);
            }
            if diag {
                if x > 0 && y > 0 {
                    visit(x - 1, y - 1);
                }
                if x + 1 < bw && y > 0 {
                    visit(x + 1, y - 1);
                }
                if x > 0 && y + 1 < bh {
                    visit(x - 1, y + 1);
                }
                if x + 1 < bw && y + 1 < bh {
                    visit(x + 1, y + 1);
                }
            }
        }
        let rgb = frame.as_raw();
        let st = &mut self.stats[l as usize];
        for y in 1..bh - 1 {
            for x in 1..bw - 1 {
                let i = at(x, y);
                if self.outside[y * bw + x] == 0 && labels[i] == 0 {
                    labels[i] = l;
                    st.area += 1;
                    st.sum_x += (x0 + x) as u64;
                    st.sum_y += (y0 + y) as u64;
                    st.sum_rgb[0] += rgb[3 * i] as u64;
                    st.sum_rgb[1] += rgb[3 * i + 1] as u64;
                    st.sum_rgb[2] += rgb[3 * i + 2] as u64;
                }
            }
        }
    }

    /// Labels `mask` (nonzero = foreground), fills holes if `cfg.holes` says so, keeps the components
    /// of at least `cfg.min_area_px` pixels (holes included) and describes them with colours from `frame` (same size). Objects are indexed `0..` in
    /// raster order of their first pixel.
    pub fn segment(
        &mut self,
        mask: &Mask,
        frame: &RgbFrame,
        cfg: &SegmentConfig,
    ) -> Result<Vec<DetectedObject>, FrameError> {
        check_same_size(mask.size(), frame.size())?;
        if self.labels.size() != mask.size() {
            self.labels = LabelMap::new(mask.width(), mask.height());
        }
        let n = label_components(mask, &mut self.labels, cfg.connectivity, &mut self.parent)?;
        let w = mask.width() as usize;
        self.stats.clear();
        self.stats.resize(
            n as usize + 1,
            Stats {
                min_x: u32::MAX,
                min_y: u32::MAX,
                ..Stats::default()
            },
        );
        let rgb = frame.as_raw();
        for (y, row) in self.labels.as_raw().chunks_exact(w).enumerate() {
            for (x, &l) in row.iter().enumerate() {
                if l == 0 {
                    continue;
                }
                let s = &mut self.stats[l as usize];
                let (xu, yu) = (x as u32, y as u32);
                s.area += 1;
                s.sum_x += x as u64;
                s.sum_y += y as u64;
                s.min_x = s.min_x.min(xu);
                s.max_x = s.max_x.max(xu);
                s.min_y = s.min_y.min(yu);
                s.max_y = s.max_y.max(yu);
                let i = 3 * (y * w + x);
                s.sum_rgb[0] += rgb[i] as u64;
                s.sum_rgb[1] += rgb[i + 1] as u64;
                s.sum_rgb[2] += rgb[i + 2] as u64;
            }
        }
        if cfg.holes == HoleFilling::Fill {
            for l in 1..=n {
                self.fill_holes(l, frame, cfg.connectivity);
            }
        }
        // keep[l] = object index + 1 or 0.
        self.keep.clear();
        self.keep.push(0);
        let mut kept = 0u32;
        for s in &self.stats[1..] {
            if s.area >= cfg.min_area_px {
                kept += 1;
                self.keep.push(kept);
            } else {
                self.keep.push(0);
            }
        }
        if kept as usize != n as usize {
            for v in self.labels.as_raw_mut() {
                *v = self.keep[*v as usize];
            }
        }
        let mut objects = Vec::with_capacity(kept as usize);
        for (l, s) in self.stats.iter().enumerate().skip(1) {
            let k = self.keep[l];
            if k == 0 {
                continue;
            }
            let bbox = BBox {
                x: s.min_x,
                y: s.min_y,
                width: s.max_x - s.min_x + 1,
                height: s.max_y - s.min_y + 1,
            };
            let (bw, bh) = (bbox.width as usize, bbox.height as usize);
            let mut omask = vec![0u8; bw * bh];
            let mut patch = vec![0u8; bw * bh * 3];
            for dy in 0..bh {
                let fy = bbox.y as usize + dy;
                let lrow = &self.labels.as_raw()[fy * w + bbox.x as usize..][..bw];
                let frow = &rgb[3 * (fy * w + bbox.x as usize)..][..3 * bw];
                omask[dy * bw..(dy + 1) * bw]
                    .iter_mut()
                    .zip(lrow)
                    .for_each(|(o, &v)| *o = (v == k) as u8);
                patch[3 * dy * bw..3 * (dy + 1) * bw].copy_from_slice(frow);
            }
            let a = s.area as f64;
            objects.push(DetectedObject {
                index: k - 1,
                bbox,
                centroid: ((s.sum_x as f64 / a) as f32, (s.sum_y as f64 / a) as f32),
                area_px: s.area,
                mean_rgb: [
                    (s.sum_rgb[0] as f64 / a) as f32,
                    (s.sum_rgb[1] as f64 / a) as f32,
                    (s.sum_rgb[2] as f64 / a) as f32,
                ],
                mask: Mask::from_raw(bbox.width, bbox.height, omask)?,
                patch: RgbFrame::from_raw(bbox.width, bbox.height, patch)?,
            });
        }
        Ok(objects)
    }
}

/// Merges objects whose boxes, grown by `gap_px`, overlap (transitively), re-indexing the result
/// `0..` in order of the first member. Masks are united inside the union box, the patch is cropped
/// from `frame`, and area, centroid and mean colour are the pixel-weighted combinations.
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
    use proptest::prelude::*;

    fn mask(w: u32, h: u32, v: &[u8]) -> Mask {
        Mask::from_raw(w, h, v.to_vec()).unwrap()
    }

    /// Flood fill with an explicit stack: the reference labelling.
    fn flood(m: &Mask, conn: Connectivity) -> Vec<u32> {
        let (w, h) = (m.width() as i64, m.height() as i64);
        let mut lab = vec![0u32; (w * h) as usize];
        let mut next = 0;
        let nbrs: &[(i64, i64)] = match conn {
            Connectivity::Four => &[(1, 0), (-1, 0), (0, 1), (0, -1)],
            Connectivity::Eight => &[
                (1, 0),
                (-1, 0),
                (0, 1),
                (0, -1),
                (1, 1),
                (1, -1),
                (-1, 1),
                (-1, -1),
            ],
        };
        for start in 0..(w * h) as usize {
            if m.as_raw()[start] == 0 || lab[start] != 0 {
                continue;
            }
            next += 1;
            lab[start] = next;
            let mut stack = vec![start as i64];
            while let Some(i) = stack.pop() {
                let (x, y) = (i % w, i / w);
                for &(dx, dy) in nbrs {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w || ny >= h {
                        continue;
                    }
                    let j = (ny * w + nx) as usize;
                    if m.as_raw()[j] != 0 && lab[j] == 0 {
                        lab[j] = next;
                        stack.push(j as i64);
                    }
                }
            }
        }
        lab
    }

    #[test]
    fn u_shape_and_diagonals_by_hand() {
        #[rustfmt::skip]
        let m = mask(5, 4, &[
            1, 0, 1, 0, 0,
            1, 0, 1, 0, 1,
            1, 1, 1, 0, 0,
            0, 0, 0, 1, 0,
        ]);
        let mut lab = LabelMap::new(5, 4);
        let mut p = Vec::new();
        // 8-connectivity: the U, (4,1) and (3,3) touches (2,2) diagonally -> 2 components.
        assert_eq!(
            label_components(&m, &mut lab, Connectivity::Eight, &mut p).unwrap(),
            2
        );
        #[rustfmt::skip]
        assert_eq!(lab.as_raw(), &[
            1, 0, 1, 0, 0,
            1, 0, 1, 0, 2,
            1, 1, 1, 0, 0,
            0, 0, 0, 1, 0,
        ]);
        assert_eq!(
            label_components(&m, &mut lab, Connectivity::Four, &mut p).unwrap(),
            3
        );
        assert_eq!(lab.get(3, 3), 3);
        assert_eq!(lab.get(4, 1), 2);
    }

    #[test]
    fn segmenter_statistics_and_min_area() {
        #[rustfmt::skip]
        let m = mask(4, 3, &[
            0, 1, 1, 0,
            0, 1, 0, 0,
            0, 0, 0, 1,
        ]);
        let mut f = RgbFrame::new(4, 3);
        f.put_pixel(1, 0, [10, 20, 30]);
        f.put_pixel(2, 0, [20, 20, 30]);
        f.put_pixel(1, 1, [30, 20, 30]);
        f.put_pixel(3, 2, [255, 255, 255]);
        let mut s = Segmenter::new();
        let cfg = SegmentConfig {
            min_area_px: 2,
            connectivity: Connectivity::Eight,
            holes: HoleFilling::Keep,
            merge_gap_px: 0,
        };
        let objs = s.segment(&m, &f, &cfg).unwrap();
        assert_eq!(objs.len(), 1);
        let o = &objs[0];
        assert_eq!(o.index, 0);
        assert_eq!(
            o.bbox,
            BBox {
                x: 1,
                y: 0,
                width: 2,
                height: 2
            }
        );
        assert_eq!(o.area_px, 3);
        assert_eq!(o.centroid, (4.0 / 3.0, 1.0 / 3.0));
        assert_eq!(o.mean_rgb, [20.0, 20.0, 30.0]);
        assert_eq!(o.mask.as_raw(), &[1, 1, 1, 0]);
        assert_eq!(o.patch.pixel(1, 0), [20, 20, 30]);
        assert_eq!(o.patch.pixel(1, 1), [0, 0, 0]);
        // The lone pixel is dropped from the label map too.
        assert_eq!(s.labels().as_raw(), &[0, 1, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0]);
        let all = s
            .segment(
                &m,
                &f,
                &SegmentConfig {
                    min_area_px: 1,
                    ..cfg
                },
            )
            .unwrap();
        assert_eq!(all.len(), 2);
        assert_eq!(all[1].index, 1);
        assert_eq!(all[1].centroid, (3.0, 2.0));
    }

    #[test]
    fn holes_are_filled_but_not_bays_or_other_objects() {
        #[rustfmt::skip]
        let m = mask(7, 6, &[
            1, 1, 1, 1, 1, 1, 0,
            1, 0, 0, 1, 0, 1, 0,
            1, 0, 1, 1, 0, 1, 0,
            1, 1, 1, 1, 1, 1, 0,
            1, 0, 0, 0, 0, 1, 0,
            1, 0, 0, 0, 0, 1, 0,
        ]);
        let f = RgbFrame::from_raw(7, 6, vec![30; 7 * 6 * 3]).unwrap();
        let mut s = Segmenter::new();
        let cfg = SegmentConfig {
            min_area_px: 1,
            connectivity: Connectivity::Eight,
            holes: HoleFilling::Fill,
            merge_gap_px: 0,
        };
        let objs = s.segment(&m, &f, &cfg).unwrap();
        assert_eq!(objs.len(), 1);
        // Holes (1,1),(2,1),(1,2) and (4,1),(4,2) are filled; the open bay in rows 4-5 is not.
        assert_eq!(objs[0].area_px, 23 + 5);
        #[rustfmt::skip]
        assert_eq!(s.labels().as_raw(), &[
            1, 1, 1, 1, 1, 1, 0,
            1, 1, 1, 1, 1, 1, 0,
            1, 1, 1, 1, 1, 1, 0,
            1, 1, 1, 1, 1, 1, 0,
            1, 0, 0, 0, 0, 1, 0,
            1, 0, 0, 0, 0, 1, 0,
        ]);
        assert_eq!(objs[0].mean_rgb, [30.0; 3]);
        // A 2-pixel ring with min area 9 survives thanks to its hole; an object inside a ring stays
        // its own object.
        #[rustfmt::skip]
        let ring = mask(5, 5, &[
            1, 1, 1, 1, 1,
            1, 0, 0, 0, 1,
            1, 0, 1, 0, 1,
            1, 0, 0, 0, 1,
            1, 1, 1, 1, 1,
        ]);
        let f = RgbFrame::new(5, 5);
        let objs = s
            .segment(
                &ring,
                &f,
                &SegmentConfig {
                    min_area_px: 1,
                    ..cfg
                },
            )
            .unwrap();
        assert_eq!(objs.len(), 2);
        assert_eq!(objs[0].area_px, 24);
        assert_eq!(objs[1].area_px, 1);
        assert_eq!(objs[1].bbox.x, 2);
    }

    fn arb_mask() -> impl Strategy<Value = Mask> {
        (1u32..14, 1u32..14).prop_flat_map(|(w, h)| {
            proptest::collection::vec(proptest::bool::weighted(0.55), (w * h) as usize).prop_map(
                move |v| Mask::from_raw(w, h, v.into_iter().map(u8::from).collect()).unwrap(),
            )
        })
    }

    proptest! {
        #[test]
        fn labelling_equals_flood_fill(m in arb_mask(), eight in any::<bool>()) {
            let conn = if eight { Connectivity::Eight } else { Connectivity::Four };
            let mut lab = LabelMap::new(m.width(), m.height());
            let n = label_components(&m, &mut lab, conn, &mut Vec::new()).unwrap();
            let reference = flood(&m, conn);
            // Both number components in raster order of their first pixel, so equal partitions
            // give identical label maps.
            prop_assert_eq!(lab.as_raw(), &reference[..]);
            prop_assert_eq!(n, reference.iter().copied().max().unwrap_or(0));
        }
    }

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
