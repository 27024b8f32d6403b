//! A synthetic stream of vehicles shared by the long-run store tests (`memory_bounded`,
//! `store_failed_batch`): one vehicle every two seconds at 25 fps, each driving down through a
//! counting line and two zones.
#![allow(dead_code)]

use roadwatch::count::{CountingLine, default_directions};
use roadwatch::measures::{MeasureContext, MeasuresConfig};
use roadwatch::records::{Crossing, FrameReport, ObjectRecord, SizeClass, TrackSummary};
use roadwatch::zones::{ZoneConfig, ZoneContext};
use roadwatch::{BBox, FrameMeta};
use roadwatch_io::sink::RunInfo;

pub const FPS: f64 = 25.0;
/// Frames between vehicles (two seconds).
pub const EVERY: u64 = 50;
/// Frames a vehicle is in view.
pub const LIFE: u64 = 40;

pub fn line() -> CountingLine {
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
pub fn report(i: u64) -> FrameReport {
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

pub fn measure_context() -> MeasureContext {
    MeasureContext {
        calibration: None,
        lines: vec![line()],
        config: MeasuresConfig::default(),
        frame_size: (320, 240),
    }
}

/// Two zones every vehicle drives through: `top` (its boxes' bottoms at y 39 to 99) and
/// `bottom` (y 150 to 230), so each vehicle makes two visits and one trip.
pub fn zone_context() -> ZoneContext {
    let band = |name: &str, y0: f64, y1: f64| ZoneConfig {
        name: name.into(),
        points: vec![[50.0, y0], [200.0, y0], [200.0, y1], [50.0, y1]],
    };
    ZoneContext::new(
        &[band("top", 30.0, 100.0), band("bottom", 150.0, 230.0)],
        measure_context(),
    )
    .unwrap()
}

pub fn run_info() -> RunInfo {
    RunInfo {
        input: "synthetic".into(),
        config_json: "{}".into(),
        version: "t".into(),
        started_at: "2026-01-01T00:00:00Z".into(),
        width: 320,
        height: 240,
        fps: Some(FPS),
        lines: vec![line()],
    }
}
