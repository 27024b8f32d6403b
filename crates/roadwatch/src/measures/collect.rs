//! Streaming collection of a run's tracks into vehicle measures and interval rows, in memory
//! bounded however long the run: boxes are kept per open track and measured when the track ends;
//! a measured vehicle waits in a short reorder buffer until no vehicle can come before it, then
//! goes to the interval aggregation ([`IntervalAccumulator`]) and out to the caller
//! ([`MeasureCollector::drain_vehicles`]); an interval's rows are computed when it is closed.
//!
//! **The watermark.** A vehicle's place in the output is its first passage time (the first
//! spot's `time_s`), which is only known when its track ends. The watermark is the earliest time
//! a vehicle still to come may have: the smaller of the stream time less [`HOLD_BACK_S`] and, for
//! every open track that has crossed a line, its first box's and first crossing's times (its
//! passages lie between its boxes, or at a crossing's time). Vehicles before the watermark are
//! released in order, and intervals ending [`HOLD_BACK_S`] before it are closed (the further
//! hold-back covers detection-zone times, which start before the passage). A track that crossed and
//! stays in view holds the watermark back (and its vehicles in memory) until it ends; a
//! crossing counted more than [`HOLD_BACK_S`] after it happened would come too late for its
//! interval ([`MeasureCollector::late`] counts such passages; none in any scene we have).

use super::accumulate::IntervalAccumulator;
use super::vehicle::{TrackPoint, VehicleMeasure, measure_vehicle};
use super::{IntervalReport, MeasureContext};
use crate::records::{Crossing, FrameReport};
use std::collections::{BTreeMap, VecDeque};

/// How far behind the stream's time the watermark stays at least, seconds (roadwatch choice: a
/// crossing is counted within a few frames of the passage, when its track is confirmed or
/// inherits a parent's passage; two minutes is far more than that and holds back about two
/// minutes of vehicles, a few hundred kilobytes).
pub const HOLD_BACK_S: f64 = 120.0;

#[derive(Debug, Clone, Default)]
struct OpenTrack {
    points: Vec<TrackPoint>,
    crossings: Vec<Crossing>,
}

impl OpenTrack {
    /// The earliest passage time the track's vehicle may have, once it crossed.
    fn earliest(&self) -> Option<f64> {
        let first_box = self.points.first().map(|p| p.pts_seconds);
        let first_crossing = self
            .crossings
            .iter()
            .map(|c| c.pts_seconds)
            .min_by(f64::total_cmp)?;
        Some(first_box.map_or(first_crossing, |b| b.min(first_crossing)))
    }
}

/// Feeds on [`FrameReport`]s; gives the vehicle measures of every track that crossed a line, in
/// order of their first passage, and the interval aggregation ([`MeasureCollector::finish`]).
#[derive(Debug, Clone)]
pub struct MeasureCollector {
    ctx: MeasureContext,
    open: BTreeMap<u64, OpenTrack>,
    /// Measured vehicles after the watermark, by first passage time and track id.
    waiting: Vec<VehicleMeasure>,
    /// Released vehicles not yet drained, in order.
    ready: VecDeque<VehicleMeasure>,
    intervals: IntervalAccumulator,
    span: Option<(f64, f64)>,
    late_vehicles: u64,
    /// The sort key of the last vehicle released.
    released: Option<(f64, u64)>,
}

fn order_key(v: &VehicleMeasure) -> (f64, u64) {
    (
        v.spots.first().map_or(v.first_pts, |s| s.time_s),
        v.track_id,
    )
}

fn before(a: (f64, u64), b: (f64, u64)) -> bool {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).is_lt()
}

impl MeasureCollector {
    /// A collector measuring with `ctx`.
    pub fn new(ctx: MeasureContext) -> Self {
        Self {
            intervals: IntervalAccumulator::new(ctx.clone()),
            ctx,
            open: BTreeMap::new(),
            waiting: Vec::new(),
            ready: VecDeque::new(),
            span: None,
            late_vehicles: 0,
            released: None,
        }
    }

    /// The context measured with.
    pub fn context(&self) -> &MeasureContext {
        &self.ctx
    }

    /// Takes one frame's objects, crossings and ended tracks.
    pub fn frame(&mut self, report: &FrameReport) {
        let t = report.meta.pts_seconds;
        if self.span.is_none() {
            self.intervals.start_at(t);
        }
        self.span = Some(self.span.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
        for o in &report.objects {
            self.open
                .entry(o.track_id)
                .or_default()
                .points
                .push(TrackPoint {
                    pts_seconds: t,
                    bbox: o.bbox,
                });
        }
        for c in &report.crossings {
            self.open
                .entry(c.track_id)
                .or_default()
                .crossings
                .push(c.clone());
        }
        for e in &report.ended_tracks {
            self.close(e.id);
        }
        let watermark = self
            .open
            .values()
            .filter_map(OpenTrack::earliest)
            .fold(t - HOLD_BACK_S, f64::min);
        self.release(watermark);
    }

    fn close(&mut self, id: u64) {
        if let Some(track) = self.open.remove(&id)
            && !track.crossings.is_empty()
        {
            let v = measure_vehicle(&self.ctx, id, &track.points, &track.crossings);
            let key = order_key(&v);
            if self.released.is_some_and(|r| before(key, r)) {
                self.late_vehicles += 1;
            }
            let k = self.waiting.partition_point(|w| before(order_key(w), key));
            self.waiting.insert(k, v);
        }
    }

    /// Releases the vehicles before `watermark` and closes the intervals ending by then.
    fn release(&mut self, watermark: f64) {
        let n = self.waiting.partition_point(|w| order_key(w).0 < watermark);
        for v in self.waiting.drain(..n) {
            self.intervals.add(&v);
            self.released = Some(order_key(&v));
            self.ready.push_back(v);
        }
        // A vehicle's detection-zone time starts before its passage (by the zone and vehicle
        // length over its speed), so its occupancy may reach back into an earlier interval:
        // intervals close a further hold-back later than the vehicles are released.
        self.intervals.close_until(watermark - HOLD_BACK_S);
    }

    /// The vehicles released so far and not yet drained, in order of their first passage (then
    /// track id). A caller that drains after every frame holds no vehicle for long; one that
    /// never drains gets them all from [`MeasureCollector::finish`].
    pub fn drain_vehicles(&mut self) -> Vec<VehicleMeasure> {
        self.ready.drain(..).collect()
    }

    /// Vehicles and tracks held in memory: open tracks, measured vehicles waiting for the
    /// watermark or to be drained, and interval events (for tests of the memory bound).
    pub fn held(&self) -> usize {
        self.open.len() + self.waiting.len() + self.ready.len() + self.intervals.held()
    }

    /// Vehicles that ended after a vehicle following them was released, plus passages that came
    /// after their interval was closed: zero unless a crossing was counted more than
    /// [`HOLD_BACK_S`] after the passage. Such vehicles are out of order in the output, such
    /// passages missing from their interval's rows.
    pub fn late(&self) -> u64 {
        self.late_vehicles + self.intervals.late()
    }

    /// Measures the tracks still open, and returns the vehicles not drained yet (every vehicle
    /// when [`MeasureCollector::drain_vehicles`] was never called; by first passage time, then
    /// track id) and the intervals over the frames seen.
    pub fn finish(mut self) -> (Vec<VehicleMeasure>, IntervalReport) {
        let ids: Vec<u64> = self.open.keys().copied().collect();
        for id in ids {
            self.close(id);
        }
        let span = self.span.unwrap_or((0.0, 0.0));
        for v in self.waiting.drain(..) {
            self.intervals.add(&v);
            self.ready.push_back(v);
        }
        let report = self.intervals.finish(span.1);
        (self.ready.into_iter().collect(), report)
    }
}
