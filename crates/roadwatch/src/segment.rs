//! Segmentation (paper, step 4): iterative connected-component labelling of the cleaned mask, a
//! minimum area, and per-object statistics and colour patches.
//!
//! Labelling works on runs of foreground pixels (run-length union-find, after Rosenfeld and Pfaltz's
//! two passes): rows are scanned into runs through 64-pixel bit words, touching runs of adjacent rows
//! are joined, and the label map is painted run by run; no recursion, no per-pixel allocation.

use crate::config::{ConfigError, check_range};
use crate::frame::{DiffImage, FrameError, LabelMap, Mask, RgbFrame, check_same_size};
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

/// One run of foreground pixels: row `y`, columns `start..end`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Run {
    /// Row.
    pub y: u32,
    /// First column of the run.
    pub start: u32,
    /// One past the last column of the run.
    pub end: u32,
}

impl Run {
    /// Number of pixels.
    #[inline]
    pub fn len(&self) -> u32 {
        self.end - self.start
    }

    /// Whether the run holds no pixel (never true for runs found in a mask).
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.end == self.start
    }
}

/// Run-length connected components: each row of a binary image is scanned into runs of foreground
/// pixels (through 64-pixel bit words), runs of adjacent rows that touch are joined by union-find,
/// and components are numbered `1..=n` in raster order of their first pixel, like a pixel labelling.
///
/// Traffic masks are mostly background, so the work is a fast scan of the rows plus a little per
/// run, instead of per-pixel label look-ups. All buffers are reused between frames.
#[derive(Debug, Clone, Default)]
pub struct RunComponents {
    runs: Vec<Run>,
    /// Index of the first run of each row; `height + 1` entries.
    row_start: Vec<u32>,
    /// Per run: the union-find parent, then (after [`RunComponents::connect`]) its component.
    label: Vec<u32>,
    count: u32,
    bits: Vec<u64>,
    bytes: Vec<u8>,
}

/// Packs eight bytes (little-endian in `x`) into eight bits: bit `i` is set when byte `i` is nonzero.
#[inline(always)]
fn pack8(x: u64) -> u64 {
    const LOW7: u64 = 0x7f7f_7f7f_7f7f_7f7f;
    // High bit of each byte: set when the byte is nonzero (no carries cross bytes).
    let nz = (((x & LOW7) + LOW7) | x) & !LOW7;
    // The 0/1 bytes times this constant gather bit i of byte i into bit 56 + i.
    ((nz >> 7).wrapping_mul(0x0102_0408_1020_4080)) >> 56
}

/// Fills `bits` (`row.len().div_ceil(64)` words) with the nonzero bytes of `row`, bit `x % 64` of
/// word `x / 64` for pixel `x`; bits past the row's end are 0.
fn row_bits(row: &[u8], bits: &mut [u64]) {
    let mut chunks = row.chunks_exact(64);
    let mut words = bits.iter_mut();
    for (c, word) in (&mut chunks).zip(&mut words) {
        // A background block (most of a road) costs one wide OR.
        if c.iter().fold(0u8, |a, &b| a | b) == 0 {
            *word = 0;
            continue;
        }
        let mut v = 0u64;
        for (k, c8) in c.chunks_exact(8).enumerate() {
            if let Ok(a) = <[u8; 8]>::try_from(c8) {
                v |= pack8(u64::from_le_bytes(a)) << (8 * k);
            }
        }
        *word = v;
    }
    if let Some(word) = words.next() {
        let mut v = 0u64;
        for (k, &b) in chunks.remainder().iter().enumerate() {
            v |= ((b != 0) as u64) << k;
        }
        *word = v;
    }
}

/// Calls `emit(start, end)` for every run of set bits of a bit row (pixel `x` = bit `x % 64` of word
/// `x / 64`, bits past `width` clear), in increasing order.
#[inline]
fn bit_runs(bits: &[u64], width: u32, mut emit: impl FnMut(u32, u32)) {
    // Set bits of `t` mark the transitions between background and foreground.
    let mut carry = 0u64;
    let mut start = 0u32;
    let mut open = false;
    for (wi, &word) in bits.iter().enumerate() {
        let mut t = word ^ ((word << 1) | carry);
        carry = word >> 63;
        let base = wi as u32 * 64;
        while t != 0 {
            let p = base + t.trailing_zeros();
            t &= t - 1;
            if open {
                emit(start, p);
            } else {
                start = p;
            }
            open = !open;
        }
    }
    if open {
        emit(start, width);
    }
}

#[multiversion::multiversion(targets(
    "x86_64+avx512f+avx512bw+avx512vl+avx512dq+avx2+fma+bmi1+bmi2+lzcnt+popcnt",
    "x86_64+avx2+fma+bmi1+bmi2+lzcnt+popcnt"
))]
/// `out[i] = (v >= low) + 2 * (v >= high)` for `v = src[i]`.
fn hysteresis_codes(src: &[u16], low: u16, high: u16, out: &mut [u8]) {
    for (o, &v) in out.iter_mut().zip(src) {
        *o = (v >= low) as u8 | ((v >= high) as u8) << 1;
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
fn union(parent: &mut [u32], a: u32, b: u32) {
    let ra = find(parent, a);
    let rb = find(parent, b);
    if ra != rb {
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        parent[hi as usize] = lo;
    }
}

impl RunComponents {
    /// Empty buffers; they grow to the largest image seen.
    pub fn new() -> Self {
        Self::default()
    }

    /// Starts a new image: no runs yet.
    fn begin(&mut self, width: usize) {
        self.runs.clear();
        self.row_start.clear();
        self.label.clear();
        self.count = 0;
        let words = width.div_ceil(64);
        if self.bits.len() != words {
            self.bits.resize(words, 0);
        }
    }

    /// Scans the foreground (nonzero) runs of every row of `mask`.
    fn scan_mask(&mut self, mask: &Mask) {
        let w = mask.width() as usize;
        self.begin(w);
        for (y, row) in mask.as_raw().chunks_exact(w).enumerate() {
            self.row_start.push(self.runs.len() as u32);
            row_bits(row, &mut self.bits);
            let (runs, y) = (&mut self.runs, y as u32);
            bit_runs(&self.bits, w as u32, |start, end| {
                runs.push(Run { y, start, end })
            });
        }
        self.row_start.push(self.runs.len() as u32);
    }

    /// Scans the runs of pixels `>= low` of every row of `img` and flags in `strong` (one entry per
    /// run) those holding a pixel `>= high`. Thresholds are integers (`v >= t`) with
    /// `low <= high <= 65535`.
    pub(crate) fn scan_hysteresis(
        &mut self,
        img: &DiffImage,
        low: u16,
        high: u16,
        strong: &mut Vec<bool>,
    ) {
        let w = img.width() as usize;
        self.begin(w);
        strong.clear();
        let src = img.as_raw();
        if self.bytes.len() != src.len() {
            self.bytes.resize(src.len(), 0);
        }
        // Per pixel: bit 0 for `>= low`, bit 1 for `>= high`.
        crate::filter::for_row_bands(&mut self.bytes, 1, |i, band| {
            hysteresis_codes(&src[i..i + band.len()], low, high, band)
        });
        for (y, row) in self.bytes.chunks_exact(w).enumerate() {
            self.row_start.push(self.runs.len() as u32);
            row_bits(row, &mut self.bits);
            let (runs, y) = (&mut self.runs, y as u32);
            bit_runs(&self.bits, w as u32, |start, end| {
                runs.push(Run { y, start, end });
                strong.push(row[start as usize..end as usize].iter().any(|&c| c > 1));
            });
        }
        self.row_start.push(self.runs.len() as u32);
    }

    /// Joins touching runs of adjacent rows and numbers the components `1..=n` in raster order of
    /// their first pixel; returns `n`.
    pub(crate) fn connect(&mut self, connectivity: Connectivity) -> u32 {
        let eight = connectivity == Connectivity::Eight;
        let n = self.runs.len();
        self.label.clear();
        self.label.extend(0..n as u32);
        let runs = &self.runs;
        let parent = &mut self.label[..];
        for y in 1..self.row_start.len().saturating_sub(1) {
            let (p0, p1) = (self.row_start[y - 1] as usize, self.row_start[y] as usize);
            let c1 = self.row_start[y + 1] as usize;
            let (mut i, mut j) = (p1, p0);
            while i < c1 && j < p1 {
                let (a, b) = (runs[i], runs[j]);
                let touch = if eight {
                    b.start <= a.end && a.start <= b.end
                } else {
                    b.start < a.end && a.start < b.end
                };
                if touch {
                    union(parent, i as u32, j as u32);
                }
                if a.end < b.end {
                    i += 1;
                } else {
                    j += 1;
                }
            }
        }
        // parent[r] <= r: one increasing sweep gives every run its root's number, and roots (the
        // first run of each component) come in raster order.
        let mut next = 0u32;
        for r in 0..n {
            let p = parent[r] as usize;
            if p == r {
                next += 1;
                parent[r] = next;
            } else {
                parent[r] = parent[p];
            }
        }
        self.count = next;
        next
    }

    /// The runs found, in raster order.
    pub fn runs(&self) -> &[Run] {
        &self.runs
    }

    /// The component (`1..=n`) of each run, parallel to [`RunComponents::runs`].
    pub fn labels(&self) -> &[u32] {
        &self.label
    }

    /// Number of components of the last labelling.
    pub fn count(&self) -> u32 {
        self.count
    }

    /// Labels the components of `mask` (nonzero = foreground); returns their number.
    pub fn label_mask(&mut self, mask: &Mask, connectivity: Connectivity) -> u32 {
        self.scan_mask(mask);
        self.connect(connectivity)
    }
}

/// Labels the connected components of `mask` (nonzero = foreground) into `labels`: 0 for
/// background, `1..=n` for components numbered in raster order of their first pixel. Returns `n`.
/// `scratch` holds the runs (reused to avoid allocation).
pub fn label_components(
    mask: &Mask,
    labels: &mut LabelMap,
    connectivity: Connectivity,
    scratch: &mut RunComponents,
) -> Result<u32, FrameError> {
    check_same_size(mask.size(), labels.size())?;
    let n = scratch.label_mask(mask, connectivity);
    let w = mask.width() as usize;
    let lab = labels.as_raw_mut();
    lab.fill(0);
    for (r, &l) in scratch.runs.iter().zip(&scratch.label) {
        let i = r.y as usize * w;
        lab[i + r.start as usize..i + r.end as usize].fill(l);
    }
    Ok(n)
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
        for (r, &l) in self.comps.runs.iter().zip(&self.comps.label) {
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
            for (r, &l) in self.comps.runs.iter().zip(&self.comps.label) {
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
        for (r, &l) in self.comps.runs.iter().zip(&self.comps.label) {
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

    /// Turns `mask`, the mask given to the last [`Segmenter::segment`], into the mask of the kept
    /// objects: 1 where [`Segmenter::labels`] is nonzero, else 0. Only the runs found and the boxes
    /// of objects with filled holes are written.
    pub(crate) fn restrict_mask(&self, mask: &mut Mask) {
        let w = mask.width() as usize;
        let m = mask.as_raw_mut();
        for (r, &l) in self.comps.runs.iter().zip(&self.comps.label) {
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
        let mut p = RunComponents::new();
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
            let n = label_components(&m, &mut lab, conn, &mut RunComponents::new()).unwrap();
            let reference = flood(&m, conn);
            // Both number components in raster order of their first pixel, so equal partitions
            // give identical label maps.
            prop_assert_eq!(lab.as_raw(), &reference[..]);
            prop_assert_eq!(n, reference.iter().copied().max().unwrap_or(0));
        }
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

        #[test]
        fn bit_rows_and_runs_match_the_bytes(v in proptest::collection::vec(0u8..=3, 1..300)) {
            let mut bits = vec![0u64; v.len().div_ceil(64)];
            row_bits(&v, &mut bits);
            for (x, &b) in v.iter().enumerate() {
                prop_assert_eq!((bits[x / 64] >> (x % 64)) & 1 == 1, b != 0);
            }
            prop_assert!(v.len() % 64 == 0 || bits[v.len() / 64] >> (v.len() % 64) == 0);
            let mut runs = Vec::new();
            bit_runs(&bits, v.len() as u32, |s, e| runs.push((s as usize, e as usize)));
            let mut expect = Vec::new();
            let mut x = 0;
            while x < v.len() {
                if v[x] != 0 {
                    let s = x;
                    while x < v.len() && v[x] != 0 {
                        x += 1;
                    }
                    expect.push((s, x));
                } else {
                    x += 1;
                }
            }
            prop_assert_eq!(&runs, &expect);
        }
    }

    #[test]
    fn pack8_gathers_every_byte_pattern() {
        for p in 0u32..256 {
            let mut bytes = [0u8; 8];
            for (i, b) in bytes.iter_mut().enumerate() {
                if p >> i & 1 == 1 {
                    *b = [1, 2, 128, 255, 7, 64, 200, 3][i];
                }
            }
            assert_eq!(
                pack8(u64::from_le_bytes(bytes)),
                p as u64,
                "pattern {p:08b}"
            );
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
