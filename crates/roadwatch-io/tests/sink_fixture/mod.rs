//! A small hand-made run shared by the sink tests: four processed frames, one skipped frame, six
//! crossings at chosen times on two lines, and tracks ended during and open at the end.
#![allow(dead_code)]

use roadwatch::count::CountingLine;
use roadwatch::frame::FrameMeta;
use roadwatch::object::BBox;
use roadwatch::records::{
    Crossing, FrameReport, MatchRecord, ObjectRecord, SizeClass, TrackSummary, Transform,
};
use roadwatch_io::sink::{FrameView, RunEnd, RunInfo, RunStatus, Sink, SinkError};

pub fn run_info(input: &str) -> RunInfo {
    RunInfo {
        input: input.into(),
        config_json: "{\"threshold\":{\"fixed\":30}}".into(),
        version: "roadwatch-test 0.1.0".into(),
        started_at: "2026-12-13T06:00:00Z".into(),
        width: 320,
        height: 240,
        fps: Some(25.0),
        lines: vec![
            CountingLine {
                name: "north".into(),
                start: [0.0, 100.0],
                end: [320.0, 100.0],
                lanes: vec![0.5],
                directions: ["down".into(), "up".into()],
            },
            CountingLine {
                name: "south, exit".into(),
                start: [0.0, 200.0],
                end: [320.0, 180.5],
                lanes: vec![],
                directions: ["in".into(), "out \"x\"".into()],
            },
        ],
    }
}

pub fn object(index: u32, track_id: u64, x: u32, y: u32) -> ObjectRecord {
    ObjectRecord {
        index,
        track_id,
        bbox: BBox {
            x,
            y,
            width: 20,
            height: 10,
        },
        centroid: (x as f32 + 9.5, y as f32 + 4.5),
        area_px: 150 + index,
        mean_rgb: [10.0, 20.5, 30.25],
    }
}

pub fn crossing(
    track_id: u64,
    line: &str,
    lane: u32,
    direction: &str,
    frame: u64,
    pts: f64,
) -> Crossing {
    Crossing {
        track_id,
        line: line.into(),
        lane,
        direction: direction.into(),
        frame,
        pts_seconds: pts,
    }
}

pub fn track(
    id: u64,
    first: u64,
    last: u64,
    confirmed: bool,
    size_class: SizeClass,
) -> TrackSummary {
    TrackSummary {
        id,
        first_frame: first,
        last_frame: last,
        first_pts: first as f64 / 25.0,
        last_pts: last as f64 / 25.0,
        observations: (last - first + 1) as u32,
        path_length_px: 12.5 * (last - first) as f32,
        mean_area_px: 151.5,
        size_class,
        confirmed,
    }
}

/// The six crossings, in stream order.
pub fn crossings() -> Vec<Crossing> {
    vec![
        crossing(1, "north", 0, "down", 250, 10.0),
        crossing(2, "north", 0, "down", 1250, 50.0),
        crossing(3, "north", 1, "up", 1250, 59.99),
        crossing(4, "north", 0, "down", 1500, 60.0),
        crossing(6, "north", 1, "up", 3137, 125.5),
        crossing(5, "south, exit", 0, "in", 3250, 130.0),
    ]
}

/// Reports for frames 250, 1250, 1500, 3137 and 3250 (frame 3000 is skipped between them).
pub fn reports() -> Vec<FrameReport> {
    let c = crossings();
    let meta = |index: u64| FrameMeta {
        index,
        pts_seconds: index as f64 / 25.0,
    };
    vec![
        FrameReport {
            meta: meta(250),
            threshold: 31.5,
            objects: vec![object(0, 1, 5, 90), object(1, 2, 150, 40)],
            matches: vec![],
            crossings: vec![c[0].clone()],
            ended_tracks: vec![],
            held: false,
            replayed: Vec::new(),
        },
        FrameReport {
            meta: meta(1250),
            threshold: 29.0,
            objects: vec![object(0, 2, 150, 95), object(1, 3, 200, 105)],
            matches: vec![MatchRecord {
                object_index: 0,
                previous_frame: 250,
                previous_index: 1,
                track_id: 2,
                dissimilarity: 0.125,
                transform: Transform {
                    kx: 1.25,
                    ky: 0.75,
                    dx: -2.0,
                    dy: 3.5,
                },
                displacement: (0.0, 55.0),
            }],
            crossings: vec![c[1].clone(), c[2].clone()],
            ended_tracks: vec![track(1, 200, 260, true, SizeClass::Medium)],
            held: false,
            replayed: Vec::new(),
        },
        FrameReport {
            meta: meta(1500),
            threshold: 30.0,
            objects: vec![object(0, 4, 10, 101)],
            matches: vec![],
            crossings: vec![c[3].clone()],
            ended_tracks: vec![
                track(2, 250, 1260, true, SizeClass::Large),
                track(3, 1240, 1255, false, SizeClass::Small),
            ],
            held: false,
            replayed: Vec::new(),
        },
        FrameReport {
            meta: meta(3137),
            threshold: 33.0,
            objects: vec![],
            matches: vec![],
            crossings: vec![c[4].clone()],
            ended_tracks: vec![track(4, 1490, 1510, true, SizeClass::Medium)],
            held: false,
            replayed: Vec::new(),
        },
        FrameReport {
            meta: meta(3250),
            threshold: 28.0,
            objects: vec![
                object(0, 5, 40, 190),
                object(1, 6, 60, 20),
                object(2, 7, 300, 230),
            ],
            matches: vec![],
            crossings: vec![c[5].clone()],
            ended_tracks: vec![],
            held: false,
            replayed: Vec::new(),
        },
    ]
}

/// Tracks still open at the end.
pub fn remaining_tracks() -> Vec<TrackSummary> {
    vec![
        track(5, 3200, 3250, true, SizeClass::Medium),
        track(6, 3100, 3250, true, SizeClass::Small),
        track(7, 3250, 3250, false, SizeClass::Small),
    ]
}

pub fn run_end(status: RunStatus) -> RunEnd {
    RunEnd {
        status,
        ended_at: "2026-12-13T06:05:00Z".into(),
        frames: 5,
        skipped_frames: 1,
        remaining_tracks: remaining_tracks(),
        error: match status {
            RunStatus::Complete => None,
            RunStatus::Incomplete => Some("decoder gave up".into()),
        },
    }
}

/// Feeds the whole fixture run into a sink.
pub fn write_run(sink: &mut dyn Sink, input: &str, status: RunStatus) -> Result<(), SinkError> {
    sink.begin(&run_info(input))?;
    let reports = reports();
    for r in &reports[..3] {
        sink.frame(&FrameView::of(r))?;
    }
    sink.skipped_frame(3000, "corrupt NAL unit, frame dropped")?;
    for r in &reports[3..] {
        sink.frame(&FrameView::of(r))?;
    }
    sink.finish(&run_end(status))
}

/// Expected crossings per 60 s interval, ordered by interval, line, lane, direction (worked out
/// by hand from `crossings()`).
pub const PER_MINUTE: [(f64, &str, u32, &str, u64); 5] = [
    (0.0, "north", 0, "down", 2),
    (0.0, "north", 1, "up", 1),
    (60.0, "north", 0, "down", 1),
    (120.0, "north", 1, "up", 1),
    (120.0, "south, exit", 0, "in", 1),
];

/// Expected totals per line, lane, direction.
pub const TOTALS: [(&str, u32, &str, u64); 3] = [
    ("north", 0, "down", 3),
    ("north", 1, "up", 2),
    ("south, exit", 0, "in", 1),
];
