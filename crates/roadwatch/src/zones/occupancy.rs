//! Per zone and interval: occupancy (the share of time at least one vehicle is in the zone) and
//! the queue (how many vehicles are in it, and how long a stretch of road they cover).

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

/// Accumulates the per-frame queues of every zone.
#[derive(Debug, Clone, Default)]
pub(crate) struct QueueAccumulator {
    cells: BTreeMap<(usize, i64), Queue>,
    frames: BTreeMap<i64, u64>,
}

impl QueueAccumulator {
    /// One frame at `pts`: per zone, the vehicles in it and their ends on the ground (empty
    /// without a point calibration).
    pub(crate) fn frame(&mut self, pts: f64, interval_s: f64, zones: &[(u32, Vec<[f64; 2]>)]) {
        let k = (pts / interval_s).floor() as i64;
        *self.frames.entry(k).or_default() += 1;
        for (z, (count, ends)) in zones.iter().enumerate() {
            if *count == 0 {
                continue;
            }
            let q = self.cells.entry((z, k)).or_default();
            q.sum += *count as u64;
            q.max = q.max.max(*count);
            q.max_m = q.max_m.max(extent(ends));
        }
    }

    /// The rows of every zone (config order) and interval over the stream times `span`, empty
    /// intervals included.
    pub(crate) fn finish(
        &self,
        names: &[String],
        visits: &[ZoneVisit],
        span: (f64, f64),
        interval_s: f64,
        metric: bool,
    ) -> Vec<ZoneInterval> {
        let first = (span.0.min(span.1) / interval_s).floor() as i64;
        let last = (span.1.max(span.0) / interval_s).floor() as i64;
        let mut out = Vec::new();
        for (z, name) in names.iter().enumerate() {
            let stays = union(visits.iter().filter(|v| &v.zone == name));
            for k in first..=last {
                let (t0, t1) = (k as f64 * interval_s, (k + 1) as f64 * interval_s);
                let covered: f64 = stays
                    .iter()
                    .map(|&(a, b)| (b.min(t1) - a.max(t0)).max(0.0))
                    .sum();
                let q = self.cells.get(&(z, k)).copied().unwrap_or_default();
                let frames = self.frames.get(&k).copied().unwrap_or(0);
                out.push(ZoneInterval {
                    zone: name.clone(),
                    start_s: t0,
                    end_s: t1,
                    occupancy_pct: 100.0 * covered / interval_s,
                    queue_max: q.max,
                    queue_mean: if frames == 0 {
                        0.0
                    } else {
                        q.sum as f64 / frames as f64
                    },
                    queue_max_m: metric.then_some(q.max_m),
                });
            }
        }
        out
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

/// The union of the visits' time spans, as disjoint sorted spans.
fn union<'a>(visits: impl Iterator<Item = &'a ZoneVisit>) -> Vec<(f64, f64)> {
    let mut spans: Vec<(f64, f64)> = visits.map(|v| (v.enter_s, v.leave_s)).collect();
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
