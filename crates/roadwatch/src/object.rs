//! Detected objects: what segmentation keeps of each connected component (paper, step 4).

use crate::frame::{Mask, RgbFrame};
use serde::{Deserialize, Serialize};

/// An axis-aligned box in pixels: `x..x+width`, `y..y+height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct BBox {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width in pixels (at least 1).
    pub width: u32,
    /// Height in pixels (at least 1).
    pub height: u32,
}

impl BBox {
    /// Area in pixels.
    pub fn area(&self) -> u64 {
        self.width as u64 * self.height as u64
    }

    /// Intersection over union with another box, 0..=1.
    pub fn iou(&self, other: &BBox) -> f64 {
        let x0 = self.x.max(other.x);
        let y0 = self.y.max(other.y);
        let x1 = (self.x + self.width).min(other.x + other.width);
        let y1 = (self.y + self.height).min(other.y + other.height);
        if x1 <= x0 || y1 <= y0 {
            return 0.0;
        }
        let inter = (x1 - x0) as f64 * (y1 - y0) as f64;
        inter / (self.area() as f64 + other.area() as f64 - inter)
    }

    /// The intersection with another box over the smaller box's area, 0..=1.
    pub fn overlap_of_smaller(&self, other: &BBox) -> f32 {
        let ix = (self.x + self.width)
            .min(other.x + other.width)
            .saturating_sub(self.x.max(other.x));
        let iy = (self.y + self.height)
            .min(other.y + other.height)
            .saturating_sub(self.y.max(other.y));
        let smaller = self.area().min(other.area()).max(1);
        (ix as u64 * iy as u64) as f32 / smaller as f32
    }

    /// The smallest box holding this one and `other`.
    pub fn union(&self, other: &BBox) -> BBox {
        let (x0, y0) = (self.x.min(other.x), self.y.min(other.y));
        BBox {
            x: x0,
            y: y0,
            width: (self.x + self.width).max(other.x + other.width) - x0,
            height: (self.y + self.height).max(other.y + other.height) - y0,
        }
    }
}

/// One object of one frame.
///
/// `mask` and `patch` are cropped to `bbox`: `mask.get(x, y) == 1` means the frame pixel
/// `(bbox.x + x, bbox.y + y)` belongs to the object, and `patch.pixel(x, y)` is its colour.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectedObject {
    /// 0-based index of the object within its frame, in labelling order.
    pub index: u32,
    /// Bounding box in frame pixels.
    pub bbox: BBox,
    /// Centroid `(x, y)` of the object's pixels, in frame pixels.
    pub centroid: (f32, f32),
    /// Number of pixels.
    pub area_px: u32,
    /// Mean colour of the object's pixels, RGB 0..255.
    pub mean_rgb: [f32; 3],
    /// Membership mask cropped to `bbox` (1 = object pixel).
    pub mask: Mask,
    /// Colour patch cropped to `bbox` from the current frame.
    pub patch: RgbFrame,
}
