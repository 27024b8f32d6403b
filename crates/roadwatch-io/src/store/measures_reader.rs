//! Reading a run's traffic measures back: the tables of
//! [`MEASURES_SQL`](super::schema::MEASURES_SQL) (`vehicles`, `spot_speeds`, `intervals`) and,
//! where a run configured zones, `od_movements`. Used by `roadwatch report`.

use super::reader::{ReadError, SqliteReader};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One row of the `vehicles` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleRow {
    /// Track id.
    pub track_id: u64,
    /// First presentation time observed, seconds.
    pub first_pts: f64,
    /// Last presentation time observed, seconds.
    pub last_pts: f64,
    /// Length class; `None` without a length.
    pub class: Option<String>,
    /// Length on the ground, metres; `None` without a point calibration.
    pub length_m: Option<f64>,
    /// Mean speed over the track, km/h; `None` without a calibration.
    pub mean_speed_kmh: Option<f64>,
}

/// One row of the `spot_speeds` table: a vehicle at one counting line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpotSpeedRow {
    /// Track id.
    pub track_id: u64,
    /// Line name.
    pub line: String,
    /// Lane, 0-based from the line's start.
    pub lane: u32,
    /// Direction name.
    pub direction: String,
    /// When the vehicle's reference point passed the line, seconds.
    pub time_s: f64,
    /// Spot speed, km/h; `None` without a point calibration.
    pub speed_kmh: Option<f64>,
}

/// One row of the `intervals` table (the `classes` and `speed_bins` columns are left out).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredInterval {
    /// Line (station) name.
    pub line: String,
    /// Lane; `None` for the row over all lanes.
    pub lane: Option<u32>,
    /// Direction name.
    pub direction: String,
    /// Start of the period, seconds.
    pub start_s: f64,
    /// Length of the period, seconds.
    pub interval_s: f64,
    /// Vehicles counted.
    pub volume: u64,
    /// Mean speed, km/h.
    pub mean_speed_kmh: Option<f64>,
    /// 85th-percentile speed, km/h.
    pub v85_kmh: Option<f64>,
    /// Share of the period the lane's detection zone was covered, percent (lane rows only).
    pub occupancy_pct: Option<f64>,
}

/// One row of the `od_movements` table: vehicles of one class from one zone to another in one
/// period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OdMovement {
    /// Start of the period, seconds.
    pub start_s: f64,
    /// End of the period, seconds.
    pub end_s: f64,
    /// Zone the vehicles came from.
    pub origin: String,
    /// Zone they went to.
    pub destination: String,
    /// Length class (as stored; may be empty or `unclassified`).
    pub class: Option<String>,
    /// Number of vehicles.
    pub count: u64,
}

fn sql_err(path: &Path) -> impl FnOnce(rusqlite::Error) -> ReadError + '_ {
    move |source| ReadError::Sqlite {
        path: path.to_path_buf(),
        source,
    }
}

impl SqliteReader {
    /// Whether the store has a table (or view) named `name`.
    pub fn has_table(&self, name: &str) -> Result<bool, ReadError> {
        self.connection()
            .prepare_cached(
                "SELECT COUNT(*) FROM sqlite_master WHERE type IN ('table', 'view') AND name = ?1",
            )
            .and_then(|mut s| s.query_row([name], |r| r.get::<_, i64>(0)))
            .map(|n| n > 0)
            .map_err(sql_err(self.path()))
    }

    /// The measured vehicles of a run, by track id; `None` if the store has no `vehicles` table
    /// (a store written before the measures existed).
    pub fn vehicles(&self, run_id: i64) -> Result<Option<Vec<VehicleRow>>, ReadError> {
        if !self.has_table("vehicles")? {
            return Ok(None);
        }
        let mut stmt = self
            .connection()
            .prepare_cached(
                "SELECT track_id, first_pts, last_pts, class, length_m, mean_speed_kmh
                 FROM vehicles WHERE run_id = ?1 ORDER BY track_id",
            )
            .map_err(sql_err(self.path()))?;
        stmt.query_map([run_id], |r| {
            Ok(VehicleRow {
                track_id: r.get(0)?,
                first_pts: r.get(1)?,
                last_pts: r.get(2)?,
                class: r.get(3)?,
                length_m: r.get(4)?,
                mean_speed_kmh: r.get(5)?,
            })
        })
        .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
        .map(Some)
        .map_err(sql_err(self.path()))
    }

    /// The spot speeds of a run, in time order; `None` if the store has no `spot_speeds` table.
    pub fn spot_speeds(&self, run_id: i64) -> Result<Option<Vec<SpotSpeedRow>>, ReadError> {
        if !self.has_table("spot_speeds")? {
            return Ok(None);
        }
        let mut stmt = self
            .connection()
            .prepare_cached(
                "SELECT track_id, line, lane, direction, time_s, speed_kmh FROM spot_speeds
                 WHERE run_id = ?1 ORDER BY time_s, track_id, line",
            )
            .map_err(sql_err(self.path()))?;
        stmt.query_map([run_id], |r| {
            Ok(SpotSpeedRow {
                track_id: r.get(0)?,
                line: r.get(1)?,
                lane: r.get(2)?,
                direction: r.get(3)?,
                time_s: r.get(4)?,
                speed_kmh: r.get(5)?,
            })
        })
        .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
        .map(Some)
        .map_err(sql_err(self.path()))
    }

    /// The interval rows of a run, by line, direction, lane (all lanes last) and start; `None`
    /// if the store has no `intervals` table.
    pub fn intervals(&self, run_id: i64) -> Result<Option<Vec<StoredInterval>>, ReadError> {
        if !self.has_table("intervals")? {
            return Ok(None);
        }
        let mut stmt = self
            .connection()
            .prepare_cached(
                "SELECT line, lane, direction, start_s, interval_s, volume, mean_speed_kmh,
                        v85_kmh, occupancy_pct
                 FROM intervals WHERE run_id = ?1
                 ORDER BY line, direction, lane IS NULL, lane, start_s",
            )
            .map_err(sql_err(self.path()))?;
        stmt.query_map([run_id], |r| {
            Ok(StoredInterval {
                line: r.get(0)?,
                lane: r.get(1)?,
                direction: r.get(2)?,
                start_s: r.get(3)?,
                interval_s: r.get(4)?,
                volume: r.get(5)?,
                mean_speed_kmh: r.get(6)?,
                v85_kmh: r.get(7)?,
                occupancy_pct: r.get(8)?,
            })
        })
        .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
        .map(Some)
        .map_err(sql_err(self.path()))
    }

    /// The origin-destination movements of a run, by period, origin, destination and class;
    /// `None` if the store has no `od_movements` table (no zones were ever configured).
    pub fn od_movements(&self, run_id: i64) -> Result<Option<Vec<OdMovement>>, ReadError> {
        if !self.has_table("od_movements")? {
            return Ok(None);
        }
        let mut stmt = self
            .connection()
            .prepare_cached(
                "SELECT start_s, end_s, origin, destination, class, count FROM od_movements
                 WHERE run_id = ?1 ORDER BY start_s, origin, destination, class",
            )
            .map_err(sql_err(self.path()))?;
        stmt.query_map([run_id], |r| {
            Ok(OdMovement {
                start_s: r.get(0)?,
                end_s: r.get(1)?,
                origin: r.get(2)?,
                destination: r.get(3)?,
                class: r.get(4)?,
                count: r.get(5)?,
            })
        })
        .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
        .map(Some)
        .map_err(sql_err(self.path()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::schema::{MEASURES_SQL, SCHEMA_SQL};
    use rusqlite::Connection;
    use std::path::PathBuf;

    fn store() -> SqliteReader {
        let conn = Connection::open_in_memory().unwrap();
        conn.execute_batch(SCHEMA_SQL).unwrap();
        conn.execute_batch(MEASURES_SQL).unwrap();
        conn.execute_batch(
            "INSERT INTO runs (id, input, config_json, version, started_at, status, frames,
                               skipped_frames, width, height)
             VALUES (1, 'in', '{}', 'v', 't', 'complete', 0, 0, 10, 10);
             INSERT INTO vehicles VALUES (1, 7, 0.5, 2.5, 'short', 4.4, 81.0);
             INSERT INTO vehicles VALUES (1, 3, 0.1, 1.5, NULL, NULL, NULL);
             INSERT INTO spot_speeds VALUES (1, 7, 'main', 1, 'down', 2.0, 82.5);
             INSERT INTO spot_speeds VALUES (1, 3, 'main', 0, 'down', 1.0, NULL);
             INSERT INTO intervals VALUES (1, 'main', NULL, 'down', 0, 60, 2, 120, 60, 82.5,
                                           82.5, NULL, NULL, NULL, NULL, NULL, '{}', '{}');
             INSERT INTO intervals VALUES (1, 'main', 1, 'down', 0, 60, 1, 60, 60, 82.5, 82.5,
                                           NULL, NULL, NULL, NULL, 3.5, '{}', '{}');",
        )
        .unwrap();
        SqliteReader::from_connection(conn, PathBuf::from("mem.db"))
    }

    #[test]
    fn reads_vehicles_spots_and_intervals_in_order() {
        let r = store();
        let v = r.vehicles(1).unwrap().unwrap();
        assert_eq!(v.iter().map(|v| v.track_id).collect::<Vec<_>>(), [3, 7]);
        assert_eq!(v[1].length_m, Some(4.4));
        assert_eq!(v[0].mean_speed_kmh, None);
        let s = r.spot_speeds(1).unwrap().unwrap();
        assert_eq!(s.iter().map(|s| s.track_id).collect::<Vec<_>>(), [3, 7]);
        assert_eq!(s[1].speed_kmh, Some(82.5));
        let i = r.intervals(1).unwrap().unwrap();
        // Lane rows before the all-lanes row.
        assert_eq!(i[0].lane, Some(1));
        assert_eq!(i[0].occupancy_pct, Some(3.5));
        assert_eq!(i[1].lane, None);
        assert!(r.vehicles(2).unwrap().unwrap().is_empty());
    }

    #[test]
    fn od_movements_only_where_the_table_exists() {
        let r = store();
        // A store written before zones existed has no such table.
        assert!(r.has_table("od_movements").unwrap());
        r.connection()
            .execute_batch("DROP TABLE od_movements;")
            .unwrap();
        assert!(!r.has_table("od_movements").unwrap());
        assert_eq!(r.od_movements(1).unwrap(), None);
        r.connection()
            .execute_batch(
                "CREATE TABLE od_movements (run_id INTEGER, start_s REAL, end_s REAL,
                     origin TEXT, destination TEXT, class TEXT, count INTEGER);
                 INSERT INTO od_movements VALUES (1, 0, 60, 'north', 'east', 'short', 4);
                 INSERT INTO od_movements VALUES (1, 0, 60, 'north', 'east', 'long', 1);
                 INSERT INTO od_movements VALUES (2, 0, 60, 'south', 'east', 'short', 9);",
            )
            .unwrap();
        let od = r.od_movements(1).unwrap().unwrap();
        assert_eq!(od.len(), 2);
        assert_eq!(od[0].class.as_deref(), Some("long"));
        assert_eq!(od.iter().map(|m| m.count).sum::<u64>(), 5);
    }
}
