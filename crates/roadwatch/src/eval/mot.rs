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
//! 2. the remaining boxes are paired by an optimal assignment (Hungarian method, this module) on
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

use crate::matching::Hungarian;
use crate::object::BBox;
use crate::report::ObjectRecord;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt;
use thiserror::Error;

/// Default IoU a matched pair of boxes must reach (unitless, 0..=1; MOTChallenge's standard).
pub const DEFAULT_IOU_THRESHOLD: f64 = 0.5;

/// Fraction of its frames a ground-truth id must be matched in to count as mostly tracked
/// (MOTChallenge / py-motmetrics: 80%).
pub const MOSTLY_TRACKED_RATIO: f64 = 0.8;

/// A ground-truth id matched in fewer than this fraction of its frames is mostly lost
/// (MOTChallenge / py-motmetrics: 20%).
pub const MOSTLY_LOST_RATIO: f64 = 0.2;

/// One box of one frame in MOTChallenge terms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotBox {
    /// Frame number, 1-based as in MOTChallenge files (roadwatch frame index + 1).
    pub frame: u64,
    /// Track (identity) id.
    pub id: u64,
    /// Left edge, pixels.
    pub x: f64,
    /// Top edge, pixels.
    pub y: f64,
    /// Width, pixels (>= 0).
    pub w: f64,
    /// Height, pixels (>= 0).
    pub h: f64,
    /// Confidence for predictions; in ground truth 0 means "not scored" and anything else "scored".
    pub conf: f64,
}

impl MotBox {
    /// A box for roadwatch frame index `frame_index` (0-based; stored as `frame_index + 1`).
    pub fn from_bbox(frame_index: u64, id: u64, bbox: &BBox) -> MotBox {
        MotBox {
            frame: frame_index + 1,
            id,
            x: f64::from(bbox.x),
            y: f64::from(bbox.y),
            w: f64::from(bbox.width),
            h: f64::from(bbox.height),
            conf: 1.0,
        }
    }

    /// The box of a pipeline object of roadwatch frame index `frame_index` (0-based), with its
    /// track id as identity and confidence 1.
    pub fn from_record(frame_index: u64, record: &ObjectRecord) -> MotBox {
        MotBox::from_bbox(frame_index, record.track_id, &record.bbox)
    }

    /// Intersection over union with another box, 0..=1 (0 when the union is empty).
    pub fn iou(&self, other: &MotBox) -> f64 {
        let ix = (self.x + self.w).min(other.x + other.w) - self.x.max(other.x);
        let iy = (self.y + self.h).min(other.y + other.h) - self.y.max(other.y);
        if !(ix > 0.0 && iy > 0.0) {
            return 0.0;
        }
        let inter = ix * iy;
        let union = self.w * self.h + other.w * other.h - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }
}

/// A line of a MOTChallenge file could not be read. Line numbers are 1-based.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MotParseError {
    /// Fewer than the six required fields `frame,id,x,y,w,h`.
    #[error(
        "line {line}: expected at least 6 comma-separated fields (frame,id,x,y,w,h), found {found}"
    )]
    TooFewFields {
        /// Line number.
        line: usize,
        /// Number of fields found.
        found: usize,
    },
    /// A field is not a number.
    #[error("line {line}: field `{field}` is not a number: {text:?}")]
    NotANumber {
        /// Line number.
        line: usize,
        /// Field name (`frame`, `id`, `x`, ...).
        field: &'static str,
        /// The text found.
        text: String,
    },
    /// A field is a number but not an allowed one.
    #[error("line {line}: field `{field}`: {message}")]
    Invalid {
        /// Line number.
        line: usize,
        /// Field name.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The same id appears twice in one frame.
    #[error("line {line}: id {id} appears twice in frame {frame} (first on line {first_line})")]
    DuplicateId {
        /// Line number of the second occurrence.
        line: usize,
        /// Line number of the first occurrence.
        first_line: usize,
        /// Frame number.
        frame: u64,
        /// The repeated id.
        id: u64,
    },
}

fn parse_f64(line: usize, field: &'static str, text: &str) -> Result<f64, MotParseError> {
    let value: f64 = text.parse().map_err(|_| MotParseError::NotANumber {
        line,
        field,
        text: text.to_string(),
    })?;
    if !value.is_finite() {
        return Err(MotParseError::Invalid {
            line,
            field,
            message: format!("{text} is not finite"),
        });
    }
    Ok(value)
}

/// A whole number written as an integer or as a float with no fractional part (`"3"`, `"3.0"`).
fn parse_whole(
    line: usize,
    field: &'static str,
    text: &str,
    min: u64,
) -> Result<u64, MotParseError> {
    let value = match text.parse::<u64>() {
        Ok(v) => v as f64,
        Err(_) => parse_f64(line, field, text)?,
    };
    if value.fract() != 0.0 || value < min as f64 || value > 9.0e15 {
        return Err(MotParseError::Invalid {
            line,
            field,
            message: format!("{text} is not a whole number >= {min}"),
        });
    }
    Ok(value as u64)
}

/// Reads MOTChallenge text: one `frame,id,x,y,w,h[,conf[,...]]` box per line (fields may carry
/// spaces around them; blank lines are skipped). `conf` defaults to 1 when absent. Frames must be
/// `>= 1`, ids `>= 0` (detections without identity, id `-1`, cannot be scored for tracking), sizes
/// `>= 0`, and an id may appear once per frame. Boxes are returned in file order.
pub fn parse_mot(text: &str) -> Result<Vec<MotBox>, MotParseError> {
    let mut boxes = Vec::new();
    let mut seen: HashMap<(u64, u64), usize> = HashMap::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let raw = raw.trim();
        if raw.is_empty() {
            continue;
        }
        let fields: Vec<&str> = raw.split(',').map(str::trim).collect();
        if fields.len() < 6 {
            return Err(MotParseError::TooFewFields {
                line,
                found: fields.len(),
            });
        }
        let frame = parse_whole(line, "frame", fields[0], 1)?;
        let id = parse_whole(line, "id", fields[1], 0)?;
        let x = parse_f64(line, "x", fields[2])?;
        let y = parse_f64(line, "y", fields[3])?;
        let w = parse_f64(line, "w", fields[4])?;
        let h = parse_f64(line, "h", fields[5])?;
        for (field, v) in [("w", w), ("h", h)] {
            if v < 0.0 {
                return Err(MotParseError::Invalid {
                    line,
                    field,
                    message: format!("{v} is negative"),
                });
            }
        }
        let conf = match fields.get(6) {
            Some(t) => parse_f64(line, "conf", t)?,
            None => 1.0,
        };
        if let Some(&first_line) = seen.get(&(frame, id)) {
            return Err(MotParseError::DuplicateId {
                line,
                first_line,
                frame,
                id,
            });
        }
        seen.insert((frame, id), line);
        boxes.push(MotBox {
            frame,
            id,
            x,
            y,
            w,
            h,
            conf,
        });
    }
    Ok(boxes)
}

/// Writes boxes as MOTChallenge text, one `frame,id,x,y,w,h,conf,-1,-1,-1` line each (in the given
/// order, each line ending in `\n`). Numbers use Rust's shortest round-trip form, so
/// `parse_mot(&format_mot(b)) == b` for boxes that [`parse_mot`] accepts.
pub fn format_mot(boxes: &[MotBox]) -> String {
    use std::fmt::Write;
    let mut out = String::with_capacity(boxes.len() * 40);
    for b in boxes {
        // Writing to a String cannot fail.
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},-1,-1,-1",
            b.frame, b.id, b.x, b.y, b.w, b.h, b.conf
        );
    }
    out
}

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

/// `num / den`, with a denominator of 0 taken as 1 (TrackEval's convention).
fn ratio(num: f64, den: f64) -> f64 {
    num / den.max(1.0)
}

/// Minimum-cost assignment on a `rows x cols` matrix (row-major `cost`), rectangular allowed:
/// exactly `min(rows, cols)` pairs are made. Returns for each row its column, if any.
/// Non-finite costs are treated as larger than every finite one.
///
/// Shortest augmenting paths with potentials (Kuhn-Munkres / Jonker-Volgenant form),
/// `O(min^2 * max)`.
///
/// # Panics
/// When `cost.len() != rows * cols` (a caller bug).
pub fn min_cost_assignment(cost: &[f64], rows: usize, cols: usize) -> Vec<Option<usize>> {
    assert_eq!(cost.len(), rows * cols, "cost matrix must be rows x cols");
    if rows == 0 || cols == 0 {
        return vec![None; rows];
    }
    // Replace non-finite entries by a value above any finite assignment's total.
    let finite_max = cost
        .iter()
        .filter(|c| c.is_finite())
        .fold(0.0_f64, |m, c| m.max(c.abs()));
    let big = (finite_max + 1.0) * (rows.min(cols) as f64 + 1.0);
    let sanitized: Vec<f64>;
    let cost = if cost.iter().all(|c| c.is_finite()) {
        cost
    } else {
        sanitized = cost
            .iter()
            .map(|&c| if c.is_finite() { c } else { big })
            .collect();
        &sanitized
    };
    if rows <= cols {
        hungarian(cost, rows, cols, false)
    } else {
        // Solve the transpose (columns as rows), then invert the answer.
        let by_col = hungarian(cost, cols, rows, true);
        let mut by_row = vec![None; rows];
        for (c, r) in by_col.into_iter().enumerate() {
            if let Some(r) = r {
                by_row[r] = Some(c);
            }
        }
        by_row
    }
}

/// Hungarian method for `n <= m`: `n` rows, `m` columns, by the crate's one solver
/// ([`crate::matching`]'s). With `transposed`, `cost` is the `m x n` matrix whose transpose is
/// solved (entry `(i, j)` read at `j * n + i`).
fn hungarian(cost: &[f64], n: usize, m: usize, transposed: bool) -> Vec<Option<usize>> {
    let mut solver = Hungarian::default();
    solver.a.reserve(n * m);
    for i in 0..n {
        for j in 0..m {
            solver.a.push(if transposed {
                cost[j * n + i]
            } else {
                cost[i * m + j]
            });
        }
    }
    solver.run(n, m);
    let mut ans = vec![None; n];
    for j in 1..=m {
        if solver.p[j] != 0 {
            ans[solver.p[j] - 1] = Some(j - 1);
        }
    }
    ans
}

/// Per ground-truth id bookkeeping for MT/PT/ML and fragmentations.
#[derive(Default)]
struct GtTrack {
    frames: u64,
    tracked: u64,
    ever_tracked: bool,
    in_gap: bool,
    fragmentations: u64,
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
pub fn evaluate(gt: &[MotBox], pred: &[MotBox], iou_threshold: f64) -> MotMetrics {
    let ignored_gt_boxes = gt.iter().filter(|b| b.conf == 0.0).count() as u64;
    let gt_frames = by_frame(gt.iter().filter(|b| b.conf != 0.0));
    let pred_frames = by_frame(pred.iter());
    let mut frames: Vec<u64> = gt_frames
        .keys()
        .chain(pred_frames.keys())
        .copied()
        .collect();
    frames.sort_unstable();
    frames.dedup();
    let empty: Vec<MotBox> = Vec::new();
    let ok = |v: f64| v >= iou_threshold && v > 0.0;

    let mut last_pred_of_gt: HashMap<u64, u64> = HashMap::new();
    let mut last_gt_of_pred: HashMap<u64, u64> = HashMap::new();
    let mut tracks: BTreeMap<u64, GtTrack> = BTreeMap::new();
    let mut gt_count: BTreeMap<u64, u64> = BTreeMap::new();
    let mut pred_count: BTreeMap<u64, u64> = BTreeMap::new();
    let mut overlaps: HashMap<(u64, u64), u64> = HashMap::new();

    let (mut gt_boxes, mut pred_boxes, mut matches, mut id_switches) = (0u64, 0u64, 0u64, 0u64);
    let mut iou_sum = 0.0_f64;
    let mut iou = Vec::new();
    let mut cost = Vec::new();

    for frame in &frames {
        let g = gt_frames.get(frame).unwrap_or(&empty);
        let p = pred_frames.get(frame).unwrap_or(&empty);
        gt_boxes += g.len() as u64;
        pred_boxes += p.len() as u64;
        for b in g {
            *gt_count.entry(b.id).or_default() += 1;
        }
        for b in p {
            *pred_count.entry(b.id).or_default() += 1;
        }
        iou.clear();
        for gb in g {
            for pb in p {
                iou.push(gb.iou(pb));
            }
        }
        let np = p.len();
        // Identity overlaps for IDF1: every pair at or above the threshold.
        for (gi, gb) in g.iter().enumerate() {
            for (pj, pb) in p.iter().enumerate() {
                if ok(iou[gi * np + pj]) {
                    *overlaps.entry((gb.id, pb.id)).or_default() += 1;
                }
            }
        }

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

    let idtp = identity_true_positives(&gt_count, &pred_count, &overlaps);
    let idfn = gt_boxes - idtp;
    let idfp = pred_boxes - idtp;

    MotMetrics {
        iou_threshold,
        frames: frames.len() as u64,
        gt_boxes,
        ignored_gt_boxes,
        pred_boxes,
        gt_ids: gt_count.len() as u64,
        pred_ids: pred_count.len() as u64,
        matches,
        misses,
        false_positives,
        id_switches,
        fragmentations,
        mostly_tracked,
        partially_tracked,
        mostly_lost,
        mota: 1.0
            - ratio(
                (misses + false_positives + id_switches) as f64,
                gt_boxes as f64,
            ),
        motp: ratio(iou_sum, matches as f64),
        recall: ratio(matches as f64, gt_boxes as f64),
        precision: ratio(matches as f64, pred_boxes as f64),
        idtp,
        idfp,
        idfn,
        idp: ratio(idtp as f64, (idtp + idfp) as f64),
        idr: ratio(idtp as f64, (idtp + idfn) as f64),
        idf1: ratio(2.0 * idtp as f64, (2 * idtp + idfp + idfn) as f64),
        hota: hota(&gt_frames, &pred_frames, &frames, &gt_count, &pred_count),
    }
}

/// HOTA over frames grouped by [`by_frame`] (see [`HotaMetrics`]).
fn hota(
    gt_frames: &BTreeMap<u64, Vec<MotBox>>,
    pred_frames: &BTreeMap<u64, Vec<MotBox>>,
    frames: &[u64],
    gt_count: &BTreeMap<u64, u64>,
    pred_count: &BTreeMap<u64, u64>,
) -> HotaMetrics {
    const N: usize = HOTA_ALPHA_COUNT;
    let empty: Vec<MotBox> = Vec::new();
    let boxes = |f: &u64| {
        (
            gt_frames.get(f).unwrap_or(&empty),
            pred_frames.get(f).unwrap_or(&empty),
        )
    };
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
mod tests {
    use super::*;
    use proptest::prelude::*;

    const EPS: f64 = 1e-12;

    /// A 10 x 10 box at `(x, 0)`.
    fn bx(frame: u64, id: u64, x: f64) -> MotBox {
        MotBox {
            frame,
            id,
            x,
            y: 0.0,
            w: 10.0,
            h: 10.0,
            conf: 1.0,
        }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < EPS
    }

    #[test]
    fn iou_of_shifted_squares() {
        // Shift 2 of two 10x10 squares: overlap 8 * 10 = 80, union 200 - 80 = 120.
        assert!(close(bx(1, 1, 0.0).iou(&bx(1, 2, 2.0)), 80.0 / 120.0));
        assert_eq!(bx(1, 1, 0.0).iou(&bx(1, 2, 10.0)), 0.0); // touching edges
        let zero = MotBox {
            w: 0.0,
            h: 0.0,
            ..bx(1, 1, 0.0)
        };
        assert_eq!(zero.iou(&zero), 0.0);
    }

    #[test]
    fn perfect_tracking() {
        // Two objects over 3 frames, predicted exactly under other ids.
        // GT = 6, TP = 6, FN = FP = IDSW = 0 -> MOTA = 1, MOTP = 1; IDTP = 6 -> IDF1 = 1.
        let mut gt = Vec::new();
        let mut pred = Vec::new();
        for f in 1..=3 {
            gt.push(bx(f, 1, 0.0));
            gt.push(bx(f, 2, 100.0));
            pred.push(bx(f, 7, 0.0));
            pred.push(bx(f, 8, 100.0));
        }
        let m = evaluate(&gt, &pred, 0.5);
        assert_eq!((m.frames, m.gt_boxes, m.pred_boxes), (3, 6, 6));
        assert_eq!(
            (m.matches, m.misses, m.false_positives, m.id_switches),
            (6, 0, 0, 0)
        );
        assert_eq!(
            (m.mostly_tracked, m.partially_tracked, m.mostly_lost),
            (2, 0, 0)
        );
        assert_eq!(m.fragmentations, 0);
        assert_eq!((m.idtp, m.idfp, m.idfn), (6, 0, 0));
        assert_eq!(
            (m.mota, m.motp, m.idf1, m.idp, m.idr),
            (1.0, 1.0, 1.0, 1.0, 1.0)
        );
    }

    #[test]
    fn one_identity_switch() {
        // GT id 1 in frames 1..=4; prediction id 10 in frames 1-2, id 20 in frames 3-4.
        // Frame 3: id 10 is gone, 1 is matched to 20 while its last match was 10 -> IDSW = 1.
        // TP = 4, FN = FP = 0 -> MOTA = 1 - 1/4 = 0.75.
        // IDF1: overlaps (1,10) = 2, (1,20) = 2; one of them assigned -> IDTP = 2,
        // IDFN = 4 - 2 = 2, IDFP = 4 - 2 = 2 -> IDF1 = 4 / (4 + 2 + 2) = 0.5.
        let gt: Vec<_> = (1..=4).map(|f| bx(f, 1, 0.0)).collect();
        let pred: Vec<_> = (1..=4)
            .map(|f| bx(f, if f <= 2 { 10 } else { 20 }, 0.0))
            .collect();
        let m = evaluate(&gt, &pred, 0.5);
        assert_eq!(
            (m.matches, m.misses, m.false_positives, m.id_switches),
            (4, 0, 0, 1)
        );
        assert!(close(m.mota, 0.75));
        assert_eq!(m.fragmentations, 0);
        assert_eq!((m.idtp, m.idfp, m.idfn), (2, 2, 2));
        assert!(close(m.idf1, 0.5) && close(m.idp, 0.5) && close(m.idr, 0.5));
        // HOTA at every alpha: TP 4 (DetA 1); pairs (1,10) and (1,20) matched twice each,
        // A = 2 / (4 + 2 - 2) = 0.5, AssA = (2 * 0.5 + 2 * 0.5) / 4 = 0.5 -> HOTA = sqrt(0.5).
        // AssRe = (2 * 2/4 + 2 * 2/4) / 4 = 0.5, AssPr = (2 * 2/2 + 2 * 2/2) / 4 = 1.
        let h = &m.hota;
        assert!(close(h.deta, 1.0) && close(h.assa, 0.5) && close(h.hota, 0.5f64.sqrt()));
        assert!(close(h.assre, 0.5) && close(h.asspr, 1.0));
    }

    #[test]
    fn hota_depends_on_localisation() {
        // GT id 1 and prediction id 10 in 2 frames, shifted by 2: IoU 80/120 = 2/3.
        // alpha 0.05..=0.65 (13 values): TP 2, DetA 1, AssA 2/(2+2-2) = 1 -> HOTA_alpha 1, LocA 2/3.
        // alpha 0.70..=0.95 (6 values): TP 0, FN 2, FP 2 -> DetA 0, HOTA_alpha 0, LocA 1 (TrackEval).
        // HOTA = DetA = AssA = 13/19; LocA = (13 * 2/3 + 6) / 19.
        let gt = vec![bx(1, 1, 0.0), bx(2, 1, 0.0)];
        let pred = vec![bx(1, 10, 2.0), bx(2, 10, 2.0)];
        let h = evaluate(&gt, &pred, 0.5).hota;
        assert!(
            close(h.hota, 13.0 / 19.0) && close(h.deta, 13.0 / 19.0) && close(h.assa, 13.0 / 19.0)
        );
        assert!(close(h.loca, (13.0 * 2.0 / 3.0 + 6.0) / 19.0));
        assert_eq!(h.hota_per_alpha.len(), 19);
        assert!(close(h.hota_per_alpha[12], 1.0) && close(h.hota_per_alpha[13], 0.0));
    }

    #[test]
    fn switching_back_counts_again() {
        // GT id 1 in 3 frames, predictions 10, 20, 10: frame 2 switches 10 -> 20, frame 3 20 -> 10.
        // IDSW = 2, MOTA = 1 - 2/3.
        let gt: Vec<_> = (1..=3).map(|f| bx(f, 1, 0.0)).collect();
        let pred = vec![bx(1, 10, 0.0), bx(2, 20, 0.0), bx(3, 10, 0.0)];
        let m = evaluate(&gt, &pred, 0.5);
        assert_eq!(m.id_switches, 2);
        assert!(close(m.mota, 1.0 - 2.0 / 3.0));
    }

    #[test]
    fn missed_frames_and_fragmentation() {
        // GT id 1 in frames 1..=5, predicted (id 10) in 1, 2, 4, 5: one FN (frame 3) and one
        // fragmentation (tracked -> untracked -> tracked); matched 4/5 = 0.8 -> mostly tracked.
        // GT id 2 in frames 1..=5, predicted (id 20) in 2, 3, 4 only: FN 2, no fragmentation
        // (untracked only at the ends); matched 3/5 = 0.6 -> partially tracked.
        // GT = 10, TP = 7, FN = 3 -> MOTA = 0.7, recall 0.7, precision 1.
        // IDTP = 4 + 3 = 7, IDFN = 3, IDFP = 0 -> IDF1 = 14 / 17, IDP = 1, IDR = 0.7.
        let mut gt = Vec::new();
        let mut pred = Vec::new();
        for f in 1..=5 {
            gt.push(bx(f, 1, 0.0));
            gt.push(bx(f, 2, 100.0));
            if f != 3 {
                pred.push(bx(f, 10, 1.0));
            }
            if (2..=4).contains(&f) {
                pred.push(bx(f, 20, 100.0));
            }
        }
        let m = evaluate(&gt, &pred, 0.5);
        assert_eq!(
            (m.matches, m.misses, m.false_positives, m.id_switches),
            (7, 3, 0, 0)
        );
        assert_eq!(m.fragmentations, 1);
        assert_eq!(
            (m.mostly_tracked, m.partially_tracked, m.mostly_lost),
            (1, 1, 0)
        );
        assert!(close(m.mota, 0.7) && close(m.recall, 0.7) && close(m.precision, 1.0));
        // MOTP: four matches at shift 1 (IoU 9/11) and three exact ones.
        assert!(close(m.motp, (4.0 * 9.0 / 11.0 + 3.0) / 7.0));
        assert_eq!((m.idtp, m.idfp, m.idfn), (7, 0, 3));
        assert!(close(m.idf1, 14.0 / 17.0) && close(m.idp, 1.0) && close(m.idr, 0.7));
    }

    #[test]
    fn mostly_lost_and_two_fragmentations() {
        // GT id 1 in frames 1..=10, matched in frames 1, 5, 9 only: two interrupted runs
        // (2-4 and 6-8) -> 2 fragmentations; 3/10 = 0.3 -> partially tracked.
        // GT id 2 in frames 1..=10, matched only in frame 1: 1/10 < 0.2 -> mostly lost, no fragment.
        let mut gt = Vec::new();
        let mut pred = Vec::new();
        for f in 1..=10 {
            gt.push(bx(f, 1, 0.0));
            gt.push(bx(f, 2, 100.0));
            if [1, 5, 9].contains(&f) {
                pred.push(bx(f, 10, 0.0));
            }
        }
        pred.push(bx(1, 20, 100.0));
        let m = evaluate(&gt, &pred, 0.5);
        assert_eq!(m.fragmentations, 2);
        assert_eq!(
            (m.mostly_tracked, m.partially_tracked, m.mostly_lost),
            (0, 1, 1)
        );
        assert_eq!((m.matches, m.misses), (4, 16));
    }

    #[test]
    fn a_false_positive() {
        // GT id 1 in frames 1-2, predicted exactly (id 10), plus a stray prediction (id 11) far away
        // in frame 2. TP = 2, FP = 1, FN = 0 -> MOTA = 1 - 1/2 = 0.5, precision 2/3.
        // IDTP = 2, IDFP = 1, IDFN = 0 -> IDF1 = 4 / 5.
        let gt = vec![bx(1, 1, 0.0), bx(2, 1, 0.0)];
        let pred = vec![bx(1, 10, 0.0), bx(2, 10, 0.0), bx(2, 11, 50.0)];
        let m = evaluate(&gt, &pred, 0.5);
        assert_eq!(
            (m.matches, m.misses, m.false_positives, m.id_switches),
            (2, 0, 1, 0)
        );
        assert!(close(m.mota, 0.5) && close(m.precision, 2.0 / 3.0));
        assert_eq!((m.idtp, m.idfp, m.idfn), (2, 1, 0));
        assert!(close(m.idf1, 0.8));
    }

    #[test]
    fn below_threshold_is_a_miss_and_a_false_positive() {
        // Shift 4: IoU 6/14 = 0.43 < 0.5 -> FN 1, FP 1, MOTA = 1 - 2/1 = -1; at threshold 0.4 a match.
        let gt = vec![bx(1, 1, 0.0)];
        let pred = vec![bx(1, 10, 4.0)];
        let m = evaluate(&gt, &pred, 0.5);
        assert_eq!((m.matches, m.misses, m.false_positives), (0, 1, 1));
        assert!(close(m.mota, -1.0));
        assert_eq!((m.idtp, m.idf1), (0, 0.0));
        let m = evaluate(&gt, &pred, 0.4);
        assert_eq!((m.matches, m.misses, m.false_positives), (1, 0, 0));
        assert!(close(m.motp, 6.0 / 14.0));
    }

    #[test]
    fn clear_mot_and_idf1_disagree() {
        // GT id 1 in frames 1..=10.
        // Tracker A: id 10 in frames 1-5, id 20 in 6-10: TP 10, IDSW 1 -> MOTA = 0.9;
        //   IDTP = 5 (one id assigned), IDFN = 5, IDFP = 5 -> IDF1 = 10 / 20 = 0.5.
        // Tracker B: id 10 in frames 1-5, nothing after: TP 5, FN 5 -> MOTA = 0.5;
        //   IDTP = 5, IDFN = 5, IDFP = 0 -> IDF1 = 10 / 15 = 2/3.
        // MOTA prefers A, IDF1 prefers B.
        let gt: Vec<_> = (1..=10).map(|f| bx(f, 1, 0.0)).collect();
        let a: Vec<_> = (1..=10)
            .map(|f| bx(f, if f <= 5 { 10 } else { 20 }, 0.0))
            .collect();
        let b: Vec<_> = (1..=5).map(|f| bx(f, 10, 0.0)).collect();
        let ma = evaluate(&gt, &a, 0.5);
        let mb = evaluate(&gt, &b, 0.5);
        assert!(close(ma.mota, 0.9) && close(ma.idf1, 0.5));
        assert!(close(mb.mota, 0.5) && close(mb.idf1, 2.0 / 3.0));
        assert!(ma.mota > mb.mota && ma.idf1 < mb.idf1);
    }

    #[test]
    fn idf1_uses_global_assignment() {
        // GT ids 1 and 2 in frames 1..=4 at x = 0 and x = 100. Pred id 10 follows gt 1 in frames
        // 1-3 then jumps to gt 2 in frame 4; pred id 20 follows gt 2 in frames 1-3 and gt 1 in
        // frame 4. Overlaps: (1,10) = 3, (1,20) = 1, (2,20) = 3, (2,10) = 1.
        // Best assignment 1-10, 2-20: IDTP = 6, IDFP = IDFN = 2 -> IDF1 = 12 / 16 = 0.75.
        // CLEAR: frame 4 matches 1-20 and 2-10 -> 2 switches, MOTA = 1 - 2/8 = 0.75.
        let mut gt = Vec::new();
        let mut pred = Vec::new();
        for f in 1..=4 {
            gt.push(bx(f, 1, 0.0));
            gt.push(bx(f, 2, 100.0));
            let (x10, x20) = if f <= 3 { (0.0, 100.0) } else { (100.0, 0.0) };
            pred.push(bx(f, 10, x10));
            pred.push(bx(f, 20, x20));
        }
        let m = evaluate(&gt, &pred, 0.5);
        assert_eq!((m.idtp, m.idfp, m.idfn), (6, 2, 2));
        assert!(close(m.idf1, 0.75));
        assert_eq!(m.id_switches, 2);
        assert!(close(m.mota, 0.75));
    }

    #[test]
    fn previous_correspondence_is_kept() {
        // Frame 1: gt 1 and pred 10 coincide. Frame 2: pred 10 is shifted by 2 (IoU 80/120 = 2/3,
        // still >= 0.5) and pred 11 sits exactly on gt 1 (IoU 1). The correspondence 1-10 is kept,
        // so 11 is a false positive and there is no switch (a fresh assignment would pick 11).
        // TP 2, FP 1, IDSW 0 -> MOTA = 1 - 1/2 = 0.5; MOTP = (1 + 2/3) / 2 = 5/6.
        let gt = vec![bx(1, 1, 0.0), bx(2, 1, 0.0)];
        let pred = vec![bx(1, 10, 0.0), bx(2, 10, 2.0), bx(2, 11, 0.0)];
        let m = evaluate(&gt, &pred, 0.5);
        assert_eq!((m.matches, m.false_positives, m.id_switches), (2, 1, 0));
        assert!(close(m.mota, 0.5) && close(m.motp, 5.0 / 6.0));
    }

    #[test]
    fn correspondence_survives_a_gap() {
        // gt 1 matched to 10 in frame 1, missed in frame 2 (pred 10 absent), frame 3 has pred 10 at
        // IoU 2/3 and pred 11 exact: the earlier correspondence 1-10 is still live and kept.
        // TP 2, FN 1, FP 1, IDSW 0, one fragmentation.
        let gt = vec![bx(1, 1, 0.0), bx(2, 1, 0.0), bx(3, 1, 0.0)];
        let pred = vec![bx(1, 10, 0.0), bx(3, 10, 2.0), bx(3, 11, 0.0)];
        let m = evaluate(&gt, &pred, 0.5);
        assert_eq!(
            (m.matches, m.misses, m.false_positives, m.id_switches),
            (2, 1, 1, 0)
        );
        assert_eq!(m.fragmentations, 1);
    }

    #[test]
    fn assignment_beats_greedy_within_a_frame() {
        // gt a (id 1) at x = 14, gt b (id 2) at x = 10; pred p (id 10) at 11, q (id 11) at 7.
        // IoU(b,p) = 9/11, IoU(a,p) = 7/13, IoU(b,q) = 7/13, IoU(a,q) = 3/17 < 0.5.
        // Greedy on the best IoU takes b-p and leaves a, q unmatched; the assignment takes
        // a-p and b-q: TP 2, MOTA 1, MOTP = 7/13.
        let gt = vec![bx(1, 1, 14.0), bx(1, 2, 10.0)];
        let pred = vec![bx(1, 10, 11.0), bx(1, 11, 7.0)];
        let m = evaluate(&gt, &pred, 0.5);
        assert_eq!((m.matches, m.misses, m.false_positives), (2, 0, 0));
        assert!(close(m.mota, 1.0) && close(m.motp, 7.0 / 13.0));
    }

    #[test]
    fn zero_conf_ground_truth_is_ignored() {
        // Frame 1 has a scored gt (id 1) and an unscored one (id 2, conf 0) with no prediction:
        // GT = 1, no miss for id 2.
        let mut ignored = bx(1, 2, 100.0);
        ignored.conf = 0.0;
        let gt = vec![bx(1, 1, 0.0), ignored];
        let pred = vec![bx(1, 10, 0.0)];
        let m = evaluate(&gt, &pred, 0.5);
        assert_eq!(
            (m.gt_boxes, m.ignored_gt_boxes, m.gt_ids, m.misses),
            (1, 1, 1, 0)
        );
        assert_eq!(m.mota, 1.0);
    }

    #[test]
    fn empty_inputs_are_finite() {
        let m = evaluate(&[], &[], 0.5);
        assert_eq!((m.frames, m.mota, m.motp, m.idf1), (0, 1.0, 0.0, 0.0));
        assert_eq!(m.hota.hota, 0.0);
        let m = evaluate(&[], &[bx(1, 1, 0.0)], 0.5);
        assert_eq!((m.false_positives, m.mota), (1, 0.0)); // 1 - 1/max(1, 0)
    }

    #[test]
    fn parse_reads_fields_and_defaults() {
        let text =
            "1,1,10.5,20,30,40,1,-1,-1,-1\n\n 2 , 3 , 0 , 0 , 5 , 6 \n3.0,4,1,2,3,4,0,1,0.5\n";
        let b = parse_mot(text).unwrap();
        assert_eq!(b.len(), 3);
        assert_eq!(
            b[0],
            MotBox {
                frame: 1,
                id: 1,
                x: 10.5,
                y: 20.0,
                w: 30.0,
                h: 40.0,
                conf: 1.0
            }
        );
        assert_eq!(
            (b[1].frame, b[1].id, b[1].w, b[1].h, b[1].conf),
            (2, 3, 5.0, 6.0, 1.0)
        );
        assert_eq!((b[2].frame, b[2].id, b[2].conf), (3, 4, 0.0));
    }

    #[test]
    fn parse_errors_name_the_line() {
        assert_eq!(
            parse_mot("1,1,0,0,1,1\n1,2,0,0\n"),
            Err(MotParseError::TooFewFields { line: 2, found: 4 })
        );
        assert_eq!(
            parse_mot("1,1,0,0,1,1\n\n2,1,abc,0,1,1\n"),
            Err(MotParseError::NotANumber {
                line: 3,
                field: "x",
                text: "abc".into()
            })
        );
        assert!(matches!(
            parse_mot("0,1,0,0,1,1"),
            Err(MotParseError::Invalid {
                line: 1,
                field: "frame",
                ..
            })
        ));
        assert!(matches!(
            parse_mot("1,-1,0,0,1,1"),
            Err(MotParseError::Invalid {
                line: 1,
                field: "id",
                ..
            })
        ));
        assert!(matches!(
            parse_mot("1,1.5,0,0,1,1"),
            Err(MotParseError::Invalid {
                line: 1,
                field: "id",
                ..
            })
        ));
        assert!(matches!(
            parse_mot("1,1,0,0,-1,1"),
            Err(MotParseError::Invalid {
                line: 1,
                field: "w",
                ..
            })
        ));
        assert!(matches!(
            parse_mot("1,1,0,0,1,inf"),
            Err(MotParseError::Invalid {
                line: 1,
                field: "h",
                ..
            })
        ));
        assert_eq!(
            parse_mot("1,1,0,0,1,1\n2,1,0,0,1,1\n1,1,5,5,1,1"),
            Err(MotParseError::DuplicateId {
                line: 3,
                first_line: 1,
                frame: 1,
                id: 1
            })
        );
        let msg = parse_mot("1,1,0,0,1,1\n1,2,x,0,1,1")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("line 2") && msg.contains("`x`"), "{msg}");
    }

    #[test]
    fn format_writes_mot_lines() {
        let b = [MotBox {
            frame: 3,
            id: 7,
            x: 1.5,
            y: 2.0,
            w: 10.0,
            h: 20.25,
            conf: 0.5,
        }];
        assert_eq!(format_mot(&b), "3,7,1.5,2,10,20.25,0.5,-1,-1,-1\n");
    }

    #[test]
    fn from_record_is_one_based() {
        let bbox = BBox {
            x: 3,
            y: 4,
            width: 5,
            height: 6,
        };
        let b = MotBox::from_bbox(0, 9, &bbox);
        assert_eq!(
            b,
            MotBox {
                frame: 1,
                id: 9,
                x: 3.0,
                y: 4.0,
                w: 5.0,
                h: 6.0,
                conf: 1.0
            }
        );
    }

    #[test]
    fn table_lists_the_headline_metrics() {
        let gt: Vec<_> = (1..=4).map(|f| bx(f, 1, 0.0)).collect();
        let t = evaluate(&gt, &gt, 0.5).to_string();
        for key in [
            "MOTA",
            "MOTP",
            "IDF1",
            "ID switches",
            "fragmentations",
            "100.0%",
        ] {
            assert!(t.contains(key), "{key} missing in\n{t}");
        }
    }

    /// A random sequence (4 objects, 17 frames, jittered boxes, dropped frames, id changes and
    /// clutter), made by a Python script and scored by py-motmetrics 1.4.0 (CLEAR-MOT, IDF1) and
    /// TrackEval (HOTA); both agree on every CLEAR field here. The numbers below are theirs.
    const REFERENCE_GT: &str = "\
1,1,48.72,22.87,26.48,18.71,1,-1,-1,-1
2,1,46.59,21.1,26.48,18.71,1,-1,-1,-1
2,2,149.33,22.06,30.72,15.61,1,-1,-1,-1
3,1,44.46,19.33,26.48,18.71,1,-1,-1,-1
3,2,149.76,23.95,30.72,15.61,1,-1,-1,-1
4,1,42.34,17.56,26.48,18.71,1,-1,-1,-1
4,2,150.19,25.84,30.72,15.61,1,-1,-1,-1
4,4,144.07,27.82,34.13,13.88,1,-1,-1,-1
5,1,40.21,15.79,26.48,18.71,1,-1,-1,-1
5,2,150.62,27.74,30.72,15.61,1,-1,-1,-1
5,4,146.84,26.0,34.13,13.88,1,-1,-1,-1
6,1,38.08,14.01,26.48,18.71,1,-1,-1,-1
6,2,151.04,29.63,30.72,15.61,1,-1,-1,-1
6,4,149.61,24.18,34.13,13.88,1,-1,-1,-1
7,1,35.95,12.24,26.48,18.71,1,-1,-1,-1
7,2,151.47,31.53,30.72,15.61,1,-1,-1,-1
8,1,33.82,10.47,26.48,18.71,1,-1,-1,-1
8,2,151.9,33.42,30.72,15.61,1,-1,-1,-1
9,1,31.69,8.7,26.48,18.71,1,-1,-1,-1
9,2,152.33,35.31,30.72,15.61,1,-1,-1,-1
10,1,29.57,6.93,26.48,18.71,1,-1,-1,-1
10,2,152.75,37.21,30.72,15.61,1,-1,-1,-1
11,1,27.44,5.16,26.48,18.71,1,-1,-1,-1
11,2,153.18,39.1,30.72,15.61,1,-1,-1,-1
12,1,25.31,3.39,26.48,18.71,1,-1,-1,-1
12,2,153.61,41.0,30.72,15.61,1,-1,-1,-1
12,3,58.35,10.72,22.02,21.15,1,-1,-1,-1
13,1,23.18,1.61,26.48,18.71,1,-1,-1,-1
13,2,154.04,42.89,30.72,15.61,1,-1,-1,-1
13,3,60.1,10.81,22.02,21.15,1,-1,-1,-1
14,1,21.05,-0.16,26.48,18.71,1,-1,-1,-1
14,3,61.85,10.91,22.02,21.15,1,-1,-1,-1
15,1,18.92,-1.93,26.48,18.71,1,-1,-1,-1
15,3,63.6,11.01,22.02,21.15,1,-1,-1,-1
16,3,65.34,11.1,22.02,21.15,1,-1,-1,-1
17,3,67.09,11.2,22.02,21.15,1,-1,-1,-1
";
    const REFERENCE_PRED: &str = "\
1,1000,49.19,23.23,21.7,20.08,1,-1,-1,-1
2,1000,53.65,27.61,22.77,21.42,1,-1,-1,-1
2,1001,154.17,19.41,26.11,14.07,1,-1,-1,-1
3,1000,44.58,19.59,23.71,17.21,1,-1,-1,-1
3,1001,151.49,22.08,24.73,13.61,1,-1,-1,-1
4,1000,42.12,22.05,25.95,16.99,1,-1,-1,-1
4,1001,150.59,26.13,31.48,16.32,1,-1,-1,-1
4,1003,143.75,24.57,35.18,13.77,1,-1,-1,-1
5,1000,45.31,22.31,29.74,15.46,1,-1,-1,-1
5,1001,153.72,21.31,33.67,18.2,1,-1,-1,-1
5,1004,156.22,29.98,20.0,15.0,1,-1,-1,-1
6,1000,38.54,13.41,28.93,21.35,1,-1,-1,-1
6,1001,156.43,32.75,29.41,14.82,1,-1,-1,-1
6,1003,151.48,26.04,32.13,13.07,1,-1,-1,-1
7,1000,35.05,10.94,26.78,16.92,1,-1,-1,-1
7,1001,146.77,34.32,32.93,16.58,1,-1,-1,-1
7,1005,78.68,20.62,20.0,15.0,1,-1,-1,-1
7,1006,92.18,0.47,20.0,15.0,1,-1,-1,-1
8,1001,159.63,36.62,36.18,18.67,1,-1,-1,-1
9,1000,31.28,8.77,22.13,15.74,1,-1,-1,-1
9,1001,155.73,30.86,36.39,15.06,1,-1,-1,-1
9,1007,109.43,101.02,20.0,15.0,1,-1,-1,-1
10,1000,32.1,6.52,27.26,17.86,1,-1,-1,-1
10,1001,152.6,36.99,29.76,14.3,1,-1,-1,-1
10,1008,108.2,17.27,20.0,15.0,1,-1,-1,-1
10,1009,197.56,119.29,20.0,15.0,1,-1,-1,-1
11,1000,27.04,5.23,21.52,18.9,1,-1,-1,-1
12,1001,153.32,44.54,29.76,16.24,1,-1,-1,-1
12,1002,58.63,11.06,18.36,17.21,1,-1,-1,-1
13,1000,18.71,-1.29,27.6,15.68,1,-1,-1,-1
13,1001,158.58,45.63,31.43,16.32,1,-1,-1,-1
13,1002,59.8,9.03,22.6,19.55,1,-1,-1,-1
13,1010,200.94,2.08,20.0,15.0,1,-1,-1,-1
14,1000,19.6,0.5,31.7,18.97,1,-1,-1,-1
14,1002,66.14,6.9,20.75,23.08,1,-1,-1,-1
14,1011,108.3,4.41,20.0,15.0,1,-1,-1,-1
14,1012,154.5,116.87,20.0,15.0,1,-1,-1,-1
15,1000,14.0,-5.78,25.3,22.33,1,-1,-1,-1
15,1002,63.38,12.82,21.09,20.77,1,-1,-1,-1
16,1002,65.15,10.96,18.98,17.71,1,-1,-1,-1
16,1013,190.56,92.89,20.0,15.0,1,-1,-1,-1
16,1014,193.95,21.92,20.0,15.0,1,-1,-1,-1
17,1002,67.45,3.48,24.57,25.19,1,-1,-1,-1
";

    #[test]
    fn agrees_with_reference_implementations() {
        let gt = parse_mot(REFERENCE_GT).unwrap();
        let pred = parse_mot(REFERENCE_PRED).unwrap();
        let m = evaluate(&gt, &pred, 0.5);
        // py-motmetrics: num_frames 17, num_matches 24 (+ 4 switches, which it counts apart),
        // num_misses 8, num_false_positives 15, num_switches 4, num_fragmentations 6.
        assert_eq!(m.frames, 17);
        assert_eq!((m.matches, m.misses, m.false_positives), (28, 8, 15));
        assert_eq!((m.id_switches, m.fragmentations), (4, 6));
        assert_eq!(
            (m.mostly_tracked, m.partially_tracked, m.mostly_lost),
            (2, 2, 0)
        );
        assert!(close(m.mota, 0.25));
        // py-motmetrics reports MOTP as mean distance 1 - IoU = 0.33297507447457825.
        assert!((m.motp - (1.0 - 0.33297507447457825)).abs() < 1e-9);
        assert_eq!((m.idtp, m.idfp, m.idfn), (26, 17, 10));
        assert!((m.idf1 - 0.6582278481012658).abs() < 1e-12);
        // TrackEval HOTA means over the 19 alphas.
        assert!((m.hota.hota - 0.46358936503582215).abs() < 1e-9);
        assert!((m.hota.deta - 0.40593708546484836).abs() < 1e-9);
        assert!((m.hota.assa - 0.5311807484720464).abs() < 1e-9);
        assert!((m.hota.loca - 0.7303232040560317).abs() < 1e-9);
    }

    /// Smallest total over all one-to-one assignments of min(rows, cols) pairs.
    fn brute_force(cost: &[f64], rows: usize, cols: usize) -> f64 {
        fn rec(
            cost: &[f64],
            rows: usize,
            cols: usize,
            r: usize,
            used: &mut [bool],
            left: usize,
        ) -> f64 {
            if left == 0 {
                return 0.0;
            }
            if r == rows {
                return f64::INFINITY;
            }
            // Either skip row r (only if enough rows remain) or assign it to a free column.
            let mut best = if rows - r > left {
                rec(cost, rows, cols, r + 1, used, left)
            } else {
                f64::INFINITY
            };
            for c in 0..cols {
                if !used[c] {
                    used[c] = true;
                    let v = cost[r * cols + c] + rec(cost, rows, cols, r + 1, used, left - 1);
                    used[c] = false;
                    best = best.min(v);
                }
            }
            best
        }
        rec(cost, rows, cols, 0, &mut vec![false; cols], rows.min(cols))
    }

    fn matrix() -> impl Strategy<Value = (usize, usize, Vec<f64>)> {
        (0usize..=5, 0usize..=5).prop_flat_map(|(r, c)| {
            (
                Just(r),
                Just(c),
                proptest::collection::vec(-20i32..20, r * c),
            )
                .prop_map(|(r, c, v)| (r, c, v.into_iter().map(f64::from).collect()))
        })
    }

    proptest! {
        #[test]
        fn assignment_is_optimal((rows, cols, cost) in matrix()) {
            let a = min_cost_assignment(&cost, rows, cols);
            prop_assert_eq!(a.len(), rows);
            let cols_used: Vec<usize> = a.iter().flatten().copied().collect();
            prop_assert_eq!(cols_used.len(), rows.min(cols));
            let mut sorted = cols_used.clone();
            sorted.sort_unstable();
            sorted.dedup();
            prop_assert_eq!(sorted.len(), cols_used.len());
            let total: f64 = a.iter().enumerate()
                .filter_map(|(r, c)| c.map(|c| cost[r * cols + c])).sum();
            prop_assert_eq!(total, brute_force(&cost, rows, cols));
        }

        #[test]
        fn format_then_parse_round_trips(
            rows in proptest::collection::btree_map(
                (1u64..50, 0u64..20),
                (-1e4f64..1e4, -1e4f64..1e4, 0f64..1e3, 0f64..1e3, -1f64..1.0),
                0..30,
            )
        ) {
            let boxes: Vec<MotBox> = rows.into_iter()
                .map(|((frame, id), (x, y, w, h, conf))| MotBox { frame, id, x, y, w, h, conf })
                .collect();
            prop_assert_eq!(parse_mot(&format_mot(&boxes)).unwrap(), boxes);
        }

        #[test]
        fn predicting_the_truth_is_perfect(
            rows in proptest::collection::btree_map((1u64..20, 0u64..6), 0u32..3, 1..40)
        ) {
            // Distinct (frame, id); boxes of one frame overlap their neighbours but never coincide
            // (x = 7 id + d, d < 3), so the exact pairing is the unique best assignment.
            let gt: Vec<MotBox> = rows
                .into_iter()
                .map(|((f, id), d)| bx(f, id, (7 * id) as f64 + f64::from(d)))
                .collect();
            let pred: Vec<MotBox> = gt.iter().map(|b| MotBox { id: b.id + 100, ..*b }).collect();
            let m = evaluate(&gt, &pred, 0.5);
            prop_assert_eq!(m.matches, gt.len() as u64);
            prop_assert_eq!(m.id_switches, 0);
            prop_assert_eq!(m.idtp, gt.len() as u64);
        }
    }
}
