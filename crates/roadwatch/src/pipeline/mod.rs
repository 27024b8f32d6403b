//! The six steps of the paper per frame, composed: detection (steps 2, 3, 4 and 6), dissimilarity by
//! the genetic algorithm against the previous object level (step 4), matching (step 5), tracks and
//! counting lines.
//!
//! [`Pipeline`] owns every buffer and all state; [`Pipeline::process`] takes one frame and returns a
//! [`FrameReport`]. Nothing here reads files, prints or looks at the clock.
//!
//! Internally a frame goes through two stages: **detection** ([`Pipeline::detect`]: optional
//! reduction to the processing scale, then steps 2, 3, 4-segmentation and the background update of
//! step 6) and **association** ([`Pipeline::associate`]: GA dissimilarities, matching, tracks and
//! counting lines). Detection of frame `t + 1` depends on the background, which detection of frame
//! `t` updated, and on the boxes of the tracks that stand after the association of frame `t - 1`
//! (`background.stopped_margin`), not on the association of frame `t`; so
//! [`Pipeline::process_overlapped`] runs the two stages of consecutive frames on two threads, with
//! outputs identical to [`Pipeline::process`].
//!
//! **Processing scale** ([`InputConfig`]): frames much wider than the paper's (about 320-480 pixels)
//! are box-averaged by an integer factor `f` first ([`crate::resample`]), every stage runs at the
//! reduced size (so every pixel-valued parameter of detection, GA and tracking is in *processed*
//! pixels), and every output geometry is mapped back to *input* pixels: boxes and areas are scaled
//! by `f` and `f * f`, points `p` (centroids, counter reference points) go to `f * p + (f - 1) / 2`
//! (the centre of the block), displacements, shifts and path lengths are scaled by `f`. Counting
//! lines and their hysteresis are in input pixels. With `f = 1` (any frame up to 719 pixels wide
//! under the default) nothing is resampled or mapped.
//!
//! **Config**: [`PipelineConfig`] is what a `roadwatch.toml` file maps onto, one section per stage
//! (`[threshold]`, `[ga]`, `[cast_shadow]`, `[[counting.lines]]`, ...); every key not given keeps
//! its default, and unknown keys are errors.
//!
//! ```
//! use roadwatch::castshadow::CastDirection;
//! use roadwatch::pipeline::PipelineConfig;
//!
//! let config: PipelineConfig = toml::from_str(
//!     r#"
//!     [cast_shadow]
//!     direction = "down"
//!
//!     [[counting.lines]]
//!     name = "main"
//!     start = [0.0, 150.0]
//!     end = [320.0, 150.0]
//!     "#,
//! )?;
//! config.validate()?;
//! assert_eq!(config.detection.cast_shadow.direction, CastDirection::Down);
//! assert_eq!(config.counting.lines[0].directions, ["down", "up"]);
//! assert_eq!(config.ga, Default::default()); // not given: the defaults
//! assert!(toml::from_str::<PipelineConfig>("[ga]\npopulaton = 10").is_err()); // a typo
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod association;
mod config;
mod detection;
mod input;
mod unscale;

pub use config::PipelineConfig;
pub use detection::{DetectedFrame, ReplayedImage};
pub use input::{DEFAULT_AUTO_TARGET_WIDTH_PX, DEFAULT_SCALE, InputConfig, ProcessingScale};

use crate::config::ConfigError;
use crate::count::{CountTotal, Counter};
use crate::detect::Detector;
use crate::frame::{DiffImage, FrameError, FrameMeta, Mask, RgbFrame};
use crate::records::{FrameReport, TrackSummary};
use crate::track::Tracker;
use association::AssociationStage;
use detection::DetectionStage;
use serde::Serialize;
use thiserror::Error;
use unscale::Unscale;

/// A frame could not be processed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PipelineError {
    /// The frame buffer is unusable.
    #[error(transparent)]
    Frame(#[from] FrameError),
    /// The counting lines do not fit the frame.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// Running totals of the work done, for summaries and benchmarks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct PipelineStats {
    /// Frames processed.
    pub frames: u64,
    /// Objects detected over all frames.
    pub objects: u64,
    /// Object pairs scored by the genetic algorithm.
    pub pairs_scored: u64,
    /// Objective evaluations made by the genetic algorithm.
    pub ga_evaluations: u64,
    /// Matches made.
    pub matches: u64,
}

/// The whole per-frame pipeline with its state.
///
/// ```
/// use roadwatch::pipeline::{Pipeline, PipelineConfig};
/// use roadwatch::{FrameMeta, RgbFrame};
///
/// let mut pipeline = Pipeline::new(PipelineConfig::default())?;
/// let mut reports = Vec::new();
/// for i in 0..8u32 {
///     // A grey 48x48 road with a dark 8x8 vehicle moving right by 3 px per frame (absent from
///     // the first frame).
///     let mut frame = RgbFrame::from_raw(48, 48, vec![120; 48 * 48 * 3])?;
///     if i > 0 {
///         for y in 20..28 {
///             for x in 3 * i..3 * i + 8 {
///                 frame.put_pixel(x, y, [20, 20, 60]);
///             }
///         }
///     }
///     let meta = FrameMeta { index: i.into(), pts_seconds: f64::from(i) / 25.0 };
///     let report = pipeline.process(meta, &frame)?;
///     // The bootstrap replay holds the first frames (`background.bootstrap_frames`): their
///     // reports are placeholders, and the real ones come with the bootstrap's last frame.
///     assert!(report.held);
///     reports.extend(report.into_frames());
/// }
/// // The stream ended first: the held frames are detected against their median (the road).
/// reports.extend(pipeline.replay_held().into_iter().flat_map(|r| r.into_frames()));
/// for (i, r) in reports.iter().enumerate() {
///     assert_eq!(r.meta.index, i as u64);
///     assert_eq!(r.objects.len(), usize::from(i > 0));
/// }
/// assert_eq!(pipeline.stats().frames, 8);
/// assert!(pipeline.totals().is_empty()); // no counting line configured
/// let tracks = pipeline.finish(); // ends the tracks still alive
/// assert_eq!(tracks.len(), 1);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Pipeline {
    config: PipelineConfig,
    detection: DetectionStage,
    association: AssociationStage,
}

impl Pipeline {
    /// Validates the config, then builds the stages.
    pub fn new(config: PipelineConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let detector = Detector::new(config.detection.clone())?;
        let tracker = Tracker::new(config.tracking.clone())?;
        let counter = Counter::new(config.counting.clone())?;
        let detection =
            DetectionStage::new(config.input.clone(), config.counting.clone(), detector);
        let association = AssociationStage::new(&config, tracker, counter);
        Ok(Self {
            config,
            detection,
            association,
        })
    }

    /// The config in force.
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// The detection stages, for rendering their background, difference and mask (at the
    /// processed size, see [`scale`](Self::scale)).
    pub fn detector(&self) -> &Detector {
        &self.detection.detector
    }

    /// The processing scale factor of the last frame detected (1 before the first frame).
    pub fn scale(&self) -> u32 {
        self.detection.scale
    }

    /// Counts so far per line, lane and direction.
    pub fn totals(&self) -> Vec<CountTotal> {
        self.association.counter.totals()
    }

    /// Work done so far.
    pub fn stats(&self) -> PipelineStats {
        self.association.stats
    }

    /// Runs the six steps on one frame: [`detect`](Self::detect) then
    /// [`associate`](Self::associate).
    pub fn process(
        &mut self,
        meta: FrameMeta,
        frame: &RgbFrame,
    ) -> Result<FrameReport, PipelineError> {
        let detected = self.detect(meta, frame)?;
        Ok(self.associate(detected))
    }

    /// The detection stage of one frame: checks the counting lines against a new frame size,
    /// reduces the frame to the processing scale, detects the objects and updates the background.
    ///
    /// Every detected frame should then go through [`associate`](Self::associate), in frame order;
    /// detection may run ahead of association by one frame (that is what
    /// [`process_overlapped`](Self::process_overlapped) does).
    ///
    /// # Errors
    /// [`PipelineError::Config`] if the counting lines do not fit a new frame size;
    /// [`PipelineError::Frame`] for an unusable frame buffer or one smaller than the scale factor.
    pub fn detect(
        &mut self,
        meta: FrameMeta,
        frame: &RgbFrame,
    ) -> Result<DetectedFrame, PipelineError> {
        hand_stopped(&mut self.detection, &self.association);
        self.detection.detect(meta, frame)
    }

    /// The association stage of one detected frame: GA dissimilarities, matching, tracks and
    /// counting lines; the report is in input pixels.
    pub fn associate(&mut self, detected: DetectedFrame) -> FrameReport {
        self.association.associate(detected)
    }

    /// Detects `frame` while associating `pending` (the detection of the previous frame, if any)
    /// on another rayon task ([`rayon::join`]; on a one-thread pool they run one after the other).
    ///
    /// Returns the report of `pending` and the detection of `frame`, to pass as `pending` with
    /// the next frame (and finally to [`associate`](Self::associate)). The reports are identical
    /// to those of [`process`](Self::process) on the same frames.
    pub fn process_overlapped(
        &mut self,
        pending: Option<DetectedFrame>,
        meta: FrameMeta,
        frame: &RgbFrame,
    ) -> (Option<FrameReport>, Result<DetectedFrame, PipelineError>) {
        let Self {
            detection,
            association,
            ..
        } = self;
        hand_stopped(detection, association);
        let (detected, report) = match pending {
            Some(p) => {
                let (d, r) = rayon::join(
                    || detection.detect(meta, frame),
                    || association.associate(p),
                );
                (d, Some(r))
            }
            None => (detection.detect(meta, frame), None),
        };
        (report, detected)
    }

    /// With `background.bootstrap_mode = "replay"`, for a stream that ends while the bootstrap
    /// still holds frames (one shorter than `background.bootstrap_frames`): detects the held
    /// frames against their median and associates them, and returns the report the bootstrap's
    /// last frame would have carried (that of the last held frame, the earlier ones in its
    /// [`replayed`](FrameReport::replayed)). `None` when no frame is held. Call it after the last
    /// frame's report, before [`finish`](Self::finish), to store or count those frames;
    /// [`finish`](Self::finish) calls it otherwise (their crossings are then in the totals only).
    pub fn replay_held(&mut self) -> Option<FrameReport> {
        if !self.detection.holds_frames() {
            return None;
        }
        // The frames were checked when they came; a replay of them cannot fail on their size.
        let detected = self.detection.replay().ok().flatten()?;
        Some(self.association.associate(detected))
    }

    /// Keeps, for each frame the bootstrap replay detects again, the frame as detected (processed
    /// size, aligned to the background) and its final foreground mask, for
    /// [`take_replayed_images`](Self::take_replayed_images): for sinks that show or write every
    /// frame's pixels ([`mask`](Self::mask) is the last frame's only). Memory: the held frames
    /// once more, with a byte per processed pixel each, from the replay until taken.
    pub fn keep_replayed_images(&mut self) {
        self.detection.keep_images = true;
    }

    /// The images, masks and camera shifts of the frames the bootstrap replay detected again,
    /// in frame order (those of the report's [`replayed`](FrameReport::replayed) frames, then of
    /// its own frame), if [`keep_replayed_images`](Self::keep_replayed_images) was called; empty
    /// otherwise.
    pub fn take_replayed_images(&mut self) -> Vec<ReplayedImage> {
        std::mem::take(&mut self.detection.replayed_images)
    }

    /// The camera shift of the last frame detected (processed pixels, [`crate::register`]): its
    /// content had moved by `(dx, dy)` against the background, so a point `(x, y)` of the masks,
    /// objects and tracks, which are in the background's coordinates (those of the first frames,
    /// which the counting lines are drawn on), is at `(x + dx, y + dy)` in that frame
    /// ([`crate::register::to_frame_coordinates`] maps a mask).
    pub fn camera_shift(&self) -> (i32, i32) {
        self.detection.register.last_shift()
    }

    /// Ends every open track at the end of the stream and returns their summaries (with the
    /// tracks that ended in frames still held by the bootstrap replay, if
    /// [`replay_held`](Self::replay_held) was not called).
    pub fn finish(&mut self) -> Vec<TrackSummary> {
        let mut ended: Vec<TrackSummary> = self
            .replay_held()
            .into_iter()
            .flat_map(FrameReport::into_frames)
            .flat_map(|r| r.ended_tracks)
            .collect();
        let association = &mut self.association;
        let unscale = Unscale(self.detection.scale);
        ended.extend(
            association
                .tracker
                .finish()
                .into_iter()
                .map(|t| unscale.summary(t)),
        );
        association.counter.finish();
        ended
    }

    /// The current background as an RGB image (processed size).
    pub fn background_rgb(&self) -> Option<RgbFrame> {
        self.detection.detector.background().map(|b| b.to_rgb())
    }

    /// The final foreground mask of the last frame detected (processed size).
    pub fn mask(&self) -> Option<&Mask> {
        self.detection.detector.mask()
    }

    /// The difference image of the last frame detected (processed size).
    pub fn difference(&self) -> Option<&DiffImage> {
        self.detection.detector.difference()
    }
}

/// Hands the detector the boxes of the stopped tracks for the next detection: those after the
/// association of two frames before it, in both orders of the stages (`background.stopped_margin`).
fn hand_stopped(detection: &mut DetectionStage, association: &AssociationStage) {
    let n = detection.calls;
    detection.calls += 1;
    detection
        .detector
        .set_stopped(association.stopped_for(n).iter().copied());
}

#[cfg(test)]
mod tests;
