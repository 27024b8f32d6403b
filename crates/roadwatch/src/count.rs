//! Counting lines: a track is counted once per line when its reference point passes from one side
//! to the other.
//!
//! [`Counter`] follows each track's reference point ([`ReferencePoint`]) against every
//! [`CountingLine`] and reports a [`Crossing`] under rules meant to fix the commonest complaints
//! about traffic counters:
//! - a track is counted **at most once per line**, so stop-and-go traffic, a vehicle that turns
//!   back or a blob that flickers at the line adds nothing;
//! - only **confirmed** tracks count; a passage made while the track was still unconfirmed is
//!   reported when it gets confirmed, with the frame and time of the actual passage;
//! - a passage is a move from one side to the other **beyond `hysteresis_px`** from the line on
//!   both sides, so jitter on the line never counts, and its point (where the path meets the
//!   line) must lie **within the segment**, extended by nothing;
//! - the side a track is first seen on (beyond the hysteresis band) is where it starts: a track
//!   born beyond the line, e.g. from a blob that split, has passed nothing.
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
        if !(len >= MIN_LINE_LENGTH_PX) {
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

/// Where one track is in one frame, as the counter sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackObservation {
    /// The track.
    pub track_id: u64,
    /// Its reference point in this frame, frame pixels.
    pub point: (f32, f32),
    /// Whether the track is confirmed (as of this frame).
    pub confirmed: bool,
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

#[derive(Debug, Clone)]
struct TrackState {
    /// Previous observed reference point.
    prev: (f32, f32),
    /// Frame of `prev`.
    prev_meta: FrameMeta,
    lines: Vec<LineState>,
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
        let h = self.cfg.hysteresis_px;
        let n_lines = self.cfg.lines.len();
        for obs in observations {
            let p = obs.point;
            if !(p.0.is_finite() && p.1.is_finite()) {
                continue;
            }
            let (state, prev) = match self.tracks.get_mut(&obs.track_id) {
                Some(s) => {
                    let prev = (s.prev, s.prev_meta);
                    s.prev = p;
                    s.prev_meta = meta;
                    (s, Some(prev))
                }
                None => {
                    let s = self.tracks.entry(obs.track_id).or_insert(TrackState {
                        prev: p,
                        prev_meta: meta,
                        lines: vec![FRESH; n_lines],
                    });
                    (s, None)
                }
            };
            for (li, (line, ls)) in self.cfg.lines.iter().zip(&mut state.lines).enumerate() {
                if ls.status == Status::Counted {
                    continue;
                }
                let d = line.signed_distance(p);
                if let Some((q, q_meta)) = prev {
                    if let Some(m) = meeting(line, ls.meeting, (q, q_meta), (p, meta), d) {
                        ls.meeting = Some(m);
                    }
                }
                let side = if d > h {
                    Some(Side::Right)
                } else if d < -h {
                    Some(Side::Left)
                } else {
                    None
                };
                if let Some(side) = side {
                    if ls.settled.is_some_and(|s| s != side) && ls.status == Status::Open {
                        if let Some(m) = ls.meeting.filter(|m| {
                            m.towards == side && (0.0..=1.0).contains(&m.fraction)
                        }) {
                            ls.status = Status::Pending(m);
                        }
                    }
                    ls.settled = Some(side);
                    ls.meeting = None;
                }
                if let Status::Pending(m) = ls.status {
                    if obs.confirmed {
                        ls.status = Status::Counted;
                        let lane = line.lane_at(m.fraction);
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
        for id in ended {
            self.tracks.remove(id);
        }
        out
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
