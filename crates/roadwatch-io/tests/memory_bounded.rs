//! Memory of a long run stays flat: the sinks of `roadwatch run` (CSV/JSON export, measures
//! files with zones, SQLite store with measures and zones; and the PostgreSQL store with measures
//! and zones, against a test server) fed a synthetic stream of vehicles, one every two seconds,
//! each driving through two zones, hold no more heap after 3,000 vehicles than after 1,000. The
//! heap is measured by a counting global allocator (live bytes), not timed; the tests run one at
//! a time (the counter is the process's).

// A global allocator is unsafe to implement; this one only counts and forwards to `System`.
#![allow(unsafe_code)]

mod vehicle_stream;

use roadwatch_io::sink::{
    CsvJsonSink, FrameView, MeasuresSink, MultiSink, RunEnd, RunStatus, Sink, SqliteWriter,
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Mutex;
use std::sync::atomic::{AtomicIsize, Ordering};
use vehicle_stream::{EVERY, measure_context, report, run_info, zone_context};

/// Held by each test: one measures the heap at a time.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

struct Counting;

static LIVE: AtomicIsize = AtomicIsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as isize, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as isize, Ordering::Relaxed);
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_add(
            new_size as isize - layout.size() as isize,
            Ordering::Relaxed,
        );
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

fn run_end(frames: u64) -> RunEnd {
    RunEnd {
        status: RunStatus::Complete,
        ended_at: "2026-01-01T01:00:00Z".into(),
        frames,
        skipped_frames: 0,
        remaining_tracks: vec![],
        error: None,
    }
}

/// Live heap bytes after `vehicles` vehicles went through `sink` (before its finish, which
/// follows).
fn heap_through(sink: &mut dyn Sink, vehicles: u64) -> isize {
    sink.begin(&run_info()).unwrap();
    let frames = vehicles * EVERY;
    for i in 0..frames {
        sink.frame(&FrameView::of(&report(i))).unwrap();
    }
    let live = LIVE.load(Ordering::Relaxed);
    sink.finish(&run_end(frames)).unwrap();
    live
}

/// Live heap bytes after `vehicles` vehicles went through the sinks of a file run.
fn heap_after(vehicles: u64) -> isize {
    let dir = tempfile::tempdir().unwrap();
    let ctx = measure_context();
    let mut sinks = MultiSink::new();
    sinks.push(Box::new(
        SqliteWriter::create(dir.path().join("m.db"))
            .unwrap()
            .with_measures(ctx.clone())
            .with_zones(Some(zone_context())),
    ));
    sinks.push(Box::new(
        CsvJsonSink::create(dir.path().join("out")).unwrap(),
    ));
    sinks.push(Box::new(
        MeasuresSink::new(dir.path().join("out"), ctx).with_zones(Some(zone_context())),
    ));
    let live = heap_through(&mut sinks, vehicles);
    let lines = |name: &str| {
        std::fs::read_to_string(dir.path().join("out").join(name))
            .unwrap()
            .lines()
            .count() as u64
            - 1
    };
    assert_eq!(
        lines("vehicles.csv"),
        vehicles,
        "every vehicle is in vehicles.csv"
    );
    assert_eq!(
        lines("zone_visits.csv"),
        2 * vehicles,
        "two visits per vehicle in zone_visits.csv"
    );
    let db = roadwatch_io::store::SqliteReader::open(dir.path().join("m.db")).unwrap();
    let count = |table: &str| -> u64 {
        db.connection()
            .query_row(&format!("SELECT COUNT(*) FROM {table}"), [], |r| r.get(0))
            .unwrap()
    };
    assert_eq!(count("vehicles"), vehicles);
    assert_eq!(count("zone_visits"), 2 * vehicles);
    live
}

/// Asserts that `heap(3_000)` is no more than `heap(1_000)` and a few kilobytes.
fn assert_flat(what: &str, heap: impl Fn(u64) -> isize) {
    let before = LIVE.load(Ordering::Relaxed);
    let small = heap(1_000) - before;
    let large = heap(3_000) - before;
    // Intervals (15 min) and counts (1 min) rows grow with stream time, not vehicles: 4,000 s
    // more hold a few kilobytes. 2,000 more vehicles (or their 4,000 zone visits) held would be
    // hundreds of kilobytes.
    let growth = large - small;
    eprintln!("{what}: live heap after 1,000 vehicles {small} B, after 3,000 {large} B");
    assert!(
        growth < 64 * 1024,
        "{what}: heap after 1,000 vehicles {small} B, after 3,000 {large} B: grew {growth} B"
    );
}

#[test]
fn heap_does_not_grow_with_the_vehicles_of_a_run() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    assert_flat("file sinks and SQLite", heap_after);
}

/// The PostgreSQL store with measures and zones: vehicles, spot speeds and zone visits go out
/// with each batch, not at finish.
#[cfg(feature = "postgres")]
#[test]
fn postgres_store_heap_does_not_grow_with_the_vehicles_of_a_run() {
    use roadwatch_io::store::postgres::{PgReader, PgWriter};
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(server) = roadwatch_testkit::pg_server::require(
        "postgres_store_heap_does_not_grow_with_the_vehicles",
    ) else {
        return;
    };
    let n = std::sync::atomic::AtomicU32::new(0);
    assert_flat("PostgreSQL store", |vehicles| {
        let url = server.create_db(&format!("m{}", n.fetch_add(1, Ordering::SeqCst)));
        let mut store = PgWriter::create(&url)
            .unwrap()
            .with_measures(measure_context())
            .with_zones(Some(zone_context()));
        let live = heap_through(&mut store, vehicles);
        drop(store);
        let mut reader = PgReader::open(&url).unwrap();
        let count = |reader: &mut PgReader, table: &str| -> i64 {
            reader
                .client()
                .query_one(&format!("SELECT COUNT(*) FROM {table}"), &[])
                .unwrap()
                .get(0)
        };
        assert_eq!(count(&mut reader, "vehicles"), vehicles as i64);
        assert_eq!(count(&mut reader, "spot_speeds"), vehicles as i64);
        assert_eq!(count(&mut reader, "zone_visits"), 2 * vehicles as i64);
        live
    });
}
