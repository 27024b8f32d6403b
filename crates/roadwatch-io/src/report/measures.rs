//! What the report's traffic-measure charts are made of ([`MeasuresData`], read from the store's
//! measures tables) and the figures derived from it: histogram bins, headways, series over time,
//! class shares, the occupancy grid and the origin-destination matrix. Drawing is in
//! `measures_charts.rs`, the page's section in `measures_html.rs`.

use crate::store::{OdMovement, SpotSpeedRow, StoredInterval, VehicleRow};
use std::collections::BTreeMap;

/// Width of a bin of the speed histogram, km/h (roadwatch choice: finer than the 10-20 km/h
/// bins of count data, coarse enough for a few dozen vehicles to show a shape).
pub const SPEED_BIN_KMH: f64 = 5.0;
/// Most bins a headway histogram has; its bin width is the smallest of
/// [`HEADWAY_BIN_STEPS_S`] that covers the largest headway in that many (roadwatch choice).
pub const MAX_HEADWAY_BINS: usize = 30;
/// Candidate widths of a headway bin, seconds.
pub const HEADWAY_BIN_STEPS_S: [f64; 9] = [0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0, 60.0, 300.0];
/// Class name of vehicles without a length class.
pub const UNCLASSIFIED: &str = "unclassified";

/// What a run's calibration allows to be measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationKind {
    /// No `[calibration]`: no speeds, lengths, classes or occupancy (never guessed).
    None,
    /// Two counting lines a known distance apart: mean speeds only.
    Lines,
    /// Image points with ground positions (a homography): speeds, lengths, classes, occupancy.
    Points,
}

impl CalibrationKind {
    /// The kind of the `calibration` object of a run's stored config (`runs.config_json`);
    /// [`CalibrationKind::None`] when it is missing or unreadable.
    pub fn from_config_json(config_json: &str) -> Self {
        let v: serde_json::Value = serde_json::from_str(config_json).unwrap_or_default();
        let cal = &v["calibration"];
        if cal["points"].as_array().is_some_and(|p| !p.is_empty()) {
            Self::Points
        } else if cal["lines_distance_m"].as_f64().is_some() {
            Self::Lines
        } else {
            Self::None
        }
    }
}

/// A run's traffic measures, as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuresData {
    /// What the run's calibration allows.
    pub calibration: CalibrationKind,
    /// One row per measured vehicle (tracks that crossed a line).
    pub vehicles: Vec<VehicleRow>,
    /// One row per vehicle and line crossed.
    pub spots: Vec<SpotSpeedRow>,
    /// The interval rows (per lane, and over all lanes).
    pub intervals: Vec<StoredInterval>,
    /// The length classes in the config's order (vehicles' classes not listed are added after).
    pub class_names: Vec<String>,
    /// Origin-destination movements; `None` when the store has no `od_movements` table (no zones
    /// configured).
    pub od: Option<Vec<OdMovement>>,
}

impl MeasuresData {
    /// Measures with nothing in them, for a run with the given calibration.
    pub fn empty(calibration: CalibrationKind) -> Self {
        Self {
            calibration,
            vehicles: Vec::new(),
            spots: Vec::new(),
            intervals: Vec::new(),
            class_names: Vec::new(),
            od: None,
        }
    }

    /// The speed of each crossing, km/h: its spot speed, else its vehicle's mean speed (the rule
    /// the intervals use); crossings with neither are left out.
    pub fn crossing_speeds(&self) -> Vec<f64> {
        let mean: BTreeMap<u64, f64> = self
            .vehicles
            .iter()
            .filter_map(|v| Some((v.track_id, v.mean_speed_kmh?)))
            .collect();
        self.spots
            .iter()
            .filter_map(|s| s.speed_kmh.or_else(|| mean.get(&s.track_id).copied()))
            .filter(|v| v.is_finite())
            .collect()
    }

    /// Time headways, seconds: between successive crossings of the same line, lane and direction
    /// (reference point to reference point, as the intervals' headways).
    pub fn headways(&self) -> Vec<f64> {
        let mut by: BTreeMap<(&str, u32, &str), Vec<f64>> = BTreeMap::new();
        for s in &self.spots {
            by.entry((s.line.as_str(), s.lane, s.direction.as_str()))
                .or_default()
                .push(s.time_s);
        }
        let mut out = Vec::new();
        for times in by.values_mut() {
            times.sort_by(f64::total_cmp);
            out.extend(times.windows(2).map(|w| w[1] - w[0]));
        }
        out
    }

    /// Vehicles per class, in [`MeasuresData::class_names`] order then any other class found,
    /// then [`UNCLASSIFIED`] (only if some vehicle has no class).
    pub fn class_counts(&self) -> Vec<(String, u64)> {
        let mut out: Vec<(String, u64)> = self.class_names.iter().map(|c| (c.clone(), 0)).collect();
        let mut none = 0;
        for v in &self.vehicles {
            match &v.class {
                Some(c) => match out.iter_mut().find(|(n, _)| n == c) {
                    Some(e) => e.1 += 1,
                    None => out.push((c.clone(), 1)),
                },
                None => none += 1,
            }
        }
        if none > 0 {
            out.push((UNCLASSIFIED.to_string(), none));
        }
        out
    }

    /// Whether any vehicle has a length (a point calibration measured one).
    pub fn has_lengths(&self) -> bool {
        self.vehicles.iter().any(|v| v.length_m.is_some())
    }

    /// V85 and mean speed per interval, one series per line and direction (the all-lanes rows),
    /// with the interval's start and length; intervals without speeds are left out.
    pub fn speed_series(&self) -> Vec<SpeedSeries> {
        let mut out: Vec<SpeedSeries> = Vec::new();
        for r in self.intervals.iter().filter(|r| r.lane.is_none()) {
            let (Some(v85), Some(mean)) = (r.v85_kmh, r.mean_speed_kmh) else {
                continue;
            };
            let label = format!("{} {}", r.line, r.direction);
            let point = (r.start_s, r.interval_s, v85, mean);
            match out.iter_mut().find(|s| s.label == label) {
                Some(s) => s.points.push(point),
                None => out.push(SpeedSeries {
                    label,
                    points: vec![point],
                }),
            }
        }
        out
    }

    /// Occupancy per lane and interval: one row per line, direction and lane that counted a
    /// vehicle in the run, `None` where a period has no figure.
    pub fn occupancy_grid(&self) -> OccupancyGrid {
        let lane_rows: Vec<&StoredInterval> =
            self.intervals.iter().filter(|r| r.lane.is_some()).collect();
        let mut starts: Vec<f64> = lane_rows.iter().map(|r| r.start_s).collect();
        starts.sort_by(f64::total_cmp);
        starts.dedup();
        let interval_s = lane_rows.first().map_or(0.0, |r| r.interval_s);
        let mut rows: Vec<(String, Vec<Option<f64>>, u64)> = Vec::new();
        for r in &lane_rows {
            let label = format!(
                "{} lane {} {}",
                r.line,
                r.lane.unwrap_or_default(),
                r.direction
            );
            let k = starts.partition_point(|&s| s < r.start_s);
            let i = match rows.iter().position(|x| x.0 == label) {
                Some(i) => i,
                None => {
                    rows.push((label, vec![None; starts.len()], 0));
                    rows.len() - 1
                }
            };
            rows[i].1[k] = r.occupancy_pct;
            rows[i].2 += r.volume;
        }
        rows.retain(|r| r.2 > 0);
        OccupancyGrid {
            starts,
            interval_s,
            rows: rows.into_iter().map(|(l, v, _)| (l, v)).collect(),
        }
    }

    /// The origin-destination matrix over the whole run and all classes: origins, destinations
    /// (each sorted by name) and `counts[origin][destination]`; `None` without the table.
    pub fn od_matrix(&self) -> Option<OdMatrix> {
        let od = self.od.as_ref()?;
        let mut origins: Vec<String> = od.iter().map(|m| m.origin.clone()).collect();
        let mut destinations: Vec<String> = od.iter().map(|m| m.destination.clone()).collect();
        origins.sort();
        origins.dedup();
        destinations.sort();
        destinations.dedup();
        let mut counts = vec![vec![0u64; destinations.len()]; origins.len()];
        let mut classes: BTreeMap<String, u64> = BTreeMap::new();
        for m in od {
            let o = origins.binary_search(&m.origin).unwrap_or_default();
            let d = destinations
                .binary_search(&m.destination)
                .unwrap_or_default();
            counts[o][d] += m.count;
            let class = m
                .class
                .clone()
                .filter(|c| !c.is_empty())
                .unwrap_or_else(|| UNCLASSIFIED.to_string());
            *classes.entry(class).or_default() += m.count;
        }
        Some(OdMatrix {
            origins,
            destinations,
            counts,
            classes: classes.into_iter().collect(),
        })
    }
}

/// One line and direction's speeds over time.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedSeries {
    /// `line direction`.
    pub label: String,
    /// `(start_s, interval_s, v85_kmh, mean_kmh)` per interval with speeds.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// Occupancy per lane row and interval.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    /// Start of each interval, seconds.
    pub starts: Vec<f64>,
    /// Length of an interval, seconds.
    pub interval_s: f64,
    /// `(label, occupancy percent per interval)`.
    pub rows: Vec<(String, Vec<Option<f64>>)>,
}

/// The origin-destination matrix of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct OdMatrix {
    /// Origin zones, sorted.
    pub origins: Vec<String>,
    /// Destination zones, sorted.
    pub destinations: Vec<String>,
    /// `counts[origin][destination]`, all classes and periods.
    pub counts: Vec<Vec<u64>>,
    /// Movements per class, sorted by class name.
    pub classes: Vec<(String, u64)>,
}

/// Bins of a histogram: `(start of the first bin, bin width, counts)`. Values below `floor`
/// are left out; `None` for no values.
pub fn histogram(values: &[f64], width: f64, floor: f64) -> Option<(f64, f64, Vec<u64>)> {
    let vals: Vec<f64> = values
        .iter()
        .copied()
        .filter(|v| v.is_finite() && *v >= floor)
        .collect();
    let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if vals.is_empty() {
        return None;
    }
    let start = ((lo / width).floor() * width).max(floor);
    let n = (((hi - start) / width).floor() as usize + 1).max(1);
    let mut counts = vec![0u64; n];
    for v in vals {
        let k = (((v - start) / width).floor() as usize).min(n - 1);
        counts[k] += 1;
    }
    Some((start, width, counts))
}

/// The bin width of a headway histogram for headways up to `max_s`.
pub fn headway_bin_s(max_s: f64) -> f64 {
    HEADWAY_BIN_STEPS_S
        .iter()
        .copied()
        .find(|w| max_s / w < MAX_HEADWAY_BINS as f64)
        .unwrap_or(HEADWAY_BIN_STEPS_S[HEADWAY_BIN_STEPS_S.len() - 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spot(track: u64, lane: u32, t: f64, v: Option<f64>) -> SpotSpeedRow {
        SpotSpeedRow {
            track_id: track,
            line: "main".into(),
            lane,
            direction: "down".into(),
            time_s: t,
            speed_kmh: v,
        }
    }

    fn vehicle(track: u64, class: Option<&str>, speed: Option<f64>) -> VehicleRow {
        VehicleRow {
            track_id: track,
            first_pts: 0.0,
            last_pts: 1.0,
            class: class.map(str::to_string),
            length_m: class.map(|_| 4.0),
            mean_speed_kmh: speed,
        }
    }

    #[test]
    fn calibration_kind_from_the_stored_config() {
        let pts = r#"{"calibration":{"points":[{"image":[0,0],"ground":[0,0]}],"lines_distance_m":null}}"#;
        assert_eq!(
            CalibrationKind::from_config_json(pts),
            CalibrationKind::Points
        );
        let lines = r#"{"calibration":{"points":[],"lines_distance_m":20.0}}"#;
        assert_eq!(
            CalibrationKind::from_config_json(lines),
            CalibrationKind::Lines
        );
        let none = r#"{"calibration":{"points":[],"lines_distance_m":null}}"#;
        assert_eq!(
            CalibrationKind::from_config_json(none),
            CalibrationKind::None
        );
        assert_eq!(
            CalibrationKind::from_config_json("not json"),
            CalibrationKind::None
        );
    }

    #[test]
    fn speeds_fall_back_to_the_mean_and_headways_stay_in_their_lane() {
        let mut m = MeasuresData::empty(CalibrationKind::Points);
        m.vehicles = vec![
            vehicle(1, Some("short"), Some(70.0)),
            vehicle(2, None, None),
        ];
        m.spots = vec![
            spot(1, 0, 1.0, None),
            spot(2, 1, 1.5, None),
            spot(3, 0, 3.0, Some(90.0)),
            spot(4, 0, 3.5, Some(80.0)),
            spot(5, 1, 5.5, Some(60.0)),
        ];
        assert_eq!(m.crossing_speeds(), [70.0, 90.0, 80.0, 60.0]);
        let mut h = m.headways();
        h.sort_by(f64::total_cmp);
        assert_eq!(h, [0.5, 2.0, 4.0]);
        m.class_names = vec!["short".into(), "long".into()];
        assert_eq!(
            m.class_counts(),
            [
                ("short".to_string(), 1),
                ("long".to_string(), 0),
                (UNCLASSIFIED.to_string(), 1)
            ]
        );
    }

    #[test]
    fn histogram_bins_are_floored_multiples_of_the_width() {
        let (start, w, counts) = histogram(&[71.0, 74.9, 75.0, 88.0, -1.0], 5.0, 0.0).unwrap();
        assert_eq!((start, w), (70.0, 5.0));
        assert_eq!(counts, [2, 1, 0, 1]);
        assert_eq!(histogram(&[], 5.0, 0.0), None);
        assert_eq!(headway_bin_s(6.0), 0.25);
        assert_eq!(headway_bin_s(10.0), 0.5);
        assert_eq!(headway_bin_s(100.0), 5.0);
    }

    #[test]
    fn occupancy_grid_keeps_lanes_that_counted() {
        let row = |lane: Option<u32>, start: f64, volume: u64, occ: Option<f64>| StoredInterval {
            line: "main".into(),
            lane,
            direction: "down".into(),
            start_s: start,
            interval_s: 10.0,
            volume,
            mean_speed_kmh: None,
            v85_kmh: None,
            occupancy_pct: occ,
        };
        let mut m = MeasuresData::empty(CalibrationKind::Points);
        m.intervals = vec![
            row(Some(0), 0.0, 2, Some(5.0)),
            row(Some(0), 10.0, 0, Some(0.0)),
            row(Some(1), 0.0, 0, Some(0.0)),
            row(Some(1), 10.0, 0, Some(0.0)),
            row(None, 0.0, 2, None),
        ];
        let g = m.occupancy_grid();
        assert_eq!(g.starts, [0.0, 10.0]);
        assert_eq!(g.rows.len(), 1);
        assert_eq!(g.rows[0].0, "main lane 0 down");
        assert_eq!(g.rows[0].1, [Some(5.0), Some(0.0)]);
    }

    #[test]
    fn od_matrix_sums_periods_and_classes() {
        let mv = |o: &str, d: &str, c: Option<&str>, n: u64| OdMovement {
            start_s: 0.0,
            end_s: 60.0,
            origin: o.into(),
            destination: d.into(),
            class: c.map(str::to_string),
            count: n,
        };
        let mut m = MeasuresData::empty(CalibrationKind::Points);
        assert_eq!(m.od_matrix(), None);
        m.od = Some(vec![
            mv("south", "east", Some("short"), 3),
            mv("north", "east", Some("long"), 1),
            mv("south", "east", None, 2),
        ]);
        let od = m.od_matrix().unwrap();
        assert_eq!(od.origins, ["north", "south"]);
        assert_eq!(od.destinations, ["east"]);
        assert_eq!(od.counts, [[1], [5]]);
        assert_eq!(
            od.classes,
            [
                ("long".to_string(), 1),
                ("short".to_string(), 3),
                (UNCLASSIFIED.to_string(), 2)
            ]
        );
    }
}
