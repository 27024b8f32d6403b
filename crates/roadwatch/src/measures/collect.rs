//! Streaming collection of a run's tracks into vehicle measures: boxes are kept per open track
//! and measured when the track ends, so memory holds the open tracks only.

use super::vehicle::{TrackPoint, VehicleMeasure, measure_vehicle};
use super::{IntervalReport, MeasureContext, aggregate};
use crate::records::{Crossing, FrameReport};
use std::collections::BTreeMap;

/// Feeds on [`FrameReport`]s; gives the vehicle measures of every track that crossed a line and
/// the interval aggregation ([`MeasureCollector::finish`]).
#[derive(Debug, Clone)]
pub struct MeasureCollector {
    ctx: MeasureContext,
    open: BTreeMap<u64, (Vec<TrackPoint>, Vec<Crossing>)>,
    vehicles: Vec<VehicleMeasure>,
    span: Option<(f64, f64)>,
}

impl MeasureCollector {
    /// A collector measuring with `ctx`.
    pub fn new(ctx: MeasureContext) -> Self {
        Self {
            ctx,
            open: BTreeMap::new(),
            vehicles: Vec::new(),
            span: None,
        }
    }

    /// The context measured with.
    pub fn context(&self) -> &MeasureContext {
        &self.ctx
    }

    /// Takes one frame's objects, crossings and ended tracks.
    pub fn frame(&mut self, report: &FrameReport) {
        let t = report.meta.pts_seconds;
        self.span = Some(self.span.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
        for o in &report.objects {
            self.open.entry(o.track_id).or_default().0.push(TrackPoint {
                pts_seconds: t,
                bbox: o.bbox,
            });
        }
        for c in &report.crossings {
            self.open.entry(c.track_id).or_default().1.push(c.clone());
        }
        for e in &report.ended_tracks {
            self.close(e.id);
        }
    }

    fn close(&mut self, id: u64) {
        if let Some((points, crossings)) = self.open.remove(&id)
            && !crossings.is_empty()
        {
            self.vehicles
                .push(measure_vehicle(&self.ctx, id, &points, &crossings));
        }
    }

    /// Measures the tracks still open, and returns every vehicle (by first crossing time) and
    /// the intervals over the frames seen.
    pub fn finish(mut self) -> (Vec<VehicleMeasure>, IntervalReport) {
        let ids: Vec<u64> = self.open.keys().copied().collect();
        for id in ids {
            self.close(id);
        }
        let first = |v: &VehicleMeasure| v.spots.first().map_or(v.first_pts, |s| s.time_s);
        self.vehicles.sort_by(|a, b| {
            first(a)
                .total_cmp(&first(b))
                .then(a.track_id.cmp(&b.track_id))
        });
        let report = aggregate(&self.ctx, &self.vehicles, self.span.unwrap_or((0.0, 0.0)));
        (self.vehicles, report)
    }
}
