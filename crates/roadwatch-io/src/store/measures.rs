//! Storing a run's traffic measures (the tables of [`MEASURES_SQL`](super::schema::MEASURES_SQL)).

use roadwatch::measures::{
    IntervalReport, MPS_TO_KMH, MeasureCollector, MeasureContext, VehicleMeasure,
};
use roadwatch::records::FrameReport;
use roadwatch::zones::{ZoneCollector, ZoneContext, ZoneReport, ZoneVisit};
use rusqlite::{Connection, params};

/// The measures of the open run, and what the next run is measured with.
#[derive(Debug)]
pub(crate) struct StoreMeasures {
    ctx: MeasureContext,
    collector: MeasureCollector,
    /// The zones' context and the open run's zone collector, when zones are configured.
    zones: Option<(ZoneContext, ZoneCollector)>,
}

/// A finished run's measures, ready to insert.
pub(crate) struct Measured {
    pub(crate) vehicles: Vec<VehicleMeasure>,
    pub(crate) intervals: IntervalReport,
    pub(crate) classes: Vec<String>,
    pub(crate) bins: Vec<String>,
    pub(crate) zones: Option<ZoneReport>,
}

impl StoreMeasures {
    pub(crate) fn new(ctx: MeasureContext) -> Self {
        Self {
            collector: MeasureCollector::new(ctx.clone()),
            ctx,
            zones: None,
        }
    }

    /// Also measures the zones of `ctx`.
    pub(crate) fn set_zones(&mut self, ctx: ZoneContext) {
        self.zones = Some((ctx.clone(), ZoneCollector::new(ctx)));
    }

    pub(crate) fn frame(&mut self, report: &FrameReport) {
        self.collector.frame(report);
        if let Some((_, z)) = &mut self.zones {
            z.frame(report);
        }
    }

    /// The vehicles the collector released so far (in order), to be stored with the frames'
    /// batch so that they are not kept in memory (the rest come from
    /// [`StoreMeasures::take`]).
    pub(crate) fn drain_vehicles(&mut self) -> Vec<VehicleMeasure> {
        self.collector.drain_vehicles()
    }

    /// The zone visits the zone collector released so far (in order), to be stored with the
    /// frames' batch as the vehicles are (the rest come from [`StoreMeasures::take`]). The
    /// released trips are dropped: the store has no table of trips, only their OD cells.
    pub(crate) fn drain_visits(&mut self) -> Vec<ZoneVisit> {
        match &mut self.zones {
            Some((_, z)) => {
                z.drain_trips();
                z.drain_visits()
            }
            None => Vec::new(),
        }
    }

    /// The run's measures; the collector starts afresh for the next run. `unsent_vehicles` and
    /// `unsent_visits` were drained into a batch that did not commit: they come first, as they
    /// were released first.
    pub(crate) fn take(
        &mut self,
        mut unsent_vehicles: Vec<VehicleMeasure>,
        mut unsent_visits: Vec<ZoneVisit>,
    ) -> Measured {
        let c = std::mem::replace(&mut self.collector, MeasureCollector::new(self.ctx.clone()));
        let (rest, intervals) = c.finish();
        unsent_vehicles.extend(rest);
        let vehicles = unsent_vehicles;
        let zones = self.zones.as_mut().map(|(ctx, z)| {
            let mut report = std::mem::replace(z, ZoneCollector::new(ctx.clone())).finish();
            unsent_visits.append(&mut report.visits);
            report.visits = unsent_visits;
            report
        });
        Measured {
            zones,
            vehicles,
            intervals,
            classes: self
                .ctx
                .config
                .length_classes
                .iter()
                .map(|c| c.name.clone())
                .chain(["unclassified".to_string()])
                .collect(),
            bins: self.ctx.config.speed_bin_names(),
        }
    }
}

pub(crate) fn counts_json(names: &[String], counts: &[u64]) -> String {
    let map: serde_json::Map<String, serde_json::Value> = names
        .iter()
        .zip(counts)
        .map(|(n, c)| (n.clone(), serde_json::Value::from(*c)))
        .collect();
    serde_json::Value::Object(map).to_string()
}

/// Inserts `vehicles` and their spot speeds for run `run_id` (inside the caller's transaction).
pub(crate) fn insert_vehicles(
    conn: &Connection,
    run_id: i64,
    vehicles: &[VehicleMeasure],
) -> rusqlite::Result<()> {
    let kmh = |v: Option<f64>| v.map(|v| v * MPS_TO_KMH);
    let mut vehicle = conn.prepare_cached(
        "INSERT OR REPLACE INTO vehicles (run_id, track_id, first_pts, last_pts, class, length_m,
                                          mean_speed_kmh) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
    )?;
    let mut spot = conn.prepare_cached(
        "INSERT INTO spot_speeds (run_id, track_id, line, lane, direction, time_s, speed_kmh)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
    )?;
    for v in vehicles {
        vehicle.execute(params![
            run_id,
            v.track_id,
            v.first_pts,
            v.last_pts,
            v.class,
            v.length_m,
            kmh(v.mean_speed_mps)
        ])?;
        for s in &v.spots {
            spot.execute(params![
                run_id,
                v.track_id,
                s.line,
                s.lane,
                s.direction,
                s.time_s,
                kmh(s.speed_mps)
            ])?;
        }
    }
    Ok(())
}

/// Inserts `m` for run `run_id` (inside the caller's transaction).
pub(crate) fn insert_measures(
    conn: &Connection,
    run_id: i64,
    m: &Measured,
) -> rusqlite::Result<()> {
    insert_vehicles(conn, run_id, &m.vehicles)?;
    let mut row = conn.prepare_cached(
        "INSERT INTO intervals (run_id, line, lane, direction, start_s, interval_s, volume,
                                flow_vph, flow_vphpl, mean_speed_kmh, v85_kmh, headway_mean_s,
                                headway_min_s, gap_mean_s, gap_min_s, occupancy_pct, classes,
                                speed_bins)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18)",
    )?;
    for r in &m.intervals.rows {
        row.execute(params![
            run_id,
            r.line,
            r.lane,
            r.direction,
            r.start_s,
            r.interval_s,
            r.volume,
            r.flow_vph,
            r.flow_vphpl,
            r.mean_speed_kmh,
            r.v85_kmh,
            r.headway_mean_s,
            r.headway_min_s,
            r.gap_mean_s,
            r.gap_min_s,
            r.occupancy_pct,
            counts_json(&m.classes, &r.classes),
            counts_json(&m.bins, &r.speed_bins)
        ])?;
    }
    let mut peak = conn.prepare_cached(
        "INSERT INTO peak_hours (run_id, line, direction, day, start_s, volume, phf)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
    )?;
    for p in &m.intervals.peaks {
        peak.execute(params![
            run_id,
            p.line,
            p.direction,
            p.day,
            p.start_s,
            p.volume,
            p.phf
        ])?;
    }
    if let Some(z) = &m.zones {
        super::zones::insert_zones(conn, run_id, z)?;
    }
    Ok(())
}
