//! Sinks: where the pipeline's per-frame reports go.
//!
//! A [`Sink`] receives one [`RunInfo`] at the start of a run, then one [`FrameView`] per
//! processed frame (its [`FrameReport`](roadwatch::records::FrameReport), plus the images the sink asked for with
//! [`Sink::needs`]; or a [`Sink::skipped_frame`] call for a frame that could not be decoded), the
//! final background model ([`Sink::final_background`]), and one [`RunEnd`] at the end. Every
//! output of `roadwatch run` is a sink:
//!
//! - [`SqliteWriter`]: the default output, one SQLite file that can hold several runs, written in
//!   batched transactions so that a killed run leaves a valid database (see [`crate::store`];
//!   read it back with [`SqliteReader`](crate::store::SqliteReader)).
//! - [`CsvJsonSink`]: CSV, JSON and MOTChallenge files in an output folder (see [`export`]).
//! - [`MaskPngSink`] and [`BackgroundPngSink`]: the foreground masks and the final background as
//!   PNG files (see [`images`]).
//! - `AnnotatedSink` (feature `render`): the annotated video as an MP4 or a PNG sequence.
//! - [`MultiSink`]: fans every call out to several sinks.
//!
//! A new output (a PostgreSQL store, a live HTTP page) implements [`Sink`] the same way: a store
//! reads [`FrameView::report`], a page showing pixels declares [`FrameNeeds`].
//!
//! Time in every sink is the frame index and the stream's presentation time, never the wall
//! clock; the only wall-clock values stored are the `started_at` / `ended_at` strings the caller
//! hands in.

use roadwatch::RgbFrame;
use roadwatch::config::ConfigError;
use roadwatch::count::CountingLine;
use roadwatch::records::TrackSummary;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use thiserror::Error;

#[cfg(feature = "render")]
pub mod annotated;
pub mod export;
pub mod images;
pub mod live;
pub mod measures;
mod view;
pub mod zones;

#[cfg(feature = "render")]
pub use annotated::AnnotatedSink;
pub use export::{CsvJsonSink, ExportConfig, LiveSummary};
pub use images::{BackgroundPngSink, MaskPngSink};
pub use live::{LiveSink, LiveState};
pub use measures::MeasuresSink;
pub use view::{FrameNeeds, FrameView};

pub use crate::store::{SqliteConfig, SqliteWriter};

/// What a sink learns about a run before its first frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The input as given by the user (a path or URL).
    pub input: String,
    /// The full pipeline configuration, serialised as JSON.
    pub config_json: String,
    /// Version of the program that made the run (e.g. `roadwatch 0.1.0`).
    pub version: String,
    /// Wall-clock start of the run, RFC 3339 UTC (given by the caller).
    pub started_at: String,
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// Nominal frame rate of the input, if known.
    pub fps: Option<f64>,
    /// Counting lines in use.
    pub lines: Vec<CountingLine>,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    /// The whole input was processed.
    Complete,
    /// The run stopped early (error, interruption), or is still running / was killed.
    Incomplete,
}

impl RunStatus {
    /// Lower-case name, as stored: `complete` or `incomplete`.
    pub fn as_str(&self) -> &'static str {
        match self {
            RunStatus::Complete => "complete",
            RunStatus::Incomplete => "incomplete",
        }
    }

    /// Parses the stored name; `None` for anything else.
    pub fn parse(s: &str) -> Option<RunStatus> {
        match s {
            "complete" => Some(RunStatus::Complete),
            "incomplete" => Some(RunStatus::Incomplete),
            _ => None,
        }
    }
}

/// What a sink learns at the end of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunEnd {
    /// Whether the whole input was processed.
    pub status: RunStatus,
    /// Wall-clock end of the run, RFC 3339 UTC (given by the caller).
    pub ended_at: String,
    /// Number of frames processed (reports delivered).
    pub frames: u64,
    /// Number of frames skipped (undecodable).
    pub skipped_frames: u64,
    /// Tracks still open at the end of the stream.
    pub remaining_tracks: Vec<TrackSummary>,
    /// Why the run stopped early, if it did.
    pub error: Option<String>,
}

/// A sink could not store or write something. Every variant names the file concerned.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SinkError {
    /// SQLite failed on the store at `path`.
    #[error("SQLite store {}: {source}", path.display())]
    Sqlite {
        /// The database file.
        path: PathBuf,
        /// What SQLite said.
        #[source]
        source: rusqlite::Error,
    },
    /// PostgreSQL failed on the store at `url` (shown without its password).
    #[cfg(feature = "postgres")]
    #[error("PostgreSQL store {url}: {source}")]
    Postgres {
        /// The database URL, password hidden.
        url: String,
        /// What the client or server said.
        #[source]
        source: postgres::Error,
    },
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Serialising JSON failed.
    #[error("{}: cannot write JSON: {source}", path.display())]
    Json {
        /// The file being written.
        path: PathBuf,
        /// The serialiser's error.
        #[source]
        source: serde_json::Error,
    },
    /// The file holds a roadwatch store of another schema version, or something that is not one.
    #[error("{}: {message}", path.display())]
    Schema {
        /// The database file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A sink method was called out of order (e.g. `frame` before `begin`), or with an unusable
    /// argument.
    #[error("{}: {message}", path.display())]
    Usage {
        /// The sink's file or folder.
        path: PathBuf,
        /// What was wrong with the call.
        message: String,
    },
    /// The output folder is locked by another run (see [`export`]).
    #[error(
        "output folder {} is in use by another roadwatch run ({holder}); wait for it to end or use another --out",
        path.display()
    )]
    InUse {
        /// The folder.
        path: PathBuf,
        /// Who holds the lock, as its lock file says.
        holder: String,
    },
    /// The sink's configuration is invalid.
    #[error("{}: {source}", path.display())]
    Config {
        /// The sink's file or folder.
        path: PathBuf,
        /// The invalid setting.
        #[source]
        source: ConfigError,
    },
    /// An image file (mask, background) could not be encoded or written.
    #[error("cannot write {}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// The encoder's error.
        #[source]
        source: image::ImageError,
    },
    /// Annotating or writing the annotated video failed.
    #[cfg(feature = "render")]
    #[error(transparent)]
    Render(#[from] crate::render::RenderError),
}

/// Receives a run's reports. Calls come in the order `begin`, then any mix of `frame` and
/// `skipped_frame` in stream order, then at most one `final_background`, then `finish`. After
/// `finish`, a sink may accept a new `begin` (the [`SqliteWriter`] does: several runs in one
/// file).
pub trait Sink {
    /// What the sink needs in each [`FrameView`] besides the report; asked once, before `begin`.
    /// The default is the report only.
    fn needs(&self) -> FrameNeeds {
        FrameNeeds::NONE
    }
    /// Starts a run.
    fn begin(&mut self, run: &RunInfo) -> Result<(), SinkError>;
    /// Stores one processed frame.
    fn frame(&mut self, frame: &FrameView<'_>) -> Result<(), SinkError>;
    /// Records a frame that could not be processed, with the reason.
    fn skipped_frame(&mut self, index: u64, reason: &str) -> Result<(), SinkError>;
    /// The background model at the end of the stream (RGB, processed size), before `finish`.
    /// The default ignores it.
    fn final_background(&mut self, _background: &RgbFrame) -> Result<(), SinkError> {
        Ok(())
    }
    /// Records a gap of a live stream ([`StreamGap`](crate::source::StreamGap)): called when
    /// the gap closes, in stream order with the frames, and before `finish` for a gap still open
    /// when the run stops. The default ignores it.
    fn gap(&mut self, _gap: &crate::source::StreamGap) -> Result<(), SinkError> {
        Ok(())
    }
    /// Ends the run, flushing everything.
    fn finish(&mut self, end: &RunEnd) -> Result<(), SinkError>;
}

impl<S: Sink + ?Sized> Sink for Box<S> {
    fn needs(&self) -> FrameNeeds {
        (**self).needs()
    }
    fn begin(&mut self, run: &RunInfo) -> Result<(), SinkError> {
        (**self).begin(run)
    }
    fn frame(&mut self, frame: &FrameView<'_>) -> Result<(), SinkError> {
        (**self).frame(frame)
    }
    fn final_background(&mut self, background: &RgbFrame) -> Result<(), SinkError> {
        (**self).final_background(background)
    }
    fn skipped_frame(&mut self, index: u64, reason: &str) -> Result<(), SinkError> {
        (**self).skipped_frame(index, reason)
    }
    fn gap(&mut self, gap: &crate::source::StreamGap) -> Result<(), SinkError> {
        (**self).gap(gap)
    }
    fn finish(&mut self, end: &RunEnd) -> Result<(), SinkError> {
        (**self).finish(end)
    }
}

/// Fans every call out to several sinks, in order.
///
/// Every sink receives every call even when an earlier one fails (so that one broken output does
/// not stop the others from flushing at `finish`); the first error is returned.
#[derive(Default)]
pub struct MultiSink(pub Vec<Box<dyn Sink>>);

impl MultiSink {
    /// An empty fan-out.
    pub fn new() -> Self {
        MultiSink(Vec::new())
    }

    /// Adds a sink.
    pub fn push(&mut self, sink: Box<dyn Sink>) {
        self.0.push(sink);
    }

    /// Number of sinks.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether there are no sinks.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    fn each(
        &mut self,
        mut f: impl FnMut(&mut dyn Sink) -> Result<(), SinkError>,
    ) -> Result<(), SinkError> {
        let mut first = None;
        for sink in &mut self.0 {
            if let Err(e) = f(sink.as_mut()) {
                first.get_or_insert(e);
            }
        }
        first.map_or(Ok(()), Err)
    }
}

impl std::fmt::Debug for MultiSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MultiSink")
            .field("sinks", &self.0.len())
            .finish()
    }
}

impl Sink for MultiSink {
    /// What any of the sinks needs.
    fn needs(&self) -> FrameNeeds {
        self.0
            .iter()
            .fold(FrameNeeds::NONE, |n, s| n.union(s.needs()))
    }
    fn begin(&mut self, run: &RunInfo) -> Result<(), SinkError> {
        self.each(|s| s.begin(run))
    }
    fn frame(&mut self, frame: &FrameView<'_>) -> Result<(), SinkError> {
        self.each(|s| s.frame(frame))
    }
    fn final_background(&mut self, background: &RgbFrame) -> Result<(), SinkError> {
        self.each(|s| s.final_background(background))
    }
    fn skipped_frame(&mut self, index: u64, reason: &str) -> Result<(), SinkError> {
        self.each(|s| s.skipped_frame(index, reason))
    }
    fn gap(&mut self, gap: &crate::source::StreamGap) -> Result<(), SinkError> {
        self.each(|s| s.gap(gap))
    }
    /// Ends the run in every sink, in order. A sink that fails to finish makes the run
    /// incomplete for the sinks after it: they receive `status: incomplete` and, unless the run
    /// already had one, that failure as `error` (so a store placed last records it).
    fn finish(&mut self, end: &RunEnd) -> Result<(), SinkError> {
        let mut end = end.clone();
        let mut first = None;
        for sink in &mut self.0 {
            if let Err(e) = sink.finish(&end) {
                end.status = RunStatus::Incomplete;
                end.error.get_or_insert_with(|| error_chain(&e));
                first.get_or_insert(e);
            }
        }
        first.map_or(Ok(()), Err)
    }
}

/// The error's message followed by those of its sources that it does not already include.
pub(crate) fn error_chain(e: &dyn std::error::Error) -> String {
    let mut message = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let text = s.to_string();
        if !message.contains(&text) {
            message = format!("{message}: {text}");
        }
        source = s.source();
    }
    message
}

/// Number of the interval of length `seconds` that holds `pts`: `floor(pts / seconds)`; the
/// interval starts at `bucket * seconds` (the same arithmetic as the SQLite views).
pub(crate) fn interval_bucket(pts: f64, seconds: f64) -> i64 {
    (pts / seconds).floor() as i64
}

#[cfg(test)]
mod tests {
    use super::*;
    use roadwatch::records::FrameReport;
    use std::cell::RefCell;
    use std::rc::Rc;

    struct Recorder {
        log: Rc<RefCell<Vec<String>>>,
        name: &'static str,
        fail_frames: bool,
    }

    impl Sink for Recorder {
        fn begin(&mut self, run: &RunInfo) -> Result<(), SinkError> {
            self.log
                .borrow_mut()
                .push(format!("{} begin {}", self.name, run.input));
            Ok(())
        }
        fn frame(&mut self, frame: &FrameView<'_>) -> Result<(), SinkError> {
            self.log
                .borrow_mut()
                .push(format!("{} frame {}", self.name, frame.report.meta.index));
            if self.fail_frames {
                return Err(SinkError::Usage {
                    path: PathBuf::from(self.name),
                    message: "broken".into(),
                });
            }
            Ok(())
        }
        fn skipped_frame(&mut self, index: u64, reason: &str) -> Result<(), SinkError> {
            self.log
                .borrow_mut()
                .push(format!("{} skip {index} {reason}", self.name));
            Ok(())
        }
        fn finish(&mut self, end: &RunEnd) -> Result<(), SinkError> {
            self.log
                .borrow_mut()
                .push(format!("{} finish {}", self.name, end.status.as_str()));
            Ok(())
        }
    }

    fn info() -> RunInfo {
        RunInfo {
            input: "in.mp4".into(),
            config_json: "{}".into(),
            version: "t".into(),
            started_at: "2026-01-01T00:00:00Z".into(),
            width: 4,
            height: 3,
            fps: None,
            lines: vec![],
        }
    }

    #[test]
    fn multi_sink_calls_every_sink_and_returns_first_error() {
        let log = Rc::new(RefCell::new(Vec::new()));
        let mut multi = MultiSink::new();
        multi.push(Box::new(Recorder {
            log: log.clone(),
            name: "a",
            fail_frames: true,
        }));
        multi.push(Box::new(Recorder {
            log: log.clone(),
            name: "b",
            fail_frames: false,
        }));
        assert_eq!(multi.len(), 2);
        multi.begin(&info()).unwrap();
        let mut report = FrameReport::default();
        report.meta.index = 7;
        let err = multi.frame(&FrameView::of(&report)).unwrap_err();
        assert!(err.to_string().starts_with("a: broken"), "{err}");
        multi.skipped_frame(8, "bad").unwrap();
        multi
            .finish(&RunEnd {
                status: RunStatus::Incomplete,
                ended_at: "x".into(),
                frames: 1,
                skipped_frames: 1,
                remaining_tracks: vec![],
                error: None,
            })
            .unwrap();
        assert_eq!(
            *log.borrow(),
            [
                "a begin in.mp4",
                "b begin in.mp4",
                "a frame 7",
                "b frame 7",
                "a skip 8 bad",
                "b skip 8 bad",
                "a finish incomplete",
                "b finish incomplete"
            ]
        );
    }

    #[test]
    fn run_status_names_round_trip() {
        for s in [RunStatus::Complete, RunStatus::Incomplete] {
            assert_eq!(RunStatus::parse(s.as_str()), Some(s));
        }
        assert_eq!(RunStatus::parse("done"), None);
        assert_eq!(
            serde_json::to_string(&RunStatus::Incomplete).unwrap(),
            "\"incomplete\""
        );
    }

    #[test]
    fn interval_bucket_floors() {
        assert_eq!(interval_bucket(0.0, 60.0), 0);
        assert_eq!(interval_bucket(59.999, 60.0), 0);
        assert_eq!(interval_bucket(60.0, 60.0), 1);
        assert_eq!(interval_bucket(125.0, 60.0), 2);
        assert_eq!(interval_bucket(-1.0, 60.0), -1);
        assert_eq!(interval_bucket(7.5, 2.5), 3);
    }
}
