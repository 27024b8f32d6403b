//! Multi-object tracking metrics: the MOTChallenge text format, CLEAR-MOT (MOTA, MOTP, identity
//! switches, fragmentations, MT/PT/ML) and the identity metrics IDP, IDR, IDF1.
//!
//! # Format
//! One box per line, comma separated: `frame,id,x,y,w,h,conf,-1,-1,-1` ([`parse_mot`],
//! [`format_mot`]). `frame` is 1-based as in MOTChallenge files, so a roadwatch frame index `i`
//! (0-based) is MOT frame `i + 1` ([`MotBox::from_record`] converts). `x, y` is the top-left corner
//! and `w, h` the size, in pixels. In ground truth a `conf` of 0 marks a box that is not scored
//! (MOTChallenge's `gt.txt` convention); [`evaluate`] drops such boxes. Columns after the seventh
//! are read past and ignored (MOT16/17 put a class and a visibility there).
//!
//! # CLEAR-MOT (Bernardin and Stiefelhagen, 2008)
//! Frame by frame, in increasing frame order, over the union of the frames of both inputs:
//! 1. a correspondence `(g, p)` made earlier is kept when both ids are present and their boxes
//!    still overlap with IoU `>= iou_threshold`. A correspondence is the last match of `g` and the
//!    last match of `p` at the same time (if `p` was since matched to another ground-truth id, or
//!    `g` to another prediction, it is gone);
//! 2. the remaining boxes are paired by an optimal assignment (Hungarian method,
//!    [`crate::matching::min_cost_assignment`]) on
//!    cost `1 - IoU`, pairs below the threshold being forbidden: the largest number of pairs, and
//!    among those the largest total IoU;
//! 3. a match of `g` to `p` is an identity switch when the last prediction `g` was matched to (in
//!    any earlier frame) is not `p`.
//!
//! Unmatched ground-truth boxes are misses (FN), unmatched predictions false positives (FP);
//! `MOTA = 1 - (FN + FP + IDSW) / GT`. `MOTP` is the mean IoU of the matches (TrackEval's
//! convention, higher is better; py-motmetrics reports the mean distance `1 - IoU` instead).
//! A fragmentation is an interruption of a ground-truth trajectory: counted over the frames in which
//! the id is annotated, each run of untracked frames with tracked frames before and after it counts
//! once. A ground-truth id is mostly tracked (MT) when matched in at least 80% of its frames, mostly
//! lost (ML) when matched in less than 20%, partially tracked (PT) otherwise.
//!
//! # Identity metrics (Ristani et al., 2016)
//! Each ground-truth id is assigned to at most one predicted id and vice versa, globally, so that the
//! number of identity true positives IDTP (frames where the assigned pair's boxes overlap with IoU
//! `>= iou_threshold`) is largest. `IDFN = GT - IDTP`, `IDFP = predictions - IDTP`,
//! `IDP = IDTP / (IDTP + IDFP)`, `IDR = IDTP / (IDTP + IDFN)`, `IDF1 = 2 IDTP / (2 IDTP + IDFP + IDFN)`.
//!
//! Ratios whose denominator is 0 divide by 1 instead (TrackEval's convention), so every value is
//! finite: with no ground truth and no predictions MOTA is 1 and IDF1 is 0.
//!
//! # Agreement with reference implementations
//! On random sequences the CLEAR-MOT fields and IDF1 equal py-motmetrics' (which counts identity
//! switches apart from `num_matches`, where [`MotMetrics::matches`] includes them, and reports MOTP
//! as `1 - IoU`), and IDF1 and HOTA ([`HotaMetrics`]) equal TrackEval's. TrackEval's CLEAR differs
//! in details: it only prefers previous-frame matches in the assignment instead of keeping them,
//! counts MT as strictly above 80%, and counts a fragmentation per restart of tracking after
//! any untracked frame (including frames where the id is absent).
//!
//! # Layout
//! [`format`](mod@format) reads and writes the MOTChallenge text, `clear` counts CLEAR-MOT,
//! `identity` the identity metrics and `hota` HOTA; [`evaluate`] runs all three on one sequence.

mod clear;
pub mod format;
mod hota;
mod identity;

pub use crate::matching::min_cost_assignment;
pub use clear::{MOSTLY_LOST_RATIO, MOSTLY_TRACKED_RATIO};
pub use format::{MotBox, MotParseError, format_mot, parse_mot};
pub use hota::{HOTA_ALPHA_COUNT, HOTA_ALPHAS, HotaMetrics};

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

/// Default IoU a matched pair of boxes must reach (unitless, 0..=1; MOTChallenge's standard).
pub const DEFAULT_IOU_THRESHOLD: f64 = 0.5;

/// CLEAR-MOT and identity metrics of one sequence (definitions in the [module docs](self)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotMetrics {
    /// IoU threshold used.
    pub iou_threshold: f64,
    /// Frames in the union of ground-truth and predicted frames.
    pub frames: u64,
    /// Scored ground-truth boxes (GT).
    pub gt_boxes: u64,
    /// Ground-truth boxes ignored because their `conf` is 0.
    pub ignored_gt_boxes: u64,
    /// Predicted boxes.
    pub pred_boxes: u64,
    /// Distinct scored ground-truth ids.
    pub gt_ids: u64,
    /// Distinct predicted ids.
    pub pred_ids: u64,
    /// Matched pairs (true positives, identity switches included).
    pub matches: u64,
    /// Ground-truth boxes left unmatched (FN).
    pub misses: u64,
    /// Predicted boxes left unmatched (FP).
    pub false_positives: u64,
    /// Identity switches (IDSW).
    pub id_switches: u64,
    /// Fragmentations (FM).
    pub fragmentations: u64,
    /// Ground-truth ids matched in at least 80% of their frames.
    pub mostly_tracked: u64,
    /// Ground-truth ids neither mostly tracked nor mostly lost.
    pub partially_tracked: u64,
    /// Ground-truth ids matched in less than 20% of their frames.
    pub mostly_lost: u64,
    /// `1 - (FN + FP + IDSW) / GT`; at most 1, can be negative.
    pub mota: f64,
    /// Mean IoU of the matches, 0..=1 (higher is better).
    pub motp: f64,
    /// `matches / GT`.
    pub recall: f64,
    /// `matches / predictions`.
    pub precision: f64,
    /// Identity true positives.
    pub idtp: u64,
    /// Identity false positives.
    pub idfp: u64,
    /// Identity false negatives.
    pub idfn: u64,
    /// Identity precision `IDTP / (IDTP + IDFP)`.
    pub idp: f64,
    /// Identity recall `IDTP / (IDTP + IDFN)`.
    pub idr: f64,
    /// `2 IDTP / (2 IDTP + IDFP + IDFN)`.
    pub idf1: f64,
    /// HOTA and its parts (does not use `iou_threshold`).
    pub hota: HotaMetrics,
}

/// `num / den`, with a denominator of 0 taken as 1 (TrackEval's convention).
fn ratio(num: f64, den: f64) -> f64 {
    num / den.max(1.0)
}

/// Groups boxes by frame, sorted by id within a frame; a repeated `(frame, id)` keeps the first box.
fn by_frame<'a>(boxes: impl Iterator<Item = &'a MotBox>) -> BTreeMap<u64, Vec<MotBox>> {
    let mut map: BTreeMap<u64, Vec<MotBox>> = BTreeMap::new();
    for b in boxes {
        map.entry(b.frame).or_default().push(*b);
    }
    for v in map.values_mut() {
        v.sort_by_key(|b| b.id); // stable: the first of equal ids stays first
        v.dedup_by_key(|b| b.id);
    }
    map
}

/// Scores predicted tracks against ground truth (see the [module docs](self) for the definitions).
/// Ground-truth boxes with `conf == 0` are ignored (dropped before matching; a prediction on such a
/// box is a false positive, as no distractor classes are known here). A repeated `(frame, id)` (which [`parse_mot`]
/// rejects) keeps its first box. `iou_threshold` is usually [`DEFAULT_IOU_THRESHOLD`]; a pair
/// needs IoU `>= iou_threshold` and a non-empty overlap (so a threshold of 0 still never pairs
/// disjoint boxes).
///
/// ```
/// use roadwatch::eval::mot::{DEFAULT_IOU_THRESHOLD, evaluate, parse_mot};
///
/// // MOTChallenge text: frame, id, x, y, w, h[, conf]. One true vehicle over three frames.
/// let gt = parse_mot("1,7,10,10,20,20\n2,7,14,10,20,20\n3,7,18,10,20,20")?;
/// // Predicted: the same vehicle, its id switching from 1 to 2 in the last frame.
/// let pred = parse_mot("1,1,11,10,20,20\n2,1,15,10,20,20\n3,2,19,10,20,20")?;
/// let m = evaluate(&gt, &pred, DEFAULT_IOU_THRESHOLD);
/// assert_eq!((m.matches, m.misses, m.false_positives, m.id_switches), (3, 0, 0, 1));
/// assert!((m.mota - (1.0 - 1.0 / 3.0)).abs() < 1e-12);
/// assert!(m.idf1 < 1.0);
/// # Ok::<(), roadwatch::eval::mot::MotParseError>(())
/// ```
pub fn evaluate(gt: &[MotBox], pred: &[MotBox], iou_threshold: f64) -> MotMetrics {
    let ignored_gt_boxes = gt.iter().filter(|b| b.conf == 0.0).count() as u64;
    let seq = Sequence::new(
        by_frame(gt.iter().filter(|b| b.conf != 0.0)),
        by_frame(pred.iter()),
    );
    let c = clear::clear_mot(&seq, iou_threshold);
    let id = identity::identity(&seq, iou_threshold);
    MotMetrics {
        iou_threshold,
        frames: seq.frames.len() as u64,
        gt_boxes: c.gt_boxes,
        ignored_gt_boxes,
        pred_boxes: c.pred_boxes,
        gt_ids: seq.gt_count.len() as u64,
        pred_ids: seq.pred_count.len() as u64,
        matches: c.matches,
        misses: c.misses,
        false_positives: c.false_positives,
        id_switches: c.id_switches,
        fragmentations: c.fragmentations,
        mostly_tracked: c.mostly_tracked,
        partially_tracked: c.partially_tracked,
        mostly_lost: c.mostly_lost,
        mota: 1.0
            - ratio(
                (c.misses + c.false_positives + c.id_switches) as f64,
                c.gt_boxes as f64,
            ),
        motp: ratio(c.iou_sum, c.matches as f64),
        recall: ratio(c.matches as f64, c.gt_boxes as f64),
        precision: ratio(c.matches as f64, c.pred_boxes as f64),
        idtp: id.idtp,
        idfp: id.idfp,
        idfn: id.idfn,
        idp: id.idp,
        idr: id.idr,
        idf1: id.idf1,
        hota: hota::hota(&seq),
    }
}

/// Both inputs of [`evaluate`] grouped by [`by_frame`], with the box count of every id.
struct Sequence {
    /// Scored ground-truth boxes by frame.
    gt: BTreeMap<u64, Vec<MotBox>>,
    /// Predicted boxes by frame.
    pred: BTreeMap<u64, Vec<MotBox>>,
    /// The union of the frames of both, increasing.
    frames: Vec<u64>,
    /// Scored boxes of each ground-truth id.
    gt_count: BTreeMap<u64, u64>,
    /// Boxes of each predicted id.
    pred_count: BTreeMap<u64, u64>,
    /// Returned for a frame one input has no box in.
    empty: Vec<MotBox>,
}

impl Sequence {
    fn new(gt: BTreeMap<u64, Vec<MotBox>>, pred: BTreeMap<u64, Vec<MotBox>>) -> Self {
        let mut frames: Vec<u64> = gt.keys().chain(pred.keys()).copied().collect();
        frames.sort_unstable();
        frames.dedup();
        let count = |m: &BTreeMap<u64, Vec<MotBox>>| {
            let mut c: BTreeMap<u64, u64> = BTreeMap::new();
            for b in m.values().flatten() {
                *c.entry(b.id).or_default() += 1;
            }
            c
        };
        Self {
            gt_count: count(&gt),
            pred_count: count(&pred),
            gt,
            pred,
            frames,
            empty: Vec::new(),
        }
    }

    /// The ground-truth and predicted boxes of `frame`, each sorted by id.
    fn boxes(&self, frame: &u64) -> (&[MotBox], &[MotBox]) {
        (
            self.gt.get(frame).unwrap_or(&self.empty),
            self.pred.get(frame).unwrap_or(&self.empty),
        )
    }
}

/// Whether a pair of boxes with this IoU may be matched at `threshold`: IoU `>= threshold` and a
/// non-empty overlap.
fn overlaps_enough(iou: f64, threshold: f64) -> bool {
    iou >= threshold && iou > 0.0
}

impl MotMetrics {
    /// A plain-text table of the metrics, one per line, for the command line.
    pub fn to_table(&self) -> String {
        let pct = |v: f64| format!("{:.1}%", v * 100.0);
        let rows: Vec<(&str, String, &str)> = vec![
            ("IoU threshold", format!("{}", self.iou_threshold), ""),
            ("frames", self.frames.to_string(), ""),
            (
                "GT boxes",
                self.gt_boxes.to_string(),
                "scored ground-truth boxes",
            ),
            (
                "ignored GT boxes",
                self.ignored_gt_boxes.to_string(),
                "conf 0",
            ),
            ("predicted boxes", self.pred_boxes.to_string(), ""),
            ("GT ids", self.gt_ids.to_string(), ""),
            ("predicted ids", self.pred_ids.to_string(), ""),
            ("MOTA", pct(self.mota), "1 - (FN + FP + IDSW) / GT"),
            ("MOTP", pct(self.motp), "mean IoU of matches"),
            ("IDF1", pct(self.idf1), ""),
            ("IDP", pct(self.idp), ""),
            ("IDR", pct(self.idr), ""),
            ("HOTA", pct(self.hota.hota), "mean over alpha 0.05..0.95"),
            ("DetA", pct(self.hota.deta), ""),
            ("AssA", pct(self.hota.assa), ""),
            ("LocA", pct(self.hota.loca), ""),
            ("recall", pct(self.recall), ""),
            ("precision", pct(self.precision), ""),
            ("matches (TP)", self.matches.to_string(), ""),
            ("misses (FN)", self.misses.to_string(), ""),
            ("false positives (FP)", self.false_positives.to_string(), ""),
            ("ID switches", self.id_switches.to_string(), ""),
            ("fragmentations", self.fragmentations.to_string(), ""),
            (
                "mostly tracked",
                self.mostly_tracked.to_string(),
                ">= 80% of frames",
            ),
            ("partially tracked", self.partially_tracked.to_string(), ""),
            (
                "mostly lost",
                self.mostly_lost.to_string(),
                "< 20% of frames",
            ),
            (
                "IDTP / IDFP / IDFN",
                format!("{} / {} / {}", self.idtp, self.idfp, self.idfn),
                "",
            ),
        ];
        let name_w = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
        let val_w = rows.iter().map(|r| r.1.len()).max().unwrap_or(0);
        let mut out = String::new();
        for (name, value, note) in rows {
            let line = format!("{name:<name_w$}  {value:>val_w$}  {note}");
            out.push_str(line.trim_end());
            out.push('\n');
        }
        out
    }
}

impl fmt::Display for MotMetrics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.to_table())
    }
}

#[cfg(test)]
mod tests;
