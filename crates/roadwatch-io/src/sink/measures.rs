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
//! Empty cells are values that were not measured (no calibration, no vehicle before, ...).
//!
//! Memory stays bounded however long the run: each vehicle is written out (its `vehicles.csv`
//! rows and its `measures.json` entry) as soon as the [`MeasureCollector`] releases it, a short
//! while after its track ends, into `.vehicles.csv.tmp` and `.measures.json.tmp` in the folder;
//! at finish the interval rows (kept per closed interval, a few hundred bytes each) are added and
//! the two files renamed over `vehicles.csv` and `measures.json`, so a reader never sees half of
//! one. With zones, each visit and trip is likewise written as the [`ZoneCollector`] releases it:
//! `zone_visits.csv` under `.zone_visits.csv.tmp`, the JSON of the visits and trips into
//! `.zone_visits.json.tmp` and `.trips.json.tmp`, copied into `measures.json` at finish (and
//! removed). The other files (`od.csv`, intervals) are written whole at finish.

use super::{FrameView, RunEnd, RunInfo, Sink, SinkError};
use roadwatch::calibration::Calibration;
use roadwatch::measures::{
    IntervalReport, MPS_TO_KMH, MeasureCollector, MeasureContext, VehicleMeasure,
};
use roadwatch::zones::{ZoneCollector, ZoneContext, ZoneReport};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write as _};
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
    spill: Option<Spill>,
}

/// The two files vehicles are streamed into, under their temporary names.
#[derive(Debug)]
struct Spill {
    csv: BufWriter<File>,
    json: BufWriter<File>,
    vehicles: u64,
    zones: Option<ZoneSpill>,
}

/// The files zone visits and trips are streamed into, under their temporary names.
#[derive(Debug)]
struct ZoneSpill {
    visits_csv: BufWriter<File>,
    visits_json: BufWriter<File>,
    trips_json: BufWriter<File>,
    visits: u64,
    trips: u64,
}

/// Temporary JSON files of the zone visits and trips (elements of the arrays, comma-separated).
const VISITS_JSON_TMP: &str = "zone_visits.json";
const TRIPS_JSON_TMP: &str = "trips.json";

/// Appends `items` to a JSON array's elements in `w` (`n` written so far).
fn json_items<T: Serialize>(
    w: &mut BufWriter<File>,
    n: &mut u64,
    items: &[T],
    path: &Path,
) -> Result<(), SinkError> {
    for item in items {
        if *n > 0 {
            w.write_all(b",").map_err(io(path.to_path_buf()))?;
        }
        serde_json::to_writer(&mut *w, item).map_err(|source| SinkError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        *n += 1;
    }
    Ok(())
}

impl ZoneSpill {
    /// Writes released visits and trips.
    fn write(
        &mut self,
        dir: &Path,
        visits: &[roadwatch::zones::ZoneVisit],
        trips: &[roadwatch::zones::Trip],
    ) -> Result<(), SinkError> {
        if !visits.is_empty() {
            self.visits_csv
                .write_all(super::zones::zone_visit_rows(visits).as_bytes())
                .map_err(io(tmp_path(dir, super::zones::ZONE_VISITS_CSV)))?;
            json_items(
                &mut self.visits_json,
                &mut self.visits,
                visits,
                &tmp_path(dir, VISITS_JSON_TMP),
            )?;
        }
        json_items(
            &mut self.trips_json,
            &mut self.trips,
            trips,
            &tmp_path(dir, TRIPS_JSON_TMP),
        )
    }
}

/// The temporary name `NAME` is written under in `dir`.
fn tmp_path(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!(".{name}.tmp"))
}

fn io(path: PathBuf) -> impl FnOnce(std::io::Error) -> SinkError {
    move |source| SinkError::Io { path, source }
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
            spill: None,
        }
    }

    /// Also measures the zones of `ctx` (when given) and writes `od.csv` and `zone_visits.csv`.
    pub fn with_zones(mut self, ctx: Option<ZoneContext>) -> Self {
        self.zones = ctx;
        self
    }

    /// Writes the vehicles, zone visits and trips the collectors released to the spill files.
    fn spill_vehicles(&mut self) -> Result<(), SinkError> {
        let (Some(c), Some(spill)) = (&mut self.collector, &mut self.spill) else {
            return Ok(());
        };
        if let (Some(z), Some(zs)) = (&mut self.zone_collector, &mut spill.zones) {
            zs.write(&self.dir, &z.drain_visits(), &z.drain_trips())?;
        }
        let vehicles = c.drain_vehicles();
        if vehicles.is_empty() {
            return Ok(());
        }
        spill
            .csv
            .write_all(vehicle_rows(&vehicles).as_bytes())
            .map_err(io(tmp_path(&self.dir, VEHICLES_CSV)))?;
        let json_path = || tmp_path(&self.dir, MEASURES_JSON);
        for v in &vehicles {
            if spill.vehicles > 0 {
                spill.json.write_all(b",").map_err(io(json_path()))?;
            }
            serde_json::to_writer(&mut spill.json, v).map_err(|source| SinkError::Json {
                path: json_path(),
                source,
            })?;
            spill.vehicles += 1;
        }
        Ok(())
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

/// The header of `vehicles.csv`.
const VEHICLES_HEADER: &str =
    "track_id,line,lane,direction,time_s,spot_speed_kmh,mean_speed_kmh,length_m,class\n";

/// `vehicles.csv`.
pub fn vehicles_csv(vehicles: &[VehicleMeasure]) -> String {
    format!("{VEHICLES_HEADER}{}", vehicle_rows(vehicles))
}

/// The rows of `vehicles.csv` for `vehicles`.
fn vehicle_rows(vehicles: &[VehicleMeasure]) -> String {
    let mut s = String::new();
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
        let create = |name: &str| {
            let path = tmp_path(&self.dir, name);
            File::create(&path).map(BufWriter::new).map_err(io(path))
        };
        let (mut csv, mut json) = (create(VEHICLES_CSV)?, create(MEASURES_JSON)?);
        csv.write_all(VEHICLES_HEADER.as_bytes())
            .map_err(io(tmp_path(&self.dir, VEHICLES_CSV)))?;
        // `measures.json` up to its vehicles array; the fields follow [`MeasuresFile`]'s order.
        let calibration = self.ctx.calibration.as_ref().map(CalibrationFit::of);
        let head = serde_json::to_string(&calibration).map_err(|source| SinkError::Json {
            path: tmp_path(&self.dir, MEASURES_JSON),
            source,
        })?;
        write!(json, "{{\"calibration\":{head},\"vehicles\":[")
            .map_err(io(tmp_path(&self.dir, MEASURES_JSON)))?;
        let zones = match self.zone_collector {
            Some(_) => {
                let mut visits_csv = create(super::zones::ZONE_VISITS_CSV)?;
                visits_csv
                    .write_all(super::zones::ZONE_VISITS_HEADER.as_bytes())
                    .map_err(io(tmp_path(&self.dir, super::zones::ZONE_VISITS_CSV)))?;
                Some(ZoneSpill {
                    visits_csv,
                    visits_json: create(VISITS_JSON_TMP)?,
                    trips_json: create(TRIPS_JSON_TMP)?,
                    visits: 0,
                    trips: 0,
                })
            }
            None => None,
        };
        self.spill = Some(Spill {
            csv,
            json,
            vehicles: 0,
            zones,
        });
        Ok(())
    }

    fn frame(&mut self, view: &FrameView<'_>) -> Result<(), SinkError> {
        match &mut self.collector {
            Some(c) => {
                c.frame(view.report);
                if let Some(z) = &mut self.zone_collector {
                    z.frame(view.report);
                }
                self.spill_vehicles()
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
        let Some(mut spill) = self.spill.take() else {
            return Err(SinkError::Usage {
                path: self.dir.clone(),
                message: "finish before begin".into(),
            });
        };
        let cfg = &self.ctx.config;
        let classes: Vec<String> = cfg.length_classes.iter().map(|c| c.name.clone()).collect();
        let (csv_tmp, json_tmp) = (
            tmp_path(&self.dir, VEHICLES_CSV),
            tmp_path(&self.dir, MEASURES_JSON),
        );
        spill
            .csv
            .write_all(vehicle_rows(&vehicles).as_bytes())
            .map_err(io(csv_tmp.clone()))?;
        let json_err = |source| SinkError::Json {
            path: json_tmp.clone(),
            source,
        };
        for v in &vehicles {
            if spill.vehicles > 0 {
                spill.json.write_all(b",").map_err(io(json_tmp.clone()))?;
            }
            serde_json::to_writer(&mut spill.json, v).map_err(json_err)?;
            spill.vehicles += 1;
        }
        self.write(
            INTERVALS_CSV,
            &intervals_csv(&intervals, &classes, &cfg.speed_bin_names()),
        )?;
        self.write(PEAK_HOURS_CSV, &peak_hours_csv(&intervals))?;
        let zones = self.zone_collector.take().map(ZoneCollector::finish);
        let tail = serde_json::to_string(&intervals).map_err(json_err)?;
        write!(spill.json, "],\"intervals\":{tail}").map_err(io(json_tmp.clone()))?;
        let mut renames = vec![
            (spill.csv, csv_tmp.clone(), VEHICLES_CSV),
            (spill.json, json_tmp.clone(), MEASURES_JSON),
        ];
        if let (Some(z), Some(mut zs)) = (&zones, spill.zones.take()) {
            self.write(super::zones::OD_CSV, &super::zones::od_csv(z))?;
            zs.write(&self.dir, &z.visits, &z.trips)?;
            // `"zones": ZoneReport`, its fields in declaration order, the visits and trips
            // copied from their spill files.
            let json = &mut renames[1].0;
            let names = serde_json::to_string(&z.zones).map_err(json_err)?;
            write!(json, ",\"zones\":{{\"zones\":{names},\"visits\":[")
                .map_err(io(json_tmp.clone()))?;
            for (w, name, close) in [
                (zs.visits_json, VISITS_JSON_TMP, "],\"trips\":["),
                (zs.trips_json, TRIPS_JSON_TMP, "]"),
            ] {
                let tmp = tmp_path(&self.dir, name);
                w.into_inner()
                    .map_err(|e| e.into_error())
                    .and_then(|f| f.sync_data())
                    .map_err(io(tmp.clone()))?;
                let mut f = File::open(&tmp).map_err(io(tmp.clone()))?;
                std::io::copy(&mut f, json).map_err(io(tmp.clone()))?;
                std::fs::remove_file(&tmp).map_err(io(tmp.clone()))?;
                json.write_all(close.as_bytes())
                    .map_err(io(json_tmp.clone()))?;
            }
            let movements = serde_json::to_string(&z.movements).map_err(json_err)?;
            let zone_intervals = serde_json::to_string(&z.intervals).map_err(json_err)?;
            write!(
                json,
                ",\"movements\":{movements},\"intervals\":{zone_intervals}}}"
            )
            .map_err(io(json_tmp.clone()))?;
            renames.push((
                zs.visits_csv,
                tmp_path(&self.dir, super::zones::ZONE_VISITS_CSV),
                super::zones::ZONE_VISITS_CSV,
            ));
        }
        renames[1].0.write_all(b"}").map_err(io(json_tmp.clone()))?;
        for (w, tmp, name) in renames {
            let tmp = &tmp;
            w.into_inner()
                .map_err(|e| e.into_error())
                .and_then(|f| f.sync_data())
                .map_err(io(tmp.clone()))?;
            let path = self.dir.join(name);
            std::fs::rename(tmp, &path).map_err(io(path))?;
        }
        Ok(())
    }
}
