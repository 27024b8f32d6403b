//! The store's reader: [`SqliteReader`], opened read-only, with its own error type
//! [`ReadError`]. Used by `roadwatch report`, `roadwatch eval counts` and the tests.

use super::schema::{APPLICATION_ID, SCHEMA_VERSION};
use super::writer::DEFAULT_BUSY_TIMEOUT_MS;
use crate::sink::RunStatus;
use roadwatch::count::CountingLine;
use roadwatch::records::{Crossing, SizeClass, TrackSummary};
use rusqlite::{Connection, OpenFlags, params};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Duration;
use thiserror::Error;

/// A store could not be read. Every variant names the file concerned.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ReadError {
    /// SQLite failed on the store at `path`.
    #[error("SQLite store {}: {source}", path.display())]
    Sqlite {
        /// The database file.
        path: PathBuf,
        /// What SQLite said.
        #[source]
        source: rusqlite::Error,
    },
    /// The file holds a roadwatch store of another schema version, or something that is not one.
    #[error("{}: {message}", path.display())]
    Schema {
        /// The database file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A query was given an unusable argument.
    #[error("{}: {message}", path.display())]
    Usage {
        /// The database file.
        path: PathBuf,
        /// What was wrong with the call.
        message: String,
    },
}

/// One row of the `runs` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRow {
    /// Run id, unique within the file, increasing.
    pub id: i64,
    /// The input as given by the user.
    pub input: String,
    /// The pipeline configuration as JSON.
    pub config_json: String,
    /// Program version.
    pub version: String,
    /// Wall-clock start, RFC 3339 UTC.
    pub started_at: String,
    /// Wall-clock end, RFC 3339 UTC; `None` while running or after a kill.
    pub ended_at: Option<String>,
    /// `Incomplete` until the run finished the whole input.
    pub status: RunStatus,
    /// Frames processed (up to the last committed batch while running or after a kill).
    pub frames: u64,
    /// Frames skipped.
    pub skipped_frames: u64,
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// Nominal frame rate, if known.
    pub fps: Option<f64>,
    /// Why the run stopped early, if it did.
    pub error: Option<String>,
}

/// Crossings of one line, lane and direction in one time interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntervalCount {
    /// Counting line name.
    pub line: String,
    /// Lane along the line.
    pub lane: u32,
    /// Direction name.
    pub direction: String,
    /// Start of the interval, seconds of presentation time (a multiple of the interval length).
    pub interval_start_s: f64,
    /// Number of crossings.
    pub count: u64,
}

/// Crossings of one line, lane and direction over a whole run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TotalCount {
    /// Counting line name.
    pub line: String,
    /// Lane along the line.
    pub lane: u32,
    /// Direction name.
    pub direction: String,
    /// Number of crossings.
    pub count: u64,
}

/// The tables and row orders of [`SqliteReader::run_rows`] (shared with the PostgreSQL store's).
pub(crate) const RUN_ROW_TABLES: [(&str, &str); 7] = [
    ("lines", "name"),
    ("frames", "frame_index"),
    ("skipped_frames", "frame_index"),
    ("objects", "frame_index, object_index"),
    ("matches", "frame_index, object_index"),
    ("tracks", "id"),
    ("crossings", "frame_index, track_id, line"),
];

/// The tables of [`SqliteReader::measure_rows`] (shared with the PostgreSQL store's): the live
/// gaps, the traffic measures and the zones.
pub(crate) const MEASURE_ROW_TABLES: [&str; 8] = [
    "gaps",
    "vehicles",
    "spot_speeds",
    "intervals",
    "peak_hours",
    "zone_visits",
    "od_movements",
    "zone_intervals",
];

/// One observation of a track: `(track_id, frame_index, cx, cy)`, centroid in pixels.
pub type TrackPoint = (u64, u64, f32, f32);

/// Reads the runs of a store file back: runs, lines, crossings, tracks, counts, track points
/// and the integrity check. It cannot write (it is not a [`Sink`](crate::sink::Sink)):
///
/// ```compile_fail
/// fn begin(reader: &mut roadwatch_io::store::SqliteReader, run: &roadwatch_io::sink::RunInfo) {
///     roadwatch_io::sink::Sink::begin(reader, run);
/// }
/// ```
///
/// See the [schema docs](super::schema) for the tables and example queries.
#[derive(Debug)]
pub struct SqliteReader {
    conn: Connection,
    path: PathBuf,
}

fn sql_err(path: &Path) -> impl FnOnce(rusqlite::Error) -> ReadError + '_ {
    move |source| ReadError::Sqlite {
        path: path.to_path_buf(),
        source,
    }
}

impl SqliteReader {
    /// Opens an existing store read-only, for the read-back queries. Fails if the file is missing
    /// or is not a roadwatch store of [`SCHEMA_VERSION`]. Works while another process writes.
    ///
    /// Where the file is writable the connection is opened read-write with `query_only` set, so
    /// that, as the last connection, it checkpoints on close and SQLite removes the `-wal` and
    /// `-shm` files (a read-only connection would leave them behind); otherwise read-only.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, ReadError> {
        let path = path.as_ref().to_path_buf();
        let conn = Connection::open_with_flags(
            &path,
            OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .and_then(|c| c.execute_batch("PRAGMA query_only = ON;").map(|()| c))
        .or_else(|_| {
            Connection::open_with_flags(
                &path,
                OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
            )
        })
        .map_err(sql_err(&path))?;
        conn.busy_timeout(Duration::from_millis(u64::from(DEFAULT_BUSY_TIMEOUT_MS)))
            .map_err(sql_err(&path))?;
        let version: i32 = conn
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .map_err(sql_err(&path))?;
        if version != SCHEMA_VERSION {
            return Err(ReadError::Schema {
                path,
                message: format!(
                    "not a roadwatch store of schema version {SCHEMA_VERSION} (user_version is {version})"
                ),
            });
        }
        let id: i32 = conn
            .query_row("PRAGMA application_id", [], |r| r.get(0))
            .map_err(sql_err(&path))?;
        // 0: a store written before the id existed (see the schema docs).
        if id != APPLICATION_ID && id != 0 {
            return Err(ReadError::Schema {
                path,
                message: format!(
                    "not a roadwatch store (application_id is {:#010x}, roadwatch's is {APPLICATION_ID:#010x})",
                    id as u32
                ),
            });
        }
        Ok(SqliteReader { conn, path })
    }

    /// Wraps an already open connection (in-memory stores in unit tests).
    #[cfg(test)]
    pub(crate) fn from_connection(conn: Connection, path: PathBuf) -> Self {
        SqliteReader { conn, path }
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The underlying connection, for ad-hoc queries (see the example queries in the
    /// [schema docs](super::schema)); it refuses writes.
    pub fn connection(&self) -> &Connection {
        &self.conn
    }

    /// Every row a run has in the per-frame tables (`lines`, `frames`, `skipped_frames`,
    /// `objects`, `matches`, `tracks`, `crossings`), one line of text each (`table: v1,v2,...`,
    /// without the run id), in table order then by frame: two runs of the same input and config
    /// give the same lines, whichever database they were written to and however their writes
    /// interleaved with other runs'.
    pub fn run_rows(&self, run_id: i64) -> Result<Vec<String>, ReadError> {
        let mut out = Vec::new();
        for (table, order) in RUN_ROW_TABLES {
            out.extend(self.rows(table, order, run_id)?);
        }
        Ok(out)
    }

    /// Every row a run has in the tables of its gaps, traffic measures and zones (`gaps`,
    /// `vehicles`, `spot_speeds`, `intervals`, `peak_hours`, `zone_visits`, `od_movements`,
    /// `zone_intervals`), written as [`SqliteReader::run_rows`] writes them, each table's lines
    /// sorted as text (so no collation or `NULL` order of a database decides it). A table the
    /// store does not have gives no rows.
    pub fn measure_rows(&self, run_id: i64) -> Result<Vec<String>, ReadError> {
        let mut out = Vec::new();
        for table in MEASURE_ROW_TABLES {
            if self.has_table(table)? {
                let mut rows = self.rows(table, "run_id", run_id)?;
                rows.sort();
                out.extend(rows);
            }
        }
        Ok(out)
    }

    fn rows(&self, table: &str, order: &str, run_id: i64) -> Result<Vec<String>, ReadError> {
        let mut out = Vec::new();
        {
            let mut stmt = self
                .conn
                .prepare(&format!(
                    "SELECT * FROM {table} WHERE run_id = ?1 ORDER BY {order}"
                ))
                .map_err(sql_err(&self.path))?;
            let n = stmt.column_count();
            let rows = stmt
                .query_map([run_id], |r| {
                    let cells = (1..n)
                        .map(|i| r.get_ref(i).map(|v| format!("{v:?}")))
                        .collect::<rusqlite::Result<Vec<String>>>()?;
                    Ok(format!("{table}: {}", cells.join(",")))
                })
                .map_err(sql_err(&self.path))?;
            for row in rows {
                out.push(row.map_err(sql_err(&self.path))?);
            }
        }
        Ok(out)
    }

    fn usage(&self, message: impl Into<String>) -> ReadError {
        ReadError::Usage {
            path: self.path.clone(),
            message: message.into(),
        }
    }

    /// Every run in the file, by id.
    pub fn runs(&self) -> Result<Vec<RunRow>, ReadError> {
        let mut stmt = self
            .conn
            .prepare_cached(
                "SELECT id, input, config_json, version, started_at, ended_at, status, frames,
                        skipped_frames, width, height, fps, error
                 FROM runs ORDER BY id",
            )
            .map_err(sql_err(&self.path))?;
        let rows = stmt
            .query_map([], |r| {
                let status: String = r.get(6)?;
                Ok(RunRow {
                    id: r.get(0)?,
                    input: r.get(1)?,
                    config_json: r.get(2)?,
                    version: r.get(3)?,
                    started_at: r.get(4)?,
                    ended_at: r.get(5)?,
                    status: RunStatus::parse(&status).ok_or_else(|| bad_text(6, &status))?,
                    frames: r.get(7)?,
                    skipped_frames: r.get(8)?,
                    width: r.get(9)?,
                    height: r.get(10)?,
                    fps: r.get(11)?,
                    error: r.get(12)?,
                })
            })
            .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
            .map_err(sql_err(&self.path))?;
        Ok(rows)
    }

    /// The run with this id, if any.
    pub fn run(&self, run_id: i64) -> Result<Option<RunRow>, ReadError> {
        Ok(self.runs()?.into_iter().find(|r| r.id == run_id))
    }

    /// The counting lines of a run, in the order given at `begin`.
    pub fn lines(&self, run_id: i64) -> Result<Vec<CountingLine>, ReadError> {
        let mut stmt = self
            .conn
            .prepare_cached(
                "SELECT name, x1, y1, x2, y2, lanes, directions FROM lines
                 WHERE run_id = ?1 ORDER BY rowid",
            )
            .map_err(sql_err(&self.path))?;
        let rows = stmt
            .query_map([run_id], |r| {
                let lanes: String = r.get(5)?;
                let directions: String = r.get(6)?;
                Ok(CountingLine {
                    name: r.get(0)?,
                    start: [r.get(1)?, r.get(2)?],
                    end: [r.get(3)?, r.get(4)?],
                    lanes: serde_json::from_str(&lanes).map_err(|_| bad_text(5, &lanes))?,
                    directions: serde_json::from_str(&directions)
                        .map_err(|_| bad_text(6, &directions))?,
                })
            })
            .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
            .map_err(sql_err(&self.path))?;
        Ok(rows)
    }

    /// The crossings of a run, in frame order (and stored order within a frame).
    pub fn crossings(&self, run_id: i64) -> Result<Vec<Crossing>, ReadError> {
        let mut stmt = self
            .conn
            .prepare_cached(
                "SELECT track_id, line, lane, direction, frame_index, pts FROM crossings
                 WHERE run_id = ?1 ORDER BY frame_index, rowid",
            )
            .map_err(sql_err(&self.path))?;
        let rows = stmt
            .query_map([run_id], |r| {
                Ok(Crossing {
                    track_id: r.get(0)?,
                    line: r.get(1)?,
                    lane: r.get(2)?,
                    direction: r.get(3)?,
                    frame: r.get(4)?,
                    pts_seconds: r.get(5)?,
                })
            })
            .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
            .map_err(sql_err(&self.path))?;
        Ok(rows)
    }

    /// The tracks of a run (ended during the stream or open at its end), by id.
    pub fn tracks(&self, run_id: i64) -> Result<Vec<TrackSummary>, ReadError> {
        let mut stmt = self
            .conn
            .prepare_cached(
                "SELECT id, first_frame, last_frame, first_pts, last_pts, observations,
                        path_length_px, mean_area_px, size_class, confirmed
                 FROM tracks WHERE run_id = ?1 ORDER BY id",
            )
            .map_err(sql_err(&self.path))?;
        let rows = stmt
            .query_map([run_id], |r| {
                let class: String = r.get(8)?;
                Ok(TrackSummary {
                    id: r.get(0)?,
                    first_frame: r.get(1)?,
                    last_frame: r.get(2)?,
                    first_pts: r.get(3)?,
                    last_pts: r.get(4)?,
                    observations: r.get(5)?,
                    path_length_px: r.get(6)?,
                    mean_area_px: r.get(7)?,
                    size_class: parse_size_class(&class).ok_or_else(|| bad_text(8, &class))?,
                    confirmed: r.get(9)?,
                })
            })
            .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
            .map_err(sql_err(&self.path))?;
        Ok(rows)
    }

    /// Crossings per line, lane, direction and interval of `seconds` of presentation time
    /// (interval start `floor(pts / seconds) * seconds`), ordered by interval, line, lane,
    /// direction. Only non-empty intervals appear. `seconds` must be finite and positive.
    pub fn counts_per_interval(
        &self,
        run_id: i64,
        seconds: f64,
    ) -> Result<Vec<IntervalCount>, ReadError> {
        if !(seconds.is_finite() && seconds > 0.0) {
            return Err(self.usage(format!(
                "interval length must be a positive number of seconds, got {seconds}"
            )));
        }
        let mut stmt = self
            .conn
            .prepare_cached(
                "SELECT line, lane, direction, bucket * ?2 AS start, COUNT(*) FROM (
                     SELECT line, lane, direction,
                            CAST(pts / ?2 AS INTEGER) - (CAST(pts / ?2 AS INTEGER) > pts / ?2)
                                AS bucket
                     FROM crossings WHERE run_id = ?1)
                 GROUP BY line, lane, direction, bucket
                 ORDER BY bucket, line, lane, direction",
            )
            .map_err(sql_err(&self.path))?;
        let rows = stmt
            .query_map(params![run_id, seconds], |r| {
                Ok(IntervalCount {
                    line: r.get(0)?,
                    lane: r.get(1)?,
                    direction: r.get(2)?,
                    interval_start_s: r.get(3)?,
                    count: r.get(4)?,
                })
            })
            .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
            .map_err(sql_err(&self.path))?;
        Ok(rows)
    }

    /// Crossings per line, lane and direction over the whole run (the `counts_total` view),
    /// ordered by line, lane, direction.
    pub fn counts_total(&self, run_id: i64) -> Result<Vec<TotalCount>, ReadError> {
        let mut stmt = self
            .conn
            .prepare_cached(
                "SELECT line, lane, direction, count FROM counts_total
                 WHERE run_id = ?1 ORDER BY line, lane, direction",
            )
            .map_err(sql_err(&self.path))?;
        let rows = stmt
            .query_map([run_id], |r| {
                Ok(TotalCount {
                    line: r.get(0)?,
                    lane: r.get(1)?,
                    direction: r.get(2)?,
                    count: r.get(3)?,
                })
            })
            .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
            .map_err(sql_err(&self.path))?;
        Ok(rows)
    }

    /// Every object observation of a run as `(track_id, frame_index, cx, cy)`, ordered by track
    /// and frame.
    pub fn track_points(&self, run_id: i64) -> Result<Vec<TrackPoint>, ReadError> {
        let mut stmt = self
            .conn
            .prepare_cached(
                "SELECT track_id, frame_index, cx, cy FROM objects
                 WHERE run_id = ?1 ORDER BY track_id, frame_index, object_index",
            )
            .map_err(sql_err(&self.path))?;
        let rows = stmt
            .query_map([run_id], |r| {
                Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?))
            })
            .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
            .map_err(sql_err(&self.path))?;
        Ok(rows)
    }

    /// Number of processed frames stored for a run (counts rows, so it is exact after a kill).
    pub fn frame_count(&self, run_id: i64) -> Result<u64, ReadError> {
        self.conn
            .prepare_cached("SELECT COUNT(*) FROM frames WHERE run_id = ?1")
            .and_then(|mut s| s.query_row([run_id], |r| r.get(0)))
            .map_err(sql_err(&self.path))
    }

    /// The result of `PRAGMA integrity_check`: `["ok"]` for a sound file.
    pub fn integrity_check(&self) -> Result<Vec<String>, ReadError> {
        let mut stmt = self
            .conn
            .prepare("PRAGMA integrity_check")
            .map_err(sql_err(&self.path))?;
        let rows = stmt
            .query_map([], |r| r.get(0))
            .and_then(|rows| rows.collect::<Result<Vec<String>, _>>())
            .map_err(sql_err(&self.path))?;
        Ok(rows)
    }
}

fn parse_size_class(s: &str) -> Option<SizeClass> {
    match s {
        "small" => Some(SizeClass::Small),
        "medium" => Some(SizeClass::Medium),
        "large" => Some(SizeClass::Large),
        _ => None,
    }
}

fn bad_text(column: usize, value: &str) -> rusqlite::Error {
    rusqlite::Error::FromSqlConversionFailure(
        column,
        rusqlite::types::Type::Text,
        format!("unexpected value {value:?}").into(),
    )
}
