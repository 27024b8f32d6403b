//! Real footage from a camera that moves on its mast (issue 9, the brief's pole-mounted
//! cameras): `highway_bgslibrary.avi`, its hand counts at two lines (`counts/`), seen through a
//! window smaller than its 320 x 240 frames that moves, made with ffmpeg's `crop` at test time.
//! The lines are drawn on the first frame, as a user draws them, whose window is at the origin,
//! so the hand counts hold unchanged.
//!
//! - Swaying: a 272 x 216 window slides over the frames and back (up to 48 px sideways and 24 px
//!   down, a period of 600 frames, up to 0.25 px a frame). Measured 2026-12-21: y110 29 of 28
//!   (F1 0.947), y170 28 of 27 (F1 0.982); the registration that searched within ±4 px of the
//!   first frame only counted 6 of 28 (F1 0.176) and 24 of 27 (F1 0.353).
//! - Knocked: a 308 x 232 window jumps by (12, 8) px at frame 800 and stays. Measured
//!   2026-12-21: y110 28 of 28 (F1 0.964), y170 26 of 27 (F1 0.981), as the unmoved clip;
//!   without the search over the jump radius (`register::JUMP_PX`) 16 of 28 (F1 0.500) and 13 of
//!   27 (F1 0.400).
//!
//! With the defaults both lines must be counted within one vehicle of the hand counts, with
//! event F1 of at least 0.9 at ±20 frames (the scorecard's tolerance).
//!
//! Needs `video/highway_bgslibrary.avi` and `counts/` of the shared data
//! (`roadwatch_testkit::shared_data`): skipped when they are absent, failed under `CI=true`;
//! skipped without ffmpeg (CI installs it).

#[path = "support/input_run.rs"]
mod input_run;

use input_run::{each_report, ffmpeg, make_with_ffmpeg};
use roadwatch::Crossing;
use roadwatch::count::{CountingConfig, CountingLine};
use roadwatch::eval::counts::CountTruth;
use roadwatch::pipeline::PipelineConfig;
use roadwatch_testkit::shared_data;
use std::path::Path;

/// Size of the swaying window, pixels.
const SWAYING: (u32, u32) = (272, 216);
/// Size of the knocked window, pixels.
const KNOCKED: (u32, u32) = (308, 232);
/// The hand counts' tolerance, frames (as `../shared/tools/scorecard.sh`).
const TOLERANCE_FRAMES: u64 = 20;
/// Least event F1 per line.
const MIN_F1: f64 = 0.9;

/// A line across the window at height `y`, its lanes split at `split_x` as the hand counts'
/// lines of the full frame are (`counts/highway_bgslibrary.toml`).
fn line(name: &str, y: f32, split_x: f32, width: u32) -> CountingLine {
    let end = (width - 1) as f32;
    let text = format!(
        "name = \"{name}\"\nstart = [0.0, {y}]\nend = [{end}, {y}]\nlanes = [{}]\ndirections = [\"down\", \"up\"]\n",
        split_x / end
    );
    toml::from_str(&text).unwrap_or_else(|e| panic!("line {name}: {e}"))
}

fn crossings(input: &Path, width: u32) -> Vec<Crossing> {
    let mut config = PipelineConfig::default();
    config.counting = CountingConfig {
        // The hand counts' splits: 0.4828 and 0.5831 of a line 319 px long.
        lines: vec![
            line("y170", 170.0, 0.4828 * 319.0, width),
            line("y110", 110.0, 0.5831 * 319.0, width),
        ],
        ..config.counting
    };
    config.validate().expect("valid config");
    let mut out = Vec::new();
    each_report(input, config, |r| out.extend(r.crossings));
    out
}

#[test]
fn a_swaying_camera_counts_as_the_hand_counts() {
    let (w, h) = SWAYING;
    let (ax, ay) = ((320 - w) / 2, (240 - h) / 2);
    check(
        "a_swaying_camera_counts_as_the_hand_counts",
        SWAYING,
        &format!(
            "crop={w}:{h}:x='floor({ax}-{ax}*cos(2*PI*n/600))':y='floor({ay}-{ay}*cos(2*PI*n/600))'"
        ),
    );
}

#[test]
fn a_knocked_camera_counts_as_the_hand_counts() {
    let (w, h) = KNOCKED;
    check(
        "a_knocked_camera_counts_as_the_hand_counts",
        KNOCKED,
        &format!("crop={w}:{h}:x='if(gte(n,800),12,0)':y='if(gte(n,800),8,0)'"),
    );
}

/// Makes the clip through `filter` (a window of `size`), runs it and checks both lines against
/// the hand counts.
fn check(test: &str, size: (u32, u32), filter: &str) {
    let Some(ffmpeg) = ffmpeg("the clip is made with ffmpeg") else {
        return;
    };
    let (Some(avi), Some(truth)) = (
        shared_data::require(test, "video/highway_bgslibrary.avi"),
        shared_data::require(test, "counts/highway_bgslibrary.truth.json"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let moved = dir.path().join("moved.mkv");
    make_with_ffmpeg(&ffmpeg, |c| {
        c.arg("-i")
            .arg(&avi)
            .args(["-vf", filter, "-c:v", "ffv1"])
            .arg(&moved)
    });
    let text = std::fs::read_to_string(&truth).expect("truth file");
    let truth: CountTruth = serde_json::from_str(&text).expect("truth json");
    let report = truth.evaluate(&crossings(&moved, size.0), TOLERANCE_FRAMES);
    assert_eq!(report.lines.len(), 2, "{report:?}");
    let mut failures = Vec::new();
    for l in &report.lines {
        let s = &l.stats;
        eprintln!(
            "{test}: {}: {} counted of {}, event F1 {:.3}",
            l.line, s.counted, s.true_count, s.f1
        );
        if s.counted.abs_diff(s.true_count) > 1 || s.f1 < MIN_F1 {
            failures.push(format!(
                "{}: {} counted of {}, F1 {:.3}",
                l.line, s.counted, s.true_count, s.f1
            ));
        }
    }
    assert!(failures.is_empty(), "{test}: {failures:?}");
}
