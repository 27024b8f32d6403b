//! Dissimilarity of two objects under a transform (paper, eq. 3 under the mapping of eq. 4).
//!
//! The **smaller** object (by area) is mapped onto the **bigger** one: each of its pixels `(x, y)`,
//! taken relative to its own centroid, goes to `x' = kx * x + dx`, `y' = ky * y + dy` relative to the
//! bigger object's centroid, rounded to the nearest pixel. The dissimilarity is the root mean square,
//! over the smaller object's pixels, of the Euclidean RGB distance between the pixel and the bigger
//! object's pixel it lands on, divided by the largest possible RGB distance
//! ([`MAX_RGB_DISTANCE`] = 255·√3 ≈ 441.67), so it lies in `0..=1`.
//!
//! A pixel that lands outside the bigger object (outside its bounding box, or on a pixel of the box that
//! is not in its mask) has no colour to compare with; it costs
//! [`DissimilarityConfig::outside_cost`] (a normalised distance, 1.0 = the maximum by default), so a
//! transform cannot lower the score by pushing pixels off the target.
//!
//! [`PairProblem`] does all per-pair work once (sample coordinates and colours of the smaller object,
//! a colour lookup of the bigger one), so that [`PairProblem::evaluate`], called thousands of times by
//! the genetic algorithm, is a few passes over flat arrays that allocate nothing (the `kernel`
//! module; bit-identical to the plain loop over the samples).
//!
//! The squared distances are summed exactly, in integers: a colour pair's squared distance is an
//! integer of at most `3 * 255^2` = [`MAX_RGB_DISTANCE_SQ`], and `MAX_RGB_DISTANCE^2` is that same
//! integer, so the normalised mean square is `(sum of the integers / 195075 + outside pixels *
//! outside_cost^2) / samples`, computed once in `f64`. An exact sum does not depend on the order of
//! its additions, so the kernel may add in any order (in vector lanes) and still give exactly the
//! plain loop's result.

use crate::config::{ConfigError, check_range};
use crate::object::DetectedObject;
use crate::records::Transform;
use serde::{Deserialize, Serialize};

/// The largest Euclidean distance between two 8-bit RGB colours, `255 * sqrt(3)`; the normaliser of eq. 3.
pub const MAX_RGB_DISTANCE: f32 = 441.672_96;

/// The largest squared RGB distance, `3 * 255^2`, exactly `MAX_RGB_DISTANCE^2`.
pub const MAX_RGB_DISTANCE_SQ: u32 = 3 * 255 * 255;

/// Default cost of a pixel mapped outside the bigger object, as a normalised distance (0..=1).
///
/// roadwatch choice: the paper does not say what an unmatched pixel costs; 1.0 (the largest possible
/// colour distance) makes leaving the target always worse than any colour match.
pub const DEFAULT_OUTSIDE_COST: f32 = 1.0;

/// Default largest number of the smaller object's pixels compared per evaluation.
///
/// roadwatch choice: the GA evaluates the objective hundreds of times per pair; 256 evenly strided
/// pixels keep one evaluation near a microsecond while still covering the whole object (a vehicle at
/// 320x240 has a few hundred to a few thousand pixels). With 128 the GA finds the known
/// scale-and-shift of the unit test in `ga` about as often (69% of 1,000 seeds, 70% with 256)
/// and the scorecard is unchanged, but one count on highway changes with it (a car beside a box
/// truck, one blob, then counted in the H.264 copies and not in the JPEG frames), so the
/// encodings no longer count the same (tests/counts_highway.rs).
pub const DEFAULT_MAX_SAMPLES: u32 = 256;

/// Upper bound accepted for [`DissimilarityConfig::max_samples`].
pub const MAX_MAX_SAMPLES: u32 = 1 << 24;

/// Settings of the dissimilarity measure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DissimilarityConfig {
    /// Cost of a pixel mapped outside the bigger object's mask or box, as a normalised distance
    /// (0..=1; 1.0 = the largest colour distance).
    pub outside_cost: f32,
    /// Largest number of the smaller object's pixels compared (1..=2^24); bigger objects are
    /// subsampled with an even, deterministic stride over their pixels in raster order.
    pub max_samples: u32,
}

impl Default for DissimilarityConfig {
    fn default() -> Self {
        Self {
            outside_cost: DEFAULT_OUTSIDE_COST,
            max_samples: DEFAULT_MAX_SAMPLES,
        }
    }
}

impl DissimilarityConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "dissimilarity.outside_cost",
            self.outside_cost,
            0.0_f32,
            1.0_f32,
        )?;
        check_range(
            "dissimilarity.max_samples",
            self.max_samples,
            1,
            MAX_MAX_SAMPLES,
        )?;
        Ok(())
    }
}

/// One object pair prepared for repeated evaluation of eq. 3 under different transforms.
///
/// Built once per pair; [`evaluate`](Self::evaluate) then allocates nothing. The samples of the
/// smaller object are stored as structure of arrays (positions relative to its centroid, packed
/// colours) so that the passes over them vectorise.
#[derive(Debug, Clone, PartialEq)]
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub struct PairProblem {
    /// Sample x relative to the smaller object's centroid.
    xs: Vec<f32>,
    /// Sample y relative to the smaller object's centroid.
    ys: Vec<f32>,
    /// Sample colours, red, green, blue in bytes 0..3 ([`pack`] without the mask byte).
    colours: Vec<u32>,
    /// The bigger object's box with a one-pixel border, row-major, `(bw + 2) x (bh + 2)`, one `u32`
    /// a pixel: red, green, blue in bytes 0..3 ([`pack`]), byte 3 set for a mask pixel, the whole word
    /// 0 for a pixel off the mask or on the border. Mapped coordinates are clamped onto the border,
    /// so one lookup decides both "inside" and the colour.
    lut: Vec<u32>,
    /// Row stride of `lut`, `bw + 2`.
    stride: usize,
    /// Width of the bigger object's box, pixels.
    bw: f32,
    /// Height of the bigger object's box, pixels.
    bh: f32,
    /// Bigger object's centroid minus its box origin, plus 0.5 (for rounding).
    box_x: f32,
    /// Same for y.
    box_y: f32,
    /// `outside_cost` squared.
    outside_sq: f64,
    /// `outside_cost` itself (the result when there are no samples).
    outside_cost: f32,
    /// Whether the first object given to [`PairProblem::new`] is the one mapped (the smaller).
    first_is_smaller: bool,
}

impl PairProblem {
    /// Prepares the pair `(a, b)`.
    ///
    /// The object with the smaller `area_px` is mapped onto the other; on equal areas `a` is mapped
    /// onto `b`. [`first_is_smaller`](Self::first_is_smaller) tells which way round it went. Mask values
    /// other than 0 count as object pixels; if a mask and its patch differ in size, only their common
    /// top-left part is used.
    pub fn new(a: &DetectedObject, b: &DetectedObject, cfg: &DissimilarityConfig) -> Self {
        let mut p = Self::empty();
        p.prepare(a, b, cfg);
        p
    }

    /// A problem with no samples (evaluates to its `outside_cost`, here 1), to be filled by
    /// [`prepare`](Self::prepare).
    pub fn empty() -> Self {
        Self {
            xs: Vec::new(),
            ys: Vec::new(),
            colours: Vec::new(),
            lut: Vec::new(),
            stride: 1,
            bw: 0.0,
            bh: 0.0,
            box_x: 0.0,
            box_y: 0.0,
            outside_sq: 1.0,
            outside_cost: 1.0,
            first_is_smaller: true,
        }
    }

    /// Re-prepares this problem for the pair `(a, b)` exactly as [`new`](Self::new) would, reusing
    /// its buffers (no allocation once they are big enough).
    pub fn prepare(&mut self, a: &DetectedObject, b: &DetectedObject, cfg: &DissimilarityConfig) {
        let first_is_smaller = a.area_px <= b.area_px;
        let (small, big) = if first_is_smaller { (a, b) } else { (b, a) };

        // Samples of the smaller object: its mask pixels in raster order, evenly strided.
        let (sw, sh) = common_size(small);
        let count = (0..sh)
            .map(|y| {
                small.mask.row(y)[..sw as usize]
                    .iter()
                    .filter(|&&m| m != 0)
                    .count()
            })
            .sum::<usize>();
        let wanted = count.min(cfg.max_samples.max(1) as usize);
        let Self {
            xs,
            ys,
            colours,
            lut,
            ..
        } = self;
        xs.clear();
        ys.clear();
        colours.clear();
        // Sample j takes the pixel of rank floor(j * count / wanted): `next` is the next rank wanted.
        let mut rank = 0usize;
        let mut next = 0usize;
        let (cx, cy) = small.centroid;
        'rows: for y in 0..sh {
            let row = &small.mask.row(y)[..sw as usize];
            for (x, &m) in row.iter().enumerate() {
                if m == 0 {
                    continue;
                }
                if rank == next {
                    xs.push((small.bbox.x + x as u32) as f32 - cx);
                    ys.push((small.bbox.y + y) as f32 - cy);
                    colours.push(pack(small.patch.pixel(x as u32, y)) & 0xFF_FFFF);
                    if xs.len() == wanted {
                        break 'rows;
                    }
                    next = xs.len() * count / wanted;
                }
                rank += 1;
            }
        }

        // Lookup of the bigger object's box, with a border of "outside" pixels.
        let (bw, bh) = common_size(big);
        let stride = bw as usize + 2;
        lut.clear();
        lut.resize(stride * (bh as usize + 2), 0);
        for y in 0..bh {
            let row = &big.mask.row(y)[..bw as usize];
            let out = &mut lut[(y as usize + 1) * stride + 1..][..bw as usize];
            for (x, (&m, o)) in row.iter().zip(out.iter_mut()).enumerate() {
                if m != 0 {
                    *o = pack(big.patch.pixel(x as u32, y));
                }
            }
        }

        let outside_cost = cfg.outside_cost;
        self.stride = stride;
        self.bw = bw as f32;
        self.bh = bh as f32;
        self.box_x = big.centroid.0 - big.bbox.x as f32 + 0.5;
        self.box_y = big.centroid.1 - big.bbox.y as f32 + 0.5;
        self.outside_sq = f64::from(outside_cost) * f64::from(outside_cost);
        self.outside_cost = outside_cost;
        self.first_is_smaller = first_is_smaller;
    }

    /// Whether the first object given to [`new`](Self::new) is the one mapped by the transform
    /// (the smaller one); if not, the transform maps the second object onto the first.
    pub fn first_is_smaller(&self) -> bool {
        self.first_is_smaller
    }

    /// Number of the smaller object's pixels compared per evaluation.
    pub fn samples(&self) -> usize {
        self.xs.len()
    }

    /// The dissimilarity (eq. 3) of the pair under `t`, in `0..=1` (or up to `outside_cost`).
    ///
    /// With no samples (an empty smaller object) the result is `outside_cost`. The samples go
    /// through the passes of the `kernel` module (vectorised where they can be); their sums are
    /// exact (module documentation), so the result is bit-identical to the scalar loop's
    /// (property-tested), and so is every GA result.
    pub fn evaluate(&self, t: &Transform) -> f32 {
        let mut out = [0.0f32];
        self.evaluate_many(std::slice::from_ref(t), &mut out);
        out[0]
    }

    /// [`evaluate`](Self::evaluate) of every transform of `ts` into `out` (same length; extra
    /// entries of either are ignored), bit-identical to it; four transforms share each pass over
    /// the samples, which is faster than four calls.
    pub fn evaluate_many(&self, ts: &[Transform], out: &mut [f32]) {
        let n = self.xs.len();
        let len = ts.len().min(out.len());
        let (ts, out) = (&ts[..len], &mut out[..len]);
        if n == 0 {
            out.fill(self.outside_cost);
            return;
        }
        if kernel::usable(self) {
            let mut buffers = kernel::Buffers::new();
            for (t, o) in ts.chunks(kernel::LANES).zip(out.chunks_mut(kernel::LANES)) {
                let tallies = kernel::tallies(self, t, &mut buffers);
                for (o, tally) in o.iter_mut().zip(tallies) {
                    *o = self.dissimilarity_of(tally);
                }
            }
            return;
        }
        for (t, o) in ts.iter().zip(out.iter_mut()) {
            *o = self.dissimilarity_of(self.tally_scalar(t));
        }
    }

    /// Eq. 3 from a transform's [`Tally`]: the root of the mean normalised squared distance.
    #[inline]
    fn dissimilarity_of(&self, tally: Tally) -> f32 {
        let inside = tally.inside_sq as f64 / f64::from(MAX_RGB_DISTANCE_SQ);
        let outside = tally.outside as f64 * self.outside_sq;
        ((inside + outside) / self.xs.len() as f64).sqrt() as f32
    }

    /// Mapped lookup index of sample `i` under the transform's offsets and scales.
    #[inline(always)]
    fn index(&self, i: usize, kx: f32, ky: f32, ox: f32, oy: f32) -> usize {
        // Box coordinate + 0.5 (box_x holds the 0.5), clamped to [-1, w] so that anything off the
        // box lands on the border (max/min also turn NaN into -1); +1 makes it non-negative, so
        // truncation is floor: the rounded coordinate shifted onto the bordered lookup, 0..=w+1.
        let ix = ((kx * self.xs[i] + ox).max(-1.0).min(self.bw) + 1.0) as i32 as usize;
        let iy = ((ky * self.ys[i] + oy).max(-1.0).min(self.bh) + 1.0) as i32 as usize;
        iy * self.stride + ix
    }

    /// The [`Tally`] of every sample under `t`, one sample at a time.
    fn tally_scalar(&self, t: &Transform) -> Tally {
        let ox = self.box_x + t.dx;
        let oy = self.box_y + t.dy;
        let mut tally = Tally::default();
        for (i, &c) in self.colours.iter().enumerate() {
            let v = self.lut[self.index(i, t.kx, t.ky, ox, oy)];
            if v >> 24 != 0 {
                tally.inside_sq += u64::from(squared_distance(c, v));
            } else {
                tally.outside += 1;
            }
        }
        tally
    }
}

/// What one transform's samples add up to: the squared RGB distances of those landing on the bigger
/// object, summed exactly, and the number landing off it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Tally {
    inside_sq: u64,
    outside: u64,
}

/// The squared RGB distance of two packed colours (bytes 0..3; byte 3 ignored), at most
/// [`MAX_RGB_DISTANCE_SQ`].
#[inline(always)]
fn squared_distance(a: u32, b: u32) -> u32 {
    let d = |shift: u32| ((a >> shift) & 0xFF) as i32 - ((b >> shift) & 0xFF) as i32;
    let (r, g, b) = (d(0), d(8), d(16));
    (r * r + g * g + b * b) as u32
}

/// Dissimilarity of `a` and `b` under `t`: [`PairProblem::new`] then [`PairProblem::evaluate`].
/// Use a [`PairProblem`] directly to evaluate many transforms.
pub fn dissimilarity(
    a: &DetectedObject,
    b: &DetectedObject,
    t: &Transform,
    cfg: &DissimilarityConfig,
) -> f32 {
    PairProblem::new(a, b, cfg).evaluate(t)
}

/// Common size of an object's mask and patch.
fn common_size(o: &DetectedObject) -> (u32, u32) {
    (
        o.mask.width().min(o.patch.width()),
        o.mask.height().min(o.patch.height()),
    )
}

/// A mask pixel of the lookup: its colour in bytes 0..3, byte 3 set ("inside").
#[inline]
fn pack(c: [u8; 3]) -> u32 {
    u32::from_le_bytes([c[0], c[1], c[2], 1])
}

mod kernel;

#[cfg(test)]
pub(crate) mod tests;
