//! Streaming collection of a run's tracks into zone visits, trips, the OD matrix and the zone
//! intervals, in memory bounded however long the run (as the measures'
//! [`MeasureCollector`](crate::measures::MeasureCollector)): the boxes of each open track are kept
//! until it ends; its visits and trip then wait in a reorder buffer until no visit or trip can
//! come before them, and go out to the caller ([`ZoneCollector::drain_visits`],
//! [`ZoneCollector::drain_trips`]), the trips into the OD cells of their interval, the visits into
//! the occupancy of the intervals they reach into. An interval's OD cells and zone rows are made
//! when it is closed.
//!
//! **The watermark.** A visit's place in the output is its entry time, a trip's its origin's
//! entry time, known only when the track ends; both lie at or after the track's first usable
//! observation. The watermark is the smaller of the stream time less
//! [`HOLD_BACK_S`](crate::measures::HOLD_BACK_S) and every open track's first usable observation:
//! visits and trips before it are released in order, and an interval ending before it is closed.
//! The output is the same as when everything is kept until the end and sorted; stream times that
//! go back by more than the hold-back would put rows out of order ([`ZoneCollector::late`]).

use super::occupancy::QueueAccumulator;
use super::od::{OdMovement, Trip, trip};
use super::visits::{ZoneSample, ZoneVisit, track_visits};
use super::{ZoneContext, ZoneInterval};
use crate::measures::{HOLD_BACK_S, TrackPoint, measure_vehicle};
use crate::object::BBox;
use crate::records::FrameReport;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, VecDeque};

/// Everything measured in the zones of a run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ZoneReport {
    /// Zone names, in config order.
    pub zones: Vec<String>,
    /// Every visit, by entry time, track and zone.
    pub visits: Vec<ZoneVisit>,
    /// Every movement (a track that visited two zones or more), by start time and track.
    pub trips: Vec<Trip>,
    /// The OD matrix: non-empty cells per interval, origin, destination and class.
    pub movements: Vec<OdMovement>,
    /// Per zone (config order) and interval, empty intervals included.
    pub intervals: Vec<ZoneInterval>,
}

#[derive(Debug, Clone, Default)]
struct OpenTrack {
    points: Vec<TrackPoint>,
    samples: Vec<ZoneSample>,
}

/// An OD cell's key: interval index, origin, destination, class.
type Cell = (i64, String, String, String);

/// Feeds on [`FrameReport`]s; gives the visits and trips as they are released and the
/// [`ZoneReport`] (of what was not drained) at [`ZoneCollector::finish`].
#[derive(Debug, Clone)]
pub struct ZoneCollector {
    ctx: ZoneContext,
    names: Vec<String>,
    metric: bool,
    open: BTreeMap<u64, OpenTrack>,
    /// Visits after the watermark, by entry time, track and zone order.
    waiting_visits: Vec<(usize, ZoneVisit)>,
    /// Trips after the watermark, by start time and track.
    waiting_trips: Vec<Trip>,
    /// Released visits and trips not yet drained, in order.
    visits: VecDeque<ZoneVisit>,
    trips: VecDeque<Trip>,
    /// OD cells of the intervals not closed yet.
    cells: BTreeMap<Cell, u64>,
    movements: Vec<OdMovement>,
    queues: QueueAccumulator,
    span: Option<(f64, f64)>,
    /// Sort keys of the last visit and trip released.
    released_visit: Option<(f64, u64, usize)>,
    released_trip: Option<(f64, u64)>,
    late: u64,
}

/// Whether the box is cut by the frame's left, right or bottom border.
fn bottom_cut(b: &BBox, (w, h): (u32, u32)) -> bool {
    b.x == 0 || b.x + b.width >= w || b.y + b.height >= h
}

fn visit_key((z, v): &(usize, ZoneVisit)) -> (f64, u64, usize) {
    (v.enter_s, v.track_id, *z)
}

fn visit_before(a: (f64, u64, usize), b: (f64, u64, usize)) -> bool {
    a.0.total_cmp(&b.0)
        .then(a.1.cmp(&b.1))
        .then(a.2.cmp(&b.2))
        .is_lt()
}

fn trip_key(t: &Trip) -> (f64, u64) {
    (t.start_s, t.track_id)
}

fn trip_before(a: (f64, u64), b: (f64, u64)) -> bool {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).is_lt()
}

impl ZoneCollector {
    /// A collector measuring with `ctx`.
    pub fn new(ctx: ZoneContext) -> Self {
        let names: Vec<String> = ctx.zones.iter().map(|z| z.name.clone()).collect();
        let metric = ctx
            .measures
            .calibration
            .as_ref()
            .is_some_and(|c| c.ground().is_some());
        Self {
            queues: QueueAccumulator::new(names.len()),
            names,
            metric,
            ctx,
            open: BTreeMap::new(),
            waiting_visits: Vec::new(),
            waiting_trips: Vec::new(),
            visits: VecDeque::new(),
            trips: VecDeque::new(),
            cells: BTreeMap::new(),
            movements: Vec::new(),
            span: None,
            released_visit: None,
            released_trip: None,
            late: 0,
        }
    }

    /// The context measured with.
    pub fn context(&self) -> &ZoneContext {
        &self.ctx
    }

    /// Takes one frame's objects and ended tracks.
    pub fn frame(&mut self, report: &FrameReport) {
        let t = report.meta.pts_seconds;
        self.span = Some(self.span.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
        let ground = self
            .ctx
            .measures
            .calibration
            .as_ref()
            .and_then(|c| c.ground());
        let mut per_zone: Vec<(u32, Vec<[f64; 2]>)> = vec![(0, Vec::new()); self.ctx.zones.len()];
        for o in &report.objects {
            let point = TrackPoint {
                pts_seconds: t,
                bbox: o.bbox,
            };
            let track = self.open.entry(o.track_id).or_default();
            track.points.push(point);
            if bottom_cut(&o.bbox, self.ctx.measures.frame_size) {
                continue;
            }
            let r = point.reference();
            track.samples.push(ZoneSample {
                frame: report.meta.index,
                pts_seconds: t,
                point: r,
            });
            // The box's outline on the ground: its bottom corners and its top centre.
            let b = &o.bbox;
            let outline = [
                [b.x as f64 - 0.5, r[1]],
                [(b.x + b.width) as f64 - 0.5, r[1]],
                [r[0], b.y as f64 - 0.5],
            ];
            for z in self.ctx.zones_at(r) {
                per_zone[z].0 += 1;
                if let Some(cal) = ground {
                    per_zone[z]
                        .1
                        .extend(outline.iter().filter_map(|p| cal.ground(*p)));
                }
            }
        }
        self.queues
            .frame(t, self.ctx.measures.config.interval_s, &per_zone);
        for e in &report.ended_tracks {
            self.close(e.id);
        }
        let watermark = self
            .open
            .values()
            .filter_map(|o| o.samples.first().map(|s| s.pts_seconds))
            .fold(t - HOLD_BACK_S, f64::min);
        self.release(watermark);
    }

    fn close(&mut self, id: u64) {
        let Some(track) = self.open.remove(&id) else {
            return;
        };
        let visits = track_visits(&self.ctx.zones, id, &track.samples);
        if visits.is_empty() {
            return;
        }
        // The class is measured only for a movement (it needs the whole track's fit).
        if trip(&visits, None).is_some() {
            let m = measure_vehicle(&self.ctx.measures, id, &track.points, &[]);
            if let Some(t) = trip(&visits, m.class.as_deref()) {
                let key = trip_key(&t);
                if self.released_trip.is_some_and(|r| trip_before(key, r)) {
                    self.late += 1;
                }
                let k = self
                    .waiting_trips
                    .partition_point(|w| !trip_before(key, trip_key(w)));
                self.waiting_trips.insert(k, t);
            }
        }
        for v in visits {
            let z = self
                .names
                .iter()
                .position(|n| *n == v.zone)
                .unwrap_or(usize::MAX);
            let item = (z, v);
            let key = visit_key(&item);
            if self.released_visit.is_some_and(|r| visit_before(key, r)) {
                self.late += 1;
            }
            let k = self
                .waiting_visits
                .partition_point(|w| !visit_before(key, visit_key(w)));
            self.waiting_visits.insert(k, item);
        }
    }

    /// Releases the visits and trips before `watermark` and closes the intervals ending before.
    fn release(&mut self, watermark: f64) {
        let iv = self.ctx.measures.config.interval_s;
        let n = self
            .waiting_visits
            .partition_point(|(_, v)| v.enter_s < watermark);
        for (z, v) in self.waiting_visits.drain(..n) {
            self.released_visit = Some((v.enter_s, v.track_id, z));
            if z < self.names.len() {
                self.queues.visit(z, &v, iv);
            }
            self.visits.push_back(v);
        }
        let n = self
            .waiting_trips
            .partition_point(|t| t.start_s < watermark);
        for t in self.waiting_trips.drain(..n) {
            self.released_trip = Some(trip_key(&t));
            let k = (t.start_s / iv).floor() as i64;
            *self
                .cells
                .entry((k, t.origin.clone(), t.destination.clone(), t.class.clone()))
                .or_default() += 1;
            self.trips.push_back(t);
        }
        // The OD cells of intervals no trip still to come can fall in (a trip to come starts at
        // or after the watermark).
        let limit = (watermark / iv).floor() as i64;
        let keep = self
            .cells
            .split_off(&(limit, String::new(), String::new(), String::new()));
        let done = std::mem::replace(&mut self.cells, keep);
        self.movements
            .extend(done.into_iter().map(|cell| movement(cell, iv)));
        self.queues
            .close_before(watermark, &self.names, iv, self.metric);
    }

    /// The visits released so far and not yet drained, by entry time, track and zone order. A
    /// caller that drains after every frame holds no visit for long; one that never drains gets
    /// them all from [`ZoneCollector::finish`].
    pub fn drain_visits(&mut self) -> Vec<ZoneVisit> {
        self.visits.drain(..).collect()
    }

    /// The trips released so far and not yet drained, by start time and track (as
    /// [`ZoneCollector::drain_visits`]).
    pub fn drain_trips(&mut self) -> Vec<Trip> {
        self.trips.drain(..).collect()
    }

    /// Tracks, visits, trips, OD cells and interval state held in memory (for tests of the
    /// memory bound; the rows of closed intervals are not counted).
    pub fn held(&self) -> usize {
        self.open.len()
            + self.waiting_visits.len()
            + self.waiting_trips.len()
            + self.visits.len()
            + self.trips.len()
            + self.cells.len()
            + self.queues.held()
    }

    /// Visits and trips that ended after one following them was released, plus frames and
    /// visits that came for an interval already closed: zero unless stream times went back by
    /// more than the hold-back. Such rows are out of order, or missing from their interval.
    pub fn late(&self) -> u64 {
        self.late + self.queues.late()
    }

    /// Closes the tracks still open and returns the report over the frames seen: the visits and
    /// trips not drained yet (all of them when nothing was drained), every OD cell and every
    /// zone interval.
    pub fn finish(mut self) -> ZoneReport {
        let ids: Vec<u64> = self.open.keys().copied().collect();
        for id in ids {
            self.close(id);
        }
        let iv = self.ctx.measures.config.interval_s;
        let span = self.span.unwrap_or((0.0, 0.0));
        // Everything is known: release it all, then close every interval up to the last frame's.
        for (z, v) in std::mem::take(&mut self.waiting_visits) {
            if z < self.names.len() {
                self.queues.visit(z, &v, iv);
            }
            self.visits.push_back(v);
        }
        for t in std::mem::take(&mut self.waiting_trips) {
            let k = (t.start_s / iv).floor() as i64;
            *self
                .cells
                .entry((k, t.origin.clone(), t.destination.clone(), t.class.clone()))
                .or_default() += 1;
            self.trips.push_back(t);
        }
        let cells = std::mem::take(&mut self.cells);
        self.movements
            .extend(cells.into_iter().map(|cell| movement(cell, iv)));
        let intervals = self
            .queues
            .finish(&self.names, span.1.max(span.0), iv, self.metric);
        ZoneReport {
            zones: self.names,
            visits: self.visits.into(),
            trips: self.trips.into(),
            movements: self.movements,
            intervals,
        }
    }
}

fn movement(((k, origin, destination, class), count): (Cell, u64), interval_s: f64) -> OdMovement {
    OdMovement {
        start_s: k as f64 * interval_s,
        end_s: (k + 1) as f64 * interval_s,
        origin,
        destination,
        class,
        count,
    }
}
