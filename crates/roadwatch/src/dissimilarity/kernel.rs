//! The fast path of [`PairProblem::evaluate_many`]: up to [`LANES`] transforms over chunks of
//! [`CHUNK`] samples, in four passes that each do one thing, so that the three that can vectorise
//! do (AVX2 through the crate's runtime dispatch, `simd_kernel!`; SSE2 otherwise):
//!
//! 1. the lookup index of every sample (the `f32` operations of [`PairProblem::index`], in the
//!    same order: `maxps`/`minps` are written as the selects they are, which is what `f32::max`
//!    and `f32::min` give for these operands, NaN included);
//! 2. the lookup itself, one `u32` load a sample (the only scalar pass);
//! 3. the per-sample term, the same `f32` operations as [`PairProblem::sum_scalar`] (the
//!    looked-up bytes normalised by the same division as the samples', `divps` being exact);
//! 4. the sums: each transform's terms added one by one in sample order (exactly as the scalar
//!    loop does), the [`LANES`] transforms' additions interleaved as independent chains.
//!
//! Every term and every addition is the scalar loop's, so the result is bit-identical to it
//! (property-tested), and so is every GA result.

use super::{PairProblem, unpack};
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
    terms: [[f32; CHUNK]; LANES],
}

impl Buffers {
    /// Zeroed buffers (their contents never carry from one use to the next).
    pub(super) fn new() -> Self {
        Self {
            index: [0; CHUNK],
            found: [0; CHUNK],
            terms: [[0.0; CHUNK]; LANES],
        }
    }
}

/// [`PairProblem::sum_scalar`] from sample 0 of each transform of `ts` (at most [`LANES`]; the
/// sums of the others are unspecified). Needs [`usable`].
pub(super) fn sums(p: &PairProblem, ts: &[Transform], buffers: &mut Buffers) -> [f32; LANES] {
    let ts = &ts[..ts.len().min(LANES)];
    let mut coeffs = [[0.0f32; 4]; LANES];
    for (c, t) in coeffs.iter_mut().zip(ts) {
        *c = [t.kx, t.ky, p.box_x + t.dx, p.box_y + t.dy];
    }
    let geometry = Geometry {
        bw: p.bw,
        bh: p.bh,
        stride: p.stride as i32,
        outside_sq: p.outside_sq,
    };
    let mut sums = [0.0f32; LANES];
    let [c0, c1, c2] = &p.cs;
    let chunks =
        p.xs.chunks(CHUNK)
            .zip(p.ys.chunks(CHUNK))
            .zip(c0.chunks(CHUNK).zip(c1.chunks(CHUNK)).zip(c2.chunks(CHUNK)));
    for ((xs, ys), ((r, g), b)) in chunks {
        let samples = Samples { xs, ys, r, g, b };
        sum_chunk(
            &samples,
            &p.lut,
            &geometry,
            &coeffs[..ts.len()],
            buffers,
            &mut sums,
        );
    }
    sums
}

/// The bigger object's box as the passes need it.
struct Geometry {
    bw: f32,
    bh: f32,
    stride: i32,
    outside_sq: f32,
}

/// One chunk of the smaller object's samples (all slices of the same length, at most [`CHUNK`]).
struct Samples<'a> {
    xs: &'a [f32],
    ys: &'a [f32],
    r: &'a [f32],
    g: &'a [f32],
    b: &'a [f32],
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
    /// Adds to `sums[j]` the terms of the chunk's samples under the transform of `coeffs[j]`
    /// (`[kx, ky, box_x + dx, box_y + dy]`), in sample order.
    fn sum_chunk(
        s: &Samples,
        lut: &[u32],
        geo: &Geometry,
        coeffs: &[[f32; 4]],
        buf: &mut Buffers,
        sums: &mut [f32; LANES],
    ) {
        let n = s.xs.len().min(CHUNK);
        let (xs, ys) = (&s.xs[..n], &s.ys[..n]);
        let (r, g, b) = (&s.r[..n], &s.g[..n], &s.b[..n]);
        let Buffers { index, found, terms } = buf;
        let (index, found) = (&mut index[..n], &mut found[..n]);
        let (bw, bh, stride, outside_sq) = (geo.bw, geo.bh, geo.stride, geo.outside_sq);
        let Some(last) = lut.len().checked_sub(1) else {
            return;
        };
        for (&[kx, ky, ox, oy], terms) in coeffs.iter().zip(terms.iter_mut()) {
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
            // 3. Terms: PairProblem::sum_scalar, operation for operation.
            let terms = &mut terms[..n];
            let colours = r.iter().zip(g).zip(b);
            for ((t, &v), ((&r, &g), &b)) in terms.iter_mut().zip(found.iter()).zip(colours) {
                let f = unpack(v);
                let d0 = r - f[0];
                let d1 = g - f[1];
                let d2 = b - f[2];
                let d = d0 * d0 + d1 * d1 + d2 * d2;
                *t = if v >> 24 != 0 { d } else { outside_sq };
            }
        }
        // 4. Sums in sample order; the chains of unused lanes add stale terms, never read.
        let [s0, s1, s2, s3] = sums;
        let [t0, t1, t2, t3] = terms;
        let lanes = t0[..n].iter().zip(&t1[..n]).zip(t2[..n].iter().zip(&t3[..n]));
        for ((a, b), (c, d)) in lanes {
            *s0 += a;
            *s1 += b;
            *s2 += c;
            *s3 += d;
        }
    }
}
