//! Per line, lane, direction and interval: volume, flow, speeds, classes, headways, gaps and
//! occupancy; per stream day and line direction: the peak hour and its peak hour factor.

use super::robust::percentile;
use super::vehicle::{SpotSpeed, VehicleMeasure};
use super::{MPS_TO_KMH, MeasureContext};
use crate::calibration::Calibration;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Seconds in a stream day (days are counted from presentation time 0).
const DAY_S: f64 = 86_400.0;

/// One line, lane (or all lanes) and direction over one interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntervalRow {
    /// Line name.
    pub line: String,
    /// Lane, 0-based from the line's start; `None` for the row over all the line's lanes.
    pub lane: Option<u32>,
    /// Direction name.
    pub direction: String,
    /// Start of the interval, seconds of stream time (a multiple of the interval).
    pub start_s: f64,
    /// Length of the interval, seconds.
    pub interval_s: f64,
    /// Vehicles counted.
    pub volume: u64,
    /// Flow rate, vehicles per hour.
    pub flow_vph: f64,
    /// Flow rate per lane, vehicles per hour and lane.
    pub flow_vphpl: f64,
    /// Mean speed at the line, km/h (calibrated runs).
    pub mean_speed_kmh: Option<f64>,
    /// 85th-percentile speed, km/h (linear interpolation between order statistics).
    pub v85_kmh: Option<f64>,
    /// Vehicles per speed bin ([`super::MeasuresConfig::speed_bins_kmh`]).
    pub speed_bins: Vec<u64>,
    /// Vehicles per length class, in the config's order, then those without a class.
    pub classes: Vec<u64>,
    /// Mean time headway to the vehicle before in the lane, seconds (lane rows only).
    pub headway_mean_s: Option<f64>,
    /// Smallest time headway, seconds.
    pub headway_min_s: Option<f64>,
    /// Mean gap (headway less the time the leader takes to pass a point, its length over its
    /// speed), seconds.
    pub gap_mean_s: Option<f64>,
    /// Smallest gap, seconds.
    pub gap_min_s: Option<f64>,
    /// Share of the interval the lane's detection zone is covered by a vehicle, percent (lane
    /// rows of runs with a point calibration).
    pub occupancy_pct: Option<f64>,
}

/// The busiest hour of a stream day for one line direction, all lanes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeakHour {
    /// Line name.
    pub line: String,
    /// Direction name.
    pub direction: String,
    /// Stream day, 0-based.
    pub day: u64,
    /// Start of the hour, seconds of stream time.
    pub start_s: f64,
    /// Vehicles in the hour.
    pub volume: u64,
    /// Peak hour factor: the hour's volume over `n` times its busiest interval's (`n` intervals
    /// per hour), 0..=1.
    pub phf: f64,
}

/// The aggregation of a run.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct IntervalReport {
    /// Rows sorted by line, direction, lane (all-lanes row last), start.
    pub rows: Vec<IntervalRow>,
    /// Peak hours; empty unless the interval divides an hour.
    pub peaks: Vec<PeakHour>,
}

/// One vehicle at one line.
struct Event<'a> {
    vehicle: &'a VehicleMeasure,
    spot: &'a SpotSpeed,
}

type Key = (String, String, Option<u32>);

/// Aggregates `vehicles` into intervals over the stream times `span` (first and last frame's),
/// every line, lane and direction, empty intervals included.
pub fn aggregate(
    ctx: &MeasureContext,
    vehicles: &[VehicleMeasure],
    span: (f64, f64),
) -> IntervalReport {
    let cfg = &ctx.config;
    let iv = cfg.interval_s;
    let first = (span.0.min(span.1) / iv).floor() as i64;
    let last = (span.1.max(span.0) / iv).floor() as i64;
    let point_cal = matches!(ctx.calibration, Some(Calibration::Ground(_)));
    let mut events: BTreeMap<Key, Vec<Event>> = BTreeMap::new();
    for line in &ctx.lines {
        for d in &line.directions {
            for lane in (0..line.lane_count()).map(Some).chain([None]) {
                events.insert((line.name.clone(), d.clone(), lane), Vec::new());
            }
        }
    }
    for v in vehicles {
        for s in &v.spots {
            for lane in [Some(s.lane), None] {
                if let Some(list) = events.get_mut(&(s.line.clone(), s.direction.clone(), lane)) {
                    list.push(Event {
                        vehicle: v,
                        spot: s,
                    });
                }
            }
        }
    }
    let mut rows = Vec::new();
    for ((line, direction, lane), mut list) in events {
        list.sort_by(|a, b| a.spot.time_s.total_cmp(&b.spot.time_s));
        let lanes = match lane {
            Some(_) => 1,
            None => ctx
                .lines
                .iter()
                .find(|l| l.name == line)
                .map_or(1, |l| l.lane_count()),
        };
        // Headways and gaps to the vehicle before, lane rows only.
        let mut follow: Vec<(Option<f64>, Option<f64>)> = vec![(None, None); list.len()];
        if lane.is_some() {
            for k in 1..list.len() {
                let h = list[k].spot.time_s - list[k - 1].spot.time_s;
                let leader = &list[k - 1];
                let pass = match (
                    leader.vehicle.length_m,
                    leader.vehicle.speed_at(leader.spot),
                ) {
                    (Some(l), Some(v)) if v > 0.0 => Some(l / v),
                    _ => None,
                };
                follow[k] = (Some(h), pass.map(|p| h - p));
            }
        }
        for n in first..=last {
            let (t0, t1) = (n as f64 * iv, (n + 1) as f64 * iv);
            let inside: Vec<usize> = (0..list.len())
                .filter(|&k| list[k].spot.time_s >= t0 && list[k].spot.time_s < t1)
                .collect();
            let speeds: Vec<f64> = inside
                .iter()
                .filter_map(|&k| list[k].vehicle.speed_at(list[k].spot))
                .map(|v| v * MPS_TO_KMH)
                .collect();
            let mut speed_bins = vec![0u64; cfg.speed_bins_kmh.len()];
            for &s in &speeds {
                if let Some(b) = cfg.speed_bin(s) {
                    speed_bins[b] += 1;
                }
            }
            let mut classes = vec![0u64; cfg.length_classes.len() + 1];
            for &k in &inside {
                let c = list[k].vehicle.class.as_deref();
                let i = c
                    .and_then(|c| cfg.length_classes.iter().position(|x| x.name == c))
                    .unwrap_or(cfg.length_classes.len());
                classes[i] += 1;
            }
            let heads: Vec<f64> = inside.iter().filter_map(|&k| follow[k].0).collect();
            let gaps: Vec<f64> = inside.iter().filter_map(|&k| follow[k].1).collect();
            let volume = inside.len() as u64;
            let flow = volume as f64 * 3600.0 / iv;
            let occupancy_pct = (point_cal && lane.is_some()).then(|| {
                let zones: Vec<(f64, f64)> = list.iter().filter_map(|e| e.spot.zone_s).collect();
                100.0 * covered(&zones, t0, t1) / iv
            });
            rows.push(IntervalRow {
                line: line.clone(),
                lane,
                direction: direction.clone(),
                start_s: t0,
                interval_s: iv,
                volume,
                flow_vph: flow,
                flow_vphpl: flow / lanes as f64,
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
        }
    }
    rows.sort_by(|a, b| {
        (
            &a.line,
            &a.direction,
            a.lane.is_none(),
            a.lane,
            a.start_s.to_bits(),
        )
            .cmp(&(
                &b.line,
                &b.direction,
                b.lane.is_none(),
                b.lane,
                b.start_s.to_bits(),
            ))
    });
    let peaks = peak_hours(&rows, iv);
    IntervalReport { rows, peaks }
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

/// The peak hour of each stream day per line direction, from the all-lanes rows (sorted by
/// start), when a whole number of intervals makes an hour.
fn peak_hours(rows: &[IntervalRow], iv: f64) -> Vec<PeakHour> {
    let n = (3600.0 / iv).round() as usize;
    if n == 0 || (n as f64 * iv - 3600.0).abs() > 1e-6 {
        return Vec::new();
    }
    let mut out = Vec::new();
    let mut groups: BTreeMap<(&str, &str, u64), Vec<&IntervalRow>> = BTreeMap::new();
    for r in rows.iter().filter(|r| r.lane.is_none()) {
        let day = (r.start_s / DAY_S).floor().max(0.0) as u64;
        groups
            .entry((r.line.as_str(), r.direction.as_str(), day))
            .or_default()
            .push(r);
    }
    for ((line, direction, day), list) in groups {
        if list.len() < n {
            continue;
        }
        let mut best: Option<(usize, u64)> = None;
        for s in 0..=list.len() - n {
            let v: u64 = list[s..s + n].iter().map(|r| r.volume).sum();
            if best.is_none_or(|(_, b)| v > b) {
                best = Some((s, v));
            }
        }
        let Some((s, volume)) = best else { continue };
        let top = list[s..s + n].iter().map(|r| r.volume).max().unwrap_or(0);
        out.push(PeakHour {
            line: line.to_string(),
            direction: direction.to_string(),
            day,
            start_s: list[s].start_s,
            volume,
            phf: if top > 0 {
                volume as f64 / (n as f64 * top as f64)
            } else {
                0.0
            },
        });
    }
    out
}
