//! One alive track: its observations, smoothed velocity and constant-velocity prediction, and
//! its summary.

use super::TrackerConfig;
use crate::frame::FrameMeta;
use crate::object::DetectedObject;
use crate::records::TrackSummary;

/// One alive track: a vehicle followed from frame to frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Track id, from 1, never reused within a run.
    pub id: u64,
    /// The object the track was last observed with: its member of the previous level, the one
    /// current objects are compared with (dissimilarity, eq. 3).
    pub last: DetectedObject,
    /// Frame index of `last`.
    pub last_frame: u64,
    /// Presentation time of `last`, seconds.
    pub last_pts: f64,
    /// Smoothed centroid velocity `(vx, vy)`, pixels per frame (zero until the second observation).
    pub velocity: (f32, f32),
    /// Frames the track was observed in.
    pub observations: u32,
    /// Consecutive frames the track has not been observed in (0 if seen in the latest frame).
    pub missed: u32,
    /// Whether the track has been observed in at least `min_observations` frames.
    pub confirmed: bool,
    /// Frame index of the first observation.
    pub first_frame: u64,
    /// Presentation time of the first observation, seconds.
    pub first_pts: f64,
    /// Length of the centroid path, pixels.
    pub path_length_px: f32,
    /// Sum of the observed areas, pixels.
    pub area_sum_px: u64,
    /// Largest observed area, pixels.
    pub max_area_px: u32,
    /// The track this one split off from, while it is still a fragment: it was born inside the
    /// previous box of that track, which continued in the same frame. A fragment that merges back
    /// into its parent ends there; it counts at lines only once it has lived on its own for
    /// [`TrackerConfig::fragment_frames`] observations or its parent has ended.
    pub fragment_of: Option<u64>,
}

impl Track {
    /// A new track `id` holding `object`, first seen in frame `meta`.
    pub(super) fn start(
        id: u64,
        meta: FrameMeta,
        object: DetectedObject,
        min_observations: u32,
    ) -> Self {
        Self {
            id,
            last_frame: meta.index,
            last_pts: meta.pts_seconds,
            velocity: (0.0, 0.0),
            observations: 1,
            missed: 0,
            confirmed: min_observations <= 1,
            first_frame: meta.index,
            first_pts: meta.pts_seconds,
            path_length_px: 0.0,
            area_sum_px: object.area_px as u64,
            max_area_px: object.area_px,
            fragment_of: None,
            last: object,
        }
    }

    /// Whether crossings of this track may be counted now: confirmed and not a fragment.
    pub fn countable(&self) -> bool {
        self.confirmed && self.fragment_of.is_none()
    }

    /// The track continues with `object` in frame `meta`: velocity (smoothed, per frame over
    /// any missed frames), path length, areas and confirmation follow.
    pub(super) fn observe(&mut self, meta: FrameMeta, object: DetectedObject, cfg: &TrackerConfig) {
        let gap = meta.index.saturating_sub(self.last_frame).max(1) as f32;
        let (x0, y0) = self.last.centroid;
        let (x1, y1) = object.centroid;
        let (dx, dy) = (x1 - x0, y1 - y0);
        let measured = (dx / gap, dy / gap);
        self.velocity = if self.observations == 1 {
            measured
        } else {
            let w = cfg.velocity_smoothing;
            (
                w * measured.0 + (1.0 - w) * self.velocity.0,
                w * measured.1 + (1.0 - w) * self.velocity.1,
            )
        };
        self.path_length_px += (dx * dx + dy * dy).sqrt();
        self.observations = self.observations.saturating_add(1);
        self.missed = 0;
        self.confirmed = self.confirmed || self.observations >= cfg.min_observations;
        self.area_sum_px += object.area_px as u64;
        self.max_area_px = self.max_area_px.max(object.area_px);
        self.last_frame = meta.index;
        self.last_pts = meta.pts_seconds;
        self.last = object;
    }

    /// Constant-velocity prediction of the centroid at `frame_index`.
    pub fn predicted_centroid(&self, frame_index: u64) -> (f32, f32) {
        let gap = frame_index.saturating_sub(self.last_frame) as f32;
        (
            self.last.centroid.0 + self.velocity.0 * gap,
            self.last.centroid.1 + self.velocity.1 * gap,
        )
    }

    /// The summary of this track as it stands.
    pub fn summary(&self, cfg: &TrackerConfig) -> TrackSummary {
        TrackSummary {
            id: self.id,
            first_frame: self.first_frame,
            last_frame: self.last_frame,
            first_pts: self.first_pts,
            last_pts: self.last_pts,
            observations: self.observations,
            path_length_px: self.path_length_px,
            mean_area_px: (self.area_sum_px as f64 / self.observations.max(1) as f64) as f32,
            size_class: cfg.size_class(self.max_area_px),
            confirmed: self.confirmed,
        }
    }
}
