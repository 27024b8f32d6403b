//! What a sink receives for one processed frame ([`FrameView`]) and what it asks the run to
//! provide besides the report ([`FrameNeeds`]).
//!
//! A sink that stores reports (the SQLite store, the CSV/JSON exports, a future PostgreSQL store)
//! reads only [`FrameView::report`]; a sink that shows pixels (the annotated video, the mask
//! files, a future live HTTP page) declares [`FrameNeeds`] and reads the images too. The run
//! computes the images only when some sink needs them (the background model is converted to RGB
//! for each frame, which costs time).

use roadwatch::records::FrameReport;
use roadwatch::resample::upscale_nearest;
use roadwatch::{Mask, RgbFrame};

/// One processed frame as a sink sees it: the report, and the images that some sink asked for
/// with [`Sink::needs`](super::Sink::needs) (`None` when no sink did, or when the pipeline has
/// none yet).
#[derive(Debug, Clone, Copy)]
pub struct FrameView<'a> {
    /// The pipeline's report of the frame.
    pub report: &'a FrameReport,
    /// The input frame, at the input size.
    pub image: Option<&'a RgbFrame>,
    /// The foreground mask, at the processed size (the input size divided by `scale`).
    pub mask: Option<&'a Mask>,
    /// The background model as RGB, at the processed size.
    pub background: Option<&'a RgbFrame>,
    /// The pipeline's downscale factor (1 = processed at the input size).
    pub scale: u32,
    /// How far the content of `image` had moved against the background, input pixels
    /// ([`Pipeline::camera_shift`](roadwatch::pipeline::Pipeline::camera_shift) times `scale`):
    /// the report's boxes, the counting lines and the mask are in the background's coordinates,
    /// so a point `(x, y)` of them is at `(x + dx, y + dy)` in `image`. `(0, 0)` for a steady
    /// camera and for the bootstrap's replayed frames, whose images are aligned already.
    pub camera_shift: (i32, i32),
}

impl<'a> FrameView<'a> {
    /// A view with the report only (scale 1, no images).
    pub fn of(report: &'a FrameReport) -> Self {
        FrameView {
            report,
            image: None,
            mask: None,
            background: None,
            scale: 1,
            camera_shift: (0, 0),
        }
    }

    /// The mask at the input frame's size (nearest neighbour), for display and files; `None`
    /// without a mask. Without the input frame, the processed-size mask.
    pub fn mask_at_input_size(&self) -> Option<Mask> {
        let mask = self.mask?;
        Some(match self.image {
            Some(frame) => upscaled_mask(mask, self.scale, frame),
            None => mask.clone(),
        })
    }
}

impl<'a> From<&'a FrameReport> for FrameView<'a> {
    fn from(report: &'a FrameReport) -> Self {
        FrameView::of(report)
    }
}

/// What a sink needs in its [`FrameView`] besides the report. The default needs nothing.
///
/// A sink that needs any image makes the run process one frame at a time (otherwise the
/// detection of frame t + 1 overlaps the association of frame t; the reports are identical).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameNeeds {
    /// The input frame ([`FrameView::image`]).
    pub image: bool,
    /// The foreground mask ([`FrameView::mask`]).
    pub mask: bool,
    /// The background model ([`FrameView::background`]).
    pub background: bool,
}

impl FrameNeeds {
    /// The report only.
    pub const NONE: FrameNeeds = FrameNeeds {
        image: false,
        mask: false,
        background: false,
    };

    /// What either needs.
    pub fn union(self, other: FrameNeeds) -> FrameNeeds {
        FrameNeeds {
            image: self.image || other.image,
            mask: self.mask || other.mask,
            background: self.background || other.background,
        }
    }

    /// Whether anything besides the report is needed.
    pub fn any(self) -> bool {
        self.image || self.mask || self.background
    }
}

/// A processed-size mask at the input frame's size (nearest neighbour), for display and files.
pub(crate) fn upscaled_mask(mask: &Mask, scale: u32, frame: &RgbFrame) -> Mask {
    if scale <= 1 {
        return mask.clone();
    }
    let mut up = Mask::new(frame.width(), frame.height());
    // The input is `scale` times the mask plus a remainder below `scale`, so this cannot fail.
    if upscale_nearest(mask, scale, &mut up).is_err() {
        return mask.clone();
    }
    up
}
