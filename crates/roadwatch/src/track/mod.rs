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

mod config;
#[cfg(test)]
mod highway;
mod parents;
mod state;
#[cfg(test)]
mod tests;

pub use config::{
    DEFAULT_FRAGMENT_FRAMES, DEFAULT_MAX_DISPLACEMENT_PX, DEFAULT_MAX_MISSED_FRAMES,
    DEFAULT_MIN_OBSERVATIONS, DEFAULT_SIZE_MEDIUM_MAX_AREA_PX, DEFAULT_SIZE_SMALL_MAX_AREA_PX,
    DEFAULT_SPLIT_MERGED, DEFAULT_SPLIT_MIN_RATIO, DEFAULT_VELOCITY_SMOOTHING, TrackerConfig,
};
pub use parents::MERGE_MARGIN_PX;
pub use state::Track;

use crate::config::ConfigError;
use crate::frame::FrameMeta;
use crate::object::{BBox, DetectedObject};
use crate::observation::{Parents, ReferencePoint, TrackObservation};
use crate::records::TrackSummary;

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
    /// Size of the frames the objects come from, if told ([`Tracker::set_frame_size`]).
    frame: Option<(u32, u32)>,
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
            frame: None,
        })
    }

    /// Tells the tracker the size of the frames its objects come from, so that it knows their
    /// right and bottom borders too ([`Track::motion_distance`], [`Track::has_left`]).
    pub fn set_frame_size(&mut self, width: u32, height: u32) {
        self.frame = Some((width, height));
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

    /// Distance of `object`, seen in frame `frame_index`, from the prediction of
    /// `previous_level()[track_index]` ([`Track::motion_distance`]), pixels.
    ///
    /// # Panics
    /// If `track_index >= previous_level().len()` (a caller bug, like slice indexing).
    pub fn motion_distance(
        &self,
        track_index: usize,
        object: &DetectedObject,
        frame_index: u64,
    ) -> f32 {
        self.tracks[track_index].motion_distance(object, frame_index, self.frame)
    }

    /// Whether `object`, seen in frame `frame_index`, may continue `previous_level()[track_index]`:
    /// its centroid lies within `max_displacement_px` of the track's predicted centroid, and the
    /// track is not predicted to have left the frame through the border it was last seen at
    /// ([`Track::has_left`]: missed for a frame or two as it went, it would take the blob of the
    /// next vehicle of its lane reaching that border). The integrator never scores pairs that fail
    /// this. `false` for an out-of-range index.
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
        dx * dx + dy * dy <= r * r && !track.has_left(frame_index, self.frame)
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
        self.begin(objects.len(), assignment, out);
        for (i, object) in objects.into_iter().enumerate() {
            let target = assignment
                .get(i)
                .copied()
                .flatten()
                .filter(|&t| t < n_prev && !self.taken[t]);
            let t = match target {
                Some(t) => self.continue_track(t, meta, object, out),
                None => self.start_track(meta, object, out),
            };
            out.track_ids.push(self.tracks[t].id);
            out.confirmed.push(self.tracks[t].countable());
            out.level_index.push(t);
        }
        self.name_parents(n_prev, meta, out);
        self.age_missed(n_prev, meta, out);
    }

    /// Clears `out` and the scratch buffers for a frame of `n_objects` objects, and notes the
    /// previous boxes of the tracks `assignment` continues.
    fn begin(&mut self, n_objects: usize, assignment: &[Option<usize>], out: &mut TrackerUpdate) {
        self.taken.clear();
        self.taken.resize(self.tracks.len(), false);
        out.track_ids.clear();
        out.matched_previous.clear();
        out.confirmed.clear();
        out.level_index.clear();
        out.ended.clear();
        out.merged_from.clear();
        out.split_from.clear();
        self.continued.clear();
        self.parents.clear();
        for &target in assignment.iter().take(n_objects) {
            if let Some(track) = target.and_then(|k| self.tracks.get(k)) {
                self.parents.push((track.id, track.last.bbox));
            }
        }
    }

    /// Continues previous-level track `t` with `object` (a fragment that has lived long enough
    /// becomes a vehicle of its own); returns `t`.
    fn continue_track(
        &mut self,
        t: usize,
        meta: FrameMeta,
        object: DetectedObject,
        out: &mut TrackerUpdate,
    ) -> usize {
        self.taken[t] = true;
        let track = &mut self.tracks[t];
        out.matched_previous
            .push(Some((track.last_frame, track.last.index)));
        self.continued.push((track.id, object.bbox));
        track.observe(meta, object, &self.cfg);
        if track.fragment_of.is_some() && track.observations >= self.cfg.fragment_frames {
            track.fragment_of = None;
        }
        t
    }

    /// Starts a new track with `object`, a fragment of the continued track whose previous box
    /// holds its centroid if there is one; returns its index.
    fn start_track(
        &mut self,
        meta: FrameMeta,
        object: DetectedObject,
        out: &mut TrackerUpdate,
    ) -> usize {
        let id = self.next_id;
        self.next_id += 1;
        let parent = parents::fragment_parent(&self.parents, &object);
        let mut track = Track::start(id, meta, object, self.cfg.min_observations);
        track.fragment_of = parent;
        self.tracks.push(track);
        out.matched_previous.push(None);
        self.tracks.len() - 1
    }

    /// Fills [`TrackerUpdate::merged_from`] and [`TrackerUpdate::split_from`] for every object:
    /// the parents of the new tracks (at `n_prev..`), nothing for continuing ones.
    fn name_parents(&self, n_prev: usize, meta: FrameMeta, out: &mut TrackerUpdate) {
        for &t in &out.level_index {
            let (merged, split) = if t >= n_prev {
                let old = &self.tracks[..n_prev];
                parents::parents_of(
                    &self.tracks[t].last,
                    old,
                    &self.taken,
                    &self.parents,
                    meta.index,
                )
            } else {
                (Parents::default(), Parents::default())
            };
            out.merged_from.push(merged);
            out.split_from.push(split);
        }
    }

    /// Ages the tracks not continued and ends those past the limit (old tracks only: new ones sit
    /// at `n_prev..` and were all observed), into `out.ended`. An unconfirmed track predicted
    /// inside an object that continued another track was a fragment of that object (a vehicle
    /// split for a frame or two): it ends now, so the two never take turns at the same vehicle.
    /// So does a track predicted to have left the frame through the border it was last seen at
    /// ([`Track::has_left`]).
    fn age_missed(&mut self, n_prev: usize, meta: FrameMeta, out: &mut TrackerUpdate) {
        let mut ended_any = false;
        for (track, &taken) in self.tracks[..n_prev].iter_mut().zip(&self.taken) {
            if !taken {
                track.missed = track.missed.saturating_add(1);
                if parents::merged_back(track, &self.continued, meta.index)
                    || track.has_left(meta.index, self.frame)
                {
                    track.missed = self.cfg.max_missed_frames.saturating_add(1);
                }
                if track.missed > self.cfg.max_missed_frames {
                    out.ended.push(track.summary(&self.cfg));
                    ended_any = true;
                }
            }
        }
        if ended_any {
            self.remove_ended(out);
        }
    }

    /// Removes the tracks past the missed limit, keeping `out.level_index` pointing at the same
    /// tracks; a fragment whose parent has ended is the vehicle now.
    fn remove_ended(&mut self, out: &mut TrackerUpdate) {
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
                    centre: crate::observation::box_centre(&track.last),
                    confirmed,
                    merged_from: update.merged_from.get(i).copied().unwrap_or_default(),
                    split_from: update.split_from.get(i).copied().unwrap_or_default(),
                    cut: false,
                });
            }
        }
    }
}
