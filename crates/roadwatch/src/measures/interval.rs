//! Per line, lane, direction and interval: volume, flow, speeds, classes, headways, gaps and
//! occupancy; per stream day and line direction: the peak hour and its peak hour factor.

use super::MeasureContext;
use super::accumulate::IntervalAccumulator;
use super::vehicle::VehicleMeasure;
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

/// Aggregates `vehicles` into intervals over the stream times `span` (first and last frame's),
/// every line, lane and direction, empty intervals included (the
/// [`IntervalAccumulator`](super::IntervalAccumulator) fed them all at once).
pub fn aggregate(
    ctx: &MeasureContext,
    vehicles: &[VehicleMeasure],
    span: (f64, f64),
) -> IntervalReport {
    let mut acc = IntervalAccumulator::new(ctx.clone());
    acc.start_at(span.0.min(span.1));
    for v in vehicles {
        acc.add(v);
    }
    acc.finish(span.1.max(span.0))
}

/// Sorts rows by line, direction, lane (all-lanes row last), start.
pub(super) fn sort_rows(rows: &mut [IntervalRow]) {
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
}

/// The peak hour of each stream day per line direction, from the all-lanes rows (sorted by
/// start), when a whole number of intervals makes an hour.
pub(super) fn peak_hours(rows: &[IntervalRow], iv: f64) -> Vec<PeakHour> {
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
