//! Traffic planning: vehicle specs (kind, size, colour, speed, lane) and spawn times that keep the
//! promised gaps, plus the planned overtakes of [`SceneMode::Overtaking`].

use crate::config::{
    Condition, FIRST_FRAME_LEAD_IN, PLATOON_MAX_GAP_PX, PLATOON_VEHICLES, PLATOONS,
    QUEUE_STOP_SECONDS, QUEUE_VEHICLES, SceneConfig, SceneMode,
};
use crate::geometry::{Geometry, Rect, gap, shadow_rect, smoothstep};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Smallest gap in pixels between any two vehicle silhouettes in any frame of a
/// [`SceneMode::Separated`] scene (and between vehicles that are not an overtaking pair in
/// [`SceneMode::Overtaking`]), measured as background pixels between the rectangles along the axis
/// where they are farther apart. Roadwatch choice: wide enough that small dilations and filters do
/// not merge the blobs.
pub const MIN_GAP_PX: i32 = 8;

/// Free road between two vehicles of a queue, world pixels at scale 1. Roadwatch choice: at least
/// 10 px in the image where the queue stands, more than [`MIN_GAP_PX`].
const QUEUE_GAP_PX: f64 = 20.0;
/// Distance in pixels between the front of the first vehicle of a queue and the counting line.
/// Roadwatch choice: the queue stands clear of the line.
const QUEUE_STOP_BEFORE_LINE_PX: f64 = 10.0;

/// Seed stream of the traffic plan (mixed with the scene seed).
const PLAN_STREAM: u64 = 0x9a1e_5eed_0000_0001;

/// Road colour that vehicle colours keep away from. Roadwatch choice: the asphalt base colour.
pub(crate) const ROAD_RGB: [f32; 3] = [100.0, 100.0, 104.0];
/// Smallest RGB distance between a vehicle body colour and [`ROAD_RGB`]. Roadwatch choice: above
/// the asphalt grain, so every vehicle can be seen by a differential image.
const MIN_CONTRAST: f32 = 45.0;

/// Body colours to draw from (jittered by up to ±10 per channel): light, dark and road-like greys
/// and the common car colours.
const PALETTE: [[f32; 3]; 14] = [
    [225.0, 225.0, 222.0],
    [28.0, 28.0, 32.0],
    [175.0, 178.0, 182.0],
    [62.0, 64.0, 68.0],
    [138.0, 138.0, 143.0],
    [150.0, 148.0, 140.0],
    [170.0, 30.0, 30.0],
    [30.0, 60.0, 150.0],
    [25.0, 35.0, 80.0],
    [40.0, 110.0, 60.0],
    [220.0, 190.0, 40.0],
    [210.0, 110.0, 30.0],
    [200.0, 185.0, 150.0],
    [100.0, 30.0, 40.0],
];

/// What a vehicle is; sizes and speeds depend on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VehicleKind {
    /// 26..38 px long, 16..19 px wide at scale 1.
    Car,
    /// 36..46 px long, 18..21 px wide at scale 1.
    Van,
    /// 48..60 px long, 21..24 px wide at scale 1, cab and cargo box.
    Lorry,
}

impl VehicleKind {
    /// `(length range, width range, speed range in px/s)` at scale 1 and size factor 1.
    fn ranges(self) -> ([f64; 2], [f64; 2], [f64; 2]) {
        match self {
            VehicleKind::Car => ([26.0, 38.0], [16.0, 19.0], [100.0, 170.0]),
            VehicleKind::Van => ([36.0, 46.0], [18.0, 21.0], [95.0, 150.0]),
            VehicleKind::Lorry => ([48.0, 60.0], [21.0, 24.0], [80.0, 120.0]),
        }
    }
}

/// Which way a vehicle moves in the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Towards the camera: down the image, growing.
    Down,
    /// Away from the camera: up the image, shrinking.
    Up,
}

/// A lane change: from `t_start` for `duration` frames the lateral position moves smoothly from
/// where it was to `to_u`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LaneChange {
    pub t_start: f64,
    pub duration: f64,
    pub to_u: f64,
}

/// A stop on the way: at world position `z` the vehicle stands still for `duration` frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Hold {
    pub z: f64,
    pub duration: f64,
}

/// One planned vehicle.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Vehicle {
    pub kind: VehicleKind,
    pub dir: Direction,
    /// Lane it enters in.
    pub lane: u32,
    /// Length along the road at scale 1, pixels.
    pub len: f64,
    /// Width at scale 1, pixels.
    pub wid: f64,
    /// World speed, pixels at scale 1 per frame.
    pub speed: f64,
    /// Body colour and second colour (lorry cargo box).
    pub colour: [u8; 3],
    pub colour2: [u8; 3],
    /// Whole frame all its times count from (times below are relative to it, so that moving a
    /// vehicle by whole frames moves its silhouettes exactly).
    pub start: i64,
    /// Time (fractional frames after `start`) at which its centre is at the entry point outside
    /// the frame.
    pub t0: f64,
    /// Lateral position at entry.
    pub base_u: f64,
    /// Lane changes in time order, times relative to `start` (overtakers only).
    pub changes: Vec<LaneChange>,
    /// Index (in the plan) of the vehicle it overtakes.
    pub overtakes: Option<usize>,
    /// Where it stops and for how long (queues only).
    pub hold: Option<Hold>,
    /// Whether it casts a shadow on its right ([`Condition::CastShadow`]).
    pub shadow: bool,
}

/// Where a vehicle is in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pose {
    /// Full silhouette, possibly outside the frame.
    pub rect: Rect,
    /// Centre row (draw order: larger is nearer, drawn later).
    pub yc: f64,
}

impl Vehicle {
    fn sign(&self) -> f64 {
        match self.dir {
            Direction::Down => 1.0,
            Direction::Up => -1.0,
        }
    }

    fn z_enter(&self, g: &Geometry) -> f64 {
        let (top, bottom) = g.z_extent();
        match self.dir {
            Direction::Down => top,
            Direction::Up => bottom,
        }
    }

    /// Frames (fractional) it takes from entry to exit.
    pub fn travel_frames(&self, g: &Geometry) -> f64 {
        let (top, bottom) = g.z_extent();
        (bottom - top) / self.speed
    }

    /// Time (relative to `start`) its centre reaches the exit point.
    pub fn t1(&self, g: &Geometry) -> f64 {
        self.t0 + self.travel_frames(g) + self.hold.map_or(0.0, |h| h.duration)
    }

    /// The time it would be at if it never stopped: `t` before its hold, the hold's start during
    /// it, `t - duration` after it.
    fn moving_time(&self, g: &Geometry, t: f64) -> f64 {
        let Some(h) = self.hold else {
            return t;
        };
        let th = self.t0 + (h.z - self.z_enter(g)).abs() / self.speed;
        if t <= th {
            t
        } else if t <= th + h.duration {
            th
        } else {
            t - h.duration
        }
    }

    /// World position at time `t` (relative to `start`).
    pub fn z_at(&self, g: &Geometry, t: f64) -> f64 {
        let t = self.moving_time(g, t);
        self.z_enter(g) + self.sign() * self.speed * (t - self.t0)
    }

    /// Lateral position at time `t` (relative to `start`).
    pub fn u_at(&self, t: f64) -> f64 {
        let mut u = self.base_u;
        for c in &self.changes {
            if t <= c.t_start {
                break;
            }
            u += (c.to_u - u) * smoothstep((t - c.t_start) / c.duration);
        }
        u
    }

    /// Pose in frame `frame`, if the vehicle is on its path then.
    pub fn pose(&self, g: &Geometry, frame: i64) -> Option<Pose> {
        let t = (frame - self.start) as f64;
        if t < self.t0 || t > self.t1(g) {
            return None;
        }
        let yc = g.y_of_z(self.z_at(g, t));
        let s = g.scale(yc);
        let xc = g.x_of(self.u_at(t), yc);
        let hl = self.len * s / 2.0;
        let hw = self.wid * s / 2.0;
        let x0 = (xc - hw).round() as i32;
        let y0 = (yc - hl).round() as i32;
        let rect = Rect {
            x0,
            y0,
            x1: ((xc + hw).round() as i32).max(x0 + 1),
            y1: ((yc + hl).round() as i32).max(y0 + 1),
        };
        Some(Pose { rect, yc })
    }

    /// Frames `first..=last` in which it is on its path (possibly outside the frame).
    pub fn frame_range(&self, g: &Geometry) -> (i64, i64) {
        (
            self.start + self.t0.ceil() as i64,
            self.start + self.t1(g).floor() as i64,
        )
    }

    /// `(frame, clipped silhouette)` for every frame (possibly negative) in which part of it is
    /// inside the image. Shifting `t0` by a whole number of frames shifts these frames alike.
    fn visible_rects(&self, g: &Geometry) -> Vec<(i64, Rect)> {
        let (first, last) = self.frame_range(g);
        (first..=last)
            .filter_map(|f| {
                let p = self.pose(g, f)?;
                let mut r = p.rect;
                if self.shadow {
                    r.x1 = shadow_rect(&p.rect).x1;
                }
                Some((f, r.clip(g.width, g.height)?))
            })
            .collect()
    }
}

/// Per-frame silhouettes of the vehicles accepted so far.
struct Occupancy {
    frames: Vec<Vec<(usize, Rect)>>,
}

impl Occupancy {
    /// Whether `rects` shifted by `shift` frames keep [`MIN_GAP_PX`] from everything accepted
    /// (frames outside the sequence are not checked; callers check the sequence bounds).
    fn fits(&self, rects: &[(i64, Rect)], shift: i64) -> bool {
        rects.iter().all(|(f, r)| {
            usize::try_from(f + shift)
                .ok()
                .and_then(|f| self.frames.get(f))
                .is_none_or(|list| list.iter().all(|(_, o)| gap(r, o) >= MIN_GAP_PX))
        })
    }

    fn add(&mut self, index: usize, rects: &[(i64, Rect)], shift: i64) {
        for (f, r) in rects {
            if let Some(list) = usize::try_from(f + shift)
                .ok()
                .and_then(|f| self.frames.get_mut(f))
            {
                list.push((index, *r));
            }
        }
    }
}

/// SplitMix64 finaliser, to derive independent seeds from the scene seed.
pub(crate) fn mix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

fn uniform(rng: &mut ChaCha8Rng, r: [f64; 2]) -> f64 {
    r[0] + (r[1] - r[0]) * rng.random::<f64>()
}

fn sample_colour(rng: &mut ChaCha8Rng) -> [u8; 3] {
    for _ in 0..64 {
        let base = PALETTE[rng.random_range(0..PALETTE.len())];
        let c = base.map(|v| (v + rng.random_range(-10.0f32..=10.0)).clamp(0.0, 255.0));
        let d: f32 = c
            .iter()
            .zip(ROAD_RGB)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f32>()
            .sqrt();
        if d >= MIN_CONTRAST {
            return c.map(|v| v.round() as u8);
        }
    }
    [225, 225, 222]
}

fn sample_kind(rng: &mut ChaCha8Rng) -> VehicleKind {
    let p: f64 = rng.random();
    if p < 0.6 {
        VehicleKind::Car
    } else if p < 0.85 {
        VehicleKind::Van
    } else {
        VehicleKind::Lorry
    }
}

fn sample_vehicle(rng: &mut ChaCha8Rng, g: &Geometry, cfg: &SceneConfig, lane: u32) -> Vehicle {
    let kind = sample_kind(rng);
    let (len, wid, speed) = kind.ranges();
    let len = uniform(rng, len) * g.k;
    let wid = uniform(rng, wid) * g.k;
    let speed = uniform(rng, speed) * g.k / cfg.fps as f64;
    let colour = sample_colour(rng);
    let colour2 = sample_colour(rng);
    // Lateral jitter only where the lane has room beyond the narrowest allowed lane.
    let slack = ((g.lane_w / g.k - crate::geometry::MIN_LANE_WIDTH_PX) / 2.0).clamp(0.0, 3.0);
    let jitter = uniform(rng, [-slack, slack]) * g.k / g.lane_w;
    Vehicle {
        kind,
        dir: if g.is_down(lane) {
            Direction::Down
        } else {
            Direction::Up
        },
        lane,
        len,
        wid,
        speed,
        colour,
        colour2,
        start: 0,
        t0: 0.0,
        base_u: g.lane_centre(lane) + jitter,
        changes: Vec::new(),
        overtakes: None,
        hold: None,
        shadow: cfg.condition == Condition::CastShadow,
    }
}

/// Candidate integer times: from `target` up to `hi`, then down from `target - 1` to `lo`.
fn candidates(target: i64, lo: i64, hi: i64) -> impl Iterator<Item = i64> {
    let target = target.clamp(lo, hi.max(lo));
    (target..=hi).chain((lo..target).rev())
}

/// An overtaking pair: slow vehicle in `kerb`, the fast one behind it pulls out into `passing`.
struct PairSpec {
    slow: Vehicle,
    fast: Vehicle,
    /// Row at which the fast vehicle draws level.
    y_pass: f64,
}

fn sample_pair(
    rng: &mut ChaCha8Rng,
    g: &Geometry,
    cfg: &SceneConfig,
    kerb: u32,
    passing: u32,
) -> PairSpec {
    let mut slow = sample_vehicle(rng, g, cfg, kerb);
    let mut fast = sample_vehicle(rng, g, cfg, kerb);
    if fast.kind == VehicleKind::Lorry {
        let (len, wid, _) = VehicleKind::Car.ranges();
        fast.kind = VehicleKind::Car;
        fast.len = uniform(rng, len) * g.k;
        fast.wid = uniform(rng, wid) * g.k;
    }
    let per_frame = g.k / cfg.fps as f64;
    slow.speed = uniform(rng, [75.0, 100.0]) * per_frame;
    fast.speed = slow.speed + uniform(rng, [40.0, 60.0]) * per_frame;
    slow.base_u = g.lane_centre(kerb);
    fast.base_u = g.lane_centre(kerb);
    // Lane changes: pull out just before the rear of the slow vehicle is reached, cut back in
    // shortly after drawing level; both short enough that the silhouettes touch or overlap.
    let dv = fast.speed - slow.speed;
    let half = (fast.len + slow.len) / 2.0;
    let dur = (0.6 * half / dv).clamp(4.0, 45.0);
    fast.changes = vec![
        LaneChange {
            t_start: -1.1 * half / dv,
            duration: dur,
            to_u: g.lane_centre(passing),
        },
        LaneChange {
            t_start: 0.25 * half / dv,
            duration: dur,
            to_u: g.lane_centre(kerb),
        },
    ];
    let y_pass = uniform(rng, [0.4, 0.6]) * g.height as f64;
    PairSpec { slow, fast, y_pass }
}

impl PairSpec {
    /// The pair with the fast vehicle drawing level at frame `t_pass`.
    fn at(&self, g: &Geometry, t_pass: i64) -> (Vehicle, Vehicle) {
        let z_pass = g.z_of_y(self.y_pass);
        let mut slow = self.slow.clone();
        let mut fast = self.fast.clone();
        slow.t0 = 0.0;
        fast.t0 = 0.0;
        slow.t0 = -(z_pass - slow.z_at(g, 0.0)).abs() / slow.speed;
        fast.t0 = -(z_pass - fast.z_at(g, 0.0)).abs() / fast.speed;
        slow.start = t_pass;
        fast.start = t_pass;
        (slow, fast)
    }
}

fn fits_sequence(v: &Vehicle, g: &Geometry, frames: u32) -> bool {
    v.start as f64 + v.t0 >= 0.0 && v.start as f64 + v.t1(g) <= (frames - 1) as f64
}

/// A queue in `lane`: up to [`QUEUE_VEHICLES`] vehicles (those that stand inside the image) at one speed, each stopping behind the one in
/// front ([`QUEUE_GAP_PX`] apart, the first [`QUEUE_STOP_BEFORE_LINE_PX`] before the line) for
/// [`QUEUE_STOP_SECONDS`]. Each enters a little later than the one in front would need to keep
/// the gap, so the gaps never shrink below [`QUEUE_GAP_PX`]: it stops after the one in front
/// stopped and leaves after it left. Starts are relative to the first vehicle's (0).
fn sample_queue(
    rng: &mut ChaCha8Rng,
    g: &Geometry,
    cfg: &SceneConfig,
    lane: u32,
    line_y: f64,
) -> Vec<Vehicle> {
    let duration = (QUEUE_STOP_SECONDS * cfg.fps).round() as f64;
    let mut out: Vec<Vehicle> = Vec::new();
    for _ in 0..QUEUE_VEHICLES {
        let mut v = sample_vehicle(rng, g, cfg, lane);
        v.base_u = g.lane_centre(lane);
        let (z, start) = match out.last() {
            None => {
                let z = match v.dir {
                    Direction::Down => {
                        g.z_of_y(line_y - QUEUE_STOP_BEFORE_LINE_PX * g.k) - v.len / 2.0
                    }
                    Direction::Up => {
                        g.z_of_y(line_y + QUEUE_STOP_BEFORE_LINE_PX * g.k) + v.len / 2.0
                    }
                };
                (z, 0)
            }
            Some(front) => {
                v.speed = front.speed;
                let spacing = (front.len + v.len) / 2.0 + QUEUE_GAP_PX * g.k;
                let z = front.hold.map_or(0.0, |h| h.z) - v.sign() * spacing;
                (z, front.start + (spacing / v.speed).ceil() as i64 + 1)
            }
        };
        // The whole queue stands inside the image; a vehicle that would wait outside is left out.
        let y = g.y_of_z(z);
        let half = v.len * g.scale(y) / 2.0;
        if y - half < 0.0 || y + half > g.height as f64 {
            break;
        }
        v.start = start;
        v.hold = Some(Hold { z, duration });
        out.push(v);
    }
    out
}

/// A platoon in `lane`: [`PLATOON_VEHICLES`] vehicles at one speed, each following the one in
/// front with 0 to [`PLATOON_MAX_GAP_PX`] px between their silhouettes in every frame. `None` if
/// no spacing keeps the gaps in range.
fn sample_platoon(
    rng: &mut ChaCha8Rng,
    g: &Geometry,
    cfg: &SceneConfig,
    lane: u32,
) -> Option<Vec<Vehicle>> {
    let mut out: Vec<Vehicle> = Vec::new();
    for _ in 0..PLATOON_VEHICLES {
        let mut v = sample_vehicle(rng, g, cfg, lane);
        v.base_u = g.lane_centre(lane);
        let Some(front) = out.last() else {
            out.push(v);
            continue;
        };
        v.speed = front.speed;
        let wanted = uniform(rng, [0.0, PLATOON_MAX_GAP_PX as f64]);
        let front_rects = front.visible_rects(g);
        let placed = [wanted, 1.0, 1.5, 2.0, 0.5, 2.5]
            .into_iter()
            .find_map(|gap_px| {
                let mut c = v.clone();
                let spacing = (front.len + c.len) / 2.0 + gap_px * g.k;
                c.t0 = front.t0 + spacing / c.speed;
                let rects = c.visible_rects(g);
                let gaps: Vec<i32> = rects
                    .iter()
                    .filter_map(|(f, r)| {
                        let (_, o) = front_rects.iter().find(|(fo, _)| fo == f)?;
                        Some(gap(r, o))
                    })
                    .collect();
                let ok =
                    !gaps.is_empty() && gaps.iter().all(|&d| (0..=PLATOON_MAX_GAP_PX).contains(&d));
                ok.then_some(c)
            })?;
        out.push(placed);
    }
    Some(out)
}

/// Places a group of vehicles (a queue or a platoon) as a whole, shifted by whole frames to the
/// first time near `target` at which every member fits the sequence and keeps [`MIN_GAP_PX`] from
/// everything accepted; members may be closer to each other. Whether it was placed.
fn place_group(
    group: Vec<Vehicle>,
    g: &Geometry,
    frames: u32,
    target: i64,
    occ: &mut Occupancy,
    accepted: &mut Vec<Vehicle>,
) -> bool {
    let rects: Vec<Vec<(i64, Rect)>> = group.iter().map(|v| v.visible_rects(g)).collect();
    let last = frames as i64 - 1;
    for shift in candidates(target, 0, last) {
        let fits = group.iter().zip(&rects).all(|(v, r)| {
            let mut v = v.clone();
            v.start += shift;
            fits_sequence(&v, g, frames) && occ.fits(r, shift)
        });
        if fits {
            for (mut v, r) in group.into_iter().zip(&rects) {
                occ.add(accepted.len(), r, shift);
                v.start += shift;
                accepted.push(v);
            }
            return true;
        }
    }
    false
}

/// Plans the traffic of a scene; vehicles come back sorted by entry time (their ids are the
/// positions + 1).
pub(crate) fn plan(cfg: &SceneConfig, g: &Geometry) -> Vec<Vehicle> {
    let mut rng = ChaCha8Rng::seed_from_u64(mix(cfg.seed ^ PLAN_STREAM));
    let mut n = cfg.vehicles as usize;
    // Vehicles already on the road in the first frame: plan a longer sequence, drop its start.
    let lead_in = if cfg.condition == Condition::FirstFrame {
        FIRST_FRAME_LEAD_IN
    } else {
        0
    };
    let frames = cfg.frames + lead_in;
    let mut occ = Occupancy {
        frames: vec![Vec::new(); frames as usize],
    };
    let mut accepted: Vec<Vehicle> = Vec::new();
    let last = frames as i64 - 1;

    // Queues and platoons first: they are the most constrained after overtakes.
    if cfg.condition == Condition::Queue {
        let line_y = (crate::line_fraction(cfg.condition) as f64 * g.height as f64).round();
        // The queues wait above the line in the lanes towards the camera (below it, the up lanes
        // have no room for a queue at the bottom of the image).
        for lane in 0..g.n_down {
            let group = sample_queue(&mut rng, g, cfg, lane, line_y);
            let target = rng.random_range(0..=last / 3);
            n = n.saturating_sub(group.len());
            place_group(group, g, frames, target, &mut occ, &mut accepted);
        }
    }
    if cfg.condition == Condition::Platoon {
        for p in 0..PLATOONS {
            let lane = rng.random_range(0..g.lanes);
            let target = ((p as f64 + rng.random::<f64>()) / PLATOONS as f64 * last as f64) as i64;
            if let Some(group) = sample_platoon(&mut rng, g, cfg, lane) {
                n = n.saturating_sub(group.len());
                place_group(group, g, frames, target, &mut occ, &mut accepted);
            }
        }
    }

    // Overtaking pairs first: they are the most constrained.
    let mut singles = n;
    if cfg.mode == SceneMode::Overtaking {
        let mut dirs = Vec::new();
        if g.n_down >= 2 {
            dirs.push((0, 1));
        }
        if g.lanes - g.n_down >= 2 {
            dirs.push((g.lanes - 1, g.lanes - 2));
        }
        let pairs = (n / 6).max(1).min(n / 2);
        singles = n - 2 * pairs;
        for p in 0..pairs {
            let (kerb, passing) = dirs[p % dirs.len()];
            let spec = sample_pair(&mut rng, g, cfg, kerb, passing);
            let travel = spec.slow.travel_frames(g);
            let target = ((p as f64 + rng.random::<f64>()) / pairs as f64
                * (last as f64 - travel).max(0.0)
                + travel / 2.0) as i64;
            // The paths with the pass at frame 0; a pass at frame `t` shifts them by `t`.
            let (slow0, fast0) = spec.at(g, 0);
            let rs = slow0.visible_rects(g);
            let rf = fast0.visible_rects(g);
            if !touches(&rs, &rf) {
                continue;
            }
            for t_pass in candidates(target, 0, last) {
                let (slow, fast) = spec.at(g, t_pass);
                if !fits_sequence(&slow, g, frames)
                    || !fits_sequence(&fast, g, frames)
                    || !occ.fits(&rs, t_pass)
                    || !occ.fits(&rf, t_pass)
                {
                    continue;
                }
                let i = accepted.len();
                occ.add(i, &rs, t_pass);
                occ.add(i + 1, &rf, t_pass);
                accepted.push(slow);
                let mut fast = fast;
                fast.overtakes = Some(i);
                accepted.push(fast);
                break;
            }
        }
    }

    // Single vehicles: balanced over the lanes, entry times stratified over the sequence.
    let mut lanes: Vec<u32> = (0..singles)
        .map(|i| (i % g.lanes as usize) as u32)
        .collect();
    lanes.shuffle(&mut rng);
    let mut slots: Vec<usize> = (0..singles).collect();
    slots.shuffle(&mut rng);
    for (i, lane) in lanes.into_iter().enumerate() {
        let mut v = sample_vehicle(&mut rng, g, cfg, lane);
        let latest = (last as f64 - v.travel_frames(g)).floor() as i64;
        if latest < 0 {
            continue;
        }
        let target =
            ((slots[i] as f64 + rng.random::<f64>()) / singles as f64 * latest as f64) as i64;
        // The path entering at frame 0; entering at frame `t0` shifts it by `t0`.
        let rects = v.visible_rects(g);
        for t0 in candidates(target, 0, latest) {
            if occ.fits(&rects, t0) {
                occ.add(accepted.len(), &rects, t0);
                v.start = t0;
                accepted.push(v);
                break;
            }
        }
    }

    // Sort by entry time and remap the overtaken indices.
    let mut order: Vec<usize> = (0..accepted.len()).collect();
    let entry = |v: &Vehicle| v.start as f64 + v.t0;
    order.sort_by(|&a, &b| {
        entry(&accepted[a])
            .total_cmp(&entry(&accepted[b]))
            .then(a.cmp(&b))
    });
    let mut new_index = vec![0; accepted.len()];
    for (new, &old) in order.iter().enumerate() {
        new_index[old] = new;
    }
    order
        .iter()
        .map(|&old| {
            let mut v = accepted[old].clone();
            v.overtakes = v.overtakes.map(|o| new_index[o]);
            v.start -= lead_in as i64;
            v
        })
        .collect()
}

/// Whether two vehicles' silhouettes touch or overlap in some common frame.
fn touches(a: &[(i64, Rect)], b: &[(i64, Rect)]) -> bool {
    a.iter()
        .any(|(fa, ra)| b.iter().any(|(fb, rb)| fa == fb && gap(ra, rb) <= 0))
}

#[cfg(test)]
pub(crate) mod tests_support {
    use super::*;

    /// A white car moving down lane 0.
    pub fn vehicle() -> Vehicle {
        Vehicle {
            kind: VehicleKind::Car,
            dir: Direction::Down,
            lane: 0,
            len: 30.0,
            wid: 18.0,
            speed: 4.0,
            colour: [225, 225, 222],
            colour2: [225, 225, 222],
            start: 0,
            t0: 0.0,
            base_u: 0.5,
            changes: Vec::new(),
            overtakes: None,
            hold: None,
            shadow: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_changes_are_smooth_and_end_in_place() {
        let mut v = sample_vehicle(
            &mut ChaCha8Rng::seed_from_u64(1),
            &Geometry::new(320, 240, 4),
            &SceneConfig::default(),
            0,
        );
        v.base_u = 0.5;
        v.changes = vec![
            LaneChange {
                t_start: 10.0,
                duration: 10.0,
                to_u: 1.5,
            },
            LaneChange {
                t_start: 30.0,
                duration: 10.0,
                to_u: 0.5,
            },
        ];
        assert_eq!(v.u_at(5.0), 0.5);
        assert!((v.u_at(15.0) - 1.0).abs() < 1e-12);
        assert_eq!(v.u_at(25.0), 1.5);
        assert!((v.u_at(35.0) - 1.0).abs() < 1e-12);
        assert_eq!(v.u_at(45.0), 0.5);
    }

    #[test]
    fn colours_keep_away_from_the_road() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..500 {
            let c = sample_colour(&mut rng);
            let d: f32 = c
                .iter()
                .zip(ROAD_RGB)
                .map(|(&a, b)| (a as f32 - b).powi(2))
                .sum::<f32>()
                .sqrt();
            assert!(d >= MIN_CONTRAST - 1.0, "{c:?}");
        }
    }

    #[test]
    fn candidates_cover_the_range_once() {
        let mut c: Vec<i64> = candidates(3, 0, 6).collect();
        assert_eq!(c[..4], [3, 4, 5, 6]);
        c.sort();
        assert_eq!(c, (0..=6).collect::<Vec<_>>());
    }
}
