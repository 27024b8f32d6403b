//! The traffic-measure tables of the SQLite store: a vehicle crossing a line is stored in
//! `vehicles`, `spot_speeds` and `intervals` (without calibration: counted, no speed).

use roadwatch::count::{CountingLine, default_directions};
use roadwatch::measures::{MeasureContext, MeasuresConfig};
use roadwatch::records::{Crossing, FrameReport, ObjectRecord};
use roadwatch::{BBox, FrameMeta};
use roadwatch_io::sink::{FrameView, RunEnd, RunInfo, RunStatus, Sink, SqliteWriter};

#[test]
fn a_counted_vehicle_lands_in_the_measure_tables() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("m.db");
    let line = CountingLine {
        name: "main".into(),
        start: [0.0, 50.0],
        end: [100.0, 50.0],
        lanes: vec![],
        directions: default_directions(),
    };
    let ctx = MeasureContext {
        calibration: None,
        lines: vec![line.clone()],
        config: MeasuresConfig::default(),
        frame_size: (100, 100),
    };
    let mut store = SqliteWriter::create(&db).unwrap().with_measures(ctx);
    store
        .begin(&RunInfo {
            input: "x".into(),
            config_json: "{}".into(),
            version: "t".into(),
            started_at: "2026-01-01T00:00:00Z".into(),
            width: 100,
            height: 100,
            fps: Some(25.0),
            lines: vec![line],
        })
        .unwrap();
    for i in 0..10u64 {
        let mut report = FrameReport {
            meta: FrameMeta {
                index: i,
                pts_seconds: i as f64 / 25.0,
            },
            ..FrameReport::default()
        };
        report.objects.push(ObjectRecord {
            index: 0,
            track_id: 1,
            bbox: BBox {
                x: 40,
                y: 10 + 8 * i as u32,
                width: 10,
                height: 10,
            },
            centroid: (44.5, 14.5 + 8.0 * i as f32),
            area_px: 100,
            mean_rgb: [0.0; 3],
        });
        if i == 5 {
            report.crossings.push(Crossing {
                track_id: 1,
                line: "main".into(),
                lane: 0,
                direction: "down".into(),
                frame: i,
                pts_seconds: i as f64 / 25.0,
            });
        }
        store.frame(&FrameView::of(&report)).unwrap();
    }
    store
        .finish(&RunEnd {
            status: RunStatus::Complete,
            ended_at: "y".into(),
            frames: 10,
            skipped_frames: 0,
            remaining_tracks: vec![],
            error: None,
        })
        .unwrap();
    drop(store);
    let conn = rusqlite::Connection::open(&db).unwrap();
    let (n, speed): (i64, Option<f64>) = conn
        .query_row(
            "SELECT COUNT(*), MAX(mean_speed_kmh) FROM vehicles WHERE run_id = 1",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap();
    assert_eq!(
        (n, speed),
        (1, None),
        "counted, no speed without calibration"
    );
    let time: f64 = conn
        .query_row("SELECT time_s FROM vehicle_crossings", [], |r| r.get(0))
        .unwrap();
    // The bottom edge (y + h - 0.5 = 19.5 + 8 i) passes y = 50 between frames 3 (43.5) and 4
    // (51.5), 6.5 / 8 of the way.
    assert!((time - (3.0 + 6.5 / 8.0) / 25.0).abs() < 1e-9, "{time}");
    let volume: i64 = conn
        .query_row(
            "SELECT volume FROM intervals WHERE lane = 0 AND direction = 'down'",
            [],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(volume, 1);
}
