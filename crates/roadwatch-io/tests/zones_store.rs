//! The zones' outputs: a vehicle driving from one zone to another lands in the tables
//! `zone_visits`, `od_movements` and `zone_intervals` of both stores (SQLite and PostgreSQL,
//! `store_backends`), and in `od.csv` and `zone_visits.csv`; without zones those files are not
//! written.

mod store_backends;

use roadwatch::measures::{MeasureContext, MeasuresConfig};
use roadwatch::records::{FrameReport, ObjectRecord};
use roadwatch::zones::{ZoneConfig, ZoneContext};
use roadwatch::{BBox, FrameMeta};
use roadwatch_io::sink::{FrameView, MeasuresSink, RunEnd, RunInfo, RunStatus, Sink};
use roadwatch_io::store::Retention;

fn ctx() -> (MeasureContext, ZoneContext) {
    let m = MeasureContext {
        calibration: None,
        lines: vec![],
        config: MeasuresConfig {
            interval_s: 60.0,
            ..MeasuresConfig::default()
        },
        frame_size: (100, 100),
    };
    let zone = |name: &str, y0: f64, y1: f64| ZoneConfig {
        name: name.into(),
        points: vec![[10.0, y0], [90.0, y0], [90.0, y1], [10.0, y1]],
    };
    let z = ZoneContext::new(
        &[zone("north", 10.0, 40.0), zone("south", 60.0, 90.0)],
        m.clone(),
    )
    .unwrap();
    (m, z)
}

fn run(sink: &mut dyn Sink) {
    sink.begin(&RunInfo {
        input: "x".into(),
        config_json: "{}".into(),
        version: "t".into(),
        started_at: "2026-01-01T00:00:00Z".into(),
        width: 100,
        height: 100,
        fps: Some(25.0),
        lines: vec![],
    })
    .unwrap();
    // A 10 x 10 box driving down 8 px a frame: its reference point is at y = 19.5 + 8 i.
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
        sink.frame(&FrameView::of(&report)).unwrap();
    }
    sink.finish(&RunEnd {
        status: RunStatus::Complete,
        ended_at: "y".into(),
        frames: 10,
        skipped_frames: 0,
        remaining_tracks: vec![],
        error: None,
    })
    .unwrap();
}

#[test]
fn a_movement_lands_in_the_zone_tables() {
    for store in store_backends::stores("a_movement_lands_in_the_zone_tables") {
        let name = store.name;
        let (m, z) = ctx();
        let mut writer = store.writer(Some(m), Some(z), Retention::default());
        run(&mut writer);
        drop(writer);
        let mut watch = store.watch();
        let od = watch.rows(
            "SELECT origin, destination, class, CAST(SUM(count) AS BIGINT) FROM od_movements
             WHERE run_id = 1 GROUP BY 1, 2, 3",
        );
        assert_eq!(od, ["north south unclassified 1"], "{name}");
        // North (10..40): y = 19.5 + 8 i inside at i = 0..2, left between 35.5 and 43.5 (at 40,
        // 4.5 / 8 of frame 2 to 3).
        let visits = watch.rows(
            "SELECT zone, enter_frame, leave_frame FROM zone_visits ORDER BY enter_s LIMIT 1",
        );
        assert_eq!(visits, ["north 0 2"], "{name}");
        let leave_s =
            watch.float("SELECT leave_s FROM zone_visits WHERE zone = 'north' ORDER BY enter_s");
        assert!(
            (leave_s - (2.0 + 4.5 / 8.0) / 25.0).abs() < 1e-9,
            "{name}: {leave_s}"
        );
        let rows = watch.int(
            "SELECT COUNT(*) FROM zone_intervals WHERE run_id = 1 AND queue_max = 1
             AND queue_max_m IS NULL",
        );
        assert_eq!(
            rows, 2,
            "{name}: one interval per zone, one vehicle, no metres uncalibrated"
        );
    }
}

#[test]
fn the_csv_files_are_written_with_zones_only() {
    let (m, z) = ctx();
    let with = tempfile::tempdir().unwrap();
    run(&mut MeasuresSink::new(with.path(), m.clone()).with_zones(Some(z)));
    let od = std::fs::read_to_string(with.path().join("od.csv")).unwrap();
    assert_eq!(
        od,
        "start_s,end_s,origin,destination,class,count\n0,60,north,south,unclassified,1\n"
    );
    let visits = std::fs::read_to_string(with.path().join("zone_visits.csv")).unwrap();
    let lines: Vec<&str> = visits.lines().collect();
    assert_eq!(
        lines[0],
        "track_id,zone,enter_frame,leave_frame,enter_s,leave_s,dwell_s"
    );
    assert_eq!(lines.len(), 3);
    assert!(lines[1].starts_with("1,north,0,2,0.000,"), "{}", lines[1]);
    let without = tempfile::tempdir().unwrap();
    run(&mut MeasuresSink::new(without.path(), m).with_zones(None));
    assert!(!without.path().join("od.csv").exists());
    assert!(!without.path().join("zone_visits.csv").exists());
    let json = std::fs::read_to_string(without.path().join("measures.json")).unwrap();
    assert!(
        !json.contains("\"zones\""),
        "measures.json unchanged without zones"
    );
}
