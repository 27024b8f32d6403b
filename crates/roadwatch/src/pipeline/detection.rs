//! The detection stage of the pipeline: resampling to the processing scale, then the detector
//! (steps 2, 3, 4-segmentation and 6); its result per frame is a [`DetectedFrame`].

use super::{InputConfig, PipelineError};
use crate::count::CountingConfig;
use crate::detect::Detector;
use crate::frame::{FrameMeta, RgbFrame, check_size};
use crate::object::DetectedObject;
use crate::register::Registration;
use crate::resample::{downscale_box, downscaled_size};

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
        }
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
        let image = self.register.align(image, self.detector.background(), r);
        let size = image.size();
        let d = self.detector.detect(image)?;
        Ok(DetectedFrame {
            meta,
            threshold: d.threshold,
            objects: d.objects,
            scale: self.scale,
            size,
        })
    }
}
