//! Retention of the stores ([`Retention`]), SQLite and PostgreSQL alike (`store_backends`): on a
//! long synthetic run, the per-frame rows (`frames`, `objects`, `matches`) stay bounded while
//! `tracks`, `crossings` and `gaps` keep every row; without retention every row is kept.

mod store_backends;

use roadwatch::BBox;
use roadwatch::FrameMeta;
use roadwatch::records::{
    Crossing, FrameReport, MatchRecord, ObjectRecord, SizeClass, TrackSummary, Transform,
};
use roadwatch_io::sink::{FrameView, RunEnd, RunInfo, RunStatus};
use roadwatch_io::source::StreamGap;
use roadwatch_io::store::Retention;
use store_backends::{Store, Watch, stores};

/// Frames of the synthetic run into SQLite (at 25 fps: 1 h 20 min).
const FRAMES: u64 = 120_000;
/// Frames of the run into PostgreSQL (20 min: still twice the 600 s window; a row costs a round
/// trip to the server there, and 120,000 frames took minutes).
const PG_FRAMES: u64 = 30_000;

/// The run's length for `store`.
fn frames(store: &Store) -> u64 {
    if store.name == "postgres" {
        PG_FRAMES
    } else {
        FRAMES
    }
}
/// A vehicle every this many frames: it crosses, its track ends.
const VEHICLE_EVERY: u64 = 50;

/// Frame `i`: two objects, one match, a crossing and an ended track every [`VEHICLE_EVERY`].
fn report(i: u64) -> FrameReport {
    let track = i / VEHICLE_EVERY + 1;
    let object = |index: u32| ObjectRecord {
        index,
        track_id: track,
        bbox: BBox {
            x: 10 * index,
            y: (i % VEHICLE_EVERY) as u32,
            width: 8,
            height: 8,
        },
        centroid: (10.0 * index as f32 + 4.0, (i % VEHICLE_EVERY) as f32 + 4.0),
        area_px: 64,
        mean_rgb: [1.0; 3],
    };
    let mut r = FrameReport {
        meta: FrameMeta {
            index: i,
            pts_seconds: i as f64 / 25.0,
        },
        objects: vec![object(0), object(1)],
        matches: vec![MatchRecord {
            object_index: 0,
            previous_frame: i.saturating_sub(1),
            previous_index: 0,
            track_id: track,
            dissimilarity: 0.1,
            transform: Transform::IDENTITY,
            displacement: (0.0, 1.0),
        }],
        ..FrameReport::default()
    };
    if i % VEHICLE_EVERY == VEHICLE_EVERY - 1 {
        r.crossings.push(Crossing {
            track_id: track,
            line: "main".into(),
            lane: 0,
            direction: "down".into(),
            frame: i,
            pts_seconds: i as f64 / 25.0,
        });
        r.ended_tracks.push(TrackSummary {
            id: track,
            first_frame: i + 1 - VEHICLE_EVERY,
            last_frame: i,
            first_pts: (i + 1 - VEHICLE_EVERY) as f64 / 25.0,
            last_pts: i as f64 / 25.0,
            observations: VEHICLE_EVERY as u32,
            path_length_px: 50.0,
            mean_area_px: 64.0,
            size_class: SizeClass::Medium,
            confirmed: true,
        });
    }
    r
}

/// Runs the synthetic run into the fresh `store`; returns the largest `frames` / `objects` /
/// `matches` row counts seen along the way (read from a second connection every 10,000 frames)
/// and that connection at the end.
fn long_run(store: &Store, retention: Retention) -> ([u64; 3], Watch) {
    let mut writer = store.writer(None, None, retention);
    writer
        .begin(&RunInfo {
            input: "rtsp://camera/stream".into(),
            config_json: "{}".into(),
            version: "t".into(),
            started_at: "2026-01-01T00:00:00Z".into(),
            width: 100,
            height: 100,
            fps: Some(25.0),
            lines: vec![],
        })
        .unwrap();
    let mut watch = store.watch();
    let mut most = [0u64; 3];
    let n = frames(store);
    for i in 0..n {
        writer.frame(&FrameView::of(&report(i))).unwrap();
        if i % 10_000 == 9_999 {
            for (m, t) in most.iter_mut().zip(["frames", "objects", "matches"]) {
                *m = (*m).max(watch.count(t));
            }
        }
        if i == n / 2 {
            writer
                .gap(&StreamGap {
                    start_utc: "2026-01-01T00:40:00.000Z".into(),
                    end_utc: Some("2026-01-01T00:40:03.000Z".into()),
                    start_frame: i + 1,
                    frames_missing: None,
                    reason: "the stream ended".into(),
                    attempts: 2,
                    duration_s: 3.0,
                })
                .unwrap();
        }
    }
    writer
        .finish(&RunEnd {
            status: RunStatus::Incomplete,
            ended_at: "e".into(),
            frames: n,
            skipped_frames: 0,
            remaining_tracks: vec![],
            error: None,
        })
        .unwrap();
    drop(writer);
    (most, watch)
}

#[test]
fn retention_keeps_per_frame_rows_bounded_and_every_vehicle() {
    for store in stores("retention_keeps_per_frame_rows_bounded_and_every_vehicle") {
        let keep = 5_000;
        let (most, mut watch) = long_run(
            &store,
            Retention {
                retention_frames: Some(keep),
                retention_s: None,
            },
        );
        let (name, n) = (store.name, frames(&store));
        // A batch (100 frames) may come on top of the window before it is pruned.
        let bound = keep + 100;
        assert!(most[0] <= bound, "{name}: frames rows reached {}", most[0]);
        assert!(
            most[1] <= 2 * bound,
            "{name}: objects rows reached {}",
            most[1]
        );
        assert!(most[2] <= bound, "{name}: matches rows reached {}", most[2]);
        assert_eq!(watch.count("frames"), keep, "{name}");
        let oldest = watch.int("SELECT MIN(frame_index) FROM objects");
        assert_eq!(oldest as u64, n - keep, "{name}");
        // Every vehicle is kept.
        assert_eq!(watch.count("crossings"), n / VEHICLE_EVERY, "{name}");
        assert_eq!(watch.count("tracks"), n / VEHICLE_EVERY, "{name}");
        assert_eq!(watch.count("gaps"), 1, "{name}");
        let frames = watch.int("SELECT frames FROM runs WHERE id = 1");
        assert_eq!(
            frames as u64, n,
            "{name}: the run still counts every frame stored"
        );
    }
}

#[test]
fn retention_in_seconds_keeps_the_last_minutes() {
    for store in stores("retention_in_seconds_keeps_the_last_minutes") {
        let (most, mut watch) = long_run(
            &store,
            Retention {
                retention_frames: None,
                retention_s: Some(600.0),
            },
        );
        let (name, n) = (store.name, frames(&store));
        // 600 s at 25 fps, plus a batch.
        assert!(
            most[0] <= 15_000 + 100,
            "{name}: frames rows reached {}",
            most[0]
        );
        let span = watch.float("SELECT MAX(pts) - MIN(pts) FROM frames");
        assert!((span - 600.0).abs() < 0.05, "{name}: kept {span} s");
        assert_eq!(watch.count("crossings"), n / VEHICLE_EVERY, "{name}");
    }
}

#[test]
fn without_retention_every_row_is_kept() {
    for store in stores("without_retention_every_row_is_kept") {
        let (_, mut watch) = long_run(&store, Retention::default().resolved(false));
        let n = frames(&store);
        assert_eq!(watch.count("frames"), n, "{}", store.name);
        assert_eq!(watch.count("objects"), 2 * n, "{}", store.name);
    }
    // A live input keeps 24 h by default: this 80-minute run keeps everything too.
    let live = Retention::default().resolved(true);
    assert_eq!(live.retention_s, Some(86_400.0));
    assert_eq!(
        Retention {
            retention_frames: None,
            retention_s: Some(0.0)
        }
        .resolved(true),
        Retention::default()
    );
}
