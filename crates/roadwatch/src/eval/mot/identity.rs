//! Identity metrics (Ristani et al., 2016): IDTP, IDFP, IDFN and IDP, IDR, IDF1 from one global
//! assignment of ground-truth ids to predicted ids (definitions in [`crate::eval::mot`]'s module
//! documentation).

use super::{Sequence, overlaps_enough, ratio};
use crate::matching::min_cost_assignment;
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// The identity metrics of one sequence.
pub(super) struct Identity {
    /// Identity true positives.
    pub(super) idtp: u64,
    /// Identity false positives.
    pub(super) idfp: u64,
    /// Identity false negatives.
    pub(super) idfn: u64,
    /// `IDTP / (IDTP + IDFP)`.
    pub(super) idp: f64,
    /// `IDTP / (IDTP + IDFN)`.
    pub(super) idr: f64,
    /// `2 IDTP / (2 IDTP + IDFP + IDFN)`.
    pub(super) idf1: f64,
}

/// Counts, for every pair of ids, the frames where their boxes overlap enough at
/// `iou_threshold`, then assigns ids globally ([`identity_true_positives`]).
pub(super) fn identity(seq: &Sequence, iou_threshold: f64) -> Identity {
    // Identity overlaps for IDF1: every pair at or above the threshold.
    let mut overlaps: HashMap<(u64, u64), u64> = HashMap::new();
    for frame in &seq.frames {
        let (g, p) = seq.boxes(frame);
        for gb in g {
            for pb in p {
                if overlaps_enough(gb.iou(pb), iou_threshold) {
                    *overlaps.entry((gb.id, pb.id)).or_default() += 1;
                }
            }
        }
    }
    let gt_boxes: u64 = seq.gt_count.values().sum();
    let pred_boxes: u64 = seq.pred_count.values().sum();
    let idtp = identity_true_positives(&seq.gt_count, &seq.pred_count, &overlaps);
    let idfn = gt_boxes - idtp;
    let idfp = pred_boxes - idtp;
    Identity {
        idtp,
        idfp,
        idfn,
        idp: ratio(idtp as f64, (idtp + idfp) as f64),
        idr: ratio(idtp as f64, (idtp + idfn) as f64),
        idf1: ratio(2.0 * idtp as f64, (2 * idtp + idfp + idfn) as f64),
    }
}

/// Largest total overlap count over one-to-one assignments of ground-truth ids to predicted ids.
/// Ids without any overlap cannot add to it and are left out of the assignment matrix.
fn identity_true_positives(
    gt_count: &BTreeMap<u64, u64>,
    pred_count: &BTreeMap<u64, u64>,
    overlaps: &HashMap<(u64, u64), u64>,
) -> u64 {
    let gt_ids: Vec<u64> = overlaps
        .keys()
        .map(|k| k.0)
        .filter(|g| gt_count.contains_key(g))
        .collect::<BTreeSet<u64>>()
        .into_iter()
        .collect();
    let pred_ids: Vec<u64> = overlaps
        .keys()
        .map(|k| k.1)
        .filter(|p| pred_count.contains_key(p))
        .collect::<BTreeSet<u64>>()
        .into_iter()
        .collect();
    if gt_ids.is_empty() {
        return 0;
    }
    let (r, c) = (gt_ids.len(), pred_ids.len());
    let mut cost = Vec::with_capacity(r * c);
    for g in &gt_ids {
        for p in &pred_ids {
            cost.push(-(overlaps.get(&(*g, *p)).copied().unwrap_or(0) as f64));
        }
    }
    let assigned = min_cost_assignment(&cost, r, c);
    assigned
        .iter()
        .enumerate()
        .filter_map(|(i, j)| {
            j.map(|j| {
                overlaps
                    .get(&(gt_ids[i], pred_ids[j]))
                    .copied()
                    .unwrap_or(0)
            })
        })
        .sum()
}
