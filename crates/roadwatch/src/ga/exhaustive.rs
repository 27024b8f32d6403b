//! The exhaustive solver: scores all `2^20` chromosomes with the GA's objective, to measure how close
//! the GA gets to the optimum.

use super::Solution;
use super::chromosome::{
    CHROMOSOME_COUNT, Calibration, Chromosome, SCALE_CODE_MAX, SHIFT_CODE_MAX,
};
use crate::dissimilarity::PairProblem;
use crate::records::Transform;
use rayon::prelude::*;

/// Scores every chromosome under `cal` and returns the best (lowest dissimilarity; ties go to the
/// chromosome with the lowest bits, so the result does not depend on the thread count).
/// `evaluations` is always `2^20`. Runs on the rayon thread pool.
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub fn exhaustive(problem: &PairProblem, cal: &Calibration) -> Solution {
    let scales: Vec<f32> = (0..=SCALE_CODE_MAX).map(|c| cal.scale(c)).collect();
    let shifts: Vec<f32> = (0..=SHIFT_CODE_MAX).map(|c| cal.shift(c)).collect();
    // One task per (ky, kx) scale pair; each scans the 256 shift pairs.
    let (score, bits) = (0..CHROMOSOME_COUNT >> 8)
        .into_par_iter()
        .map(|high| {
            let mut best = (f32::INFINITY, u32::MAX);
            for low in 0..256u32 {
                let c = Chromosome::from_bits(high << 8 | low);
                let t = Transform {
                    kx: scales[c.kx_code() as usize],
                    ky: scales[c.ky_code() as usize],
                    dx: shifts[c.dx_code() as usize],
                    dy: shifts[c.dy_code() as usize],
                };
                let d = problem.evaluate(&t);
                if d < best.0 {
                    best = (d, c.bits());
                }
            }
            best
        })
        .reduce(|| (f32::INFINITY, u32::MAX), better);
    let chromosome = Chromosome::from_bits(bits);
    Solution {
        chromosome,
        transform: chromosome.decode(cal),
        dissimilarity: score,
        evaluations: CHROMOSOME_COUNT,
    }
}

/// The better of two `(score, bits)` pairs: lower score, then lower bits.
fn better(a: (f32, u32), b: (f32, u32)) -> (f32, u32) {
    match a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)) {
        std::cmp::Ordering::Greater => b,
        _ => a,
    }
}
