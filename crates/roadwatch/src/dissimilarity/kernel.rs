//! The fast path of [`PairProblem::evaluate_many`]: up to [`LANES`] transforms over chunks of
//! [`CHUNK`] samples, in three passes that each do one thing, so that the two that can vectorise
//! do (AVX2 through the crate's runtime dispatch, `simd_kernel!`; SSE2 otherwise):
//!
//! 1. the lookup index of every sample (the `f32` operations of [`PairProblem::index`], in the
//!    same order: `maxps`/`minps` are written as the selects they are, which is what `f32::max`
//!    and `f32::min` give for these operands, NaN included);
//! 2. the lookup itself, one `u32` load a sample (the only scalar pass);
//! 3. the tally: the integer squared distances of the samples that land on the object, and the
//!    count of those that do not, in `u32` lanes (a chunk's sum is below `2^25`).
//!
//! Indices are the scalar loop's and the sums are exact integers, so the result is bit-identical
//! to it (property-tested), and so is every GA result.

use super::{PairProblem, Tally, squared_distance};
use crate::par::simd_kernel;
use crate::records::Transform;

/// Samples per chunk: the size of the stack buffers of the passes.
const CHUNK: usize = 128;
/// Transforms evaluated together: their sums are independent chains of additions.
pub(super) const LANES: usize = 4;

/// Whether [`sums`] may be used: lookup indices must fit `i32` and the box sides be below
/// [`SMALL`] (always, for real frames; the scalar loop serves the others).
pub(super) fn usable(p: &PairProblem) -> bool {
    p.lut.len() <= i32::MAX as usize && p.bw < SMALL && p.bh < SMALL
}

/// Box sides below which [`floor_small`] is exact on every clamped coordinate (`2^22 - 1`).
const SMALL: f32 = 4_194_303.0;

/// The stack buffers of the passes.
pub(super) struct Buffers {
    index: [u32; CHUNK],
    found: [u32; CHUNK],
}

impl Buffers {
    /// Zeroed buffers (their contents never carry from one use to the next).
    pub(super) fn new() -> Self {
        Self {
            index: [0; CHUNK],
            found: [0; CHUNK],
        }
    }
}

/// [`PairProblem::tally_scalar`] of each transform of `ts` (at most [`LANES`]; the tallies of the
/// others are zero). Needs [`usable`].
pub(super) fn tallies(p: &PairProblem, ts: &[Transform], buffers: &mut Buffers) -> [Tally; LANES] {
    let ts = &ts[..ts.len().min(LANES)];
    let mut coeffs = [[0.0f32; 4]; LANES];
    for (c, t) in coeffs.iter_mut().zip(ts) {
        *c = [t.kx, t.ky, p.box_x + t.dx, p.box_y + t.dy];
    }
    let geometry = Geometry {
        bw: p.bw,
        bh: p.bh,
        stride: p.stride as i32,
    };
    let mut tallies = [Tally::default(); LANES];
    let chunks =
        p.xs.chunks(CHUNK)
            .zip(p.ys.chunks(CHUNK))
            .zip(p.colours.chunks(CHUNK));
    for ((xs, ys), colours) in chunks {
        let samples = Samples { xs, ys, colours };
        tally_chunk(
            &samples,
            &p.lut,
            &geometry,
            &coeffs[..ts.len()],
            buffers,
            &mut tallies,
        );
    }
    tallies
}

/// The bigger object's box as the passes need it.
struct Geometry {
    bw: f32,
    bh: f32,
    stride: i32,
}

/// One chunk of the smaller object's samples (all slices of the same length, at most [`CHUNK`]).
struct Samples<'a> {
    xs: &'a [f32],
    ys: &'a [f32],
    colours: &'a [u32],
}

/// `max(v, lo)` as `maxps` computes it (and `f32::max` for a NaN `v`): `lo` unless `v > lo`.
#[inline(always)]
fn at_least(v: f32, lo: f32) -> f32 {
    if v > lo { v } else { lo }
}

/// `min(v, hi)` as `minps` computes it (and `f32::min` for the non-NaN `v` it gets): `hi` unless
/// `v < hi`.
#[inline(always)]
fn at_most(v: f32, hi: f32) -> f32 {
    if v < hi { v } else { hi }
}

/// `2^23`: from it up to `2^24`, the `f32` are the integers.
const TWO_23: f32 = 8_388_608.0;

/// `v as i32` for `0 <= v < 2^22` (the clamped coordinates plus one, [`usable`]), in operations
/// that vectorise (a saturating `as i32` does not): `v + 2^23` is `v` rounded to the nearest
/// integer, plus `2^23`, exactly; one less if that rounded up; the integer is then the low bits.
#[inline(always)]
pub(super) fn floor_small(v: f32) -> i32 {
    let s = v + TWO_23;
    let s = if s - TWO_23 > v { s - 1.0 } else { s };
    s.to_bits().wrapping_sub(TWO_23.to_bits()) as i32
}

simd_kernel! {
    /// Adds to `tallies[j]` the chunk's samples under the transform of `coeffs[j]`
    /// (`[kx, ky, box_x + dx, box_y + dy]`).
    fn tally_chunk(
        s: &Samples,
        lut: &[u32],
        geo: &Geometry,
        coeffs: &[[f32; 4]],
        buf: &mut Buffers,
        tallies: &mut [Tally; LANES],
    ) {
        let n = s.xs.len().min(CHUNK);
        let (xs, ys, colours) = (&s.xs[..n], &s.ys[..n], &s.colours[..n]);
        let Buffers { index, found } = buf;
        let (index, found) = (&mut index[..n], &mut found[..n]);
        let (bw, bh, stride) = (geo.bw, geo.bh, geo.stride);
        let Some(last) = lut.len().checked_sub(1) else {
            return;
        };
        for (&[kx, ky, ox, oy], tally) in coeffs.iter().zip(tallies.iter_mut()) {
            // 1. Indices: PairProblem::index, operation for operation.
            for ((i, &x), &y) in index.iter_mut().zip(xs).zip(ys) {
                let ix = floor_small(at_most(at_least(kx * x + ox, -1.0), bw) + 1.0);
                let iy = floor_small(at_most(at_least(ky * y + oy, -1.0), bh) + 1.0);
                *i = iy.wrapping_mul(stride).wrapping_add(ix) as u32;
            }
            // 2. Lookups. The coordinates were clamped onto the bordered box, so every index is
            // at most `last` already; saying so lets the loads go unchecked.
            for (f, &i) in found.iter_mut().zip(index.iter()) {
                *f = lut[(i as usize).min(last)];
            }
            // 3. The tally: a lookup word's byte 3 is 1 on the object, 0 off it.
            let mut inside_sq = 0u32;
            let mut inside = 0u32;
            for (&v, &c) in found.iter().zip(colours) {
                let on = v >> 24;
                inside_sq += squared_distance(c, v) * on;
                inside += on;
            }
            tally.inside_sq += u64::from(inside_sq);
            tally.outside += (n as u32 - inside) as u64;
        }
    }
}
