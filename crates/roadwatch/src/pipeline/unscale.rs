//! Mapping processed-pixel geometry back to input pixels (the processing scale of
//! [`crate::pipeline`]'s module documentation).

use crate::object::BBox;
use crate::records::TrackSummary;

/// Maps processed-pixel geometry back to input pixels by the processing scale factor
/// ([`crate::pipeline`]'s module documentation): boxes and areas by `f` and `f * f`, points to
/// the centre of their block, lengths by `f`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Unscale(pub(super) u32);

impl Unscale {
    /// A point `p` to `f * p + (f - 1) / 2`.
    pub(super) fn point(self, p: (f32, f32)) -> (f32, f32) {
        if self.0 == 1 {
            return p;
        }
        let f = self.0 as f32;
        let c = (f - 1.0) * 0.5;
        (p.0 * f + c, p.1 * f + c)
    }

    /// A length (displacement, shift, path) times `f`.
    pub(super) fn length(self, v: f32) -> f32 {
        v * self.0 as f32
    }

    /// An area times `f * f` (saturating).
    pub(super) fn area(self, a: u32) -> u32 {
        a.saturating_mul(self.0 * self.0)
    }

    /// A box, every edge times `f`.
    pub(super) fn bbox(self, b: BBox) -> BBox {
        let f = self.0;
        BBox {
            x: b.x * f,
            y: b.y * f,
            width: b.width * f,
            height: b.height * f,
        }
    }

    /// A track summary's path length and mean area.
    pub(super) fn summary(self, mut t: TrackSummary) -> TrackSummary {
        if self.0 > 1 {
            t.path_length_px = self.length(t.path_length_px);
            t.mean_area_px *= (self.0 * self.0) as f32;
        }
        t
    }
}
