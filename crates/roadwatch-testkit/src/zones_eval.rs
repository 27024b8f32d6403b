//! Scores a run's zones against a junction scene's truth ([`crate::junction`]): the OD matrix
//! cell by cell, the dwell times of the visits, the zones' occupancy.

use crate::junction::JunctionTruth;
use roadwatch::zones::{OdMovement, ZoneReport};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Largest difference between a true and a measured zone entry for them to be the same visit,
/// seconds.
pub const VISIT_MATCH_WINDOW_S: f64 = 0.5;

/// The figures.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ZoneScore {
    /// True movements (vehicles).
    pub truth_movements: u64,
    /// Measured movements.
    pub measured_movements: u64,
    /// Cells (interval, origin, destination, class) in the truth or the run.
    pub od_cells: usize,
    /// Cells whose measured count equals the true one.
    pub od_cells_exact: usize,
    /// Sum over the cells of |measured - true|.
    pub od_abs_error: u64,
    /// The same over cells without the class (interval, origin, destination).
    pub od_abs_error_any_class: u64,
    /// The cells whose counts differ: `start_s origin>destination class: true N, measured M`.
    pub od_mismatches: Vec<String>,
    /// True visits.
    pub truth_visits: usize,
    /// True visits matched to a measured one (same zone, entry within
    /// [`VISIT_MATCH_WINDOW_S`]).
    pub matched_visits: usize,
    /// Measured visits.
    pub measured_visits: usize,
    /// Mean absolute dwell error of matched visits, seconds.
    pub dwell_mean_abs_s: f64,
    /// Largest absolute dwell error, seconds.
    pub dwell_max_abs_s: f64,
    /// Mean absolute entry-time error, seconds.
    pub enter_mean_abs_s: f64,
    /// Zone intervals scored for occupancy.
    pub occupancy_intervals: usize,
    /// Mean absolute occupancy error, percentage points.
    pub occupancy_mean_abs_pts: f64,
    /// Largest absolute occupancy error, percentage points.
    pub occupancy_max_abs_pts: f64,
}

type Cell = (i64, String, String, String);

fn cells(od: &[OdMovement], with_class: bool) -> BTreeMap<Cell, u64> {
    let mut out = BTreeMap::new();
    for m in od {
        let class = if with_class {
            m.class.clone()
        } else {
            String::new()
        };
        // Interval starts are multiples of the interval: keyed in milliseconds.
        let key = (
            (m.start_s * 1000.0).round() as i64,
            m.origin.clone(),
            m.destination.clone(),
            class,
        );
        *out.entry(key).or_default() += m.count;
    }
    out
}

struct CellErrors {
    cells: usize,
    exact: usize,
    abs_error: u64,
    mismatches: Vec<String>,
}

fn abs_error(truth: &BTreeMap<Cell, u64>, run: &BTreeMap<Cell, u64>) -> CellErrors {
    let keys: std::collections::BTreeSet<&Cell> = truth.keys().chain(run.keys()).collect();
    let mut out = CellErrors {
        cells: keys.len(),
        exact: 0,
        abs_error: 0,
        mismatches: Vec::new(),
    };
    for k in &keys {
        let (t, m) = (
            truth.get(*k).copied().unwrap_or(0),
            run.get(*k).copied().unwrap_or(0),
        );
        if t == m {
            out.exact += 1;
        } else {
            out.mismatches.push(format!(
                "{} s {}>{} {}: true {t}, measured {m}",
                k.0 as f64 / 1000.0,
                k.1,
                k.2,
                k.3
            ));
        }
        out.abs_error += t.abs_diff(m);
    }
    out
}

/// Scores `zones` (a run's zone report) against `truth`.
pub fn score_zones(truth: &JunctionTruth, zones: &ZoneReport) -> Result<ZoneScore, String> {
    let iv = truth.config.interval_s;
    if let Some(m) = zones
        .movements
        .iter()
        .find(|m| ((m.end_s - m.start_s) - iv).abs() > 1e-6)
    {
        return Err(format!(
            "the run's OD interval is {} s, the truth's {iv} s (run the scene with measures.interval_s = {iv})",
            m.end_s - m.start_s
        ));
    }
    let by_class = abs_error(&cells(&truth.od, true), &cells(&zones.movements, true));
    let any_class = abs_error(&cells(&truth.od, false), &cells(&zones.movements, false));
    let mut out = ZoneScore {
        truth_movements: truth.od.iter().map(|m| m.count).sum(),
        measured_movements: zones.movements.iter().map(|m| m.count).sum(),
        od_cells: by_class.cells,
        od_cells_exact: by_class.exact,
        od_abs_error: by_class.abs_error,
        od_abs_error_any_class: any_class.abs_error,
        od_mismatches: by_class.mismatches,
        truth_visits: truth.visits.len(),
        measured_visits: zones.visits.len(),
        ..ZoneScore::default()
    };
    let mut used = vec![false; zones.visits.len()];
    let (mut dwell, mut enter) = (Vec::new(), Vec::new());
    for tv in &truth.visits {
        let mut best: Option<(usize, f64)> = None;
        for (j, mv) in zones.visits.iter().enumerate() {
            let d = (mv.enter_s - tv.enter_s).abs();
            if !used[j]
                && mv.zone == tv.zone
                && d <= VISIT_MATCH_WINDOW_S
                && best.is_none_or(|(_, b)| d < b)
            {
                best = Some((j, d));
            }
        }
        if let Some((j, d)) = best {
            used[j] = true;
            dwell.push((zones.visits[j].dwell_s - tv.dwell_s).abs());
            enter.push(d);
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
    out.matched_visits = dwell.len();
    out.dwell_mean_abs_s = mean(&dwell);
    out.dwell_max_abs_s = max(&dwell);
    out.enter_mean_abs_s = mean(&enter);
    let mut occ = Vec::new();
    for o in &truth.occupancy {
        let row = zones
            .intervals
            .iter()
            .find(|r| r.zone == o.zone && (r.start_s - o.start_s).abs() < 1e-6);
        let Some(row) = row else {
            return Err(format!(
                "no measured interval for zone {} at {} s of {iv} s",
                o.zone, o.start_s
            ));
        };
        occ.push((row.occupancy_pct - o.occupancy_pct).abs());
    }
    out.occupancy_intervals = occ.len();
    out.occupancy_mean_abs_pts = mean(&occ);
    out.occupancy_max_abs_pts = max(&occ);
    Ok(out)
}
