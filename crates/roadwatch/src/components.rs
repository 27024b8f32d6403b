//! Run-length connected components (after Rosenfeld and Pfaltz's two passes): rows are scanned
//! into runs of foreground pixels through 64-pixel bit words, touching runs of adjacent rows are
//! joined by union-find, and components are numbered in raster order of their first pixel; no
//! recursion, no per-pixel allocation. Used by the segmentation (`segment`) and by the
//! hysteresis threshold (`threshold`).

use crate::frame::{DiffImage, FrameError, LabelMap, Mask, check_same_size};
use crate::par::simd_kernel;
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

simd_kernel! {
    /// `out[i] = (v >= low) + 2 * (v >= high)` for `v = src[i]`.
    fn hysteresis_codes(src: &[u16], low: u16, high: u16, out: &mut [u8]) {
        for (o, &v) in out.iter_mut().zip(src) {
            *o = (v >= low) as u8 | ((v >= high) as u8) << 1;
        }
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
        crate::par::for_row_bands(&mut self.bytes, 1, |i, band| {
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    pub(crate) fn mask(w: u32, h: u32, v: &[u8]) -> Mask {
        Mask::from_raw(w, h, v.to_vec()).unwrap()
    }

    /// Flood fill with an explicit stack: the reference labelling.
    pub(crate) fn flood(m: &Mask, conn: Connectivity) -> Vec<u32> {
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

    proptest! {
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
}
