//! Pieces of one vehicle rejoined (roadwatch addition, issue 9): a vehicle whose middle matches
//! the road (a dark roof on dark asphalt, a windscreen in shade) falls apart into a front and a
//! rear a few pixels apart, more than the merge of close objects bridges
//! ([`crate::segment::DEFAULT_MERGE_GAP_PX`]); each piece then takes or starts a track of its
//! own, and the vehicle's identity switches between them. Once the size of one vehicle is known
//! at that place ([`SizeModel`](super::SizeModel)), two pieces that lie one behind the other in
//! its lane, each shorter than [`MAX_PIECE_LENGTH`] of a vehicle, that together make at most
//! [`MAX_JOINED_LENGTH`] vehicles and that no two tracks hold apart, are one object again.

use super::Axis;
use crate::frame::{FrameError, Mask, RgbFrame};
use crate::object::{BBox, DetectedObject};

/// Longest a piece may be along the direction of travel, relative to one vehicle there
/// (roadwatch choice: a front or a rear is about half of it; two short cars are each most of one).
pub const MAX_PIECE_LENGTH: f32 = 0.7;
/// Longest two joined pieces may be together, gap included, relative to one vehicle there
/// (roadwatch choice: one vehicle and the fringe of its blob).
pub const MAX_JOINED_LENGTH: f32 = 1.25;
/// Widest gap between two pieces along the direction of travel, relative to one vehicle there
/// (roadwatch choice: a band across the vehicle a quarter of its length at most).
pub const MAX_PIECE_GAP: f32 = 0.25;
/// Least share of the narrower piece's extent across the direction of travel that the other
/// covers (roadwatch choice: the front and rear of one vehicle are as wide as each other; a
/// vehicle in the next lane is beside, not behind).
pub const MIN_PIECE_SHARE: f32 = 0.8;

/// Extents of `b` along and across `axis`: (start, length, start across, extent across).
fn extents(b: &BBox, axis: Axis) -> (u32, u32, u32, u32) {
    match axis {
        Axis::Rows => (b.y, b.height, b.x, b.width),
        Axis::Columns => (b.x, b.width, b.y, b.height),
    }
}

/// Whether `a` and `b` are the front and rear of one vehicle `length` long along `axis`.
pub(super) fn pieces_of_one(a: &BBox, b: &BBox, axis: Axis, length: f32) -> bool {
    let (a0, al, ac, aw) = extents(a, axis);
    let (b0, bl, bc, bw) = extents(b, axis);
    let (first_end, second_start) = if a0 <= b0 {
        (a0 + al, b0)
    } else {
        (b0 + bl, a0)
    };
    if second_start < first_end {
        return false; // side by side, not one behind the other
    }
    let gap = (second_start - first_end) as f32;
    let joined = ((a0 + al).max(b0 + bl) - a0.min(b0)) as f32;
    let shared = (ac + aw).min(bc + bw).saturating_sub(ac.max(bc)) as f32;
    (al as f32) < MAX_PIECE_LENGTH * length
        && (bl as f32) < MAX_PIECE_LENGTH * length
        && gap <= MAX_PIECE_GAP * length
        && joined <= MAX_JOINED_LENGTH * length
        && shared >= MIN_PIECE_SHARE * aw.min(bw) as f32
}

/// `a` and `b` as one object: masks united in the union box, each patch where its box lies
/// (off both masks the colours are never read), area, centroid and mean colour pixel-weighted.
pub(super) fn join(a: &DetectedObject, b: &DetectedObject) -> Result<DetectedObject, FrameError> {
    let x0 = a.bbox.x.min(b.bbox.x);
    let y0 = a.bbox.y.min(b.bbox.y);
    let x1 = (a.bbox.x + a.bbox.width).max(b.bbox.x + b.bbox.width);
    let y1 = (a.bbox.y + a.bbox.height).max(b.bbox.y + b.bbox.height);
    let bbox = BBox {
        x: x0,
        y: y0,
        width: x1 - x0,
        height: y1 - y0,
    };
    let mut mask = Mask::new(bbox.width, bbox.height);
    let mut patch = vec![0u8; (bbox.width * bbox.height * 3) as usize];
    for o in [a, b] {
        let ((mw, mh), (pw, ph)) = (o.mask.size(), o.patch.size());
        let (w, h) = (mw.min(pw), mh.min(ph));
        for y in 0..h {
            for x in 0..w {
                if o.mask.get(x, y) == 0 {
                    continue;
                }
                let (u, v) = (o.bbox.x - x0 + x, o.bbox.y - y0 + y);
                mask.set(u, v, 1);
                let i = ((v * bbox.width + u) * 3) as usize;
                patch[i..i + 3].copy_from_slice(&o.patch.pixel(x, y));
            }
        }
    }
    let area = a.area_px + b.area_px;
    let (wa, wb) = (a.area_px as f32, b.area_px as f32);
    let t = (wa + wb).max(1.0);
    let mix = |p: f32, q: f32| (p * wa + q * wb) / t;
    Ok(DetectedObject {
        index: a.index,
        bbox,
        centroid: (
            mix(a.centroid.0, b.centroid.0),
            mix(a.centroid.1, b.centroid.1),
        ),
        area_px: area,
        mean_rgb: [
            mix(a.mean_rgb[0], b.mean_rgb[0]),
            mix(a.mean_rgb[1], b.mean_rgb[1]),
            mix(a.mean_rgb[2], b.mean_rgb[2]),
        ],
        mask,
        patch: RgbFrame::from_raw(bbox.width, bbox.height, patch)?,
    })
}
