//! Tracker settings: defaults with their measured sources, validation, and the size classes of
//! tracks by their largest observed area.

use crate::config::{ConfigError, check_range};
use crate::records::SizeClass;
use serde::{Deserialize, Serialize};

/// Default number of consecutive frames a track may go unobserved and still be matched, frames.
///
/// roadwatch choice: 5 frames (1/6 s at 30 fps) bridges short occlusions and threshold flicker
/// without letting a vanished vehicle's id be picked up by the next one on the same path.
pub const DEFAULT_MAX_MISSED_FRAMES: u32 = 5;

/// Default number of observations (frames) before a track is confirmed, frames.
///
/// roadwatch choice: 3 frames rejects one- and two-frame noise blobs (leaves, compression
/// artefacts, a split-off shadow) while confirming a vehicle within 0.1 s at 30 fps.
pub const DEFAULT_MIN_OBSERVATIONS: u32 = 3;

/// Default gating radius around a track's predicted centroid, pixels.
///
/// roadwatch choice for 320x240 traffic views, measured on the CDnet highway ground truth: smoothed
/// centroid speeds are at most 5.3 px per frame in 99 % of matches, and a blob's centroid jumps by
/// up to about 18 px when it merges or splits, so 20 px around the constant-velocity prediction
/// keeps the real continuations. A wider gate (40 px was tried) lets a track that leaves the image
/// jump to a vehicle entering beside it in the opposite lane (seen on the synthetic scenes), and
/// since a track counts once per line, the newcomer then goes uncounted. Scale it with the
/// resolution (e.g. 80 px at 1280x720).
pub const DEFAULT_MAX_DISPLACEMENT_PX: f32 = 20.0;

/// Default largest area of a [`SizeClass::Small`] track, pixels (largest observed area).
///
/// roadwatch choice for close 320x240 views, measured on the CDnet highway ground truth: cars
/// peak at 4300-6100 px near the bottom of the frame, so below 2000 px are motorbikes and the
/// like. Scale it with the view (pixels per vehicle), not only the resolution.
pub const DEFAULT_SIZE_SMALL_MAX_AREA_PX: u32 = 2_000;

/// Default largest area of a [`SizeClass::Medium`] track, pixels (largest observed area).
///
/// roadwatch choice, measured like [`DEFAULT_SIZE_SMALL_MAX_AREA_PX`]: cars stay below 7000 px on
/// CDnet highway; vans, buses and lorries exceed it.
pub const DEFAULT_SIZE_MEDIUM_MAX_AREA_PX: u32 = 7_000;

/// Default weight of the newest displacement in the smoothed velocity, 0..=1 (1 = no smoothing).
///
/// roadwatch choice: 0.5 follows a braking vehicle within a few frames while halving the
/// centroid jitter of blob segmentation in the prediction.
pub const DEFAULT_VELOCITY_SMOOTHING: f32 = 0.5;

/// Default observations after which a fragment (a track split off another) is a vehicle of its own.
///
/// roadwatch choice: a vehicle whose colour is close to the road's is sometimes segmented in two
/// pieces for a few frames; the piece that starts a new track merges back within a handful of
/// frames. 10 frames (1/3 s at 30 fps) outlasts such splits, while a vehicle that really emerges
/// from a merged blob (overtaking) is counted with its true passage frame once it is past them.
pub const DEFAULT_FRAGMENT_FRAMES: u32 = 10;

/// Default for splitting merged vehicles ([`crate::split`]): on (roadwatch addition, issue 9
/// point 4; `false` keeps every blob whole, as the paper). Measured against off (2026-12-21):
/// highway_bgslibrary.avi y110 24/28 -> 26/28 (event F1 0.846 -> 0.889), y170 26/27 (F1 0.943
/// both), webcam_tunnelligure 9/9 -> 8/9 (F1 0.778 -> 0.824: the same 7 vehicles found, one
/// false count fewer), webcam_foreste, CDnet highway F and SBI unchanged; CDnet highway counts 25
/// from its JPEG frames, both MP4 profiles and an MPEG-4 AVI alike; platoons 23.0% / 27.1% ->
/// 15.6% / 21.2% off; every passing condition of the generalisation suite still passes with 0
/// identity switches. It was off while the encodings counted differently (a cut compared with
/// a last object that was itself two vehicles, and cuts by size of one far car or of a car and
/// its trail: 3 identity switches in `small_vehicles_far_away`).
pub const DEFAULT_SPLIT_MERGED: bool = true;

/// Default least length of a blob, in vehicles expected at its place along the direction of
/// travel, for it to be cut into vehicles that arrived merged.
///
/// roadwatch choice (issue 9): two vehicles nose to tail are about twice one; 1.8 allows for
/// vehicles shorter than the median, while a long vehicle is kept whole by the valley test.
pub const DEFAULT_SPLIT_MIN_RATIO: f32 = 1.8;

/// Tracker settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerConfig {
    /// Consecutive unobserved frames after which a track ends, frames (0 = end when first missed).
    pub max_missed_frames: u32,
    /// Observations (frames) before a track is confirmed, frames (at least 1).
    pub min_observations: u32,
    /// Gating radius around the predicted centroid, pixels: farther objects are never matched.
    pub max_displacement_px: f32,
    /// Largest area of a small track, pixels (largest observed area).
    pub size_small_max_area_px: u32,
    /// Largest area of a medium track, pixels (largest observed area); larger tracks are large.
    pub size_medium_max_area_px: u32,
    /// Weight of the newest displacement in the smoothed velocity, `0 < w <= 1`.
    pub velocity_smoothing: f32,
    /// Observations after which a track split off another one stops being a fragment, frames.
    pub fragment_frames: u32,
    /// Whether blobs holding several vehicles are cut into one object per vehicle
    /// ([`crate::split`]).
    pub split_merged: bool,
    /// Least length of a blob, in vehicles expected at its place, for it to be cut into vehicles
    /// that arrived merged (at least 1.2).
    pub split_min_ratio: f32,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            max_missed_frames: DEFAULT_MAX_MISSED_FRAMES,
            min_observations: DEFAULT_MIN_OBSERVATIONS,
            max_displacement_px: DEFAULT_MAX_DISPLACEMENT_PX,
            size_small_max_area_px: DEFAULT_SIZE_SMALL_MAX_AREA_PX,
            size_medium_max_area_px: DEFAULT_SIZE_MEDIUM_MAX_AREA_PX,
            velocity_smoothing: DEFAULT_VELOCITY_SMOOTHING,
            fragment_frames: DEFAULT_FRAGMENT_FRAMES,
            split_merged: DEFAULT_SPLIT_MERGED,
            split_min_ratio: DEFAULT_SPLIT_MIN_RATIO,
        }
    }
}

impl TrackerConfig {
    /// Checks every field; field names in errors are prefixed `tracker.`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "tracker.max_missed_frames",
            self.max_missed_frames,
            0,
            10_000,
        )?;
        check_range("tracker.min_observations", self.min_observations, 1, 10_000)?;
        check_range(
            "tracker.max_displacement_px",
            self.max_displacement_px,
            0.0,
            100_000.0,
        )?;
        if self.size_small_max_area_px >= self.size_medium_max_area_px {
            return Err(ConfigError::invalid(
                "tracker.size_small_max_area_px",
                format!(
                    "{} must be below tracker.size_medium_max_area_px ({})",
                    self.size_small_max_area_px, self.size_medium_max_area_px
                ),
            ));
        }
        check_range("tracker.split_min_ratio", self.split_min_ratio, 1.2, 100.0)?;
        if !(self.velocity_smoothing > 0.0 && self.velocity_smoothing <= 1.0) {
            return Err(ConfigError::invalid(
                "tracker.velocity_smoothing",
                format!("{} is outside (0, 1]", self.velocity_smoothing),
            ));
        }
        Ok(())
    }

    /// The size class of a track whose largest observed area is `max_area_px`.
    pub fn size_class(&self, max_area_px: u32) -> SizeClass {
        if max_area_px <= self.size_small_max_area_px {
            SizeClass::Small
        } else if max_area_px <= self.size_medium_max_area_px {
            SizeClass::Medium
        } else {
            SizeClass::Large
        }
    }
}
