//! The store against files that are not its own, several writers at once and a full database.

mod sink_fixture;

use roadwatch::frame::FrameMeta;
use roadwatch::records::FrameReport;
use roadwatch_io::sink::{FrameView, RunStatus, Sink, SinkError, SqliteConfig, SqliteWriter};
use roadwatch_io::store::{APPLICATION_ID, SCHEMA_SQL, SCHEMA_VERSION, SqliteReader};
use rusqlite::Connection;
use sink_fixture::*;
use std::path::{Path, PathBuf};

/// FNV-1a of a file's bytes.
fn hash(path: &Path) -> u64 {
    roadwatch_testkit::fnv1a(&std::fs::read(path).unwrap())
}

/// The files SQLite may leave beside a database.
fn side_files(path: &Path) -> Vec<PathBuf> {
    ["-wal", "-shm", "-journal"]
        .iter()
        .map(|s| {
            let mut p = path.as_os_str().to_owned();
            p.push(s);
            PathBuf::from(p)
        })
        .filter(|p| p.exists())
        .collect()
}

fn pragma(path: &Path, name: &str) -> i64 {
    Connection::open(path)
        .unwrap()
        .query_row(&format!("PRAGMA {name}"), [], |r| r.get(0))
        .unwrap()
}

/// Asserts that the writer refuses `path` with a message naming it and holding `why`, and that
/// the file is unchanged with nothing left beside it.
fn assert_refused_untouched(path: &Path, why: &str) {
    let before = hash(path);
    let len = std::fs::metadata(path).unwrap().len();
    let err = SqliteWriter::create(path).unwrap_err();
    assert!(matches!(err, SinkError::Schema { .. }), "{err:?}");
    let message = err.to_string();
    assert!(message.contains(&path.display().to_string()), "{message}");
    assert!(message.contains(why), "{message}");
    assert_eq!(hash(path), before, "{} was changed", path.display());
    assert_eq!(std::fs::metadata(path).unwrap().len(), len);
    assert_eq!(side_files(path), Vec::<PathBuf>::new(), "left behind");
}

#[test]
fn foreign_files_are_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();

    // Another program's database with a `runs` table of its own (rollback journal).
    let other = dir.path().join("other.db");
    let conn = Connection::open(&other).unwrap();
    conn.execute_batch(
        "CREATE TABLE runs (id INTEGER PRIMARY KEY, name TEXT);
         INSERT INTO runs (name) VALUES ('mine');",
    )
    .unwrap();
    drop(conn);
    assert_refused_untouched(&other, "tables: runs");

    // Another program's database in WAL mode (its -wal checkpointed and removed at close).
    let wal = dir.path().join("wal.db");
    let conn = Connection::open(&wal).unwrap();
    conn.query_row("PRAGMA journal_mode = WAL", [], |_| Ok(()))
        .unwrap();
    conn.execute_batch("CREATE TABLE notes (t TEXT); INSERT INTO notes VALUES ('x');")
        .unwrap();
    drop(conn);
    assert_refused_untouched(&wal, "tables: notes");

    // An empty SQLite database of another application.
    let tagged = dir.path().join("tagged.db");
    let conn = Connection::open(&tagged).unwrap();
    conn.execute_batch("PRAGMA application_id = 1234; PRAGMA user_version = 1;")
        .unwrap();
    drop(conn);
    assert_refused_untouched(&tagged, "application_id is 0x000004d2");

    // Our exact tables plus one of someone else's: not ours either.
    let extra = dir.path().join("extra.db");
    let conn = Connection::open(&extra).unwrap();
    conn.execute_batch(SCHEMA_SQL).unwrap();
    conn.execute_batch("CREATE TABLE mine (x); PRAGMA user_version = 1;")
        .unwrap();
    drop(conn);
    assert_refused_untouched(&extra, "mine");

    // Not SQLite at all.
    let text = dir.path().join("notes.txt");
    std::fs::write(
        &text,
        "some text that is not a database, long enough to look at",
    )
    .unwrap();
    assert_refused_untouched(&text, "not an SQLite database");
}

#[test]
fn a_newer_store_is_refused_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let newer = dir.path().join("newer.db");
    write_run(
        &mut SqliteWriter::create(&newer).unwrap(),
        "a",
        RunStatus::Complete,
    )
    .unwrap();
    Connection::open(&newer)
        .unwrap()
        .execute_batch(&format!("PRAGMA user_version = {}", SCHEMA_VERSION + 1))
        .unwrap();
    assert_refused_untouched(&newer, "schema version 2");
}

#[test]
fn new_and_empty_files_are_initialised_with_our_id_and_version() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.db");
    std::fs::write(&empty, b"").unwrap();
    let fresh = dir.path().join("fresh.db");
    let blank = dir.path().join("blank.db");
    Connection::open(&blank)
        .unwrap()
        .execute_batch("VACUUM")
        .unwrap();
    for path in [&empty, &fresh, &blank] {
        write_run(
            &mut SqliteWriter::create(path).unwrap(),
            "a",
            RunStatus::Complete,
        )
        .unwrap();
        assert_eq!(pragma(path, "application_id"), i64::from(APPLICATION_ID));
        assert_eq!(pragma(path, "user_version"), i64::from(SCHEMA_VERSION));
        assert_eq!(SqliteReader::open(path).unwrap().runs().unwrap().len(), 1);
    }
    // Ours is used again: a second run is appended.
    write_run(
        &mut SqliteWriter::create(&fresh).unwrap(),
        "b",
        RunStatus::Complete,
    )
    .unwrap();
    assert_eq!(SqliteReader::open(&fresh).unwrap().runs().unwrap().len(), 2);
}

#[test]
fn a_store_from_before_the_application_id_is_adopted() {
    let dir = tempfile::tempdir().unwrap();
    let old = dir.path().join("old.db");
    // What an older roadwatch wrote: our tables in WAL mode, version 1, no application_id.
    let conn = Connection::open(&old).unwrap();
    conn.query_row("PRAGMA journal_mode = WAL", [], |_| Ok(()))
        .unwrap();
    conn.execute_batch(SCHEMA_SQL).unwrap();
    conn.execute_batch(
        "PRAGMA user_version = 1;
         INSERT INTO runs (input, config_json, version, started_at, status, width, height)
         VALUES ('old.mp4', '{}', '0.0.9', '2026-01-01T00:00:00Z', 'complete', 320, 240);",
    )
    .unwrap();
    drop(conn);
    assert_eq!(pragma(&old, "application_id"), 0);
    write_run(
        &mut SqliteWriter::create(&old).unwrap(),
        "new.mp4",
        RunStatus::Complete,
    )
    .unwrap();
    assert_eq!(pragma(&old, "application_id"), i64::from(APPLICATION_ID));
    let runs = SqliteReader::open(&old).unwrap().runs().unwrap();
    let inputs: Vec<&str> = runs.iter().map(|r| r.input.as_str()).collect();
    assert_eq!(inputs, ["old.mp4", "new.mp4"]);
}

/// Frames 0..n of a run, each with the fixture's objects, crossings and tracks; every 7th frame
/// is skipped instead.
fn long_run(sink: &mut dyn Sink, input: &str, n: u64) -> Result<(), SinkError> {
    sink.begin(&run_info(input))?;
    let base = reports();
    for i in 0..n {
        if i % 7 == 6 {
            sink.skipped_frame(i, "corrupt")?;
            continue;
        }
        let mut r: FrameReport = base[(i % 5) as usize].clone();
        r.meta = FrameMeta {
            index: i,
            pts_seconds: i as f64 / 25.0,
        };
        for c in &mut r.crossings {
            c.frame = i;
        }
        for t in &mut r.ended_tracks {
            t.id += i * 10;
        }
        sink.frame(&FrameView::of(&r))?;
    }
    sink.finish(&run_end(RunStatus::Complete))
}

/// Every row of a run in every table, without the run id, in a fixed order.
fn dump(path: &Path, run_id: i64) -> Vec<String> {
    let mut out = SqliteReader::open(path).unwrap().run_rows(run_id).unwrap();
    let conn = Connection::open(path).unwrap();
    let (status, frames, skipped): (String, i64, i64) = conn
        .query_row(
            "SELECT status, frames, skipped_frames FROM runs WHERE id = ?1",
            [run_id],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )
        .unwrap();
    out.push(format!("runs: {status},{frames},{skipped}"));
    out
}

#[test]
fn three_writers_share_one_file() {
    let dir = tempfile::tempdir().unwrap();
    const FRAMES: u64 = 400;
    let config = SqliteConfig {
        batch_frames: 5,
        ..SqliteConfig::default()
    };
    let single = dir.path().join("single.db");
    long_run(
        &mut SqliteWriter::create_with_config(&single, config.clone()).unwrap(),
        "cam",
        FRAMES,
    )
    .unwrap();
    let expected = dump(&single, 1);
    assert!(expected.len() > 1000, "{}", expected.len());

    // Three writers start at once on a file that does not exist yet: they race to create the
    // schema, then interleave their batches.
    let shared = dir.path().join("shared.db");
    let barrier = std::sync::Barrier::new(3);
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..3)
            .map(|i| {
                let (shared, config, barrier) = (&shared, config.clone(), &barrier);
                s.spawn(move || {
                    barrier.wait();
                    let mut store = SqliteWriter::create_with_config(shared, config)?;
                    long_run(&mut store, &format!("cam{i}"), FRAMES)
                })
            })
            .collect();
        for h in handles {
            h.join().unwrap().unwrap();
        }
    });
    let runs = SqliteReader::open(&shared).unwrap().runs().unwrap();
    assert_eq!(runs.len(), 3);
    for run in &runs {
        assert_eq!(run.status, RunStatus::Complete);
        assert_eq!(dump(&shared, run.id), expected, "run {}", run.id);
    }
    let check = SqliteReader::open(&shared)
        .unwrap()
        .integrity_check()
        .unwrap();
    assert_eq!(check, ["ok"]);
}

#[test]
fn a_full_database_reports_the_real_cause_and_counts_what_was_stored() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("full.db");
    let config = SqliteConfig {
        batch_frames: 10,
        ..SqliteConfig::default()
    };
    let mut store = SqliteWriter::create_with_config(&db, config).unwrap();
    store.begin(&run_info("full")).unwrap();
    // The database may grow by a few pages only: a full disk, as SQLite sees it.
    let pages: i64 = store
        .connection()
        .query_row("PRAGMA page_count", [], |r| r.get(0))
        .unwrap();
    store
        .connection()
        .execute_batch(&format!("PRAGMA max_page_count = {}", pages + 40))
        .unwrap();
    let base = reports();
    let mut err = None;
    let mut given = 0;
    for i in 0..10_000u64 {
        let mut r = base[4].clone();
        r.meta.index = i;
        r.objects = (0..40).map(|k| object(k, u64::from(k), k, k)).collect();
        given += 1;
        if let Err(e) = store.frame(&FrameView::of(&r)) {
            err = Some(e);
            break;
        }
    }
    let err = err.expect("the database never filled up");
    let message = err.to_string();
    assert!(message.contains("database or disk is full"), "{message}");
    assert!(message.contains(&db.display().to_string()), "{message}");
    // The caller ends the run with the failure, as `roadwatch run` does.
    let mut end = run_end(RunStatus::Incomplete);
    end.frames = given;
    end.error = Some(message.clone());
    let finish = store.finish(&end);
    if let Err(e) = &finish {
        let m = e.to_string();
        assert!(!m.contains("no transaction is active"), "{m}");
        assert!(m.contains("database or disk is full"), "{m}");
    }
    drop(store);
    let reader = SqliteReader::open(&db).unwrap();
    let run = &reader.runs().unwrap()[0];
    assert_eq!(run.status, RunStatus::Incomplete);
    assert_eq!(run.error.as_deref(), Some(message.as_str()));
    let stored = reader.frame_count(run.id).unwrap();
    assert!(stored > 0 && stored < given, "{stored} of {given}");
    assert_eq!(
        run.frames, stored,
        "runs.frames must equal the frames stored"
    );
    assert_eq!(reader.integrity_check().unwrap(), ["ok"]);
}

#[test]
fn the_reader_refuses_another_applications_file() {
    let dir = tempfile::tempdir().unwrap();
    let tagged = dir.path().join("tagged.db");
    let conn = Connection::open(&tagged).unwrap();
    conn.execute_batch(SCHEMA_SQL).unwrap();
    conn.execute_batch("PRAGMA application_id = 7; PRAGMA user_version = 1;")
        .unwrap();
    drop(conn);
    let err = SqliteReader::open(&tagged).unwrap_err();
    assert!(
        err.to_string().contains("application_id is 0x00000007"),
        "{err}"
    );
}
