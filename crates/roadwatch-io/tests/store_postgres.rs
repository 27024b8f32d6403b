//! The PostgreSQL store against the SQLite one: both have the same tables, views and columns; the
//! same run (with measures, zones and gaps) written to both gives the same rows (`run_rows`,
//! `measure_rows`) and the same views; a dropped connection or a restarted server loses and
//! duplicates nothing; several writers share one database; a foreign database is refused.
//! Each test starts its own server (`roadwatch_testkit::pg_server`); without PostgreSQL they
//! skip, under `CI=true` they fail.
#![cfg(feature = "postgres")]

mod sink_fixture;

use roadwatch::measures::MeasureContext;
use roadwatch::pipeline::{Pipeline, PipelineConfig};
use roadwatch::records::FrameReport;
use roadwatch::zones::{ZoneConfig, ZoneContext};
use roadwatch_io::sink::{FrameView, RunEnd, RunStatus, Sink, SinkError, SqliteWriter};
use roadwatch_io::source::StreamGap;
use roadwatch_io::store::SqliteReader;
use roadwatch_io::store::postgres::{PG_ONLY, PgConfig, PgReader, PgWriter, copy_run_to_sqlite};
use roadwatch_testkit::pg_server;
use roadwatch_testkit::{Scene, SceneConfig};

/// A real run: the pipeline over a synthetic scene, every report, the tracks open at the end,
/// the counting lines and what its measures and zones (a band across the top of the frame and
/// one across the bottom) are computed with.
struct SceneRun {
    reports: Vec<FrameReport>,
    end: RunEnd,
    lines: Vec<roadwatch::count::CountingLine>,
    measures: MeasureContext,
    zones: ZoneContext,
}

fn scene_run(seed: u64) -> SceneRun {
    let scene = Scene::new(SceneConfig {
        frames: 120,
        seed,
        ..SceneConfig::default()
    })
    .unwrap();
    let mut config = PipelineConfig::default();
    config.counting.lines = scene.counting_lines();
    let (w, h) = scene.size();
    let (w, h) = (f64::from(w), f64::from(h));
    let band = |name: &str, y0: f64, y1: f64| ZoneConfig {
        name: name.into(),
        points: vec![[1.0, y0], [w - 1.0, y0], [w - 1.0, y1], [1.0, y1]],
    };
    config.zones = vec![
        band("top", 1.0, 0.35 * h),
        band("bottom", 0.65 * h, h - 1.0),
    ];
    let measures = config.measure_context(scene.size()).unwrap();
    let zones = config.zone_context(scene.size()).unwrap().unwrap();
    let mut pipeline = Pipeline::new(config).unwrap();
    let mut reports = Vec::new();
    let mut frame = scene.render(0);
    for i in 0..scene.frames() {
        scene.render_into(i, &mut frame).unwrap();
        let report = pipeline.process(scene.frame_meta(i), &frame).unwrap();
        reports.extend(report.into_frames());
    }
    reports.extend(
        pipeline
            .replay_held()
            .into_iter()
            .flat_map(|r| r.into_frames()),
    );
    let end = RunEnd {
        remaining_tracks: pipeline.finish(),
        ..sink_fixture::run_end(RunStatus::Complete)
    };
    SceneRun {
        reports,
        end,
        lines: scene.counting_lines(),
        measures,
        zones,
    }
}

/// A PostgreSQL writer of `run`'s measures and zones.
fn pg_writer(url: &str, run: &SceneRun, config: PgConfig) -> PgWriter {
    PgWriter::create_with_config(url, config)
        .unwrap()
        .with_measures(run.measures.clone())
        .with_zones(Some(run.zones.clone()))
}

/// A live gap starting at frame `start_frame`, closed or still open.
fn gap(start_frame: u64, closed: bool) -> StreamGap {
    StreamGap {
        start_utc: "2026-12-16T00:00:01.000Z".into(),
        end_utc: closed.then(|| "2026-12-16T00:00:04.500Z".into()),
        start_frame,
        frames_missing: closed.then_some(87),
        reason: "the stream ended".into(),
        attempts: 3,
        duration_s: 3.5,
    }
}

/// Writes the run to `sink`, with a skipped frame and two gaps (one given first open, then again
/// closed: one row); `between(i)` is called after frame `i`.
fn write(
    sink: &mut dyn Sink,
    run: &SceneRun,
    mut between: impl FnMut(usize),
) -> Result<(), SinkError> {
    let mut info = sink_fixture::run_info("scene.y4m");
    info.lines = run.lines.clone();
    sink.begin(&info)?;
    for (i, r) in run.reports.iter().enumerate() {
        if i == 7 {
            sink.skipped_frame(1_000_000, "test: undecodable")?;
        }
        sink.frame(&FrameView::of(r))?;
        match i {
            40 => sink.gap(&gap(41, true))?,
            100 => sink.gap(&gap(101, false))?,
            105 => sink.gap(&gap(101, true))?,
            _ => {}
        }
        between(i);
    }
    sink.finish(&run.end)
}

/// The per-frame rows, the gap, measure and zone rows, and the per-minute view of the only run of
/// an SQLite store holding `run`.
fn sqlite_rows(run: &SceneRun) -> (Vec<String>, Vec<String>, Vec<String>) {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("rw.db");
    let mut store = SqliteWriter::create(&db)
        .unwrap()
        .with_measures(run.measures.clone())
        .with_zones(Some(run.zones.clone()));
    write(&mut store, run, |_| {}).unwrap();
    drop(store);
    let reader = SqliteReader::open(&db).unwrap();
    let id = reader.runs().unwrap()[0].id;
    let rows = reader.run_rows(id).unwrap();
    let measures = reader.measure_rows(id).unwrap();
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
    (rows, measures, view)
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
        run.reports.iter().map(|r| r.crossings.len()).sum::<usize>() > 0,
        "the scene must count vehicles for the view to be compared"
    );
    let (rows, measures, view) = sqlite_rows(&run);
    // Every kind of row is there to be compared: gaps, measures, zone visits and movements.
    for table in [
        "gaps",
        "vehicles",
        "spot_speeds",
        "intervals",
        "zone_visits",
        "od_movements",
        "zone_intervals",
    ] {
        let n = measures
            .iter()
            .filter(|r| r.starts_with(&format!("{table}: ")))
            .count();
        assert!(n > 0, "no {table} rows in SQLite: {measures:?}");
    }
    assert_eq!(
        measures.iter().filter(|r| r.starts_with("gaps: ")).count(),
        2,
        "the gap given twice is one row"
    );
    let mut store = pg_writer(&url, &run, PgConfig::default());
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
    assert_eq!(reader.measure_rows(runs[0].id).unwrap(), measures);
    assert_eq!(pg_view(&mut reader, runs[0].id), view);
    // A second writer on the same database appends a second run with the same rows.
    let mut again = pg_writer(&url, &run, PgConfig::default());
    write(&mut again, &run, |_| {}).unwrap();
    drop(again);
    let runs = reader.runs().unwrap();
    assert_eq!(runs.len(), 2);
    assert_eq!(reader.run_rows(runs[1].id).unwrap(), rows);
    assert_eq!(reader.measure_rows(runs[1].id).unwrap(), measures);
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
    let (rows, measures, _) = sqlite_rows(&run);
    let mut store = pg_writer(
        &url,
        &run,
        PgConfig {
            batch_frames: 10,
            ..PgConfig::default()
        },
    );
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
    assert_eq!(reader.measure_rows(runs[0].id).unwrap(), measures);
}

#[test]
fn several_writers_share_one_database() {
    let Some(server) = pg_server::require("several_writers_share_one_database") else {
        return;
    };
    let url = server.create_db("shared");
    let runs: Vec<_> = (0..4).map(|seed| scene_run(10 + seed)).collect();
    let expected: Vec<_> = runs
        .iter()
        .map(|r| {
            let (rows, measures, _) = sqlite_rows(r);
            (rows, measures)
        })
        .collect();
    std::thread::scope(|s| {
        for run in &runs {
            let url = &url;
            s.spawn(move || {
                let mut store = pg_writer(
                    url,
                    run,
                    PgConfig {
                        batch_frames: 7,
                        ..PgConfig::default()
                    },
                );
                write(&mut store, run, |_| {}).unwrap();
            });
        }
    });
    let mut reader = PgReader::open(&url).unwrap();
    let stored = reader.runs().unwrap();
    assert_eq!(stored.len(), 4);
    let mut got: Vec<(Vec<String>, Vec<String>)> = stored
        .iter()
        .map(|r| {
            (
                reader.run_rows(r.id).unwrap(),
                reader.measure_rows(r.id).unwrap(),
            )
        })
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

/// Every table and view of an SQLite store with its columns (name, type as PostgreSQL names it,
/// not null), sorted as text; views with column names only.
fn sqlite_schema(db: &std::path::Path) -> Vec<String> {
    let reader = SqliteReader::open(db).unwrap();
    let conn = reader.connection();
    let names: Vec<(String, String)> = conn
        .prepare(
            "SELECT type, name FROM sqlite_master WHERE type IN ('table', 'view')
             AND name NOT LIKE 'sqlite_%' ORDER BY name",
        )
        .unwrap()
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    let mut out = Vec::new();
    for (kind, name) in names {
        let mut stmt = conn
            .prepare("SELECT name, type, \"notnull\", pk FROM pragma_table_info(?1) ORDER BY cid")
            .unwrap();
        let columns: Vec<String> = stmt
            .query_map([&name], |r| {
                let column: String = r.get(0)?;
                if kind == "view" {
                    return Ok(column);
                }
                let declared: String = r.get(1)?;
                // The 0/1 flags are BOOLEAN in PostgreSQL (see the schema docs).
                let flag = matches!(
                    (name.as_str(), column.as_str()),
                    ("tracks", "confirmed" | "open_at_end")
                );
                let ty = match declared.as_str() {
                    "INTEGER" if flag => "boolean",
                    "INTEGER" => "bigint",
                    "REAL" => "double precision",
                    "TEXT" => "text",
                    other => panic!("{name}.{column}: SQLite type {other} has no mapping"),
                };
                // A primary key column is never null (SQLite's `INTEGER PRIMARY KEY` says 0).
                let not_null = r.get::<_, i64>(2)? != 0 || r.get::<_, i64>(3)? != 0;
                Ok(format!(
                    "{column} {ty}{}",
                    if not_null { " not null" } else { "" }
                ))
            })
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        out.push(format!("{kind} {name}: {}", columns.join(", ")));
    }
    out.sort();
    out
}

/// The same list for the PostgreSQL store, without the tables and views only it has
/// ([`PG_ONLY`]); also checks that those it says it has (but `jobs`, created by the queue) exist.
fn pg_schema(reader: &mut PgReader) -> Vec<String> {
    let client = reader.client();
    let names: Vec<(String, String)> = client
        .query(
            "SELECT CASE table_type WHEN 'VIEW' THEN 'view' ELSE 'table' END, table_name::text
             FROM information_schema.tables WHERE table_schema = 'public' ORDER BY table_name",
            &[],
        )
        .unwrap()
        .iter()
        .map(|r| (r.get(0), r.get(1)))
        .collect();
    for extra in PG_ONLY.iter().filter(|t| **t != "jobs") {
        assert!(
            names.iter().any(|(_, n)| n == extra),
            "PG_ONLY names {extra}, which the store does not have: {names:?}"
        );
    }
    let mut out = Vec::new();
    for (kind, name) in names {
        if PG_ONLY.contains(&name.as_str()) {
            continue;
        }
        let columns: Vec<String> = client
            .query(
                "SELECT column_name::text, data_type::text, is_nullable::text
                 FROM information_schema.columns
                 WHERE table_schema = 'public' AND table_name = $1 ORDER BY ordinal_position",
                &[&name],
            )
            .unwrap()
            .iter()
            .map(|r| {
                let column: String = r.get(0);
                if kind == "view" {
                    return column;
                }
                let ty: String = r.get(1);
                let nullable: String = r.get(2);
                format!(
                    "{column} {ty}{}",
                    if nullable == "NO" { " not null" } else { "" }
                )
            })
            .collect();
        out.push(format!("{kind} {name}: {}", columns.join(", ")));
    }
    out.sort();
    out
}

#[test]
fn postgres_has_every_table_view_and_column_of_sqlite() {
    let Some(server) = pg_server::require("postgres_has_every_table_view_and_column_of_sqlite")
    else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("schema.db");
    drop(SqliteWriter::create(&db).unwrap());
    let sqlite = sqlite_schema(&db);
    for table in [
        "gaps",
        "zone_visits",
        "od_movements",
        "zone_intervals",
        "counts_total",
    ] {
        assert!(
            sqlite.iter().any(|t| t.contains(&format!(" {table}: "))),
            "{table} missing from {sqlite:?}"
        );
    }
    let url = server.create_db("schema");
    drop(PgWriter::create(&url).unwrap());
    let mut reader = PgReader::open(&url).unwrap();
    assert_eq!(pg_schema(&mut reader), sqlite);
    // A store written before the zone and gap tables existed gets them when opened for writing.
    reader
        .client()
        .batch_execute("DROP TABLE gaps, zone_visits, od_movements, zone_intervals")
        .unwrap();
    assert_ne!(pg_schema(&mut reader), sqlite);
    drop(PgWriter::create(&url).unwrap());
    assert_eq!(pg_schema(&mut reader), sqlite);
}

#[test]
fn a_run_copied_out_of_postgresql_has_every_row_of_the_sqlite_store() {
    let Some(server) = pg_server::require("store_postgres") else {
        return;
    };
    let run = scene_run(5);
    let (rows, measures, _) = sqlite_rows(&run);
    assert!(!measures.is_empty());
    let url = server.create_db("export");
    for _ in 0..2 {
        let mut store = pg_writer(&url, &run, PgConfig::default());
        write(&mut store, &run, |_| {}).unwrap();
    }
    let dir = tempfile::tempdir().unwrap();
    // The newest run by default, any run by id; only that run is copied.
    let newest = copy_run_to_sqlite(&url, None, &dir.path().join("newest.db")).unwrap();
    let first = copy_run_to_sqlite(&url, Some(newest - 1), &dir.path().join("first.db")).unwrap();
    assert_eq!(first, newest - 1);
    for (id, file) in [(newest, "newest.db"), (first, "first.db")] {
        let reader = SqliteReader::open(dir.path().join(file)).unwrap();
        let runs = reader.runs().unwrap();
        assert_eq!(runs.iter().map(|r| r.id).collect::<Vec<_>>(), [id]);
        assert_eq!(runs[0].status, RunStatus::Complete);
        assert_eq!(reader.run_rows(id).unwrap(), rows);
        assert_eq!(reader.measure_rows(id).unwrap(), measures);
    }
    let err = copy_run_to_sqlite(&url, Some(newest + 7), &dir.path().join("none.db")).unwrap_err();
    assert!(
        err.to_string().contains(&format!("no run {}", newest + 7)),
        "{err}"
    );
}
