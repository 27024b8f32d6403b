//! Traffic-measure exports: per vehicle and per interval, laid out the way count data is
//! exchanged (one row per station, lane, direction and period).
//!
//! | file | content |
//! | --- | --- |
//! | `vehicles.csv` | one row per vehicle and line crossed: `track_id,line,lane,direction,time_s,spot_speed_kmh,mean_speed_kmh,length_m,class` |
//! | `intervals.csv` | one row per station (line), lane (`all` for the line's lanes together), direction and interval: `station,lane,direction,start_s,end_s,volume,flow_vph,flow_vphpl,mean_speed_kmh,v85_kmh,headway_mean_s,headway_min_s,gap_mean_s,gap_min_s,occupancy_pct`, then `class_NAME` per length class (`class_unclassified` last) and `speed_BIN` per speed bin (km/h) |
//! | `peak_hours.csv` | per stream day and line direction: `station,direction,day,start_s,volume,phf` |
//! | `measures.json` | `{"calibration": {...} or null, "vehicles": [...], "intervals": {...}}` (the [`MeasuresFile`]), plus `"zones": {...}` (a [`ZoneReport`]) when zones are configured |
//! | `od.csv` | with zones only: the OD matrix, one row per non-empty cell ([`super::zones::od_csv`]) |
//! | `zone_visits.csv` | with zones only: one row per stay of a vehicle in a zone ([`super::zones::zone_visits_csv`]) |
//!
//! Empty cells are values that were not measured (no calibration, no vehicle before, ...). All
//! files are written at finish.

use super::{FrameView, RunEnd, RunInfo, Sink, SinkError};
use roadwatch::calibration::Calibration;
use roadwatch::measures::{
    IntervalReport, MPS_TO_KMH, MeasureCollector, MeasureContext, VehicleMeasure,
};
use roadwatch::zones::{ZoneCollector, ZoneContext, ZoneReport};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Vehicles as CSV.
pub const VEHICLES_CSV: &str = "vehicles.csv";
/// Intervals as CSV.
pub const INTERVALS_CSV: &str = "intervals.csv";
/// Peak hours as CSV.
pub const PEAK_HOURS_CSV: &str = "peak_hours.csv";
/// Everything as JSON.
pub const MEASURES_JSON: &str = "measures.json";

/// The fit of a point calibration, as reported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationFit {
    /// `points` or `lines`.
    pub form: String,
    /// Mean reprojection error, pixels (points only).
    pub mean_error_px: Option<f64>,
    /// Largest reprojection error, pixels (points only).
    pub max_error_px: Option<f64>,
    /// Condition number of the normalised system (points only).
    pub condition: Option<f64>,
}

impl CalibrationFit {
    /// The report of `cal`.
    pub fn of(cal: &Calibration) -> Self {
        match cal {
            Calibration::Ground(g) => Self {
                form: "points".into(),
                mean_error_px: Some(g.mean_error_px),
                max_error_px: Some(g.max_error_px),
                condition: Some(g.condition),
            },
            Calibration::Lines { .. } => Self {
                form: "lines".into(),
                mean_error_px: None,
                max_error_px: None,
                condition: None,
            },
        }
    }
}

/// The content of `measures.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasuresFile {
    /// The calibration's fit, if the run had one.
    pub calibration: Option<CalibrationFit>,
    /// Every vehicle that crossed a line.
    pub vehicles: Vec<VehicleMeasure>,
    /// The intervals and peak hours.
    pub intervals: IntervalReport,
    /// The zones' visits, trips, OD matrix and intervals (runs with zones only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zones: Option<ZoneReport>,
}

/// Writes the measures files in a folder at the end of the run.
#[derive(Debug)]
pub struct MeasuresSink {
    dir: PathBuf,
    ctx: MeasureContext,
    collector: Option<MeasureCollector>,
    zones: Option<ZoneContext>,
    zone_collector: Option<ZoneCollector>,
}

impl MeasuresSink {
    /// A sink writing into `dir` (which must exist) with `ctx`.
    pub fn new(dir: impl AsRef<Path>, ctx: MeasureContext) -> Self {
        Self {
            dir: dir.as_ref().to_path_buf(),
            ctx,
            collector: None,
            zones: None,
            zone_collector: None,
        }
    }

    /// Also measures the zones of `ctx` (when given) and writes `od.csv` and `zone_visits.csv`.
    pub fn with_zones(mut self, ctx: Option<ZoneContext>) -> Self {
        self.zones = ctx;
        self
    }

    fn write(&self, name: &str, text: &str) -> Result<(), SinkError> {
        let path = self.dir.join(name);
        std::fs::write(&path, text).map_err(|source| SinkError::Io { path, source })
    }
}

fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map_or(String::new(), |v| format!("{v:.decimals$}"))
}

pub(super) fn csv_text(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `vehicles.csv`.
pub fn vehicles_csv(vehicles: &[VehicleMeasure]) -> String {
    let mut s = String::from(
        "track_id,line,lane,direction,time_s,spot_speed_kmh,mean_speed_kmh,length_m,class\n",
    );
    for v in vehicles {
        for p in &v.spots {
            let _ = writeln!(
                s,
                "{},{},{},{},{:.3},{},{},{},{}",
                v.track_id,
                csv_text(&p.line),
                p.lane,
                csv_text(&p.direction),
                p.time_s,
                opt(p.speed_mps.map(|x| x * MPS_TO_KMH), 1),
                opt(v.mean_speed_mps.map(|x| x * MPS_TO_KMH), 1),
                opt(v.length_m, 2),
                v.class.as_deref().map(csv_text).unwrap_or_default()
            );
        }
    }
    s
}

/// `intervals.csv`; `classes` and `bins` name the class and speed-bin columns.
pub fn intervals_csv(report: &IntervalReport, classes: &[String], bins: &[String]) -> String {
    let mut s = String::from(
        "station,lane,direction,start_s,end_s,volume,flow_vph,flow_vphpl,mean_speed_kmh,v85_kmh,headway_mean_s,headway_min_s,gap_mean_s,gap_min_s,occupancy_pct",
    );
    for c in classes {
        let _ = write!(s, ",class_{}", csv_text(c));
    }
    s.push_str(",class_unclassified");
    for b in bins {
        let _ = write!(s, ",speed_{b}");
    }
    s.push('\n');
    for r in &report.rows {
        let _ = write!(
            s,
            "{},{},{},{:.0},{:.0},{},{:.1},{:.1},{},{},{},{},{},{},{}",
            csv_text(&r.line),
            r.lane.map_or("all".to_string(), |l| l.to_string()),
            csv_text(&r.direction),
            r.start_s,
            r.start_s + r.interval_s,
            r.volume,
            r.flow_vph,
            r.flow_vphpl,
            opt(r.mean_speed_kmh, 1),
            opt(r.v85_kmh, 1),
            opt(r.headway_mean_s, 2),
            opt(r.headway_min_s, 2),
            opt(r.gap_mean_s, 2),
            opt(r.gap_min_s, 2),
            opt(r.occupancy_pct, 2),
        );
        for n in r.classes.iter().chain(&r.speed_bins) {
            let _ = write!(s, ",{n}");
        }
        s.push('\n');
    }
    s
}

/// `peak_hours.csv`.
pub fn peak_hours_csv(report: &IntervalReport) -> String {
    let mut s = String::from("station,direction,day,start_s,volume,phf\n");
    for p in &report.peaks {
        let _ = writeln!(
            s,
            "{},{},{},{:.0},{},{:.3}",
            csv_text(&p.line),
            csv_text(&p.direction),
            p.day,
            p.start_s,
            p.volume,
            p.phf
        );
    }
    s
}

impl Sink for MeasuresSink {
    fn begin(&mut self, _run: &RunInfo) -> Result<(), SinkError> {
        self.collector = Some(MeasureCollector::new(self.ctx.clone()));
        self.zone_collector = self.zones.clone().map(ZoneCollector::new);
        Ok(())
    }

    fn frame(&mut self, view: &FrameView<'_>) -> Result<(), SinkError> {
        match &mut self.collector {
            Some(c) => {
                c.frame(view.report);
                if let Some(z) = &mut self.zone_collector {
                    z.frame(view.report);
                }
                Ok(())
            }
            None => Err(SinkError::Usage {
                path: self.dir.clone(),
                message: "frame before begin".into(),
            }),
        }
    }

    fn skipped_frame(&mut self, _index: u64, _reason: &str) -> Result<(), SinkError> {
        Ok(())
    }

    fn finish(&mut self, _end: &RunEnd) -> Result<(), SinkError> {
        let Some(collector) = self.collector.take() else {
            return Err(SinkError::Usage {
                path: self.dir.clone(),
                message: "finish before begin".into(),
            });
        };
        let (vehicles, intervals) = collector.finish();
        let cfg = &self.ctx.config;
        let classes: Vec<String> = cfg.length_classes.iter().map(|c| c.name.clone()).collect();
        self.write(VEHICLES_CSV, &vehicles_csv(&vehicles))?;
        self.write(
            INTERVALS_CSV,
            &intervals_csv(&intervals, &classes, &cfg.speed_bin_names()),
        )?;
        self.write(PEAK_HOURS_CSV, &peak_hours_csv(&intervals))?;
        let zones = self.zone_collector.take().map(ZoneCollector::finish);
        if let Some(z) = &zones {
            self.write(super::zones::OD_CSV, &super::zones::od_csv(z))?;
            self.write(
                super::zones::ZONE_VISITS_CSV,
                &super::zones::zone_visits_csv(z),
            )?;
        }
        let file = MeasuresFile {
            calibration: self.ctx.calibration.as_ref().map(CalibrationFit::of),
            vehicles,
            intervals,
            zones,
        };
        let path = self.dir.join(MEASURES_JSON);
        let json = serde_json::to_string(&file).map_err(|source| SinkError::Json {
            path: path.clone(),
            source,
        })?;
        self.write(MEASURES_JSON, &json)
    }
}
