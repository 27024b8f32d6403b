//! The store's writer: [`SqliteWriter`], the [`Sink`] that appends runs to a store file.
//!
//! Frames are grouped into transactions of [`SqliteConfig::batch_frames`] frames; the `runs` row
//! is committed at [`Sink::begin`] with status `incomplete`, and [`Sink::finish`] sets the final
//! status (see the [store docs](super)).

use super::schema::ensure_schema;
use crate::sink::{FrameView, RunEnd, RunInfo, Sink, SinkError};
use roadwatch::config::{ConfigError, check_range};
use roadwatch::records::{FrameReport, TrackSummary};
use rusqlite::{Connection, params};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Duration;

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

/// Settings of the [`SqliteWriter`].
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

/// The SQLite store's writer: writes runs as a [`Sink`]. Read them back with
/// [`SqliteReader`](super::SqliteReader).
///
/// See the [schema docs](super::schema) for the tables and example queries.
#[derive(Debug)]
pub struct SqliteWriter {
    conn: Connection,
    path: PathBuf,
    config: SqliteConfig,
    run: Option<OpenRun>,
    /// Traffic measures of the open run, stored at finish (see [`SqliteWriter::with_measures`]).
    measures: Option<super::measures::StoreMeasures>,
}

/// Wraps an SQLite error with the store's path.
pub(crate) fn sql_err(path: &Path) -> impl FnOnce(rusqlite::Error) -> SinkError + '_ {
    move |source| SinkError::Sqlite {
        path: path.to_path_buf(),
        source,
    }
}

impl SqliteWriter {
    /// Opens the store at `path` for writing with the default [`SqliteConfig`], creating the file
    /// and schema if needed; runs already in the file are kept (new runs are appended).
    pub fn create(path: impl AsRef<Path>) -> Result<Self, SinkError> {
        Self::create_with_config(path, SqliteConfig::default())
    }

    /// Like [`SqliteWriter::create`] with explicit settings.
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
        ensure_schema(&conn, &path)?;
        Ok(SqliteWriter {
            conn,
            path,
            config,
            run: None,
            measures: None,
        })
    }

    /// Also stores the traffic measures of each run (tables `vehicles`, `spot_speeds`,
    /// `intervals`, `peak_hours`), computed with `ctx` and written at finish.
    pub fn with_measures(mut self, ctx: roadwatch::measures::MeasureContext) -> Self {
        self.measures = Some(super::measures::StoreMeasures::new(ctx));
        self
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
    /// [schema docs](super::schema)).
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

impl Sink for SqliteWriter {
    /// Inserts the `runs` row (status `incomplete`) and the counting lines, committed at once.
    fn begin(&mut self, run: &RunInfo) -> Result<(), SinkError> {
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
    fn frame(&mut self, view: &FrameView<'_>) -> Result<(), SinkError> {
        let report = view.report;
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
        if let Some(m) = &mut self.measures {
            m.frame(report);
        }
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
        let measures = self.measures.as_mut().map(|m| m.take());
        let result = insert_tracks(&self.conn, id, &end.remaining_tracks, true).and_then(|()| {
            if let Some(m) = &measures {
                super::measures::insert_measures(&self.conn, id, m)?;
            }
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

impl Drop for SqliteWriter {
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
    use crate::sink::FrameView;

    fn mem_store() -> SqliteWriter {
        let conn = Connection::open_in_memory().unwrap();
        ensure_schema(&conn, Path::new(":memory:")).unwrap();
        SqliteWriter {
            conn,
            path: PathBuf::from(":memory:"),
            config: SqliteConfig::default(),
            run: None,
            measures: None,
        }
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
    fn frame_before_begin_is_a_usage_error() {
        let mut store = mem_store();
        let err = store
            .frame(&FrameView::of(&FrameReport::default()))
            .unwrap_err();
        assert!(matches!(err, SinkError::Usage { .. }), "{err}");
        assert!(err.to_string().contains("begin"), "{err}");
    }
}
