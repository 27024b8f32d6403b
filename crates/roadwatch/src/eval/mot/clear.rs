//! CLEAR-MOT (Bernardin and Stiefelhagen, 2008): matches, misses, false positives, identity
//! switches, fragmentations and MT/PT/ML (definitions in [`crate::eval::mot`]'s module
//! documentation).

use super::{Sequence, overlaps_enough};
use crate::matching::min_cost_assignment;
use std::collections::{BTreeMap, HashMap};

/// Fraction of its frames a ground-truth id must be matched in to count as mostly tracked
/// (MOTChallenge / py-motmetrics: 80%).
pub const MOSTLY_TRACKED_RATIO: f64 = 0.8;

/// A ground-truth id matched in fewer than this fraction of its frames is mostly lost
/// (MOTChallenge / py-motmetrics: 20%).
pub const MOSTLY_LOST_RATIO: f64 = 0.2;

/// Per ground-truth id bookkeeping for MT/PT/ML and fragmentations.
#[derive(Default)]
struct GtTrack {
    frames: u64,
    tracked: u64,
    ever_tracked: bool,
    in_gap: bool,
    fragmentations: u64,
}

/// The CLEAR-MOT counts of one sequence.
pub(super) struct ClearCounts {
    /// Scored ground-truth boxes.
    pub(super) gt_boxes: u64,
    /// Predicted boxes.
    pub(super) pred_boxes: u64,
    /// Matched pairs, identity switches included.
    pub(super) matches: u64,
    /// Ground-truth boxes left unmatched.
    pub(super) misses: u64,
    /// Predicted boxes left unmatched.
    pub(super) false_positives: u64,
    /// Identity switches.
    pub(super) id_switches: u64,
    /// Fragmentations.
    pub(super) fragmentations: u64,
    /// Mostly tracked ground-truth ids.
    pub(super) mostly_tracked: u64,
    /// Partially tracked ground-truth ids.
    pub(super) partially_tracked: u64,
    /// Mostly lost ground-truth ids.
    pub(super) mostly_lost: u64,
    /// Summed IoU of the matches.
    pub(super) iou_sum: f64,
}

/// Matches the boxes frame by frame (kept correspondences, then an optimal assignment) and counts
/// the CLEAR-MOT events; a pair needs [`overlaps_enough`] at `iou_threshold`.
pub(super) fn clear_mot(seq: &Sequence, iou_threshold: f64) -> ClearCounts {
    let ok = |v: f64| overlaps_enough(v, iou_threshold);

    let mut last_pred_of_gt: HashMap<u64, u64> = HashMap::new();
    let mut last_gt_of_pred: HashMap<u64, u64> = HashMap::new();
    let mut tracks: BTreeMap<u64, GtTrack> = BTreeMap::new();

    let (mut gt_boxes, mut pred_boxes, mut matches, mut id_switches) = (0u64, 0u64, 0u64, 0u64);
    let mut iou_sum = 0.0_f64;
    let mut iou = Vec::new();
    let mut cost = Vec::new();

    for frame in &seq.frames {
        let (g, p) = seq.boxes(frame);
        gt_boxes += g.len() as u64;
        pred_boxes += p.len() as u64;
        iou.clear();
        for gb in g {
            for pb in p {
                iou.push(gb.iou(pb));
            }
        }
        let np = p.len();

        // 1. Keep live correspondences that still overlap enough.
        let mut gt_match: Vec<Option<usize>> = vec![None; g.len()];
        let mut pred_used = vec![false; np];
        for (gi, gb) in g.iter().enumerate() {
            let Some(&pid) = last_pred_of_gt.get(&gb.id) else {
                continue;
            };
            if last_gt_of_pred.get(&pid) != Some(&gb.id) {
                continue;
            }
            // Ids are unique and sorted within the frame.
            if let Ok(pj) = p.binary_search_by_key(&pid, |b| b.id) {
                if !pred_used[pj] && ok(iou[gi * np + pj]) {
                    gt_match[gi] = Some(pj);
                    pred_used[pj] = true;
                }
            }
        }

        // 2. Optimal assignment of the rest on 1 - IoU, pairs below the threshold forbidden.
        let free_g: Vec<usize> = (0..g.len()).filter(|&gi| gt_match[gi].is_none()).collect();
        let free_p: Vec<usize> = (0..np).filter(|&pj| !pred_used[pj]).collect();
        if !free_g.is_empty() && !free_p.is_empty() {
            cost.clear();
            for &gi in &free_g {
                for &pj in &free_p {
                    let v = iou[gi * np + pj];
                    cost.push(if ok(v) { 1.0 - v } else { f64::INFINITY });
                }
            }
            let assigned = min_cost_assignment(&cost, free_g.len(), free_p.len());
            for (a, col) in assigned.into_iter().enumerate() {
                if let Some(b) = col {
                    let (gi, pj) = (free_g[a], free_p[b]);
                    if ok(iou[gi * np + pj]) {
                        gt_match[gi] = Some(pj);
                        pred_used[pj] = true;
                    }
                }
            }
        }

        // 3. Record matches, switches and per-track state.
        for (gi, gb) in g.iter().enumerate() {
            let track = tracks.entry(gb.id).or_default();
            track.frames += 1;
            match gt_match[gi] {
                Some(pj) => {
                    let pid = p[pj].id;
                    matches += 1;
                    iou_sum += iou[gi * np + pj];
                    if last_pred_of_gt.get(&gb.id).is_some_and(|&prev| prev != pid) {
                        id_switches += 1;
                    }
                    last_pred_of_gt.insert(gb.id, pid);
                    last_gt_of_pred.insert(pid, gb.id);
                    track.tracked += 1;
                    if track.in_gap {
                        track.fragmentations += 1;
                        track.in_gap = false;
                    }
                    track.ever_tracked = true;
                }
                None => {
                    if track.ever_tracked {
                        track.in_gap = true;
                    }
                }
            }
        }
    }

    let misses = gt_boxes - matches;
    let false_positives = pred_boxes - matches;
    let (mut mostly_tracked, mut partially_tracked, mut mostly_lost, mut fragmentations) =
        (0u64, 0u64, 0u64, 0u64);
    for t in tracks.values() {
        let r = t.tracked as f64 / t.frames as f64;
        if r >= MOSTLY_TRACKED_RATIO {
            mostly_tracked += 1;
        } else if r < MOSTLY_LOST_RATIO {
            mostly_lost += 1;
        } else {
            partially_tracked += 1;
        }
        fragmentations += t.fragmentations;
    }

    ClearCounts {
        gt_boxes,
        pred_boxes,
        matches,
        misses,
        false_positives,
        id_switches,
        fragmentations,
        mostly_tracked,
        partially_tracked,
        mostly_lost,
        iou_sum,
    }
}
