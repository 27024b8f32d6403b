//! The writer's re-send: a batch whose `COMMIT` reached the server but whose reply was lost is
//! sent again on the next try; it must store each row once (the idempotent inserts).

use super::writer::PgWriter;
use super::{PgConfig, PgReader};
use crate::sink::{FrameView, RunInfo, Sink};
use roadwatch::object::BBox;
use roadwatch::records::{Crossing, FrameReport, ObjectRecord};

fn report(index: u64) -> FrameReport {
    let mut r = FrameReport::default();
    r.meta.index = index;
    r.meta.pts_seconds = index as f64 / 25.0;
    r.objects.push(ObjectRecord {
        index: 0,
        track_id: 1,
        bbox: BBox {
            x: 1,
            y: 2,
            width: 3,
            height: 4,
        },
        centroid: (2.5, 4.0),
        area_px: 12,
        mean_rgb: [1.0, 2.0, 3.0],
    });
    if index == 3 {
        r.crossings.push(Crossing {
            track_id: 1,
            line: "main".into(),
            lane: 0,
            direction: "down".into(),
            frame: 3,
            pts_seconds: 0.12,
        });
    }
    r
}

#[test]
fn a_batch_sent_again_after_its_commit_stores_each_row_once() {
    let Some(server) = roadwatch_testkit::pg_server::require("a_batch_sent_again_after_its_commit")
    else {
        return;
    };
    let url = server.create_db("resend");
    let mut store = PgWriter::create_with_config(
        &url,
        PgConfig {
            batch_frames: 1000,
            ..PgConfig::default()
        },
    )
    .unwrap();
    store
        .begin(&RunInfo {
            input: "x.mp4".into(),
            config_json: "{}".into(),
            version: "t".into(),
            started_at: "2026-12-16T00:00:00Z".into(),
            width: 8,
            height: 8,
            fps: Some(25.0),
            lines: Vec::new(),
        })
        .unwrap();
    for i in 0..5 {
        store.frame(&FrameView::of(&report(i))).unwrap();
    }
    store.commit_batch().unwrap();
    let mut reader = PgReader::open(&url).unwrap();
    let id = store.current_run_id().unwrap();
    let once = reader.run_rows(id).unwrap();
    assert_eq!(
        once.len(),
        5 + 5 + 1,
        "frames, objects, the crossing: {once:?}"
    );
    // The same batch again, as the retry after a lost reply sends it.
    store.resend_for_test((0..5).map(report).collect());
    store.commit_batch().unwrap();
    assert_eq!(reader.run_rows(id).unwrap(), once);
    let frames: i64 = reader
        .client()
        .query_one("SELECT frames FROM runs WHERE id = $1", &[&id])
        .unwrap()
        .get(0);
    assert_eq!(frames, 5);
}

/// A vehicle driving from zone `north` to zone `south` (10 frames).
fn zone_report(i: u64) -> FrameReport {
    let mut r = FrameReport::default();
    r.meta.index = i;
    r.meta.pts_seconds = i as f64 / 25.0;
    r.objects.push(ObjectRecord {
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
    r
}

/// Writes the zone run (measures, zones, two gaps of which one is given open then closed,
/// retention of 4 frames, batches of 3) to database `name`; with `resend`, every transaction is
/// sent twice. Returns the run's rows (`run_rows`, then `measure_rows`).
fn zone_run(
    server: &roadwatch_testkit::pg_server::PgServer,
    name: &str,
    resend: bool,
) -> Vec<String> {
    use crate::source::StreamGap;
    use crate::store::Retention;
    use roadwatch::measures::{MeasureContext, MeasuresConfig};
    use roadwatch::zones::{ZoneConfig, ZoneContext};
    let url = server.create_db(name);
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
    let mut store = PgWriter::create_with_config(
        &url,
        PgConfig {
            batch_frames: 3,
            ..PgConfig::default()
        },
    )
    .unwrap()
    .with_measures(m)
    .with_zones(Some(z))
    .with_retention(Retention {
        retention_frames: Some(4),
        retention_s: None,
    });
    if resend {
        store.resend_every_transaction();
    }
    store
        .begin(&RunInfo {
            input: "x.mp4".into(),
            config_json: "{}".into(),
            version: "t".into(),
            started_at: "2026-12-16T00:00:00Z".into(),
            width: 100,
            height: 100,
            fps: Some(25.0),
            lines: Vec::new(),
        })
        .unwrap();
    let gap = |start_frame: u64, closed: bool| StreamGap {
        start_utc: "2026-12-16T00:00:01Z".into(),
        end_utc: closed.then(|| "2026-12-16T00:00:02Z".into()),
        start_frame,
        frames_missing: None,
        reason: "the stream ended".into(),
        attempts: 2,
        duration_s: 1.0,
    };
    for i in 0..10 {
        store.frame(&FrameView::of(&zone_report(i))).unwrap();
        match i {
            2 => store.gap(&gap(3, true)).unwrap(),
            6 => store.gap(&gap(7, false)).unwrap(),
            7 => store.gap(&gap(7, true)).unwrap(),
            _ => {}
        }
    }
    store
        .finish(&crate::sink::RunEnd {
            status: crate::sink::RunStatus::Complete,
            ended_at: "2026-12-16T00:00:09Z".into(),
            frames: 10,
            skipped_frames: 0,
            remaining_tracks: vec![],
            error: None,
        })
        .unwrap();
    let mut reader = PgReader::open(&url).unwrap();
    let id = reader.runs().unwrap()[0].id;
    let mut rows = reader.run_rows(id).unwrap();
    rows.extend(reader.measure_rows(id).unwrap());
    rows
}

#[test]
fn every_transaction_sent_twice_stores_each_row_once() {
    let Some(server) =
        roadwatch_testkit::pg_server::require("every_transaction_sent_twice_stores_each_row_once")
    else {
        return;
    };
    let once = zone_run(&server, "once", false);
    let count = |prefix: &str| once.iter().filter(|r| r.starts_with(prefix)).count();
    // Retention kept the last 4 frames; both gaps, the visits and the movement.
    assert_eq!(count("frames: "), 4, "{once:?}");
    assert_eq!(count("objects: "), 4, "{once:?}");
    assert_eq!(count("gaps: "), 2, "{once:?}");
    assert_eq!(count("zone_visits: "), 2, "{once:?}");
    assert_eq!(count("od_movements: "), 1, "{once:?}");
    assert_eq!(count("zone_intervals: "), 2, "{once:?}");
    assert_eq!(zone_run(&server, "twice", true), once);
}
