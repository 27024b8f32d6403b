//! Streaming collection of a run's tracks into zone visits, trips, the OD matrix and the zone
//! intervals: the boxes of each open track are kept until it ends.

use super::occupancy::QueueAccumulator;
use super::od::{OdMovement, Trip, od_matrix, trip};
use super::visits::{ZoneSample, ZoneVisit, track_visits};
use super::{ZoneContext, ZoneInterval};
use crate::measures::{TrackPoint, measure_vehicle};
use crate::object::BBox;
use crate::records::FrameReport;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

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

/// Feeds on [`FrameReport`]s; gives the [`ZoneReport`] at [`ZoneCollector::finish`].
#[derive(Debug, Clone)]
pub struct ZoneCollector {
    ctx: ZoneContext,
    open: BTreeMap<u64, OpenTrack>,
    visits: Vec<ZoneVisit>,
    trips: Vec<Trip>,
    queues: QueueAccumulator,
    span: Option<(f64, f64)>,
}

/// Whether the box is cut by the frame's left, right or bottom border.
fn bottom_cut(b: &BBox, (w, h): (u32, u32)) -> bool {
    b.x == 0 || b.x + b.width >= w || b.y + b.height >= h
}

impl ZoneCollector {
    /// A collector measuring with `ctx`.
    pub fn new(ctx: ZoneContext) -> Self {
        Self {
            ctx,
            open: BTreeMap::new(),
            visits: Vec::new(),
            trips: Vec::new(),
            queues: QueueAccumulator::default(),
            span: None,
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
            self.trips.extend(trip(&visits, m.class.as_deref()));
        }
        self.visits.extend(visits);
    }

    /// Closes the tracks still open and returns the report over the frames seen.
    pub fn finish(mut self) -> ZoneReport {
        let ids: Vec<u64> = self.open.keys().copied().collect();
        for id in ids {
            self.close(id);
        }
        let order = |name: &str| self.ctx.zones.iter().position(|z| z.name == name);
        self.visits.sort_by(|a, b| {
            a.enter_s
                .total_cmp(&b.enter_s)
                .then(a.track_id.cmp(&b.track_id))
                .then(order(&a.zone).cmp(&order(&b.zone)))
        });
        self.trips.sort_by(|a, b| {
            a.start_s
                .total_cmp(&b.start_s)
                .then(a.track_id.cmp(&b.track_id))
        });
        let iv = self.ctx.measures.config.interval_s;
        let names: Vec<String> = self.ctx.zones.iter().map(|z| z.name.clone()).collect();
        let metric = self
            .ctx
            .measures
            .calibration
            .as_ref()
            .is_some_and(|c| c.ground().is_some());
        let intervals = self.queues.finish(
            &names,
            &self.visits,
            self.span.unwrap_or((0.0, 0.0)),
            iv,
            metric,
        );
        ZoneReport {
            zones: names,
            movements: od_matrix(&self.trips, iv),
            visits: self.visits,
            trips: self.trips,
            intervals,
        }
    }
}
