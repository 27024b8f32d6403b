//! Scores a run's traffic measures against a pinhole scene's truth ([`crate::pinhole`]): speeds,
//! length classes, headways and occupancy.

use crate::pinhole::PinholeTruth;
use roadwatch::measures::{IntervalReport, MPS_TO_KMH, VehicleMeasure, percentile};
use serde::{Deserialize, Serialize};

/// Largest difference between a true and a measured crossing time for them to be the same
/// vehicle, seconds.
pub const MATCH_WINDOW_S: f64 = 0.5;

/// The figures.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MeasureScore {
    /// True vehicles crossing the line.
    pub truth_vehicles: usize,
    /// Measured crossings of the line.
    pub measured_crossings: usize,
    /// True vehicles matched to a measured crossing (same lane and direction, within
    /// [`MATCH_WINDOW_S`]).
    pub matched: usize,
    /// Mean absolute error of the mean speed of matched vehicles, km/h (a missing speed counts
    /// as missing, see `speeds_missing`).
    pub speed_mean_abs_kmh: f64,
    /// Largest error of the mean speed, km/h.
    pub speed_max_abs_kmh: f64,
    /// Mean signed error of the mean speed (measured less true), km/h.
    pub speed_bias_kmh: f64,
    /// Mean absolute error of the spot speed at the line, km/h.
    pub spot_mean_abs_kmh: f64,
    /// Largest error of the spot speed, km/h.
    pub spot_max_abs_kmh: f64,
    /// Matched vehicles without a mean or spot speed.
    pub speeds_missing: usize,
    /// Mean absolute length error, metres.
    pub length_mean_abs_m: f64,
    /// Mean signed length error (measured less true), metres.
    pub length_bias_m: f64,
    /// Share of all true vehicles given their true length class (a missed vehicle counts as
    /// wrong), 0..=1.
    pub class_accuracy: f64,
    /// Headways scored (vehicle and leader both matched).
    pub headways: usize,
    /// Median absolute headway error, seconds.
    pub headway_median_abs_s: f64,
    /// Largest absolute headway error, seconds.
    pub headway_max_abs_s: f64,
    /// Lane intervals scored for occupancy.
    pub occupancy_intervals: usize,
    /// Mean absolute occupancy error, percentage points.
    pub occupancy_mean_abs_pts: f64,
    /// Largest absolute occupancy error, percentage points.
    pub occupancy_max_abs_pts: f64,
}

/// Scores `vehicles` and `intervals` (a run's measures) against `truth`.
pub fn score(
    truth: &PinholeTruth,
    vehicles: &[VehicleMeasure],
    intervals: &IntervalReport,
) -> Result<MeasureScore, String> {
    let line = truth.line.name.as_str();
    // Measured crossings of the line: (vehicle index, spot index).
    let spots: Vec<(usize, usize)> = vehicles
        .iter()
        .enumerate()
        .flat_map(|(i, v)| {
            v.spots
                .iter()
                .enumerate()
                .filter(|(_, s)| s.line == line)
                .map(move |(k, _)| (i, k))
        })
        .collect();
    let mut used = vec![false; spots.len()];
    let mut matched: Vec<Option<usize>> = vec![None; truth.vehicles.len()];
    for (ti, tv) in truth.vehicles.iter().enumerate() {
        let mut best: Option<(usize, f64)> = None;
        for (j, &(i, k)) in spots.iter().enumerate() {
            let s = &vehicles[i].spots[k];
            let d = (s.time_s - tv.line_s).abs();
            if !used[j]
                && s.lane == tv.lane
                && s.direction == tv.direction
                && d <= MATCH_WINDOW_S
                && best.is_none_or(|(_, b)| d < b)
            {
                best = Some((j, d));
            }
        }
        if let Some((j, _)) = best {
            used[j] = true;
            matched[ti] = Some(j);
        }
    }
    let mut out = MeasureScore {
        truth_vehicles: truth.vehicles.len(),
        measured_crossings: spots.len(),
        matched: matched.iter().flatten().count(),
        ..MeasureScore::default()
    };
    let (mut speed, mut spot, mut len) = (Vec::new(), Vec::new(), Vec::new());
    let (mut speed_signed, mut len_signed) = (Vec::new(), Vec::new());
    let mut correct = 0;
    let mut heads = Vec::new();
    for (ti, tv) in truth.vehicles.iter().enumerate() {
        let Some(j) = matched[ti] else { continue };
        let (i, k) = spots[j];
        let v = &vehicles[i];
        let kmh = tv.speed_mps * MPS_TO_KMH;
        match (v.mean_speed_mps, v.spots[k].speed_mps) {
            (Some(m), Some(s)) => {
                speed.push((m * MPS_TO_KMH - kmh).abs());
                speed_signed.push(m * MPS_TO_KMH - kmh);
                spot.push((s * MPS_TO_KMH - kmh).abs());
            }
            _ => out.speeds_missing += 1,
        }
        if let Some(l) = v.length_m {
            len.push((l - tv.length_m).abs());
            len_signed.push(l - tv.length_m);
        }
        if v.class.as_deref() == Some(tv.class.as_str()) {
            correct += 1;
        }
        // The leader: the previous true vehicle of the lane at the line.
        if let Some(h) = tv.headway_s {
            let leader = truth
                .vehicles
                .iter()
                .enumerate()
                .filter(|(_, o)| o.lane == tv.lane && o.line_s < tv.line_s)
                .max_by(|a, b| a.1.line_s.total_cmp(&b.1.line_s))
                .map(|(li, _)| li);
            if let Some(lj) = leader.and_then(|li| matched[li]) {
                let (li, lk) = spots[lj];
                let mh = v.spots[k].time_s - vehicles[li].spots[lk].time_s;
                heads.push((mh - h).abs());
            }
        }
    }
    let mean = |v: &[f64]| {
        if v.is_empty() {
            0.0
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    out.speed_mean_abs_kmh = mean(&speed);
    out.speed_max_abs_kmh = max(&speed);
    out.spot_mean_abs_kmh = mean(&spot);
    out.spot_max_abs_kmh = max(&spot);
    out.length_mean_abs_m = mean(&len);
    out.length_bias_m = mean(&len_signed);
    out.speed_bias_kmh = mean(&speed_signed);
    out.class_accuracy = if truth.vehicles.is_empty() {
        1.0
    } else {
        correct as f64 / truth.vehicles.len() as f64
    };
    out.headways = heads.len();
    out.headway_median_abs_s = percentile(&heads, 50.0).unwrap_or(0.0);
    out.headway_max_abs_s = max(&heads);
    let mut occ = Vec::new();
    for o in &truth.occupancy {
        let direction = &truth.line.directions[o.lane as usize];
        let row = intervals.rows.iter().find(|r| {
            r.line == line
                && r.lane == Some(o.lane)
                && &r.direction == direction
                && (r.start_s - o.start_s).abs() < 1e-6
                && (r.interval_s - truth.config.interval_s).abs() < 1e-6
        });
        let Some(row) = row else {
            return Err(format!(
                "no measured interval for lane {} at {} s of {} s (run the scene with measures.interval_s = {})",
                o.lane, o.start_s, truth.config.interval_s, truth.config.interval_s
            ));
        };
        let Some(p) = row.occupancy_pct else {
            return Err("the run has no occupancy: it was not calibrated with points".to_string());
        };
        occ.push((p - o.occupancy_pct).abs());
    }
    out.occupancy_intervals = occ.len();
    out.occupancy_mean_abs_pts = mean(&occ);
    out.occupancy_max_abs_pts = max(&occ);
    Ok(out)
}
