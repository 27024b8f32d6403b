//! Line crossing: counting-line geometry, the reference point of an object, sides beyond the
//! hysteresis band, and the meetings of a path with a line that make a passage (the "did this
//! point cross this line" logic of the [`Counter`](super::Counter)).

use crate::config::ConfigError;
use crate::frame::FrameMeta;
use serde::{Deserialize, Serialize};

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
    #[serde(deserialize_with = "point")]
    pub start: [f32; 2],
    /// Second point `[x, y]`.
    #[serde(deserialize_with = "point")]
    pub end: [f32; 2],
    /// Lane boundaries as fractions of the way from `start` to `end`.
    #[serde(default)]
    pub lanes: Vec<f32>,
    /// Direction names: `[left-to-right, right-to-left]`.
    #[serde(default = "default_directions", deserialize_with = "directions")]
    pub directions: [String; 2],
}

/// A point `[x, y]`: exactly two numbers (serde's arrays ignore what follows the second).
fn point<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f32; 2], D::Error> {
    exactly_two(d, "a point [x, y] of 2 numbers")
}

/// The direction names: exactly two.
fn directions<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[String; 2], D::Error> {
    exactly_two(d, "2 direction names [left-to-right, right-to-left]")
}

/// A list of exactly two `T`, or an error saying `expected` and how many were given.
fn exactly_two<'de, D: serde::Deserializer<'de>, T: Deserialize<'de>>(
    d: D,
    expected: &str,
) -> Result<[T; 2], D::Error> {
    let v: Vec<T> = Vec::deserialize(d)?;
    let n = v.len();
    <[T; 2]>::try_from(v)
        .map_err(|_| serde::de::Error::custom(format!("expected {expected}, found {n} values")))
}

/// Default direction names, right for a line drawn left to right across the image.
pub fn default_directions() -> [String; 2] {
    ["down".to_string(), "up".to_string()]
}

/// Most lanes a counting line may have (roadwatch choice: the widest roads have a dozen).
pub const MAX_LANES: u32 = 64;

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

    pub(super) fn length(&self) -> f32 {
        let (ux, uy) = (self.end[0] - self.start[0], self.end[1] - self.start[1]);
        (ux * ux + uy * uy).sqrt()
    }

    /// Checks this line alone; `field` is its dotted path, e.g. `counting.lines[0]`.
    pub(super) fn validate(&self, field: &str) -> Result<(), ConfigError> {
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
        if self.lanes.len() >= MAX_LANES as usize {
            return Err(ConfigError::invalid(
                format!("{field}.lanes"),
                format!(
                    "line `{name}` has {} lane boundaries; at most {} ({MAX_LANES} lanes) are allowed",
                    self.lanes.len(),
                    MAX_LANES - 1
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

/// Default distance a reference point must reach on each side of a line for a passage, pixels.
///
/// roadwatch choice: blob centroids and box edges jitter by 1-2 px from frame to frame at 320x240,
/// so 3 px keeps a vehicle standing on the line from being counted while costing nothing for a
/// moving one.
pub const DEFAULT_HYSTERESIS_PX: f32 = 3.0;

/// Side of a line beyond the hysteresis band.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Side {
    Left,
    Right,
}

/// Where a track's path met a line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Passage {
    /// Fraction along `start -> end` of the meeting point.
    pub(super) fraction: f32,
    /// First frame with the point on the line or beyond it.
    pub(super) frame: u64,
    /// Presentation time of `frame`, seconds.
    pub(super) pts: f64,
    /// Side the path was heading to.
    pub(super) towards: Side,
}

/// Whether a vehicle has been counted at a line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Status {
    /// Not counted yet.
    Open,
    /// Passed while unconfirmed: counted when the track gets confirmed and the box centre has met
    /// the line.
    Pending(Passage),
    /// Passed by a confirmed track whose box centre has not met the line yet: counted when it
    /// does, or at the passage's own time if the track ends first (tracking lost the vehicle
    /// half way over the line).
    Timing(Passage),
    /// Counted (the passage as counted); the line is done for this track.
    Counted(Passage),
}

/// A vehicle's path against one line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct LineState {
    /// Last side the point was on beyond the hysteresis band (`None` until it first leaves it).
    pub(super) settled: Option<Side>,
    /// Latest meeting with the line since the point was last beyond the band.
    pub(super) meeting: Option<Passage>,
    /// Latest meeting of the vehicle's box centre with the line: it times the passage.
    pub(super) centre: Option<Passage>,
    /// Counted yet, or pending confirmation.
    pub(super) status: Status,
}

/// The state of a path that has not met the line yet.
pub(super) const FRESH: LineState = LineState {
    settled: None,
    meeting: None,
    centre: None,
    status: Status::Open,
};

/// Where the path step `q -> p` (`d` = signed distance of `p`) reaches or leaves the line, if
/// it does: the meeting frame is the first with the point on the line or beyond it. `current` is
/// the meeting recorded so far, kept when the point leaves the line the way it reached it.
pub(super) fn meeting(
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

/// The state against `line` of a vehicle born beyond it, at reference point `point` with box
/// centre `centre` in frame `meta.0`, from a part of a blob cut by the splitter, whose parent
/// vehicle (its state `parent` against the line, moving `velocity` pixels a frame, first seen in
/// frame `meta.1`) came from the other side of the line or has passed it towards this side: the
/// vehicle crossed the line inside the parent's blob, and its path starts with that passage
/// pending confirmation, where its reference point met the line going back along `velocity`,
/// timed when its box centre did (no earlier than `meta.1`, at `frame_seconds` a frame), or by
/// the box centre's own meeting still to come. If instead the parent came from the vehicle's
/// side (settled there, or passed from there), the vehicle came from there too: its path starts
/// settled on that side, with no passage (measured 2026-12-21, seventeenth session: a platoon's
/// front car cut off inside the band as it reached the line went uncounted; platoons up 5.1% ->
/// 3.4% off, every other generalisation condition, the scorecard and the goldens unchanged).
/// `None` if the parent did neither, the vehicle is on the line, the parent does not move
/// towards its side, or the meeting lies off the segment. The side is the side of the line the
/// vehicle is on, inside the hysteresis band too (a cut made just after the vehicle met the line;
/// a move back beyond the band undoes the passage as for any pending one).
pub(super) fn inherited(
    line: &CountingLine,
    parent: &LineState,
    velocity: (f32, f32),
    (point, centre): ((f32, f32), (f32, f32)),
    (meta, first_frame): (FrameMeta, u64),
    frame_seconds: f64,
) -> Option<LineState> {
    let d = line.signed_distance(point);
    let side = if d > 0.0 {
        Side::Right
    } else if d < 0.0 {
        Side::Left
    } else {
        return None;
    };
    let crossed = match parent.status {
        Status::Counted(m) | Status::Timing(m) | Status::Pending(m) => m.towards == side,
        Status::Open => parent.settled.is_some_and(|s| s != side),
    };
    // The speed towards the right side of the line, pixels a frame (signed distances are affine).
    let vn = line.signed_distance(velocity) - line.signed_distance((0.0, 0.0));
    let towards = match side {
        Side::Right => vn > 0.0,
        Side::Left => vn < 0.0,
    };
    if !crossed {
        // The parent came from this side (it was last settled here, or passed from here to the
        // other): so did the vehicle, inside its blob. Its path starts settled here even when it
        // is born inside the band (a cut made as it reaches the line), so that its passage is
        // counted as any other; beyond the band its first step would settle it here anyway.
        let from_here = match parent.status {
            Status::Counted(m) | Status::Timing(m) | Status::Pending(m) => m.towards != side,
            Status::Open => parent.settled == Some(side),
        };
        return from_here.then_some(LineState {
            settled: Some(side),
            ..FRESH
        });
    }
    if !towards {
        return None;
    }
    let back = d / vn;
    let fraction = line.fraction((point.0 - velocity.0 * back, point.1 - velocity.1 * back));
    if !(0.0..=1.0).contains(&fraction) {
        return None;
    }
    // Frames since the box centre met the line (none yet if it has not: its meeting times it).
    let ago = (line.signed_distance(centre) / vn).max(0.0).round() as u64;
    let frame = meta
        .index
        .saturating_sub(ago)
        .max(first_frame.min(meta.index));
    Some(LineState {
        settled: Some(side),
        meeting: None,
        centre: None,
        status: Status::Pending(Passage {
            fraction,
            frame,
            pts: meta.pts_seconds - (meta.index - frame) as f64 * frame_seconds,
            towards: side,
        }),
    })
}

impl Side {
    /// Index of the direction of a passage towards this side: 0 (`directions[0]`) for left to
    /// right, 1 for right to left.
    pub(super) fn direction_index(self) -> usize {
        match self {
            Side::Right => 0,
            Side::Left => 1,
        }
    }
}

/// Where one observation is against one line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Position {
    /// Signed distance of the reference point.
    pub(super) d: f32,
    /// Side of the reference point beyond the hysteresis band, if it is beyond it.
    pub(super) side: Option<Side>,
    /// Signed distance of the centroid: its net motion towards the right side since a vehicle
    /// was first seen is this minus the signed distance of the vehicle's origin.
    pub(super) dc: f32,
}

impl Position {
    /// Reference point `p` and centroid `c` against `line`, with a hysteresis band of `h` pixels.
    pub(super) fn of(line: &CountingLine, p: (f32, f32), c: (f32, f32), h: f32) -> Self {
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
        Self { d, side, dc }
    }
}

/// One step of a vehicle's path against one line: from `prev` to the observed reference point
/// `now`, at position `at`; `origin` is the centroid where the vehicle was first seen and `h` the
/// hysteresis.
#[derive(Debug, Clone, Copy)]
pub(super) struct PathStep<'a> {
    /// The line.
    pub(super) line: &'a CountingLine,
    /// Previous point of the path and its frame.
    pub(super) prev: ((f32, f32), FrameMeta),
    /// This observation's reference point and its frame.
    pub(super) now: ((f32, f32), FrameMeta),
    /// Where this observation is against the line.
    pub(super) at: Position,
    /// Centroid where the vehicle was first seen.
    pub(super) origin: (f32, f32),
    /// Hysteresis, pixels.
    pub(super) h: f32,
    /// Previous box centre of the path (`None` right after the vehicle moved on to another track:
    /// no meeting is drawn across the jump) and this observation's box centre.
    pub(super) centre: (Option<(f32, f32)>, (f32, f32)),
    /// Where the vehicle was last seen on its own, as a fraction along the line, when its lane
    /// comes from there rather than from where the path met the line (inside a merged blob, or
    /// right after it moved on from another track).
    pub(super) own: Option<f32>,
}

impl LineState {
    /// Follows the path `step` against its line and returns the passage to count now, if any
    /// (the line then counts this vehicle no more): records the meetings of the reference point
    /// and of the box centre with the line, settles the side once the point is beyond the band,
    /// and counts a pending passage once `confirmed` and once the box centre has met the line the
    /// same way (the passage then carries the frame and time of that meeting).
    pub(super) fn step(&mut self, step: &PathStep<'_>, confirmed: bool) -> Option<Passage> {
        if matches!(self.status, Status::Counted(_)) {
            return None;
        }
        let PathStep {
            line, prev, now, ..
        } = *step;
        if let Some(m) = meeting(line, self.meeting, prev, now, step.at.d) {
            self.meeting = Some(m);
        }
        if let (Some(q), c) = step.centre {
            let dc = line.signed_distance(c);
            if let Some(m) = meeting(line, self.centre, (q, prev.1), (c, now.1), dc) {
                self.centre = Some(m);
            }
        }
        if let Some(side) = step.at.side {
            self.settle(step, side);
        }
        let middle = line.signed_distance(step.centre.1);
        self.take_pending(confirmed, step.own, middle)
    }

    /// The point is beyond the band on `side`: a move from the other side is a passage (pending
    /// until the track is confirmed) when its meeting with the line heads there, lies within the
    /// segment and the centroid moved that way by at least the hysteresis; a move back undoes a
    /// pending passage.
    fn settle(&mut self, step: &PathStep<'_>, side: Side) {
        if self.settled.is_some_and(|s| s != side) {
            let moved = step.at.dc - step.line.signed_distance(step.origin);
            let along = match side {
                Side::Right => moved,
                Side::Left => -moved,
            };
            let h = step.h;
            match self.status {
                Status::Open => {
                    if let Some(m) = self.meeting.filter(|m| {
                        m.towards == side
                            && (0.0..=1.0).contains(&m.fraction)
                            && along > 0.0
                            && along >= h
                    }) {
                        self.status = Status::Pending(m);
                    }
                }
                // Back where it came from before being confirmed: no net passage.
                Status::Pending(m) if m.towards != side => self.status = Status::Open,
                _ => {}
            }
        }
        self.settled = Some(side);
        self.meeting = None;
    }

    /// A pending passage, counted now if the track is `confirmed` and the box centre has met the
    /// line towards the same side: where the reference point met the line (its lane), when the
    /// box centre did.
    ///
    /// The lane is settled when the track is confirmed: at `own` if given, else where the path met
    /// the line. A middle already beyond the line (signed distance `middle`) with no meeting seen
    /// (it passed before the track was first seen, or across a jump to another track) is counted
    /// now, at the time the reference point met the line.
    fn take_pending(&mut self, confirmed: bool, own: Option<f32>, middle: f32) -> Option<Passage> {
        let (m, first) = match self.status {
            Status::Pending(m) if confirmed => (
                Passage {
                    fraction: own.unwrap_or(m.fraction),
                    ..m
                },
                true,
            ),
            Status::Timing(m) => (m, false),
            _ => return None,
        };
        let beyond = match m.towards {
            Side::Right => middle >= 0.0,
            Side::Left => middle <= 0.0,
        };
        match self.centre {
            Some(c) if c.towards == m.towards => {
                let counted = Passage {
                    frame: c.frame,
                    pts: c.pts,
                    ..m
                };
                self.status = Status::Counted(counted);
                Some(counted)
            }
            _ if first && beyond => {
                self.status = Status::Counted(m);
                Some(m)
            }
            _ => {
                self.status = Status::Timing(m);
                None
            }
        }
    }

    /// The passage waiting for the box centre when the vehicle's track ends, counted at the time
    /// the reference point met the line.
    pub(super) fn take_timing(&mut self) -> Option<Passage> {
        match self.status {
            Status::Timing(m) => {
                self.status = Status::Counted(m);
                Some(m)
            }
            _ => None,
        }
    }
}
