//! Object levels, track ids and trajectories (paper, steps 1 and 5).
//!
//! The paper compares the objects of the current frame with the objects of the *previous level*,
//! the objects of the previous frame. [`Tracker`] generalises that level to the alive tracks: a
//! track seen in the previous frame holds exactly the paper's previous object, and a track missed
//! for up to [`TrackerConfig::max_missed_frames`] frames stays a candidate with the object it was
//! last seen with, so a vehicle hidden for a frame (occlusion, a threshold flicker) keeps its id.
//!
//! Per frame the integrator:
//! 1. reads [`Tracker::previous_level`] and scores only the pairs that pass
//!    [`Tracker::is_plausible`] (displacement gating around [`Tracker::predicted_centroid`]);
//! 2. matches (greedy, paper) and calls [`Tracker::update`] with, per current object, the index of
//!    its previous-level track or `None` for a new object;
//! 3. gets back per object its track id, the previous object it continues and whether its track
//!    is confirmed, for a new track the tracks it may have merged from or split off
//!    ([`TrackerUpdate::merged_from`], [`TrackerUpdate::split_from`], passed on to the counter by
//!    [`Tracker::observations`]), plus the summaries of the tracks that ended; [`Tracker::finish`]
//!    ends the rest.
//!
//! Track ids start at 1, increase by one per new track and are never reused.

use crate::config::{ConfigError, check_range};
use crate::count::{Parents, ReferencePoint, TrackObservation};
use crate::frame::FrameMeta;
use crate::object::{BBox, DetectedObject};
use crate::report::{SizeClass, TrackSummary};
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
    fn start(id: u64, meta: FrameMeta, object: DetectedObject, min_observations: u32) -> Self {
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

    fn observe(&mut self, meta: FrameMeta, object: DetectedObject, cfg: &TrackerConfig) {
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

/// What [`Tracker::update`] found; every per-object vector is indexed like the `objects` given.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrackerUpdate {
    /// Track id of each object.
    pub track_ids: Vec<u64>,
    /// For each object continuing a track: `(frame index, object index)` of the track's previous
    /// object (the previous frame, or earlier if the track was missed); `None` for a new track.
    pub matched_previous: Vec<Option<(u64, u32)>>,
    /// Whether each object's track is confirmed (after this observation).
    pub confirmed: Vec<bool>,
    /// Index into [`Tracker::previous_level`] (as it is after this update) of each object's track,
    /// whose `last` is now the object itself.
    pub level_index: Vec<usize>,
    /// Tracks that ended in this frame (missed for more than `max_missed_frames`), by id.
    pub ended: Vec<TrackSummary>,
    /// For each object starting a new track: the confirmed tracks it may have merged from, alive
    /// but not continued in this frame, whose predicted centroid lies inside the object's box
    /// (grown by [`MERGE_MARGIN_PX`]): two vehicles seen as one blob, or one vehicle re-born under
    /// a new id. Empty for continuing objects.
    pub merged_from: Vec<Parents>,
    /// For each object starting a new track: the other alive tracks whose box holds the object's
    /// centroid (the track's previous box if it continued in this frame, else its last box moved
    /// to its predicted centroid): the object may have split off them. Empty for continuing
    /// objects.
    pub split_from: Vec<Parents>,
}

impl TrackerUpdate {
    /// Ids of the tracks that ended in this frame, in the order of [`TrackerUpdate::ended`].
    pub fn ended_ids(&self) -> impl Iterator<Item = u64> + '_ {
        self.ended.iter().map(|s| s.id)
    }
}

/// Keeps the alive tracks and assigns ids (paper, steps 1 and 5).
#[derive(Debug, Clone)]
pub struct Tracker {
    cfg: TrackerConfig,
    /// Alive tracks in increasing id order.
    tracks: Vec<Track>,
    next_id: u64,
    /// Scratch: which previous-level tracks were taken this frame.
    taken: Vec<bool>,
    /// Scratch: old index -> new index when tracks end.
    remap: Vec<usize>,
    /// Scratch: boxes of the objects that continued a track this frame, with the track id.
    continued: Vec<(u64, BBox)>,
    /// Scratch: the previous boxes of the tracks continued this frame, with the track id.
    parents: Vec<(u64, BBox)>,
}

/// Margin around a new object's box within which the predicted centroid of a track not continued
/// in the same frame makes that track a parent of the new one (see [`TrackerUpdate::merged_from`]),
/// pixels.
///
/// roadwatch choice: the margin of the merge-back rule (2 px), blob edges jitter by 1-2 px.
pub const MERGE_MARGIN_PX: f32 = 2.0;

/// Whether `(x, y)` lies inside `b` grown by `margin` pixels.
fn contains(b: &BBox, x: f32, y: f32, margin: f32) -> bool {
    x >= b.x as f32 - margin
        && y >= b.y as f32 - margin
        && x < (b.x + b.width) as f32 + margin
        && y < (b.y + b.height) as f32 + margin
}

impl Tracker {
    /// A tracker with no tracks; validates `cfg` first.
    pub fn new(cfg: TrackerConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            tracks: Vec::new(),
            next_id: 1,
            taken: Vec::new(),
            remap: Vec::new(),
            continued: Vec::new(),
            parents: Vec::new(),
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// The previous level: the alive tracks, in increasing id order (stable between updates).
    ///
    /// Tracks with `missed == 0` were seen in the previous frame and are exactly the paper's
    /// previous level; tracks with `missed > 0` are kept as candidates for up to
    /// `max_missed_frames` frames.
    pub fn previous_level(&self) -> &[Track] {
        &self.tracks
    }

    /// The alive track with this id, if any.
    pub fn track(&self, track_id: u64) -> Option<&Track> {
        self.tracks
            .binary_search_by_key(&track_id, |t| t.id)
            .ok()
            .map(|i| &self.tracks[i])
    }

    /// Whether the alive track with this id is confirmed (`None` if there is no such track).
    pub fn confirmed(&self, track_id: u64) -> Option<bool> {
        self.track(track_id).map(|t| t.confirmed)
    }

    /// Constant-velocity prediction of the centroid of `previous_level()[track_index]` at
    /// `frame_index`.
    ///
    /// # Panics
    /// If `track_index >= previous_level().len()` (a caller bug, like slice indexing).
    pub fn predicted_centroid(&self, track_index: usize, frame_index: u64) -> (f32, f32) {
        self.tracks[track_index].predicted_centroid(frame_index)
    }

    /// Whether `object`, seen in frame `frame_index`, may continue `previous_level()[track_index]`:
    /// its centroid lies within `max_displacement_px` of the track's predicted centroid. The
    /// integrator never scores pairs that fail this. `false` for an out-of-range index.
    pub fn is_plausible(
        &self,
        track_index: usize,
        object: &DetectedObject,
        frame_index: u64,
    ) -> bool {
        let Some(track) = self.tracks.get(track_index) else {
            return false;
        };
        let (px, py) = track.predicted_centroid(frame_index);
        let (dx, dy) = (object.centroid.0 - px, object.centroid.1 - py);
        let r = self.cfg.max_displacement_px;
        dx * dx + dy * dy <= r * r
    }

    /// Takes the objects of frame `meta` and their assignment to the previous level.
    ///
    /// `assignment[i] = Some(t)` continues `previous_level()[t]` with `objects[i]`; `None` starts a
    /// new track. An entry that is missing, out of range or names a track already taken by an
    /// earlier object is treated as `None`, so a caller bug can never merge two objects into one
    /// track. Tracks not continued get `missed += 1` and end once `missed > max_missed_frames`.
    pub fn update(
        &mut self,
        meta: FrameMeta,
        objects: Vec<DetectedObject>,
        assignment: &[Option<usize>],
    ) -> TrackerUpdate {
        let mut out = TrackerUpdate::default();
        self.update_into(meta, objects, assignment, &mut out);
        out
    }

    /// [`Tracker::update`] writing into `out` (cleared first), so that a caller keeping one
    /// `TrackerUpdate` across frames allocates nothing in the steady state.
    pub fn update_into(
        &mut self,
        meta: FrameMeta,
        objects: Vec<DetectedObject>,
        assignment: &[Option<usize>],
        out: &mut TrackerUpdate,
    ) {
        let n_prev = self.tracks.len();
        self.taken.clear();
        self.taken.resize(n_prev, false);
        out.track_ids.clear();
        out.matched_previous.clear();
        out.confirmed.clear();
        out.level_index.clear();
        out.ended.clear();
        out.merged_from.clear();
        out.split_from.clear();
        self.continued.clear();
        self.parents.clear();
        for &target in assignment.iter().take(objects.len()) {
            if let Some(track) = target.and_then(|k| self.tracks.get(k)) {
                self.parents.push((track.id, track.last.bbox));
            }
        }

        for (i, object) in objects.into_iter().enumerate() {
            let target = assignment
                .get(i)
                .copied()
                .flatten()
                .filter(|&t| t < n_prev && !self.taken[t]);
            let t = match target {
                Some(t) => {
                    self.taken[t] = true;
                    let track = &mut self.tracks[t];
                    out.matched_previous
                        .push(Some((track.last_frame, track.last.index)));
                    self.continued.push((track.id, object.bbox));
                    track.observe(meta, object, &self.cfg);
                    if track.fragment_of.is_some() && track.observations >= self.cfg.fragment_frames
                    {
                        track.fragment_of = None;
                    }
                    t
                }
                None => {
                    let id = self.next_id;
                    self.next_id += 1;
                    let (cx, cy) = object.centroid;
                    let parent = self
                        .parents
                        .iter()
                        .find(|(_, b)| contains(b, cx, cy, 0.0))
                        .map(|&(pid, _)| pid);
                    let mut track = Track::start(id, meta, object, self.cfg.min_observations);
                    track.fragment_of = parent;
                    self.tracks.push(track);
                    out.matched_previous.push(None);
                    self.tracks.len() - 1
                }
            };
            out.track_ids.push(self.tracks[t].id);
            out.confirmed.push(self.tracks[t].countable());
            out.level_index.push(t);
        }

        // Parents of the new tracks. Merged from: confirmed old tracks not continued
        // in this frame whose predicted centroid lies inside the new object's box. Split from:
        // the other old tracks whose box (the previous one if continued, else shifted to the
        // prediction) holds the new object's centroid.
        for &t in &out.level_index {
            let mut merged = Parents::default();
            let mut split = Parents::default();
            if t >= n_prev {
                let b = self.tracks[t].last.bbox;
                let (cx, cy) = self.tracks[t].last.centroid;
                for (old, &taken) in self.tracks[..n_prev].iter().zip(&self.taken) {
                    if taken {
                        if let Some((_, pb)) = self.parents.iter().find(|(id, _)| *id == old.id) {
                            if contains(pb, cx, cy, 0.0) {
                                split.push(old.id);
                            }
                        }
                        continue;
                    }
                    let (px, py) = old.predicted_centroid(meta.index);
                    let (lx, ly) = old.last.centroid;
                    if old.confirmed && contains(&b, px, py, MERGE_MARGIN_PX) {
                        merged.push(old.id);
                    } else if contains(&old.last.bbox, cx - (px - lx), cy - (py - ly), 0.0) {
                        split.push(old.id);
                    }
                }
            }
            out.merged_from.push(merged);
            out.split_from.push(split);
        }

        // Age the tracks not continued; end those past the limit (old tracks only: new ones sit
        // at n_prev.. and were all observed). An unconfirmed track predicted inside an object that
        // continued another track was a fragment of that object (a vehicle split for a frame or
        // two): it ends now, so the two never take turns at the same vehicle.
        let mut ended_any = false;
        for (track, &taken) in self.tracks[..n_prev].iter_mut().zip(&self.taken) {
            if !taken {
                track.missed = track.missed.saturating_add(1);
                let (px, py) = track.predicted_centroid(meta.index);
                let merged_back = self.continued.iter().any(|(id, b)| {
                    (!track.confirmed || track.fragment_of == Some(*id)) && contains(b, px, py, 2.0)
                });
                if merged_back {
                    track.missed = self.cfg.max_missed_frames.saturating_add(1);
                }
                if track.missed > self.cfg.max_missed_frames {
                    out.ended.push(track.summary(&self.cfg));
                    ended_any = true;
                }
            }
        }
        if ended_any {
            let limit = self.cfg.max_missed_frames;
            // Map old indices to new ones for `level_index` before removing.
            let mut new_index = 0usize;
            self.remap.clear();
            for track in &self.tracks {
                self.remap.push(new_index);
                if track.missed <= limit {
                    new_index += 1;
                }
            }
            for li in &mut out.level_index {
                *li = self.remap[*li];
            }
            self.tracks.retain(|t| t.missed <= limit);
            // A fragment whose parent has ended is the vehicle now.
            for i in 0..self.tracks.len() {
                if let Some(pid) = self.tracks[i].fragment_of {
                    if self.tracks.binary_search_by_key(&pid, |t| t.id).is_err() {
                        self.tracks[i].fragment_of = None;
                    }
                }
            }
        }
    }

    /// Ends every alive track (end of stream) and returns their summaries in id order.
    pub fn finish(&mut self) -> Vec<TrackSummary> {
        let cfg = &self.cfg;
        self.tracks.drain(..).map(|t| t.summary(cfg)).collect()
    }

    /// Appends to `out` (after clearing it) one counter observation per object of `update`: its
    /// track id, its `reference` point and whether its track is confirmed. Call right after
    /// [`Tracker::update`], before the next one.
    pub fn observations(
        &self,
        update: &TrackerUpdate,
        reference: ReferencePoint,
        out: &mut Vec<TrackObservation>,
    ) {
        out.clear();
        for (i, (&li, (&track_id, &confirmed))) in update
            .level_index
            .iter()
            .zip(update.track_ids.iter().zip(&update.confirmed))
            .enumerate()
        {
            if let Some(track) = self.tracks.get(li) {
                out.push(TrackObservation {
                    track_id,
                    point: reference.point(&track.last),
                    centroid: track.last.centroid,
                    confirmed,
                    merged_from: update.merged_from.get(i).copied().unwrap_or_default(),
                    split_from: update.split_from.get(i).copied().unwrap_or_default(),
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{Mask, RgbFrame};
    use crate::object::BBox;

    fn obj(index: u32, cx: f32, cy: f32, area_px: u32) -> DetectedObject {
        DetectedObject {
            index,
            bbox: BBox {
                x: (cx - 2.0).max(0.0) as u32,
                y: (cy - 2.0).max(0.0) as u32,
                width: 5,
                height: 5,
            },
            centroid: (cx, cy),
            area_px,
            mean_rgb: [100.0, 100.0, 100.0],
            mask: Mask::new(1, 1),
            patch: RgbFrame::new(1, 1),
        }
    }

    fn meta(index: u64) -> FrameMeta {
        FrameMeta {
            index,
            pts_seconds: index as f64 / 25.0,
        }
    }

    fn tracker() -> Tracker {
        Tracker::new(TrackerConfig::default()).unwrap()
    }

    #[test]
    fn default_config_is_valid_and_bad_values_are_rejected() {
        assert_eq!(TrackerConfig::default().validate(), Ok(()));
        let bad = [
            TrackerConfig {
                min_observations: 0,
                ..Default::default()
            },
            TrackerConfig {
                max_displacement_px: f32::NAN,
                ..Default::default()
            },
            TrackerConfig {
                max_displacement_px: -1.0,
                ..Default::default()
            },
            TrackerConfig {
                size_small_max_area_px: 8000,
                size_medium_max_area_px: 7000,
                ..Default::default()
            },
            TrackerConfig {
                velocity_smoothing: 0.0,
                ..Default::default()
            },
        ];
        for cfg in bad {
            assert!(cfg.validate().is_err(), "{cfg:?}");
            assert!(Tracker::new(cfg).is_err());
        }
    }

    #[test]
    fn config_round_trips_and_rejects_unknown_fields() {
        let cfg = TrackerConfig {
            max_missed_frames: 2,
            ..Default::default()
        };
        let json = serde_json::to_string(&cfg).unwrap();
        assert_eq!(serde_json::from_str::<TrackerConfig>(&json).unwrap(), cfg);
        let partial: TrackerConfig = serde_json::from_str(r#"{"min_observations": 7}"#).unwrap();
        assert_eq!(partial.min_observations, 7);
        assert_eq!(partial.max_missed_frames, DEFAULT_MAX_MISSED_FRAMES);
        assert!(serde_json::from_str::<TrackerConfig>(r#"{"max_missed": 1}"#).is_err());
    }

    #[test]
    fn ids_start_at_one_and_new_objects_get_new_ids() {
        let mut t = tracker();
        let u = t.update(
            meta(0),
            vec![obj(0, 10.0, 10.0, 50), obj(1, 100.0, 10.0, 50)],
            &[None, None],
        );
        assert_eq!(u.track_ids, vec![1, 2]);
        assert_eq!(u.matched_previous, vec![None, None]);
        assert_eq!(u.level_index, vec![0, 1]);
        let ids: Vec<u64> = t.previous_level().iter().map(|tr| tr.id).collect();
        assert_eq!(ids, vec![1, 2]);
    }

    #[test]
    fn ids_persist_across_a_missed_frame() {
        let mut t = tracker();
        t.update(meta(0), vec![obj(0, 10.0, 10.0, 50)], &[None]);
        // Frame 1: the object is not seen.
        let u1 = t.update(meta(1), vec![], &[]);
        assert!(u1.ended.is_empty());
        assert_eq!(t.previous_level()[0].missed, 1);
        // Frame 2: seen again, matched to the track.
        let u2 = t.update(meta(2), vec![obj(3, 14.0, 10.0, 50)], &[Some(0)]);
        assert_eq!(u2.track_ids, vec![1]);
        assert_eq!(u2.matched_previous, vec![Some((0, 0))]);
        let tr = &t.previous_level()[0];
        assert_eq!(tr.missed, 0);
        assert_eq!(tr.last_frame, 2);
        assert_eq!(tr.last.index, 3);
        // Velocity is per frame: 4 px over 2 frames.
        assert_eq!(tr.velocity, (2.0, 0.0));
        assert_eq!(t.predicted_centroid(0, 4), (18.0, 10.0));
    }

    #[test]
    fn tracks_end_after_the_missed_limit() {
        let cfg = TrackerConfig {
            max_missed_frames: 2,
            ..Default::default()
        };
        let mut t = Tracker::new(cfg).unwrap();
        t.update(meta(0), vec![obj(0, 10.0, 10.0, 50)], &[None]);
        assert!(t.update(meta(1), vec![], &[]).ended.is_empty());
        assert!(t.update(meta(2), vec![], &[]).ended.is_empty());
        let u = t.update(meta(3), vec![], &[]);
        assert_eq!(u.ended.len(), 1);
        let s = &u.ended[0];
        assert_eq!((s.id, s.first_frame, s.last_frame), (1, 0, 0));
        assert_eq!(s.observations, 1);
        assert!(!s.confirmed);
        assert!(t.previous_level().is_empty());
        // A later object gets a fresh id: ids are never reused.
        let u = t.update(meta(4), vec![obj(0, 10.0, 10.0, 50)], &[None]);
        assert_eq!(u.track_ids, vec![2]);
    }

    #[test]
    fn zero_missed_frames_ends_a_track_when_first_missed() {
        let cfg = TrackerConfig {
            max_missed_frames: 0,
            ..Default::default()
        };
        let mut t = Tracker::new(cfg).unwrap();
        t.update(meta(0), vec![obj(0, 10.0, 10.0, 50)], &[None]);
        assert_eq!(t.update(meta(1), vec![], &[]).ended.len(), 1);
    }

    #[test]
    fn confirmation_after_min_observations() {
        let mut t = tracker(); // min_observations = 3
        let u = t.update(meta(0), vec![obj(0, 10.0, 10.0, 50)], &[None]);
        assert_eq!(u.confirmed, vec![false]);
        let u = t.update(meta(1), vec![obj(0, 12.0, 10.0, 50)], &[Some(0)]);
        assert_eq!(u.confirmed, vec![false]);
        assert_eq!(t.confirmed(1), Some(false));
        let u = t.update(meta(2), vec![obj(0, 14.0, 10.0, 50)], &[Some(0)]);
        assert_eq!(u.confirmed, vec![true]);
        assert_eq!(t.confirmed(1), Some(true));
        // Stays confirmed through a miss.
        t.update(meta(3), vec![], &[]);
        assert_eq!(t.confirmed(1), Some(true));
        assert_eq!(t.confirmed(99), None);
    }

    #[test]
    fn min_observations_one_confirms_at_once() {
        let cfg = TrackerConfig {
            min_observations: 1,
            ..Default::default()
        };
        let mut t = Tracker::new(cfg).unwrap();
        let u = t.update(meta(0), vec![obj(0, 10.0, 10.0, 50)], &[None]);
        assert_eq!(u.confirmed, vec![true]);
    }

    #[test]
    fn path_length_area_and_size_class_in_the_summary() {
        let mut t = tracker();
        // 3-4-5 steps: (0,0) -> (3,4) -> (6,8) -> missed -> (12,16) = 5 + 5 + 10.
        t.update(meta(10), vec![obj(0, 0.0, 0.0, 100)], &[None]);
        t.update(meta(11), vec![obj(0, 3.0, 4.0, 200)], &[Some(0)]);
        t.update(meta(12), vec![obj(0, 6.0, 8.0, 2400)], &[Some(0)]);
        t.update(meta(13), vec![], &[]);
        t.update(meta(14), vec![obj(0, 12.0, 16.0, 700)], &[Some(0)]);
        let s = t.finish();
        assert_eq!(s.len(), 1);
        let s = &s[0];
        assert_eq!(s.path_length_px, 20.0);
        assert_eq!(s.observations, 4);
        assert_eq!((s.first_frame, s.last_frame), (10, 14));
        assert_eq!((s.first_pts, s.last_pts), (10.0 / 25.0, 14.0 / 25.0));
        assert_eq!(s.mean_area_px, 850.0); // (100 + 200 + 2400 + 700) / 4
        assert_eq!(s.size_class, SizeClass::Medium);
        assert!(s.confirmed);
        assert!(t.previous_level().is_empty());
    }

    #[test]
    fn size_classes_follow_the_limits() {
        let cfg = TrackerConfig::default();
        assert_eq!(
            cfg.size_class(DEFAULT_SIZE_SMALL_MAX_AREA_PX),
            SizeClass::Small
        );
        assert_eq!(
            cfg.size_class(DEFAULT_SIZE_SMALL_MAX_AREA_PX + 1),
            SizeClass::Medium
        );
        assert_eq!(
            cfg.size_class(DEFAULT_SIZE_MEDIUM_MAX_AREA_PX),
            SizeClass::Medium
        );
        assert_eq!(
            cfg.size_class(DEFAULT_SIZE_MEDIUM_MAX_AREA_PX + 1),
            SizeClass::Large
        );
    }

    #[test]
    fn velocity_is_smoothed() {
        let mut t = tracker(); // smoothing 0.5
        t.update(meta(0), vec![obj(0, 0.0, 0.0, 50)], &[None]);
        t.update(meta(1), vec![obj(0, 4.0, 0.0, 50)], &[Some(0)]);
        assert_eq!(t.previous_level()[0].velocity, (4.0, 0.0));
        t.update(meta(2), vec![obj(0, 6.0, 2.0, 50)], &[Some(0)]);
        // 0.5 * (2, 2) + 0.5 * (4, 0)
        assert_eq!(t.previous_level()[0].velocity, (3.0, 1.0));
    }

    #[test]
    fn gating_around_the_predicted_centroid() {
        let cfg = TrackerConfig {
            max_displacement_px: 40.0,
            ..TrackerConfig::default()
        };
        let mut t = Tracker::new(cfg).unwrap();
        t.update(meta(0), vec![obj(0, 100.0, 100.0, 50)], &[None]);
        t.update(meta(1), vec![obj(0, 110.0, 100.0, 50)], &[Some(0)]);
        // Predicted at frame 2: (120, 100); the radius is inclusive.
        assert!(!t.is_plausible(0, &obj(0, 150.0, 130.0, 50), 2)); // 42.4 px away
        assert!(t.is_plausible(0, &obj(0, 144.0, 132.0, 50), 2)); // 40 px away
        assert!(t.is_plausible(0, &obj(0, 160.0, 100.0, 50), 2));
        assert!(!t.is_plausible(0, &obj(0, 161.0, 100.0, 50), 2));
        assert!(t.is_plausible(0, &obj(0, 80.0, 100.0, 50), 2));
        assert!(!t.is_plausible(0, &obj(0, 79.0, 100.0, 50), 2));
        // Without the prediction the last centroid (110, 100) would accept 79 px.
        assert!(!t.is_plausible(5, &obj(0, 120.0, 100.0, 50), 2));
    }

    #[test]
    fn bad_assignments_start_new_tracks() {
        let mut t = tracker();
        t.update(meta(0), vec![obj(0, 10.0, 10.0, 50)], &[None]);
        // Two objects claim track 0, a third names a track that does not exist, a fourth has
        // no entry at all.
        let u = t.update(
            meta(1),
            vec![
                obj(0, 11.0, 10.0, 50),
                obj(1, 12.0, 10.0, 50),
                obj(2, 13.0, 10.0, 50),
                obj(3, 14.0, 10.0, 50),
            ],
            &[Some(0), Some(0), Some(7)],
        );
        assert_eq!(u.track_ids, vec![1, 2, 3, 4]);
        assert_eq!(u.matched_previous, vec![Some((0, 0)), None, None, None]);
        assert_eq!(t.previous_level().len(), 4);
    }

    #[test]
    fn level_index_points_at_the_object_after_removals() {
        let cfg = TrackerConfig {
            max_missed_frames: 0,
            ..Default::default()
        };
        let mut t = Tracker::new(cfg).unwrap();
        t.update(
            meta(0),
            vec![obj(0, 10.0, 10.0, 50), obj(1, 50.0, 10.0, 50)],
            &[None, None],
        );
        // Track 1 (index 0) is missed and ends; track 2 continues; one new object.
        let u = t.update(
            meta(1),
            vec![obj(0, 90.0, 10.0, 50), obj(1, 52.0, 10.0, 50)],
            &[None, Some(1)],
        );
        assert_eq!(u.ended.len(), 1);
        assert_eq!(u.ended[0].id, 1);
        assert_eq!(u.track_ids, vec![3, 2]);
        for (i, &li) in u.level_index.iter().enumerate() {
            let tr = &t.previous_level()[li];
            assert_eq!(tr.id, u.track_ids[i]);
            assert_eq!(tr.last.index, i as u32);
        }
        let mut obs = Vec::new();
        t.observations(&u, ReferencePoint::Centroid, &mut obs);
        assert_eq!(
            obs,
            vec![
                TrackObservation::new(3, (90.0, 10.0), false),
                TrackObservation::new(2, (52.0, 10.0), false),
            ]
        );
    }

    fn boxed(index: u32, x: u32, y: u32, w: u32, h: u32) -> DetectedObject {
        DetectedObject {
            bbox: BBox {
                x,
                y,
                width: w,
                height: h,
            },
            ..obj(index, (x + w / 2) as f32, (y + h / 2) as f32, w * h)
        }
    }

    #[test]
    fn new_tracks_name_the_tracks_they_merged_from_or_split_off() {
        let mut t = tracker();
        // Two confirmed vehicles moving down side by side, plus an unconfirmed blob.
        for f in 0..3u64 {
            let y = 10 + 4 * f as u32;
            let asg = if f == 0 {
                vec![None, None]
            } else {
                vec![Some(0), Some(1)]
            };
            t.update(
                meta(f),
                vec![boxed(0, 10, y, 10, 10), boxed(1, 24, y, 10, 10)],
                &asg,
            );
        }
        t.update(meta(3), vec![boxed(0, 60, 60, 4, 4)], &[None]);
        // Frame 4: one blob holding both predicted centroids (and the unconfirmed blob's).
        let u = t.update(meta(4), vec![boxed(0, 8, 20, 30, 16)], &[None]);
        assert_eq!(u.track_ids, vec![4]);
        assert_eq!(u.merged_from[0].as_slice(), &[1, 2]);
        assert!(u.split_from[0].is_empty());
        // Frame 5: the blob continues and a new object appears inside its previous box.
        let u = t.update(
            meta(5),
            vec![boxed(0, 8, 24, 20, 14), boxed(1, 30, 26, 6, 6)],
            &[Some(3), None],
        );
        assert_eq!(u.track_ids, vec![4, 5]);
        assert!(u.merged_from.iter().all(|p| p.is_empty()));
        assert!(u.split_from[0].is_empty());
        assert_eq!(u.split_from[1].as_slice(), &[4]);
        let mut obs = Vec::new();
        t.observations(&u, ReferencePoint::Centroid, &mut obs);
        assert_eq!(obs[1].split_from.as_slice(), &[4]);
        assert_eq!(obs[1].centroid, (33.0, 29.0));
    }

    #[test]
    fn finish_ends_all_in_id_order() {
        let mut t = tracker();
        t.update(
            meta(0),
            vec![obj(0, 10.0, 10.0, 50), obj(1, 50.0, 10.0, 50)],
            &[None, None],
        );
        t.update(meta(1), vec![obj(0, 200.0, 10.0, 50)], &[None]);
        let ids: Vec<u64> = t.finish().iter().map(|s| s.id).collect();
        assert_eq!(ids, vec![1, 2, 3]);
        assert!(t.finish().is_empty());
    }

    #[test]
    fn update_into_reuses_the_buffer_and_matches_update() {
        let mut a = tracker();
        let mut b = tracker();
        let mut out = TrackerUpdate::default();
        for f in 0..12u64 {
            let objs = if f % 5 == 4 {
                vec![]
            } else {
                vec![obj(0, f as f32 * 2.0, 5.0, 40), obj(1, 90.0, f as f32, 40)]
            };
            let asg: Vec<Option<usize>> = (0..objs.len())
                .map(|i| (i < a.previous_level().len()).then_some(i))
                .collect();
            let expected = a.update(meta(f), objs.clone(), &asg);
            b.update_into(meta(f), objs, &asg, &mut out);
            assert_eq!(out, expected, "frame {f}");
        }
    }

    #[test]
    fn same_input_same_output() {
        let run = || {
            let mut t = tracker();
            let mut log = Vec::new();
            for f in 0..30u64 {
                let x = f as f32 * 3.0;
                let mut objs = vec![obj(0, x, 20.0, 60)];
                let mut asg = vec![if f == 0 { None } else { Some(0) }];
                if f % 4 == 0 {
                    objs.push(obj(1, 300.0 - x, 80.0, 400));
                    asg.push(None);
                }
                // Drop the first object every 7th frame to exercise misses.
                if f % 7 == 3 {
                    objs.remove(0);
                    asg.remove(0);
                }
                let n_prev = t.previous_level().len();
                let asg: Vec<Option<usize>> =
                    asg.into_iter().map(|a| a.filter(|&i| i < n_prev)).collect();
                log.push(t.update(meta(f), objs, &asg));
            }
            (log, t.finish())
        };
        assert_eq!(run(), run());
    }
}
