//! Segmentation (paper, step 4): iterative connected-component labelling of the cleaned mask, a
//! minimum area, and per-object statistics and colour patches.
//!
//! Labelling is by runs of foreground pixels ([`crate::components::RunComponents`]); the merging
//! of close objects (`merge_gap_px`) is the next stage, in the `merge` module.

use crate::components::{Connectivity, RunComponents};
use crate::config::{ConfigError, check_range};
use crate::frame::{FrameError, LabelMap, Mask, RgbFrame, check_same_size};
use crate::object::{BBox, DetectedObject};
use serde::{Deserialize, Serialize};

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
/// Per frame: label (by runs, see [`RunComponents`]), optionally fill each component's holes, drop
/// components below the minimum area, then describe the rest.
#[derive(Debug, Clone)]
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub struct Segmenter {
    labels: LabelMap,
    comps: RunComponents,
    stats: Vec<Stats>,
    keep: Vec<u32>,
    /// Per component: the last row where one of its runs was seen, then whether a row holds two of
    /// its runs (only then can it have holes).
    last_row: Vec<u32>,
    split: Vec<bool>,
    filled: Vec<bool>,
    /// Boxes of the objects of the last frame: every nonzero label lies inside one of them.
    dirty: Vec<BBox>,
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
            comps: RunComponents::new(),
            stats: Vec::new(),
            keep: Vec::new(),
            last_row: Vec::new(),
            split: Vec::new(),
            filled: Vec::new(),
            dirty: Vec::new(),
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
    /// of at least `cfg.min_area_px` pixels (holes included) and describes them with colours from
    /// `frame` (same size). Objects are indexed `0..` in raster order of their first pixel.
    pub fn segment(
        &mut self,
        mask: &Mask,
        frame: &RgbFrame,
        cfg: &SegmentConfig,
    ) -> Result<Vec<DetectedObject>, FrameError> {
        check_same_size(mask.size(), frame.size())?;
        let w = mask.width() as usize;
        if self.labels.size() != mask.size() {
            self.labels = LabelMap::new(mask.width(), mask.height());
            self.dirty.clear();
        }
        // The previous labels all lie in the previous objects' boxes.
        for b in self.dirty.drain(..) {
            let lab = self.labels.as_raw_mut();
            for y in b.y as usize..(b.y + b.height) as usize {
                lab[y * w + b.x as usize..y * w + (b.x + b.width) as usize].fill(0);
            }
        }
        let n = self.comps.label_mask(mask, cfg.connectivity) as usize;
        self.stats.clear();
        self.stats.resize(
            n + 1,
            Stats {
                min_x: u32::MAX,
                min_y: u32::MAX,
                ..Stats::default()
            },
        );
        self.last_row.clear();
        self.last_row.resize(n + 1, u32::MAX);
        self.split.clear();
        self.split.resize(n + 1, false);
        let rgb = frame.as_raw();
        for (r, &l) in self.comps.runs().iter().zip(self.comps.labels()) {
            let l = l as usize;
            let s = &mut self.stats[l];
            let len = r.len();
            s.area += len;
            // Sum of start..end: an integer, as (start + end - 1) * len is even.
            s.sum_x += (r.start + r.end - 1) as u64 * len as u64 / 2;
            s.sum_y += r.y as u64 * len as u64;
            s.min_x = s.min_x.min(r.start);
            s.max_x = s.max_x.max(r.end - 1);
            s.min_y = s.min_y.min(r.y);
            s.max_y = s.max_y.max(r.y);
            let i = 3 * (r.y as usize * w + r.start as usize);
            let mut c = [0u64; 3];
            for p in rgb[i..i + 3 * len as usize].chunks_exact(3) {
                c[0] += p[0] as u64;
                c[1] += p[1] as u64;
                c[2] += p[2] as u64;
            }
            for (t, v) in s.sum_rgb.iter_mut().zip(c) {
                *t += v;
            }
            if self.last_row[l] == r.y {
                self.split[l] = true;
            }
            self.last_row[l] = r.y;
        }
        // A component with a single run per row has no holes: every background pixel of its box
        // lies left or right of its run and sees the box border along the row.
        let fill = cfg.holes == HoleFilling::Fill
            && (1..=n).any(|l| {
                let s = &self.stats[l];
                self.split[l] && s.max_x - s.min_x >= 2 && s.max_y - s.min_y >= 2
            });
        self.filled.clear();
        self.filled.resize(n + 1, false);
        if fill {
            // Hole filling reads the label map: paint the provisional labels first.
            let lab = self.labels.as_raw_mut();
            for (r, &l) in self.comps.runs().iter().zip(self.comps.labels()) {
                let i = r.y as usize * w;
                lab[i + r.start as usize..i + r.end as usize].fill(l);
            }
            for l in 1..=n {
                if self.split[l] {
                    let before = self.stats[l].area;
                    self.fill_holes(l as u32, frame, cfg.connectivity);
                    self.filled[l] = self.stats[l].area != before;
                }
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
        let lab = self.labels.as_raw_mut();
        if fill {
            // Components with filled holes: renumber inside their box, in increasing order (a
            // renumbered label is never larger, so it is never renumbered again).
            for l in 1..=n {
                let k = self.keep[l];
                if self.filled[l] && k != l as u32 {
                    let s = &self.stats[l];
                    for y in s.min_y as usize..=s.max_y as usize {
                        for v in &mut lab[y * w + s.min_x as usize..=y * w + s.max_x as usize] {
                            if *v == l as u32 {
                                *v = k;
                            }
                        }
                    }
                }
            }
        }
        for (r, &l) in self.comps.runs().iter().zip(self.comps.labels()) {
            let k = self.keep[l as usize];
            let repaint = if fill {
                k != l && !self.filled[l as usize]
            } else {
                k != 0
            };
            if repaint {
                let i = r.y as usize * w;
                lab[i + r.start as usize..i + r.end as usize].fill(k);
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
            self.dirty.push(bbox);
            let (bw, bh) = (bbox.width as usize, bbox.height as usize);
            // Filled row by row, never zeroed first.
            let mut omask = Vec::with_capacity(bw * bh);
            let mut patch = Vec::with_capacity(bw * bh * 3);
            for dy in 0..bh {
                let fy = bbox.y as usize + dy;
                let lrow = &self.labels.as_raw()[fy * w + bbox.x as usize..][..bw];
                let frow = &rgb[3 * (fy * w + bbox.x as usize)..][..3 * bw];
                omask.extend(lrow.iter().map(|&v| (v == k) as u8));
                patch.extend_from_slice(frow);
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

    /// Turns `mask`, the mask given to the last [`Segmenter::segment`], into the mask of the kept
    /// objects: 1 where [`Segmenter::labels`] is nonzero, else 0. Only the runs found and the boxes
    /// of objects with filled holes are written.
    pub(crate) fn restrict_mask(&self, mask: &mut Mask) {
        let w = mask.width() as usize;
        let m = mask.as_raw_mut();
        for (r, &l) in self.comps.runs().iter().zip(self.comps.labels()) {
            let i = r.y as usize * w;
            m[i + r.start as usize..i + r.end as usize].fill((self.keep[l as usize] != 0) as u8);
        }
        let lab = self.labels.as_raw();
        for (l, s) in self.stats.iter().enumerate().skip(1) {
            if self.filled[l] && self.keep[l] != 0 {
                for y in s.min_y as usize..=s.max_y as usize {
                    let row = y * w + s.min_x as usize..=y * w + s.max_x as usize;
                    for (o, &v) in m[row.clone()].iter_mut().zip(&lab[row]) {
                        *o = (v != 0) as u8;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::tests::{flood, mask};
    use proptest::prelude::*;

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

    /// An object of the reference: box, area, centroid, mean colour, mask.
    type RefObject = (BBox, u32, (f32, f32), [f32; 3], Vec<u8>);

    /// The reference segmentation: flood-fill labels, per-pixel statistics, the hole filling of
    /// every component in label order over its box, the area test and a relabelling of every pixel.
    fn reference_segment(
        m: &Mask,
        frame: &RgbFrame,
        cfg: &SegmentConfig,
    ) -> (Vec<u32>, Vec<RefObject>) {
        let (w, h) = (m.width() as usize, m.height() as usize);
        let mut lab = flood(m, cfg.connectivity);
        let n = lab.iter().copied().max().unwrap_or(0) as usize;
        let rgb = frame.as_raw();
        // (area, sum_x, sum_y, min_x, min_y, max_x, max_y, sum_rgb)
        let mut st = vec![(0u32, 0u64, 0u64, u32::MAX, u32::MAX, 0u32, 0u32, [0u64; 3]); n + 1];
        for y in 0..h {
            for x in 0..w {
                let l = lab[y * w + x] as usize;
                if l == 0 {
                    continue;
                }
                let s = &mut st[l];
                s.0 += 1;
                s.1 += x as u64;
                s.2 += y as u64;
                s.3 = s.3.min(x as u32);
                s.4 = s.4.min(y as u32);
                s.5 = s.5.max(x as u32);
                s.6 = s.6.max(y as u32);
                for c in 0..3 {
                    s.7[c] += rgb[3 * (y * w + x) + c] as u64;
                }
            }
        }
        if cfg.holes == HoleFilling::Fill {
            #[allow(clippy::needless_range_loop)] // `st[l]` is updated inside
            for l in 1..=n {
                let s = st[l];
                let (x0, y0) = (s.3 as usize, s.4 as usize);
                let (bw, bh) = (s.5 as usize - x0 + 1, s.6 as usize - y0 + 1);
                if bw < 3 || bh < 3 {
                    continue;
                }
                // Outside: reachable from the box border through non-l pixels (dual adjacency).
                let mut outside = vec![false; bw * bh];
                let mut stack = Vec::new();
                for y in 0..bh {
                    for x in 0..bw {
                        let border = x == 0 || y == 0 || x == bw - 1 || y == bh - 1;
                        if border && lab[(y0 + y) * w + x0 + x] != l as u32 {
                            outside[y * bw + x] = true;
                            stack.push((x, y));
                        }
                    }
                }
                while let Some((x, y)) = stack.pop() {
                    for (dx, dy) in [
                        (-1i64, 0i64),
                        (1, 0),
                        (0, -1),
                        (0, 1),
                        (-1, -1),
                        (1, -1),
                        (-1, 1),
                        (1, 1),
                    ] {
                        if cfg.connectivity == Connectivity::Eight && dx != 0 && dy != 0 {
                            continue;
                        }
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        if nx < 0 || ny < 0 || nx >= bw as i64 || ny >= bh as i64 {
                            continue;
                        }
                        let (nx, ny) = (nx as usize, ny as usize);
                        if !outside[ny * bw + nx] && lab[(y0 + ny) * w + x0 + nx] != l as u32 {
                            outside[ny * bw + nx] = true;
                            stack.push((nx, ny));
                        }
                    }
                }
                for y in 0..bh {
                    for x in 0..bw {
                        let i = (y0 + y) * w + x0 + x;
                        if !outside[y * bw + x] && lab[i] == 0 {
                            lab[i] = l as u32;
                            let s = &mut st[l];
                            s.0 += 1;
                            s.1 += (x0 + x) as u64;
                            s.2 += (y0 + y) as u64;
                            for c in 0..3 {
                                s.7[c] += rgb[3 * i + c] as u64;
                            }
                        }
                    }
                }
            }
        }
        let mut keep = vec![0u32; n + 1];
        let mut k = 0;
        for l in 1..=n {
            if st[l].0 >= cfg.min_area_px {
                k += 1;
                keep[l] = k;
            }
        }
        for v in &mut lab {
            *v = keep[*v as usize];
        }
        let mut objs = Vec::new();
        for l in 1..=n {
            if keep[l] == 0 {
                continue;
            }
            let s = st[l];
            let bbox = BBox {
                x: s.3,
                y: s.4,
                width: s.5 - s.3 + 1,
                height: s.6 - s.4 + 1,
            };
            let mut om = Vec::new();
            for y in bbox.y..bbox.y + bbox.height {
                for x in bbox.x..bbox.x + bbox.width {
                    om.push((lab[y as usize * w + x as usize] == keep[l]) as u8);
                }
            }
            let a = s.0 as f64;
            objs.push((
                bbox,
                s.0,
                ((s.1 as f64 / a) as f32, (s.2 as f64 / a) as f32),
                [
                    (s.7[0] as f64 / a) as f32,
                    (s.7[1] as f64 / a) as f32,
                    (s.7[2] as f64 / a) as f32,
                ],
                om,
            ));
        }
        (lab, objs)
    }

    fn arb_frame(w: u32, h: u32) -> RgbFrame {
        let v = (0..w * h * 3)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8)
            .collect();
        RgbFrame::from_raw(w, h, v).unwrap()
    }

    /// Masks with blobs, rings and holes: dense random pixels, then a 3x3 majority-like smoothing
    /// in about half of the cases so that components are larger than single pixels.
    fn arb_blobby_mask() -> impl Strategy<Value = Mask> {
        (1u32..40, 1u32..30, 0.2f64..0.8, any::<bool>()).prop_flat_map(|(w, h, p, smooth)| {
            proptest::collection::vec(proptest::bool::weighted(p), (w * h) as usize).prop_map(
                move |v| {
                    let (wi, hi) = (w as i64, h as i64);
                    let at =
                        |x: i64, y: i64| v[(y.clamp(0, hi - 1) * wi + x.clamp(0, wi - 1)) as usize];
                    let px = (0..h as i64)
                        .flat_map(|y| (0..w as i64).map(move |x| (x, y)))
                        .map(|(x, y)| {
                            if smooth {
                                let c = (-1..=1)
                                    .flat_map(|dy| (-1..=1).map(move |dx| (dx, dy)))
                                    .filter(|&(dx, dy)| at(x + dx, y + dy))
                                    .count();
                                u8::from(c >= 5)
                            } else {
                                u8::from(at(x, y))
                            }
                        })
                        .collect();
                    Mask::from_raw(w, h, px).unwrap()
                },
            )
        })
    }

    proptest! {
        #[test]
        fn segmenter_equals_reference(
            m in arb_blobby_mask(),
            eight in any::<bool>(),
            fill in any::<bool>(),
            min_area in 1u32..12,
            again in arb_blobby_mask(),
        ) {
            let cfg = SegmentConfig {
                min_area_px: min_area,
                connectivity: if eight { Connectivity::Eight } else { Connectivity::Four },
                holes: if fill { HoleFilling::Fill } else { HoleFilling::Keep },
                merge_gap_px: 0,
            };
            let mut s = Segmenter::new();
            // Twice with one segmenter (the second frame clears the first's labels), with a frame of
            // another size in between when the sizes differ.
            for m in [&again, &m] {
                let f = arb_frame(m.width(), m.height());
                let objs = s.segment(m, &f, &cfg).unwrap();
                let (lab, reference) = reference_segment(m, &f, &cfg);
                prop_assert_eq!(s.labels().as_raw(), &lab[..]);
                prop_assert_eq!(objs.len(), reference.len());
                for (k, (o, r)) in objs.iter().zip(&reference).enumerate() {
                    prop_assert_eq!(o.index as usize, k);
                    prop_assert_eq!(o.bbox, r.0);
                    prop_assert_eq!(o.area_px, r.1);
                    prop_assert_eq!(o.centroid, r.2);
                    prop_assert_eq!(o.mean_rgb, r.3);
                    prop_assert_eq!(o.mask.as_raw(), &r.4[..]);
                }
                let mut restricted = m.clone();
                s.restrict_mask(&mut restricted);
                let want: Vec<u8> = lab.iter().map(|&l| u8::from(l != 0)).collect();
                prop_assert_eq!(restricted.as_raw(), &want[..]);
            }
        }

    }
}
