//! [`PgWriter`], the [`Sink`] that appends runs to a PostgreSQL store.
//!
//! Batching is the [`SqliteWriter`](crate::store::SqliteWriter)'s: frames are kept in memory
//! and written in one transaction per [`PgConfig::batch_frames`] frames; the `runs` row is
//! committed at [`Sink::begin`] with status `incomplete` and [`Sink::finish`] sets the final
//! status. Every write is idempotent, so that a transaction whose connection dropped is simply
//! sent again on a new connection: the run id is drawn from the `runs` sequence before the row is
//! inserted (`ON CONFLICT (id) DO NOTHING`), per-frame rows are inserted with
//! `ON CONFLICT DO NOTHING` on their `(run_id, frame_index, ...)` keys, counters are set (not
//! added to), the tracks and gaps are upserted and the measures and zone rows of a run are deleted
//! and inserted again. Retention ([`PgWriter::with_retention`]) deletes the old per-frame rows in
//! each batch's transaction, after its inserts, as the SQLite store does (a re-sent batch's rows
//! older than the window are deleted again).
//! A dropped connection is retried with backoff for [`PgConfig::reconnect_timeout_ms`]; a frame
//! is never lost (its batch stays in memory until a commit succeeds) nor stored twice.
//!
//! Several writers may append runs to one database at once: each draws its own run id and only
//! writes rows of that run.

use super::zones::{insert_visits, replace_zones, upsert_gap};
use super::{PgConn, big};
use crate::queue::JobFence;
use crate::sink::{FrameView, RunEnd, RunInfo, RunStatus, Sink, SinkError};
use crate::source::StreamGap;
use crate::store::Retention;
use crate::store::measures::{Measured, StoreMeasures, counts_json};
use roadwatch::config::{ConfigError, check_range};
use roadwatch::records::{FrameReport, TrackSummary};
use serde::{Deserialize, Serialize};

/// Settings of the [`PgWriter`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PgConfig {
    /// Frames (processed or skipped) per transaction, `1..=MAX_BATCH_FRAMES`.
    pub batch_frames: u32,
    /// How long a lost connection is retried (reconnect, re-send) before the run fails, ms.
    pub reconnect_timeout_ms: u32,
}

/// Default of [`PgConfig::reconnect_timeout_ms`] (roadwatch choice: a database restart or a
/// fail-over takes seconds to a minute; 2 minutes covers it and still reports a database that
/// is gone).
pub const DEFAULT_RECONNECT_TIMEOUT_MS: u32 = 120_000;

impl Default for PgConfig {
    fn default() -> Self {
        PgConfig {
            batch_frames: crate::store::DEFAULT_BATCH_FRAMES,
            reconnect_timeout_ms: DEFAULT_RECONNECT_TIMEOUT_MS,
        }
    }
}

impl PgConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "postgres.batch_frames",
            self.batch_frames,
            1,
            crate::store::MAX_BATCH_FRAMES,
        )?;
        check_range(
            "postgres.reconnect_timeout_ms",
            self.reconnect_timeout_ms,
            0,
            3_600_000,
        )?;
        Ok(())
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
    /// Frames and skipped frames stored (committed).
    frames: u64,
    skipped: u64,
    /// Last frame index queued, of processed and of skipped frames (they must increase).
    last_frame: Option<u64>,
    last_skipped: Option<u64>,
    pending: Vec<Pending>,
    /// Vehicles and zone visits released by the measures and not committed yet.
    vehicles: Vec<roadwatch::measures::VehicleMeasure>,
    visits: Vec<roadwatch::zones::ZoneVisit>,
}

/// The PostgreSQL store's writer (`--db postgres://...`): writes runs as a [`Sink`] into the
/// tables of the [schema](super::schema). Read them back with [`PgReader`](super::PgReader).
pub struct PgWriter {
    conn: PgConn,
    config: PgConfig,
    run: Option<OpenRun>,
    measures: Option<StoreMeasures>,
    fence: Option<JobFence>,
    /// How long per-frame rows are kept (see [`PgWriter::with_retention`]).
    retention: Retention,
}

impl std::fmt::Debug for PgWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PgWriter")
            .field("db", &self.conn.shown)
            .field("config", &self.config)
            .field("run", &self.run.as_ref().map(|r| r.id))
            .finish()
    }
}

impl PgWriter {
    /// Connects to the database at `url` (`postgres://` or `postgresql://`) with the default
    /// [`PgConfig`], creating the schema if the database has none.
    pub fn create(url: &str) -> Result<Self, SinkError> {
        Self::create_with_config(url, PgConfig::default())
    }

    /// Like [`PgWriter::create`] with explicit settings.
    pub fn create_with_config(url: &str, config: PgConfig) -> Result<Self, SinkError> {
        let mut conn = PgConn::new(url, config.reconnect_timeout_ms)?;
        config.validate().map_err(|source| SinkError::Config {
            path: conn.shown.clone().into(),
            source,
        })?;
        conn.ensure_schema()?;
        Ok(PgWriter {
            conn,
            config,
            run: None,
            measures: None,
            fence: None,
            retention: Retention::default(),
        })
    }

    /// Also stores the traffic measures of each run, as
    /// [`SqliteWriter::with_measures`](crate::store::SqliteWriter::with_measures) does.
    pub fn with_measures(mut self, ctx: roadwatch::measures::MeasureContext) -> Self {
        self.measures = Some(StoreMeasures::new(ctx));
        self
    }

    /// Also stores the zones of each run (tables `zone_visits`, `od_movements`,
    /// `zone_intervals`) when `ctx` is given, as
    /// [`SqliteWriter::with_zones`](crate::store::SqliteWriter::with_zones) does; call after
    /// [`PgWriter::with_measures`].
    pub fn with_zones(mut self, ctx: Option<roadwatch::zones::ZoneContext>) -> Self {
        if let (Some(m), Some(z)) = (&mut self.measures, ctx) {
            m.set_zones(z);
        }
        self
    }

    /// Deletes per-frame rows (`frames`, `objects`, `matches`) older than `retention` in each
    /// batch, as [`SqliteWriter::with_retention`](crate::store::SqliteWriter::with_retention)
    /// does (give it [`Retention::resolved`]).
    pub fn with_retention(mut self, retention: Retention) -> Self {
        self.retention = retention;
        self
    }

    /// Ties the runs written to a claimed job of the [queue](crate::queue): `begin` records the
    /// run in the job, and `finish` completes the job in the same transaction that marks the run
    /// complete, only while this worker still holds it (else the run stays `incomplete`, marked
    /// superseded, and `finish` fails).
    pub fn with_job(mut self, fence: JobFence) -> Self {
        self.fence = Some(fence);
        self
    }

    /// The database, as shown in messages (without a password).
    pub fn shown(&self) -> &str {
        &self.conn.shown
    }

    /// Id of the run being written, if one is open.
    pub fn current_run_id(&self) -> Option<i64> {
        self.run.as_ref().map(|r| r.id)
    }

    /// Connections made again after one was lost, since this writer was created.
    pub fn reconnects(&self) -> u64 {
        self.conn.reconnects
    }

    fn usage(&self, message: impl Into<String>) -> SinkError {
        SinkError::Usage {
            path: self.conn.shown.clone().into(),
            message: message.into(),
        }
    }

    /// Queues one frame and writes the batch when it is full.
    fn push(&mut self, item: Pending) -> Result<(), SinkError> {
        let batch = self.config.batch_frames as usize;
        let Some(run) = self.run.as_mut() else {
            return Err(self.usage("no run is open: call begin first"));
        };
        let (last, index) = match &item {
            Pending::Frame(r) => (&mut run.last_frame, r.meta.index),
            Pending::Skipped(i, _) => (&mut run.last_skipped, *i),
        };
        if last.is_some_and(|l| index <= l) {
            let message = format!(
                "frame {index} given after frame {}: frames must come in stream order, once each",
                last.unwrap_or_default()
            );
            return Err(self.usage(message));
        }
        *last = Some(index);
        run.pending.push(item);
        if run.pending.len() >= batch {
            self.commit_batch()?;
        }
        Ok(())
    }

    /// Writes the queued frames, the vehicles and zone visits the measures released since the
    /// last batch, and the run's counters in one transaction, retried on a new connection if the
    /// connection drops; the frames, vehicles and visits stay queued until it commits (a batch
    /// that fails for good is tried again with the next one, or at `finish`).
    pub(super) fn commit_batch(&mut self) -> Result<(), SinkError> {
        let Some(run) = self.run.as_mut() else {
            return Ok(());
        };
        if run.pending.is_empty() {
            return Ok(());
        }
        if let Some(m) = self.measures.as_mut() {
            run.vehicles.extend(m.drain_vehicles());
            run.visits.extend(m.drain_visits());
        }
        let frames = run.frames
            + run
                .pending
                .iter()
                .filter(|p| matches!(p, Pending::Frame(_)))
                .count() as u64;
        let skipped = run.skipped + run.pending.len() as u64 - (frames - run.frames);
        let (id, pending, retention) = (run.id, &run.pending, &self.retention);
        let (vehicles, visits) = (&run.vehicles, &run.visits);
        self.conn.transact(|tx| {
            insert_batch(tx, id, pending)?;
            upsert_vehicles(tx, id, vehicles)?;
            insert_visits(tx, id, visits)?;
            prune(tx, id, retention, pending)?;
            tx.execute(
                "UPDATE runs SET frames = $2, skipped_frames = $3 WHERE id = $1",
                &[&id, &big(frames), &big(skipped)],
            )?;
            Ok(())
        })?;
        run.frames = frames;
        run.skipped = skipped;
        run.pending.clear();
        run.vehicles.clear();
        run.visits.clear();
        Ok(())
    }
}

#[cfg(test)]
impl PgWriter {
    /// Commits every transaction, then sends it again in full (what a retry after a lost
    /// `COMMIT` reply does), for the idempotence tests.
    pub(super) fn resend_every_transaction(&mut self) {
        self.conn.resend_every_transaction = true;
    }

    /// Queues `reports` again as if their batch had not been acknowledged: the counters go back
    /// by as many frames (what a retry after a lost `COMMIT` reply sends).
    pub(super) fn resend_for_test(&mut self, reports: Vec<FrameReport>) {
        let run = self.run.as_mut().expect("an open run");
        run.frames -= reports.len() as u64;
        run.pending = reports.into_iter().map(Pending::Frame).collect();
    }
}

/// Deletes the per-frame rows older than the retention, given the batch just inserted (the
/// SQLite store's rule: the older of the frame-count and the time cutoff wins).
fn prune(
    tx: &mut postgres::Transaction<'_>,
    run_id: i64,
    retention: &Retention,
    batch: &[Pending],
) -> Result<(), postgres::Error> {
    let Some(newest) = batch.iter().rev().find_map(|p| match p {
        Pending::Frame(r) => Some(r.meta),
        Pending::Skipped(..) => None,
    }) else {
        return Ok(());
    };
    let cutoff = retention.cutoff(newest.index, newest.pts_seconds, |t| {
        Ok::<_, postgres::Error>(
            tx.query_one(
                "SELECT MIN(frame_index) FROM frames WHERE run_id = $1 AND pts >= $2",
                &[&run_id, &t],
            )?
            .get::<_, Option<i64>>(0)
            .map(|v| u64::try_from(v).unwrap_or(0)),
        )
    })?;
    let Some(cutoff) = cutoff else {
        return Ok(());
    };
    for table in ["objects", "matches", "frames"] {
        tx.execute(
            &format!("DELETE FROM {table} WHERE run_id = $1 AND frame_index < $2"),
            &[&run_id, &big(cutoff)],
        )?;
    }
    Ok(())
}

fn insert_batch(
    tx: &mut postgres::Transaction<'_>,
    run_id: i64,
    pending: &[Pending],
) -> Result<(), postgres::Error> {
    let frame = tx.prepare(
        "INSERT INTO frames (run_id, frame_index, pts, threshold, object_count)
         VALUES ($1, $2, $3, $4, $5) ON CONFLICT DO NOTHING",
    )?;
    let skipped = tx.prepare(
        "INSERT INTO skipped_frames (run_id, frame_index, reason) VALUES ($1, $2, $3)
         ON CONFLICT DO NOTHING",
    )?;
    let object = tx.prepare(
        "INSERT INTO objects (run_id, frame_index, object_index, track_id, x, y, w, h, cx, cy,
                              area, mean_r, mean_g, mean_b)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14)
         ON CONFLICT DO NOTHING",
    )?;
    let matched = tx.prepare(
        "INSERT INTO matches (run_id, frame_index, object_index, previous_frame, previous_index,
                              track_id, dissimilarity, dx, dy, kx, ky, disp_x, disp_y)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13) ON CONFLICT DO NOTHING",
    )?;
    let crossing = tx.prepare(
        "INSERT INTO crossings (run_id, track_id, line, lane, direction, frame_index, pts)
         VALUES ($1, $2, $3, $4, $5, $6, $7) ON CONFLICT DO NOTHING",
    )?;
    let mut ended = Vec::new();
    for item in pending {
        let report = match item {
            Pending::Skipped(index, reason) => {
                tx.execute(&skipped, &[&run_id, &big(*index), reason])?;
                continue;
            }
            Pending::Frame(report) => report,
        };
        let f = big(report.meta.index);
        tx.execute(
            &frame,
            &[
                &run_id,
                &f,
                &report.meta.pts_seconds,
                &f64::from(report.threshold),
                &big(report.objects.len() as u64),
            ],
        )?;
        for o in &report.objects {
            tx.execute(
                &object,
                &[
                    &run_id,
                    &f,
                    &i64::from(o.index),
                    &big(o.track_id),
                    &i64::from(o.bbox.x),
                    &i64::from(o.bbox.y),
                    &i64::from(o.bbox.width),
                    &i64::from(o.bbox.height),
                    &f64::from(o.centroid.0),
                    &f64::from(o.centroid.1),
                    &i64::from(o.area_px),
                    &f64::from(o.mean_rgb[0]),
                    &f64::from(o.mean_rgb[1]),
                    &f64::from(o.mean_rgb[2]),
                ],
            )?;
        }
        for m in &report.matches {
            tx.execute(
                &matched,
                &[
                    &run_id,
                    &f,
                    &i64::from(m.object_index),
                    &big(m.previous_frame),
                    &i64::from(m.previous_index),
                    &big(m.track_id),
                    &f64::from(m.dissimilarity),
                    &f64::from(m.transform.dx),
                    &f64::from(m.transform.dy),
                    &f64::from(m.transform.kx),
                    &f64::from(m.transform.ky),
                    &f64::from(m.displacement.0),
                    &f64::from(m.displacement.1),
                ],
            )?;
        }
        for c in &report.crossings {
            tx.execute(
                &crossing,
                &[
                    &run_id,
                    &big(c.track_id),
                    &c.line,
                    &i64::from(c.lane),
                    &c.direction,
                    &big(c.frame),
                    &c.pts_seconds,
                ],
            )?;
        }
        ended.extend(report.ended_tracks.iter());
    }
    upsert_tracks(tx, run_id, ended, false)
}

/// Inserts tracks, or replaces the summary of a track reported before (as the SQLite store's
/// `INSERT OR REPLACE`).
fn upsert_tracks<'a>(
    tx: &mut postgres::Transaction<'_>,
    run_id: i64,
    tracks: impl IntoIterator<Item = &'a TrackSummary>,
    open_at_end: bool,
) -> Result<(), postgres::Error> {
    let mut stmt = None;
    for t in tracks {
        let s = match &stmt {
            Some(s) => s,
            None => stmt.insert(tx.prepare(
                "INSERT INTO tracks (run_id, id, first_frame, last_frame, first_pts, last_pts,
                                     observations, path_length_px, mean_area_px, size_class,
                                     confirmed, open_at_end)
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12)
                 ON CONFLICT (run_id, id) DO UPDATE SET
                     first_frame = EXCLUDED.first_frame, last_frame = EXCLUDED.last_frame,
                     first_pts = EXCLUDED.first_pts, last_pts = EXCLUDED.last_pts,
                     observations = EXCLUDED.observations,
                     path_length_px = EXCLUDED.path_length_px,
                     mean_area_px = EXCLUDED.mean_area_px, size_class = EXCLUDED.size_class,
                     confirmed = EXCLUDED.confirmed, open_at_end = EXCLUDED.open_at_end",
            )?),
        };
        tx.execute(
            s,
            &[
                &run_id,
                &big(t.id),
                &big(t.first_frame),
                &big(t.last_frame),
                &t.first_pts,
                &t.last_pts,
                &i64::from(t.observations),
                &f64::from(t.path_length_px),
                &f64::from(t.mean_area_px),
                &t.size_class.as_str(),
                &t.confirmed,
                &open_at_end,
            ],
        )?;
    }
    Ok(())
}

/// Inserts `vehicles` and their spot speeds for run `run_id`, or replaces them when stored before
/// (a vehicle is keyed by its track; its spot speeds are deleted and inserted again), so that a
/// re-sent transaction stores each row once.
fn upsert_vehicles(
    tx: &mut postgres::Transaction<'_>,
    run_id: i64,
    vehicles: &[roadwatch::measures::VehicleMeasure],
) -> Result<(), postgres::Error> {
    use roadwatch::measures::MPS_TO_KMH;
    if vehicles.is_empty() {
        return Ok(());
    }
    let ids: Vec<i64> = vehicles.iter().map(|v| big(v.track_id)).collect();
    tx.execute(
        "DELETE FROM spot_speeds WHERE run_id = $1 AND track_id = ANY($2)",
        &[&run_id, &ids],
    )?;
    let kmh = |v: Option<f64>| v.map(|v| v * MPS_TO_KMH);
    let vehicle = tx.prepare(
        "INSERT INTO vehicles (run_id, track_id, first_pts, last_pts, class, length_m,
                               mean_speed_kmh) VALUES ($1, $2, $3, $4, $5, $6, $7)
         ON CONFLICT (run_id, track_id) DO UPDATE SET first_pts = EXCLUDED.first_pts,
             last_pts = EXCLUDED.last_pts, class = EXCLUDED.class, length_m = EXCLUDED.length_m,
             mean_speed_kmh = EXCLUDED.mean_speed_kmh",
    )?;
    let spot = tx.prepare(
        "INSERT INTO spot_speeds (run_id, track_id, line, lane, direction, time_s, speed_kmh)
         VALUES ($1, $2, $3, $4, $5, $6, $7)",
    )?;
    for v in vehicles {
        tx.execute(
            &vehicle,
            &[
                &run_id,
                &big(v.track_id),
                &v.first_pts,
                &v.last_pts,
                &v.class,
                &v.length_m,
                &kmh(v.mean_speed_mps),
            ],
        )?;
        for s in &v.spots {
            tx.execute(
                &spot,
                &[
                    &run_id,
                    &big(v.track_id),
                    &s.line,
                    &i64::from(s.lane),
                    &s.direction,
                    &s.time_s,
                    &kmh(s.speed_mps),
                ],
            )?;
        }
    }
    Ok(())
}

/// Stores the measures of run `run_id` at its end: the vehicles not stored with a batch
/// (upserted), and the intervals and peak hours (deleted first), so a re-sent transaction stores
/// them once.
fn replace_measures(
    tx: &mut postgres::Transaction<'_>,
    run_id: i64,
    m: &Measured,
) -> Result<(), postgres::Error> {
    for table in ["intervals", "peak_hours"] {
        tx.execute(
            &format!("DELETE FROM {table} WHERE run_id = $1"),
            &[&run_id],
        )?;
    }
    upsert_vehicles(tx, run_id, &m.vehicles)?;
    let row = tx.prepare(
        "INSERT INTO intervals (run_id, line, lane, direction, start_s, interval_s, volume,
                                flow_vph, flow_vphpl, mean_speed_kmh, v85_kmh, headway_mean_s,
                                headway_min_s, gap_mean_s, gap_min_s, occupancy_pct, classes,
                                speed_bins)
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16, $17, $18)",
    )?;
    for r in &m.intervals.rows {
        tx.execute(
            &row,
            &[
                &run_id,
                &r.line,
                &r.lane.map(i64::from),
                &r.direction,
                &r.start_s,
                &r.interval_s,
                &big(r.volume),
                &r.flow_vph,
                &r.flow_vphpl,
                &r.mean_speed_kmh,
                &r.v85_kmh,
                &r.headway_mean_s,
                &r.headway_min_s,
                &r.gap_mean_s,
                &r.gap_min_s,
                &r.occupancy_pct,
                &counts_json(&m.classes, &r.classes),
                &counts_json(&m.bins, &r.speed_bins),
            ],
        )?;
    }
    let peak = tx.prepare(
        "INSERT INTO peak_hours (run_id, line, direction, day, start_s, volume, phf)
         VALUES ($1, $2, $3, $4, $5, $6, $7)",
    )?;
    for p in &m.intervals.peaks {
        tx.execute(
            &peak,
            &[
                &run_id,
                &p.line,
                &p.direction,
                &big(p.day),
                &p.start_s,
                &big(p.volume),
                &p.phf,
            ],
        )?;
    }
    if let Some(z) = &m.zones {
        replace_zones(tx, run_id, z)?;
    }
    Ok(())
}

impl Sink for PgWriter {
    /// Draws the run id, then inserts the `runs` row (status `incomplete`) and the counting
    /// lines in one transaction (and records the run in its job, with [`PgWriter::with_job`]).
    fn begin(&mut self, run: &RunInfo) -> Result<(), SinkError> {
        if let Some(open) = &self.run {
            return Err(self.usage(format!("run {} is still open: call finish first", open.id)));
        }
        let id: i64 = self.conn.transact(|tx| {
            Ok(tx
                .query_one("SELECT nextval(pg_get_serial_sequence('runs', 'id'))", &[])?
                .get(0))
        })?;
        let fence = self.fence.clone();
        let attached = self.conn.transact(|tx| {
            tx.execute(
                "INSERT INTO runs (id, input, config_json, version, started_at, status, width,
                                   height, fps)
                 VALUES ($1, $2, $3, $4, $5, 'incomplete', $6, $7, $8) ON CONFLICT (id) DO NOTHING",
                &[
                    &id,
                    &run.input,
                    &run.config_json,
                    &run.version,
                    &run.started_at,
                    &i64::from(run.width),
                    &i64::from(run.height),
                    &run.fps,
                ],
            )?;
            let line = tx.prepare(
                "INSERT INTO lines (run_id, name, x1, y1, x2, y2, lanes, directions)
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8) ON CONFLICT DO NOTHING",
            )?;
            for l in &run.lines {
                let lanes = serde_json::to_string(&l.lanes).unwrap_or_default();
                let directions = serde_json::to_string(&l.directions).unwrap_or_default();
                tx.execute(
                    &line,
                    &[
                        &id,
                        &l.name,
                        &f64::from(l.start[0]),
                        &f64::from(l.start[1]),
                        &f64::from(l.end[0]),
                        &f64::from(l.end[1]),
                        &lanes,
                        &directions,
                    ],
                )?;
            }
            match &fence {
                Some(f) => crate::queue::attach_run(tx, f, id),
                None => Ok(true),
            }
        })?;
        if !attached {
            let job = self.fence.as_ref().map_or(0, |f| f.job_id);
            return Err(self.usage(format!(
                "job {job} was taken over by another worker (its lease expired): run {id} not started"
            )));
        }
        self.run = Some(OpenRun {
            id,
            frames: 0,
            skipped: 0,
            last_frame: None,
            last_skipped: None,
            pending: Vec::new(),
            vehicles: Vec::new(),
            visits: Vec::new(),
        });
        Ok(())
    }

    /// Queues the frame's rows for its batch. A frame whose index does not follow the previous
    /// one's is refused (a usage error): the keys that make re-sending safe rely on it.
    fn frame(&mut self, view: &FrameView<'_>) -> Result<(), SinkError> {
        if self.run.is_some() {
            if let Some(m) = &mut self.measures {
                m.frame(view.report);
            }
        }
        self.push(Pending::Frame(view.report.clone()))
    }

    fn skipped_frame(&mut self, index: u64, reason: &str) -> Result<(), SinkError> {
        self.push(Pending::Skipped(index, reason.to_string()))
    }

    /// Writes the gap's row at once, in its own transaction (as the SQLite store: a gap is rare,
    /// and its row is then visible while the run goes on), re-sent on a new connection if the
    /// connection drops.
    fn gap(&mut self, gap: &StreamGap) -> Result<(), SinkError> {
        let Some(id) = self.current_run_id() else {
            return Err(self.usage("no run is open: call begin first"));
        };
        self.conn.transact(|tx| upsert_gap(tx, id, gap))
    }

    /// Writes the last batch, the tracks still open, the measures and the final status in one
    /// transaction (completing the job with [`PgWriter::with_job`], while this worker holds it).
    fn finish(&mut self, end: &RunEnd) -> Result<(), SinkError> {
        if self.run.is_none() {
            return Err(self.usage("no run is open: call begin first"));
        }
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
        let batch_error = batch.as_ref().err().map(|e| e.to_string());
        let (status, error) = match &batch_error {
            Some(e) => (
                RunStatus::Incomplete,
                Some(end.error.clone().unwrap_or_else(|| e.clone())),
            ),
            None => (end.status, end.error.clone()),
        };
        let fence = self.fence.clone();
        let held = self.conn.transact(|tx| {
            let held = match &fence {
                Some(f) => crate::queue::complete_job(tx, f, run.id, status, error.as_deref())?,
                None => true,
            };
            let (status, error) = if held {
                (status, error.clone())
            } else {
                (
                    RunStatus::Incomplete,
                    Some(crate::queue::superseded_message(fence.as_ref())),
                )
            };
            upsert_tracks(tx, run.id, &end.remaining_tracks, true)?;
            if let Some(m) = &measures {
                replace_measures(tx, run.id, m)?;
            }
            tx.execute(
                "UPDATE runs SET ended_at = $2, status = $3, frames = $4, skipped_frames = $5,
                                 error = $6 WHERE id = $1",
                &[
                    &run.id,
                    &end.ended_at,
                    &status.as_str(),
                    &big(run.frames),
                    &big(run.skipped),
                    &error,
                ],
            )?;
            Ok(held)
        });
        let held = match held {
            Ok(h) => h,
            Err(e) => {
                batch?;
                return Err(e);
            }
        };
        batch?;
        if !held {
            return Err(self.usage(crate::queue::superseded_message(self.fence.as_ref())));
        }
        Ok(())
    }
}

impl Drop for PgWriter {
    /// A writer dropped in the middle of a run writes its queued batch; the run stays
    /// `incomplete`.
    fn drop(&mut self) {
        let _ = self.commit_batch();
    }
}
