//! The detection stage of the pipeline: resampling to the processing scale, then the detector
//! (steps 2, 3, 4-segmentation and 6); its result per frame is a [`DetectedFrame`].

use super::{InputConfig, PipelineError};
use crate::background::{Background, BootstrapMode};
use crate::bootstrap::MedianBootstrap;
use crate::count::CountingConfig;
use crate::detect::Detector;
use crate::frame::{FrameMeta, RgbFrame, check_size};
use crate::object::DetectedObject;
use crate::register::Registration;
use crate::resample::{downscale_box, downscaled_size};
use crate::threshold::ThresholdMethod;

/// The detection stage's result for one frame, ready for
/// [`Pipeline::associate`](super::Pipeline::associate): objects in processed pixels, with the
/// scale needed to map them back.
#[derive(Debug)]
pub struct DetectedFrame {
    pub(super) meta: FrameMeta,
    pub(super) threshold: f32,
    pub(super) objects: Vec<DetectedObject>,
    pub(super) scale: u32,
    /// Size of the processed frame, pixels.
    pub(super) size: (u32, u32),
    /// Held by the bootstrap replay: reported without objects, not seen by the tracker.
    pub(super) held: bool,
    /// The held frames before this one, detected again against the bootstrap's median, to be
    /// associated before it ([`BootstrapMode::Replay`]).
    pub(super) replayed: Vec<DetectedFrame>,
}

impl DetectedFrame {
    /// The frame's index and time.
    pub fn meta(&self) -> FrameMeta {
        self.meta
    }

    /// The threshold applied to the smoothed difference.
    pub fn threshold(&self) -> f32 {
        self.threshold
    }

    /// The objects found, in processed pixels.
    pub fn objects(&self) -> &[DetectedObject] {
        &self.objects
    }

    /// The processing scale factor the frame was reduced by (1 = not reduced).
    pub fn scale(&self) -> u32 {
        self.scale
    }
}

/// Detection stage: resampling to the processing scale, then the detector.
pub(super) struct DetectionStage {
    pub(super) input: InputConfig,
    pub(super) counting: CountingConfig,
    pub(super) detector: Detector,
    /// The reduced frame, when the factor is above 1.
    pub(super) reduced: Option<RgbFrame>,
    /// The factor of the last frame detected (1 before the first frame).
    pub(super) scale: u32,
    /// The input size the counting lines and the factor were last checked for.
    pub(super) checked_size: Option<(u32, u32)>,
    /// Camera-shake registration of each frame to the background.
    pub(super) register: Registration,
    /// With [`BootstrapMode::Replay`], the frames held so far (processed size, aligned to the
    /// first one); `None` once replayed, or without a replay.
    pub(super) held: Option<Vec<(FrameMeta, RgbFrame)>>,
    /// The first held frame as a background, which the others are aligned to.
    anchor: Option<Background>,
}

impl DetectionStage {
    /// A stage that has seen no frame yet.
    pub(super) fn new(input: InputConfig, counting: CountingConfig, detector: Detector) -> Self {
        Self {
            input,
            counting,
            detector,
            reduced: None,
            scale: 1,
            checked_size: None,
            register: Registration::default(),
            held: None,
            anchor: None,
        }
        .with_replay()
    }

    /// Holds the first frames when the config asks for a replay of the bootstrap.
    fn with_replay(mut self) -> Self {
        let b = &self.detector.config().background;
        if b.bootstrap_mode == BootstrapMode::Replay && b.bootstrap_frames > 1 {
            self.held = Some(Vec::with_capacity(b.bootstrap_frames as usize));
        }
        self
    }

    /// Checks a new frame size, reduces the frame and runs the detector
    /// ([`super::Pipeline::detect`]).
    pub(super) fn detect(
        &mut self,
        meta: FrameMeta,
        frame: &RgbFrame,
    ) -> Result<DetectedFrame, PipelineError> {
        if self.checked_size != Some(frame.size()) {
            self.counting
                .validate_in_frame(frame.width(), frame.height())?;
            let f = self.input.scale.factor_for(frame.width());
            let (w, h) = downscaled_size(frame.width(), frame.height(), f);
            if f > 1 {
                check_size(w, h)?;
                self.reduced = Some(RgbFrame::new(w, h));
            } else {
                self.reduced = None;
            }
            self.scale = f;
            self.checked_size = Some(frame.size());
        }
        let image = match self.reduced.as_mut() {
            Some(buf) => {
                downscale_box(frame, self.scale, buf)?;
                &*buf
            }
            None => frame,
        };
        let r = self.detector.config().background.register_px;
        if let Some(held) = self.held.as_mut() {
            if held.first().is_some_and(|(_, f)| f.size() != image.size()) {
                // A new frame size: the held frames cannot be replayed against its background.
                held.clear();
                self.anchor = None;
            }
            let anchor = self
                .anchor
                .get_or_insert_with(|| Background::from_frame(image));
            held.push((meta, self.register.align(image, Some(anchor), r).clone()));
            let n = self.detector.config().background.bootstrap_frames as usize;
            let full = held.len() >= n;
            let size = image.size();
            let replayed = if full { self.replay()? } else { None };
            // `None` only while frames are still to come.
            return Ok(replayed.unwrap_or_else(|| {
                let cfg = &self.detector.config().threshold;
                DetectedFrame {
                    meta,
                    threshold: match cfg.method {
                        ThresholdMethod::Fixed => cfg.fixed_value,
                        ThresholdMethod::Otsu => cfg.floor,
                    },
                    objects: Vec::new(),
                    scale: self.scale,
                    size,
                    held: true,
                    replayed: Vec::new(),
                }
            }));
        }
        let image = self.register.align(image, self.detector.background(), r);
        detect_one(&mut self.detector, meta, image, self.scale)
    }

    /// Ends the hold: the detector starts from the median of the held frames and detects each
    /// again, in order; the last one's result carries the others. `None` if nothing is held.
    pub(super) fn replay(&mut self) -> Result<Option<DetectedFrame>, PipelineError> {
        let held = self.held.take().unwrap_or_default();
        self.anchor = None;
        let Some((_, first)) = held.first() else {
            return Ok(None);
        };
        let mut bootstrap = MedianBootstrap::new(held.len() as u32, first.size());
        for (_, f) in &held {
            bootstrap.push(f)?;
        }
        let mut bg = Background::from_frame(first);
        bootstrap.median_into(bg.as_raw_mut())?;
        drop(bootstrap);
        self.detector.start_from(bg);
        let r = self.detector.config().background.register_px;
        let mut detected = Vec::with_capacity(held.len());
        for (meta, f) in &held {
            let image = self.register.align(f, self.detector.background(), r);
            detected.push(detect_one(&mut self.detector, *meta, image, self.scale)?);
        }
        Ok(detected.pop().map(|mut last| {
            last.replayed = detected;
            last
        }))
    }

    /// Whether frames are held for a replay that has not happened (a stream shorter than the
    /// bootstrap).
    pub(super) fn holds_frames(&self) -> bool {
        self.held.as_ref().is_some_and(|h| !h.is_empty())
    }
}

/// Detects one processed (and aligned) frame.
fn detect_one(
    detector: &mut Detector,
    meta: FrameMeta,
    image: &RgbFrame,
    scale: u32,
) -> Result<DetectedFrame, PipelineError> {
    let size = image.size();
    let d = detector.detect(image)?;
    Ok(DetectedFrame {
        meta,
        threshold: d.threshold,
        objects: d.objects,
        scale,
        size,
        held: false,
        replayed: Vec::new(),
    })
}
