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
