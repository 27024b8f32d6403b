//! A junction seen through the pinhole camera of [`crate::pinhole`]: a four-arm crossing of two
//! two-lane roads (right-hand traffic), vehicles driving from one arm to another on known paths
//! (straight on, left and right turns), one zone on each arm, and the truth of every vehicle's
//! visits to the zones (entry, exit, dwell), the origin-destination matrix per interval and class,
//! and the zones' occupancy.
//!
//! Ground `X` is across the image (right positive), `Y` away from the camera; the crossing's
//! centre is at `(0, CENTRE_Y_M)`. A vehicle is a flat rectangle (its footprint) centred on its
//! path and turned along it. Its reference point is, as the measures define it, the bottom centre
//! of its box in the image (here the box of the projected footprint), and it is in a zone when
//! that point is inside the zone's polygon (the zone's ground rectangle projected into the image)
//! and its box is not cut by the frame's left, right or bottom border.
//!
//! Vehicles never touch: each is scheduled later until its footprint stays [`MIN_GAP_M`] clear
//! of every other's (bounding circles) and its box [`MIN_GAP_PX`] clear of every other's in the
//! image; no movement starts (enters its origin) within [`BOUNDARY_GUARD_S`] of an interval
//! boundary, so its interval does not depend on a few milliseconds.

use crate::pinhole::{COLOURS, PinholeConfig, class_of, project, unproject};
use crate::plan::mix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use roadwatch::calibration::CalibrationPoint;
use roadwatch::pipeline::PipelineConfig;
use roadwatch::zones::{OdMovement, Polygon, Trip, ZoneConfig, ZoneVisit, od_matrix, trip};
use roadwatch::{FrameMeta, RgbFrame};
use serde::{Deserialize, Serialize};

/// Seed stream of the junction plan.
const JUNCTION_STREAM: u64 = 0x9141_0e00_0000_0010;
/// Ground `Y` of the crossing's centre, metres.
pub const CENTRE_Y_M: f64 = 30.0;
/// Half the width of each road (one 3.5 m lane each way), metres.
pub const HALF_ROAD_M: f64 = 3.5;
/// Distance of a lane's centre line from the road's, metres.
pub const LANE_OFFSET_M: f64 = 1.75;
/// Zones: from this distance beyond the crossing's edge, metres...
pub const ZONE_NEAR_M: f64 = 1.0;
/// ... to this one.
pub const ZONE_FAR_M: f64 = 8.0;
/// Smallest ground clearance between two vehicles' bounding circles, metres.
pub const MIN_GAP_M: f64 = 4.0;
/// Smallest gap between two vehicles' boxes in the image, pixels.
pub const MIN_GAP_PX: f64 = 6.0;
/// No movement starts this close to an interval boundary, seconds.
pub const BOUNDARY_GUARD_S: f64 = 0.3;
/// Stream time before the first vehicle appears, seconds.
pub const LEAD_IN_S: f64 = 2.0;
/// Time step of the truth's zone entries and exits, seconds.
const TRUTH_STEP_S: f64 = 0.002;
/// The arms, in the order of `ARM_DIRECTIONS`.
pub const ARMS: [&str; 4] = ["north", "east", "south", "west"];
/// Unit vector from the centre along each arm, ground metres.
const ARM_DIRECTIONS: [[f64; 2]; 4] = [[0.0, 1.0], [1.0, 0.0], [0.0, -1.0], [-1.0, 0.0]];
/// How far from the centre a vehicle appears and vanishes on each arm, metres (the south arm
/// passes under the camera).
const ARM_LENGTH_M: [f64; 4] = [45.0, 40.0, 34.0, 40.0];

/// The default camera of the junction: higher and steeper than the road's, so that all four
/// arms are in view.
pub fn junction_camera(seed: u64) -> PinholeConfig {
    PinholeConfig {
        seed,
        camera_height_m: 15.0,
        tilt_deg: 35.0,
        interval_s: 10.0,
        ..PinholeConfig::default()
    }
}

/// One planned vehicle and its truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JunctionVehicle {
    /// 1-based id, in order of appearance.
    pub id: u64,
    /// Arm it comes from (a name of [`ARMS`]).
    pub origin: String,
    /// Arm it leaves by.
    pub destination: String,
    /// `straight`, `left` or `right`.
    pub turn: String,
    /// Length, metres.
    pub length_m: f64,
    /// Width, metres.
    pub width_m: f64,
    /// Speed along its path, m/s (constant).
    pub speed_mps: f64,
    /// Length class under the default classes.
    pub class: String,
    /// Time it appears at the start of its path, seconds.
    pub enter_s: f64,
    /// Body colour.
    pub colour: [u8; 3],
    /// The path of its centre, ground metres.
    #[serde(skip)]
    pub path: Vec<[f64; 2]>,
}

/// Occupancy truth of one zone and interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZoneOccupancyTruth {
    /// Zone name.
    pub zone: String,
    /// Start of the interval, seconds.
    pub start_s: f64,
    /// Share of the interval at least one vehicle is in the zone, percent.
    pub occupancy_pct: f64,
}

/// Everything true about a junction scene (written as `truth.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JunctionTruth {
    /// The camera and scene settings.
    pub config: PinholeConfig,
    /// The zones, image pixels: one per arm, named after it.
    pub zones: Vec<ZoneConfig>,
    /// Four calibration points the camera implies (a 16 m by 24 m trapezoid around the crossing).
    pub calibration: Vec<CalibrationPoint>,
    /// The vehicles, by id.
    pub vehicles: Vec<JunctionVehicle>,
    /// Every visit of a vehicle to a zone (`track_id` is the vehicle's id), by entry time.
    pub visits: Vec<ZoneVisit>,
    /// The OD matrix per interval and class.
    pub od: Vec<OdMovement>,
    /// Occupancy per zone and interval.
    pub occupancy: Vec<ZoneOccupancyTruth>,
}

impl JunctionTruth {
    /// The pipeline config the scene implies: the defaults with its zones, calibration points
    /// and interval.
    pub fn pipeline_config(&self) -> PipelineConfig {
        let mut config = PipelineConfig {
            zones: self.zones.clone(),
            ..PipelineConfig::default()
        };
        config.calibration.points = self.calibration.clone();
        config.measures.interval_s = self.config.interval_s;
        config
    }
}

/// A junction scene: renders any frame and knows its truth.
#[derive(Debug, Clone)]
pub struct JunctionScene {
    truth: JunctionTruth,
    ground: Vec<Option<(f32, f32)>>,
    background: Vec<u8>,
}

fn add(a: [f64; 2], b: [f64; 2], k: f64) -> [f64; 2] {
    [a[0] + k * b[0], a[1] + k * b[1]]
}

fn centre() -> [f64; 2] {
    [0.0, CENTRE_Y_M]
}

/// The right-hand normal of a travel direction.
fn right(d: [f64; 2]) -> [f64; 2] {
    [d[1], -d[0]]
}

/// A point of the lane towards the centre on arm `a`, `s` metres from the centre.
fn inbound(a: usize, s: f64) -> [f64; 2] {
    let u = ARM_DIRECTIONS[a];
    add(add(centre(), u, s), right([-u[0], -u[1]]), LANE_OFFSET_M)
}

/// A point of the lane away from the centre on arm `a`, `s` metres from the centre.
fn outbound(a: usize, s: f64) -> [f64; 2] {
    let u = ARM_DIRECTIONS[a];
    add(add(centre(), u, s), right(u), LANE_OFFSET_M)
}

/// The turn from arm `a` to arm `b` (`a != b`).
fn turn(a: usize, b: usize) -> &'static str {
    match (b + 4 - a) % 4 {
        2 => "straight",
        1 => "left",
        _ => "right",
    }
}

/// The path from arm `a` to arm `b`: along the inbound lane to the crossing's edge, a quadratic
/// Bézier curve through the lanes' intersection (a straight line when going straight on), and
/// the outbound lane to the arm's end; points every few decimetres.
fn path(a: usize, b: usize) -> Vec<[f64; 2]> {
    let start = inbound(a, ARM_LENGTH_M[a]);
    let p0 = inbound(a, HALF_ROAD_M);
    let p2 = outbound(b, HALF_ROAD_M);
    let end = outbound(b, ARM_LENGTH_M[b]);
    let mut out = vec![start];
    let straight = turn(a, b) == "straight";
    // The intersection of the two lanes' lines: the inbound lane runs along -u_a, the outbound
    // along u_b; for perpendicular arms it is the corner of the two lanes.
    let ua = ARM_DIRECTIONS[a];
    let control = if straight {
        [(p0[0] + p2[0]) / 2.0, (p0[1] + p2[1]) / 2.0]
    } else {
        // p0 + t (-ua) = p2 + s ub: the component of p0 along ub-perpendicular is kept.
        [
            if ua[0] == 0.0 { p0[0] } else { p2[0] },
            if ua[1] == 0.0 { p0[1] } else { p2[1] },
        ]
    };
    let n = 40;
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let m = |i: usize| {
            (1.0 - t) * (1.0 - t) * p0[i] + 2.0 * (1.0 - t) * t * control[i] + t * t * p2[i]
        };
        out.push([m(0), m(1)]);
    }
    out.push(end);
    // Densify the straight parts.
    let mut dense = vec![out[0]];
    for w in out.windows(2) {
        let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        let steps = (d / 0.25).ceil().max(1.0) as usize;
        for k in 1..=steps {
            let t = k as f64 / steps as f64;
            dense.push([
                w[0][0] + t * (w[1][0] - w[0][0]),
                w[0][1] + t * (w[1][1] - w[0][1]),
            ]);
        }
    }
    dense
}

/// Centre and unit heading `d` metres along `path`; `None` beyond its ends.
fn along(path: &[[f64; 2]], d: f64) -> Option<([f64; 2], [f64; 2])> {
    if d < 0.0 {
        return None;
    }
    let mut rest = d;
    for w in path.windows(2) {
        let v = [w[1][0] - w[0][0], w[1][1] - w[0][1]];
        let len = (v[0] * v[0] + v[1] * v[1]).sqrt();
        if len <= 0.0 {
            continue;
        }
        if rest <= len {
            let h = [v[0] / len, v[1] / len];
            return Some((add(w[0], h, rest), h));
        }
        rest -= len;
    }
    None
}

/// Where a vehicle is at time `t`: its centre and heading.
#[derive(Debug, Clone, Copy)]
struct Pose {
    c: [f64; 2],
    h: [f64; 2],
}

impl JunctionVehicle {
    fn pose(&self, t: f64) -> Option<Pose> {
        let (c, h) = along(&self.path, self.speed_mps * (t - self.enter_s))?;
        Some(Pose { c, h })
    }

    fn leave_s(&self) -> f64 {
        let len: f64 = self
            .path
            .windows(2)
            .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
            .sum();
        self.enter_s + len / self.speed_mps
    }

    fn corners(&self, p: &Pose) -> [[f64; 2]; 4] {
        let n = [-p.h[1], p.h[0]];
        let (l, w) = (self.length_m / 2.0, self.width_m / 2.0);
        [
            add(add(p.c, p.h, l), n, w),
            add(add(p.c, p.h, l), n, -w),
            add(add(p.c, p.h, -l), n, -w),
            add(add(p.c, p.h, -l), n, w),
        ]
    }

    fn covers(&self, p: &Pose, g: [f64; 2]) -> bool {
        let d = [g[0] - p.c[0], g[1] - p.c[1]];
        let a = d[0] * p.h[0] + d[1] * p.h[1];
        let b = -d[0] * p.h[1] + d[1] * p.h[0];
        a.abs() <= self.length_m / 2.0 && b.abs() <= self.width_m / 2.0
    }

    fn radius(&self) -> f64 {
        (self.length_m.powi(2) + self.width_m.powi(2)).sqrt() / 2.0
    }
}

/// The image box `[x0, y0, x1, y1]` of a footprint; `None` if a corner is behind the camera.
fn image_box(c: &PinholeConfig, corners: &[[f64; 2]; 4]) -> Option<[f64; 4]> {
    let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    for g in corners {
        let p = project(c, g[0], g[1])?;
        b = [
            b[0].min(p[0]),
            b[1].min(p[1]),
            b[2].max(p[0]),
            b[3].max(p[1]),
        ];
    }
    Some(b)
}

/// The vehicle's reference point at time `t` (bottom centre of its box), `None` when off the
/// road or its box is cut by the frame's left, right or bottom border.
fn reference(c: &PinholeConfig, v: &JunctionVehicle, t: f64) -> Option<[f64; 2]> {
    let b = image_box(c, &v.corners(&v.pose(t)?))?;
    let (w, h) = (c.width as f64, c.height as f64);
    if b[0] < 0.5 || b[2] > w - 1.5 || b[3] > h - 1.5 || b[1] > h || b[2] < 0.0 {
        return None;
    }
    Some([(b[0] + b[2]) / 2.0, b[3]])
}

/// The zones: per arm, the road's width from [`ZONE_NEAR_M`] to [`ZONE_FAR_M`] beyond the
/// crossing's edge, projected into the image.
fn zones(c: &PinholeConfig) -> Vec<ZoneConfig> {
    (0..4)
        .map(|a| {
            let u = ARM_DIRECTIONS[a];
            let n = [-u[1], u[0]];
            let near = HALF_ROAD_M + ZONE_NEAR_M;
            let far = HALF_ROAD_M + ZONE_FAR_M;
            let w = HALF_ROAD_M + 0.5;
            let g = [
                add(add(centre(), u, near), n, -w),
                add(add(centre(), u, far), n, -w),
                add(add(centre(), u, far), n, w),
                add(add(centre(), u, near), n, w),
            ];
            ZoneConfig {
                name: ARMS[a].to_string(),
                points: g
                    .iter()
                    .map(|p| {
                        let q = project(c, p[0], p[1]).unwrap_or([0.0, 0.0]);
                        let r = |v: f64| (v * 100.0).round() / 100.0;
                        [r(q[0]), r(q[1])]
                    })
                    .collect(),
            }
        })
        .collect()
}

/// The true visits of `v` to `zones`, sampled every [`TRUTH_STEP_S`].
fn visits(c: &PinholeConfig, zones: &[(String, Polygon)], v: &JunctionVehicle) -> Vec<ZoneVisit> {
    let end = v.leave_s().min(c.frames as f64 / c.fps);
    let mut inside: Vec<Option<f64>> = vec![None; zones.len()];
    let mut out = Vec::new();
    let mut t = v.enter_s;
    let close = |out: &mut Vec<ZoneVisit>, zone: &str, a: f64, b: f64| {
        let enter_frame = (a * c.fps).ceil() as u64;
        let leave_frame = ((b * c.fps).floor() as u64).max(enter_frame);
        out.push(ZoneVisit {
            track_id: v.id,
            zone: zone.to_string(),
            enter_frame,
            leave_frame,
            enter_s: a,
            leave_s: b,
            dwell_s: b - a,
        });
    };
    while t <= end {
        let r = reference(c, v, t);
        for (k, (name, poly)) in zones.iter().enumerate() {
            let now = r.is_some_and(|p| poly.contains(p));
            match (now, inside[k]) {
                (true, None) => inside[k] = Some(t - TRUTH_STEP_S / 2.0),
                (false, Some(a)) => {
                    close(&mut out, name, a, t - TRUTH_STEP_S / 2.0);
                    inside[k] = None;
                }
                _ => {}
            }
        }
        t += TRUTH_STEP_S;
    }
    for (k, (name, _)) in zones.iter().enumerate() {
        if let Some(a) = inside[k] {
            close(&mut out, name, a, end);
        }
    }
    out.sort_by(|a, b| a.enter_s.total_cmp(&b.enter_s));
    out
}

/// Whether `b` keeps clear of `a` on the ground and in the image while both are on the road.
fn clear(c: &PinholeConfig, a: &JunctionVehicle, b: &JunctionVehicle) -> bool {
    let t0 = a.enter_s.max(b.enter_s);
    let t1 = a.leave_s().min(b.leave_s());
    let mut t = t0;
    while t <= t1 {
        if let (Some(pa), Some(pb)) = (a.pose(t), b.pose(t)) {
            let d = ((pa.c[0] - pb.c[0]).powi(2) + (pa.c[1] - pb.c[1]).powi(2)).sqrt();
            if d < a.radius() + b.radius() + MIN_GAP_M {
                return false;
            }
            if let (Some(ba), Some(bb)) =
                (image_box(c, &a.corners(&pa)), image_box(c, &b.corners(&pb)))
            {
                let gx = (ba[0] - bb[2]).max(bb[0] - ba[2]);
                let gy = (ba[1] - bb[3]).max(bb[1] - ba[3]);
                if gx.max(gy) < MIN_GAP_PX {
                    return false;
                }
            }
        }
        t += 0.04;
    }
    true
}

/// Vehicle kinds: (length range, width, share): cars, and vans and small lorries, lengths kept
/// at least 1.5 m from the default class limits.
const KINDS: [((f64, f64), f64, f64); 2] = [((3.6, 5.0), 1.8, 0.8), ((8.5, 10.0), 2.4, 0.2)];

fn plan(c: &PinholeConfig, polys: &[(String, Polygon)]) -> Vec<(JunctionVehicle, Vec<ZoneVisit>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(mix(c.seed ^ JUNCTION_STREAM));
    let duration = c.frames as f64 / c.fps;
    let mut all: Vec<(JunctionVehicle, Vec<ZoneVisit>)> = Vec::new();
    let mut t = LEAD_IN_S;
    while t < duration {
        let a = rng.random_range(0..4usize);
        let b = (a + rng.random_range(1..4usize)) % 4;
        let kind = usize::from(rng.random_range(0.0..1.0) >= KINDS[0].2);
        let ((lo, hi), width_m, _) = KINDS[kind];
        let length_m = rng.random_range(lo..hi);
        let mut v = JunctionVehicle {
            id: 0,
            origin: ARMS[a].to_string(),
            destination: ARMS[b].to_string(),
            turn: turn(a, b).to_string(),
            length_m,
            width_m,
            speed_mps: rng.random_range(7.0..11.0),
            class: class_of(length_m),
            enter_s: t,
            colour: COLOURS[rng.random_range(0..COLOURS.len())],
            path: path(a, b),
        };
        let mut placed = None;
        while v.enter_s < duration {
            if all.iter().all(|(o, _)| clear(c, o, &v)) {
                let vs = visits(c, polys, &v);
                let starts = vs.first().map(|f| f.enter_s);
                let guarded = starts.is_some_and(|s| {
                    let k = (s / c.interval_s).round() * c.interval_s;
                    (s - k).abs() > BOUNDARY_GUARD_S
                });
                // The vehicle must have left its last zone a second before the end.
                let done = vs.last().is_some_and(|l| l.leave_s + 1.0 < duration)
                    && v.leave_s() < duration + 30.0;
                let both = trip(&vs, None)
                    .is_some_and(|m| m.origin == v.origin && m.destination == v.destination);
                if guarded && done && both {
                    placed = Some(vs);
                    break;
                }
                if !done {
                    break;
                }
            }
            v.enter_s += 0.2;
        }
        if let Some(vs) = placed {
            t = v.enter_s + rng.random_range(0.5..2.5);
            all.push((v, vs));
        } else {
            t += 1.0;
        }
    }
    all.sort_by(|a, b| a.0.enter_s.total_cmp(&b.0.enter_s));
    for (i, (v, vs)) in all.iter_mut().enumerate() {
        v.id = i as u64 + 1;
        for x in vs.iter_mut() {
            x.track_id = v.id;
        }
    }
    all
}

impl JunctionScene {
    /// Plans the traffic of `config` (see [`junction_camera`]) and renders the empty crossing.
    pub fn new(config: PinholeConfig) -> Self {
        let zones = zones(&config);
        let polys: Vec<(String, Polygon)> = zones
            .iter()
            .map(|z| (z.name.clone(), Polygon::new(z.points.clone())))
            .collect();
        let planned = plan(&config, &polys);
        let mut visits: Vec<ZoneVisit> = planned.iter().flat_map(|(_, v)| v.clone()).collect();
        visits.sort_by(|a, b| {
            a.enter_s
                .total_cmp(&b.enter_s)
                .then(a.track_id.cmp(&b.track_id))
        });
        let trips: Vec<Trip> = planned
            .iter()
            .map(|(v, vs)| Trip {
                track_id: v.id,
                origin: v.origin.clone(),
                destination: v.destination.clone(),
                start_s: vs.first().map_or(v.enter_s, |f| f.enter_s),
                class: v.class.clone(),
            })
            .collect();
        let od = od_matrix(&trips, config.interval_s);
        let occupancy = occupancy(&config, &zones, &visits);
        let calibration = [[-8.0, 16.0], [8.0, 16.0], [-12.0, 48.0], [12.0, 48.0]]
            .iter()
            .filter_map(|&g: &[f64; 2]| {
                Some(CalibrationPoint {
                    image: project(&config, g[0], g[1])?,
                    ground: g,
                })
            })
            .collect();
        let (w, h) = (config.width, config.height);
        let mut ground = Vec::with_capacity(w as usize * h as usize);
        for r in 0..h {
            for col in 0..w {
                ground.push(
                    unproject(&config, col as f64, r as f64).map(|(x, y)| (x as f32, y as f32)),
                );
            }
        }
        let mut scene = Self {
            truth: JunctionTruth {
                config,
                zones,
                calibration,
                vehicles: planned.into_iter().map(|(v, _)| v).collect(),
                visits,
                od,
                occupancy,
            },
            ground,
            background: Vec::new(),
        };
        scene.background = scene.road();
        scene
    }

    /// The truth.
    pub fn truth(&self) -> &JunctionTruth {
        &self.truth
    }

    /// Number of frames.
    pub fn frames(&self) -> u32 {
        self.truth.config.frames
    }

    /// Index and presentation time of frame `i`.
    pub fn frame_meta(&self, i: u32) -> FrameMeta {
        FrameMeta {
            index: i as u64,
            pts_seconds: i as f64 / self.truth.config.fps,
        }
    }

    fn road(&self) -> Vec<u8> {
        let c = &self.truth.config;
        let mut out = vec![0u8; c.width as usize * c.height as usize * 3];
        let mut rng = ChaCha8Rng::seed_from_u64(mix(c.seed ^ JUNCTION_STREAM ^ 0x77));
        for (i, g) in self.ground.iter().enumerate() {
            let grain: f64 = rng.random_range(-5.0..5.0);
            let rgb = match *g {
                None => [150.0, 175.0, 205.0],
                Some((x, y)) => {
                    let (ax, ay) = ((x as f64).abs(), (y as f64 - CENTRE_Y_M).abs());
                    if ax < HALF_ROAD_M || ay < HALF_ROAD_M {
                        [100.0 + grain, 100.0 + grain, 104.0 + grain]
                    } else if ax < HALF_ROAD_M + 1.0 || ay < HALF_ROAD_M + 1.0 {
                        [122.0 + grain, 120.0 + grain, 116.0 + grain]
                    } else {
                        [72.0 + grain, 108.0 + grain, 52.0 + grain]
                    }
                }
            };
            for k in 0..3 {
                out[i * 3 + k] = rgb[k].round().clamp(0.0, 255.0) as u8;
            }
        }
        out
    }

    /// Renders frame `i`.
    pub fn render(&self, i: u32) -> RgbFrame {
        let c = &self.truth.config;
        let t = i as f64 / c.fps;
        let mut buf = self.background.clone();
        let on: Vec<(&JunctionVehicle, Pose)> = self
            .truth
            .vehicles
            .iter()
            .filter_map(|v| Some((v, v.pose(t)?)))
            .collect();
        if !on.is_empty() {
            for (p, g) in self.ground.iter().enumerate() {
                let Some((x, y)) = *g else { continue };
                let g = [x as f64, y as f64];
                for (v, pose) in &on {
                    if v.covers(pose, g) {
                        buf[p * 3..p * 3 + 3].copy_from_slice(&v.colour);
                    }
                }
            }
        }
        if c.noise_sigma > 0.0 {
            let mut rng =
                ChaCha8Rng::seed_from_u64(mix(c.seed ^ JUNCTION_STREAM ^ (i as u64) << 20));
            for b in buf.iter_mut() {
                let n: f64 = (0..3).map(|_| rng.random_range(-1.0..1.0)).sum::<f64>();
                *b = (*b as f64 + n * c.noise_sigma).round().clamp(0.0, 255.0) as u8;
            }
        }
        RgbFrame::from_raw(c.width, c.height, buf)
            .unwrap_or_else(|_| RgbFrame::new(c.width, c.height))
    }

    /// The truth as JSON.
    pub fn truth_json(&self) -> String {
        serde_json::to_string_pretty(&self.truth).unwrap_or_default()
    }
}

/// Per zone and interval, the union of the true visits within the interval over its length.
fn occupancy(
    c: &PinholeConfig,
    zones: &[ZoneConfig],
    visits: &[ZoneVisit],
) -> Vec<ZoneOccupancyTruth> {
    let duration = c.frames as f64 / c.fps;
    let n = (duration / c.interval_s).ceil() as usize;
    let mut out = Vec::new();
    for z in zones {
        let mut spans: Vec<(f64, f64)> = visits
            .iter()
            .filter(|v| v.zone == z.name)
            .map(|v| (v.enter_s, v.leave_s))
            .collect();
        spans.sort_by(|a, b| a.0.total_cmp(&b.0));
        for k in 0..n {
            let (t0, t1) = (k as f64 * c.interval_s, (k + 1) as f64 * c.interval_s);
            let mut covered = 0.0;
            let mut reach = f64::MIN;
            for &(a, b) in &spans {
                let a = a.max(reach).max(t0);
                let b = b.min(t1);
                if b > a {
                    covered += b - a;
                }
                reach = reach.max(b.min(t1));
            }
            out.push(ZoneOccupancyTruth {
                zone: z.name.clone(),
                start_s: t0,
                occupancy_pct: 100.0 * covered / c.interval_s,
            });
        }
    }
    out
}

/// Writes `scene` under `dir`: `input/in000001.png` .. and `truth.json` ([`JunctionTruth`]).
pub fn write_junction(scene: &JunctionScene, dir: &std::path::Path) -> std::io::Result<()> {
    let input = dir.join("input");
    std::fs::create_dir_all(&input)?;
    let c = &scene.truth.config;
    for i in 0..scene.frames() {
        image::save_buffer_with_format(
            input.join(format!("in{:06}.png", i + 1)),
            scene.render(i).as_raw(),
            c.width,
            c.height,
            image::ExtendedColorType::Rgb8,
            image::ImageFormat::Png,
        )
        .map_err(std::io::Error::other)?;
    }
    std::fs::write(dir.join("truth.json"), scene.truth_json())
}
