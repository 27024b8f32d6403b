//! Counting lines: a track is counted once per line when its reference point passes from one side
//! to the other.
//!
//! [`Counter`] follows each track's reference point ([`ReferencePoint`]) against every
//! [`CountingLine`] and reports a [`Crossing`] under rules meant to fix the commonest complaints
//! about traffic counters:
//! - a track is counted **at most once per line**, so stop-and-go traffic, a vehicle that turns
//!   back or a blob that flickers at the line adds nothing;
//! - only **confirmed** tracks count; a passage made while the track was still unconfirmed is
//!   reported when it gets confirmed, with the frame and time of the actual passage (unless the
//!   track went back over the line before that: no net passage, nothing pending);
//! - a passage is a move from one side to the other **beyond `hysteresis_px`** from the line on
//!   both sides, so jitter on the line never counts, and its point (where the path meets the
//!   line) must lie **within the segment**, extended by nothing;
//! - the side a track is first seen on (beyond the hysteresis band) is where it starts: a track
//!   born beyond the line, e.g. from a blob that split, has passed nothing;
//! - the direction of a passage must agree with the **net motion of the centroid** since the
//!   vehicle was first seen (by at least `hysteresis_px`), so a box whose bottom edge jumps over
//!   the line while the blob stays where it is (a blob shrinking to a fragment, an artefact
//!   reaching the edge of the view) counts nothing.
//!
//! Tracks carry **vehicles**, and a vehicle is counted at most once per line whatever happens to
//! its tracks. A new track gets a vehicle of its own, except:
//! - a track born from a merge or a re-birth (its first box holds the predicted centroid of
//!   tracks not continued in that frame, [`TrackObservation::merged_from`]) carries their
//!   vehicles on, each continuing its path from where its track was last seen: two vehicles merged
//!   into one blob are both counted when the blob passes the line, and a track re-born inside the
//!   hysteresis band keeps the side its vehicle came from. Only vehicles that have moved like one
//!   ([`MIN_VEHICLE_TRAVEL_PX`], [`MIN_VEHICLE_SPEED_PX`]) move on: a
//!   flickering background blob that a vehicle drives over stays behind. If every vehicle carried
//!   on has been counted everywhere already, the track gets a vehicle of its own as well (a new
//!   vehicle beside one that has just left);
//! - a track split off a track carrying several vehicles ([`TrackObservation::split_from`], a
//!   merged blob coming apart) takes one of them, one still to be counted first;
//! - a track whose vehicles moved on and that is seen again without any takes back those not
//!   counted yet (the merge was a passing contact), and a track that ends gives them back to the
//!   track they came from if that one is alive again without a vehicle.
//!
//! The lane comes from where the path meets the line (fraction along `start -> end` against the
//! lane boundaries), the direction from the side crossed towards (see [`CountingLine`]).

use crate::config::{ConfigError, check_range};
use crate::frame::FrameMeta;
use crate::object::DetectedObject;
use crate::report::Crossing;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// A counting line from `start` to `end` in frame pixels.
///
/// Sides: a point `p` is on the *left* when `cross(end - start, p - start) < 0` and on the *right*
/// when it is `> 0` (image coordinates, `y` down; for a line drawn left to right, "right" is below
/// it). A crossing from left to right has direction `directions[0]`, right to left `directions[1]`.
/// `lanes` are the lane boundaries as fractions `0 < f < 1` of the way from `start` to `end`, in
/// increasing order: `n` boundaries make `n + 1` lanes, numbered 0.. from `start`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CountingLine {
    /// Name, unique among the lines.
    pub name: String,
    /// First point `[x, y]`.
    pub start: [f32; 2],
    /// Second point `[x, y]`.
    pub end: [f32; 2],
    /// Lane boundaries as fractions of the way from `start` to `end`.
    #[serde(default)]
    pub lanes: Vec<f32>,
    /// Direction names: `[left-to-right, right-to-left]`.
    #[serde(default = "default_directions")]
    pub directions: [String; 2],
}

/// Default direction names, right for a line drawn left to right across the image.
pub fn default_directions() -> [String; 2] {
    ["down".to_string(), "up".to_string()]
}

/// Smallest accepted counting-line length, pixels: shorter lines have no usable direction.
pub const MIN_LINE_LENGTH_PX: f32 = 1.0;

impl CountingLine {
    /// Signed distance of `p` from the line through `start` and `end`, pixels: negative on the
    /// left, positive on the right (see the type's docs).
    pub fn signed_distance(&self, p: (f32, f32)) -> f32 {
        let (ux, uy) = (self.end[0] - self.start[0], self.end[1] - self.start[1]);
        let (vx, vy) = (p.0 - self.start[0], p.1 - self.start[1]);
        (ux * vy - uy * vx) / (ux * ux + uy * uy).sqrt()
    }

    /// Fraction of the way from `start` to `end` of the projection of `p` on the line
    /// (0 at `start`, 1 at `end`, outside `0..=1` beside the segment).
    pub fn fraction(&self, p: (f32, f32)) -> f32 {
        let (ux, uy) = (self.end[0] - self.start[0], self.end[1] - self.start[1]);
        let (vx, vy) = (p.0 - self.start[0], p.1 - self.start[1]);
        (ux * vx + uy * vy) / (ux * ux + uy * uy)
    }

    /// Number of lanes: `lanes.len() + 1`.
    pub fn lane_count(&self) -> u32 {
        self.lanes.len() as u32 + 1
    }

    /// Lane (0-based from `start`) at `fraction` of the way along the line; a point exactly on a
    /// boundary belongs to the lane after it.
    pub fn lane_at(&self, fraction: f32) -> u32 {
        self.lanes.partition_point(|&b| b <= fraction) as u32
    }

    fn length(&self) -> f32 {
        let (ux, uy) = (self.end[0] - self.start[0], self.end[1] - self.start[1]);
        (ux * ux + uy * uy).sqrt()
    }

    /// Checks this line alone; `field` is its dotted path, e.g. `counting.lines[0]`.
    fn validate(&self, field: &str) -> Result<(), ConfigError> {
        if self.name.trim().is_empty() {
            return Err(ConfigError::invalid(
                format!("{field}.name"),
                "a counting line needs a non-empty name",
            ));
        }
        let name = &self.name;
        if !self.start.iter().chain(&self.end).all(|v| v.is_finite()) {
            return Err(ConfigError::invalid(
                field,
                format!("line `{name}` has a non-finite coordinate"),
            ));
        }
        let len = self.length();
        if len < MIN_LINE_LENGTH_PX {
            return Err(ConfigError::invalid(
                field,
                format!(
                    "line `{name}` is {len} px long; it needs at least {MIN_LINE_LENGTH_PX} px between start and end"
                ),
            ));
        }
        let mut prev = 0.0f32;
        for (i, &b) in self.lanes.iter().enumerate() {
            if !(b > prev && b < 1.0) {
                return Err(ConfigError::invalid(
                    format!("{field}.lanes[{i}]"),
                    format!(
                        "line `{name}`: lane boundary {b} must lie in (0, 1) and above the previous one ({prev})"
                    ),
                ));
            }
            prev = b;
        }
        let [a, b] = &self.directions;
        if a.trim().is_empty() || b.trim().is_empty() || a == b {
            return Err(ConfigError::invalid(
                format!("{field}.directions"),
                format!(
                    "line `{name}`: direction names must be non-empty and distinct, got [{a:?}, {b:?}]"
                ),
            ));
        }
        Ok(())
    }
}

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

/// Default distance a reference point must reach on each side of a line for a passage, pixels.
///
/// roadwatch choice: blob centroids and box edges jitter by 1-2 px from frame to frame at 320x240,
/// so 3 px keeps a vehicle standing on the line from being counted while costing nothing for a
/// moving one.
pub const DEFAULT_HYSTERESIS_PX: f32 = 3.0;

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

/// Counting settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CountingConfig {
    /// The counting lines (none by default: nothing is counted).
    pub lines: Vec<CountingLine>,
    /// Which point of each object is tested against the lines.
    pub reference_point: ReferencePoint,
    /// Distance the reference point must reach on each side of a line, pixels (0 = any side change).
    pub hysteresis_px: f32,
}

impl Default for CountingConfig {
    fn default() -> Self {
        Self {
            lines: Vec::new(),
            reference_point: ReferencePoint::default(),
            hysteresis_px: DEFAULT_HYSTERESIS_PX,
        }
    }
}

impl CountingConfig {
    /// Checks names (non-empty, unique), geometry (finite, at least [`MIN_LINE_LENGTH_PX`] long),
    /// lane boundaries (strictly increasing in `(0, 1)`), direction names (non-empty, distinct)
    /// and the hysteresis. Field names in errors are prefixed `counting.`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("counting.hysteresis_px", self.hysteresis_px, 0.0, 10_000.0)?;
        for (i, line) in self.lines.iter().enumerate() {
            let field = format!("counting.lines[{i}]");
            line.validate(&field)?;
            if self.lines[..i].iter().any(|l| l.name == line.name) {
                return Err(ConfigError::invalid(
                    format!("{field}.name"),
                    format!("line name `{}` is used twice", line.name),
                ));
            }
        }
        Ok(())
    }

    /// Checks that every line's points lie within a `width` x `height` frame
    /// (`0 <= x <= width`, `0 <= y <= height`); the error names the line.
    pub fn validate_in_frame(&self, width: u32, height: u32) -> Result<(), ConfigError> {
        let (w, h) = (width as f32, height as f32);
        let inside = |p: &[f32; 2]| p[0] >= 0.0 && p[0] <= w && p[1] >= 0.0 && p[1] <= h;
        for (i, line) in self.lines.iter().enumerate() {
            for (which, p) in [("start", &line.start), ("end", &line.end)] {
                if !inside(p) {
                    return Err(ConfigError::invalid(
                        format!("counting.lines[{i}].{which}"),
                        format!(
                            "line `{}` {which} [{}, {}] is outside the {width}x{height} frame",
                            line.name, p[0], p[1]
                        ),
                    ));
                }
            }
        }
        Ok(())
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
    /// Whether the track is confirmed (as of this frame).
    pub confirmed: bool,
    /// Read on a track's first observation only: the tracks whose vehicles this new track carries
    /// on (a merge of several vehicles into one blob, or one vehicle re-born under a new id); see
    /// [`crate::track::TrackerUpdate::merged_from`].
    pub merged_from: Parents,
    /// Read on a track's first observation only: the tracks this one may have split off (see
    /// [`crate::track::TrackerUpdate::split_from`]); it carries their vehicles on only when they
    /// carry several (a merged blob coming apart).
    pub split_from: Parents,
}

impl TrackObservation {
    /// An observation of `track_id` at `point` (also used as the centroid), with no parents.
    pub fn new(track_id: u64, point: (f32, f32), confirmed: bool) -> Self {
        Self {
            track_id,
            point,
            centroid: point,
            confirmed,
            merged_from: Parents::default(),
            split_from: Parents::default(),
        }
    }
}

/// Number of crossings so far of one line, lane and direction.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CountTotal {
    /// Line name.
    pub line: String,
    /// Lane, 0-based from the line's first point.
    pub lane: u32,
    /// Direction name.
    pub direction: String,
    /// Crossings counted.
    pub count: u64,
}

/// Side of a line beyond the hysteresis band.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Left,
    Right,
}

/// Where a track's path met a line.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Passage {
    /// Fraction along `start -> end` of the meeting point.
    fraction: f32,
    /// First frame with the point on the line or beyond it.
    frame: u64,
    pts: f64,
    /// Side the path was heading to.
    towards: Side,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Status {
    /// Not counted yet.
    Open,
    /// Passed while unconfirmed: counted when the track gets confirmed.
    Pending(Passage),
    /// Counted; the line is done for this track.
    Counted,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct LineState {
    /// Last side the point was on beyond the hysteresis band (`None` until it first leaves it).
    settled: Option<Side>,
    /// Latest meeting with the line since the point was last beyond the band.
    meeting: Option<Passage>,
    status: Status,
}

const FRESH: LineState = LineState {
    settled: None,
    meeting: None,
    status: Status::Open,
};

/// One vehicle as carried by one track: its path against every line.
#[derive(Debug, Clone)]
struct Carried {
    /// The vehicle: the id of the track it was first seen as.
    vehicle: u64,
    /// The track it moved on from last (the track it was first seen as if it never moved).
    from: u64,
    /// Previous reference point of the vehicle's path.
    prev: (f32, f32),
    /// Frame of `prev`.
    prev_meta: FrameMeta,
    /// Centroid where the vehicle was first seen.
    origin: (f32, f32),
    /// Frame index where the vehicle was first seen.
    origin_frame: u64,
    /// Latest reference point of the vehicle while it was the only one of its track: where it
    /// was last seen on its own, for its lane when it passes a line inside a merged blob or on
    /// the step that moves it on to another track.
    alone: (f32, f32),
    /// Whether the vehicle moved on to its track in this observation (its path jumps).
    jumped: bool,
    /// Latest centroid of the vehicle's path.
    centroid: (f32, f32),
    lines: Vec<LineState>,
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
    /// The vehicle's path goes on from `point` at `meta` (it moved to another track): no half-seen
    /// meeting with a line is carried over the jump.
    fn restart_at(&mut self, point: (f32, f32), meta: FrameMeta) {
        self.prev = point;
        self.prev_meta = meta;
        for ls in &mut self.lines {
            ls.meeting = None;
        }
    }

    /// Whether some line has not counted this vehicle yet.
    fn open(&self) -> bool {
        self.lines.iter().any(|l| l.status != Status::Counted)
    }

    /// Whether the path up to frame `now` looks like a vehicle's: it has travelled at least
    /// [`MIN_VEHICLE_TRAVEL_PX`] from where it was first seen, at [`MIN_VEHICLE_SPEED_PX`] or
    /// more on average, unlike a flickering or growing background blob.
    fn travelled(&self, now: u64) -> bool {
        let (x, y) = self.centroid;
        let (x0, y0) = self.origin;
        let net = (x - x0).hypot(y - y0);
        let frames = now.saturating_sub(self.origin_frame).max(1) as f32;
        net >= MIN_VEHICLE_TRAVEL_PX && net >= MIN_VEHICLE_SPEED_PX * frames
    }
}

#[derive(Debug, Clone)]
struct TrackState {
    /// Latest observed reference point.
    last: (f32, f32),
    /// Frame of `last`.
    last_meta: FrameMeta,
    /// The vehicles this track carries: usually one, several after a merge, none once they have
    /// moved on to the track it merged into.
    carried: Vec<Carried>,
}

/// Where the path step `q -> p` (`d` = signed distance of `p`) reaches or leaves the line, if
/// it does: the meeting frame is the first with the point on the line or beyond it. `current` is
/// the meeting recorded so far, kept when the point leaves the line the way it reached it.
fn meeting(
    line: &CountingLine,
    current: Option<Passage>,
    (q, q_meta): ((f32, f32), FrameMeta),
    (p, p_meta): ((f32, f32), FrameMeta),
    d: f32,
) -> Option<Passage> {
    let dq = line.signed_distance(q);
    let (at, at_meta) = if dq == 0.0 {
        if d == 0.0 {
            return None;
        }
        let leaving = if d > 0.0 { Side::Right } else { Side::Left };
        if let Some(m) = current.filter(|m| m.towards == leaving) {
            return Some(m);
        }
        // Leaving the line: the passage happened when the point reached it.
        (q, q_meta)
    } else if (dq < 0.0 && d >= 0.0) || (dq > 0.0 && d <= 0.0) {
        // Opposite signs (or d == 0): dq - d != 0.
        let t = dq / (dq - d);
        ((q.0 + t * (p.0 - q.0), q.1 + t * (p.1 - q.1)), p_meta)
    } else {
        return None;
    };
    let towards = if d > 0.0 || (d == 0.0 && dq < 0.0) {
        Side::Right
    } else {
        Side::Left
    };
    Some(Passage {
        fraction: line.fraction(at),
        frame: at_meta.index,
        pts: at_meta.pts_seconds,
        towards,
    })
}

/// Counts tracks crossing the configured lines; see the module docs for the rules.
#[derive(Debug, Clone)]
pub struct Counter {
    cfg: CountingConfig,
    tracks: HashMap<u64, TrackState>,
    /// Per line, per lane, `[left-to-right, right-to-left]` counts.
    counts: Vec<Vec<[u64; 2]>>,
}

impl Counter {
    /// A counter with every total at zero; validates `cfg` first (not against a frame size: call
    /// [`CountingConfig::validate_in_frame`] once the resolution is known).
    pub fn new(cfg: CountingConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let counts = cfg
            .lines
            .iter()
            .map(|l| vec![[0u64; 2]; l.lane_count() as usize])
            .collect();
        Ok(Self {
            cfg,
            tracks: HashMap::new(),
            counts,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &CountingConfig {
        &self.cfg
    }

    /// Takes the observed tracks of frame `meta` and the ids of the tracks that ended in it;
    /// returns the crossings counted in this frame, in observation order then line order.
    ///
    /// A crossing reported late (the track was confirmed after its passage) carries the frame and
    /// time of the passage. Tracks not observed keep their state until they end; the state of
    /// the `ended` tracks is forgotten (after the observations are processed), and an
    /// unconfirmed track's pending passage is dropped with it. Observations with a non-finite
    /// point are ignored.
    pub fn update(
        &mut self,
        meta: FrameMeta,
        observations: &[TrackObservation],
        ended: &[u64],
    ) -> Vec<Crossing> {
        let mut out = Vec::new();
        self.update_into(meta, observations, ended, &mut out);
        out
    }

    /// [`Counter::update`] appending the crossings to `out` (not cleared), so a caller reusing one
    /// vector allocates nothing in the steady state.
    pub fn update_into(
        &mut self,
        meta: FrameMeta,
        observations: &[TrackObservation],
        ended: &[u64],
        out: &mut Vec<Crossing>,
    ) {
        let h = self.cfg.hysteresis_px;
        for obs in observations {
            let p = obs.point;
            let c = obs.centroid;
            if !(p.0.is_finite() && p.1.is_finite() && c.0.is_finite() && c.1.is_finite()) {
                continue;
            }
            if !self.tracks.contains_key(&obs.track_id) {
                let carried = self.born(obs, meta);
                self.tracks.insert(
                    obs.track_id,
                    TrackState {
                        last: p,
                        last_meta: meta,
                        carried,
                    },
                );
            }
            if self
                .tracks
                .get(&obs.track_id)
                .is_some_and(|s| s.carried.is_empty())
            {
                self.reclaim(obs.track_id);
            }
            let Some(state) = self.tracks.get_mut(&obs.track_id) else {
                continue;
            };
            let merged = state.carried.len() > 1;
            state.last = p;
            state.last_meta = meta;
            for (li, line) in self.cfg.lines.iter().enumerate() {
                let d = line.signed_distance(p);
                let side = if d > h {
                    Some(Side::Right)
                } else if d < -h {
                    Some(Side::Left)
                } else {
                    None
                };
                // Net motion of the centroid towards the right side since first seen, pixels.
                let dc = line.signed_distance(c);
                for v in &mut state.carried {
                    let ls = &mut v.lines[li];
                    if ls.status == Status::Counted {
                        continue;
                    }
                    if let Some(m) = meeting(line, ls.meeting, (v.prev, v.prev_meta), (p, meta), d)
                    {
                        ls.meeting = Some(m);
                    }
                    if let Some(side) = side {
                        if ls.settled.is_some_and(|s| s != side) {
                            let moved = dc - line.signed_distance(v.origin);
                            let along = match side {
                                Side::Right => moved,
                                Side::Left => -moved,
                            };
                            match ls.status {
                                Status::Open => {
                                    if let Some(m) = ls.meeting.filter(|m| {
                                        m.towards == side
                                            && (0.0..=1.0).contains(&m.fraction)
                                            && along > 0.0
                                            && along >= h
                                    }) {
                                        ls.status = Status::Pending(m);
                                    }
                                }
                                // Back where it came from before being confirmed: no net passage.
                                Status::Pending(m) if m.towards != side => ls.status = Status::Open,
                                _ => {}
                            }
                        }
                        ls.settled = Some(side);
                        ls.meeting = None;
                    }
                    if let Status::Pending(m) = ls.status {
                        if obs.confirmed {
                            ls.status = Status::Counted;
                            // Inside a merged blob, or when it has just moved on from
                            // another track, a vehicle's lane is where it was last seen on its
                            // own.
                            let own = line.fraction(v.alone);
                            let fraction = if (merged || v.jumped) && (0.0..=1.0).contains(&own) {
                                own
                            } else {
                                m.fraction
                            };
                            let lane = line.lane_at(fraction);
                            let dir = match m.towards {
                                Side::Right => 0,
                                Side::Left => 1,
                            };
                            self.counts[li][lane as usize][dir] += 1;
                            out.push(Crossing {
                                track_id: obs.track_id,
                                line: line.name.clone(),
                                lane,
                                direction: line.directions[dir].clone(),
                                frame: m.frame,
                                pts_seconds: m.pts,
                            });
                        }
                    }
                }
            }
            for v in &mut state.carried {
                if !merged {
                    v.alone = p;
                }
                v.jumped = false;
                v.prev = p;
                v.prev_meta = meta;
                v.centroid = c;
            }
        }
        for id in ended {
            let Some(state) = self.tracks.remove(id) else {
                continue;
            };
            // A vehicle still to be counted goes back to the track it moved on from, if that
            // track is alive again without a vehicle (the merge was a passing contact).
            for mut v in state.carried {
                if let Some(own) = self.tracks.get_mut(&v.from) {
                    if own.carried.is_empty() && v.open() {
                        v.restart_at(own.last, own.last_meta);
                        own.carried.push(v);
                    }
                }
            }
        }
    }

    /// A track whose vehicles moved on to a track born from it is seen again: the merge was a
    /// passing contact, and the vehicles not counted yet come back to it from wherever they are.
    /// Each remembers the track it came back from, which may in turn take it back when it is
    /// seen again without a vehicle (a pair of vehicles that merge and part more than once).
    fn reclaim(&mut self, track_id: u64) {
        let mut back: Vec<Carried> = Vec::new();
        for (&id, state) in self.tracks.iter_mut() {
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
        if let Some(own) = self.tracks.get_mut(&track_id) {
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
    /// own.
    fn born(&mut self, obs: &TrackObservation, meta: FrameMeta) -> Vec<Carried> {
        let mut carried: Vec<Carried> = Vec::new();
        for id in obs.merged_from.as_slice() {
            if let Some(parent) = self.tracks.get_mut(id) {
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
        // Vehicles all counted already may be a re-birth, but also a vehicle that has just left
        // beside a new one: the new track gets a vehicle of its own too (born beyond the lines,
        // a re-born vehicle passes nothing).
        let mut own = !carried.iter().any(Carried::open);
        if carried.is_empty() {
            for id in obs.split_from.as_slice() {
                let Some(parent) = self.tracks.get_mut(id) else {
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
                    carried.push(v);
                    own = false;
                    break;
                }
            }
        }
        if own {
            carried.push(Carried {
                vehicle: obs.track_id,
                from: obs.track_id,
                prev: obs.point,
                prev_meta: meta,
                origin: obs.centroid,
                origin_frame: meta.index,
                alone: obs.point,
                jumped: false,
                centroid: obs.centroid,
                lines: vec![FRESH; self.cfg.lines.len()],
            });
        }
        carried
    }

    /// Every line x lane x direction total, zeros included, in line order, then lane, then
    /// direction (`directions[0]`, `directions[1]`).
    pub fn totals(&self) -> Vec<CountTotal> {
        let mut out = Vec::new();
        for (line, lanes) in self.cfg.lines.iter().zip(&self.counts) {
            for (lane, counts) in lanes.iter().enumerate() {
                for (dir, &count) in counts.iter().enumerate() {
                    out.push(CountTotal {
                        line: line.name.clone(),
                        lane: lane as u32,
                        direction: line.directions[dir].clone(),
                        count,
                    });
                }
            }
        }
        out
    }

    /// Number of tracks the counter currently holds state for.
    pub fn tracked(&self) -> usize {
        self.tracks.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{Mask, RgbFrame};
    use crate::object::BBox;
    use proptest::prelude::*;

    /// Horizontal line from (0, 100) to (200, 100): above is left, below is right.
    fn line(name: &str, lanes: &[f32]) -> CountingLine {
        CountingLine {
            name: name.to_string(),
            start: [0.0, 100.0],
            end: [200.0, 100.0],
            lanes: lanes.to_vec(),
            directions: default_directions(),
        }
    }

    fn config(lines: Vec<CountingLine>) -> CountingConfig {
        CountingConfig {
            lines,
            reference_point: ReferencePoint::Centroid,
            hysteresis_px: 3.0,
        }
    }

    fn meta(index: u64) -> FrameMeta {
        FrameMeta {
            index,
            pts_seconds: index as f64 / 25.0,
        }
    }

    fn obs(track_id: u64, x: f32, y: f32, confirmed: bool) -> TrackObservation {
        TrackObservation::new(track_id, (x, y), confirmed)
    }

    /// Runs one confirmed track along `path` (one point per frame from frame 0) and returns the
    /// crossings; the track ends after the last point.
    fn run(counter: &mut Counter, id: u64, path: &[(f32, f32)]) -> Vec<Crossing> {
        let mut all = Vec::new();
        for (f, &(x, y)) in path.iter().enumerate() {
            all.extend(counter.update(meta(f as u64), &[obs(id, x, y, true)], &[]));
        }
        counter.update(meta(path.len() as u64), &[], &[id]);
        all
    }

    fn vertical(x: f32, ys: &[f32]) -> Vec<(f32, f32)> {
        ys.iter().map(|&y| (x, y)).collect()
    }

    fn crossing(id: u64, lane: u32, direction: &str, frame: u64) -> Crossing {
        Crossing {
            track_id: id,
            line: "L".to_string(),
            lane,
            direction: direction.to_string(),
            frame,
            pts_seconds: frame as f64 / 25.0,
        }
    }

    #[test]
    fn left_to_right_counts_directions_0() {
        let mut c = Counter::new(config(vec![line("L", &[0.5])])).unwrap();
        let path = vertical(50.0, &[80.0, 85.0, 90.0, 95.0, 100.0, 105.0, 110.0, 115.0]);
        assert_eq!(run(&mut c, 1, &path), vec![crossing(1, 0, "down", 4)]);
    }

    #[test]
    fn right_to_left_counts_directions_1() {
        let mut c = Counter::new(config(vec![line("L", &[0.5])])).unwrap();
        let path = vertical(150.0, &[120.0, 110.0, 104.0, 100.0, 96.0, 90.0]);
        assert_eq!(run(&mut c, 7, &path), vec![crossing(7, 1, "up", 3)]);
        // The passage frame is the first with the point beyond the line when it jumps over it.
        let path = vertical(150.0, &[120.0, 110.0, 102.0, 98.0, 90.0]);
        assert_eq!(run(&mut c, 8, &path), vec![crossing(8, 1, "up", 3)]);
    }

    #[test]
    fn custom_direction_names() {
        let mut l = line("L", &[]);
        l.directions = ["southbound".to_string(), "northbound".to_string()];
        let mut c = Counter::new(config(vec![l])).unwrap();
        let down = run(&mut c, 1, &vertical(10.0, &[90.0, 110.0]));
        let up = run(&mut c, 2, &vertical(10.0, &[110.0, 90.0]));
        assert_eq!(down[0].direction, "southbound");
        assert_eq!(up[0].direction, "northbound");
    }

    #[test]
    fn lanes_from_where_the_path_meets_the_line() {
        let mut c = Counter::new(config(vec![line("L", &[0.25, 0.5, 0.75])])).unwrap();
        // Fractions 0.1, 0.3, 0.6, 0.9 and exactly on the 0.5 boundary (lane after it).
        for (id, x, lane) in [
            (1, 20.0, 0),
            (2, 60.0, 1),
            (3, 120.0, 2),
            (4, 180.0, 3),
            (5, 100.0, 2),
        ] {
            let got = run(&mut c, id, &vertical(x, &[90.0, 110.0]));
            assert_eq!(got.len(), 1, "track {id}");
            assert_eq!(got[0].lane, lane, "track {id}");
        }
        // A diagonal step from (20, 90) to (60, 110) meets the line at x = 40 (fraction 0.2):
        // lane 0, although the end point lies over lane 1. From (20, 90) to (80, 110) it meets
        // at x = 50, exactly on the 0.25 boundary: lane 1.
        let got = run(&mut c, 6, &[(20.0, 90.0), (60.0, 110.0)]);
        assert_eq!(got[0].lane, 0);
        let got = run(&mut c, 7, &[(20.0, 90.0), (80.0, 110.0)]);
        assert_eq!(got[0].lane, 1);
    }

    #[test]
    fn jitter_inside_the_band_is_not_counted() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        let path = vertical(
            50.0,
            &[
                90.0, 98.0, 102.0, 99.0, 101.0, 97.5, 102.5, 100.0, 98.0, 90.0,
            ],
        );
        assert!(run(&mut c, 1, &path).is_empty());
        // Starting on the far side and jittering back: nothing either.
        let path = vertical(50.0, &[110.0, 102.0, 98.0, 101.0, 99.0, 110.0]);
        assert!(run(&mut c, 2, &path).is_empty());
        assert!(c.totals().iter().all(|t| t.count == 0));
    }

    #[test]
    fn jitter_across_the_band_is_counted_once() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        let path = vertical(50.0, &[90.0, 95.0, 105.0, 95.0, 105.0, 95.0, 105.0, 110.0]);
        assert_eq!(run(&mut c, 1, &path), vec![crossing(1, 0, "down", 2)]);
        let counts: Vec<u64> = c.totals().iter().map(|t| t.count).collect();
        assert_eq!(counts, vec![1, 0]);
    }

    #[test]
    fn stop_and_go_is_counted_once() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        let path = vertical(
            50.0,
            &[
                80.0, 90.0, 96.0, 96.0, 96.0, // stops before the line
                99.0, 100.0, 100.0, 100.0, 101.0, // creeps onto it and stands there
                104.0, 104.0, 104.0, 104.5, // stops just past the band
                110.0, 120.0,
            ],
        );
        // It reached the line at frame 6, stood on it and left it downwards.
        assert_eq!(run(&mut c, 1, &path), vec![crossing(1, 0, "down", 6)]);
        // Rolling back over the line before leaving: the passage is the last time it went over.
        let path = vertical(
            50.0,
            &[
                90.0, 96.0, 96.0, 100.0, 101.0, 99.5, 99.5, 102.0, 104.0, 104.0, 120.0,
            ],
        );
        assert_eq!(run(&mut c, 2, &path), vec![crossing(2, 0, "down", 7)]);
    }

    #[test]
    fn a_track_turning_back_is_counted_once() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        let path = vertical(50.0, &[90.0, 110.0, 90.0, 110.0, 90.0]);
        assert_eq!(run(&mut c, 1, &path), vec![crossing(1, 0, "down", 1)]);
    }

    #[test]
    fn unconfirmed_passage_is_counted_on_confirmation_with_the_passage_frame() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        let ys = [90.0, 95.0, 101.0, 106.0, 112.0, 118.0, 124.0];
        for (f, &y) in ys.iter().enumerate() {
            let confirmed = f >= 5;
            let got = c.update(meta(f as u64), &[obs(3, 50.0, y, confirmed)], &[]);
            if f == 5 {
                assert_eq!(got, vec![crossing(3, 0, "down", 2)]);
            } else {
                assert!(got.is_empty(), "frame {f}: {got:?}");
            }
        }
        assert_eq!(c.totals()[0].count, 1);
    }

    #[test]
    fn unconfirmed_passage_undone_before_confirmation_is_dropped() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        // Down at frame 1, back up at frame 2, both unconfirmed: nothing pending.
        let ys = [90.0, 110.0, 90.0, 90.0, 90.0];
        for (f, &y) in ys.iter().enumerate() {
            let got = c.update(meta(f as u64), &[obs(1, 50.0, y, f >= 3)], &[]);
            assert!(got.is_empty(), "frame {f}: {got:?}");
        }
        // Down again once confirmed: counted then, once.
        let got = c.update(meta(5), &[obs(1, 50.0, 110.0, true)], &[]);
        assert_eq!(got, vec![crossing(1, 0, "down", 5)]);
        // Down, up, down while unconfirmed: the last passage is the one that stands.
        let ys = [90.0, 110.0, 90.0, 110.0, 115.0];
        let mut got = Vec::new();
        for (f, &y) in ys.iter().enumerate() {
            got.extend(c.update(meta(f as u64), &[obs(2, 50.0, y, f >= 4)], &[]));
        }
        assert_eq!(got, vec![crossing(2, 0, "down", 3)]);
    }

    #[test]
    fn unconfirmed_track_that_ends_is_never_counted() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        c.update(meta(0), &[obs(4, 50.0, 90.0, false)], &[]);
        assert!(
            c.update(meta(1), &[obs(4, 50.0, 110.0, false)], &[])
                .is_empty()
        );
        assert!(c.update(meta(2), &[], &[4]).is_empty());
        assert_eq!(c.tracked(), 0);
        assert!(c.totals().iter().all(|t| t.count == 0));
    }

    #[test]
    fn a_path_beside_the_segment_is_not_counted() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        assert!(run(&mut c, 1, &vertical(201.0, &[90.0, 100.0, 110.0])).is_empty());
        assert!(run(&mut c, 2, &vertical(-1.0, &[110.0, 100.0, 90.0])).is_empty());
        // A diagonal path whose ends project onto the segment but which meets the line beyond it.
        assert!(run(&mut c, 3, &[(190.0, 50.0), (230.0, 102.0), (190.0, 150.0)]).is_empty());
        // The segment's end points themselves count (extended by nothing, shortened by nothing).
        assert_eq!(run(&mut c, 4, &vertical(200.0, &[90.0, 110.0])).len(), 1);
        assert_eq!(run(&mut c, 5, &vertical(0.0, &[90.0, 110.0])).len(), 1);
    }

    #[test]
    fn a_split_track_starting_beyond_the_line_is_not_counted() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        // Track 1 crosses; at frame 3 its blob splits and track 2 starts below the line.
        let mut got = Vec::new();
        let ys1 = [90.0, 96.0, 103.0, 108.0, 114.0];
        for (f, &y) in ys1.iter().enumerate() {
            let mut o = vec![obs(1, 50.0, y, true)];
            if f >= 3 {
                o.push(obs(2, 50.0, y + 12.0, true));
            }
            got.extend(c.update(meta(f as u64), &o, &[]));
        }
        assert_eq!(got, vec![crossing(1, 0, "down", 2)]);
        // A track born inside the band and leaving it downwards has passed nothing either.
        assert!(run(&mut c, 3, &vertical(50.0, &[101.0, 106.0, 112.0])).is_empty());
        assert!(run(&mut c, 4, &vertical(50.0, &[99.0, 106.0, 112.0])).is_empty());
    }

    /// An observation of a new track born from `merged` and `split` parents.
    fn born(id: u64, x: f32, y: f32, merged: &[u64], split: &[u64]) -> TrackObservation {
        TrackObservation {
            merged_from: Parents::from_slice(merged),
            split_from: Parents::from_slice(split),
            ..obs(id, x, y, true)
        }
    }

    #[test]
    fn parents_hold_at_most_max_parents() {
        let mut p = Parents::default();
        assert!(p.is_empty());
        for id in 1..=MAX_PARENTS as u64 {
            assert!(p.push(id));
        }
        assert!(!p.push(99));
        assert_eq!(p.as_slice(), &[1, 2, 3, 4]);
        assert_eq!(
            Parents::from_slice(&[5, 6, 7, 8, 9]).as_slice(),
            &[5, 6, 7, 8]
        );
    }

    #[test]
    fn a_merge_born_inside_the_band_counts_every_vehicle_it_carries() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        let mut got = Vec::new();
        // Two vehicles come down side by side, settled above the line.
        for (f, y) in [(0, 80.0), (1, 88.0), (2, 96.0)] {
            let o = [obs(1, 40.0, y, true), obs(2, 80.0, y - 6.0, true)];
            got.extend(c.update(meta(f), &o, &[]));
        }
        // Frame 3: one blob, born inside the band; the two tracks are not seen again.
        got.extend(c.update(meta(3), &[born(3, 60.0, 101.0, &[1, 2], &[])], &[]));
        for (f, y) in [(4, 106.0), (5, 112.0)] {
            got.extend(c.update(meta(f), &[obs(3, 60.0, y, true)], &[]));
        }
        got.extend(c.update(meta(9), &[], &[1, 2, 3]));
        // Both vehicles passed; the passage frame is where the blob's path met the line.
        assert_eq!(
            got,
            vec![crossing(3, 0, "down", 3), crossing(3, 0, "down", 3)]
        );
        // Without the parents the blob would have passed nothing (born inside the band).
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        assert!(run(&mut c, 3, &vertical(60.0, &[101.0, 106.0, 112.0])).is_empty());
    }

    #[test]
    fn a_vehicle_re_born_is_counted_once() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        let mut got = Vec::new();
        for (f, y) in [(0, 80.0), (1, 90.0), (2, 100.0), (3, 110.0)] {
            got.extend(c.update(meta(f), &[obs(1, 50.0, y, true)], &[]));
        }
        // Lost after its passage and re-born under a new id: the vehicle was counted already.
        got.extend(c.update(meta(4), &[born(2, 50.0, 115.0, &[1], &[])], &[1]));
        for (f, y) in [(5, 120.0), (6, 130.0)] {
            got.extend(c.update(meta(f), &[obs(2, 50.0, y, true)], &[]));
        }
        assert_eq!(got, vec![crossing(1, 0, "down", 2)]);
        // Lost before the line and re-born on it: counted once, by the new track.
        let mut got = Vec::new();
        for (f, y) in [(10, 80.0), (11, 90.0)] {
            got.extend(c.update(meta(f), &[obs(5, 150.0, y, true)], &[]));
        }
        got.extend(c.update(meta(12), &[born(6, 150.0, 102.0, &[5], &[])], &[5]));
        got.extend(c.update(meta(13), &[obs(6, 150.0, 110.0, true)], &[]));
        assert_eq!(got, vec![crossing(6, 0, "down", 12)]);
    }

    #[test]
    fn a_static_blob_is_not_carried_as_a_vehicle() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        // A flickering background blob that never moves.
        for f in 0..10 {
            let y = 80.0 + (f % 2) as f32;
            c.update(meta(f), &[obs(1, 50.0, y, true)], &[]);
        }
        // A vehicle drives over it: the new blob is the vehicle alone.
        let mut got = c.update(meta(10), &[born(2, 50.0, 90.0, &[1], &[])], &[]);
        got.extend(c.update(meta(11), &[obs(2, 50.0, 110.0, true)], &[]));
        assert_eq!(got, vec![crossing(2, 0, "down", 11)]);
    }

    #[test]
    fn a_split_of_a_counted_merge_counts_nothing_more() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        let mut got = Vec::new();
        for (f, y) in [(0, 70.0), (1, 80.0)] {
            let o = [obs(1, 40.0, y, true), obs(2, 80.0, y - 20.0, true)];
            got.extend(c.update(meta(f), &o, &[]));
        }
        // One blob holding both crosses the line: both counted.
        got.extend(c.update(meta(2), &[born(3, 60.0, 90.0, &[1, 2], &[])], &[1, 2]));
        got.extend(c.update(meta(3), &[obs(3, 60.0, 110.0, true)], &[]));
        assert_eq!(got.len(), 2);
        // The rear vehicle comes out of the blob before the line and then passes it.
        let mut later = c.update(
            meta(4),
            &[obs(3, 40.0, 120.0, true), born(4, 80.0, 95.0, &[], &[3])],
            &[],
        );
        later.extend(c.update(
            meta(5),
            &[obs(3, 40.0, 130.0, true), obs(4, 80.0, 110.0, true)],
            &[],
        ));
        assert!(later.is_empty(), "{later:?}");
        // A split off a blob holding one vehicle is a vehicle of its own.
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        c.update(meta(0), &[obs(1, 40.0, 80.0, true)], &[]);
        let mut got = c.update(
            meta(1),
            &[obs(1, 40.0, 85.0, true), born(2, 80.0, 90.0, &[], &[1])],
            &[],
        );
        got.extend(c.update(meta(2), &[obs(2, 80.0, 110.0, true)], &[]));
        assert_eq!(got, vec![crossing(2, 0, "down", 2)]);
    }

    #[test]
    fn a_vehicle_goes_back_to_its_track_when_the_merge_ends_first() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        for (f, y) in [(0, 60.0), (1, 70.0), (2, 80.0)] {
            c.update(meta(f), &[obs(1, 50.0, y, true)], &[]);
        }
        // A passing contact: a new blob takes the vehicle, then vanishes before the line.
        c.update(meta(3), &[born(2, 50.0, 85.0, &[1], &[])], &[]);
        assert!(
            c.update(meta(4), &[obs(1, 50.0, 88.0, true)], &[2])
                .is_empty()
        );
        let got = c.update(meta(5), &[obs(1, 50.0, 110.0, true)], &[]);
        assert_eq!(got, vec![crossing(1, 0, "down", 5)]);
    }

    #[test]
    fn a_vehicle_follows_a_pair_that_merges_and_parts_twice() {
        // Track 1 carries vehicle 1; a blob born over it (2) takes it; 1 is seen again and takes
        // it back; then 1 is missed while 2 goes on alone, seen again without a vehicle: it takes
        // the vehicle back in turn (it came back to 1 from 2). Track 2 then passes the line.
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        for (f, y) in [(0, 60.0), (1, 70.0), (2, 80.0)] {
            c.update(meta(f), &[obs(1, 50.0, y, true)], &[]);
        }
        c.update(meta(3), &[born(2, 50.0, 84.0, &[1], &[])], &[]);
        c.update(
            meta(4),
            &[obs(1, 50.0, 86.0, true), obs(2, 50.0, 87.0, true)],
            &[],
        );
        let mut got = Vec::new();
        for (f, y) in [(5, 92.0), (6, 104.0), (7, 110.0)] {
            got.extend(c.update(meta(f), &[obs(2, 50.0, y, true)], &[]));
        }
        got.extend(c.update(meta(8), &[], &[1, 2]));
        assert_eq!(got, vec![crossing(2, 0, "down", 6)]);
    }

    #[test]
    fn the_direction_must_agree_with_the_centroid_motion() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        // A tall blob reaching the bottom of the view whose box shrinks to a fragment near its
        // middle: the reference point jumps up over the line, the centroid does not move.
        let mut got = Vec::new();
        for (f, y) in [(0, 239.0), (1, 239.0), (2, 134.0), (3, 90.0)] {
            let o = TrackObservation {
                centroid: (50.0, 128.0 + f as f32 * 0.5),
                ..obs(1, 50.0, y, true)
            };
            got.extend(c.update(meta(f), &o_slice(&o), &[]));
        }
        assert!(got.is_empty(), "{got:?}");
    }

    fn o_slice(o: &TrackObservation) -> [TrackObservation; 1] {
        [*o]
    }

    #[test]
    fn missed_frames_in_between_are_bridged() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        c.update(meta(0), &[obs(1, 50.0, 90.0, true)], &[]);
        for f in 1..5 {
            assert!(c.update(meta(f), &[], &[]).is_empty());
        }
        let got = c.update(meta(5), &[obs(1, 50.0, 110.0, true)], &[]);
        assert_eq!(got, vec![crossing(1, 0, "down", 5)]);
    }

    #[test]
    fn zero_hysteresis_counts_any_side_change() {
        let mut cfg = config(vec![line("L", &[])]);
        cfg.hysteresis_px = 0.0;
        let mut c = Counter::new(cfg).unwrap();
        assert_eq!(run(&mut c, 1, &vertical(50.0, &[99.0, 101.0])).len(), 1);
    }

    #[test]
    fn each_line_counts_separately() {
        let mut l2 = line("M", &[]);
        l2.start = [0.0, 150.0];
        l2.end = [200.0, 150.0];
        let mut c = Counter::new(config(vec![line("L", &[]), l2])).unwrap();
        let got = run(&mut c, 1, &vertical(50.0, &[90.0, 110.0, 140.0, 160.0]));
        let lines: Vec<(&str, u64)> = got.iter().map(|x| (x.line.as_str(), x.frame)).collect();
        assert_eq!(lines, vec![("L", 1), ("M", 3)]);
    }

    #[test]
    fn ended_tracks_are_forgotten() {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        c.update(
            meta(0),
            &[obs(1, 50.0, 90.0, true), obs(2, 60.0, 90.0, true)],
            &[],
        );
        assert_eq!(c.tracked(), 2);
        c.update(meta(1), &[obs(2, 60.0, 91.0, true)], &[1]);
        assert_eq!(c.tracked(), 1);
    }

    #[test]
    fn totals_cover_every_line_lane_and_direction_in_order() {
        let mut l2 = line("M", &[]);
        l2.start = [0.0, 150.0];
        l2.end = [200.0, 150.0];
        l2.directions = ["a".to_string(), "b".to_string()];
        let mut c = Counter::new(config(vec![line("L", &[0.5]), l2])).unwrap();
        run(&mut c, 1, &vertical(150.0, &[110.0, 90.0]));
        run(&mut c, 2, &vertical(150.0, &[140.0, 160.0]));
        run(&mut c, 3, &vertical(150.0, &[140.0, 160.0]));
        let t: Vec<(String, u32, String, u64)> = c
            .totals()
            .into_iter()
            .map(|t| (t.line, t.lane, t.direction, t.count))
            .collect();
        let s = |x: &str| x.to_string();
        assert_eq!(
            t,
            vec![
                (s("L"), 0, s("down"), 0),
                (s("L"), 0, s("up"), 0),
                (s("L"), 1, s("down"), 0),
                (s("L"), 1, s("up"), 1),
                (s("M"), 0, s("a"), 2),
                (s("M"), 0, s("b"), 0),
            ]
        );
    }

    #[test]
    fn reference_points_of_an_object() {
        let o = DetectedObject {
            index: 0,
            bbox: BBox {
                x: 10,
                y: 20,
                width: 5,
                height: 4,
            },
            centroid: (12.5, 21.0),
            area_px: 12,
            mean_rgb: [0.0; 3],
            mask: Mask::new(1, 1),
            patch: RgbFrame::new(1, 1),
        };
        assert_eq!(ReferencePoint::Centroid.point(&o), (12.5, 21.0));
        // Columns 10..=14, rows 20..=23.
        assert_eq!(ReferencePoint::BottomCentre.point(&o), (12.0, 23.0));
        assert_eq!(ReferencePoint::default(), ReferencePoint::BottomCentre);
    }

    #[test]
    fn geometry_helpers_follow_the_side_convention() {
        let l = line("L", &[0.5]);
        assert!(l.signed_distance((50.0, 90.0)) < 0.0); // above: left
        assert_eq!(l.signed_distance((50.0, 110.0)), 10.0); // below: right
        assert_eq!(l.fraction((50.0, 0.0)), 0.25);
        assert_eq!(l.lane_count(), 2);
        assert_eq!((l.lane_at(0.49), l.lane_at(0.5)), (0, 1));
    }

    fn invalid_field(cfg: &CountingConfig) -> String {
        match cfg.validate() {
            Err(ConfigError::Invalid { field, .. }) => field,
            Ok(()) => panic!("accepted {cfg:?}"),
        }
    }

    #[test]
    fn validation_rejects_bad_lines() {
        assert_eq!(CountingConfig::default().validate(), Ok(()));
        assert_eq!(config(vec![line("L", &[0.3, 0.6])]).validate(), Ok(()));
        let dup = config(vec![line("L", &[]), line("L", &[])]);
        assert_eq!(invalid_field(&dup), "counting.lines[1].name");
        let mut short = line("S", &[]);
        short.end = [0.5, 100.0];
        assert_eq!(invalid_field(&config(vec![short])), "counting.lines[0]");
        let mut nan = line("N", &[]);
        nan.start[0] = f32::NAN;
        assert_eq!(invalid_field(&config(vec![nan])), "counting.lines[0]");
        for lanes in [
            &[0.5, 0.5][..],
            &[0.6, 0.3],
            &[0.0],
            &[1.0],
            &[f32::NAN],
            &[-0.2],
        ] {
            let cfg = config(vec![line("A", &[]), line("B", lanes)]);
            assert!(
                invalid_field(&cfg).starts_with("counting.lines[1].lanes["),
                "{lanes:?}"
            );
        }
        let mut same = line("D", &[]);
        same.directions = ["x".to_string(), "x".to_string()];
        assert_eq!(
            invalid_field(&config(vec![same])),
            "counting.lines[0].directions"
        );
        assert_eq!(
            invalid_field(&config(vec![line(" ", &[])])),
            "counting.lines[0].name"
        );
        let mut neg = config(vec![]);
        neg.hysteresis_px = -1.0;
        assert_eq!(invalid_field(&neg), "counting.hysteresis_px");
        assert!(Counter::new(neg).is_err());
    }

    #[test]
    fn a_line_outside_the_frame_is_an_error_naming_it() {
        let mut l = line("east exit", &[]);
        l.end = [330.0, 100.0];
        let cfg = config(vec![line("L", &[]), l]);
        assert_eq!(cfg.validate(), Ok(()));
        assert_eq!(cfg.validate_in_frame(400, 300), Ok(()));
        assert_eq!(cfg.validate_in_frame(330, 100), Ok(())); // on the border
        match cfg.validate_in_frame(320, 240) {
            Err(ConfigError::Invalid { field, message }) => {
                assert_eq!(field, "counting.lines[1].end");
                assert!(message.contains("east exit"), "{message}");
            }
            other => panic!("{other:?}"),
        }
        assert!(cfg.validate_in_frame(400, 99).is_err());
    }

    #[test]
    fn config_from_json() {
        let cfg: CountingConfig = serde_json::from_str(
            r#"{"lines": [{"name": "L", "start": [0, 100], "end": [200, 100], "lanes": [0.5]}],
                "reference_point": "bottom_centre"}"#,
        )
        .unwrap();
        assert_eq!(cfg.lines[0], line("L", &[0.5]));
        assert_eq!(cfg.reference_point, ReferencePoint::BottomCentre);
        assert_eq!(cfg.hysteresis_px, DEFAULT_HYSTERESIS_PX);
        let c: CountingConfig = serde_json::from_str(r#"{"reference_point": "centroid"}"#).unwrap();
        assert_eq!(c.reference_point, ReferencePoint::Centroid);
        assert!(serde_json::from_str::<CountingConfig>(r#"{"hysteresis": 1}"#).is_err());
    }

    /// Where the segment `a -> b` meets the counting line, as `(fraction along the line,
    /// fraction along a -> b)`, solved directly as a 2x2 system (Cramer's rule).
    fn intersect(l: &CountingLine, a: (f32, f32), b: (f32, f32)) -> Option<(f64, f64)> {
        let (sx, sy) = (l.start[0] as f64, l.start[1] as f64);
        let (ux, uy) = (l.end[0] as f64 - sx, l.end[1] as f64 - sy);
        let (vx, vy) = (b.0 as f64 - a.0 as f64, b.1 as f64 - a.1 as f64);
        // s * u - t * v = a - start
        let (rx, ry) = (a.0 as f64 - sx, a.1 as f64 - sy);
        let det = ux * (-vy) - (-vx) * uy;
        if det.abs() < 1e-9 {
            return None;
        }
        let s = (rx * (-vy) - (-vx) * ry) / det;
        let t = (ux * ry - uy * rx) / det;
        Some((s, t))
    }

    proptest! {
        #[test]
        fn straight_paths_are_counted_iff_they_pass_through_the_segment(
            ax in -100.0f32..300.0, ay in 0.0f32..90.0,
            bx in -100.0f32..300.0, by in 110.0f32..200.0,
            steps in 1usize..30,
            reverse in any::<bool>(),
        ) {
            let l = line("L", &[0.25, 0.5, 0.75]);
            let (a, b) = if reverse { ((bx, by), (ax, ay)) } else { ((ax, ay), (bx, by)) };
            let (s, _) = intersect(&l, a, b).unwrap();
            // Stay clear of the segment ends and lane boundaries, where rounding decides.
            for edge in [0.0, 0.25, 0.5, 0.75, 1.0] {
                prop_assume!((s - edge).abs() > 1e-3);
            }
            let path: Vec<(f32, f32)> = (0..=steps)
                .map(|k| {
                    let t = k as f32 / steps as f32;
                    (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
                })
                .collect();
            let mut c = Counter::new(config(vec![l.clone()])).unwrap();
            let got = run(&mut c, 1, &path);
            if (0.0..=1.0).contains(&s) {
                prop_assert_eq!(got.len(), 1);
                let expected_lane = [0.25, 0.5, 0.75].iter().filter(|&&e| s >= e).count() as u32;
                prop_assert_eq!(got[0].lane, expected_lane);
                prop_assert_eq!(&got[0].direction, if reverse { "up" } else { "down" });
                // The passage frame is the first sample on or beyond the line.
                let first = path
                    .iter()
                    .position(|&p| if reverse { p.1 <= 100.0 } else { p.1 >= 100.0 })
                    .unwrap() as u64;
                prop_assert_eq!(got[0].frame, first);
            } else {
                prop_assert!(got.is_empty());
            }
        }

        #[test]
        fn any_path_is_counted_at_most_once_and_never_inside_the_band(
            xs in proptest::collection::vec(-50.0f32..250.0, 2..40),
            ys in proptest::collection::vec(40.0f32..160.0, 40),
            band_only in any::<bool>(),
        ) {
            let l = line("L", &[0.5]);
            let path: Vec<(f32, f32)> = xs
                .iter()
                .zip(&ys)
                .map(|(&x, &y)| (x, if band_only { 100.0 + (y - 100.0) / 20.0 } else { y }))
                .collect();
            let mut c = Counter::new(config(vec![l])).unwrap();
            let got = run(&mut c, 1, &path);
            prop_assert!(got.len() <= 1);
            if band_only {
                prop_assert!(got.is_empty());
            }
            if let Some(x) = got.first() {
                // Counted towards the side of some later sample beyond the band.
                let f = x.frame as usize;
                let down = x.direction == "down";
                let beyond = path[f..].iter().any(|p| if down { p.1 > 103.0 } else { p.1 < 97.0 });
                prop_assert!(beyond);
            }
        }
    }
}

/// Tracker and counter together on the CDnet highway ground-truth masks (motion = 255), with a
/// plain flood fill for the objects and nearest-prediction greedy matching.
#[cfg(test)]
mod highway {
    use super::*;
    use crate::frame::{Mask, RgbFrame};
    use crate::object::BBox;
    use crate::track::{Tracker, TrackerConfig};
    use std::collections::{BTreeMap, BTreeSet};

    const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data");
    /// From the first scored frame (`temporalROI.txt`; earlier masks carry no motion labels), about
    /// 20 s of traffic (half the sequence, to keep debug test runs short).
    const FRAMES: std::ops::RangeInclusive<u64> = 470..=1100;

    /// 8-connected components of `fg` with at least `min_area` pixels.
    fn components(fg: &[bool], w: usize, h: usize, min_area: u32) -> Vec<DetectedObject> {
        let mut seen = vec![false; w * h];
        let mut out = Vec::new();
        let mut stack = Vec::new();
        for start in 0..w * h {
            if !fg[start] || seen[start] {
                continue;
            }
            seen[start] = true;
            stack.push(start);
            let (mut sx, mut sy, mut n) = (0f64, 0f64, 0u32);
            let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
            while let Some(i) = stack.pop() {
                let (x, y) = (i % w, i / w);
                sx += x as f64;
                sy += y as f64;
                n += 1;
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
                for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                    for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                        let j = ny * w + nx;
                        if fg[j] && !seen[j] {
                            seen[j] = true;
                            stack.push(j);
                        }
                    }
                }
            }
            if n >= min_area {
                out.push(DetectedObject {
                    index: out.len() as u32,
                    bbox: BBox {
                        x: x0 as u32,
                        y: y0 as u32,
                        width: (x1 - x0 + 1) as u32,
                        height: (y1 - y0 + 1) as u32,
                    },
                    centroid: ((sx / n as f64) as f32, (sy / n as f64) as f32),
                    area_px: n,
                    mean_rgb: [0.0; 3],
                    mask: Mask::new(1, 1),
                    patch: RgbFrame::new(1, 1),
                });
            }
        }
        out
    }

    #[test]
    fn every_vehicle_crosses_three_lines_once_in_order() {
        // All traffic on highway comes towards the camera (down the image): horizontal lines at
        // y = 100, 150, 200 across the whole frame must each count the same vehicles, "down"
        // only, in that order in time.
        let ys = [100.0, 150.0, 200.0];
        let lines = ys
            .iter()
            .enumerate()
            .map(|(i, &y)| CountingLine {
                name: format!("y{i}"),
                start: [0.0, y],
                end: [320.0, y],
                lanes: vec![],
                directions: default_directions(),
            })
            .collect();
        let cfg = CountingConfig {
            lines,
            ..Default::default()
        };
        cfg.validate_in_frame(320, 240).unwrap();
        let reference = cfg.reference_point;
        let mut counter = Counter::new(cfg).unwrap();
        let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
        let mut crossings = Vec::new();
        let mut summaries = Vec::new();
        let mut obs = Vec::new();
        let mut born_at = BTreeMap::new();
        for f in FRAMES {
            let path = format!("{DATA}/cdnet/highway/groundtruth/gt{f:06}.png");
            let img = image::open(&path)
                .unwrap_or_else(|e| panic!("{path}: {e}"))
                .to_luma8();
            let (w, h) = img.dimensions();
            let fg: Vec<bool> = img.as_raw().iter().map(|&v| v == 255).collect();
            let objects = components(&fg, w as usize, h as usize, 50);
            let meta = FrameMeta {
                index: f,
                pts_seconds: f as f64 / 30.0,
            };
            let mut pairs = Vec::new();
            for (i, o) in objects.iter().enumerate() {
                for t in 0..tracker.previous_level().len() {
                    if tracker.is_plausible(t, o, f) {
                        let p = tracker.predicted_centroid(t, f);
                        let d = (o.centroid.0 - p.0).hypot(o.centroid.1 - p.1);
                        pairs.push((d, i, t));
                    }
                }
            }
            pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
            let mut assignment = vec![None; objects.len()];
            let mut taken = vec![false; tracker.previous_level().len()];
            for (_, i, t) in pairs {
                if assignment[i].is_none() && !taken[t] {
                    assignment[i] = Some(t);
                    taken[t] = true;
                }
            }
            let update = tracker.update(meta, objects, &assignment);
            tracker.observations(&update, reference, &mut obs);
            for (o, m) in obs.iter().zip(&update.matched_previous) {
                if m.is_none() {
                    born_at.insert(o.track_id, o.point);
                }
            }
            let ended: Vec<u64> = update.ended_ids().collect();
            crossings.extend(counter.update(meta, &obs, &ended));
            summaries.extend(update.ended);
        }
        let at_end = tracker.finish();
        let alive_at_end: BTreeSet<u64> = at_end.iter().map(|s| s.id).collect();
        summaries.extend(at_end);

        assert!(
            crossings.iter().all(|c| c.direction == "down"),
            "{crossings:?}"
        );
        let mut per_line: Vec<BTreeMap<u64, u64>> = vec![BTreeMap::new(); ys.len()];
        for c in &crossings {
            let li = c.line[1..].parse::<usize>().unwrap();
            assert!(
                per_line[li].insert(c.track_id, c.frame).is_none(),
                "track {} counted twice on {}",
                c.track_id,
                c.line
            );
        }
        let counted: BTreeSet<u64> = per_line.iter().flat_map(|m| m.keys().copied()).collect();
        assert!(!counted.is_empty());
        let h = DEFAULT_HYSTERESIS_PX;
        for id in &counted {
            let s = summaries.iter().find(|s| s.id == *id).unwrap();
            assert!(s.confirmed, "track {id}");
            let frames: Vec<Option<u64>> = per_line.iter().map(|m| m.get(id).copied()).collect();
            let crossed: Vec<usize> = (0..ys.len()).filter(|&i| frames[i].is_some()).collect();
            let (first, last) = (crossed[0], crossed[crossed.len() - 1]);
            // The lines crossed are consecutive, in time order, within the track's life.
            assert_eq!(
                crossed,
                (first..=last).collect::<Vec<_>>(),
                "track {id}: {frames:?}"
            );
            for w in crossed.windows(2) {
                assert!(frames[w[0]] < frames[w[1]], "track {id}: {frames:?}");
            }
            assert!(s.first_frame <= frames[first].unwrap());
            assert!(frames[last].unwrap() <= s.last_frame);
            // Skipping an earlier line only if born beyond it (split from a merged blob).
            if first > 0 {
                assert!(
                    born_at[id].1 >= ys[first - 1] - h,
                    "track {id}: born at {:?}",
                    born_at[id]
                );
            }
            // Missing a later line only if still in view when the stream ends.
            if last + 1 < ys.len() {
                assert!(
                    alive_at_end.contains(id),
                    "track {id} lost before line {}",
                    last + 1
                );
            }
        }
        // The totals agree with the crossings.
        let totals = counter.totals();
        for (li, m) in per_line.iter().enumerate() {
            assert_eq!(totals[2 * li].count, m.len() as u64);
            assert_eq!(totals[2 * li + 1].count, 0);
        }
    }
}
