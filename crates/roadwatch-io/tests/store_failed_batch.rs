//! A batch whose transaction fails for good loses nothing: its frames, and the vehicles and zone
//! visits the measures released into it, stay queued and are stored with a later batch. A
//! trigger makes every insert into `vehicles` fail for a while in the middle of a run of 150
//! vehicles (one every two seconds, each through two zones); at the end every frame, vehicle,
//! spot speed and visit is stored, once. SQLite, and PostgreSQL against a test server.

mod vehicle_stream;

use roadwatch_io::sink::{FrameView, RunEnd, RunStatus, Sink, SqliteWriter};
use vehicle_stream::{EVERY, report, run_info};

const VEHICLES: u64 = 150;
const FRAMES: u64 = VEHICLES * EVERY;
/// The frames during which inserting a vehicle fails (the measures release vehicles two
/// minutes after their passage, so from frame 3,000 on).
const FAILING: std::ops::Range<u64> = 4_000..4_150;

fn run_end() -> RunEnd {
    RunEnd {
        status: RunStatus::Complete,
        ended_at: "2026-01-01T01:00:00Z".into(),
        frames: FRAMES,
        skipped_frames: 0,
        remaining_tracks: vec![],
        error: None,
    }
}

/// The rows a complete run has: frames, vehicles, spot speeds, zone visits.
const EXPECTED: [(&str, u64); 4] = [
    ("frames", FRAMES),
    ("vehicles", VEHICLES),
    ("spot_speeds", VEHICLES),
    ("zone_visits", 2 * VEHICLES),
];

#[test]
fn sqlite_batch_that_fails_loses_no_vehicle() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.db");
    let mut store = SqliteWriter::create(&path)
        .unwrap()
        .with_measures(vehicle_stream::measure_context())
        .with_zones(Some(vehicle_stream::zone_context()));
    store.begin(&run_info()).unwrap();
    let mut failed = 0;
    for i in 0..FRAMES {
        if i == FAILING.start {
            store
                .connection()
                .execute_batch(
                    "CREATE TEMP TRIGGER fail_vehicles BEFORE INSERT ON main.vehicles
                     BEGIN SELECT RAISE(ABORT, 'injected failure'); END;",
                )
                .unwrap();
        }
        if i == FAILING.end {
            store
                .connection()
                .execute_batch("DROP TRIGGER temp.fail_vehicles")
                .unwrap();
        }
        if let Err(e) = store.frame(&FrameView::of(&report(i))) {
            assert!(e.to_string().contains("injected failure"), "{e}");
            failed += 1;
        }
    }
    store.finish(&run_end()).unwrap();
    assert!(failed > 0, "the trigger made batches fail");
    let db = roadwatch_io::store::SqliteReader::open(&path).unwrap();
    for (table, n) in EXPECTED {
        let count: u64 = db
            .connection()
            .query_row(&format!("SELECT COUNT(*) FROM {table}"), [], |r| r.get(0))
            .unwrap();
        assert_eq!(count, n, "{table} after {failed} failed frames");
    }
    let distinct: u64 = db
        .connection()
        .query_row("SELECT COUNT(DISTINCT track_id) FROM vehicles", [], |r| {
            r.get(0)
        })
        .unwrap();
    assert_eq!(distinct, VEHICLES);
}

#[cfg(feature = "postgres")]
#[test]
fn postgres_batch_that_fails_loses_no_vehicle() {
    use roadwatch_io::store::postgres::{PgReader, PgWriter};
    let Some(server) = roadwatch_testkit::pg_server::require("postgres_batch_that_fails") else {
        return;
    };
    let url = server.create_db("failing");
    let mut store = PgWriter::create(&url)
        .unwrap()
        .with_measures(vehicle_stream::measure_context())
        .with_zones(Some(vehicle_stream::zone_context()));
    let mut admin = PgReader::open(&url).unwrap();
    admin
        .client()
        .batch_execute(
            "CREATE TABLE fail_flag (on_ BOOLEAN);
             CREATE FUNCTION fail_if_flagged() RETURNS trigger AS $$
             BEGIN
                 IF EXISTS (SELECT 1 FROM fail_flag) THEN
                     RAISE EXCEPTION 'injected failure';
                 END IF;
                 RETURN NEW;
             END $$ LANGUAGE plpgsql;
             CREATE TRIGGER fail_vehicles BEFORE INSERT ON vehicles
                 FOR EACH ROW EXECUTE FUNCTION fail_if_flagged();",
        )
        .unwrap();
    let mut failed = 0;
    store.begin(&run_info()).unwrap();
    for i in 0..FRAMES {
        if i == FAILING.start {
            admin
                .client()
                .batch_execute("INSERT INTO fail_flag VALUES (true)")
                .unwrap();
        }
        if i == FAILING.end {
            admin
                .client()
                .batch_execute("DELETE FROM fail_flag")
                .unwrap();
        }
        if let Err(e) = store.frame(&FrameView::of(&report(i))) {
            assert!(format!("{e:?}").contains("injected failure"), "{e:?}");
            failed += 1;
        }
    }
    store.finish(&run_end()).unwrap();
    assert!(failed > 0, "the trigger made batches fail");
    for (table, n) in EXPECTED {
        let count: i64 = admin
            .client()
            .query_one(&format!("SELECT COUNT(*) FROM {table}"), &[])
            .unwrap()
            .get(0);
        assert_eq!(count, n as i64, "{table} after {failed} failed frames");
    }
}
