//! The same counts from every way of reading CDnet highway (issue 3): the JPEG frames, the H.264
//! MP4s in both profiles (decoded natively, no ffmpeg needed) and an MPEG-4 part 2 AVI made with
//! ffmpeg at test time, all with `configs/highway.toml` (one counting line at y = 150).
//!
//! True count, established by hand from row 150 of the input frames stacked over time and from
//! the CDnet ground-truth masks (frames 470 on): 27 vehicles pass the line in the 1700 frames, all
//! towards the camera ("down"), first one at frame 136, last at 1668 (1-based file numbers). Two
//! of them can be seen only inside a blob holding another vehicle for their whole passage: the
//! car passing at file 272 beside the one at 251 (one blob with it from the top of the view on),
//! and the car passing at file 1668, one blob with the two cars before it in the other lane from
//! the top of the view until it is past the line. A counter working on blobs cannot tell them
//! apart, so the counts here may miss those two and nothing else. (A 28th car reaches the line in
//! the very last frame and has not passed it when the sequence ends.)
//!
//! Needs `cdnet/highway` and `video/` of the shared data (`roadwatch_testkit::shared_data`):
//! skipped when they are absent, failed under `CI=true`.

#[path = "support/input_run.rs"]
mod input_run;

use input_run::{each_report, ffmpeg, make_with_ffmpeg};
use roadwatch::count::CountTotal;
use roadwatch::pipeline::PipelineConfig;
use roadwatch_testkit::shared_data;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Vehicles that pass the line at y = 150 (see the module docs).
const TRUE_DOWN: u64 = 27;
/// Of those, vehicles never seen apart from another one while they pass.
const HIDDEN_IN_MERGES: u64 = 2;
/// Frames in the sequence.
const FRAMES: u64 = 1700;

/// The CDnet highway frames, or `None` (skipped, see `shared_data::require`).
fn highway(test: &str) -> Option<PathBuf> {
    shared_data::require(test, "cdnet/highway")
}

fn config() -> PipelineConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/highway.toml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let config: PipelineConfig =
        toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    config.validate().expect("valid config");
    config
}

/// The totals and the (frame, direction) of every crossing of one whole input.
#[derive(Debug, Clone, PartialEq)]
struct Run {
    totals: Vec<CountTotal>,
    crossings: Vec<(u64, String)>,
    frames: u64,
}

fn run(input: &Path) -> Run {
    let mut crossings = Vec::new();
    let (frames, pipeline) = each_report(input, config(), |r| {
        crossings.extend(r.crossings.into_iter().map(|c| (c.frame, c.direction)));
    });
    Run {
        totals: pipeline.totals(),
        crossings,
        frames,
    }
}

/// The JPEG run, shared by the tests of this file (each has checked with [`highway`] that the
/// frames are there).
fn jpeg() -> &'static Run {
    static RUN: OnceLock<Run> = OnceLock::new();
    RUN.get_or_init(|| run(&shared_data::root().join("cdnet/highway")))
}

fn count(run: &Run, direction: &str) -> u64 {
    run.totals
        .iter()
        .filter(|t| t.direction == direction)
        .map(|t| t.count)
        .sum()
}

/// Checks one run against the truth, then against the JPEG run: identical per-line, lane and
/// direction totals.
fn check_same_as_jpeg(name: &str, other: &Run) {
    let jpeg = jpeg();
    for (label, r) in [("jpeg", jpeg), (name, other)] {
        assert_eq!(r.frames, FRAMES, "{label}");
        let (down, up) = (count(r, "down"), count(r, "up"));
        assert_eq!(up, 0, "{label}: nothing drives away from the camera: {r:?}");
        assert!(
            down <= TRUE_DOWN && down + HIDDEN_IN_MERGES >= TRUE_DOWN,
            "{label}: {down} down, {TRUE_DOWN} vehicles passed: {r:?}"
        );
    }
    assert_eq!(
        jpeg.totals, other.totals,
        "jpeg {:?}\n{name} {:?}",
        jpeg.crossings, other.crossings
    );
}

#[test]
#[cfg(feature = "h264")]
fn jpeg_frames_and_both_mp4_profiles_count_the_same() {
    let test = "jpeg_frames_and_both_mp4_profiles_count_the_same";
    let (Some(_), Some(high_mp4), Some(baseline_mp4)) = (
        highway(test),
        shared_data::require(test, "video/highway_high.mp4"),
        shared_data::require(test, "video/highway_baseline.mp4"),
    ) else {
        return;
    };
    let (high, baseline) = std::thread::scope(|s| {
        let jpeg = s.spawn(jpeg);
        let high = s.spawn(|| run(&high_mp4));
        let baseline = run(&baseline_mp4);
        jpeg.join().expect("jpeg run");
        (high.join().expect("high run"), baseline)
    });
    check_same_as_jpeg("highway_high.mp4", &high);
    check_same_as_jpeg("highway_baseline.mp4", &baseline);
}

#[test]
fn mpeg4_avi_made_with_ffmpeg_counts_the_same() {
    let Some(ffmpeg) = ffmpeg("the AVI is made and read with ffmpeg") else {
        return;
    };
    let Some(highway) = highway("mpeg4_avi_made_with_ffmpeg_counts_the_same") else {
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let avi = dir.path().join("highway.avi");
    let pattern = highway.join("input/in%06d.jpg");
    make_with_ffmpeg(&ffmpeg, |c| {
        c.args(["-framerate", "30", "-i"])
            .arg(&pattern)
            .args(["-c:v", "mpeg4", "-q:v", "2"])
            .arg(&avi)
    });
    let avi_run = std::thread::scope(|s| {
        let jpeg = s.spawn(jpeg);
        let avi_run = run(&avi);
        jpeg.join().expect("jpeg run");
        avi_run
    });
    check_same_as_jpeg("highway.avi", &avi_run);
}
