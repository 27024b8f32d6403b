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
    /// Smoothed velocity of the box's edges `[left, top, right, bottom]`, pixels per frame (zero
    /// until the second observation). A box cut by the frame's border moves by its inner edge:
    /// see [`Track::motion_distance`].
    pub edge_velocity: [f32; 4],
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
    /// Centroid of the first observation, pixels.
    pub first_centroid: (f32, f32),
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
            edge_velocity: [0.0; 4],
            observations: 1,
            missed: 0,
            confirmed: min_observations <= 1,
            first_frame: meta.index,
            first_pts: meta.pts_seconds,
            path_length_px: 0.0,
            first_centroid: object.centroid,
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
        let (old, new) = (edges(&self.last.bbox), edges(&object.bbox));
        let w = if self.observations == 1 {
            1.0
        } else {
            cfg.velocity_smoothing
        };
        self.velocity = (
            w * measured.0 + (1.0 - w) * self.velocity.0,
            w * measured.1 + (1.0 - w) * self.velocity.1,
        );
        for ((v, a), b) in self.edge_velocity.iter_mut().zip(old).zip(new) {
            *v = w * (b - a) / gap + (1.0 - w) * *v;
        }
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

    /// Distance of `object`, seen in frame `frame_index`, from this track's prediction, pixels:
    /// the distance between the object's centroid and the predicted one, except along an axis on
    /// which the track's last box touches one border of the frame (`frame`: its size, if known;
    /// the top and left borders are always known). There the box is cut by the border, so its
    /// centroid moves at a fraction of the vehicle's speed and a blob that splits there (a vehicle
    /// leaving a ghost behind at the edge) leaves two parts at similar centroid distances; along
    /// that axis the distance is the one between the object's edge facing the same way as the
    /// box's inner edge and that inner edge's prediction (moved by its own velocity).
    ///
    /// roadwatch addition (issue 9: identity switches of small vehicles entering at the far edge,
    /// and of a vehicle reaching the edge where the previous one just left).
    pub fn motion_distance(
        &self,
        object: &DetectedObject,
        frame_index: u64,
        frame: Option<(u32, u32)>,
    ) -> f32 {
        let gap = frame_index.saturating_sub(self.last_frame) as f32;
        let (px, py) = self.predicted_centroid(frame_index);
        let (last, now) = (edges(&self.last.bbox), edges(&object.bbox));
        let axis = |centre: f32, predicted: f32, lo: usize, hi: usize, extent: Option<u32>| {
            let at_lo = last[lo] <= 0.0;
            let at_hi = extent.is_some_and(|e| last[hi] >= e as f32);
            match (at_lo, at_hi) {
                (true, false) => now[hi] - (last[hi] + self.edge_velocity[hi] * gap),
                (false, true) => now[lo] - (last[lo] + self.edge_velocity[lo] * gap),
                _ => centre - predicted,
            }
        };
        let dx = axis(object.centroid.0, px, 0, 2, frame.map(|f| f.0));
        let dy = axis(object.centroid.1, py, 1, 3, frame.map(|f| f.1));
        (dx * dx + dy * dy).sqrt()
    }

    /// Whether this track, last seen with its box touching a border of the frame (`frame`: its
    /// size, if known), is predicted in frame `frame_index` to have left through that border:
    /// its box's inner edge, moved by its velocity, is past the border.
    ///
    /// roadwatch addition (issue 9): such a track stays a candidate while it is missed, right
    /// where the next vehicle of its lane reaches the edge, and takes that vehicle's blob.
    pub fn has_left(&self, frame_index: u64, frame: Option<(u32, u32)>) -> bool {
        let gap = frame_index.saturating_sub(self.last_frame) as f32;
        let e = edges(&self.last.bbox);
        let at = |i: usize| e[i] + self.edge_velocity[i] * gap;
        let (left, top) = (e[0] <= 0.0, e[1] <= 0.0);
        let out_low = (left && at(2) <= 0.0) || (top && at(3) <= 0.0);
        let out_high = frame.is_some_and(|(w, h)| {
            (e[2] >= w as f32 && at(0) >= w as f32) || (e[3] >= h as f32 && at(1) >= h as f32)
        });
        out_low || out_high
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

/// The edges of a box `[left, top, right, bottom]`, the right and bottom ones past its last pixel.
fn edges(b: &crate::object::BBox) -> [f32; 4] {
    [
        b.x as f32,
        b.y as f32,
        (b.x + b.width) as f32,
        (b.y + b.height) as f32,
    ]
}
