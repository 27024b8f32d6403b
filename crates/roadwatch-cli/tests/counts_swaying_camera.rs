//! Real footage from a camera that sways on its mast (issue 9, the brief's pole-mounted cameras):
//! `highway_bgslibrary.avi`, its hand counts at two lines (`counts/`), seen through a window of
//! 272 x 216 px that slides over the 320 x 240 frames and back (up to 48 px sideways and 24 px
//! down, a period of 600 frames, up to 0.25 px a frame), made with ffmpeg at test time. The
//! lines are drawn on the first frame, as a user draws them, whose window is at the origin, so
//! the hand counts hold unchanged.
//!
//! With the defaults both lines must be counted within one vehicle of the hand counts, with
//! event F1 of at least 0.9 at ±20 frames (the scorecard's tolerance). Measured 2026-12-21:
//! y110 29 of 28 (F1 0.947), y170 28 of 27 (F1 0.982); the registration that searched within
//! ±4 px of the first frame only counted 6 of 28 (F1 0.176) and 24 of 27 (F1 0.353).
//!
//! Needs `video/highway_bgslibrary.avi` and `counts/` of the shared data
//! (`roadwatch_testkit::shared_data`): skipped when they are absent, failed under `CI=true`;
//! skipped without ffmpeg (CI installs it).

use roadwatch::Crossing;
use roadwatch::count::{CountingConfig, CountingLine};
use roadwatch::eval::counts::CountTruth;
use roadwatch::pipeline::{Pipeline, PipelineConfig};
use roadwatch_io::source::{ENV_FFMPEG, open_source};
use roadwatch_testkit::shared_data;
use std::path::Path;
use std::process::Command;

/// Size of the sliding window, pixels.
const WINDOW: (u32, u32) = (272, 216);
/// The hand counts' tolerance, frames (as `../shared/tools/scorecard.sh`).
const TOLERANCE_FRAMES: u64 = 20;
/// Least event F1 per line.
const MIN_F1: f64 = 0.9;

/// A line across the window at height `y`, its lanes split at `split_x` as the hand counts'
/// lines of the full frame are (`counts/highway_bgslibrary.toml`).
fn line(name: &str, y: f32, split_x: f32) -> CountingLine {
    let end = (WINDOW.0 - 1) as f32;
    let text = format!(
        "name = \"{name}\"\nstart = [0.0, {y}]\nend = [{end}, {y}]\nlanes = [{}]\ndirections = [\"down\", \"up\"]\n",
        split_x / end
    );
    toml::from_str(&text).unwrap_or_else(|e| panic!("line {name}: {e}"))
}

fn crossings(input: &Path) -> Vec<Crossing> {
    let mut config = PipelineConfig::default();
    config.counting = CountingConfig {
        // The hand counts' splits: 0.4828 and 0.5831 of a line 319 px long.
        lines: vec![
            line("y170", 170.0, 0.4828 * 319.0),
            line("y110", 110.0, 0.5831 * 319.0),
        ],
        ..config.counting
    };
    config.validate().expect("valid config");
    let input = input.to_str().expect("utf-8 path");
    let mut source = open_source(input).unwrap_or_else(|e| panic!("{input}: {e}"));
    let mut pipeline = Pipeline::new(config).expect("pipeline");
    let mut out = Vec::new();
    while let Some(frame) = source
        .next_frame()
        .unwrap_or_else(|e| panic!("{input}: {e}"))
    {
        let report = pipeline
            .process(frame.meta, &frame.image)
            .unwrap_or_else(|e| panic!("{input}: frame {}: {e}", frame.meta.index));
        out.extend(report.into_frames().flat_map(|r| r.crossings));
    }
    if let Some(r) = pipeline.replay_held() {
        out.extend(r.into_frames().flat_map(|r| r.crossings));
    }
    pipeline.finish();
    out
}

#[test]
fn a_swaying_camera_counts_as_the_hand_counts() {
    let test = "a_swaying_camera_counts_as_the_hand_counts";
    let ffmpeg = std::env::var(ENV_FFMPEG).unwrap_or_else(|_| "ffmpeg".to_string());
    if Command::new(&ffmpeg).arg("-version").output().is_err() {
        eprintln!(
            "skipped: `{ffmpeg}` is not installed (the clip is made with ffmpeg; CI installs it)"
        );
        return;
    }
    let (Some(avi), Some(truth)) = (
        shared_data::require(test, "video/highway_bgslibrary.avi"),
        shared_data::require(test, "counts/highway_bgslibrary.truth.json"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let swaying = dir.path().join("swaying.mkv");
    let (w, h) = WINDOW;
    let (ax, ay) = ((320 - w) / 2, (240 - h) / 2);
    let filter = format!(
        "crop={w}:{h}:x='floor({ax}-{ax}*cos(2*PI*n/600))':y='floor({ay}-{ay}*cos(2*PI*n/600))'"
    );
    let out = Command::new(&ffmpeg)
        .args(["-nostdin", "-loglevel", "error", "-i"])
        .arg(&avi)
        .args(["-vf", &filter, "-c:v", "ffv1"])
        .arg(&swaying)
        .output()
        .expect("ffmpeg runs");
    assert!(
        out.status.success(),
        "ffmpeg: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&truth).expect("truth file");
    let truth: CountTruth = serde_json::from_str(&text).expect("truth json");
    let report = truth.evaluate(&crossings(&swaying), TOLERANCE_FRAMES);
    assert_eq!(report.lines.len(), 2, "{report:?}");
    let mut failures = Vec::new();
    for l in &report.lines {
        let s = &l.stats;
        eprintln!(
            "{}: {} counted of {}, event F1 {:.3}",
            l.line, s.counted, s.true_count, s.f1
        );
        if s.counted.abs_diff(s.true_count) > 1 || s.f1 < MIN_F1 {
            failures.push(format!(
                "{}: {} counted of {}, F1 {:.3}",
                l.line, s.counted, s.true_count, s.f1
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
