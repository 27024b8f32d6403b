//! The store's writer: [`SqliteWriter`], the [`Sink`] that appends runs to a store file.
//!
//! Frames are kept in memory and written in one short `BEGIN IMMEDIATE` transaction per
//! [`SqliteConfig::batch_frames`] frames, so that several runs can write one file at once: a
//! writer holds the write lock for the milliseconds of a batch's inserts, not for the seconds of
//! its frames' processing, and waits up to [`SqliteConfig::busy_timeout_ms`] for another's. The
//! `runs` row is committed at [`Sink::begin`] with status `incomplete`, and [`Sink::finish`] sets
//! the final status (see the [store docs](super)).

use super::schema::{end_tx, open_for_writing, retry_busy};
use crate::sink::{FrameView, RunEnd, RunInfo, RunStatus, Sink, SinkError};
use crate::source::StreamGap;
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
/// choice: other writers hold the lock for one batch's inserts, milliseconds each, so 30 s covers
/// many runs writing one file at once, and still reports a lock that is stuck).
pub const DEFAULT_BUSY_TIMEOUT_MS: u32 = 30_000;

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

    /// [`SqliteConfig::busy_timeout_ms`] as a duration.
    pub fn busy_timeout(&self) -> Duration {
        Duration::from_millis(u64::from(self.busy_timeout_ms))
    }
}

/// Default retention of a live input's per-frame rows, seconds (roadwatch choice: a day of
/// objects and matches to look into, while a month-long run's file stays the size of a day).
pub const DEFAULT_LIVE_RETENTION_S: f64 = 86_400.0;

/// The `[store]` section of a config file: how long the per-frame rows (`frames`, `objects`,
/// `matches`) are kept. Older ones are deleted in the writer's batches; `tracks`, `crossings`,
/// `skipped_frames`, `gaps` and the traffic measures are always kept. Unset (both `None`): every
/// row is kept for a file, [`DEFAULT_LIVE_RETENTION_S`] for a live input
/// ([`Retention::resolved`]). When both are set, a row older than either limit goes.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Retention {
    /// Keep the rows of the last this many frames, `>= 1`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub retention_frames: Option<u64>,
    /// Keep the rows of frames whose pts is within this many seconds of the newest; `0` keeps
    /// everything (also for a live input).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub retention_s: Option<f64>,
}

impl Retention {
    /// The first frame index whose per-frame rows are kept after a batch whose newest frame is
    /// `index` at `pts`, or `None` to keep every row. `first_at(t)` is the store's first frame
    /// at or after pts `t` (asked only with `retention_s`). One rule for both backends.
    pub(crate) fn cutoff<E>(
        &self,
        index: u64,
        pts: f64,
        first_at: impl FnOnce(f64) -> Result<Option<u64>, E>,
    ) -> Result<Option<u64>, E> {
        let by_frames = self.retention_frames.map(|n| (index + 1).saturating_sub(n));
        let by_time = match self.retention_s.filter(|s| *s > 0.0) {
            Some(s) => first_at(pts - s)?,
            None => None,
        };
        Ok(by_frames.max(by_time).filter(|&c| c > 0))
    }

    /// Checks the ranges; errors name the keys as `store.*`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let Some(f) = self.retention_frames {
            check_range("store.retention_frames", f, 1, u64::MAX)?;
        }
        if let Some(s) = self.retention_s {
            check_range("store.retention_s", s, 0.0, 1e12)?;
        }
        Ok(())
    }

    /// The limits in force for a file (`live = false`) or a live input: the defaults filled in,
    /// `retention_s = 0` removed.
    pub fn resolved(&self, live: bool) -> Retention {
        let mut r = self.clone();
        if live && r.retention_frames.is_none() && r.retention_s.is_none() {
            r.retention_s = Some(DEFAULT_LIVE_RETENTION_S);
        }
        if r.retention_s == Some(0.0) {
            r.retention_s = None;
        }
        r
    }

    /// Whether any row is ever deleted.
    pub fn prunes(&self) -> bool {
        self.retention_frames.is_some() || self.retention_s.is_some_and(|s| s > 0.0)
    }
}

/// A frame waiting for its batch to be written.
#[derive(Debug)]
enum Pending {
    Frame(FrameReport),
    Skipped(u64, String),
}

/// State of the run being written.
#[derive(Debug)]
struct OpenRun {
    id: i64,
    /// Frames stored (committed).
    frames: u64,
    /// Skipped frames recorded (committed).
    skipped: u64,
    /// Frames of the next batch.
    pending: Vec<Pending>,
    /// Vehicles and zone visits released by the measures and not committed yet.
    vehicles: Vec<roadwatch::measures::VehicleMeasure>,
    visits: Vec<roadwatch::zones::ZoneVisit>,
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
    /// Traffic measures of the open run: vehicles stored with the batch after they are
    /// released, intervals at finish (see [`SqliteWriter::with_measures`]).
    measures: Option<super::measures::StoreMeasures>,
    /// How long per-frame rows are kept (see [`SqliteWriter::with_retention`]).
    retention: Retention,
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
        let conn = open_for_writing(&path, config.busy_timeout())?;
        conn.execute_batch("PRAGMA synchronous = NORMAL; PRAGMA foreign_keys = ON;")
            .map_err(sql_err(&path))?;
        conn.set_prepared_statement_cache_capacity(32);
        Ok(SqliteWriter {
            conn,
            path,
            config,
            run: None,
            measures: None,
            retention: Retention::default(),
        })
    }

    /// Deletes per-frame rows older than `retention` in each batch (see [`Retention`]; give it
    /// [`Retention::resolved`]).
    pub fn with_retention(mut self, retention: Retention) -> Self {
        self.retention = retention;
        self
    }

    /// Also stores the traffic measures of each run (tables `vehicles`, `spot_speeds`,
    /// `intervals`, `peak_hours`), computed with `ctx`: a vehicle is written with the first batch
    /// after the measure collector releases it (a short while after its track ended, so memory
    /// does not grow with the vehicles of a long run), the intervals and peak hours at finish.
    pub fn with_measures(mut self, ctx: roadwatch::measures::MeasureContext) -> Self {
        self.measures = Some(super::measures::StoreMeasures::new(ctx));
        self
    }

    /// Also stores the zones of each run (tables `zone_visits`, `od_movements`,
    /// `zone_intervals`) when `ctx` is given; call after [`SqliteWriter::with_measures`].
    pub fn with_zones(mut self, ctx: Option<roadwatch::zones::ZoneContext>) -> Self {
        if let (Some(m), Some(z)) = (&mut self.measures, ctx) {
            m.set_zones(z);
        }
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

    /// Queues one frame and writes the batch when it is full.
    fn push(&mut self, item: Pending) -> Result<(), SinkError> {
        let batch = self.config.batch_frames as usize;
        let run = self.open_run()?;
        run.pending.push(item);
        if run.pending.len() >= batch {
            self.commit_batch()?;
        }
        Ok(())
    }

    /// Writes the queued frames, the vehicles and zone visits released since the last batch and
    /// the run's counters in one immediate transaction. A frame whose rows fail (e.g. a frame
    /// index given twice) is left out whole and its error returned; the others are committed. If
    /// the transaction itself fails (disk full, a lock held too long), it is rolled back and that
    /// error returned, and its frames, vehicles and visits stay queued for the next batch (or
    /// `finish`), so that none is lost when a later one commits.
    fn commit_batch(&mut self) -> Result<(), SinkError> {
        let Some(run) = self.run.as_mut() else {
            return Ok(());
        };
        if run.pending.is_empty() {
            return Ok(());
        }
        let pending = std::mem::take(&mut run.pending);
        // Vehicles and visits released since the last batch go with it (see `measures.rs`).
        if let Some(m) = self.measures.as_mut() {
            run.vehicles.extend(m.drain_vehicles());
            run.visits.extend(m.drain_visits());
        }
        let conn = &self.conn;
        let mut first_frame_error = None;
        let result = retry_busy(self.config.busy_timeout(), || {
            conn.execute_batch("BEGIN IMMEDIATE")
        })
        .and_then(|()| {
            let (mut frames, mut skipped) = (run.frames, run.skipped);
            let written = pending.iter().try_for_each(|item| {
                conn.execute_batch("SAVEPOINT frame")?;
                let one = match item {
                    Pending::Frame(report) => insert_frame(conn, run.id, report),
                    Pending::Skipped(index, reason) => conn
                        .prepare_cached(
                            "INSERT INTO skipped_frames (run_id, frame_index, reason)
                             VALUES (?1, ?2, ?3)",
                        )
                        .and_then(|mut s| s.execute(params![run.id, index, reason]))
                        .map(|_| ()),
                };
                match one {
                    Ok(()) => {
                        match item {
                            Pending::Frame(_) => frames += 1,
                            Pending::Skipped(..) => skipped += 1,
                        }
                        conn.execute_batch("RELEASE frame")
                    }
                    Err(e) if is_row_error(&e) => {
                        first_frame_error.get_or_insert(e);
                        conn.execute_batch("ROLLBACK TO frame; RELEASE frame")
                    }
                    Err(e) => Err(e),
                }
            });
            let retention = &self.retention;
            let result = written
                .and_then(|()| super::measures::insert_vehicles(conn, run.id, &run.vehicles))
                .and_then(|()| super::zones::insert_visits(conn, run.id, &run.visits))
                .and_then(|()| prune(conn, run.id, retention, &pending))
                .and_then(|()| {
                    conn.prepare_cached(
                        "UPDATE runs SET frames = ?2, skipped_frames = ?3 WHERE id = ?1",
                    )?
                    .execute(params![run.id, frames, skipped])
                    .map(|_| (frames, skipped))
                });
            end_tx(conn, result)
        });
        let (frames, skipped) = match result {
            Ok(v) => v,
            Err(e) => {
                // Rolled back: everything stays queued, in order, for the next try.
                let mut retry = pending;
                retry.append(&mut run.pending);
                run.pending = retry;
                return Err(sql_err(&self.path)(e));
            }
        };
        run.frames = frames;
        run.skipped = skipped;
        run.vehicles.clear();
        run.visits.clear();
        first_frame_error.map_or(Ok(()), |e| Err(sql_err(&self.path)(e)))
    }
}

/// Deletes the per-frame rows older than the retention, given the batch just inserted.
fn prune(
    conn: &Connection,
    run_id: i64,
    retention: &Retention,
    batch: &[Pending],
) -> rusqlite::Result<()> {
    let Some(newest) = batch.iter().rev().find_map(|p| match p {
        Pending::Frame(r) => Some(r.meta),
        Pending::Skipped(..) => None,
    }) else {
        return Ok(());
    };
    let cutoff = retention.cutoff(newest.index, newest.pts_seconds, |t| {
        conn.prepare_cached("SELECT MIN(frame_index) FROM frames WHERE run_id = ?1 AND pts >= ?2")?
            .query_row(params![run_id, t], |r| r.get::<_, Option<u64>>(0))
    })?;
    let Some(cutoff) = cutoff else {
        return Ok(());
    };
    for table in ["objects", "matches", "frames"] {
        conn.prepare_cached(&format!(
            "DELETE FROM {table} WHERE run_id = ?1 AND frame_index < ?2"
        ))?
        .execute(params![run_id, cutoff])?;
    }
    Ok(())
}

fn insert_gap(conn: &Connection, run_id: i64, gap: &StreamGap) -> rusqlite::Result<()> {
    // OR REPLACE: the gap open at the end of a run may be given again once closed.
    conn.prepare_cached(
        "INSERT OR REPLACE INTO gaps (run_id, start_utc, end_utc, start_frame, frames_missing,
                                      reason, attempts, duration_s)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
    )?
    .execute(params![
        run_id,
        gap.start_utc,
        gap.end_utc,
        gap.start_frame,
        gap.frames_missing,
        gap.reason,
        gap.attempts,
        gap.duration_s
    ])
    .map(|_| ())
}

/// Whether the error is about a frame's own rows (a constraint), not about the database: such a
/// frame is left out and the rest of its batch written.
fn is_row_error(e: &rusqlite::Error) -> bool {
    e.sqlite_error_code() == Some(rusqlite::ErrorCode::ConstraintViolation)
}

fn insert_run(conn: &Connection, run: &RunInfo, timeout: Duration) -> rusqlite::Result<i64> {
    retry_busy(timeout, || conn.execute_batch("BEGIN IMMEDIATE"))?;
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
    end_tx(conn, result)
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
        let id =
            insert_run(&self.conn, run, self.config.busy_timeout()).map_err(sql_err(&self.path))?;
        self.run = Some(OpenRun {
            id,
            frames: 0,
            skipped: 0,
            pending: Vec::new(),
            vehicles: Vec::new(),
            visits: Vec::new(),
        });
        Ok(())
    }

    /// Queues the frame's row, objects, matches, crossings and ended tracks for its batch. A
    /// frame is stored whole or not at all: if its rows fail (e.g. a frame index given twice),
    /// they are left out, the error is returned by the call that writes the batch, and the rest of
    /// the batch is stored.
    fn frame(&mut self, view: &FrameView<'_>) -> Result<(), SinkError> {
        if let Some(m) = &mut self.measures {
            m.frame(view.report);
        }
        self.push(Pending::Frame(view.report.clone()))
    }

    fn skipped_frame(&mut self, index: u64, reason: &str) -> Result<(), SinkError> {
        self.push(Pending::Skipped(index, reason.to_string()))
    }

    /// Writes the gap's row at once, in its own transaction (a gap is rare, and its row is then
    /// visible while the run goes on).
    fn gap(&mut self, gap: &StreamGap) -> Result<(), SinkError> {
        let id = self.open_run()?.id;
        let conn = &self.conn;
        retry_busy(self.config.busy_timeout(), || {
            conn.execute_batch("BEGIN IMMEDIATE")
        })
        .and_then(|()| end_tx(conn, insert_gap(conn, id, gap)))
        .map_err(sql_err(&self.path))
    }

    /// Writes the last batch, the tracks still open and the final status, end time and error.
    /// The counters stored are the frames actually stored and recorded as skipped (not the ones
    /// in `end`, which count frames delivered). If the store fails here, the run is still marked
    /// `incomplete` with that error when the database lets it, and the first error is returned.
    fn finish(&mut self, end: &RunEnd) -> Result<(), SinkError> {
        self.open_run()?;
        let batch = self.commit_batch();
        let Some(mut run) = self.run.take() else {
            return Ok(());
        };
        // The vehicles and visits of a batch that did not commit go first, then the rest.
        let (unsent_vehicles, unsent_visits) = (
            std::mem::take(&mut run.vehicles),
            std::mem::take(&mut run.visits),
        );
        let measures = self
            .measures
            .as_mut()
            .map(|m| m.take(unsent_vehicles, unsent_visits));
        let conn = &self.conn;
        let timeout = self.config.busy_timeout();
        let update = |status: &str, error: Option<&str>| -> rusqlite::Result<()> {
            conn.prepare_cached(
                "UPDATE runs SET ended_at = ?2, status = ?3, frames = ?4, skipped_frames = ?5,
                                 error = ?6
                 WHERE id = ?1",
            )?
            .execute(params![
                run.id,
                end.ended_at,
                status,
                run.frames,
                run.skipped,
                error
            ])
            .map(|_| ())
        };
        // A failed batch ends the run as incomplete, with the store's error unless the caller
        // already gave the run's error.
        let batch_error = batch.as_ref().err().map(|e| e.to_string());
        let (status, error) = match &batch_error {
            Some(e) => (
                RunStatus::Incomplete,
                Some(end.error.clone().unwrap_or_else(|| e.clone())),
            ),
            None => (end.status, end.error.clone()),
        };
        let last = retry_busy(timeout, || conn.execute_batch("BEGIN IMMEDIATE")).and_then(|()| {
            let result = insert_tracks(conn, run.id, &end.remaining_tracks, true)
                .and_then(|()| match &measures {
                    Some(m) => super::measures::insert_measures(conn, run.id, m),
                    None => Ok(()),
                })
                .and_then(|()| update(status.as_str(), error.as_deref()));
            end_tx(conn, result)
        });
        if let Err(e) = last {
            // Not even the final rows fit: record at least how the run ended.
            let e = sql_err(&self.path)(e);
            let message = error.unwrap_or_else(|| e.to_string());
            let _ = retry_busy(timeout, || conn.execute_batch("BEGIN IMMEDIATE")).and_then(|()| {
                end_tx(conn, update(RunStatus::Incomplete.as_str(), Some(&message)))
            });
            batch?;
            return Err(e);
        }
        batch
    }
}

impl Drop for SqliteWriter {
    /// A store dropped in the middle of a run writes its queued batch, so the frames given so far
    /// are kept; the run stays `incomplete`.
    fn drop(&mut self) {
        // Errors cannot be reported from drop; the run is `incomplete` either way.
        let _ = self.commit_batch();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sink::FrameView;
    use crate::store::schema::ensure_schema;

    fn mem_store() -> SqliteWriter {
        let conn = Connection::open_in_memory().unwrap();
        ensure_schema(&conn, Path::new(":memory:"), Duration::ZERO).unwrap();
        SqliteWriter {
            conn,
            path: PathBuf::from(":memory:"),
            config: SqliteConfig::default(),
            run: None,
            measures: None,
            retention: Retention::default(),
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
