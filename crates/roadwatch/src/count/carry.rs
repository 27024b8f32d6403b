//! Vehicles carried by tracks: a track carries the vehicles it holds (one, several after a merge,
//! none once they have moved on), hands them on through merges and splits, takes them back after a
//! passing contact (reclaim) and gives them back when it ends. See the rules in the
//! [module docs](super).

use super::crossing::{CountingLine, FRESH, LineState, Status, inherited};
use crate::frame::FrameMeta;
use crate::observation::TrackObservation;
use std::collections::HashMap;

/// Least distance between where a vehicle was first seen and where its track was last seen for
/// the vehicle to move on to a track born from that one (a merge or a re-birth), pixels.
///
/// roadwatch choice: a vehicle has travelled from where it entered the view, while a flickering
/// background blob (leaves, a sign, a compression artefact) that a vehicle drives over stays
/// within a few pixels of where it appeared and must not be carried along as a vehicle; 5 px is
/// about eight frames of the slowest car on CDnet highway.
pub const MIN_VEHICLE_TRAVEL_PX: f32 = 5.0;

/// Least mean speed of a vehicle's centroid since it was first seen for the vehicle to move on to
/// a track born from its track, pixels per frame.
///
/// roadwatch choice, measured on CDnet highway at 320x240: the slowest cars, far away at the top
/// of the view, move about 0.7 px per frame, while a background blob that grows or flickers where
/// a vehicle passes drifts by 0.3 px per frame or less.
pub const MIN_VEHICLE_SPEED_PX: f32 = 0.5;

/// Net travel, pixels, beyond which a path is a vehicle's whatever its mean speed: one followed for
/// a long time while it crawled far away or stood in a queue, then merged with another.
///
/// roadwatch choice: eight times [`MIN_VEHICLE_TRAVEL_PX`], more than a car's length at 320x240;
/// a flickering or growing background blob does not travel that far. Measured 2026-12-21 on
/// highway_bgslibrary.avi: a vehicle followed 155 frames from the top of the view (65 px at
/// 0.42 px a frame) was left behind when its blob was re-born with the car behind it, which then
/// went uncounted at y110 (27 -> 28 of 28, event F1 0.945 -> 0.964; 20 px gives the same);
/// the rest of the scorecard, the generalisation suite and the goldens unchanged.
pub const MIN_VEHICLE_FAR_TRAVEL_PX: f32 = 40.0;

/// One vehicle as carried by one track: its path against every line.
#[derive(Debug, Clone)]
pub(super) struct Carried {
    /// The vehicle: the id of the track it was first seen as.
    vehicle: u64,
    /// The track it moved on from last (the track it was first seen as if it never moved).
    from: u64,
    /// Previous reference point of the vehicle's path.
    pub(super) prev: (f32, f32),
    /// Frame of `prev`.
    pub(super) prev_meta: FrameMeta,
    /// Centroid where the vehicle was first seen.
    pub(super) origin: (f32, f32),
    /// Frame index where the vehicle was first seen.
    origin_frame: u64,
    /// Latest reference point of the vehicle while it was the only one of its track: where it
    /// was last seen on its own, for its lane when it passes a line inside a merged blob or on
    /// the step that moves it on to another track.
    pub(super) alone: (f32, f32),
    /// Whether the vehicle moved on to its track in this observation (its path jumps).
    pub(super) jumped: bool,
    /// Latest centroid of the vehicle's path.
    centroid: (f32, f32),
    /// Latest middle of the vehicle on its path (`None` right after it moved on to another
    /// track): see [`Carried::middle`].
    pub(super) prev_centre: Option<(f32, f32)>,
    /// Reference point minus box centre when the vehicle was last seen on its own.
    offset: (f32, f32),
    /// The path against each line, in line order.
    pub(super) lines: Vec<LineState>,
}

/// Moves the vehicles of `from` that satisfy `pred` to the end of `to`, both in their order.
fn move_where(
    from: &mut Vec<Carried>,
    mut pred: impl FnMut(&Carried) -> bool,
    to: &mut Vec<Carried>,
) {
    let mut k = 0;
    while k < from.len() {
        if pred(&from[k]) {
            to.push(from.remove(k));
        } else {
            k += 1;
        }
    }
}

impl Carried {
    /// Where the middle of the vehicle is when its track's reference point is at `p`: the box
    /// centre while it is alone in its track, and inside a merged blob the reference point less
    /// the offset it had when last seen on its own (a merged blob's box centre lies between the
    /// vehicles, not on either).
    pub(super) fn middle(&self, p: (f32, f32)) -> (f32, f32) {
        (p.0 - self.offset.0, p.1 - self.offset.1)
    }

    /// The vehicle's path goes on from `point` at `meta` (it moved to another track): no half-seen
    /// meeting with a line is carried over the jump.
    fn restart_at(&mut self, point: (f32, f32), meta: FrameMeta) {
        self.prev = point;
        self.prev_meta = meta;
        self.prev_centre = None;
        for ls in &mut self.lines {
            ls.meeting = None;
        }
    }

    /// Whether some line has not seen this vehicle pass yet (a passage waiting for the middle
    /// of the vehicle to reach the line has been seen).
    fn open(&self) -> bool {
        self.lines
            .iter()
            .any(|l| matches!(l.status, Status::Open | Status::Pending(_)))
    }

    /// Whether the path up to frame `now` looks like a vehicle's: it has travelled at least
    /// [`MIN_VEHICLE_TRAVEL_PX`] from where it was first seen, at [`MIN_VEHICLE_SPEED_PX`] or
    /// more on average, or at least [`MIN_VEHICLE_FAR_TRAVEL_PX`] at any speed, unlike a
    /// flickering or growing background blob.
    fn travelled(&self, now: u64) -> bool {
        let (x, y) = self.centroid;
        let (x0, y0) = self.origin;
        let net = (x - x0).hypot(y - y0);
        let frames = now.saturating_sub(self.origin_frame).max(1) as f32;
        net >= MIN_VEHICLE_TRAVEL_PX
            && (net >= MIN_VEHICLE_SPEED_PX * frames || net >= MIN_VEHICLE_FAR_TRAVEL_PX)
    }
}

/// What the counter keeps of one track.
#[derive(Debug, Clone)]
pub(super) struct TrackState {
    /// Latest observed reference point.
    last: (f32, f32),
    /// Frame of `last`.
    last_meta: FrameMeta,
    /// The vehicles this track carries: usually one, several after a merge, none once they have
    /// moved on to the track it merged into.
    pub(super) carried: Vec<Carried>,
}

impl TrackState {
    /// The track was last seen at reference point `p` in frame `meta`.
    pub(super) fn seen_at(&mut self, p: (f32, f32), meta: FrameMeta) {
        self.last = p;
        self.last_meta = meta;
    }

    /// The paths of the vehicles carried go on from reference point `p`, centroid `c` and box
    /// centre `b` of frame `meta`; a vehicle alone in its track (not `merged`) was last seen on
    /// its own there.
    pub(super) fn paths_move_to(
        &mut self,
        p: (f32, f32),
        (c, b): ((f32, f32), (f32, f32)),
        meta: FrameMeta,
        merged: bool,
    ) {
        for v in &mut self.carried {
            if !merged {
                v.alone = p;
                v.offset = (p.0 - b.0, p.1 - b.1);
            }
            v.jumped = false;
            v.prev = p;
            v.prev_meta = meta;
            v.centroid = c;
            v.prev_centre = Some(v.middle(p));
        }
    }
}

/// The tracks the counter holds state for, by id, with the vehicles they carry.
#[derive(Debug, Clone, Default)]
pub(super) struct Tracks {
    map: HashMap<u64, TrackState>,
}

impl Tracks {
    /// Number of tracks held.
    pub(super) fn len(&self) -> usize {
        self.map.len()
    }

    /// The state of the track of `obs`, seen in frame `meta` with counting `lines` (the mean frame
    /// duration so far `frame_seconds`): made
    /// when the track is seen for the first time (see [`Tracks::born`]), and given back the
    /// vehicles it lost if it carries none (see [`Tracks::reclaim`]).
    pub(super) fn observed(
        &mut self,
        obs: &TrackObservation,
        meta: FrameMeta,
        lines: &[CountingLine],
        frame_seconds: f64,
    ) -> &mut TrackState {
        if !self.map.contains_key(&obs.track_id) {
            let carried = self.born(obs, meta, lines, frame_seconds);
            self.map.insert(
                obs.track_id,
                TrackState {
                    last: obs.point,
                    last_meta: meta,
                    carried,
                },
            );
        }
        if self.map[&obs.track_id].carried.is_empty() {
            self.reclaim(obs.track_id);
        }
        self.map
            .get_mut(&obs.track_id)
            .expect("the track's state was made above")
    }

    /// A track whose vehicles moved on to a track born from it is seen again: the merge was a
    /// passing contact, and the vehicles not counted yet come back to it from wherever they are.
    /// Each remembers the track it came back from, which may in turn take it back when it is
    /// seen again without a vehicle (a pair of vehicles that merge and part more than once).
    fn reclaim(&mut self, track_id: u64) {
        let mut back: Vec<Carried> = Vec::new();
        for (&id, state) in self.map.iter_mut() {
            if id == track_id {
                continue;
            }
            let first = back.len();
            move_where(
                &mut state.carried,
                |v| v.from == track_id && v.open(),
                &mut back,
            );
            for v in &mut back[first..] {
                v.from = id;
            }
        }
        if let Some(own) = self.map.get_mut(&track_id) {
            // Map order is arbitrary: restore a deterministic one.
            back.sort_by_key(|v| (v.origin_frame, v.vehicle));
            for mut v in back {
                v.restart_at(own.last, own.last_meta);
                own.carried.push(v);
            }
        }
    }

    /// The vehicles a track seen for the first time carries: every vehicle of the tracks it
    /// merged from (they move on to it, their paths continuing from where those tracks were last
    /// seen); else one vehicle of a track it split off that carries several (a merged blob coming
    /// apart; its path starts here), a vehicle still to be counted first; else a vehicle of its
    /// own (with a path against each of the `lines`), which has passed the lines its parent's
    /// vehicle passed if it was born beyond them from a part of a cut blob ([`Tracks::inherit`]).
    fn born(
        &mut self,
        obs: &TrackObservation,
        meta: FrameMeta,
        lines: &[CountingLine],
        frame_seconds: f64,
    ) -> Vec<Carried> {
        let mut carried = self.merged_vehicles(obs, meta);
        // Vehicles all counted already may be a re-birth, but also a vehicle that has just left
        // beside a new one: the new track gets a vehicle of its own too (born beyond the lines,
        // a re-born vehicle passes nothing).
        let mut own = !carried.iter().any(Carried::open);
        if carried.is_empty() {
            if let Some(v) = self.split_vehicle(obs, meta) {
                carried.push(v);
                own = false;
            }
        }
        if own {
            let mut v = Carried {
                vehicle: obs.track_id,
                from: obs.track_id,
                prev: obs.point,
                prev_meta: meta,
                origin: obs.centroid,
                origin_frame: meta.index,
                alone: obs.point,
                jumped: false,
                centroid: obs.centroid,
                prev_centre: Some(obs.centre),
                offset: (obs.point.0 - obs.centre.0, obs.point.1 - obs.centre.1),
                lines: vec![FRESH; lines.len()],
            };
            if obs.cut {
                self.inherit(&mut v, obs, meta, lines, frame_seconds);
            }
            carried.push(v);
        }
        carried
    }

    /// A vehicle `v` of its own born in `obs` (frame `meta`) from a part of a blob the splitter
    /// cut, beyond a line that a vehicle of the track it split off came from or passed: it crossed
    /// the line inside that track's blob, unseen, and its path starts with that passage pending
    /// ([`inherited`]), timed by its parent's motion at `frame_seconds` a frame.
    fn inherit(
        &self,
        v: &mut Carried,
        obs: &TrackObservation,
        meta: FrameMeta,
        lines: &[CountingLine],
        frame_seconds: f64,
    ) {
        for id in obs.split_from.as_slice() {
            // The parent's vehicles, and those that moved on from it in this frame (to the
            // track of another part), in a deterministic order.
            let mut parents: Vec<&Carried> = self
                .map
                .iter()
                .flat_map(|(tid, t)| {
                    t.carried
                        .iter()
                        .filter(move |pv| tid == id || pv.from == *id)
                })
                .filter(|pv| pv.travelled(meta.index))
                .collect();
            parents.sort_by_key(|pv| (pv.origin_frame, pv.vehicle));
            for pv in parents {
                let frames = pv.prev_meta.index.saturating_sub(pv.origin_frame).max(1) as f32;
                let velocity = (
                    (pv.centroid.0 - pv.origin.0) / frames,
                    (pv.centroid.1 - pv.origin.1) / frames,
                );
                for (li, line) in lines.iter().enumerate() {
                    if v.lines[li] != FRESH {
                        continue;
                    }
                    if let Some(state) = inherited(
                        line,
                        &pv.lines[li],
                        velocity,
                        (obs.point, obs.centre),
                        (meta, pv.origin_frame),
                        frame_seconds,
                    ) {
                        v.lines[li] = state;
                    }
                }
            }
        }
    }

    /// The vehicles that move on from the tracks `obs` merged from, in parent order: those that
    /// have travelled like a vehicle by frame `meta`.
    fn merged_vehicles(&mut self, obs: &TrackObservation, meta: FrameMeta) -> Vec<Carried> {
        let mut carried: Vec<Carried> = Vec::new();
        for id in obs.merged_from.as_slice() {
            if let Some(parent) = self.map.get_mut(id) {
                let first = carried.len();
                move_where(
                    &mut parent.carried,
                    |v| v.travelled(meta.index),
                    &mut carried,
                );
                for v in &mut carried[first..] {
                    v.from = *id;
                    v.jumped = true;
                }
            }
        }
        carried
    }

    /// The vehicle `obs` takes from the first track it split off that carries several: one still
    /// to be counted first, else the last; its path starts at `obs` in frame `meta`.
    fn split_vehicle(&mut self, obs: &TrackObservation, meta: FrameMeta) -> Option<Carried> {
        for id in obs.split_from.as_slice() {
            let Some(parent) = self.map.get_mut(id) else {
                continue;
            };
            if parent.carried.len() > 1 {
                let k = parent
                    .carried
                    .iter()
                    .position(Carried::open)
                    .unwrap_or(parent.carried.len() - 1);
                let mut v = parent.carried.remove(k);
                v.from = *id;
                v.restart_at(obs.point, meta);
                return Some(v);
            }
        }
        None
    }

    /// Forgets track `id`, which ended, and returns the vehicles it drops. A vehicle still to be
    /// counted goes back to the track it moved on from, if that track is alive again without a
    /// vehicle (the merge was a passing contact).
    pub(super) fn end(&mut self, id: u64) -> Vec<Carried> {
        let Some(state) = self.map.remove(&id) else {
            return Vec::new();
        };
        let mut dropped = Vec::new();
        for mut v in state.carried {
            match self.map.get_mut(&v.from) {
                Some(own) if own.carried.is_empty() && v.open() => {
                    v.restart_at(own.last, own.last_meta);
                    own.carried.push(v);
                }
                _ => dropped.push(v),
            }
        }
        dropped
    }
}
