//! Splitting merged vehicles (roadwatch addition, issue 9 point 4): a blob that holds several
//! vehicles is cut into one object per vehicle before the association, so that each keeps its
//! track, identity and count.
//!
//! First, the front and rear of one vehicle that the segmentation found apart are joined again
//! (`join.rs`: one behind the other in its lane, each under 0.7 of a vehicle there by the size
//! model, or by the one track predicted between them, and not held apart by two tracks). Then two
//! cases, tried in this order for each object of a frame ([`Splitter::split`]):
//! 1. **Tracks merged into one blob.** The predicted centroids of two or more tracks lie inside
//!    the object's box (confirmed tracks, not fragments, seen within the last
//!    [`MAX_MISSED_FRAMES`] frames; or tracks holding a part of an object cut before, confirmed
//!    or not, so that a cut once made is kept while they stay apart and codec noise in one frame
//!    does not undo it). Each track's box is placed where its last object's own pixels fit the
//!    blob best, within [`PLACE_RADIUS_PX`] of its prediction, so that a cut kept frame after
//!    frame follows the vehicles, not the drift of velocities measured on earlier cuts. Their
//!    boxes overlap by at most [`MAX_CLAIM_OVERLAP`] of the smaller: each of the object's pixels
//!    goes to the track whose box is nearest, so that vehicles merged side by side (two lanes),
//!    nose to tail or corner to corner each keep their own pixels; pixels farther than
//!    [`REST_MARGIN`] from every box, if they make at least [`MIN_REST_PART_RATIO`] of a
//!    vehicle, are a part of their own (a vehicle that joined the blob unseen). The object must
//!    be [`MIN_MERGED_AREA_RATIO`] times the largest part claimed in it (not the largest last
//!    object, which may itself have been two vehicles merged). Each part is then matched like any
//!    object, so each track goes on with its own part. A part claimed by a track that has held
//!    a part of an object cut by size (case 2) is tried by size again: the first cut of vehicles
//!    that arrived merged may have found only some of their joints (measured 2026-12-21: the
//!    platoons 5.7% / 6.8% -> 4.1% / 5.1% off; trying every track's part again instead cut a
//!    tanker lorry of `webcam_tunnelligure.mp4` into cab and tank, 10 counted of 9), from
//!    [`MIN_AGAIN_RATIO`] vehicles long.
//! 2. **Vehicles that arrive merged.** The object is at least [`TrackerConfig::split_min_ratio`]
//!    vehicles long along the direction of travel, each half of it measured by one vehicle
//!    where that half lies ([`SizeModel`], learned from tracks seen alone there: under
//!    perspective the near vehicle of a pair is the longer), longer than a long vehicle there by
//!    [`MIN_OVER_LONG`] of a vehicle, clear of the frame's borders the traffic crosses, and on
//!    average no wider than [`MAX_ACROSS_RATIO`] vehicles across it: it is cut at the joints of its foreground
//!    profile (a valley, else a step in width or both edges moved sideways) found one vehicle after the other, each between
//!    half and 1.6 vehicles from the last, each part on average at least
//!    [`MIN_PART_ACROSS_RATIO`] of a vehicle across. A lorry, whose profile has neither, stays whole. Such a cut is made only
//!    once the same place of the image has asked for it in [`MIN_EVIDENCE_FRAMES`] frames in a
//!    row (a blob overlapping the last frame's asking blob by half the smaller box at least),
//!    with both ends of the blob moving alike since the run began ([`MIN_END_MOTION_RATIO`]):
//!    a joint that codec noise opens in one frame and not the next cuts nothing, so the same
//!    traffic read from JPEG frames or from an H.264 copy is cut the same way, and a vehicle
//!    that drags a trail (a ghost where it passed) is not cut from it.
//!
//! Objects that are neither stay as the paper made them; the extra work is a few comparisons
//! per object and a profile only for a suspicious one.
//!
//! [`TrackerConfig::split_min_ratio`]: crate::track::TrackerConfig::split_min_ratio

mod cut;
mod join;
mod place;
mod size_model;
#[cfg(test)]
mod tests;
mod valley;

pub use join::{MAX_JOINED_LENGTH, MAX_PIECE_GAP, MAX_PIECE_LENGTH, MIN_PIECE_SHARE};
pub use size_model::{
    CELL_HEIGHT_PX, CELL_WIDTH_PX, Expected, LONG_QUANTILE, MIN_SAMPLES, SAMPLES_PER_CELL,
    SizeModel,
};

use crate::object::{BBox, DetectedObject};
use crate::track::Track;
use cut::{cut_object, edges, partition_object, profile};
use place::Placer;
use serde::{Deserialize, Serialize};
use valley::joint_cuts;

/// The axis an object is cut along: [`Axis::Rows`] cuts between rows (vehicles one behind the
/// other down the image), [`Axis::Columns`] between columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Axis {
    /// Cuts between rows.
    Rows,
    /// Cuts between columns.
    Columns,
}

impl Axis {
    /// The axis of a motion `(vx, vy)`: rows unless it is more horizontal than vertical.
    fn of_motion((vx, vy): (f32, f32)) -> Self {
        if vy.abs() >= vx.abs() {
            Axis::Rows
        } else {
            Axis::Columns
        }
    }

    /// The extent of `b` along this axis, pixels.
    fn extent(self, b: &BBox) -> u32 {
        match self {
            Axis::Rows => b.height,
            Axis::Columns => b.width,
        }
    }
}

/// Most frames a track may have gone unseen and still claim its part of a blob (roadwatch
/// choice: a vehicle hidden for a frame or two in the blob's flicker is still there).
pub const MAX_MISSED_FRAMES: u32 = 2;
/// Least observations of a track for it to claim a part of a blob, or to teach the size model
/// (roadwatch choice: past the 3 frames of confirmation, the box has settled).
pub const MIN_TRACK_OBSERVATIONS: u32 = 3;
/// Least area of a blob, relative to the largest last object of the tracks predicted inside it,
/// for it to be cut between them (roadwatch choice: two vehicles are more than one and a fifth of
/// the larger; a vehicle that only grew is not).
pub const MIN_MERGED_AREA_RATIO: f32 = 1.2;
/// Most overlap of two tracks' predicted boxes, over the smaller, for them to be two vehicles in
/// one blob (roadwatch choice: more is one vehicle followed twice).
pub const MAX_CLAIM_OVERLAP: f32 = 0.5;
/// Least foreground of a blob inside a track's predicted box, relative to the track's last
/// object, for the track to claim a part of the blob (roadwatch choice: half of the vehicle at
/// least is where it is predicted).
pub const MIN_CLAIM_COVER: f32 = 0.5;
/// Least part of a blob cut by its tracks, relative to the last object of the track it goes to
/// (roadwatch choice: less, and the vehicle is hidden or gone; the blob stays whole).
pub const MIN_PART_AREA_RATIO: f32 = 0.3;
/// Distance from the nearest predicted box, relative to its smaller side, beyond which a pixel
/// of a blob cut by its tracks belongs to none of them (roadwatch choice: predictions are good to
/// a quarter of a vehicle).
pub const REST_MARGIN: f32 = 0.25;
/// Least area of the pixels of a blob far from every predicted box ([`REST_MARGIN`]), relative to
/// the smallest of the tracks' last objects, for them to be a part of their own (roadwatch
/// choice: half a vehicle; less is a shadow or the blob's fringe, given to the nearest track).
pub const MIN_REST_PART_RATIO: f32 = 0.5;
/// Most shift, pixels along each axis, of a track's last object from its predicted place in a
/// blob cut by its tracks, searched for where its own colours fit the blob best (roadwatch
/// choice: predictions of vehicles followed for a few frames are good to a few pixels).
pub const PLACE_RADIUS_PX: i32 = 3;
/// Colour difference counted for a pixel of a track's last object placed off the blob, over the
/// three channels (roadwatch choice: as much as a channel can differ, so the object's shape in
/// the blob weighs as much as its colours).
const OFF_BLOB_COST: u64 = 255;
/// Label flag of a pixel far from every predicted box.
const FAR: u8 = 0x80;
/// Least length left, in vehicles expected there, for one more cut of a blob of vehicles that
/// arrive merged (roadwatch choice: what remains after the last cut is one vehicle, up to one
/// and a half).
pub const MIN_REST_VEHICLES: f32 = 1.5;
/// Widest a vehicle that arrives merged may be across the direction of travel on average (its
/// area over its length), relative to one vehicle's box there (roadwatch choice: a blob wider
/// than that spans two lanes and is not cut along. Measured by the box until 2026-12-21, which on
/// the slanted lanes of the platoon scenes refused three merged vehicles whose box is widened by
/// the slant over their length: platoons 13.1% / 21.2% -> 9.0% / 18.6% off by the mean width).
pub const MAX_ACROSS_RATIO: f32 = 1.6;
/// Least length, in vehicles there, of a part held by a track that has held a part of a cut by
/// size for it to be cut by size again (roadwatch choice: the blob it came from held several
/// vehicles already, and the size model's median vehicle is a car where vans and cars mix.
/// Measured 2026-12-21, seventeenth session: two vans of a platoon were 1.78 median vehicles
/// long, under `split_min_ratio`'s 1.8, and one went uncounted; platoons down 4.1% -> 3.3% off,
/// the same at 1.5, every other generalisation condition, the scorecard and the goldens
/// unchanged).
pub const MIN_AGAIN_RATIO: f32 = 1.6;
/// Most parts an object that arrives merged is cut into (roadwatch choice: platoons of 3, with
/// one spare).
pub const MAX_PARTS: usize = 4;
/// Frames in a row a blob must ask for a cut by the size of one vehicle before it is cut
/// (roadwatch choice: on CDnet highway's JPEG frames and H.264 copies, the joints opened by codec
/// noise last one or two frames, those between two vehicles many; at 30 fps three frames are
/// 0.1 s, a few pixels of travel).
pub const MIN_EVIDENCE_FRAMES: u32 = 3;
/// Least mean extent across the direction of travel (area over length along it) of each part
/// of a blob cut by the size of one vehicle, relative to one vehicle there (roadwatch choice: a
/// sliver of a blob's fringe, a fifth of a vehicle wide, is no vehicle).
pub const MIN_PART_ACROSS_RATIO: f32 = 0.5;
/// Least overlap of two boxes, over the smaller, for a blob to be where the last frame's blob
/// asked for a cut (roadwatch choice: vehicles move a small part of their length a frame).
const MIN_EVIDENCE_OVERLAP: f32 = 0.5;
/// Least length of a blob cut by the size of one vehicle beyond a long lone vehicle seen at its
/// place ([`Expected::long`]), in vehicles expected there (roadwatch choice: far away, where a
/// car is 8 to 15 px long, one long car with the fringe of its blob is 1.8 times the median car,
/// and no platoon; two vehicles are a long one and half of another at least).
pub const MIN_OVER_LONG: f32 = 0.5;
/// Least motion, pixels, of the end of a blob that moved more since it first asked for a cut by
/// size, for the motion of its other end to tell vehicles from a trail (roadwatch choice: a
/// pixel or two is the jitter of a blob's edge).
pub const MIN_END_MOTION_PX: u32 = 2;
/// Least motion of the end of a blob that moved less since it first asked for a cut by size,
/// relative to the other end's (roadwatch choice: vehicles of a platoon move together, their
/// blob growing only with the perspective; a vehicle that drags a trail behind it, a ghost left
/// where it passed, moves its front alone. Two cars nose to tail coming down the near half of
/// highway_bgslibrary.avi move their rear end a third as far as their front: 0.5 refused them
/// and the rear car went uncounted at y170).
pub const MIN_END_MOTION_RATIO: f32 = 0.25;
/// Least motion of a track teaching the size model, pixels per frame (roadwatch choice: the
/// slowest far-away cars of CDnet highway move 0.7 px per frame; ghosts and flicker stand).
pub const MIN_TEACHING_SPEED_PX: f32 = 0.3;

/// Cuts merged vehicles apart and learns what one vehicle looks like where; see the
/// [module docs](self).
#[derive(Debug, Clone, Default)]
pub struct Splitter {
    enabled: bool,
    min_ratio: f32,
    model: SizeModel,
    /// Largest right and bottom box edges seen: the frame's size as far as objects show it.
    extent: (u32, u32),
    /// Whether each object of the last [`Splitter::split`] is a part of a cut object.
    cut: Vec<bool>,
    /// Whether each object of the last [`Splitter::split`] is a part of an object cut by size.
    cut_by_size: Vec<bool>,
    /// Scratch: a profile.
    profile: Vec<u32>,
    /// Scratch: the two edges of its rows or columns, interleaved.
    edges: Vec<f32>,
    /// Scratch: the part of each pixel of a blob cut by its tracks.
    labels: Vec<u8>,
    /// Scratch of [`Placer::place`].
    placer: Placer,
    /// Ids of the alive tracks that hold a part of a cut object (increasing): a cut once made is
    /// kept while they stay apart, since they may claim their parts of a blob before they are
    /// confirmed.
    kept: Vec<u64>,
    /// Ids of the alive tracks that have held a part of an object cut by size (increasing): a
    /// vehicle that arrived merged may hold more vehicles than its first cut showed joints for.
    sized: Vec<u64>,
    /// Objects cut so far, and the parts they were cut into.
    stats: (u64, u64),
    /// The blobs of the last frame that asked for a cut by size, with the frames in a row that
    /// their place has asked ([`MIN_EVIDENCE_FRAMES`]) and the blob that asked first in that run.
    asked: Vec<(BBox, u32, BBox)>,
    /// Scratch: this frame's asking blobs.
    asking: Vec<(BBox, u32, BBox)>,
    /// Frame of `asked`.
    asked_frame: Option<u64>,
}

/// A track's predicted box inside a blob: its centre and size (pixel-centre coordinates), and the
/// area of its last object.
#[derive(Debug, Clone, Copy)]
struct Claim {
    centre: (f32, f32),
    size: (f32, f32),
    area: u32,
}

impl Claim {
    /// How far pixel `p` is from this box: its distance to the box, pixels, or inside it a
    /// negative value the larger the nearer the centre (relative to the box's size), so that the
    /// least rank wins.
    fn rank(&self, (x, y): (f32, f32)) -> f32 {
        let (hx, hy) = (self.size.0 / 2.0, self.size.1 / 2.0);
        let (ax, ay) = ((x - self.centre.0).abs(), (y - self.centre.1).abs());
        let (ox, oy) = ((ax - hx).max(0.0), (ay - hy).max(0.0));
        if ox > 0.0 || oy > 0.0 {
            ox.hypot(oy)
        } else {
            (ax / hx.max(0.5)).max(ay / hy.max(0.5)) - 1.0
        }
    }

    /// The intersection of the two boxes over the smaller one, 0..=1.
    fn overlap(&self, other: &Claim) -> f32 {
        let inter = |a: f32, la: f32, b: f32, lb: f32| {
            ((a + la / 2.0).min(b + lb / 2.0) - (a - la / 2.0).max(b - lb / 2.0)).max(0.0)
        };
        let i = inter(self.centre.0, self.size.0, other.centre.0, other.size.0)
            * inter(self.centre.1, self.size.1, other.centre.1, other.size.1);
        let smaller = (self.size.0 * self.size.1).min(other.size.0 * other.size.1);
        if smaller <= 0.0 { 1.0 } else { i / smaller }
    }
}

impl Splitter {
    /// A splitter that cuts when `enabled`, a vehicle that arrives merged when it is at least
    /// `min_ratio` vehicles long.
    pub fn new(enabled: bool, min_ratio: f32) -> Self {
        Self {
            enabled,
            min_ratio,
            ..Self::default()
        }
    }

    /// Objects cut and parts made so far.
    pub fn stats(&self) -> (u64, u64) {
        self.stats
    }

    /// Whether each object of the last [`Splitter::split`] is a part of a cut object.
    pub fn was_cut(&self) -> &[bool] {
        &self.cut
    }

    /// The size model learned so far.
    pub fn model(&self) -> &SizeModel {
        &self.model
    }

    /// The objects of frame `frame` with each merged blob replaced by its parts, numbered `0..`
    /// in order; `tracks` is the tracker's previous level.
    pub fn split(
        &mut self,
        objects: Vec<DetectedObject>,
        tracks: &[Track],
        frame: u64,
    ) -> Vec<DetectedObject> {
        self.cut.clear();
        self.cut_by_size.clear();
        for o in &objects {
            self.extent.0 = self.extent.0.max(o.bbox.x + o.bbox.width);
            self.extent.1 = self.extent.1.max(o.bbox.y + o.bbox.height);
        }
        if !self.enabled {
            self.cut.resize(objects.len(), false);
            self.cut_by_size.resize(objects.len(), false);
            return objects;
        }
        // Forget the tracks that have ended (both lists are in increasing id order).
        for ids in [&mut self.kept, &mut self.sized] {
            ids.retain(|id| tracks.binary_search_by_key(id, |t| t.id).is_ok());
        }
        // The last frame's asking blobs count only for the very next frame.
        if self.asked_frame.and_then(|f| f.checked_add(1)) != Some(frame) {
            self.asked.clear();
        }
        self.asking.clear();
        let objects = self.join_pieces(objects, tracks, frame);
        let mut out = Vec::with_capacity(objects.len());
        for o in objects {
            if let Some((parts, holders)) = self.by_tracks(&o, tracks, frame) {
                self.stats.0 += 1;
                for (p, holder) in parts.into_iter().zip(holders) {
                    // The part of a vehicle that arrived merged may hold more than one: its
                    // first cut by size found only some of the joints.
                    let again = holder
                        .filter(|id| self.sized.binary_search(id).is_ok())
                        .and_then(|_| self.by_size(&p, self.min_ratio.min(MIN_AGAIN_RATIO)));
                    let by_size = again.is_some();
                    for q in again.unwrap_or_else(|| vec![p]) {
                        self.stats.1 += 1;
                        self.cut.push(true);
                        self.cut_by_size.push(by_size);
                        out.push(q);
                    }
                }
            } else if let Some(parts) = self.by_size(&o, self.min_ratio) {
                self.stats.0 += 1;
                self.stats.1 += parts.len() as u64;
                for p in parts {
                    self.cut.push(true);
                    self.cut_by_size.push(true);
                    out.push(p);
                }
            } else {
                self.cut.push(false);
                self.cut_by_size.push(false);
                out.push(o);
            }
        }
        for (i, o) in out.iter_mut().enumerate() {
            o.index = i as u32;
        }
        std::mem::swap(&mut self.asked, &mut self.asking);
        self.asked_frame = Some(frame);
        out
    }

    /// Whether track `t` may claim a part of a blob (or hold a piece apart): seen within the last
    /// [`MAX_MISSED_FRAMES`] frames, and followed alone ([`followed_alone`]) or holding a part of
    /// a cut kept.
    fn may_claim(&self, t: &Track) -> bool {
        t.missed <= MAX_MISSED_FRAMES
            && (self.kept.binary_search(&t.id).is_ok() || followed_alone(t))
    }

    /// `objects` with each pair that is the front and rear of one vehicle ([`join::pieces_of_one`],
    /// by the size of one vehicle where they lie) joined into one object, unless a track is held
    /// by each of them (two vehicles followed apart, or the parts of a cut kept).
    fn join_pieces(
        &mut self,
        mut objects: Vec<DetectedObject>,
        tracks: &[Track],
        frame: u64,
    ) -> Vec<DetectedObject> {
        // A piece at the frame's border is cut by it: its length is not its own.
        let (ex, ey) = self.extent;
        let at_border =
            |o: &BBox| o.x == 0 || o.y == 0 || o.x + o.width >= ex || o.y + o.height >= ey;
        let mut i = 0;
        while i < objects.len() {
            let mut joined = false;
            for j in i + 1..objects.len() {
                let (a, b) = (&objects[i], &objects[j]);
                if at_border(&a.bbox)
                    || at_border(&b.bbox)
                    || !join::one_behind_other(&a.bbox, &b.bbox)
                {
                    continue;
                }
                let area = (a.area_px + b.area_px).max(1) as f32;
                let centre = (
                    (a.centroid.0 * a.area_px as f32 + b.centroid.0 * b.area_px as f32) / area,
                    (a.centroid.1 * a.area_px as f32 + b.centroid.1 * b.area_px as f32) / area,
                );
                // One vehicle's length there, and a long one's: from the size model, else from
                // the one track predicted between the pieces (its last object, whole; both).
                let one = match self.model.expected(centre) {
                    Some(e) => Some((e.travel, e.along(e.travel), e.long(e.travel))),
                    None => {
                        let union = a.bbox.union(&b.bbox);
                        let mut inside = tracks.iter().filter(|t| {
                            t.missed <= MAX_MISSED_FRAMES
                                && followed_alone(t)
                                && contains(&union, t.predicted_centroid(frame))
                        });
                        match (inside.next(), inside.next()) {
                            (Some(t), None) => {
                                let axis = Axis::of_motion(t.velocity);
                                let l = axis.extent(&t.last.bbox) as f32;
                                Some((axis, l, l))
                            }
                            _ => None,
                        }
                    }
                };
                let Some((axis, length, long)) = one else {
                    continue;
                };
                if length < 4.0 || !join::pieces_of_one(&a.bbox, &b.bbox, axis, length, long) {
                    continue;
                }
                let held = |o: &DetectedObject| {
                    tracks.iter().any(|t| {
                        self.may_claim(t) && contains(&o.bbox, t.predicted_centroid(frame))
                    })
                };
                if held(a) && held(b) {
                    continue;
                }
                if let Ok(o) = join::join(a, b) {
                    objects[i] = o;
                    objects.remove(j);
                    joined = true;
                    break;
                }
            }
            if !joined {
                i += 1;
            }
        }
        for (k, o) in objects.iter_mut().enumerate() {
            o.index = k as u32;
        }
        objects
    }

    /// Notes that `b` asks for a cut by size along `axis` in this frame; whether its place has
    /// asked in [`MIN_EVIDENCE_FRAMES`] frames in a row now, with both ends of the blob moving
    /// alike since the run began ([`moved_alike`]).
    fn ask(&mut self, b: BBox, axis: Axis) -> bool {
        let before = self
            .asked
            .iter()
            .filter(|(a, _, _)| a.overlap_of_smaller(&b) >= MIN_EVIDENCE_OVERLAP)
            .max_by_key(|&&(_, n, _)| n)
            .map(|&(_, n, first)| (n, first));
        let (n, first) = before.map_or((1, b), |(n, first)| (n.saturating_add(1), first));
        self.asking.push((b, n, first));
        n >= MIN_EVIDENCE_FRAMES && moved_alike(&first, &b, axis)
    }

    /// Case 1: the parts of `o` claimed by the tracks predicted inside it: each pixel of the blob
    /// goes to the track whose predicted box is nearest (inside two or more, the one whose centre
    /// is nearest relative to its size), so that vehicles merged side by side, nose to tail or
    /// corner to corner each keep their own pixels. With the parts, the id of the track each is
    /// claimed by (`None` for pixels far from every track, a vehicle of their own).
    fn by_tracks(
        &mut self,
        o: &DetectedObject,
        tracks: &[Track],
        frame: u64,
    ) -> Option<(Vec<DetectedObject>, Vec<Option<u64>>)> {
        let mut claims: Vec<(Claim, usize)> = Vec::new();
        for (ti, t) in tracks.iter().enumerate() {
            if !self.may_claim(t) {
                continue;
            }
            let c = t.predicted_centroid(frame);
            if contains(&o.bbox, c) {
                let b = t.last.bbox;
                // The last box moved by the prediction, in pixel-centre coordinates.
                let (dx, dy) = (c.0 - t.last.centroid.0, c.1 - t.last.centroid.1);
                let x0 = b.x as f32 - 0.5 + dx;
                let y0 = b.y as f32 - 0.5 + dy;
                claims.push((
                    Claim {
                        centre: (x0 + b.width as f32 / 2.0, y0 + b.height as f32 / 2.0),
                        size: (b.width as f32, b.height as f32),
                        area: t.last.area_px,
                    },
                    ti,
                ));
            }
        }
        if claims.len() < 2 {
            return None;
        }
        // Each track's box where its own pixels fit the blob best, near its prediction.
        for (c, ti) in claims.iter_mut() {
            let last = &tracks[*ti].last;
            let (hw, hh) = (c.size.0 / 2.0, c.size.1 / 2.0);
            let corner = (
                (c.centre.0 - hw + 0.5).round() as i32,
                (c.centre.1 - hh + 0.5).round() as i32,
            );
            let (sx, sy) = self.placer.place(o, last, corner);
            if (sx, sy) != (0, 0) {
                c.centre = (
                    (corner.0 + sx) as f32 - 0.5 + hw,
                    (corner.1 + sy) as f32 - 0.5 + hh,
                );
            }
        }
        // A track is there only if the blob covers its predicted box about as much as its last
        // object filled its own box (a track of flicker or a vehicle gone claims nothing).
        claims.retain(|(c, _)| (cover(o, c) as f32) >= MIN_CLAIM_COVER * c.area as f32);
        let mut holders: Vec<Option<u64>> =
            claims.iter().map(|&(_, ti)| Some(tracks[ti].id)).collect();
        let claims: Vec<Claim> = claims.into_iter().map(|(c, _)| c).collect();
        if claims.len() < 2 || claims.len() > MAX_PARTS {
            return None;
        }
        for (i, a) in claims.iter().enumerate() {
            for b in &claims[i + 1..] {
                if a.overlap(b) > MAX_CLAIM_OVERLAP {
                    return None; // two tracks on one vehicle
                }
            }
        }
        let (w, h) = o.mask.size();
        self.labels.clear();
        self.labels.resize((w * h) as usize, 0);
        let n = claims.len();
        // Pixels near a predicted box, and pixels far from every one, by their nearest box.
        let (mut near, mut far) = ([0u32; MAX_PARTS], [0u32; MAX_PARTS]);
        for y in 0..h {
            for x in 0..w {
                if o.mask.get(x, y) == 0 {
                    continue;
                }
                let p = ((o.bbox.x + x) as f32, (o.bbox.y + y) as f32);
                let (k, r) = claims
                    .iter()
                    .map(|c| c.rank(p))
                    .enumerate()
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((0, 0.0));
                let away = r > REST_MARGIN * claims[k].size.0.min(claims[k].size.1);
                self.labels[(y * w + x) as usize] = k as u8 | if away { FAR } else { 0 };
                if away {
                    far[k] += 1;
                } else {
                    near[k] += 1;
                }
            }
        }
        // Enough pixels far from every track: a vehicle no track holds yet, a part of its own.
        let smallest = claims.iter().map(|c| c.area).min().unwrap_or(0);
        let rest: u32 = far.iter().sum();
        let own_part = rest > 0 && rest as f32 >= MIN_REST_PART_RATIO * smallest as f32;
        for l in self.labels.iter_mut() {
            if *l & FAR != 0 {
                *l = if own_part { n as u8 } else { *l & !FAR };
            }
        }
        // A track whose vehicle is not there (hidden, or gone) claims little: no cut.
        let part = |k: usize| near[k] + if own_part { 0 } else { far[k] };
        if claims
            .iter()
            .enumerate()
            .any(|(k, c)| (part(k) as f32) < MIN_PART_AREA_RATIO * c.area as f32)
        {
            return None;
        }
        // The blob is more than the largest part claimed in it (not the largest last object,
        // which may itself have been two vehicles merged): a vehicle that only grew is not cut.
        let largest = (0..n)
            .map(part)
            .chain(own_part.then_some(rest))
            .max()
            .unwrap_or(0);
        if (o.area_px as f32) < MIN_MERGED_AREA_RATIO * largest as f32 {
            return None;
        }
        if own_part {
            holders.push(None);
        }
        let parts = partition_object(o, &self.labels, n + usize::from(own_part))
            .ok()
            .flatten()?;
        Some((parts, holders))
    }

    /// Case 2: the parts of `o`, vehicles that arrived merged, by the size of one vehicle there,
    /// if it is at least `min_ratio` vehicles long.
    fn by_size(&mut self, o: &DetectedObject, min_ratio: f32) -> Option<Vec<DetectedObject>> {
        let e = self.model.expected(o.centroid)?;
        let axis = e.travel;
        let (length, across_expected) = match axis {
            Axis::Rows => (o.bbox.height as f32, e.width),
            Axis::Columns => (o.bbox.width as f32, e.height),
        };
        // The blob's mean extent across the travel (its area over its length): on a lane that
        // slants across the image a platoon's box is wider than one vehicle's by the slant over
        // its length, its body is not.
        let across = o.area_px as f32 / length.max(1.0);
        let expected = e.along(axis);
        if expected < 4.0
            || length < e.long(axis) + MIN_OVER_LONG * expected
            || across > MAX_ACROSS_RATIO * across_expected
        {
            return None; // most blobs, one vehicle each, end here
        }
        // How many vehicles long the blob is: each half by one vehicle's length where it lies
        // (the near half of a merged pair is the longer one).
        let halves = cut::half_centroids(o, axis).map(|c| {
            self.model
                .expected(c)
                .map_or(expected, |h| h.along(axis))
                .max(1.0)
        });
        if length / 2.0 / halves[0] + length / 2.0 / halves[1] < min_ratio {
            return None;
        }
        // A blob at the border the traffic crosses is cut by it (a vehicle entering, or the ghost
        // of its entry beside it): its length there is not that of the vehicles it holds.
        let b = o.bbox;
        let at_border = match axis {
            Axis::Rows => b.y == 0 || b.y + b.height >= self.extent.1,
            Axis::Columns => b.x == 0 || b.x + b.width >= self.extent.0,
        };
        if at_border {
            return None;
        }
        profile(&o.mask, axis, &mut self.profile);
        edges(&o.mask, axis, &mut self.edges);
        let mut cuts = joint_cuts(&self.profile, &self.edges, expected, MIN_REST_VEHICLES);
        cuts.truncate(MAX_PARTS - 1);
        if cuts.is_empty() {
            return None;
        }
        let parts = cut_object(o, axis, &cuts).ok().flatten()?;
        // Each part's mean extent across: its area over its length along the travel.
        let thin = parts.iter().any(|p| {
            let along = axis.extent(&p.bbox);
            (p.area_px as f32 / along.max(1) as f32) < MIN_PART_ACROSS_RATIO * across_expected
        });
        if thin {
            return None;
        }
        // Only a place that has asked for it frames in a row is cut.
        self.ask(o.bbox, axis).then_some(parts)
    }

    /// Notes the tracks that hold the parts of the objects cut in the last [`Splitter::split`]
    /// (their cut is kept, see [`Splitter::split`]), and teaches the size model the objects of the
    /// last update that are whole vehicles on their own: not cut, of confirmed moving tracks that are not fragments, clear of the frame's
    /// edges. `level_index[i]` is object `i`'s track in `tracks` (the tracker's level after the
    /// update).
    pub fn learn(&mut self, tracks: &[Track], level_index: &[usize]) {
        if !self.enabled {
            return;
        }
        for (i, &li) in level_index.iter().enumerate() {
            let Some(t) = tracks.get(li) else { continue };
            for (flags, ids) in [
                (&self.cut, &mut self.kept),
                (&self.cut_by_size, &mut self.sized),
            ] {
                if flags.get(i).copied().unwrap_or(false) {
                    if let Err(k) = ids.binary_search(&t.id) {
                        ids.insert(k, t.id);
                    }
                }
            }
            let b = t.last.bbox;
            let (vx, vy) = t.velocity;
            if self.cut.get(i).copied().unwrap_or(true)
                || !followed_alone(t)
                || vx.hypot(vy) < MIN_TEACHING_SPEED_PX
                || b.x == 0
                || b.y == 0
                || b.x + b.width >= self.extent.0
                || b.y + b.height >= self.extent.1
            {
                continue;
            }
            let centre = (
                b.x as f32 + b.width as f32 / 2.0,
                b.y as f32 + b.height as f32 / 2.0,
            );
            self.model
                .observe(t.id, centre, b.width, b.height, t.velocity);
        }
    }
}

/// Whether both ends along `axis` of a blob that was `first` and is `now` moved alike: each by at
/// most [`MIN_END_MOTION_PX`], or the same way with the lesser motion at least
/// [`MIN_END_MOTION_RATIO`] of the greater.
fn moved_alike(first: &BBox, now: &BBox, axis: Axis) -> bool {
    let ends = |b: &BBox| match axis {
        Axis::Rows => (b.y as i64, (b.y + b.height) as i64),
        Axis::Columns => (b.x as i64, (b.x + b.width) as i64),
    };
    let ((a0, a1), (b0, b1)) = (ends(first), ends(now));
    let (d0, d1) = (b0 - a0, b1 - a1);
    let (lo, hi) = (d0.abs().min(d1.abs()), d0.abs().max(d1.abs()));
    if hi <= MIN_END_MOTION_PX as i64 {
        return true;
    }
    d0.signum() == d1.signum() && lo as f32 >= MIN_END_MOTION_RATIO * hi as f32
}

/// Foreground pixels of `o` inside the predicted box of `c`.
fn cover(o: &DetectedObject, c: &Claim) -> u32 {
    let (w, h) = o.mask.size();
    let local = |centre: f32, size: f32, origin: u32, extent: u32| {
        let lo = (centre - size / 2.0 - origin as f32 + 0.5).ceil().max(0.0) as u32;
        let hi = ((centre + size / 2.0 - origin as f32 + 0.5).floor().max(0.0) as u32).min(extent);
        (lo.min(extent), hi)
    };
    let (x0, x1) = local(c.centre.0, c.size.0, o.bbox.x, w);
    let (y0, y1) = local(c.centre.1, c.size.1, o.bbox.y, h);
    let mut n = 0;
    for y in y0..y1 {
        n += o.mask.row(y)[x0 as usize..x1.max(x0) as usize]
            .iter()
            .filter(|&&v| v != 0)
            .count() as u32;
    }
    n
}

/// Whether track `t` follows a vehicle of its own: confirmed, no fragment, and past
/// [`MIN_TRACK_OBSERVATIONS`].
fn followed_alone(t: &Track) -> bool {
    t.confirmed && t.fragment_of.is_none() && t.observations >= MIN_TRACK_OBSERVATIONS
}

/// Whether `(x, y)` lies inside `b`.
fn contains(b: &BBox, (x, y): (f32, f32)) -> bool {
    x >= b.x as f32 && y >= b.y as f32 && x < (b.x + b.width) as f32 && y < (b.y + b.height) as f32
}
