//! What the tracker hands the counter per track and frame: [`TrackObservation`], with the
//! tracks a new track was born from ([`Parents`]) and the point of an object that is tested
//! against the counting lines ([`ReferencePoint`]). Shared by the track and count modules (both
//! sit above this one; the count module re-exports these types).

use crate::object::DetectedObject;
use serde::{Deserialize, Serialize};

/// Which point of an object is tested against the counting lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferencePoint {
    /// The centroid of the object's pixels.
    Centroid,
    /// The centre of the bottom row of the bounding box: `(x + (width - 1) / 2, y + height - 1)`
    /// in the same pixel-centre coordinates as the centroid. The default (roadwatch choice): it is
    /// where the vehicle meets the road, so a line drawn on the road is crossed where the vehicle
    /// actually is, and lanes are not shifted by the vehicle's height under perspective.
    #[default]
    BottomCentre,
}

/// The centre of `object`'s bounding box, `(x + (width - 1) / 2, y + (height - 1) / 2)`, in the
/// same pixel-centre coordinates as the centroid. It meets a line when the middle of the vehicle
/// image is on it, whichever way the vehicle drives: half way between the frame where the image
/// first touches the line and the frame where it last does, which is how a passage is timed by
/// hand (and by a loop detector's on and off times).
pub fn box_centre(object: &DetectedObject) -> (f32, f32) {
    let b = &object.bbox;
    (
        b.x as f32 + (b.width.max(1) - 1) as f32 * 0.5,
        b.y as f32 + (b.height.max(1) - 1) as f32 * 0.5,
    )
}

impl ReferencePoint {
    /// This point of `object`, frame pixels.
    pub fn point(&self, object: &DetectedObject) -> (f32, f32) {
        match self {
            ReferencePoint::Centroid => object.centroid,
            ReferencePoint::BottomCentre => {
                let b = &object.bbox;
                (
                    b.x as f32 + (b.width.max(1) - 1) as f32 * 0.5,
                    (b.y + b.height.max(1) - 1) as f32,
                )
            }
        }
    }
}

/// Most parents a [`Parents`] list holds; further ones are dropped (three vehicles merging into
/// one blob in one frame is already rare).
pub const MAX_PARENTS: usize = 4;

/// Ids of the tracks a new track was born from, at most [`MAX_PARENTS`], in the order given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Parents {
    ids: [u64; MAX_PARENTS],
    len: u8,
}

impl Parents {
    /// The list of `ids` (the first [`MAX_PARENTS`] of them).
    pub fn from_slice(ids: &[u64]) -> Self {
        let mut p = Self::default();
        for &id in ids {
            p.push(id);
        }
        p
    }

    /// Appends `id`; returns `false` (and drops it) when the list is full.
    pub fn push(&mut self, id: u64) -> bool {
        let n = self.len as usize;
        if n >= MAX_PARENTS {
            return false;
        }
        self.ids[n] = id;
        self.len += 1;
        true
    }

    /// The ids.
    pub fn as_slice(&self) -> &[u64] {
        &self.ids[..self.len as usize]
    }

    /// Whether there is no parent.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Where one track is in one frame, as the counter sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackObservation {
    /// The track.
    pub track_id: u64,
    /// Its reference point in this frame, frame pixels.
    pub point: (f32, f32),
    /// Its centroid in this frame, frame pixels: the direction of a passage must agree with the
    /// centroid's net motion since the vehicle was first seen.
    pub centroid: (f32, f32),
    /// The centre of its bounding box in this frame, frame pixels ([`box_centre`]): a passage is
    /// timed by when this point meets the line.
    pub centre: (f32, f32),
    /// Whether the track is confirmed (as of this frame).
    pub confirmed: bool,
    /// Read on a track's first observation only: the tracks whose vehicles this new track carries
    /// on (a merge of several vehicles into one blob, or one vehicle re-born under a new id); see
    /// `TrackerUpdate::merged_from` in the track module.
    pub merged_from: Parents,
    /// Read on a track's first observation only: the tracks this one may have split off (see
    /// `TrackerUpdate::split_from` in the track module); it carries their vehicles on only when they
    /// carry several (a merged blob coming apart).
    pub split_from: Parents,
    /// Read on a track's first observation only: whether its object is a part of a blob the
    /// splitter cut (`crate::split`). A vehicle of its own born from such a part beyond a line
    /// that its parent's vehicle came over or passed crossed the line inside that blob (see the
    /// counting rules in `crate::count`).
    pub cut: bool,
}

impl TrackObservation {
    /// An observation of `track_id` at `point` (also used as the centroid), with no parents.
    pub fn new(track_id: u64, point: (f32, f32), confirmed: bool) -> Self {
        Self {
            track_id,
            point,
            centroid: point,
            centre: point,
            confirmed,
            merged_from: Parents::default(),
            split_from: Parents::default(),
            cut: false,
        }
    }

    /// Whether the point, the centroid and the box centre are finite (other observations are
    /// ignored).
    pub(crate) fn is_finite(&self) -> bool {
        [self.point, self.centroid, self.centre]
            .iter()
            .all(|p| p.0.is_finite() && p.1.is_finite())
    }
}
