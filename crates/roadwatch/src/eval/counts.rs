//! Counting-line evaluation: counted crossings against true ones, per (line, lane, direction).
//!
//! # Truth format
//! The testkit's crossings JSON, read with serde into [`CountTruth`]:
//! `{"lines": {"NAME": [x1, y1, x2, y2]}, "crossings": [{"line": "NAME", "frame": F, "lane": L,
//! "direction": "down", "track": T}]}`. Frames are 0-based, like roadwatch's frame indices
//! ([`crate::frame::FrameMeta`]); `track` (the true vehicle id) is optional.
//!
//! # Scores
//! For each (line, lane, direction) seen in the truth or in the predictions:
//! - the true and the counted totals, and the count error `(counted - true) / true * 100` percent.
//!   When `true = 0` the denominator is taken as 1, so each spurious count adds 100% (and an empty
//!   row with no counts scores 0%);
//! - event-level matching: a counted crossing matches a true one of the same line, lane and
//!   direction whose frame is within `± tolerance_frames`, each used at most once, with the largest
//!   number of matched pairs (see [`evaluate_counts`] for why the greedy used is optimal). Matched
//!   pairs are true positives, unmatched counted crossings false positives (double counts among
//!   them), unmatched true ones false negatives. `precision = TP / counted`, `recall = TP / true`,
//!   `F1 = 2 TP / (2 TP + FP + FN)`; a ratio whose denominator is 0 is 1 (nothing to find, or
//!   nothing claimed, is no error).
//!
//! Totals per line (over its lanes and directions) and overall add the rows' TP, FP and FN; their
//! count error is that of the summed totals (errors of opposite sign cancel), and
//! `abs_count_error` sums the rows' `|counted - true|` for the view without cancelling.

use crate::records::Crossing;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

/// Default matching tolerance, frames (roadwatch choice: a crossing is reported in the frame where
/// the track's reference point passes the line; a detection lagging by up to 5 frames at 30 fps,
/// a sixth of a second, is still the same event).
pub const DEFAULT_TOLERANCE_FRAMES: u64 = 5;

/// Ground truth for the counting lines, as the testkit writes it.
///
/// Reading is strict, so that a mistyped file is not scored as "no crossings": `crossings` is
/// required (an empty list is a truth with none), unknown keys are errors (here and in each
/// crossing).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CountTruth {
    /// Counting lines by name: `[x1, y1, x2, y2]` in frame pixels (optional).
    #[serde(default)]
    pub lines: BTreeMap<String, [f32; 4]>,
    /// True crossings, in any order.
    pub crossings: Vec<TruthCrossing>,
}

/// One true crossing of a counting line.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthCrossing {
    /// Name of the counting line.
    pub line: String,
    /// Frame index (0-based, like roadwatch's frame indices) in which the vehicle crossed.
    pub frame: u64,
    /// Lane along the line, 0-based from the line's first point.
    pub lane: u32,
    /// Direction name.
    pub direction: String,
    /// True vehicle id, when known.
    #[serde(default)]
    pub track: Option<u64>,
}

impl CountTruth {
    /// Scores `predicted` against these crossings: [`evaluate_counts`] on `self.crossings`.
    pub fn evaluate(&self, predicted: &[Crossing], tolerance_frames: u64) -> CountReport {
        evaluate_counts(&self.crossings, predicted, tolerance_frames)
    }
}

/// Counts and event-level scores of one row, one line or everything.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CountStats {
    /// True crossings.
    pub true_count: u64,
    /// Counted (predicted) crossings.
    pub counted: u64,
    /// Counted crossings matched to a true one (TP).
    pub matched: u64,
    /// Counted crossings left unmatched (FP).
    pub false_positives: u64,
    /// True crossings left unmatched (FN).
    pub false_negatives: u64,
    /// `(counted - true) / max(true, 1) * 100`, percent.
    pub count_error_percent: f64,
    /// Sum over rows of `|counted - true|` (for a row, its own `|counted - true|`).
    pub abs_count_error: u64,
    /// `TP / counted`, 1 when nothing was counted.
    pub precision: f64,
    /// `TP / true`, 1 when there was nothing to count.
    pub recall: f64,
    /// `2 TP / (2 TP + FP + FN)`, 1 when all three are 0.
    pub f1: f64,
}

impl CountStats {
    fn from_parts(true_count: u64, counted: u64, matched: u64, abs_count_error: u64) -> CountStats {
        let false_positives = counted - matched;
        let false_negatives = true_count - matched;
        let or_one = |num: u64, den: u64| {
            if den == 0 {
                1.0
            } else {
                num as f64 / den as f64
            }
        };
        CountStats {
            true_count,
            counted,
            matched,
            false_positives,
            false_negatives,
            count_error_percent: (counted as f64 - true_count as f64) / (true_count.max(1) as f64)
                * 100.0,
            abs_count_error,
            precision: or_one(matched, counted),
            recall: or_one(matched, true_count),
            f1: or_one(2 * matched, 2 * matched + false_positives + false_negatives),
        }
    }

    fn sum<'a>(rows: impl Iterator<Item = &'a CountStats>) -> CountStats {
        let (mut t, mut c, mut m, mut a) = (0, 0, 0, 0);
        for r in rows {
            t += r.true_count;
            c += r.counted;
            m += r.matched;
            a += r.abs_count_error;
        }
        CountStats::from_parts(t, c, m, a)
    }
}

/// Scores of one (line, lane, direction).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CountRow {
    /// Counting line name.
    pub line: String,
    /// Lane, 0-based.
    pub lane: u32,
    /// Direction name.
    pub direction: String,
    /// Counts and scores.
    #[serde(flatten)]
    pub stats: CountStats,
}

/// Totals of one counting line over its lanes and directions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LineTotal {
    /// Counting line name.
    pub line: String,
    /// Counts and scores.
    #[serde(flatten)]
    pub stats: CountStats,
}

/// A matched pair of crossings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CountMatch {
    /// Counting line name.
    pub line: String,
    /// Lane.
    pub lane: u32,
    /// Direction name.
    pub direction: String,
    /// Frame of the true crossing.
    pub true_frame: u64,
    /// Frame of the counted crossing.
    pub counted_frame: u64,
    /// True vehicle id, when known.
    pub true_track: Option<u64>,
    /// Track that was counted.
    pub counted_track: u64,
}

/// Result of [`evaluate_counts`]: rows sorted by (line, lane, direction), lines by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CountReport {
    /// Matching tolerance used, frames.
    pub tolerance_frames: u64,
    /// One row per (line, lane, direction) present in the truth or the predictions.
    pub rows: Vec<CountRow>,
    /// Totals per line.
    pub lines: Vec<LineTotal>,
    /// Totals over everything.
    pub overall: CountStats,
    /// Matched pairs, in row order then by frame.
    pub matches: Vec<CountMatch>,
    /// True crossings left unmatched, in row order then by frame.
    pub missed: Vec<TruthCrossing>,
    /// Counted crossings left unmatched, in row order then by frame.
    pub extra: Vec<Crossing>,
}

type Key = (String, u32, String);

/// Scores counted crossings against true ones (definitions in the [module docs](self)).
///
/// # Matching
/// Within a row, true crossing `t` and counted crossing `c` may pair when `|t - c| <= tolerance`,
/// i.e. `c` lies in the interval `[t - tol, t + tol]`. All intervals have the same width, so
/// sorting them by start also sorts them by end. Counted crossings are taken in increasing frame
/// order; each is paired with the earliest unmatched true crossing whose interval still contains it
/// (true crossings whose interval ended before it are dropped for good). This is the classic
/// earliest-deadline greedy for matching points to intervals, and it is optimal: take an optimal
/// matching that agrees with the greedy on the first `k` counted crossings and differs on the next,
/// `c`. If the greedy pairs `c` with `t` and the optimum leaves `c` unpaired, pair `c` with `t`
/// instead (dropping `t`'s partner, if any): no fewer pairs. If the optimum pairs `c` with `t' != t`,
/// then `t <= t'` (greedy took the earliest) and `t`'s interval ends no later than `t'`'s; if `t`
/// has a partner `c'` in the optimum, `c' >= c` and `c' <= t + tol <= t' + tol`, and
/// `c' >= c >= t' - tol`, so swapping to `c-t`, `c'-t'` keeps both pairs valid. If the greedy leaves
/// `c` unpaired, every interval containing `c` is taken by earlier counted crossings in both. By
/// induction the greedy matching is as large as an optimal one. Ties in frame keep input order,
/// so the result is deterministic.
///
/// ```
/// use roadwatch::Crossing;
/// use roadwatch::eval::counts::{DEFAULT_TOLERANCE_FRAMES, TruthCrossing, evaluate_counts};
///
/// let truth = |frame| TruthCrossing {
///     line: "main".into(), frame, lane: 0, direction: "down".into(), track: None,
/// };
/// let counted = |track_id, frame| Crossing {
///     track_id, line: "main".into(), lane: 0, direction: "down".into(), frame,
///     pts_seconds: frame as f64 / 25.0,
/// };
/// // Two true vehicles; one counted 2 frames late, one missed, one counted that is not there.
/// let report = evaluate_counts(
///     &[truth(100), truth(300)],
///     &[counted(1, 102), counted(2, 500)],
///     DEFAULT_TOLERANCE_FRAMES,
/// );
/// let o = &report.overall;
/// assert_eq!((o.true_count, o.counted, o.matched), (2, 2, 1));
/// assert_eq!((o.false_positives, o.false_negatives), (1, 1));
/// assert_eq!(o.count_error_percent, 0.0); // the totals agree, the events do not
/// assert_eq!(o.f1, 0.5);
/// ```
pub fn evaluate_counts(
    truth: &[TruthCrossing],
    predicted: &[Crossing],
    tolerance_frames: u64,
) -> CountReport {
    let mut groups: BTreeMap<Key, (Vec<&TruthCrossing>, Vec<&Crossing>)> = BTreeMap::new();
    for t in truth {
        groups
            .entry((t.line.clone(), t.lane, t.direction.clone()))
            .or_default()
            .0
            .push(t);
    }
    for c in predicted {
        groups
            .entry((c.line.clone(), c.lane, c.direction.clone()))
            .or_default()
            .1
            .push(c);
    }

    let mut rows = Vec::with_capacity(groups.len());
    let mut matches = Vec::new();
    let mut missed = Vec::new();
    let mut extra = Vec::new();
    for ((line, lane, direction), (mut ts, mut cs)) in groups {
        ts.sort_by_key(|t| t.frame); // stable
        cs.sort_by_key(|c| c.frame);
        let pairs = match_in_time(
            &ts.iter().map(|t| t.frame).collect::<Vec<_>>(),
            &cs.iter().map(|c| c.frame).collect::<Vec<_>>(),
            tolerance_frames,
        );
        let mut t_used = vec![false; ts.len()];
        let mut c_used = vec![false; cs.len()];
        for &(ti, ci) in &pairs {
            t_used[ti] = true;
            c_used[ci] = true;
            matches.push(CountMatch {
                line: line.clone(),
                lane,
                direction: direction.clone(),
                true_frame: ts[ti].frame,
                counted_frame: cs[ci].frame,
                true_track: ts[ti].track,
                counted_track: cs[ci].track_id,
            });
        }
        missed.extend(
            ts.iter()
                .zip(&t_used)
                .filter(|(_, u)| !**u)
                .map(|(t, _)| (*t).clone()),
        );
        extra.extend(
            cs.iter()
                .zip(&c_used)
                .filter(|(_, u)| !**u)
                .map(|(c, _)| (*c).clone()),
        );
        let (t, c) = (ts.len() as u64, cs.len() as u64);
        rows.push(CountRow {
            line,
            lane,
            direction,
            stats: CountStats::from_parts(t, c, pairs.len() as u64, t.abs_diff(c)),
        });
    }

    let mut lines = Vec::new();
    let mut i = 0;
    while i < rows.len() {
        let mut j = i;
        while j < rows.len() && rows[j].line == rows[i].line {
            j += 1;
        }
        lines.push(LineTotal {
            line: rows[i].line.clone(),
            stats: CountStats::sum(rows[i..j].iter().map(|r| &r.stats)),
        });
        i = j;
    }
    let overall = CountStats::sum(rows.iter().map(|r| &r.stats));
    CountReport {
        tolerance_frames,
        rows,
        lines,
        overall,
        matches,
        missed,
        extra,
    }
}

/// Maximum matching of sorted `counted` frames to sorted `truth` frames within `± tol`
/// (greedy argued in [`evaluate_counts`]). Returns `(truth index, counted index)` pairs.
fn match_in_time(truth: &[u64], counted: &[u64], tol: u64) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    let mut next = 0; // first truth not yet used or dropped
    for (ci, &c) in counted.iter().enumerate() {
        while next < truth.len() && truth[next].saturating_add(tol) < c {
            next += 1; // its interval ended before c (and before every later counted crossing)
        }
        if next < truth.len() && truth[next] <= c.saturating_add(tol) {
            pairs.push((next, ci));
            next += 1;
        }
    }
    pairs
}

impl CountReport {
    /// A plain-text table for the command line: one row per (line, lane, direction), then the line
    /// totals and the overall total.
    pub fn to_table(&self) -> String {
        let header = [
            "line",
            "lane",
            "direction",
            "true",
            "counted",
            "error%",
            "TP",
            "FP",
            "FN",
            "precision",
            "recall",
            "F1",
        ];
        let stats_cells = |s: &CountStats| {
            vec![
                s.true_count.to_string(),
                s.counted.to_string(),
                format!("{:+.1}", s.count_error_percent),
                s.matched.to_string(),
                s.false_positives.to_string(),
                s.false_negatives.to_string(),
                format!("{:.3}", s.precision),
                format!("{:.3}", s.recall),
                format!("{:.3}", s.f1),
            ]
        };
        let mut table: Vec<Vec<String>> = vec![header.iter().map(|h| h.to_string()).collect()];
        for r in &self.rows {
            let mut row = vec![r.line.clone(), r.lane.to_string(), r.direction.clone()];
            row.extend(stats_cells(&r.stats));
            table.push(row);
        }
        for l in &self.lines {
            let mut row = vec![l.line.clone(), "all".into(), "all".into()];
            row.extend(stats_cells(&l.stats));
            table.push(row);
        }
        let mut row = vec!["TOTAL".to_string(), "all".into(), "all".into()];
        row.extend(stats_cells(&self.overall));
        table.push(row);

        let widths: Vec<usize> = (0..header.len())
            .map(|c| table.iter().map(|r| r[c].len()).max().unwrap_or(0))
            .collect();
        let mut out = format!("tolerance: ±{} frames\n", self.tolerance_frames);
        let body_rows = self.rows.len();
        for (i, row) in table.iter().enumerate() {
            if i == 1 || i == 1 + body_rows {
                let rule: Vec<String> = widths.iter().map(|w| "-".repeat(*w)).collect();
                out.push_str(&rule.join("  "));
                out.push('\n');
            }
            let cells: Vec<String> = row
                .iter()
                .zip(&widths)
                .enumerate()
                .map(|(c, (cell, w))| {
                    if c < 3 {
                        format!("{cell:<w$}")
                    } else {
                        format!("{cell:>w$}")
                    }
                })
                .collect();
            out.push_str(cells.join("  ").trim_end());
            out.push('\n');
        }
        out
    }
}

impl fmt::Display for CountReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.to_table())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn truth(line: &str, lane: u32, dir: &str, frame: u64) -> TruthCrossing {
        TruthCrossing {
            line: line.into(),
            frame,
            lane,
            direction: dir.into(),
            track: None,
        }
    }

    fn counted(line: &str, lane: u32, dir: &str, frame: u64) -> Crossing {
        Crossing {
            track_id: frame,
            line: line.into(),
            lane,
            direction: dir.into(),
            frame,
            pts_seconds: frame as f64 / 30.0,
        }
    }

    #[test]
    fn exact_counts_score_perfectly() {
        // Two crossings in lane 0, one in lane 1, counted in the same frames:
        // each row TP = true = counted, error 0%, P = R = F1 = 1.
        let t = vec![
            truth("a", 0, "down", 10),
            truth("a", 0, "down", 40),
            truth("a", 1, "down", 20),
        ];
        let c = vec![
            counted("a", 1, "down", 20),
            counted("a", 0, "down", 40),
            counted("a", 0, "down", 10),
        ];
        let r = evaluate_counts(&t, &c, 0);
        assert_eq!(r.rows.len(), 2);
        assert_eq!(
            (
                r.rows[0].lane,
                r.rows[0].stats.true_count,
                r.rows[0].stats.matched
            ),
            (0, 2, 2)
        );
        assert_eq!(
            (
                r.rows[1].lane,
                r.rows[1].stats.true_count,
                r.rows[1].stats.matched
            ),
            (1, 1, 1)
        );
        assert_eq!(r.lines.len(), 1);
        let o = &r.overall;
        assert_eq!(
            (
                o.true_count,
                o.counted,
                o.matched,
                o.false_positives,
                o.false_negatives
            ),
            (3, 3, 3, 0, 0)
        );
        assert_eq!(
            (o.count_error_percent, o.precision, o.recall, o.f1),
            (0.0, 1.0, 1.0, 1.0)
        );
        assert!(r.missed.is_empty() && r.extra.is_empty());
        assert_eq!(r.matches.len(), 3);
    }

    #[test]
    fn tolerance_is_inclusive() {
        // True at 100; counted at 103 with tolerance 3 matches (|3| <= 3) ...
        let t = vec![truth("a", 0, "down", 100)];
        let r = evaluate_counts(&t, &[counted("a", 0, "down", 103)], 3);
        assert_eq!(r.overall.matched, 1);
        let r = evaluate_counts(&t, &[counted("a", 0, "down", 97)], 3);
        assert_eq!(r.overall.matched, 1);
        // ... at 104 it does not: TP 0, FP 1, FN 1; counts agree (error 0%) but F1 = 0.
        let r = evaluate_counts(&t, &[counted("a", 0, "down", 104)], 3);
        let o = &r.overall;
        assert_eq!((o.matched, o.false_positives, o.false_negatives), (0, 1, 1));
        assert_eq!(
            (o.count_error_percent, o.precision, o.recall, o.f1),
            (0.0, 0.0, 0.0, 0.0)
        );
        assert_eq!(r.missed, t);
        assert_eq!(r.extra.len(), 1);
    }

    #[test]
    fn double_count() {
        // One true crossing at 50, counted twice (50 and 52), tolerance 5: one TP, one FP.
        // Error (2 - 1) / 1 = +100%; P = 1/2, R = 1, F1 = 2 / (2 + 1 + 0) = 2/3.
        let t = vec![truth("a", 0, "down", 50)];
        let c = vec![counted("a", 0, "down", 50), counted("a", 0, "down", 52)];
        let r = evaluate_counts(&t, &c, 5);
        let s = &r.rows[0].stats;
        assert_eq!(
            (
                s.true_count,
                s.counted,
                s.matched,
                s.false_positives,
                s.false_negatives
            ),
            (1, 2, 1, 1, 0)
        );
        assert_eq!(s.count_error_percent, 100.0);
        assert_eq!((s.precision, s.recall), (0.5, 1.0));
        assert!((s.f1 - 2.0 / 3.0).abs() < 1e-12);
        // The earlier count is the match; the later one is extra.
        assert_eq!(r.matches[0].counted_frame, 50);
        assert_eq!(r.extra[0].frame, 52);
    }

    #[test]
    fn missing_lane_and_spurious_lane() {
        // Truth: lane 0 x2, lane 1 x1 (line "a", down). Counted: lane 0 x2 (exact), nothing in
        // lane 1, one in lane 2 (a lane with no truth).
        // Row lane 1: true 1, counted 0 -> error -100%, P = 1 (nothing claimed), R = 0, F1 = 0.
        // Row lane 2: true 0, counted 1 -> error (1 - 0)/max(0, 1) = +100%, P = 0, R = 1, F1 = 0.
        // Line total: true 3, counted 3 -> error 0% (cancelled), abs error 2; TP 2, FP 1, FN 1:
        // P = R = 2/3, F1 = 4 / 6.
        let t = vec![
            truth("a", 0, "down", 10),
            truth("a", 0, "down", 30),
            truth("a", 1, "down", 20),
        ];
        let c = vec![
            counted("a", 0, "down", 10),
            counted("a", 0, "down", 30),
            counted("a", 2, "down", 20),
        ];
        let r = evaluate_counts(&t, &c, 2);
        assert_eq!(
            r.rows.iter().map(|x| x.lane).collect::<Vec<_>>(),
            vec![0, 1, 2]
        );
        let l1 = &r.rows[1].stats;
        assert_eq!(
            (l1.true_count, l1.counted, l1.count_error_percent),
            (1, 0, -100.0)
        );
        assert_eq!((l1.precision, l1.recall, l1.f1), (1.0, 0.0, 0.0));
        let l2 = &r.rows[2].stats;
        assert_eq!(
            (l2.true_count, l2.counted, l2.count_error_percent),
            (0, 1, 100.0)
        );
        assert_eq!((l2.precision, l2.recall, l2.f1), (0.0, 1.0, 0.0));
        let line = &r.lines[0].stats;
        assert_eq!(
            (
                line.true_count,
                line.counted,
                line.count_error_percent,
                line.abs_count_error
            ),
            (3, 3, 0.0, 2)
        );
        assert_eq!(
            (line.matched, line.false_positives, line.false_negatives),
            (2, 1, 1)
        );
        assert!((line.precision - 2.0 / 3.0).abs() < 1e-12 && (line.f1 - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(r.overall, *line);
    }

    #[test]
    fn direction_and_line_must_agree() {
        // Same frame, wrong direction or wrong line: no match.
        // Rows: (a,0,down) true 1; (a,0,up) counted 1; (b,0,down) counted 1.
        let t = vec![truth("a", 0, "down", 10)];
        let c = vec![counted("a", 0, "up", 10), counted("b", 0, "down", 10)];
        let r = evaluate_counts(&t, &c, 5);
        assert_eq!(r.rows.len(), 3);
        assert_eq!(r.overall.matched, 0);
        assert_eq!(
            r.lines.iter().map(|l| l.line.as_str()).collect::<Vec<_>>(),
            vec!["a", "b"]
        );
        // Line a: true 1, counted 1 (error 0%), both unmatched.
        let a = &r.lines[0].stats;
        assert_eq!(
            (a.true_count, a.counted, a.matched, a.count_error_percent),
            (1, 1, 0, 0.0)
        );
        // Line b: true 0, counted 1 -> +100%.
        assert_eq!(r.lines[1].stats.count_error_percent, 100.0);
        // Overall: true 1, counted 2 -> +100%; P = 0, R = 0, F1 = 0.
        assert_eq!((r.overall.count_error_percent, r.overall.f1), (100.0, 0.0));
    }

    #[test]
    fn greedy_takes_the_earliest_deadline() {
        // Truth at 10 and 14, tolerance 3; counted at 12 and 16.
        // 12 may pair with 10 or 14; 16 only with 14. Pairing 12-10 and 16-14 gives 2 matches
        // (a nearest-first choice of 12-14 would give 1).
        let t = vec![truth("a", 0, "down", 14), truth("a", 0, "down", 10)];
        let c = vec![counted("a", 0, "down", 16), counted("a", 0, "down", 12)];
        let r = evaluate_counts(&t, &c, 3);
        assert_eq!(r.overall.matched, 2);
        let pairs: Vec<(u64, u64)> = r
            .matches
            .iter()
            .map(|m| (m.true_frame, m.counted_frame))
            .collect();
        assert_eq!(pairs, vec![(10, 12), (14, 16)]);
    }

    #[test]
    fn empty_everything() {
        let r = evaluate_counts(&[], &[], 5);
        assert!(r.rows.is_empty() && r.lines.is_empty());
        let o = &r.overall;
        assert_eq!(
            (o.count_error_percent, o.precision, o.recall, o.f1),
            (0.0, 1.0, 1.0, 1.0)
        );
    }

    #[test]
    fn truth_json_reads_the_testkit_format() {
        let json = r#"{"lines": {"north": [0, 120, 320, 120]},
            "crossings": [{"line": "north", "frame": 7, "lane": 1, "direction": "down", "track": 3},
                          {"line": "north", "frame": 9, "lane": 0, "direction": "up"}]}"#;
        let t: CountTruth = serde_json::from_str(json).unwrap();
        assert_eq!(t.lines["north"], [0.0, 120.0, 320.0, 120.0]);
        assert_eq!(
            t.crossings[0],
            TruthCrossing {
                track: Some(3),
                ..truth("north", 1, "down", 7)
            }
        );
        assert_eq!(t.crossings[1], truth("north", 0, "up", 9));
        let r = t.evaluate(&[counted("north", 1, "down", 8)], 1);
        assert_eq!((r.overall.matched, r.matches[0].true_track), (1, Some(3)));
    }

    #[test]
    fn truth_json_is_read_strictly() {
        let read = serde_json::from_str::<CountTruth>;
        let err = read(r#"{"lines": {}, "crosings": []}"#).unwrap_err();
        assert!(err.to_string().contains("crosings"), "{err}");
        let err = read(r#"{"lines": {}}"#).unwrap_err();
        assert!(err.to_string().contains("crossings"), "{err}");
        let err = read(
            r#"{"crossings": [{"line": "a", "frame": 1, "lane": 0,
            "direction": "up", "frmae": 2}]}"#,
        )
        .unwrap_err();
        assert!(err.to_string().contains("frmae"), "{err}");
        assert_eq!(read(r#"{"crossings": []}"#).unwrap(), CountTruth::default());
    }

    #[test]
    fn table_has_rows_and_totals() {
        let t = vec![truth("a", 0, "down", 10), truth("a", 1, "up", 20)];
        let c = vec![counted("a", 0, "down", 11)];
        let table = evaluate_counts(&t, &c, 2).to_table();
        let lines: Vec<&str> = table.lines().collect();
        // tolerance, header, rule, 2 rows, rule, 1 line total, TOTAL.
        assert_eq!(lines.len(), 8, "{table}");
        assert!(
            lines[1].starts_with("line") && lines[7].starts_with("TOTAL"),
            "{table}"
        );
        assert!(lines[4].contains("-100.0"), "{table}");
    }

    /// Maximum bipartite matching by augmenting paths (Kuhn), the obvious reference.
    fn max_matching(truth: &[u64], counted: &[u64], tol: u64) -> usize {
        fn augment(
            c: usize,
            truth: &[u64],
            counted: &[u64],
            tol: u64,
            seen: &mut [bool],
            owner: &mut [Option<usize>],
        ) -> bool {
            for t in 0..truth.len() {
                if truth[t].abs_diff(counted[c]) <= tol && !seen[t] {
                    seen[t] = true;
                    if owner[t].is_none_or(|o| augment(o, truth, counted, tol, seen, owner)) {
                        owner[t] = Some(c);
                        return true;
                    }
                }
            }
            false
        }
        let mut owner = vec![None; truth.len()];
        (0..counted.len())
            .filter(|&c| {
                augment(
                    c,
                    truth,
                    counted,
                    tol,
                    &mut vec![false; truth.len()],
                    &mut owner,
                )
            })
            .count()
    }

    proptest! {
        #[test]
        fn greedy_matching_is_maximum(
            mut truth in proptest::collection::vec(0u64..60, 0..12),
            mut counted in proptest::collection::vec(0u64..60, 0..12),
            tol in 0u64..8,
        ) {
            truth.sort_unstable();
            counted.sort_unstable();
            let pairs = match_in_time(&truth, &counted, tol);
            for &(t, c) in &pairs {
                prop_assert!(truth[t].abs_diff(counted[c]) <= tol);
            }
            let mut ts: Vec<usize> = pairs.iter().map(|p| p.0).collect();
            let mut cs: Vec<usize> = pairs.iter().map(|p| p.1).collect();
            ts.dedup();
            cs.dedup();
            prop_assert_eq!(ts.len(), pairs.len());
            prop_assert_eq!(cs.len(), pairs.len());
            prop_assert_eq!(pairs.len(), max_matching(&truth, &counted, tol));
        }
    }
}
