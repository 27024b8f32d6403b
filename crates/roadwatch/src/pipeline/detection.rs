//! The detection stage of the pipeline: resampling to the processing scale, then the detector
//! (steps 2, 3, 4-segmentation and 6); its result per frame is a [`DetectedFrame`].

use super::{InputConfig, PipelineError};
use crate::background::{Background, BootstrapMode};
use crate::bootstrap::{MedianBootstrap, samples_within_budget};
use crate::count::CountingConfig;
use crate::detect::Detector;
use crate::frame::{FrameMeta, Mask, RgbFrame, check_size};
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
    /// The frames this result carries, in order: the replayed ones, then itself.
    fn into_frames(mut self) -> Vec<DetectedFrame> {
        let mut out = std::mem::take(&mut self.replayed);
        out.push(self);
        out
    }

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

    /// Whether the bootstrap replay holds the frame: it has no objects yet, and its detection
    /// comes with the replay, in the [`replayed`](Self::replayed) frames of a later result.
    pub fn is_held(&self) -> bool {
        self.held
    }

    /// The held frames detected again against the bootstrap's median, in order, that this result
    /// carries before its own frame (empty but for the frame that ends the hold).
    pub fn replayed(&self) -> &[DetectedFrame] {
        &self.replayed
    }
}

/// A frame the bootstrap replay detected again, as
/// [`Pipeline::take_replayed_images`](super::Pipeline::take_replayed_images) gives it (processed
/// size).
#[derive(Debug, Clone)]
pub struct ReplayedImage {
    /// The frame, aligned to the background.
    pub image: RgbFrame,
    /// Its final foreground mask.
    pub mask: Mask,
    /// How far the frame's content had moved against the background (held, then replayed; see
    /// [`Pipeline::camera_shift`](super::Pipeline::camera_shift)).
    pub camera_shift: (i32, i32),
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
    /// With [`BootstrapMode::Replay`], the frames held so far; `None` once replayed, or without
    /// a replay.
    pub(super) held: Option<Held>,
    /// The first held frame as a background, which the others are aligned to.
    anchor: Option<Background>,
    /// Whether the replay keeps the image and final mask of each replayed frame
    /// ([`super::Pipeline::keep_replayed_images`]).
    pub(super) keep_images: bool,
    /// The images and masks of the frames replayed last, in frame order, when kept.
    pub(super) replayed_images: Vec<ReplayedImage>,
    /// Calls of [`DetectionStage::detect`] so far.
    pub(super) calls: u64,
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
            keep_images: false,
            replayed_images: Vec::new(),
            calls: 0,
        }
        .with_replay()
    }

    /// Holds the first frames when the config asks for a replay of the bootstrap.
    fn with_replay(mut self) -> Self {
        let b = &self.detector.config().background;
        if b.bootstrap_mode == BootstrapMode::Replay && b.bootstrap_frames > 1 {
            self.held = Some(Held::default());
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
        let mut earlier = Vec::new();
        if self.checked_size != Some(frame.size()) {
            self.counting
                .validate_in_frame(frame.width(), frame.height())?;
            let f = self.input.scale.factor_for(frame.width());
            let (w, h) = downscaled_size(frame.width(), frame.height(), f);
            let held_size = self.held.as_ref().and_then(|h| h.frames.as_ref());
            if held_size.is_some_and(|b| b.size() != (w, h)) {
                // A new frame size while frames are held: they are replayed against their own
                // median first (their reports come with this frame's), and the hold starts
                // again at the new size.
                earlier = self
                    .replay()?
                    .map(DetectedFrame::into_frames)
                    .unwrap_or_default();
                self.held = Some(Held::default());
            }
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
            let n = self.detector.config().background.bootstrap_frames;
            let frames = held.frames.get_or_insert_with(|| {
                MedianBootstrap::new(samples_within_budget(n, image.size()), image.size())
            });
            let anchor = self
                .anchor
                .get_or_insert_with(|| Background::from_frame(image));
            frames.push(self.register.align(image, Some(anchor), r))?;
            held.metas.push(meta);
            held.shifts.push(self.register.last_shift());
            let full = frames.is_full();
            let size = image.size();
            let replayed = if full { self.replay()? } else { None };
            // `None` only while frames are still to come.
            let mut detected = replayed.unwrap_or_else(|| {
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
            });
            detected.replayed.splice(0..0, earlier);
            return Ok(detected);
        }
        let image = self.register.align(image, self.detector.background(), r);
        let mut detected = detect_one(&mut self.detector, meta, image, self.scale)?;
        detected.replayed = earlier;
        Ok(detected)
    }

    /// Ends the hold: the detector starts from the median of the held frames and detects each
    /// again, in order; the last one's result carries the others. `None` if nothing is held.
    pub(super) fn replay(&mut self) -> Result<Option<DetectedFrame>, PipelineError> {
        let held = self.held.take().unwrap_or_default();
        self.anchor = None;
        let Some(frames) = held.frames.filter(|f| f.count() > 0) else {
            return Ok(None);
        };
        // The held frames are the median's samples: the median is taken in place, and each
        // frame is copied out once to be detected again (one frame at a time).
        let (w, h) = frames.size();
        let mut image = RgbFrame::new(w, h);
        let mut bg = Background::from_frame(&image);
        frames.median_into(bg.as_raw_mut())?;
        self.detector.start_from(bg);
        let r = self.detector.config().background.register_px;
        // The held frames are aligned to the first one already: registered again from zero, and
        // the camera is then where the last held frame left it.
        let camera = self.register.camera();
        self.register.set_camera(Default::default());
        let mut detected = Vec::with_capacity(held.metas.len());
        for (k, meta) in held.metas.iter().enumerate() {
            let Some(values) = frames.sample(k) else {
                break;
            };
            image.as_raw_mut().copy_from_slice(values);
            let aligned = self.register.align(&image, self.detector.background(), r);
            detected.push(detect_one(&mut self.detector, *meta, aligned, self.scale)?);
            if self.keep_images {
                if let Some(mask) = self.detector.mask() {
                    let (image, mask) = (aligned.clone(), mask.clone());
                    let (h, a) = (held.shifts[k], self.register.last_shift());
                    self.replayed_images.push(ReplayedImage {
                        image,
                        mask,
                        camera_shift: (h.0 + a.0, h.1 + a.1),
                    });
                }
            }
        }
        self.register.set_camera(camera);
        Ok(detected.pop().map(|mut last| {
            last.replayed = detected;
            last
        }))
    }

    /// Whether frames are held for a replay that has not happened (a stream shorter than the
    /// bootstrap).
    pub(super) fn holds_frames(&self) -> bool {
        self.held.as_ref().is_some_and(|h| !h.metas.is_empty())
    }
}

/// The frames held by the bootstrap replay: one contiguous buffer of their bytes at the
/// processing scale, aligned to the first one, which is also the median's sample buffer
/// (at most [`MAX_BOOTSTRAP_BYTES`](crate::bootstrap::MAX_BOOTSTRAP_BYTES)), and their times.
#[derive(Default)]
pub(super) struct Held {
    /// The frames' bytes, allocated with the first frame.
    frames: Option<MedianBootstrap>,
    /// Index and time of each held frame.
    metas: Vec<FrameMeta>,
    /// The shift each held frame was aligned to the first one by.
    shifts: Vec<(i32, i32)>,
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
