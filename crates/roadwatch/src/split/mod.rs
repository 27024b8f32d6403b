//! Splitting merged vehicles (roadwatch addition, issue 9 point 4): a blob that holds several
//! vehicles is cut into one object per vehicle before the association, so that each keeps its
//! track, identity and count.
//!
//! Two cases, tried in this order for each object of a frame ([`Splitter::split`]):
//! 1. **Tracks merged into one blob.** The predicted centroids of two or more confirmed tracks
//!    (not fragments, seen within the last [`MAX_MISSED_FRAMES`] frames) lie inside the object's
//!    box, their predicted boxes overlap by less than half along the axis they are spread on, and
//!    the object is larger than the largest of them: it is cut between each pair of neighbouring
//!    predicted boxes, at the least foreground row (or column) near half way between their
//!    facing edges. Each part is then matched like any object, so each track goes on with its
//!    own part.
//! 2. **Vehicles that arrive merged.** The object is at least [`TrackerConfig::split_min_ratio`]
//!    times as long along the direction of travel as one vehicle at that place
//!    ([`SizeModel`], learned from tracks seen alone there) and no wider than
//!    [`MAX_ACROSS_RATIO`] vehicles across it: it is cut at the joints of its foreground
//!    profile (a valley, else a step in width) found one vehicle after the other, each between
//!    half and 1.6 vehicles from the last. A lorry, whose profile has neither, stays whole.
//!
//! Objects that are neither stay as the paper made them; the extra work is a few comparisons
//! per object and a profile only for a suspicious one.
//!
//! [`TrackerConfig::split_min_ratio`]: crate::track::TrackerConfig::split_min_ratio

mod cut;
mod size_model;
#[cfg(test)]
mod tests;
mod valley;

pub use size_model::{
    CELL_HEIGHT_PX, CELL_WIDTH_PX, Expected, MIN_SAMPLES, SAMPLES_PER_CELL, SizeModel,
};

use crate::object::{BBox, DetectedObject};
use crate::track::Track;
use cut::{cut_object, profile};
use serde::{Deserialize, Serialize};
use valley::{joint_cuts, valley_cuts};

/// The axis an object is cut along: [`Axis::Rows`] cuts between rows (vehicles one behind the
/// other down the image), [`Axis::Columns`] between columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Axis {
    /// Cuts between rows.
    Rows,
    /// Cuts between columns.
    Columns,
}

/// Most frames a track may have gone unseen and still claim its part of a blob (roadwatch
/// choice: a vehicle hidden for a frame or two in the blob's flicker is still there).
pub const MAX_MISSED_FRAMES: u32 = 2;
/// Least observations of a track for it to claim a part of a blob, or to teach the size model
/// (roadwatch choice: past the 3 frames of confirmation, the box has settled).
pub const MIN_TRACK_OBSERVATIONS: u32 = 3;
/// Least length left, in vehicles expected there, for one more cut of a blob of vehicles that
/// arrive merged (roadwatch choice: what remains after the last cut is one vehicle, up to one
/// and a half).
pub const MIN_REST_VEHICLES: f32 = 1.5;
/// Widest a vehicle that arrives merged may be across the direction of travel, relative to one
/// vehicle there (roadwatch choice: a blob wider than that spans two lanes and is not cut along).
pub const MAX_ACROSS_RATIO: f32 = 1.6;
/// Most parts an object that arrives merged is cut into (roadwatch choice: platoons of 3, with
/// one spare).
pub const MAX_PARTS: usize = 4;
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
    /// Scratch: a profile.
    profile: Vec<u32>,
    /// Objects cut so far, and the parts they were cut into.
    stats: (u64, u64),
}

/// A confirmed track's predicted box inside a blob: centre along and across the axis, extent
/// along it.
#[derive(Debug, Clone, Copy)]
struct Claim {
    centre: (f32, f32),
    size: (f32, f32),
    area: u32,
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
        for o in &objects {
            self.extent.0 = self.extent.0.max(o.bbox.x + o.bbox.width);
            self.extent.1 = self.extent.1.max(o.bbox.y + o.bbox.height);
        }
        if !self.enabled {
            self.cut.resize(objects.len(), false);
            return objects;
        }
        let mut out = Vec::with_capacity(objects.len());
        for o in objects {
            let parts = self
                .by_tracks(&o, tracks, frame)
                .or_else(|| self.by_size(&o));
            match parts {
                Some(parts) => {
                    self.stats.0 += 1;
                    self.stats.1 += parts.len() as u64;
                    for p in parts {
                        self.cut.push(true);
                        out.push(p);
                    }
                }
                None => {
                    self.cut.push(false);
                    out.push(o);
                }
            }
        }
        for (i, o) in out.iter_mut().enumerate() {
            o.index = i as u32;
        }
        out
    }

    /// Case 1: the parts of `o` claimed by the tracks predicted inside it.
    fn by_tracks(
        &mut self,
        o: &DetectedObject,
        tracks: &[Track],
        frame: u64,
    ) -> Option<Vec<DetectedObject>> {
        let mut claims: Vec<Claim> = Vec::new();
        for t in tracks {
            if !t.confirmed
                || t.fragment_of.is_some()
                || t.missed > MAX_MISSED_FRAMES
                || t.observations < MIN_TRACK_OBSERVATIONS
            {
                continue;
            }
            let c = t.predicted_centroid(frame);
            if contains(&o.bbox, c) {
                claims.push(Claim {
                    centre: c,
                    size: (t.last.bbox.width as f32, t.last.bbox.height as f32),
                    area: t.last.area_px,
                });
            }
        }
        if claims.len() < 2 {
            return None;
        }
        let largest = claims.iter().map(|c| c.area).max().unwrap_or(0);
        if (o.area_px as f32) < 1.2 * largest as f32 {
            return None;
        }
        let n = claims.len() as f32;
        let spread = |f: &dyn Fn(&Claim) -> f32| {
            let lo = claims.iter().map(f).fold(f32::MAX, f32::min);
            let hi = claims.iter().map(f).fold(f32::MIN, f32::max);
            hi - lo
        };
        let mean_w = claims.iter().map(|c| c.size.0).sum::<f32>() / n;
        let mean_h = claims.iter().map(|c| c.size.1).sum::<f32>() / n;
        let axis = if spread(&|c| c.centre.1) / mean_h.max(1.0)
            >= spread(&|c| c.centre.0) / mean_w.max(1.0)
        {
            Axis::Rows
        } else {
            Axis::Columns
        };
        let along = |c: &Claim| match axis {
            Axis::Rows => (c.centre.1, c.size.1),
            Axis::Columns => (c.centre.0, c.size.0),
        };
        claims.sort_by(|a, b| along(a).0.total_cmp(&along(b).0));
        let origin = match axis {
            Axis::Rows => o.bbox.y,
            Axis::Columns => o.bbox.x,
        } as f32;
        let mut targets = Vec::with_capacity(claims.len() - 1);
        let mut window = f32::MAX;
        for pair in claims.windows(2) {
            let ((ca, la), (cb, lb)) = (along(&pair[0]), along(&pair[1]));
            if cb - ca < 0.5 * (la + lb) / 2.0 {
                return None; // two tracks on one vehicle
            }
            // Centroids are in pixel indices: a box's edges are half its length and half a
            // pixel from them.
            targets.push(((ca + la / 2.0) + (cb - lb / 2.0)) / 2.0 + 0.5 - origin);
            window = window.min(0.25 * la.min(lb));
        }
        profile(&o.mask, axis, &mut self.profile);
        let cuts = valley_cuts(&self.profile, &targets, window.max(1.0), 1.0)?;
        cut_object(o, axis, &cuts).ok().flatten()
    }

    /// Case 2: the parts of `o`, vehicles that arrived merged, by the size of one vehicle there.
    fn by_size(&mut self, o: &DetectedObject) -> Option<Vec<DetectedObject>> {
        let e = self.model.expected(o.centroid)?;
        let axis = e.travel;
        let (length, across, across_expected) = match axis {
            Axis::Rows => (o.bbox.height as f32, o.bbox.width as f32, e.width),
            Axis::Columns => (o.bbox.width as f32, o.bbox.height as f32, e.height),
        };
        let expected = e.along(axis);
        if expected < 4.0
            || length < self.min_ratio * expected
            || across > MAX_ACROSS_RATIO * across_expected
        {
            return None;
        }
        profile(&o.mask, axis, &mut self.profile);
        let mut cuts = joint_cuts(&self.profile, expected, MIN_REST_VEHICLES);
        cuts.truncate(MAX_PARTS - 1);
        if cuts.is_empty() {
            return None;
        }
        cut_object(o, axis, &cuts).ok().flatten()
    }

    /// Teaches the size model the objects of the last update that are whole vehicles on their
    /// own: not cut, of confirmed moving tracks that are not fragments, clear of the frame's
    /// edges. `level_index[i]` is object `i`'s track in `tracks` (the tracker's level after the
    /// update).
    pub fn learn(&mut self, tracks: &[Track], level_index: &[usize]) {
        if !self.enabled {
            return;
        }
        for (i, &li) in level_index.iter().enumerate() {
            let Some(t) = tracks.get(li) else { continue };
            let b = t.last.bbox;
            let (vx, vy) = t.velocity;
            if self.cut.get(i).copied().unwrap_or(true)
                || !t.confirmed
                || t.fragment_of.is_some()
                || t.observations < MIN_TRACK_OBSERVATIONS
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

/// Whether `(x, y)` lies inside `b`.
fn contains(b: &BBox, (x, y): (f32, f32)) -> bool {
    x >= b.x as f32 && y >= b.y as f32 && x < (b.x + b.width) as f32 && y < (b.y + b.height) as f32
}
