//! Per zone and interval: occupancy (the share of time at least one vehicle is in the zone) and
//! the queue (how many vehicles are in it, and how long a stretch of road they cover), computed
//! per open interval: an interval's rows are made when it is closed, and only the queues of the
//! open intervals and the visits that reach into them are kept.

use super::ZoneVisit;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One zone over one interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZoneInterval {
    /// Zone name.
    pub zone: String,
    /// Start of the interval, seconds of stream time (a multiple of the interval).
    pub start_s: f64,
    /// End of the interval, seconds.
    pub end_s: f64,
    /// Share of the interval at least one vehicle is in the zone, percent: the union of the
    /// visits' `[enter_s, leave_s]` within the interval over the interval's length.
    pub occupancy_pct: f64,
    /// Most vehicles in the zone in one frame of the interval.
    pub queue_max: u32,
    /// Mean number of vehicles in the zone over the frames of the interval.
    pub queue_mean: f64,
    /// Longest queue in one frame, metres: the largest ground distance between two points of
    /// the outlines (box bottom corners and top centre, the box taken as lying on the road as
    /// the measures take it) of the vehicles in the zone; one vehicle alone gives about its
    /// length. Point calibrations only.
    pub queue_max_m: Option<f64>,
}

#[derive(Debug, Clone, Copy, Default)]
struct Queue {
    sum: u64,
    max: u32,
    max_m: f64,
}

/// The queues of one open interval.
#[derive(Debug, Clone, Default)]
struct OpenInterval {
    frames: u64,
    /// Per zone (config order), once a vehicle was in it.
    zones: BTreeMap<usize, Queue>,
}

/// A closed interval's row, and whether any visit reached into it (see
/// [`QueueAccumulator::finish`]).
#[derive(Debug, Clone)]
struct Row {
    row: ZoneInterval,
    visited: bool,
}

/// Accumulates the per-frame queues of every zone and the visits' time spans, and makes the rows
/// of each interval when it is closed.
#[derive(Debug, Clone, Default)]
pub(crate) struct QueueAccumulator {
    open: BTreeMap<i64, OpenInterval>,
    /// Per zone: the spans `[enter_s, leave_s]` of the visits added that may reach into an open
    /// interval, by entry time.
    spans: Vec<Vec<(f64, f64)>>,
    /// Per zone: whether a visit was ever added (see [`QueueAccumulator::finish`]).
    visited: Vec<bool>,
    /// Index of the next interval to close (the first frame's until one is closed).
    next: Option<i64>,
    closed_any: bool,
    /// Per zone, the rows of the closed intervals.
    rows: Vec<Vec<Row>>,
    /// Frames and visits that came for an interval already closed.
    late: u64,
}

impl QueueAccumulator {
    /// An accumulator over `zones` zones.
    pub(crate) fn new(zones: usize) -> Self {
        Self {
            spans: vec![Vec::new(); zones],
            visited: vec![false; zones],
            rows: vec![Vec::new(); zones],
            ..Self::default()
        }
    }

    /// One frame at `pts`: per zone, the vehicles in it and their ends on the ground (empty
    /// without a point calibration).
    pub(crate) fn frame(&mut self, pts: f64, interval_s: f64, zones: &[(u32, Vec<[f64; 2]>)]) {
        let k = (pts / interval_s).floor() as i64;
        if !self.closed_any {
            self.next = Some(self.next.map_or(k, |n| n.min(k)));
        } else if self.next.is_some_and(|n| k < n) {
            self.late += 1;
        }
        let open = self.open.entry(k).or_default();
        open.frames += 1;
        for (z, (count, ends)) in zones.iter().enumerate() {
            if *count == 0 {
                continue;
            }
            let q = open.zones.entry(z).or_default();
            q.sum += *count as u64;
            q.max = q.max.max(*count);
            q.max_m = q.max_m.max(extent(ends));
        }
    }

    /// Adds a visit to zone `z` (visits come in order of entry time).
    pub(crate) fn visit(&mut self, z: usize, v: &ZoneVisit, interval_s: f64) {
        if let Some(n) = self.next.filter(|_| self.closed_any)
            && v.enter_s <= n as f64 * interval_s
        {
            self.late += 1;
        }
        self.visited[z] = true;
        self.spans[z].push((v.enter_s, v.leave_s));
    }

    /// Closes the intervals that no frame or visit still to come can fall in, given that every
    /// frame and visit still to come is at or after `watermark` (stream time, seconds).
    pub(crate) fn close_before(
        &mut self,
        watermark: f64,
        names: &[String],
        interval_s: f64,
        metric: bool,
    ) {
        let limit = (watermark / interval_s).floor() as i64;
        while let Some(k) = self.next {
            if k >= limit || (k + 1) as f64 * interval_s >= watermark {
                break;
            }
            self.close(k, names, interval_s, metric);
        }
    }

    fn close(&mut self, k: i64, names: &[String], interval_s: f64, metric: bool) {
        let (t0, t1) = (k as f64 * interval_s, (k + 1) as f64 * interval_s);
        let open = self.open.remove(&k).unwrap_or_default();
        for (z, name) in names.iter().enumerate() {
            // The visits reaching into [t0, t1]: their union's pieces and sums are those of the
            // union of all the zone's visits (visits that do not reach in add nothing).
            let reaching = self.spans[z]
                .iter()
                .filter(|&&(a, b)| b >= t0 && a <= t1)
                .copied();
            let stays = union(reaching);
            let covered: f64 = stays
                .iter()
                .map(|&(a, b)| (b.min(t1) - a.max(t0)).max(0.0))
                .sum();
            let q = open.zones.get(&z).copied().unwrap_or_default();
            self.rows[z].push(Row {
                row: ZoneInterval {
                    zone: name.clone(),
                    start_s: t0,
                    end_s: t1,
                    occupancy_pct: 100.0 * covered / interval_s,
                    queue_max: q.max,
                    queue_mean: if open.frames == 0 {
                        0.0
                    } else {
                        q.sum as f64 / open.frames as f64
                    },
                    queue_max_m: metric.then_some(q.max_m),
                },
                visited: !stays.is_empty(),
            });
            // What may still reach into the next interval, which starts at `t1`.
            self.spans[z].retain(|&(_, b)| b >= t1);
        }
        self.next = Some(k + 1);
        self.closed_any = true;
    }

    /// Closes the intervals up to the one holding `last` (the last frame's stream time; `0`
    /// without frames) and returns the rows of every zone (config order) and interval, empty
    /// intervals included.
    pub(crate) fn finish(
        mut self,
        names: &[String],
        last: f64,
        interval_s: f64,
        metric: bool,
    ) -> Vec<ZoneInterval> {
        let end = (last / interval_s).floor() as i64;
        if self.next.is_none() {
            self.next = Some(end);
        }
        while let Some(k) = self.next {
            if k > end {
                break;
            }
            self.close(k, names, interval_s, metric);
        }
        // An interval no visit reached into has the occupancy of an empty sum when its zone was
        // never visited, and a sum of zeros (+0) when it was: as the sum over all the zone's
        // visits gives.
        let empty = 100.0 * std::iter::empty::<f64>().sum::<f64>() / interval_s;
        let mut out = Vec::new();
        for (z, rows) in self.rows.into_iter().enumerate() {
            for mut r in rows {
                if !r.visited {
                    r.row.occupancy_pct = if self.visited[z] { 0.0 } else { empty };
                }
                out.push(r.row);
            }
        }
        out
    }

    /// Frames and visits that came for an interval already closed (their queues and occupancy
    /// are missing from its rows; zero when stream times increase).
    pub(crate) fn late(&self) -> u64 {
        self.late
    }

    /// Open intervals and kept visit spans (for tests of the memory bound).
    pub(crate) fn held(&self) -> usize {
        self.open.len() + self.spans.iter().map(Vec::len).sum::<usize>()
    }
}

/// The largest distance between two of `points`.
fn extent(points: &[[f64; 2]]) -> f64 {
    let mut best = 0.0f64;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            best = best.max(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt());
        }
    }
    best
}

/// The union of the time spans, as disjoint sorted spans.
fn union(spans: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let mut spans: Vec<(f64, f64)> = spans.collect();
    spans.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(spans.len());
    for (a, b) in spans {
        match out.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => out.push((a, b)),
        }
    }
    out
}
