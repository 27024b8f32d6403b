//! What the tests that run a real input through the library's pipeline share: the input's frames
//! through [`Pipeline::process`], and clips made with ffmpeg at test time.

use roadwatch::pipeline::{Pipeline, PipelineConfig};
use roadwatch::records::FrameReport;
use roadwatch_io::source::{ENV_FFMPEG, open_source};
use std::path::Path;
use std::process::Command;

/// Runs every frame of `input` through a pipeline with `config`, then the frames a bootstrap
/// still holds at the end, calling `each` with every frame's report in order; returns the
/// frames the input had and the finished pipeline (its totals).
pub fn each_report(
    input: &Path,
    config: PipelineConfig,
    mut each: impl FnMut(FrameReport),
) -> (u64, Pipeline) {
    let input = input.to_str().expect("utf-8 path");
    let mut source = open_source(input).unwrap_or_else(|e| panic!("{input}: {e}"));
    let mut pipeline = Pipeline::new(config).expect("pipeline");
    let mut frames = 0;
    while let Some(frame) = source
        .next_frame()
        .unwrap_or_else(|e| panic!("{input}: {e}"))
    {
        let report = pipeline
            .process(frame.meta, &frame.image)
            .unwrap_or_else(|e| panic!("{input}: frame {}: {e}", frame.meta.index));
        report.into_frames().for_each(&mut each);
        frames += 1;
    }
    if let Some(report) = pipeline.replay_held() {
        report.into_frames().for_each(&mut each);
    }
    pipeline.finish();
    (frames, pipeline)
}

/// The ffmpeg program (`$ROADWATCH_FFMPEG` or `ffmpeg`), or `None` with a message saying the
/// test is skipped and `why` it needs ffmpeg (CI installs it).
pub fn ffmpeg(why: &str) -> Option<String> {
    let ffmpeg = std::env::var(ENV_FFMPEG).unwrap_or_else(|_| "ffmpeg".to_string());
    if Command::new(&ffmpeg).arg("-version").output().is_ok() {
        Some(ffmpeg)
    } else {
        eprintln!("skipped: `{ffmpeg}` is not installed ({why}; CI installs it)");
        None
    }
}

/// Runs `ffmpeg` quietly with the arguments `args` adds (its input and output among them) and
/// checks that it succeeded.
pub fn make_with_ffmpeg(ffmpeg: &str, args: impl FnOnce(&mut Command) -> &mut Command) {
    let mut command = Command::new(ffmpeg);
    command.args(["-nostdin", "-loglevel", "error"]);
    let out = args(&mut command).output().expect("ffmpeg runs");
    assert!(
        out.status.success(),
        "ffmpeg: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}
