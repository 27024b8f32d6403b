//! The end-of-run summary printed on stdout.

use crate::exit::Exit;
use roadwatch::count::CountTotal;
use roadwatch::pipeline::PipelineStats;
use roadwatch::records::{FrameReport, TrackSummary};
use std::path::{Path, PathBuf};

/// What a run did, for the closing summary.
#[derive(Debug, Clone, Default)]
pub struct RunSummary {
    pub input: String,
    pub out: PathBuf,
    pub db: PathBuf,
    pub frames: u64,
    pub skipped: u64,
    /// Frames the decoder repaired by error concealment (processed, some pixels estimated).
    pub concealed: u64,
    pub objects: u64,
    pub tracks: u64,
    pub confirmed_tracks: u64,
    pub crossings: u64,
    pub totals: Vec<CountTotal>,
    pub stats: PipelineStats,
    pub processing_seconds: f64,
    pub wall_seconds: f64,
    pub interrupted: bool,
    /// What the detection found from the scene (the cast-shadow side with `direction = "auto"`).
    pub detected: Vec<String>,
}

impl RunSummary {
    pub fn new(input: &str, out: &Path, db: &Path) -> Self {
        Self {
            input: input.to_string(),
            out: out.to_path_buf(),
            db: db.to_path_buf(),
            ..Default::default()
        }
    }

    pub fn add_frame(&mut self, report: &FrameReport) {
        self.frames += 1;
        self.objects += report.objects.len() as u64;
        self.crossings += report.crossings.len() as u64;
        self.add_tracks(&report.ended_tracks);
    }

    pub fn add_tracks(&mut self, tracks: &[TrackSummary]) {
        self.tracks += tracks.len() as u64;
        self.confirmed_tracks += tracks.iter().filter(|t| t.confirmed).count() as u64;
    }

    pub fn exit(&self) -> Exit {
        if self.interrupted {
            Exit::Interrupted
        } else if self.skipped > 0 {
            Exit::SkippedFrames
        } else {
            Exit::Success
        }
    }
}

/// Prints the run summary on stdout; fails if stdout is closed.
pub fn print_summary(s: &RunSummary) -> std::io::Result<()> {
    let fps = if s.processing_seconds > 0.0 {
        s.frames as f64 / s.processing_seconds
    } else {
        0.0
    };
    let wall_fps = if s.wall_seconds > 0.0 {
        s.frames as f64 / s.wall_seconds
    } else {
        0.0
    };
    outln!("input            {}", s.input);
    let concealed = if s.concealed > 0 {
        format!(" ({} concealed)", s.concealed)
    } else {
        String::new()
    };
    outln!(
        "frames           {} processed{concealed}, {} skipped{}",
        s.frames,
        s.skipped,
        if s.interrupted { " (interrupted)" } else { "" }
    );
    outln!("objects          {}", s.objects);
    outln!(
        "tracks           {} ({} confirmed)",
        s.tracks,
        s.confirmed_tracks
    );
    outln!("crossings        {}", s.crossings);
    outln!(
        "speed            {fps:.0} fps pipeline, {wall_fps:.0} fps end to end (decoding and storage included)"
    );
    for d in &s.detected {
        outln!("detected         {d}");
    }
    outln!("database         {}", s.db.display());
    outln!("outputs          {}", s.out.display());
    if !s.totals.is_empty() {
        outln!();
        outln!(
            "{:<16} {:>4}  {:<10} {:>6}",
            "line",
            "lane",
            "direction",
            "count"
        );
        for t in &s.totals {
            outln!(
                "{:<16} {:>4}  {:<10} {:>6}",
                t.line,
                t.lane,
                t.direction,
                t.count
            );
        }
    }
    Ok(())
}
