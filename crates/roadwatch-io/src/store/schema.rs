//! The store's schema: version [`SCHEMA_VERSION`], kept in `PRAGMA user_version`, in a file
//! marked as roadwatch's by `PRAGMA application_id` = [`APPLICATION_ID`].
//!
//! # Which files are written
//!
//! The writer checks a file before it writes anything to it, from its header and a read-only
//! look at its schema (the check is repeated inside the transaction that creates the schema):
//!
//! - a missing or empty file, or an SQLite file with no tables, id 0 and version 0: initialised;
//! - our [`APPLICATION_ID`] and version [`SCHEMA_VERSION`]: used as is; an older version would
//!   be migrated (none exists yet); a newer version is refused;
//! - application id 0, version 1 and exactly our tables and columns (a store written by a
//!   roadwatch from before the id existed): adopted, i.e. the id is set and the file used;
//! - anything else (another id, other tables, not SQLite at all): refused, with a message naming
//!   the file and the reason, and left byte-identical (no `-wal` / `-shm` created).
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
//! for other interval lengths use [`SqliteReader::counts_per_interval`](super::SqliteReader::counts_per_interval), or the query below.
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

use super::writer::sql_err;
use crate::sink::SinkError;
use rusqlite::{Connection, OpenFlags};
use std::io::Read;
use std::path::Path;
use std::time::{Duration, Instant};

/// Version of [`SCHEMA_SQL`], stored in `PRAGMA user_version`.
pub const SCHEMA_VERSION: i32 = 1;

/// `PRAGMA application_id` of a roadwatch store: the ASCII bytes `RDWT` (0x52445754), a fixed
/// roadwatch choice, stored big-endian at offset 68 of the file header.
pub const APPLICATION_ID: i32 = 0x5244_5754;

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

/// What a file at a store path is (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum FileKind {
    /// No file, an empty file, or an SQLite file without tables: to be initialised.
    Empty,
    /// Our id and version `0` < version <= [`SCHEMA_VERSION`].
    Ours(i32),
    /// Application id 0, version 1 and exactly our tables: written before the id existed.
    Legacy,
    /// Not ours: the reason it is refused.
    Foreign(String),
}

/// The tables, indexes and views of [`SCHEMA_SQL`] with each table's columns, in a fixed order.
fn objects(conn: &Connection) -> rusqlite::Result<Vec<(String, String, Vec<String>)>> {
    let mut stmt = conn.prepare(
        "SELECT type, name FROM sqlite_master WHERE name NOT LIKE 'sqlite_%' ORDER BY type, name",
    )?;
    let names: Vec<(String, String)> = stmt
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?
        .collect::<Result<_, _>>()?;
    let mut columns = conn.prepare("SELECT name FROM pragma_table_info(?1) ORDER BY cid")?;
    names
        .into_iter()
        .map(|(kind, name)| {
            let cols = if kind == "table" {
                columns
                    .query_map([&name], |r| r.get(0))?
                    .collect::<Result<_, _>>()?
            } else {
                Vec::new()
            };
            Ok((kind, name, cols))
        })
        .collect()
}

/// Classifies the database open on `conn` (read-only queries only).
pub(crate) fn classify(conn: &Connection) -> rusqlite::Result<FileKind> {
    let id: i32 = conn.query_row("PRAGMA application_id", [], |r| r.get(0))?;
    let version: i32 = conn.query_row("PRAGMA user_version", [], |r| r.get(0))?;
    if id == APPLICATION_ID {
        return Ok(match version {
            v if v > SCHEMA_VERSION => FileKind::Foreign(format!(
                "store has schema version {v}, this program writes version {SCHEMA_VERSION}; \
                 use a newer roadwatch or another --db"
            )),
            v if v >= 1 => FileKind::Ours(v),
            v => FileKind::Foreign(format!(
                "roadwatch application_id but schema version {v}: not a valid store"
            )),
        });
    }
    if id != 0 {
        return Ok(FileKind::Foreign(format!(
            "not a roadwatch store (application_id is {:#010x}, roadwatch's is {APPLICATION_ID:#010x}); \
             refusing to write to it",
            id as u32
        )));
    }
    let found = objects(conn)?;
    if found.is_empty() && version == 0 {
        return Ok(FileKind::Empty);
    }
    let reference = Connection::open_in_memory()?;
    reference.execute_batch(SCHEMA_SQL)?;
    if version == 1 && found == objects(&reference)? {
        return Ok(FileKind::Legacy);
    }
    let tables: Vec<&str> = found
        .iter()
        .filter(|(kind, ..)| kind == "table")
        .map(|(_, name, _)| name.as_str())
        .collect();
    Ok(FileKind::Foreign(format!(
        "not a roadwatch store (no roadwatch application_id, user_version {version}, tables: {}); \
         refusing to write to it",
        if tables.is_empty() {
            "none".to_string()
        } else {
            tables.join(", ")
        }
    )))
}

/// The traffic-measure tables (issue 10), created if missing in every store opened for writing
/// (they only add tables, so the schema version stays): `vehicles` (one row per vehicle that
/// crossed a line), `spot_speeds` (one row per vehicle and line), `intervals` (one row per line,
/// lane (`NULL` for all lanes), direction and interval; class and speed-bin counts as JSON
/// objects), `peak_hours`, and the views `vehicle_crossings` (vehicles joined to their spot
/// speeds) and `daily_volumes`; for zones (`[[zones]]`, filled only when zones are configured)
/// `zone_visits` (one row per stay of a vehicle in a zone), `od_movements` (the non-empty cells
/// of the origin-destination matrix per interval and class) and `zone_intervals` (occupancy and
/// queue per zone and interval). Example: the 85th-percentile speed per quarter hour of lane 0,
/// `SELECT start_s, volume, v85_kmh FROM intervals WHERE run_id = 1 AND lane = 0 ORDER BY start_s`.
pub const MEASURES_SQL: &str = "
CREATE TABLE IF NOT EXISTS vehicles (
    run_id         INTEGER NOT NULL REFERENCES runs (id),
    track_id       INTEGER NOT NULL,
    first_pts      REAL    NOT NULL,
    last_pts       REAL    NOT NULL,
    class          TEXT,
    length_m       REAL,
    mean_speed_kmh REAL,
    PRIMARY KEY (run_id, track_id)
);
CREATE TABLE IF NOT EXISTS spot_speeds (
    run_id    INTEGER NOT NULL REFERENCES runs (id),
    track_id  INTEGER NOT NULL,
    line      TEXT    NOT NULL,
    lane      INTEGER NOT NULL,
    direction TEXT    NOT NULL,
    time_s    REAL    NOT NULL,
    speed_kmh REAL
);
CREATE TABLE IF NOT EXISTS intervals (
    run_id         INTEGER NOT NULL REFERENCES runs (id),
    line           TEXT    NOT NULL,
    lane           INTEGER,
    direction      TEXT    NOT NULL,
    start_s        REAL    NOT NULL,
    interval_s     REAL    NOT NULL,
    volume         INTEGER NOT NULL,
    flow_vph       REAL    NOT NULL,
    flow_vphpl     REAL    NOT NULL,
    mean_speed_kmh REAL,
    v85_kmh        REAL,
    headway_mean_s REAL,
    headway_min_s  REAL,
    gap_mean_s     REAL,
    gap_min_s      REAL,
    occupancy_pct  REAL,
    classes        TEXT    NOT NULL,
    speed_bins     TEXT    NOT NULL
);
CREATE TABLE IF NOT EXISTS peak_hours (
    run_id    INTEGER NOT NULL REFERENCES runs (id),
    line      TEXT    NOT NULL,
    direction TEXT    NOT NULL,
    day       INTEGER NOT NULL,
    start_s   REAL    NOT NULL,
    volume    INTEGER NOT NULL,
    phf       REAL    NOT NULL
);
CREATE VIEW IF NOT EXISTS vehicle_crossings AS
    SELECT v.run_id, v.track_id, s.line, s.lane, s.direction, s.time_s, s.speed_kmh,
           v.mean_speed_kmh, v.length_m, v.class
    FROM vehicles v JOIN spot_speeds s ON s.run_id = v.run_id AND s.track_id = v.track_id;
CREATE VIEW IF NOT EXISTS daily_volumes AS
    SELECT run_id, line, direction, CAST(start_s / 86400 AS INTEGER) AS day,
           SUM(volume) AS volume
    FROM intervals WHERE lane IS NULL
    GROUP BY run_id, line, direction, day;
CREATE TABLE IF NOT EXISTS zone_visits (
    run_id      INTEGER NOT NULL REFERENCES runs (id),
    track_id    INTEGER NOT NULL,
    zone        TEXT    NOT NULL,
    enter_frame INTEGER NOT NULL,
    leave_frame INTEGER NOT NULL,
    enter_s     REAL    NOT NULL,
    leave_s     REAL    NOT NULL,
    dwell_s     REAL    NOT NULL
);
CREATE TABLE IF NOT EXISTS od_movements (
    run_id      INTEGER NOT NULL REFERENCES runs (id),
    start_s     REAL    NOT NULL,
    end_s       REAL    NOT NULL,
    origin      TEXT    NOT NULL,
    destination TEXT    NOT NULL,
    class       TEXT    NOT NULL,
    count       INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS zone_intervals (
    run_id        INTEGER NOT NULL REFERENCES runs (id),
    zone          TEXT    NOT NULL,
    start_s       REAL    NOT NULL,
    end_s         REAL    NOT NULL,
    occupancy_pct REAL    NOT NULL,
    queue_max     INTEGER NOT NULL,
    queue_mean    REAL    NOT NULL,
    queue_max_m   REAL
);
";

/// The live-stream table, created if missing in every store opened for writing (it only adds a
/// table, so the schema version stays): `gaps`, one row per gap of a live run, `start_utc` and
/// `end_utc` (RFC 3339 UTC; `end_utc` `NULL` for a gap still open when the run stopped),
/// `start_frame` (index of the first frame after the gap), `frames_missing` (when known),
/// `reason`, `attempts` (connection attempts), `duration_s`. Example: the gaps of run 1,
/// `SELECT start_utc, end_utc, duration_s, reason FROM gaps WHERE run_id = 1 ORDER BY start_frame`.
pub const LIVE_SQL: &str = "
CREATE TABLE IF NOT EXISTS gaps (
    run_id         INTEGER NOT NULL REFERENCES runs (id),
    start_utc      TEXT    NOT NULL,
    end_utc        TEXT,
    start_frame    INTEGER NOT NULL,
    frames_missing INTEGER,
    reason         TEXT    NOT NULL,
    attempts       INTEGER NOT NULL,
    duration_s     REAL    NOT NULL,
    PRIMARY KEY (run_id, start_frame)
) WITHOUT ROWID;
";

/// Looks at the file at `path` without changing it: its header, then (for an SQLite file) its
/// schema through a read-only connection that creates no `-wal` / `-shm` file.
pub(crate) fn identify(path: &Path, busy_timeout: Duration) -> Result<FileKind, SinkError> {
    let mut header = Vec::with_capacity(100);
    match std::fs::File::open(path) {
        Ok(f) => f
            .take(100)
            .read_to_end(&mut header)
            .map_err(|source| SinkError::Io {
                path: path.to_path_buf(),
                source,
            })?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(FileKind::Empty),
        Err(source) => {
            return Err(SinkError::Io {
                path: path.to_path_buf(),
                source,
            });
        }
    };
    if header.is_empty() {
        return Ok(FileKind::Empty);
    }
    if header.len() < 100 || !header.starts_with(b"SQLite format 3\0") {
        return Ok(FileKind::Foreign(
            "not an SQLite database (so not a roadwatch store); refusing to write to it".into(),
        ));
    }
    let id = i32::from_be_bytes([header[68], header[69], header[70], header[71]]);
    if id != 0 && id != APPLICATION_ID {
        return Ok(FileKind::Foreign(format!(
            "not a roadwatch store (application_id is {:#010x}, roadwatch's is {APPLICATION_ID:#010x}); \
             refusing to write to it",
            id as u32
        )));
    }
    // A WAL file with no `-wal` beside it is read as immutable (the main file is then the whole
    // database), so that no `-shm` is created; otherwise an ordinary read-only connection.
    let wal_mode = header[18] == 2;
    let mut wal = path.as_os_str().to_owned();
    wal.push("-wal");
    let immutable = wal_mode && !Path::new(&wal).exists();
    let conn = if immutable {
        let uri = format!(
            "file:{}?immutable=1",
            path.to_string_lossy()
                .replace('%', "%25")
                .replace('?', "%3f")
                .replace('#', "%23")
        );
        Connection::open_with_flags(
            uri,
            OpenFlags::SQLITE_OPEN_READ_ONLY
                | OpenFlags::SQLITE_OPEN_URI
                | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
    } else {
        Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
    }
    .map_err(sql_err(path))?;
    conn.busy_timeout(busy_timeout).map_err(sql_err(path))?;
    retry_busy(busy_timeout, || classify(&conn)).map_err(sql_err(path))
}

/// Whether SQLite said the database is busy or locked.
pub(crate) fn is_busy(e: &rusqlite::Error) -> bool {
    matches!(
        e.sqlite_error_code(),
        Some(rusqlite::ErrorCode::DatabaseBusy | rusqlite::ErrorCode::DatabaseLocked)
    )
}

/// Runs `op` until it does not fail with `SQLITE_BUSY` / `SQLITE_LOCKED` or `timeout` has
/// passed: for the cases SQLite's busy handler does not cover (a journal-mode change, a
/// read-to-write upgrade, two processes creating the schema at once).
pub(crate) fn retry_busy<T>(
    timeout: Duration,
    mut op: impl FnMut() -> rusqlite::Result<T>,
) -> rusqlite::Result<T> {
    let deadline = Instant::now() + timeout;
    let mut pause = Duration::from_millis(2);
    loop {
        match op() {
            Err(e) if is_busy(&e) && Instant::now() < deadline => {
                std::thread::sleep(pause);
                pause = (pause * 2).min(Duration::from_millis(50));
            }
            other => return other,
        }
    }
}

/// Ends the open transaction: `COMMIT` if `result` is `Ok`, else `ROLLBACK` (whose own error is
/// dropped: the first error is the one to report). A failed `COMMIT` is rolled back too.
pub(crate) fn end_tx<T>(conn: &Connection, result: rusqlite::Result<T>) -> rusqlite::Result<T> {
    let result = result.and_then(|v| conn.execute_batch("COMMIT").map(|()| v));
    if result.is_err() && !conn.is_autocommit() {
        let _ = conn.execute_batch("ROLLBACK");
    }
    result
}

/// Refusal of the file at `path` as `kind` describes, if it is [`FileKind::Foreign`].
fn refuse(path: &Path, kind: &FileKind) -> Result<(), SinkError> {
    match kind {
        FileKind::Foreign(message) => Err(SinkError::Schema {
            path: path.to_path_buf(),
            message: message.clone(),
        }),
        _ => Ok(()),
    }
}

/// Checks the file at `path` (nothing written if it is refused), then opens it for writing:
/// creates the schema in an empty file, adopts a legacy store, and switches to WAL mode.
pub(crate) fn open_for_writing(
    path: &Path,
    busy_timeout: Duration,
) -> Result<Connection, SinkError> {
    refuse(path, &identify(path, busy_timeout)?)?;
    let conn = Connection::open(path).map_err(sql_err(path))?;
    conn.busy_timeout(busy_timeout).map_err(sql_err(path))?;
    ensure_schema(&conn, path, busy_timeout)?;
    let mode: String = retry_busy(busy_timeout, || {
        conn.query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
    })
    .map_err(sql_err(path))?;
    if !mode.eq_ignore_ascii_case("wal") {
        return Err(SinkError::Schema {
            path: path.to_path_buf(),
            message: format!("cannot switch to WAL mode (journal_mode is {mode})"),
        });
    }
    Ok(conn)
}

/// Creates the schema in an empty database, adopts a legacy store or checks the version, in one
/// immediate transaction (the check is repeated there: another process may have created the
/// schema since [`identify`]).
pub(crate) fn ensure_schema(
    conn: &Connection,
    path: &Path,
    busy_timeout: Duration,
) -> Result<(), SinkError> {
    let kind = retry_busy(busy_timeout, || {
        conn.execute_batch("BEGIN IMMEDIATE")?;
        let result = classify(conn).and_then(|kind| {
            match kind {
                FileKind::Empty => {
                    conn.execute_batch(SCHEMA_SQL)?;
                    conn.execute_batch(MEASURES_SQL)?;
                    conn.execute_batch(LIVE_SQL)?;
                    conn.execute_batch(&format!(
                        "PRAGMA application_id = {APPLICATION_ID}; \
                         PRAGMA user_version = {SCHEMA_VERSION};"
                    ))?;
                }
                FileKind::Legacy => {
                    conn.execute_batch(MEASURES_SQL)?;
                    conn.execute_batch(LIVE_SQL)?;
                    conn.execute_batch(&format!("PRAGMA application_id = {APPLICATION_ID}"))?;
                }
                // Version 1 is the first with an id: no older version to migrate yet; the
                // measure tables only add tables (created if missing).
                FileKind::Ours(_) => {
                    conn.execute_batch(MEASURES_SQL)?;
                    conn.execute_batch(LIVE_SQL)?;
                }
                FileKind::Foreign(_) => {}
            }
            Ok(kind)
        });
        match result {
            Ok(FileKind::Foreign(m)) => {
                let _ = conn.execute_batch("ROLLBACK");
                Ok(FileKind::Foreign(m))
            }
            other => end_tx(conn, other),
        }
    })
    .map_err(sql_err(path))?;
    refuse(path, &kind)
}
