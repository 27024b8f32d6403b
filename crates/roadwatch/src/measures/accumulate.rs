//! Interval aggregation in a stream: vehicles are added as they are known, each interval is
//! closed (its rows computed) once no vehicle can fall in it any more, so memory holds the
//! vehicles of the open intervals only (plus one leader per lane for the headways and the
//! detection-zone times that reach into an open interval), never the whole run's.
//!
//! [`aggregate`](super::aggregate) is this accumulator fed every vehicle at once.

use super::interval::{IntervalReport, IntervalRow, peak_hours, sort_rows};
use super::robust::percentile;
use super::vehicle::VehicleMeasure;
use super::{MPS_TO_KMH, MeasureContext};
use crate::calibration::Calibration;
use std::collections::BTreeMap;

/// What the rows need of one vehicle at one line.
#[derive(Debug, Clone, Copy)]
struct Event {
    time_s: f64,
    /// Speed at the line, km/h.
    speed_kmh: Option<f64>,
    /// The time the vehicle takes to pass a point (length over speed), seconds.
    pass_s: Option<f64>,
    /// Index of the length class (the class count for none).
    class: usize,
    zone_s: Option<(f64, f64)>,
}

/// One line, direction and lane (or all lanes).
#[derive(Debug, Clone)]
struct Stream {
    /// Lanes the row's flow is divided by.
    lanes: usize,
    /// Events not yet in a closed interval, by time (ties in the order added).
    events: Vec<Event>,
    /// The last event of the closed intervals: the leader of the next one's first vehicle.
    leader: Option<Event>,
    /// Detection-zone times of closed events that reach past the last closed interval.
    zones: Vec<(f64, f64)>,
}

type Key = (String, String, Option<u32>);

/// Streaming interval aggregation: vehicles are added as they are known, and each interval is
/// closed (its rows computed) once no vehicle can fall in it any more.
#[derive(Debug, Clone)]
pub struct IntervalAccumulator {
    ctx: MeasureContext,
    streams: BTreeMap<Key, Stream>,
    /// Index of the next interval to close (the first frame's interval until then).
    next: Option<i64>,
    rows: Vec<IntervalRow>,
    /// Events that came for an interval already closed (left out of the rows).
    late: u64,
}

impl IntervalAccumulator {
    /// An accumulator over the lines of `ctx`.
    pub fn new(ctx: MeasureContext) -> Self {
        let mut streams = BTreeMap::new();
        for line in &ctx.lines {
            for d in &line.directions {
                for lane in (0..line.lane_count()).map(Some).chain([None]) {
                    let lanes = if lane.is_some() {
                        1
                    } else {
                        line.lane_count() as usize
                    };
                    streams.insert(
                        (line.name.clone(), d.clone(), lane),
                        Stream {
                            lanes,
                            events: Vec::new(),
                            leader: None,
                            zones: Vec::new(),
                        },
                    );
                }
            }
        }
        Self {
            ctx,
            streams,
            next: None,
            rows: Vec::new(),
            late: 0,
        }
    }

    /// Starts the intervals at the one holding `t`, the stream time of the first frame (the
    /// earliest of the calls before the first interval is closed counts).
    pub fn start_at(&mut self, t: f64) {
        let n = (t / self.ctx.config.interval_s).floor() as i64;
        if self.rows.is_empty() {
            self.next = Some(self.next.map_or(n, |m| m.min(n)));
        }
    }

    /// Adds a vehicle's passages.
    pub fn add(&mut self, v: &VehicleMeasure) {
        let cfg = &self.ctx.config;
        let closed_until = match (self.next, self.rows.is_empty()) {
            (Some(n), false) => n as f64 * cfg.interval_s,
            _ => f64::NEG_INFINITY,
        };
        for s in &v.spots {
            let speed = v.speed_at(s);
            let ev = Event {
                time_s: s.time_s,
                speed_kmh: speed.map(|x| x * MPS_TO_KMH),
                pass_s: match (v.length_m, speed) {
                    (Some(l), Some(x)) if x > 0.0 => Some(l / x),
                    _ => None,
                },
                class: v
                    .class
                    .as_deref()
                    .and_then(|c| cfg.length_classes.iter().position(|x| x.name == c))
                    .unwrap_or(cfg.length_classes.len()),
                zone_s: s.zone_s,
            };
            let mut known = false;
            for lane in [Some(s.lane), None] {
                if let Some(st) = self
                    .streams
                    .get_mut(&(s.line.clone(), s.direction.clone(), lane))
                {
                    known = true;
                    let k = st.events.partition_point(|e| e.time_s <= ev.time_s);
                    st.events.insert(k, ev);
                }
            }
            if known && ev.time_s < closed_until {
                self.late += 1;
            }
        }
    }

    /// Closes every interval that ends at or before `t`: no vehicle added later may pass a line
    /// before `t`.
    pub fn close_until(&mut self, t: f64) {
        let iv = self.ctx.config.interval_s;
        while let Some(n) = self.next {
            if (n + 1) as f64 * iv > t {
                break;
            }
            self.close(n);
            self.next = Some(n + 1);
        }
    }

    /// Events that came for an interval already closed: they are missing from its rows (zero
    /// when every vehicle was added before the watermark passed its passages).
    pub fn late(&self) -> u64 {
        self.late
    }

    /// Events held for the open intervals (for tests of the memory bound).
    pub fn held(&self) -> usize {
        self.streams
            .values()
            .map(|s| s.events.len() + s.zones.len())
            .sum()
    }

    fn close(&mut self, n: i64) {
        let cfg = &self.ctx.config;
        let iv = cfg.interval_s;
        let point_cal = matches!(self.ctx.calibration, Some(Calibration::Ground(_)));
        let (t0, t1) = (n as f64 * iv, (n + 1) as f64 * iv);
        for ((line, direction, lane), st) in &mut self.streams {
            let done = st.events.partition_point(|e| e.time_s < t1);
            let mut speeds = Vec::new();
            let mut heads = Vec::new();
            let mut gaps = Vec::new();
            let mut classes = vec![0u64; cfg.length_classes.len() + 1];
            let mut volume = 0u64;
            for e in &st.events[..done] {
                // Headways and gaps to the vehicle before, lane rows only.
                let follow = match (&st.leader, lane.is_some()) {
                    (Some(l), true) => {
                        let h = e.time_s - l.time_s;
                        (Some(h), l.pass_s.map(|p| h - p))
                    }
                    _ => (None, None),
                };
                st.leader = Some(*e);
                if e.time_s < t0 {
                    continue;
                }
                volume += 1;
                speeds.extend(e.speed_kmh);
                classes[e.class] += 1;
                heads.extend(follow.0);
                gaps.extend(follow.1);
            }
            let mut speed_bins = vec![0u64; cfg.speed_bins_kmh.len()];
            for &s in &speeds {
                if let Some(b) = cfg.speed_bin(s) {
                    speed_bins[b] += 1;
                }
            }
            let flow = volume as f64 * 3600.0 / iv;
            let occupancy_pct = (point_cal && lane.is_some()).then(|| {
                let zones: Vec<(f64, f64)> = st
                    .zones
                    .iter()
                    .copied()
                    .chain(st.events.iter().filter_map(|e| e.zone_s))
                    .collect();
                100.0 * covered(&zones, t0, t1) / iv
            });
            self.rows.push(IntervalRow {
                line: line.clone(),
                lane: *lane,
                direction: direction.clone(),
                start_s: t0,
                interval_s: iv,
                volume,
                flow_vph: flow,
                flow_vphpl: flow / st.lanes as f64,
                mean_speed_kmh: mean(&speeds),
                v85_kmh: percentile(&speeds, 85.0),
                speed_bins,
                classes,
                headway_mean_s: mean(&heads),
                headway_min_s: min(&heads),
                gap_mean_s: mean(&gaps),
                gap_min_s: min(&gaps),
                occupancy_pct,
            });
            // Keep what can still reach into a later interval: zone times ending past `t1`.
            st.zones.retain(|z| z.1 > t1);
            st.zones.extend(
                st.events[..done]
                    .iter()
                    .filter_map(|e| e.zone_s)
                    .filter(|z| z.1 > t1),
            );
            st.events.drain(..done);
        }
    }

    /// Closes the intervals up to the one holding `last` (the last frame's stream time) and
    /// returns every row and the peak hours. Passages after that interval are left out.
    pub fn finish(mut self, last: f64) -> IntervalReport {
        let iv = self.ctx.config.interval_s;
        if self.next.is_none() {
            self.start_at(last);
        }
        let end = (last / iv).floor() as i64;
        while let Some(n) = self.next {
            if n > end {
                break;
            }
            self.close(n);
            self.next = Some(n + 1);
        }
        let mut rows = self.rows;
        sort_rows(&mut rows);
        let peaks = peak_hours(&rows, iv);
        IntervalReport { rows, peaks }
    }
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn min(v: &[f64]) -> Option<f64> {
    v.iter().copied().min_by(f64::total_cmp)
}

/// Length of the union of `zones` within `[t0, t1)`, seconds.
fn covered(zones: &[(f64, f64)], t0: f64, t1: f64) -> f64 {
    let mut parts: Vec<(f64, f64)> = zones
        .iter()
        .map(|&(a, b)| (a.max(t0), b.min(t1)))
        .filter(|(a, b)| b > a)
        .collect();
    parts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut total = 0.0;
    let mut cur: Option<(f64, f64)> = None;
    for (a, b) in parts {
        cur = match cur {
            Some((ca, cb)) if a <= cb => Some((ca, cb.max(b))),
            Some((ca, cb)) => {
                total += cb - ca;
                Some((a, b))
            }
            None => Some((a, b)),
        };
    }
    total + cur.map_or(0.0, |(a, b)| b - a)
}
