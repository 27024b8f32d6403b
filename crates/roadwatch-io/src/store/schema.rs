//! The store's schema: version [`SCHEMA_VERSION`], kept in `PRAGMA user_version`.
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
use rusqlite::Connection;
use std::path::Path;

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

/// The traffic-measure tables (issue 10), created if missing in every store opened for writing
/// (they only add tables, so the schema version stays): `vehicles` (one row per vehicle that
/// crossed a line), `spot_speeds` (one row per vehicle and line), `intervals` (one row per line,
/// lane (`NULL` for all lanes), direction and interval; class and speed-bin counts as JSON
/// objects), `peak_hours`, and the views `vehicle_crossings` (vehicles joined to their spot
/// speeds) and `daily_volumes`. Example: the 85th-percentile speed per quarter hour of lane 0,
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
";

/// Creates the schema in an empty file, or checks the version of an existing store, in one
/// immediate transaction (for writing).
pub(crate) fn ensure_schema(conn: &Connection, path: &Path) -> Result<(), SinkError> {
    conn.execute_batch("BEGIN IMMEDIATE")
        .map_err(sql_err(path))?;
    let result = (|| {
        let version: i32 = conn
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .map_err(sql_err(path))?;
        match version {
            0 => {
                conn.execute_batch(SCHEMA_SQL).map_err(sql_err(path))?;
                conn.execute_batch(MEASURES_SQL).map_err(sql_err(path))?;
                conn.execute_batch(&format!("PRAGMA user_version = {SCHEMA_VERSION}"))
                    .map_err(sql_err(path))?;
                Ok(())
            }
            SCHEMA_VERSION => conn.execute_batch(MEASURES_SQL).map_err(sql_err(path)),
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
