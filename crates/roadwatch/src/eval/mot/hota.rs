//! HOTA (Luiten et al., 2021), as TrackEval computes it ([`HotaMetrics`]).

use super::{MotBox, Sequence, ratio};
use crate::matching::min_cost_assignment;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};

/// HOTA (Luiten et al., 2021), as TrackEval computes it: each value is the mean over the
/// localisation thresholds `alpha = 0.05, 0.10, ..., 0.95` ([`HOTA_ALPHAS`]).
///
/// Per frame, boxes are paired by an optimal assignment maximising `A(g, p) * IoU(g, p)`, where
/// `A(g, p)` is the pair of ids' global alignment score (their summed frame-normalised IoU over
/// `n_g + n_p -` that sum); a pair counts at `alpha` when its IoU is `>= alpha`. Then
/// `DetA = TP / (TP + FN + FP)`, `AssA` is the mean over TPs of `TPA / (TPA + FNA + FPA)` for the
/// TP's pair of ids, `HOTA = sqrt(DetA * AssA)`, and `LocA` the mean IoU of the TPs (1 at an
/// `alpha` without TPs, as TrackEval has it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HotaMetrics {
    /// Higher order tracking accuracy, 0..=1.
    pub hota: f64,
    /// Detection accuracy, 0..=1.
    pub deta: f64,
    /// Association accuracy, 0..=1.
    pub assa: f64,
    /// Detection recall, 0..=1.
    pub detre: f64,
    /// Detection precision, 0..=1.
    pub detpr: f64,
    /// Association recall, 0..=1.
    pub assre: f64,
    /// Association precision, 0..=1.
    pub asspr: f64,
    /// Localisation accuracy, 0..=1.
    pub loca: f64,
    /// HOTA at each of [`HOTA_ALPHAS`].
    pub hota_per_alpha: Vec<f64>,
}

/// Number of localisation thresholds HOTA averages over.
pub const HOTA_ALPHA_COUNT: usize = 19;

/// The localisation thresholds of HOTA: `0.05, 0.10, ..., 0.95` (Luiten et al., 2021).
pub const HOTA_ALPHAS: [f64; HOTA_ALPHA_COUNT] = {
    let mut a = [0.0; HOTA_ALPHA_COUNT];
    let mut k = 0;
    while k < HOTA_ALPHA_COUNT {
        a[k] = (k + 1) as f64 * 0.05;
        k += 1;
    }
    a
};

/// HOTA of one sequence (see [`HotaMetrics`]).
pub(super) fn hota(seq: &Sequence) -> HotaMetrics {
    const N: usize = HOTA_ALPHA_COUNT;
    let (frames, gt_count, pred_count) = (&seq.frames, &seq.gt_count, &seq.pred_count);
    let boxes = |f: &u64| seq.boxes(f);
    let ious = |g: &[MotBox], p: &[MotBox]| -> Vec<f64> {
        g.iter().flat_map(|a| p.iter().map(|b| a.iou(b))).collect()
    };

    // Pass 1: global alignment scores from frame-normalised IoU.
    let mut potential: HashMap<(u64, u64), f64> = HashMap::new();
    for f in frames {
        let (g, p) = boxes(f);
        let np = p.len();
        let sim = ious(g, p);
        let row_sum: Vec<f64> = (0..g.len())
            .map(|i| sim[i * np..(i + 1) * np].iter().sum())
            .collect();
        let col_sum: Vec<f64> = (0..np)
            .map(|j| (0..g.len()).map(|i| sim[i * np + j]).sum())
            .collect();
        for (i, gb) in g.iter().enumerate() {
            for (j, pb) in p.iter().enumerate() {
                let s = sim[i * np + j];
                let denom = row_sum[i] + col_sum[j] - s;
                if s > 0.0 && denom > f64::EPSILON {
                    *potential.entry((gb.id, pb.id)).or_default() += s / denom;
                }
            }
        }
    }
    let count = |m: &BTreeMap<u64, u64>, id: u64| m.get(&id).copied().unwrap_or(0) as f64;
    let alignment = |g: u64, p: u64| match potential.get(&(g, p)) {
        Some(&v) => v / (count(gt_count, g) + count(pred_count, p) - v),
        None => 0.0,
    };

    // Pass 2: per frame assignment on alignment * IoU, scored at every alpha.
    let mut tp = [0u64; N];
    let mut fn_ = [0u64; N];
    let mut fp = [0u64; N];
    let mut loc = [0.0f64; N];
    let mut pair_matches: HashMap<(u64, u64), [u64; N]> = HashMap::new();
    let mut cost = Vec::new();
    for f in frames {
        let (g, p) = boxes(f);
        let np = p.len();
        let sim = ious(g, p);
        let mut assigned = Vec::new();
        if !g.is_empty() && np > 0 {
            cost.clear();
            for (i, gb) in g.iter().enumerate() {
                for (j, pb) in p.iter().enumerate() {
                    cost.push(-(alignment(gb.id, pb.id) * sim[i * np + j]));
                }
            }
            assigned = min_cost_assignment(&cost, g.len(), np);
        }
        for a in 0..N {
            let alpha = HOTA_ALPHAS[a] - f64::EPSILON;
            let mut matched = 0u64;
            for (i, j) in assigned.iter().enumerate() {
                if let Some(j) = *j {
                    let s = sim[i * np + j];
                    if s >= alpha {
                        matched += 1;
                        loc[a] += s;
                        pair_matches.entry((g[i].id, p[j].id)).or_insert([0; N])[a] += 1;
                    }
                }
            }
            tp[a] += matched;
            fn_[a] += g.len() as u64 - matched;
            fp[a] += np as u64 - matched;
        }
    }

    // Association scores and final fields.
    let mut assa = [0.0f64; N];
    let mut assre = [0.0f64; N];
    let mut asspr = [0.0f64; N];
    for (&(gid, pid), m) in &pair_matches {
        let (ng, np) = (count(gt_count, gid), count(pred_count, pid));
        for a in 0..N {
            let c = m[a] as f64;
            assa[a] += c * c / (ng + np - c).max(1.0);
            assre[a] += c * c / ng.max(1.0);
            asspr[a] += c * c / np.max(1.0);
        }
    }
    let mut per_alpha = Vec::with_capacity(N);
    let (mut h, mut de, mut asa, mut dre, mut dpr, mut are, mut apr, mut la) =
        (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for a in 0..N {
        let t = tp[a] as f64;
        let assa_a = ratio(assa[a], t);
        let deta_a = ratio(t, t + fn_[a] as f64 + fp[a] as f64);
        let hota_a = (deta_a * assa_a).sqrt();
        per_alpha.push(hota_a);
        h += hota_a;
        de += deta_a;
        asa += assa_a;
        dre += ratio(t, t + fn_[a] as f64);
        dpr += ratio(t, t + fp[a] as f64);
        are += ratio(assre[a], t);
        apr += ratio(asspr[a], t);
        la += loc[a].max(1e-10) / t.max(1e-10);
    }
    let n = N as f64;
    HotaMetrics {
        hota: h / n,
        deta: de / n,
        assa: asa / n,
        detre: dre / n,
        detpr: dpr / n,
        assre: are / n,
        asspr: apr / n,
        loca: la / n,
        hota_per_alpha: per_alpha,
    }
}
