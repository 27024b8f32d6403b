//! The SQLite store: roadwatch's default output.
//!
//! One file holds any number of runs. The store writes in WAL mode (`journal_mode=WAL`,
//! `synchronous=NORMAL`) and groups frames into transactions of
//! [`SqliteConfig::batch_frames`] frames, so a run killed at any moment (even by `SIGKILL`)
//! leaves a valid database holding every frame up to its last committed batch. The `runs` row is
//! written with status `incomplete` in [`Sink::begin`] and committed at once; [`Sink::finish`]
//! sets the final status. The database can be read while a run is writing it (WAL readers do not
//! block the writer).
//!
//! # Schema (version [`SCHEMA_VERSION`], kept in `PRAGMA user_version`)
//!
//! The full text is [`SCHEMA_SQL`]. Frame indexes are 0-based; `pts` are presentation times in
//! seconds; positions and sizes are in pixels of the input frame.
//!
//! | table | one row per | columns |
//! | --- | --- | --- |
//! | `runs` | run | `id`, `input`, `config_json`, `version`, `started_at`, `ended_at`, `status` (`complete`/`incomplete`), `frames`, `skipped_frames`, `width`, `height`, `fps`, `error` |
//! | `lines` | counting line of a run | `run_id`, `name`, `x1`, `y1`, `x2`, `y2`, `lanes` (JSON array of fractions), `directions` (JSON array `[left_to_right, right_to_left]`) |
//! | `frames` | processed frame | `run_id`, `frame_index`, `pts`, `threshold`, `object_count` |
//! | `skipped_frames` | undecodable frame | `run_id`, `frame_index`, `reason` |
//! | `objects` | object in a frame | `run_id`, `frame_index`, `object_index`, `track_id`, `x`, `y`, `w`, `h` (bounding box), `cx`, `cy` (centroid), `area`, `mean_r`, `mean_g`, `mean_b` |
//! | `matches` | match of an object to a previous one | `run_id`, `frame_index`, `object_index`, `previous_frame`, `previous_index`, `track_id`, `dissimilarity`, `dx`, `dy`, `kx`, `ky` (the transform), `disp_x`, `disp_y` (centroid displacement) |
//! | `tracks` | track | `run_id`, `id`, `first_frame`, `last_frame`, `first_pts`, `last_pts`, `observations`, `path_length_px`, `mean_area_px`, `size_class` (`small`/`medium`/`large`), `confirmed` (0/1), `open_at_end` (1 if the track was still open when the stream ended) |
//! | `crossings` | counted crossing | `run_id`, `track_id`, `line`, `lane`, `direction`, `frame_index`, `pts` |
//!
//! Views: `counts_per_minute (run_id, line, lane, direction, interval_start_s, count)` over 60 s
//! intervals of `pts` (`interval_start_s = floor(pts / 60) * 60`), and
//! `counts_total (run_id, line, lane, direction, count)`. SQLite has no parameterised views:
//! for other interval lengths use [`SqliteStore::counts_per_interval`], or the query below.
//!
//! # Example queries
//!
//! ```sql
//! -- The latest run and how it ended.
//! SELECT id, input, status, frames, skipped_frames FROM runs ORDER BY id DESC LIMIT 1;
//!
//! -- Vehicles per line and direction per minute (all lanes together).
//! SELECT line, direction, interval_start_s, SUM(count) AS vehicles
//! FROM counts_per_minute WHERE run_id = 1
//! GROUP BY line, direction, interval_start_s ORDER BY interval_start_s, line, direction;
//!
//! -- Vehicles per line, lane and direction per 15 minutes.
//! SELECT line, lane, direction,
//!        (CAST(pts / 900 AS INTEGER) - (CAST(pts / 900 AS INTEGER) > pts / 900)) * 900 AS start_s,
//!        COUNT(*) AS vehicles
//! FROM crossings WHERE run_id = 1 GROUP BY line, lane, direction, start_s;
//!
//! -- Mean speed of each confirmed track in pixels per frame.
//! SELECT id, path_length_px / MAX(last_frame - first_frame, 1) AS px_per_frame
//! FROM tracks WHERE run_id = 1 AND confirmed ORDER BY id;
//!
//! -- Mean displacement per match (px/frame) of each track, from the matches table.
//! SELECT track_id, AVG(disp_x / (frame_index - previous_frame)) AS vx,
//!        AVG(disp_y / (frame_index - previous_frame)) AS vy
//! FROM matches WHERE run_id = 1 GROUP BY track_id;
//!
//! -- Trajectory of track 5.
//! SELECT frame_index, cx, cy FROM objects WHERE run_id = 1 AND track_id = 5 ORDER BY frame_index;
//!
//! -- Large vehicles per direction.
//! SELECT c.direction, COUNT(*) FROM crossings c
//! JOIN tracks t ON t.run_id = c.run_id AND t.id = c.track_id
//! WHERE c.run_id = 1 AND t.size_class = 'large' GROUP BY c.direction;
//!
//! -- Busiest frames.
//! SELECT frame_index, pts, object_count, threshold FROM frames
//! WHERE run_id = 1 ORDER BY object_count DESC LIMIT 10;
//! ```

use super::{RunEnd, RunInfo, RunStatus, Sink, SinkError};
use roadwatch::config::{ConfigError, check_range};
use roadwatch::count::CountingLine;
use roadwatch::report::{Crossing, FrameReport, SizeClass, TrackSummary};
use rusqlite::{Connection, OpenFlags, params};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Version of [`SCHEMA_SQL`], stored in `PRAGMA user_version`.
pub const SCHEMA_VERSION: i32 = 1;

/// The whole schema: tables, indexes and views (see the [module docs](self)).
pub const SCHEMA_SQL: &str = "
CREATE TABLE IF NOT EXISTS runs (
    id             INTEGER PRIMARY KEY,
    input          TEXT    NOT NULL,
    config_json    TEXT    NOT NULL,
    version        TEXT    NOT NULL,
    started_at     TEXT    NOT NULL,
    ended_at       TEXT,
    status         TEXT    NOT NULL CHECK (status IN ('complete', 'incomplete')),
    frames         INTEGER NOT NULL DEFAULT 0,
    skipped_frames INTEGER NOT NULL DEFAULT 0,
    width          INTEGER NOT NULL,
    height         INTEGER NOT NULL,
    fps            REAL,
    error          TEXT
);
CREATE TABLE IF NOT EXISTS lines (
    run_id     INTEGER NOT NULL REFERENCES runs (id),
    name       TEXT    NOT NULL,
    x1         REAL    NOT NULL,
    y1         REAL    NOT NULL,
    x2         REAL    NOT NULL,
    y2         REAL    NOT NULL,
    lanes      TEXT    NOT NULL,
    directions TEXT    NOT NULL,
    PRIMARY KEY (run_id, name)
);
CREATE TABLE IF NOT EXISTS frames (
    run_id       INTEGER NOT NULL REFERENCES runs (id),
    frame_index  INTEGER NOT NULL,
    pts          REAL    NOT NULL,
    threshold    REAL    NOT NULL,
    object_count INTEGER NOT NULL,
    PRIMARY KEY (run_id, frame_index)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS skipped_frames (
    run_id      INTEGER NOT NULL REFERENCES runs (id),
    frame_index INTEGER NOT NULL,
    reason      TEXT    NOT NULL,
    PRIMARY KEY (run_id, frame_index)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS objects (
    run_id       INTEGER NOT NULL REFERENCES runs (id),
    frame_index  INTEGER NOT NULL,
    object_index INTEGER NOT NULL,
    track_id     INTEGER NOT NULL,
    x            INTEGER NOT NULL,
    y            INTEGER NOT NULL,
    w            INTEGER NOT NULL,
    h            INTEGER NOT NULL,
    cx           REAL    NOT NULL,
    cy           REAL    NOT NULL,
    area         INTEGER NOT NULL,
    mean_r       REAL    NOT NULL,
    mean_g       REAL    NOT NULL,
    mean_b       REAL    NOT NULL,
    PRIMARY KEY (run_id, frame_index, object_index)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS matches (
    run_id         INTEGER NOT NULL REFERENCES runs (id),
    frame_index    INTEGER NOT NULL,
    object_index   INTEGER NOT NULL,
    previous_frame INTEGER NOT NULL,
    previous_index INTEGER NOT NULL,
    track_id       INTEGER NOT NULL,
    dissimilarity  REAL    NOT NULL,
    dx             REAL    NOT NULL,
    dy             REAL    NOT NULL,
    kx             REAL    NOT NULL,
    ky             REAL    NOT NULL,
    disp_x         REAL    NOT NULL,
    disp_y         REAL    NOT NULL,
    PRIMARY KEY (run_id, frame_index, object_index)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS tracks (
    run_id         INTEGER NOT NULL REFERENCES runs (id),
    id             INTEGER NOT NULL,
    first_frame    INTEGER NOT NULL,
    last_frame     INTEGER NOT NULL,
    first_pts      REAL    NOT NULL,
    last_pts       REAL    NOT NULL,
    observations   INTEGER NOT NULL,
    path_length_px REAL    NOT NULL,
    mean_area_px   REAL    NOT NULL,
    size_class     TEXT    NOT NULL CHECK (size_class IN ('small', 'medium', 'large')),
    confirmed      INTEGER NOT NULL,
    open_at_end    INTEGER NOT NULL DEFAULT 0,
    PRIMARY KEY (run_id, id)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS crossings (
    run_id      INTEGER NOT NULL REFERENCES runs (id),
    track_id    INTEGER NOT NULL,
    line        TEXT    NOT NULL,
    lane        INTEGER NOT NULL,
    direction   TEXT    NOT NULL,
    frame_index INTEGER NOT NULL,
    pts         REAL    NOT NULL
);
CREATE INDEX IF NOT EXISTS crossings_run_frame ON crossings (run_id, frame_index);
CREATE INDEX IF NOT EXISTS tracks_run_last_frame ON tracks (run_id, last_frame);
CREATE VIEW IF NOT EXISTS counts_per_minute AS
    SELECT run_id, line, lane, direction,
           (CAST(pts / 60.0 AS INTEGER) - (CAST(pts / 60.0 AS INTEGER) > pts / 60.0)) * 60.0
               AS interval_start_s,
           COUNT(*) AS count
    FROM crossings
    GROUP BY run_id, line, lane, direction, interval_start_s;
CREATE VIEW IF NOT EXISTS counts_total AS
    SELECT run_id, line, lane, direction, COUNT(*) AS count
    FROM crossings
    GROUP BY run_id, line, lane, direction;
";

/// Default number of frames per transaction.
///
/// roadwatch choice: at 25 fps a batch is 4 s of video, so a killed run loses at most that much,
/// while one commit per 100 frames keeps the commit cost negligible next to the row inserts.
pub const DEFAULT_BATCH_FRAMES: u32 = 100;

/// Largest allowed [`SqliteConfig::batch_frames`] (roadwatch choice: beyond this a killed run
/// loses minutes of video, and the WAL grows large between commits).
pub const MAX_BATCH_FRAMES: u32 = 1_000_000;

/// Default time to wait for a lock held by another connection, in milliseconds (roadwatch
/// choice: long enough for a reader's short query, short enough to report a stuck lock).
pub const DEFAULT_BUSY_TIMEOUT_MS: u32 = 5_000;

/// Settings of the [`SqliteStore`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SqliteConfig {
    /// Frames (processed or skipped) per transaction, `1..=MAX_BATCH_FRAMES`.
    pub batch_frames: u32,
    /// Time to wait for a lock held by another connection, milliseconds.
    pub busy_timeout_ms: u32,
}

impl Default for SqliteConfig {
    fn default() -> Self {
        SqliteConfig {
            batch_frames: DEFAULT_BATCH_FRAMES,
            busy_timeout_ms: DEFAULT_BUSY_TIMEOUT_MS,
        }
    }
}

impl SqliteConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "sqlite.batch_frames",
            self.batch_frames,
            1,
            MAX_BATCH_FRAMES,
        )?;
        check_range("sqlite.busy_timeout_ms", self.busy_timeout_ms, 0, 3_600_000)?;
        Ok(())
    }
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

/// One observation of a track: `(track_id, frame_index, cx, cy)`, centroid in pixels.
pub type TrackPoint = (u64, u64, f32, f32);

/// State of the run being written.
#[derive(Debug)]
struct OpenRun {
    id: i64,
    frames: u64,
    skipped: u64,
    /// Frames handled since the last commit.
    pending: u32,
    /// Whether a batch transaction is open.
    in_tx: bool,
}

/// The SQLite store: writes runs as a [`Sink`] and reads them back.
///
/// See the [module docs](self) for the schema and example queries.
#[derive(Debug)]
pub struct SqliteStore {
    conn: Connection,
    path: PathBuf,
    config: SqliteConfig,
    read_only: bool,
    run: Option<OpenRun>,
}

fn sql_err(path: &Path) -> impl FnOnce(rusqlite::Error) -> SinkError + '_ {
    move |source| SinkError::Sqlite {
        path: path.to_path_buf(),
        source,
    }
}

impl SqliteStore {
    /// Opens the store at `path` for writing with the default [`SqliteConfig`], creating the file
    /// and schema if needed; runs already in the file are kept (new runs are appended).
    pub fn create(path: impl AsRef<Path>) -> Result<Self, SinkError> {
        Self::create_with_config(path, SqliteConfig::default())
    }

    /// Like [`SqliteStore::create`] with explicit settings.
    pub fn create_with_config(
        path: impl AsRef<Path>,
        config: SqliteConfig,
    ) -> Result<Self, SinkError> {
        let path = path.as_ref().to_path_buf();
        config.validate().map_err(|source| SinkError::Config {
            path: path.clone(),
            source,
        })?;
        let conn = Connection::open(&path).map_err(sql_err(&path))?;
        conn.busy_timeout(Duration::from_millis(u64::from(config.busy_timeout_ms)))
            .map_err(sql_err(&path))?;
        let mode: String = conn
            .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
            .map_err(sql_err(&path))?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(SinkError::Schema {
                path,
                message: format!("cannot switch to WAL mode (journal_mode is {mode})"),
            });
        }
        conn.execute_batch("PRAGMA synchronous = NORMAL; PRAGMA foreign_keys = ON;")
            .map_err(sql_err(&path))?;
        conn.set_prepared_statement_cache_capacity(32);
        Self::ensure_schema(&conn, &path)?;
        Ok(SqliteStore {
            conn,
            path,
            config,
            read_only: false,
            run: None,
        })
    }

    /// Opens an existing store read-only, for the read-back queries. Fails if the file is missing
    /// or is not a roadwatch store of [`SCHEMA_VERSION`]. Works while another process writes.
    ///
    /// Where the file is writable the connection is opened read-write with `query_only` set, so
    /// that, as the last connection, it checkpoints on close and SQLite removes the `-wal` and
    /// `-shm` files (a read-only connection would leave them behind); otherwise read-only.
    pub fn open_read(path: impl AsRef<Path>) -> Result<Self, SinkError> {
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
        let config = SqliteConfig::default();
        conn.busy_timeout(Duration::from_millis(u64::from(config.busy_timeout_ms)))
            .map_err(sql_err(&path))?;
        let version: i32 = conn
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .map_err(sql_err(&path))?;
        if version != SCHEMA_VERSION {
            return Err(SinkError::Schema {
                path,
                message: format!(
                    "not a roadwatch store of schema version {SCHEMA_VERSION} (user_version is {version})"
                ),
            });
        }
        Ok(SqliteStore {
            conn,
            path,
            config,
            read_only: true,
            run: None,
        })
    }

    fn ensure_schema(conn: &Connection, path: &Path) -> Result<(), SinkError> {
        conn.execute_batch("BEGIN IMMEDIATE")
            .map_err(sql_err(path))?;
        let result = (|| {
            let version: i32 = conn
                .query_row("PRAGMA user_version", [], |r| r.get(0))
                .map_err(sql_err(path))?;
            match version {
                0 => {
                    conn.execute_batch(SCHEMA_SQL).map_err(sql_err(path))?;
                    conn.execute_batch(&format!("PRAGMA user_version = {SCHEMA_VERSION}"))
                        .map_err(sql_err(path))?;
                    Ok(())
                }
                SCHEMA_VERSION => Ok(()),
                other => Err(SinkError::Schema {
                    path: path.to_path_buf(),
                    message: format!(
                        "store has schema version {other}, this program writes version {SCHEMA_VERSION}"
                    ),
                }),
            }
        })();
        match result {
            Ok(()) => conn.execute_batch("COMMIT").map_err(sql_err(path)),
            Err(e) => {
                // The original error matters more than a failed rollback.
                let _ = conn.execute_batch("ROLLBACK");
                Err(e)
            }
        }
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The settings in use.
    pub fn config(&self) -> &SqliteConfig {
        &self.config
    }

    /// Id of the run being written, if one is open.
    pub fn current_run_id(&self) -> Option<i64> {
        self.run.as_ref().map(|r| r.id)
    }

    /// The underlying connection, for ad-hoc queries (see the example queries in the
    /// [module docs](self)).
    pub fn connection(&self) -> &Connection {
        &self.conn
    }

    fn usage(&self, message: impl Into<String>) -> SinkError {
        SinkError::Usage {
            path: self.path.clone(),
            message: message.into(),
        }
    }

    fn open_run(&mut self) -> Result<&mut OpenRun, SinkError> {
        match self.run.as_mut() {
            Some(run) => Ok(run),
            None => Err(SinkError::Usage {
                path: self.path.clone(),
                message: "no run is open: call begin first".into(),
            }),
        }
    }

    /// Opens the batch transaction if none is open.
    fn ensure_tx(&mut self) -> Result<(), SinkError> {
        let in_tx = self.open_run()?.in_tx;
        if !in_tx {
            self.conn
                .execute_batch("BEGIN")
                .map_err(sql_err(&self.path))?;
            self.open_run()?.in_tx = true;
        }
        Ok(())
    }

    /// Counts one handled frame and commits when the batch is full.
    fn end_item(&mut self) -> Result<(), SinkError> {
        let batch = self.config.batch_frames;
        let run = self.open_run()?;
        run.pending += 1;
        if run.pending >= batch {
            self.commit_batch()?;
        }
        Ok(())
    }

    /// Updates the run's frame counters and commits the open batch, if any.
    fn commit_batch(&mut self) -> Result<(), SinkError> {
        let Some(run) = self.run.as_mut() else {
            return Ok(());
        };
        if !run.in_tx {
            return Ok(());
        }
        self.conn
            .prepare_cached("UPDATE runs SET frames = ?2, skipped_frames = ?3 WHERE id = ?1")
            .and_then(|mut s| s.execute(params![run.id, run.frames, run.skipped]))
            .map_err(sql_err(&self.path))?;
        self.conn
            .execute_batch("COMMIT")
            .map_err(sql_err(&self.path))?;
        run.in_tx = false;
        run.pending = 0;
        Ok(())
    }

    /// Every run in the file, by id.
    pub fn runs(&self) -> Result<Vec<RunRow>, SinkError> {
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
    pub fn run(&self, run_id: i64) -> Result<Option<RunRow>, SinkError> {
        Ok(self.runs()?.into_iter().find(|r| r.id == run_id))
    }

    /// The counting lines of a run, in the order given at `begin`.
    pub fn lines(&self, run_id: i64) -> Result<Vec<CountingLine>, SinkError> {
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
    pub fn crossings(&self, run_id: i64) -> Result<Vec<Crossing>, SinkError> {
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
    pub fn tracks(&self, run_id: i64) -> Result<Vec<TrackSummary>, SinkError> {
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
    ) -> Result<Vec<IntervalCount>, SinkError> {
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
    pub fn counts_total(&self, run_id: i64) -> Result<Vec<TotalCount>, SinkError> {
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
    pub fn track_points(&self, run_id: i64) -> Result<Vec<TrackPoint>, SinkError> {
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
    pub fn frame_count(&self, run_id: i64) -> Result<u64, SinkError> {
        self.conn
            .prepare_cached("SELECT COUNT(*) FROM frames WHERE run_id = ?1")
            .and_then(|mut s| s.query_row([run_id], |r| r.get(0)))
            .map_err(sql_err(&self.path))
    }

    /// The result of `PRAGMA integrity_check`: `["ok"]` for a sound file.
    pub fn integrity_check(&self) -> Result<Vec<String>, SinkError> {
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

fn insert_run(conn: &Connection, run: &RunInfo) -> rusqlite::Result<i64> {
    conn.execute_batch("BEGIN IMMEDIATE")?;
    let result = (|| {
        conn.prepare_cached(
            "INSERT INTO runs (input, config_json, version, started_at, status, width, height, fps)
             VALUES (?1, ?2, ?3, ?4, 'incomplete', ?5, ?6, ?7)",
        )?
        .execute(params![
            run.input,
            run.config_json,
            run.version,
            run.started_at,
            run.width,
            run.height,
            run.fps
        ])?;
        let id = conn.last_insert_rowid();
        let mut stmt = conn.prepare_cached(
            "INSERT INTO lines (run_id, name, x1, y1, x2, y2, lanes, directions)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
        )?;
        for line in &run.lines {
            let lanes = serde_json::to_string(&line.lanes)
                .map_err(|e| rusqlite::Error::ToSqlConversionFailure(Box::new(e)))?;
            let directions = serde_json::to_string(&line.directions)
                .map_err(|e| rusqlite::Error::ToSqlConversionFailure(Box::new(e)))?;
            stmt.execute(params![
                id,
                line.name,
                line.start[0],
                line.start[1],
                line.end[0],
                line.end[1],
                lanes,
                directions
            ])?;
        }
        Ok(id)
    })();
    match result {
        Ok(id) => {
            conn.execute_batch("COMMIT")?;
            Ok(id)
        }
        Err(e) => {
            let _ = conn.execute_batch("ROLLBACK");
            Err(e)
        }
    }
}

fn insert_frame(conn: &Connection, run_id: i64, report: &FrameReport) -> rusqlite::Result<()> {
    let frame = report.meta.index;
    conn.prepare_cached(
        "INSERT INTO frames (run_id, frame_index, pts, threshold, object_count)
         VALUES (?1, ?2, ?3, ?4, ?5)",
    )?
    .execute(params![
        run_id,
        frame,
        report.meta.pts_seconds,
        report.threshold,
        report.objects.len() as u64
    ])?;
    if !report.objects.is_empty() {
        let mut stmt = conn.prepare_cached(
            "INSERT INTO objects (run_id, frame_index, object_index, track_id, x, y, w, h, cx, cy,
                                  area, mean_r, mean_g, mean_b)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14)",
        )?;
        for o in &report.objects {
            stmt.execute(params![
                run_id,
                frame,
                o.index,
                o.track_id,
                o.bbox.x,
                o.bbox.y,
                o.bbox.width,
                o.bbox.height,
                o.centroid.0,
                o.centroid.1,
                o.area_px,
                o.mean_rgb[0],
                o.mean_rgb[1],
                o.mean_rgb[2]
            ])?;
        }
    }
    if !report.matches.is_empty() {
        let mut stmt = conn.prepare_cached(
            "INSERT INTO matches (run_id, frame_index, object_index, previous_frame, previous_index,
                                  track_id, dissimilarity, dx, dy, kx, ky, disp_x, disp_y)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13)",
        )?;
        for m in &report.matches {
            stmt.execute(params![
                run_id,
                frame,
                m.object_index,
                m.previous_frame,
                m.previous_index,
                m.track_id,
                m.dissimilarity,
                m.transform.dx,
                m.transform.dy,
                m.transform.kx,
                m.transform.ky,
                m.displacement.0,
                m.displacement.1
            ])?;
        }
    }
    if !report.crossings.is_empty() {
        let mut stmt = conn.prepare_cached(
            "INSERT INTO crossings (run_id, track_id, line, lane, direction, frame_index, pts)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
        )?;
        for c in &report.crossings {
            stmt.execute(params![
                run_id,
                c.track_id,
                c.line,
                c.lane,
                c.direction,
                c.frame,
                c.pts_seconds
            ])?;
        }
    }
    insert_tracks(conn, run_id, &report.ended_tracks, false)
}

fn insert_tracks(
    conn: &Connection,
    run_id: i64,
    tracks: &[TrackSummary],
    open_at_end: bool,
) -> rusqlite::Result<()> {
    if tracks.is_empty() {
        return Ok(());
    }
    // OR REPLACE: a track reported twice (ended, then again as open at the end) keeps its last
    // summary instead of failing the run.
    let mut stmt = conn.prepare_cached(
        "INSERT OR REPLACE INTO tracks (run_id, id, first_frame, last_frame, first_pts, last_pts,
                                        observations, path_length_px, mean_area_px, size_class,
                                        confirmed, open_at_end)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12)",
    )?;
    for t in tracks {
        stmt.execute(params![
            run_id,
            t.id,
            t.first_frame,
            t.last_frame,
            t.first_pts,
            t.last_pts,
            t.observations,
            t.path_length_px,
            t.mean_area_px,
            t.size_class.as_str(),
            t.confirmed,
            open_at_end
        ])?;
    }
    Ok(())
}

impl Sink for SqliteStore {
    /// Inserts the `runs` row (status `incomplete`) and the counting lines, committed at once.
    fn begin(&mut self, run: &RunInfo) -> Result<(), SinkError> {
        if self.read_only {
            return Err(self.usage("store was opened read-only"));
        }
        if let Some(open) = &self.run {
            return Err(self.usage(format!("run {} is still open: call finish first", open.id)));
        }
        let id = insert_run(&self.conn, run).map_err(sql_err(&self.path))?;
        self.run = Some(OpenRun {
            id,
            frames: 0,
            skipped: 0,
            pending: 0,
            in_tx: false,
        });
        Ok(())
    }

    /// Stores the frame's row, objects, matches, crossings and ended tracks. A frame is stored
    /// whole or not at all: if an insert fails (e.g. a frame index given twice), its rows are
    /// rolled back, the error returned, and the batch goes on.
    fn frame(&mut self, report: &FrameReport) -> Result<(), SinkError> {
        self.ensure_tx()?;
        let id = self.open_run()?.id;
        let conn = &self.conn;
        conn.execute_batch("SAVEPOINT frame")
            .map_err(sql_err(&self.path))?;
        if let Err(e) = insert_frame(conn, id, report) {
            // The insert error is the one to report; a failed rollback leaves the savepoint's
            // rows to the batch.
            let _ = conn.execute_batch("ROLLBACK TO frame; RELEASE frame");
            return Err(sql_err(&self.path)(e));
        }
        conn.execute_batch("RELEASE frame")
            .map_err(sql_err(&self.path))?;
        self.open_run()?.frames += 1;
        self.end_item()
    }

    fn skipped_frame(&mut self, index: u64, reason: &str) -> Result<(), SinkError> {
        self.ensure_tx()?;
        let id = self.open_run()?.id;
        self.conn
            .prepare_cached(
                "INSERT INTO skipped_frames (run_id, frame_index, reason) VALUES (?1, ?2, ?3)",
            )
            .and_then(|mut s| s.execute(params![id, index, reason]))
            .map_err(sql_err(&self.path))?;
        self.open_run()?.skipped += 1;
        self.end_item()
    }

    /// Stores the tracks still open, sets the final status, counters, end time and error, and
    /// commits. The counters stored are the ones in `end`.
    fn finish(&mut self, end: &RunEnd) -> Result<(), SinkError> {
        self.ensure_tx()?;
        let id = self.open_run()?.id;
        let result = insert_tracks(&self.conn, id, &end.remaining_tracks, true).and_then(|()| {
            self.conn
                .prepare_cached(
                    "UPDATE runs SET ended_at = ?2, status = ?3, frames = ?4, skipped_frames = ?5,
                                     error = ?6
                     WHERE id = ?1",
                )?
                .execute(params![
                    id,
                    end.ended_at,
                    end.status.as_str(),
                    end.frames,
                    end.skipped_frames,
                    end.error
                ])?;
            self.conn.execute_batch("COMMIT")
        });
        match result {
            Ok(()) => {
                self.run = None;
                Ok(())
            }
            Err(e) => Err(sql_err(&self.path)(e)),
        }
    }
}

impl Drop for SqliteStore {
    /// A store dropped in the middle of a run commits its partial batch, so the frames written so
    /// far are kept; the run stays `incomplete`.
    fn drop(&mut self) {
        // Errors cannot be reported from drop; the run is `incomplete` either way.
        let _ = self.commit_batch();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mem_store() -> SqliteStore {
        let conn = Connection::open_in_memory().unwrap();
        SqliteStore::ensure_schema(&conn, Path::new(":memory:")).unwrap();
        SqliteStore {
            conn,
            path: PathBuf::from(":memory:"),
            config: SqliteConfig::default(),
            read_only: false,
            run: None,
        }
    }

    fn insert_crossing(store: &SqliteStore, run_id: i64, pts: f64, line: &str, dir: &str) {
        store
            .conn
            .execute(
                "INSERT INTO runs (id, input, config_json, version, started_at, status, width, height)
                 VALUES (?1, 'x', '{}', 'v', 't', 'incomplete', 1, 1) ON CONFLICT DO NOTHING",
                [run_id],
            )
            .unwrap();
        store
            .conn
            .execute(
                "INSERT INTO crossings (run_id, track_id, line, lane, direction, frame_index, pts)
                 VALUES (?1, 1, ?2, 0, ?3, 0, ?4)",
                params![run_id, line, dir, pts],
            )
            .unwrap();
    }

    #[test]
    fn config_defaults_validate_and_bounds_are_checked() {
        assert!(SqliteConfig::default().validate().is_ok());
        let zero = SqliteConfig {
            batch_frames: 0,
            ..SqliteConfig::default()
        };
        assert!(zero.validate().is_err());
        let parsed: SqliteConfig = serde_json::from_str("{\"batch_frames\": 7}").unwrap();
        assert_eq!(parsed.batch_frames, 7);
        assert_eq!(parsed.busy_timeout_ms, DEFAULT_BUSY_TIMEOUT_MS);
        assert!(serde_json::from_str::<SqliteConfig>("{\"batch\": 7}").is_err());
    }

    #[test]
    fn per_minute_view_floors_pts_including_negative() {
        let store = mem_store();
        for pts in [0.0, 59.9, 60.0, 61.0, 119.99, 120.0, -0.5] {
            insert_crossing(&store, 1, pts, "a", "up");
        }
        let mut stmt = store
            .conn
            .prepare("SELECT interval_start_s, count FROM counts_per_minute ORDER BY 1")
            .unwrap();
        let rows: Vec<(f64, u64)> = stmt
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(rows, [(-60.0, 1), (0.0, 2), (60.0, 3), (120.0, 1)]);
        let per_min = store.counts_per_interval(1, 60.0).unwrap();
        let got: Vec<(f64, u64)> = per_min
            .iter()
            .map(|c| (c.interval_start_s, c.count))
            .collect();
        assert_eq!(got, rows);
        let per_half = store.counts_per_interval(1, 30.0).unwrap();
        let got: Vec<(f64, u64)> = per_half
            .iter()
            .map(|c| (c.interval_start_s, c.count))
            .collect();
        assert_eq!(
            got,
            [
                (-30.0, 1),
                (0.0, 1),
                (30.0, 1),
                (60.0, 2),
                (90.0, 1),
                (120.0, 1)
            ]
        );
        assert!(store.counts_per_interval(1, 0.0).is_err());
        assert!(store.counts_per_interval(1, f64::NAN).is_err());
    }

    #[test]
    fn documented_example_queries_run() {
        let store = mem_store();
        insert_crossing(&store, 1, 3.0, "a", "up");
        let queries = [
            "SELECT id, input, status, frames, skipped_frames FROM runs ORDER BY id DESC LIMIT 1",
            "SELECT line, direction, interval_start_s, SUM(count) AS vehicles
             FROM counts_per_minute WHERE run_id = 1
             GROUP BY line, direction, interval_start_s ORDER BY interval_start_s, line, direction",
            "SELECT line, lane, direction,
                    (CAST(pts / 900 AS INTEGER) - (CAST(pts / 900 AS INTEGER) > pts / 900)) * 900 AS start_s,
                    COUNT(*) AS vehicles
             FROM crossings WHERE run_id = 1 GROUP BY line, lane, direction, start_s",
            "SELECT id, path_length_px / MAX(last_frame - first_frame, 1) AS px_per_frame
             FROM tracks WHERE run_id = 1 AND confirmed ORDER BY id",
            "SELECT track_id, AVG(disp_x / (frame_index - previous_frame)) AS vx,
                    AVG(disp_y / (frame_index - previous_frame)) AS vy
             FROM matches WHERE run_id = 1 GROUP BY track_id",
            "SELECT frame_index, cx, cy FROM objects WHERE run_id = 1 AND track_id = 5 ORDER BY frame_index",
            "SELECT c.direction, COUNT(*) FROM crossings c
             JOIN tracks t ON t.run_id = c.run_id AND t.id = c.track_id
             WHERE c.run_id = 1 AND t.size_class = 'large' GROUP BY c.direction",
            "SELECT frame_index, pts, object_count, threshold FROM frames
             WHERE run_id = 1 ORDER BY object_count DESC LIMIT 10",
        ];
        for q in queries {
            let mut stmt = store.conn.prepare(q).unwrap_or_else(|e| panic!("{q}: {e}"));
            let _ = stmt.query_map([], |_| Ok(())).unwrap().count();
        }
        let row: (String, i64) = store
            .conn
            .query_row(
                "SELECT line, SUM(count) FROM counts_per_minute WHERE run_id = 1 GROUP BY line",
                [],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .unwrap();
        assert_eq!(row, ("a".to_string(), 1));
    }

    #[test]
    fn frame_before_begin_is_a_usage_error() {
        let mut store = mem_store();
        let err = store.frame(&FrameReport::default()).unwrap_err();
        assert!(matches!(err, SinkError::Usage { .. }), "{err}");
        assert!(err.to_string().contains("begin"), "{err}");
    }
}
