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
//! - a passage is **timed by the box centre**: it is counted when the centre of the vehicle's
//!   bounding box meets the line the same way, with that frame and time, which is half way
//!   between the frames where the vehicle image first and last touches the line (how passages
//!   are timed by hand), whichever way it drives; with the bottom of the box as the reference
//!   point, the front of a vehicle driving down the image and the rear of one driving up would
//!   otherwise be timed. The lane stays where the reference point met the line. A vehicle whose
//!   track ends after the reference point passed but before the box centre met the line (the
//!   tracker lost it half way over) is counted at the reference point's time; one still half way
//!   over when the stream ends ([`Counter::finish`]) is not counted;
//! - the side a track is first seen on (beyond the hysteresis band) is where it starts: a track
//!   born beyond the line, e.g. from a blob that split, has passed nothing, except a vehicle of
//!   its own born from a part of a blob the splitter cut ([`TrackObservation::cut`]) beyond a
//!   line that a vehicle of the track it split off came over or passed towards that side: it
//!   crossed the line inside that blob, unseen (vehicles that arrived merged and were cut only
//!   after their front had passed), and is counted once confirmed, where its reference point met
//!   the line going back along its parent's motion and when its box centre did. Measured
//!   2026-12-21: the platoon scenes' counts up the image 18.6% -> 9.3% off, every other
//!   generalisation condition and the real-data scorecard unchanged;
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
//!   ([`MIN_VEHICLE_TRAVEL_PX`], [`MIN_VEHICLE_SPEED_PX`], [`MIN_VEHICLE_FAR_TRAVEL_PX`]) move on: a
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

mod carry;
mod crossing;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod timing_tests;

pub use carry::{MIN_VEHICLE_FAR_TRAVEL_PX, MIN_VEHICLE_SPEED_PX, MIN_VEHICLE_TRAVEL_PX};
pub use crossing::{
    CountingLine, DEFAULT_HYSTERESIS_PX, MAX_LANES, MIN_LINE_LENGTH_PX, default_directions,
};
// Shared with the track module, defined below both; re-exported here for compatibility.
pub use crate::observation::{MAX_PARENTS, Parents, ReferencePoint, TrackObservation};

use crate::config::{ConfigError, check_range};
use crate::frame::FrameMeta;
use crate::records::Crossing;
use carry::{Carried, Tracks};
use crossing::{Passage, PathStep, Position};
use serde::{Deserialize, Serialize};

/// Most counting lines a config may have (roadwatch choice: a junction needs a few dozen; every
/// line is tested against every tracked vehicle in every frame, so the bound also bounds that work).
pub const MAX_LINES: usize = 256;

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
    /// Checks the number of lines (at most [`MAX_LINES`]), names (non-empty, unique), geometry (finite, at least [`MIN_LINE_LENGTH_PX`] long),
    /// lane boundaries (strictly increasing in `(0, 1)`), direction names (non-empty, distinct)
    /// and the hysteresis. Field names in errors are prefixed `counting.`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("counting.hysteresis_px", self.hysteresis_px, 0.0, 10_000.0)?;
        if self.lines.len() > MAX_LINES {
            return Err(ConfigError::invalid(
                "counting.lines",
                format!(
                    "{} lines; at most {MAX_LINES} are allowed",
                    self.lines.len()
                ),
            ));
        }
        let mut names = std::collections::HashSet::with_capacity(self.lines.len());
        for (i, line) in self.lines.iter().enumerate() {
            let field = format!("counting.lines[{i}]");
            line.validate(&field)?;
            if !names.insert(line.name.as_str()) {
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

/// Counts tracks crossing the configured lines; see the module docs for the rules.
#[derive(Debug, Clone)]
pub struct Counter {
    cfg: CountingConfig,
    tracks: Tracks,
    /// Per line, per lane, `[left-to-right, right-to-left]` counts.
    counts: Vec<Vec<[u64; 2]>>,
    /// The first frame updated: the mean frame duration since times passages estimated between
    /// frames.
    first: Option<FrameMeta>,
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
            tracks: Tracks::default(),
            counts,
            first: None,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &CountingConfig {
        &self.cfg
    }

    /// Takes the observed tracks of frame `meta` and the ids of the tracks that ended in it;
    /// returns the crossings counted in this frame, in observation order then line order.
    ///
    /// A crossing reported late (the track was confirmed after its passage, or the box centre met
    /// the line after the reference point) carries the frame and time of the box centre's meeting
    /// with the line. Tracks not observed keep their state until they end; the state of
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
        let first = *self.first.get_or_insert(meta);
        let frames = meta.index.saturating_sub(first.index);
        let frame_seconds = if frames > 0 {
            (meta.pts_seconds - first.pts_seconds) / frames as f64
        } else {
            0.0
        };
        for obs in observations.iter().filter(|o| o.is_finite()) {
            self.observe(meta, frame_seconds, obs, out);
        }
        for &id in ended {
            for mut v in self.tracks.end(id) {
                self.count_waiting(id, &mut v, out);
            }
        }
    }

    /// Ends every track still held at the end of the stream, counting nothing more: a passage
    /// still waiting for its box centre is of a vehicle that was half way over the line when
    /// the stream ended.
    pub fn finish(&mut self) {
        self.tracks = Tracks::default();
    }

    /// Counts the passages of vehicle `v`, dropped by track `track_id` as it ended, that were
    /// waiting for the box centre.
    fn count_waiting(&mut self, track_id: u64, v: &mut Carried, out: &mut Vec<Crossing>) {
        for (li, line) in self.cfg.lines.iter().enumerate() {
            if let Some(m) = v.lines[li].take_timing() {
                out.push(count_passage(line, &mut self.counts[li], track_id, m));
            }
        }
    }

    /// Follows one observation of frame `meta`: its track's state (made or given its vehicles
    /// back if need be), the path of every vehicle it carries against every line, counting the
    /// passages into `out`, then the paths move on to this observation (`frame_seconds`: the mean
    /// frame duration since the first frame, for passages timed between frames).
    fn observe(
        &mut self,
        meta: FrameMeta,
        frame_seconds: f64,
        obs: &TrackObservation,
        out: &mut Vec<Crossing>,
    ) {
        let h = self.cfg.hysteresis_px;
        let state = self
            .tracks
            .observed(obs, meta, &self.cfg.lines, frame_seconds);
        let merged = state.carried.len() > 1;
        state.seen_at(obs.point, meta);
        for (li, line) in self.cfg.lines.iter().enumerate() {
            let at = Position::of(line, obs.point, obs.centroid, h);
            for v in &mut state.carried {
                let own = line.fraction(v.alone);
                let own = ((merged || v.jumped) && (0.0..=1.0).contains(&own)).then_some(own);
                let step = PathStep {
                    line,
                    prev: (v.prev, v.prev_meta),
                    now: (obs.point, meta),
                    at,
                    origin: v.origin,
                    h,
                    centre: (
                        v.prev_centre,
                        if merged {
                            v.middle(obs.point)
                        } else {
                            obs.centre
                        },
                    ),
                    own,
                };
                if let Some(m) = v.lines[li].step(&step, obs.confirmed) {
                    let counts = &mut self.counts[li];
                    out.push(count_passage(line, counts, obs.track_id, m));
                }
            }
        }
        state.paths_move_to(obs.point, (obs.centroid, obs.centre), meta, merged);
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

/// Counts passage `m`, of a vehicle carried by track `track_id`, at `line` in `counts` (the
/// line's per-lane totals) and returns its crossing. The lane is at the passage's fraction, settled
/// when its track was confirmed (see [`LineState::step`](crossing::LineState)).
fn count_passage(
    line: &CountingLine,
    counts: &mut [[u64; 2]],
    track_id: u64,
    m: Passage,
) -> Crossing {
    let lane = line.lane_at(m.fraction);
    let dir = m.towards.direction_index();
    counts[lane as usize][dir] += 1;
    Crossing {
        track_id,
        line: line.name.clone(),
        lane,
        direction: line.directions[dir].clone(),
        frame: m.frame,
        pts_seconds: m.pts,
    }
}
