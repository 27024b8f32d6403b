//! Memory of a long run stays flat: the sinks of `roadwatch run` (CSV/JSON export, measures
//! files, SQLite store with measures) fed a synthetic stream of vehicles, one every two seconds,
//! hold no more heap after 3,000 vehicles than after 1,000. The heap is measured by a counting
//! global allocator (live bytes), not timed.

// A global allocator is unsafe to implement; this one only counts and forwards to `System`.
#![allow(unsafe_code)]

use roadwatch::count::{CountingLine, default_directions};
use roadwatch::measures::{MeasureContext, MeasuresConfig};
use roadwatch::records::{Crossing, FrameReport, ObjectRecord, SizeClass, TrackSummary};
use roadwatch::{BBox, FrameMeta};
use roadwatch_io::sink::{
    CsvJsonSink, FrameView, MeasuresSink, MultiSink, RunEnd, RunInfo, RunStatus, Sink, SqliteWriter,
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicIsize, Ordering};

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

const FPS: f64 = 25.0;
/// Frames between vehicles (two seconds).
const EVERY: u64 = 50;
/// Frames a vehicle is in view.
const LIFE: u64 = 40;

fn line() -> CountingLine {
    CountingLine {
        name: "main".into(),
        start: [0.0, 120.0],
        end: [320.0, 120.0],
        lanes: vec![],
        directions: default_directions(),
    }
}

/// Frame `i` of the stream: vehicle `k` (track `k + 1`) is born at frame `k * EVERY`, drives
/// down for `LIFE` frames, crosses the line half way and ends after its last box.
fn report(i: u64) -> FrameReport {
    let mut r = FrameReport {
        meta: FrameMeta {
            index: i,
            pts_seconds: i as f64 / FPS,
        },
        ..FrameReport::default()
    };
    let k = i / EVERY;
    let age = i % EVERY;
    let id = k + 1;
    if age < LIFE {
        let y = 20 + 5 * age as u32;
        r.objects.push(ObjectRecord {
            index: 0,
            track_id: id,
            bbox: BBox {
                x: 100,
                y,
                width: 20,
                height: 20,
            },
            centroid: (109.5, y as f32 + 9.5),
            area_px: 400,
            mean_rgb: [0.0; 3],
        });
        if age == LIFE / 2 {
            r.crossings.push(Crossing {
                track_id: id,
                line: "main".into(),
                lane: 0,
                direction: "down".into(),
                frame: i,
                pts_seconds: i as f64 / FPS,
            });
        }
    }
    if age == LIFE {
        let start = k * EVERY;
        r.ended_tracks.push(TrackSummary {
            id,
            first_frame: start,
            last_frame: start + LIFE - 1,
            first_pts: start as f64 / FPS,
            last_pts: (start + LIFE - 1) as f64 / FPS,
            observations: LIFE as u32,
            path_length_px: 5.0 * LIFE as f32,
            mean_area_px: 400.0,
            size_class: SizeClass::Medium,
            confirmed: true,
        });
    }
    r
}

/// Live heap bytes after `vehicles` vehicles went through the sinks (before their finish).
fn heap_after(vehicles: u64) -> isize {
    let dir = tempfile::tempdir().unwrap();
    let ctx = MeasureContext {
        calibration: None,
        lines: vec![line()],
        config: MeasuresConfig::default(),
        frame_size: (320, 240),
    };
    let mut sinks = MultiSink::new();
    sinks.push(Box::new(
        SqliteWriter::create(dir.path().join("m.db"))
            .unwrap()
            .with_measures(ctx.clone()),
    ));
    sinks.push(Box::new(
        CsvJsonSink::create(dir.path().join("out")).unwrap(),
    ));
    sinks.push(Box::new(MeasuresSink::new(dir.path().join("out"), ctx)));
    sinks
        .begin(&RunInfo {
            input: "synthetic".into(),
            config_json: "{}".into(),
            version: "t".into(),
            started_at: "2026-01-01T00:00:00Z".into(),
            width: 320,
            height: 240,
            fps: Some(FPS),
            lines: vec![line()],
        })
        .unwrap();
    let frames = vehicles * EVERY;
    for i in 0..frames {
        sinks.frame(&FrameView::of(&report(i))).unwrap();
    }
    let live = LIVE.load(Ordering::Relaxed);
    sinks
        .finish(&RunEnd {
            status: RunStatus::Complete,
            ended_at: "2026-01-01T01:00:00Z".into(),
            frames,
            skipped_frames: 0,
            remaining_tracks: vec![],
            error: None,
        })
        .unwrap();
    let counted = std::fs::read_to_string(dir.path().join("out/vehicles.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert_eq!(counted as u64, vehicles, "every vehicle is in vehicles.csv");
    live
}

#[test]
fn heap_does_not_grow_with_the_vehicles_of_a_run() {
    let before = LIVE.load(Ordering::Relaxed);
    let small = heap_after(1_000) - before;
    let large = heap_after(3_000) - before;
    // Intervals (15 min) and counts (1 min) rows grow with stream time, not vehicles: 4,000 s
    // more hold a few kilobytes. 2,000 more vehicles held would be hundreds of kilobytes.
    let growth = large - small;
    eprintln!("live heap after 1,000 vehicles {small} B, after 3,000 {large} B");
    assert!(
        growth < 64 * 1024,
        "heap after 1,000 vehicles {small} B, after 3,000 {large} B: grew {growth} B"
    );
}
