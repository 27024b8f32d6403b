//! The SQLite store: round trip of a hand-made run, several runs per file, batching, and errors.

mod sink_fixture;

use roadwatch::records::FrameReport;
use roadwatch_io::sink::{FrameView, RunStatus, Sink, SinkError, SqliteConfig, SqliteWriter};
use roadwatch_io::store::{ReadError, SqliteReader};
use sink_fixture::*;
use std::path::Path;

fn per_interval(
    store: &SqliteReader,
    run_id: i64,
    seconds: f64,
) -> Vec<(f64, String, u32, String, u64)> {
    store
        .counts_per_interval(run_id, seconds)
        .unwrap()
        .into_iter()
        .map(|c| (c.interval_start_s, c.line, c.lane, c.direction, c.count))
        .collect()
}

fn owned<const N: usize>(
    rows: [(f64, &str, u32, &str, u64); N],
) -> Vec<(f64, String, u32, String, u64)> {
    rows.iter()
        .map(|&(s, l, lane, d, n)| (s, l.to_string(), lane, d.to_string(), n))
        .collect()
}

fn count_rows(store: &SqliteReader, sql: &str, run_id: i64) -> i64 {
    store
        .connection()
        .query_row(sql, [run_id], |r| r.get(0))
        .unwrap()
}

#[test]
fn round_trip_of_a_run() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("rw.db");
    let mut store = SqliteWriter::create(&db).unwrap();
    write_run(&mut store, "cam1.mp4", RunStatus::Complete).unwrap();
    drop(store);

    let store = SqliteReader::open(&db).unwrap();
    assert_eq!(store.integrity_check().unwrap(), ["ok"]);
    let runs = store.runs().unwrap();
    assert_eq!(runs.len(), 1);
    let run = &runs[0];
    let info = run_info("cam1.mp4");
    assert_eq!(run.input, "cam1.mp4");
    assert_eq!(run.config_json, info.config_json);
    assert_eq!(run.version, info.version);
    assert_eq!(run.started_at, info.started_at);
    assert_eq!(run.ended_at.as_deref(), Some("2026-12-13T06:05:00Z"));
    assert_eq!(run.status, RunStatus::Complete);
    assert_eq!((run.frames, run.skipped_frames), (5, 1));
    assert_eq!((run.width, run.height, run.fps), (320, 240, Some(25.0)));
    assert_eq!(run.error, None);
    assert_eq!(store.run(run.id).unwrap().as_ref(), Some(run));
    assert_eq!(store.run(run.id + 1).unwrap(), None);

    assert_eq!(store.lines(run.id).unwrap(), info.lines);
    assert_eq!(store.crossings(run.id).unwrap(), crossings());

    let mut tracks: Vec<_> = reports()
        .into_iter()
        .flat_map(|r| r.ended_tracks)
        .chain(remaining_tracks())
        .collect();
    tracks.sort_by_key(|t| t.id);
    assert_eq!(tracks.len(), 7);
    assert_eq!(store.tracks(run.id).unwrap(), tracks);
    assert_eq!(
        count_rows(
            &store,
            "SELECT COUNT(*) FROM tracks WHERE run_id = ?1 AND open_at_end",
            run.id
        ),
        3
    );

    let mut points: Vec<(u64, u64, f32, f32)> = reports()
        .iter()
        .flat_map(|r| {
            r.objects
                .iter()
                .map(|o| (o.track_id, r.meta.index, o.centroid.0, o.centroid.1))
        })
        .collect();
    points.sort_by_key(|p| (p.0, p.1));
    assert_eq!(points.len(), 8);
    assert_eq!(store.track_points(run.id).unwrap(), points);

    assert_eq!(store.frame_count(run.id).unwrap(), 5);
    let (threshold, objects): (f64, i64) = store
        .connection()
        .query_row(
            "SELECT threshold, object_count FROM frames WHERE run_id = ?1 AND frame_index = 1250",
            [run.id],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap();
    assert_eq!((threshold, objects), (29.0, 2));
    let reason: String = store
        .connection()
        .query_row(
            "SELECT reason FROM skipped_frames WHERE run_id = ?1 AND frame_index = 3000",
            [run.id],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(reason, "corrupt NAL unit, frame dropped");
    let m: (i64, i64, i64, f64, f64, f64, f64, f64, f64, f64) = store
        .connection()
        .query_row(
            "SELECT previous_frame, previous_index, track_id, dissimilarity, kx, ky, dx, dy,
                    disp_x, disp_y
             FROM matches WHERE run_id = ?1 AND frame_index = 1250 AND object_index = 0",
            [run.id],
            |r| {
                Ok((
                    r.get(0)?,
                    r.get(1)?,
                    r.get(2)?,
                    r.get(3)?,
                    r.get(4)?,
                    r.get(5)?,
                    r.get(6)?,
                    r.get(7)?,
                    r.get(8)?,
                    r.get(9)?,
                ))
            },
        )
        .unwrap();
    assert_eq!(m, (250, 1, 2, 0.125, 1.25, 0.75, -2.0, 3.5, 0.0, 55.0));
    let o: (i64, i64, i64, i64, i64, f64, f64, f64) = store
        .connection()
        .query_row(
            "SELECT track_id, x, y, w, h, area, mean_g, mean_b FROM objects
             WHERE run_id = ?1 AND frame_index = 250 AND object_index = 1",
            [run.id],
            |r| {
                Ok((
                    r.get(0)?,
                    r.get(1)?,
                    r.get(2)?,
                    r.get(3)?,
                    r.get(4)?,
                    r.get(5)?,
                    r.get(6)?,
                    r.get(7)?,
                ))
            },
        )
        .unwrap();
    assert_eq!(o, (2, 150, 40, 20, 10, 151.0, 20.5, 30.25));

    // Counts: the Rust query, the per-minute view and the totals view against hand-worked numbers.
    assert_eq!(per_interval(&store, run.id, 60.0), owned(PER_MINUTE));
    let mut stmt = store
        .connection()
        .prepare(
            "SELECT interval_start_s, line, lane, direction, count FROM counts_per_minute
             WHERE run_id = ?1 ORDER BY interval_start_s, line, lane, direction",
        )
        .unwrap();
    let view: Vec<(f64, String, u32, String, u64)> = stmt
        .query_map([run.id], |r| {
            Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?))
        })
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(view, owned(PER_MINUTE));
    assert_eq!(
        per_interval(&store, run.id, 30.0),
        owned([
            (0.0, "north", 0, "down", 1),
            (30.0, "north", 0, "down", 1),
            (30.0, "north", 1, "up", 1),
            (60.0, "north", 0, "down", 1),
            (120.0, "north", 1, "up", 1),
            (120.0, "south, exit", 0, "in", 1),
        ])
    );
    assert_eq!(
        per_interval(&store, run.id, 3600.0),
        owned([
            (0.0, "north", 0, "down", 3),
            (0.0, "north", 1, "up", 2),
            (0.0, "south, exit", 0, "in", 1),
        ])
    );
    let totals: Vec<(String, u32, String, u64)> = store
        .counts_total(run.id)
        .unwrap()
        .into_iter()
        .map(|c| (c.line, c.lane, c.direction, c.count))
        .collect();
    let expected: Vec<(String, u32, String, u64)> = TOTALS
        .iter()
        .map(|&(l, lane, d, n)| (l.to_string(), lane, d.to_string(), n))
        .collect();
    assert_eq!(totals, expected);
    assert!(matches!(
        store.counts_per_interval(run.id, -5.0),
        Err(ReadError::Usage { .. })
    ));
}

#[test]
fn several_runs_in_one_file() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("many.db");
    // Two runs through one store, then a third through a new store on the same file.
    let mut store = SqliteWriter::create(&db).unwrap();
    write_run(&mut store, "a.mp4", RunStatus::Complete).unwrap();
    store.begin(&run_info("b.mp4")).unwrap();
    store.frame(&FrameView::of(&reports()[0])).unwrap();
    store
        .finish(&{
            let mut end = run_end(RunStatus::Incomplete);
            end.frames = 1;
            end.skipped_frames = 0;
            end.remaining_tracks.clear();
            end
        })
        .unwrap();
    drop(store);
    let mut store = SqliteWriter::create(&db).unwrap();
    write_run(&mut store, "c.mp4", RunStatus::Complete).unwrap();
    drop(store);

    let store = SqliteReader::open(&db).unwrap();
    let runs = store.runs().unwrap();
    let inputs: Vec<&str> = runs.iter().map(|r| r.input.as_str()).collect();
    assert_eq!(inputs, ["a.mp4", "b.mp4", "c.mp4"]);
    assert!(runs[0].id < runs[1].id && runs[1].id < runs[2].id);
    let statuses: Vec<RunStatus> = runs.iter().map(|r| r.status).collect();
    assert_eq!(
        statuses,
        [
            RunStatus::Complete,
            RunStatus::Incomplete,
            RunStatus::Complete
        ]
    );
    assert_eq!(runs[1].error.as_deref(), Some("decoder gave up"));
    assert_eq!(runs[1].frames, 1);
    for (run, frames, crossings, tracks) in [
        (&runs[0], 5, 6, 7),
        (&runs[1], 1, 1, 0),
        (&runs[2], 5, 6, 7),
    ] {
        assert_eq!(
            store.frame_count(run.id).unwrap(),
            frames,
            "run {}",
            run.input
        );
        assert_eq!(store.crossings(run.id).unwrap().len(), crossings);
        assert_eq!(store.tracks(run.id).unwrap().len(), tracks);
        assert_eq!(store.lines(run.id).unwrap().len(), 2);
    }
    assert_eq!(per_interval(&store, runs[2].id, 60.0), owned(PER_MINUTE));
    assert_eq!(
        per_interval(&store, runs[1].id, 60.0),
        owned([(0.0, "north", 0, "down", 1)])
    );
}

#[test]
fn batches_commit_every_n_frames_and_readers_see_only_committed_frames() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("batch.db");
    let config = SqliteConfig {
        batch_frames: 3,
        ..SqliteConfig::default()
    };
    let mut store = SqliteWriter::create_with_config(&db, config).unwrap();
    store.begin(&run_info("live")).unwrap();
    let reader = SqliteReader::open(&db).unwrap();
    let run_id = store.current_run_id().unwrap();
    // The runs row is committed by begin.
    assert_eq!(reader.runs().unwrap().len(), 1);
    assert_eq!(reader.runs().unwrap()[0].status, RunStatus::Incomplete);
    let frame = |index: u64| {
        let mut r = FrameReport::default();
        r.meta.index = index;
        r.meta.pts_seconds = index as f64 * 0.04;
        r
    };
    let mut seen = Vec::new();
    for i in 0..7 {
        if i == 4 {
            store.skipped_frame(i, "bad").unwrap();
        } else {
            store.frame(&FrameView::of(&frame(i))).unwrap();
        }
        let run = reader.run(run_id).unwrap().unwrap();
        seen.push((
            reader.frame_count(run_id).unwrap(),
            run.frames,
            run.skipped_frames,
        ));
    }
    // Skipped frames count towards the batch: commits after items 3 and 6.
    assert_eq!(
        seen,
        [
            (0, 0, 0),
            (0, 0, 0),
            (3, 3, 0),
            (3, 3, 0),
            (3, 3, 0),
            (5, 5, 1),
            (5, 5, 1)
        ]
    );
    // Dropping the store mid-run commits the partial batch; the run stays incomplete.
    drop(store);
    let run = reader.run(run_id).unwrap().unwrap();
    assert_eq!(reader.frame_count(run_id).unwrap(), 6);
    assert_eq!((run.frames, run.skipped_frames), (6, 1));
    assert_eq!(run.status, RunStatus::Incomplete);
    assert_eq!(run.ended_at, None);
}

#[test]
fn wal_mode_and_schema_version_are_set() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("wal.db");
    let store = SqliteWriter::create(&db).unwrap();
    let mode: String = store
        .connection()
        .query_row("PRAGMA journal_mode", [], |r| r.get(0))
        .unwrap();
    assert_eq!(mode, "wal");
    let sync: i64 = store
        .connection()
        .query_row("PRAGMA synchronous", [], |r| r.get(0))
        .unwrap();
    assert_eq!(sync, 1, "synchronous = NORMAL");
    let version: i32 = store
        .connection()
        .query_row("PRAGMA user_version", [], |r| r.get(0))
        .unwrap();
    assert_eq!(version, roadwatch_io::store::SCHEMA_VERSION);
    let mut names: Vec<String> = store
        .connection()
        .prepare("SELECT name FROM sqlite_master WHERE type IN ('table', 'view') ORDER BY name")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    names.sort();
    assert_eq!(
        names,
        [
            "counts_per_minute",
            "counts_total",
            "crossings",
            "daily_volumes",
            "frames",
            "gaps",
            "intervals",
            "lines",
            "matches",
            "objects",
            "od_movements",
            "peak_hours",
            "runs",
            "skipped_frames",
            "spot_speeds",
            "tracks",
            "vehicle_crossings",
            "vehicles",
            "zone_intervals",
            "zone_visits"
        ]
    );
}

fn assert_names(err: &dyn std::fmt::Display, path: &Path) {
    let text = err.to_string();
    assert!(
        text.contains(&path.display().to_string()),
        "error does not name {}: {text}",
        path.display()
    );
}

#[test]
fn unwritable_paths_give_errors_naming_the_path() {
    let proc_path = Path::new("/proc/roadwatch.db");
    let err = SqliteWriter::create(proc_path).unwrap_err();
    assert!(matches!(err, SinkError::Sqlite { .. }), "{err:?}");
    assert_names(&err, proc_path);

    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("plain.txt");
    std::fs::write(&file, "not a folder").unwrap();
    let under_file = file.join("roadwatch.db");
    let err = SqliteWriter::create(&under_file).unwrap_err();
    assert_names(&err, &under_file);

    let missing = dir.path().join("missing.db");
    let err = SqliteReader::open(&missing).unwrap_err();
    assert_names(&err, &missing);
    assert!(
        !missing.exists(),
        "SqliteReader::open must not create the file"
    );
}

#[test]
fn foreign_or_newer_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("notes.db");
    std::fs::write(
        &text,
        "this is not a database, just some text that is long enough",
    )
    .unwrap();
    let err = SqliteWriter::create(&text).unwrap_err();
    assert_names(&err, &text);
    let err = SqliteReader::open(&text).unwrap_err();
    assert_names(&err, &text);

    // An SQLite file that is not a roadwatch store cannot be read as one.
    let other = dir.path().join("other.db");
    rusqlite::Connection::open(&other)
        .unwrap()
        .execute_batch("CREATE TABLE t (x INTEGER)")
        .unwrap();
    let err = SqliteReader::open(&other).unwrap_err();
    assert!(matches!(err, ReadError::Schema { .. }), "{err:?}");

    // A store of a future schema version is refused for writing and reading.
    let newer = dir.path().join("newer.db");
    drop(SqliteWriter::create(&newer).unwrap());
    rusqlite::Connection::open(&newer)
        .unwrap()
        .execute_batch("PRAGMA user_version = 99")
        .unwrap();
    let err = SqliteWriter::create(&newer).unwrap_err();
    assert!(matches!(err, SinkError::Schema { .. }), "{err:?}");
    assert!(err.to_string().contains("99"), "{err}");
    assert!(SqliteReader::open(&newer).is_err());
}

#[test]
fn calls_out_of_order_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("order.db");
    let mut store = SqliteWriter::create(&db).unwrap();
    assert!(matches!(
        store.finish(&run_end(RunStatus::Complete)),
        Err(SinkError::Usage { .. })
    ));
    assert!(matches!(
        store.skipped_frame(0, "x"),
        Err(SinkError::Usage { .. })
    ));
    store.begin(&run_info("x")).unwrap();
    assert!(matches!(
        store.begin(&run_info("y")),
        Err(SinkError::Usage { .. })
    ));
    store.finish(&run_end(RunStatus::Complete)).unwrap();
    // A reader cannot begin a run: `SqliteReader` is not a `Sink` (a `compile_fail` doctest on
    // `SqliteReader` checks it); opening one for reading works.
    let _reader = SqliteReader::open(&db).unwrap();
    let bad = SqliteConfig {
        batch_frames: 0,
        ..SqliteConfig::default()
    };
    let err = SqliteWriter::create_with_config(dir.path().join("cfg.db"), bad).unwrap_err();
    assert!(matches!(err, SinkError::Config { .. }), "{err:?}");
    assert!(err.to_string().contains("batch_frames"), "{err}");
}

#[test]
fn a_failed_frame_leaves_no_rows_and_the_batch_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("dup.db");
    let config = SqliteConfig {
        batch_frames: 3,
        ..SqliteConfig::default()
    };
    let mut store = SqliteWriter::create_with_config(&db, config).unwrap();
    store.begin(&run_info("dup")).unwrap();
    let reports = reports();
    store.frame(&FrameView::of(&reports[0])).unwrap();
    // Frame 250 again, with other objects and a crossing: the frames row conflicts. The error
    // comes with the batch, written at its third frame; the batch's other frames are stored.
    let mut dup = reports[1].clone();
    dup.meta = reports[0].meta;
    store.frame(&FrameView::of(&dup)).unwrap();
    let err = store.frame(&FrameView::of(&reports[2])).unwrap_err();
    assert!(matches!(err, SinkError::Sqlite { .. }), "{err:?}");
    assert!(err.to_string().contains("UNIQUE"), "{err}");
    store.finish(&run_end(RunStatus::Incomplete)).unwrap();
    let store = SqliteReader::open(&db).unwrap();
    let run_id = store.runs().unwrap()[0].id;
    assert_eq!(store.frame_count(run_id).unwrap(), 2);
    assert_eq!(
        store.runs().unwrap()[0].frames,
        2,
        "runs.frames counts stored frames"
    );
    // Objects and crossings of frames 250 and 1500 only.
    assert_eq!(store.track_points(run_id).unwrap().len(), 2 + 1);
    assert_eq!(
        store.crossings(run_id).unwrap(),
        [crossings()[0].clone(), crossings()[3].clone()]
    );
}

#[test]
fn reading_leaves_no_wal_files_and_cannot_write() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("read.db");
    let mut store = SqliteWriter::create(&db).unwrap();
    write_run(&mut store, "cam1.mp4", RunStatus::Complete).unwrap();
    drop(store);
    let wal = dir.path().join("read.db-wal");
    let shm = dir.path().join("read.db-shm");
    assert!(!wal.exists() && !shm.exists(), "the writer cleans up");

    let store = SqliteReader::open(&db).unwrap();
    assert_eq!(store.runs().unwrap().len(), 1);
    let write = store.connection().execute("DELETE FROM runs", []);
    assert!(write.is_err(), "a reader must not write");
    drop(store);
    assert!(!wal.exists(), "{} left behind", wal.display());
    assert!(!shm.exists(), "{} left behind", shm.display());
    assert_eq!(SqliteReader::open(&db).unwrap().runs().unwrap().len(), 1);
}
