//! The PostgreSQL store against the SQLite one: the same run written to both gives the same rows
//! (`run_rows`) and the same views; a dropped connection or a restarted server loses and
//! duplicates nothing; several writers share one database; a foreign database is refused.
//! Each test starts its own server (`roadwatch_testkit::pg_server`); without PostgreSQL they
//! skip, under `CI=true` they fail.
#![cfg(feature = "postgres")]

mod sink_fixture;

use roadwatch::pipeline::{Pipeline, PipelineConfig};
use roadwatch::records::FrameReport;
use roadwatch_io::sink::{FrameView, RunEnd, RunStatus, Sink, SinkError, SqliteWriter};
use roadwatch_io::store::SqliteReader;
use roadwatch_io::store::postgres::{PgConfig, PgReader, PgWriter};
use roadwatch_testkit::pg_server;
use roadwatch_testkit::{Scene, SceneConfig};

/// A real run: the pipeline over a synthetic scene, every report and the tracks open at the end.
fn scene_run(
    seed: u64,
) -> (
    Vec<FrameReport>,
    RunEnd,
    Vec<roadwatch::count::CountingLine>,
) {
    let scene = Scene::new(SceneConfig {
        frames: 120,
        seed,
        ..SceneConfig::default()
    })
    .unwrap();
    let mut config = PipelineConfig::default();
    config.counting.lines = scene.counting_lines();
    let mut pipeline = Pipeline::new(config).unwrap();
    let mut reports = Vec::new();
    let mut frame = scene.render(0);
    for i in 0..scene.frames() {
        scene.render_into(i, &mut frame).unwrap();
        reports.push(pipeline.process(scene.frame_meta(i), &frame).unwrap());
    }
    let end = RunEnd {
        remaining_tracks: pipeline.finish(),
        ..sink_fixture::run_end(RunStatus::Complete)
    };
    (reports, end, scene.counting_lines())
}

/// Writes the run to `sink`; `between(i)` is called after frame `i`.
fn write(
    sink: &mut dyn Sink,
    run: &(
        Vec<FrameReport>,
        RunEnd,
        Vec<roadwatch::count::CountingLine>,
    ),
    mut between: impl FnMut(usize),
) -> Result<(), SinkError> {
    let mut info = sink_fixture::run_info("scene.y4m");
    info.lines = run.2.clone();
    sink.begin(&info)?;
    for (i, r) in run.0.iter().enumerate() {
        if i == 7 {
            sink.skipped_frame(1_000_000, "test: undecodable")?;
        }
        sink.frame(&FrameView::of(r))?;
        between(i);
    }
    sink.finish(&run.1)
}

/// The rows and the per-minute view of the only run of an SQLite store holding `run`.
fn sqlite_rows(
    run: &(
        Vec<FrameReport>,
        RunEnd,
        Vec<roadwatch::count::CountingLine>,
    ),
) -> (Vec<String>, Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("rw.db");
    let mut store = SqliteWriter::create(&db).unwrap();
    write(&mut store, run, |_| {}).unwrap();
    drop(store);
    let reader = SqliteReader::open(&db).unwrap();
    let id = reader.runs().unwrap()[0].id;
    let rows = reader.run_rows(id).unwrap();
    let mut stmt = reader
        .connection()
        .prepare(
            "SELECT line, lane, direction, interval_start_s, count FROM counts_per_minute
             WHERE run_id = ?1 ORDER BY line, lane, direction, interval_start_s",
        )
        .unwrap();
    let view = stmt
        .query_map([id], |r| {
            Ok(format!(
                "{} {} {} {} {}",
                r.get::<_, String>(0)?,
                r.get::<_, i64>(1)?,
                r.get::<_, String>(2)?,
                r.get::<_, f64>(3)?,
                r.get::<_, i64>(4)?
            ))
        })
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    (rows, view)
}

fn pg_view(reader: &mut PgReader, id: i64) -> Vec<String> {
    reader
        .client()
        .query(
            "SELECT line, lane, direction, interval_start_s, count FROM counts_per_minute
             WHERE run_id = $1 ORDER BY line, lane, direction, interval_start_s",
            &[&id],
        )
        .unwrap()
        .iter()
        .map(|r| {
            format!(
                "{} {} {} {} {}",
                r.get::<_, String>(0),
                r.get::<_, i64>(1),
                r.get::<_, String>(2),
                r.get::<_, f64>(3),
                r.get::<_, i64>(4)
            )
        })
        .collect()
}

#[test]
fn a_run_written_to_postgres_has_the_rows_and_views_of_sqlite() {
    let Some(server) =
        pg_server::require("a_run_written_to_postgres_has_the_rows_and_views_of_sqlite")
    else {
        return;
    };
    let url = server.create_db("same");
    let run = scene_run(3);
    assert!(
        run.0.iter().map(|r| r.crossings.len()).sum::<usize>() > 0,
        "the scene must count vehicles for the view to be compared"
    );
    let (rows, view) = sqlite_rows(&run);
    let mut store = PgWriter::create(&url).unwrap();
    write(&mut store, &run, |_| {}).unwrap();
    let id = store.current_run_id();
    assert_eq!(id, None, "finish closes the run");
    drop(store);
    let mut reader = PgReader::open(&url).unwrap();
    let runs = reader.runs().unwrap();
    assert_eq!(runs.len(), 1);
    assert_eq!(runs[0].status, RunStatus::Complete);
    assert_eq!((runs[0].frames, runs[0].skipped_frames), (120, 1));
    let got = reader.run_rows(runs[0].id).unwrap();
    assert_eq!(got.len(), rows.len());
    assert_eq!(got, rows);
    assert_eq!(pg_view(&mut reader, runs[0].id), view);
    // A second writer on the same database appends a second run with the same rows.
    let mut again = PgWriter::create(&url).unwrap();
    write(&mut again, &run, |_| {}).unwrap();
    drop(again);
    let runs = reader.runs().unwrap();
    assert_eq!(runs.len(), 2);
    assert_eq!(reader.run_rows(runs[1].id).unwrap(), rows);
}

#[test]
fn dropped_connections_and_a_restarted_server_lose_and_duplicate_nothing() {
    let Some(server) =
        pg_server::require("dropped_connections_and_a_restarted_server_lose_and_duplicate_nothing")
    else {
        return;
    };
    let url = server.create_db("drops");
    let run = scene_run(5);
    let (rows, _) = sqlite_rows(&run);
    let mut store = PgWriter::create_with_config(
        &url,
        PgConfig {
            batch_frames: 10,
            ..PgConfig::default()
        },
    )
    .unwrap();
    let mut admin = PgReader::open(&url).unwrap();
    let result = std::thread::scope(|s| {
        write(&mut store, &run, |i| {
            if i == 25 || i == 64 {
                // Kill the writer's connection between batches (the next batch finds it gone).
                let killed = admin
                    .client()
                    .execute(
                        "SELECT pg_terminate_backend(pid) FROM pg_stat_activity
                     WHERE application_name = 'roadwatch' AND pid <> pg_backend_pid()",
                        &[],
                    )
                    .unwrap();
                assert_eq!(killed, 1, "the writer's one connection");
            }
            if i == 89 {
                // A server crash and restart while a batch is due: the writer waits and re-sends.
                server.stop();
                s.spawn(|| {
                    std::thread::sleep(std::time::Duration::from_millis(1500));
                    server.restart();
                });
            }
        })
    });
    result.unwrap();
    assert!(
        store.reconnects() >= 3,
        "reconnects: {}",
        store.reconnects()
    );
    drop(store);
    let mut reader = PgReader::open(&url).unwrap();
    let runs = reader.runs().unwrap();
    assert_eq!(runs.len(), 1);
    assert_eq!(runs[0].status, RunStatus::Complete);
    assert_eq!(runs[0].frames, 120);
    assert_eq!(reader.run_rows(runs[0].id).unwrap(), rows);
}

#[test]
fn several_writers_share_one_database() {
    let Some(server) = pg_server::require("several_writers_share_one_database") else {
        return;
    };
    let url = server.create_db("shared");
    let runs: Vec<_> = (0..4).map(|seed| scene_run(10 + seed)).collect();
    let expected: Vec<_> = runs.iter().map(|r| sqlite_rows(r).0).collect();
    std::thread::scope(|s| {
        for run in &runs {
            let url = &url;
            s.spawn(move || {
                let mut store = PgWriter::create_with_config(
                    url,
                    PgConfig {
                        batch_frames: 7,
                        ..PgConfig::default()
                    },
                )
                .unwrap();
                write(&mut store, run, |_| {}).unwrap();
            });
        }
    });
    let mut reader = PgReader::open(&url).unwrap();
    let stored = reader.runs().unwrap();
    assert_eq!(stored.len(), 4);
    let mut got: Vec<Vec<String>> = stored
        .iter()
        .map(|r| reader.run_rows(r.id).unwrap())
        .collect();
    let mut expected = expected;
    got.sort();
    expected.sort();
    assert_eq!(got, expected);
}

#[test]
fn foreign_databases_are_refused_untouched_and_errors_hide_the_password() {
    let Some(server) = pg_server::require("foreign_databases_are_refused_untouched") else {
        return;
    };
    let url = server.create_db("foreign");
    let mut admin = PgReader::open(&url).unwrap();
    admin
        .client()
        .batch_execute("CREATE TABLE runs (id INT, something TEXT)")
        .unwrap();
    let err = PgWriter::create(&url).unwrap_err();
    assert!(matches!(err, SinkError::Schema { .. }), "{err}");
    assert!(err.to_string().contains("not a roadwatch store"), "{err}");
    let tables: i64 = admin
        .client()
        .query_one(
            "SELECT COUNT(*) FROM information_schema.tables WHERE table_schema = 'public'",
            &[],
        )
        .unwrap()
        .get(0);
    assert_eq!(tables, 1, "nothing created");
    // A database that does not exist: the error names it, without the password.
    let missing = format!(
        "postgresql://{}:hunter2@localhost/nope?host={}&port=5432",
        pg_server::USER,
        server.socket_dir().display()
    );
    let err = PgWriter::create_with_config(
        &missing,
        PgConfig {
            reconnect_timeout_ms: 0,
            ..PgConfig::default()
        },
    )
    .unwrap_err();
    let message = format!(
        "{err}: {}",
        std::error::Error::source(&err).map_or(String::new(), |s| s.to_string())
    );
    assert!(message.contains("nope"), "{message}");
    assert!(!message.contains("hunter2"), "{message}");
}
