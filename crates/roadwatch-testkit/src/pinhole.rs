//! Scenes seen through a pinhole camera over a flat ground plane, with metric truth: vehicles of
//! known length drive at known speeds (m/s) in their lanes, shrinking with distance; the truth
//! holds each vehicle's speed, length and length class, the headways and gaps at the counting
//! line, the occupancy of each lane's detection zone per interval, and the four image/ground
//! calibration points the camera implies.
//!
//! The camera stands `camera_height_m` above the median of a two-lane road (lane 0 on the left
//! carries traffic towards the camera, "down" the image; lane 1 away from it, "up"), looking along
//! the road and tilted down by `tilt_deg`, focal length `focal_px`, principal point at the image
//! centre. Ground `X` is across the road (right positive), `Y` along it away from the camera.
//! Vehicles are drawn as their footprints (flat rectangles on the road, no height): the box of a
//! footprint is the box the measures assume (see `roadwatch::measures`), so the scene tests the
//! geometry, timing and fits; the bias of a tall vehicle's roof is not modelled.
//!
//! Pixel coordinates are pixel-centre ones: pixel `(c, r)` covers `c ± 0.5`, `r ± 0.5`, and is
//! drawn in a vehicle's colour when its centre lies on the vehicle's footprint.

use crate::plan::mix;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use roadwatch::calibration::CalibrationPoint;
use roadwatch::count::{CountingLine, default_directions};
use roadwatch::measures::MeasuresConfig;
use roadwatch::pipeline::PipelineConfig;
use roadwatch::{FrameMeta, RgbFrame};
use serde::{Deserialize, Serialize};

/// Seed stream of the pinhole traffic plan.
const PINHOLE_STREAM: u64 = 0x9141_0e00_0000_0004;
/// Lane width, metres (a motorway lane, 3.5 to 3.75 m in Europe and the US).
pub const LANE_WIDTH_M: f64 = 3.5;
/// Width of the median between the two lanes, metres.
pub const MEDIAN_M: f64 = 2.0;
/// Width of the shoulder beyond each lane, metres.
pub const SHOULDER_M: f64 = 1.0;
/// Ground distance along the road where vehicles appear or vanish, metres (beyond it they are too
/// small to see).
pub const FAR_Y_M: f64 = 75.0;
/// Ground distance of the counting line, metres.
pub const LINE_Y_M: f64 = 30.0;
/// Smallest ground gap between two vehicles of a lane, metres (keeps their blobs apart).
pub const MIN_GAP_M: f64 = 10.0;
/// Dashed lane marking: dash and gap lengths, metres (the common 3 m / 9 m pattern).
pub const DASH_M: f64 = 3.0;
/// Gap between dashes, metres.
pub const DASH_GAP_M: f64 = 9.0;
/// Stream time before the first vehicle appears, seconds (the background is learnt meanwhile).
pub const LEAD_IN_S: f64 = 2.0;
/// Name of the counting line.
pub const PINHOLE_LINE: &str = "main";

/// A pinhole scene's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PinholeConfig {
    /// Seed of the traffic plan and the noise.
    pub seed: u64,
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Frames per second.
    pub fps: f64,
    /// Number of frames.
    pub frames: u32,
    /// Camera height above the road, metres.
    pub camera_height_m: f64,
    /// Downward tilt of the optical axis from the horizontal, degrees.
    pub tilt_deg: f64,
    /// Focal length, pixels.
    pub focal_px: f64,
    /// Sensor noise, standard deviation in grey levels.
    pub noise_sigma: f64,
    /// Interval of the occupancy truth, seconds.
    pub interval_s: f64,
    /// Length of a lane's detection zone around the line, metres.
    pub zone_length_m: f64,
}

impl Default for PinholeConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            width: 320,
            height: 240,
            fps: 25.0,
            frames: 750,
            camera_height_m: 12.0,
            tilt_deg: 15.0,
            focal_px: 300.0,
            noise_sigma: 2.0,
            interval_s: 10.0,
            zone_length_m: roadwatch::measures::DEFAULT_ZONE_LENGTH_M,
        }
    }
}

/// One planned vehicle and its truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PinholeVehicle {
    /// 1-based id, in order of appearance.
    pub id: u64,
    /// Lane 0 (towards the camera, `down`) or 1 (away, `up`).
    pub lane: u32,
    /// Direction name at the counting line.
    pub direction: String,
    /// Length, metres.
    pub length_m: f64,
    /// Width, metres.
    pub width_m: f64,
    /// Speed, m/s (constant).
    pub speed_mps: f64,
    /// Length class under the default classes.
    pub class: String,
    /// Time the vehicle appears, seconds.
    pub enter_s: f64,
    /// Time its end nearest the camera (front towards it, rear away) passes the line, seconds.
    pub line_s: f64,
    /// Time headway to the vehicle before in the lane at the line, seconds.
    pub headway_s: Option<f64>,
    /// Gap: the headway less the leader's length over its speed, seconds.
    pub gap_s: Option<f64>,
    /// Body colour.
    pub colour: [u8; 3],
}

impl PinholeVehicle {
    /// Ground `Y` of the end nearest the camera at time `t`; `None` when not on the road.
    fn near_y(&self, t: f64) -> Option<f64> {
        let dt = t - self.enter_s;
        if dt < 0.0 {
            return None;
        }
        let y = if self.lane == 0 {
            FAR_Y_M - self.length_m - self.speed_mps * dt
        } else {
            -10.0 + self.speed_mps * dt
        };
        (y + self.length_m > -10.0 && y < FAR_Y_M).then_some(y)
    }

    fn x_centre(&self) -> f64 {
        let c = MEDIAN_M / 2.0 + LANE_WIDTH_M / 2.0;
        if self.lane == 0 { -c } else { c }
    }
}

/// Occupancy truth of one lane and interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OccupancyTruth {
    /// Lane.
    pub lane: u32,
    /// Start of the interval, seconds.
    pub start_s: f64,
    /// Share of the interval the zone is covered, percent.
    pub occupancy_pct: f64,
}

/// Everything true about a pinhole scene (written as `truth.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PinholeTruth {
    /// The scene's settings.
    pub config: PinholeConfig,
    /// The counting line, pixels.
    pub line: CountingLine,
    /// The four calibration points the camera implies.
    pub calibration: Vec<CalibrationPoint>,
    /// The vehicles, by id.
    pub vehicles: Vec<PinholeVehicle>,
    /// Occupancy per lane and interval.
    pub occupancy: Vec<OccupancyTruth>,
}

impl PinholeTruth {
    /// The pipeline config the scene implies: the defaults with its counting line, its
    /// calibration points and its measure interval and detection-zone length.
    pub fn pipeline_config(&self) -> PipelineConfig {
        let mut config = PipelineConfig::default();
        config.counting.lines = vec![self.line.clone()];
        config.calibration.points = self.calibration.clone();
        config.measures.interval_s = self.config.interval_s;
        config.measures.zone_length_m = self.config.zone_length_m;
        config
    }
}

/// A pinhole scene: renders any frame and knows its truth.
#[derive(Debug, Clone)]
pub struct PinholeScene {
    truth: PinholeTruth,
    /// Per pixel, the ground point its centre sees (`None` above the horizon).
    ground: Vec<Option<(f32, f32)>>,
    background: Vec<u8>,
}

/// The camera's ground-to-image mapping (pixel-centre coordinates), `None` behind the camera.
pub(crate) fn project(c: &PinholeConfig, x: f64, y: f64) -> Option<[f64; 2]> {
    let (s, co) = c.tilt_deg.to_radians().sin_cos();
    let h = c.camera_height_m;
    let forward = y * co + h * s;
    if forward <= 1e-9 {
        return None;
    }
    let down = h * co - y * s;
    let cx = (c.width as f64 - 1.0) / 2.0;
    let cy = (c.height as f64 - 1.0) / 2.0;
    Some([
        cx + c.focal_px * x / forward,
        cy + c.focal_px * down / forward,
    ])
}

/// The ground point an image point sees; `None` at or above the horizon.
pub(crate) fn unproject(c: &PinholeConfig, u: f64, v: f64) -> Option<(f64, f64)> {
    let (s, co) = c.tilt_deg.to_radians().sin_cos();
    let h = c.camera_height_m;
    let cx = (c.width as f64 - 1.0) / 2.0;
    let cy = (c.height as f64 - 1.0) / 2.0;
    // Ray direction in the world: right, forward and down components.
    let (a, b) = ((u - cx) / c.focal_px, (v - cy) / c.focal_px);
    let dir_y = co - b * s;
    let dir_z = -(s + b * co);
    if dir_z >= -1e-9 {
        return None;
    }
    let k = h / -dir_z;
    Some((k * a, k * dir_y))
}

pub(crate) fn class_of(length_m: f64) -> String {
    MeasuresConfig::default()
        .class_of(length_m)
        .unwrap_or("unclassified")
        .to_string()
}

impl PinholeScene {
    /// Plans the traffic and renders the empty road.
    pub fn new(config: PinholeConfig) -> Self {
        let vehicles = plan(&config);
        let (w, h) = (config.width, config.height);
        let mut ground = Vec::with_capacity(w as usize * h as usize);
        for r in 0..h {
            for c in 0..w {
                ground.push(
                    unproject(&config, c as f64, r as f64).map(|(x, y)| (x as f32, y as f32)),
                );
            }
        }
        let half = MEDIAN_M / 2.0 + LANE_WIDTH_M + SHOULDER_M;
        let line_px = |x: f64| project(&config, x, LINE_Y_M).unwrap_or([0.0, 0.0]);
        let (a, b) = (line_px(-half), line_px(half));
        let line = CountingLine {
            name: PINHOLE_LINE.to_string(),
            start: [a[0] as f32, a[1] as f32],
            end: [b[0] as f32, b[1] as f32],
            lanes: vec![0.5],
            directions: default_directions(),
        };
        let road = MEDIAN_M / 2.0 + LANE_WIDTH_M;
        let calibration = [[-road, 20.0], [road, 20.0], [-road, 60.0], [road, 60.0]]
            .iter()
            .filter_map(|&g| {
                Some(CalibrationPoint {
                    image: project(&config, g[0], g[1])?,
                    ground: g,
                })
            })
            .collect();
        let occupancy = occupancy_truth(&config, &vehicles);
        let mut scene = Self {
            truth: PinholeTruth {
                config,
                line,
                calibration,
                vehicles,
                occupancy,
            },
            ground,
            background: Vec::new(),
        };
        scene.background = scene.road();
        scene
    }

    /// The truth.
    pub fn truth(&self) -> &PinholeTruth {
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
        let mut rng = ChaCha8Rng::seed_from_u64(mix(c.seed ^ PINHOLE_STREAM ^ 0x77));
        let road = MEDIAN_M / 2.0 + LANE_WIDTH_M;
        for (i, g) in self.ground.iter().enumerate() {
            let grain: f64 = rng.random_range(-5.0..5.0);
            let rgb = match *g {
                None => [150.0, 175.0, 205.0],
                Some((x, y)) => {
                    let (x, y) = (x as f64, y as f64);
                    let ax = x.abs();
                    let dashed = (y.rem_euclid(DASH_M + DASH_GAP_M)) < DASH_M;
                    if (ax - road).abs() < 0.1 || (ax < 0.1 && dashed) {
                        [220.0, 220.0, 214.0]
                    } else if ax < road {
                        [100.0 + grain, 100.0 + grain, 104.0 + grain]
                    } else if ax < road + SHOULDER_M {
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
        let on: Vec<(&PinholeVehicle, f64)> = self
            .truth
            .vehicles
            .iter()
            .filter_map(|v| Some((v, v.near_y(t)?)))
            .collect();
        if !on.is_empty() {
            for (p, g) in self.ground.iter().enumerate() {
                let Some((x, y)) = *g else { continue };
                let (x, y) = (x as f64, y as f64);
                for (v, near) in &on {
                    if y >= *near
                        && y <= near + v.length_m
                        && (x - v.x_centre()).abs() <= v.width_m / 2.0
                        && y < FAR_Y_M
                    {
                        buf[p * 3..p * 3 + 3].copy_from_slice(&v.colour);
                    }
                }
            }
        }
        if c.noise_sigma > 0.0 {
            let mut rng =
                ChaCha8Rng::seed_from_u64(mix(c.seed ^ PINHOLE_STREAM ^ (i as u64) << 20));
            for b in buf.iter_mut() {
                // Sum of three uniforms: near-normal, variance 3 * (2a)^2 / 12 = a^2.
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

/// Body colours, well away from the asphalt grey.
pub(crate) const COLOURS: [[u8; 3]; 8] = [
    [225, 225, 222],
    [25, 25, 30],
    [180, 30, 30],
    [30, 60, 160],
    [220, 190, 40],
    [40, 120, 60],
    [200, 110, 30],
    [120, 40, 140],
];

/// Vehicle kinds: (length range, width, share): cars, rigid lorries and buses, articulated
/// lorries; lengths kept at least 1.5 m from the default class limits.
const KINDS: [((f64, f64), f64, f64); 3] = [
    ((3.6, 5.0), 1.8, 0.7),
    ((8.5, 12.5), 2.5, 0.15),
    ((16.5, 18.5), 2.5, 0.15),
];

fn plan(c: &PinholeConfig) -> Vec<PinholeVehicle> {
    let mut rng = ChaCha8Rng::seed_from_u64(mix(c.seed ^ PINHOLE_STREAM));
    let duration = c.frames as f64 / c.fps;
    let mut all = Vec::new();
    for lane in 0..2u32 {
        let base: f64 = rng.random_range(17.0..25.0);
        let mut t = LEAD_IN_S + rng.random_range(0.0..1.5);
        let mut prev: Option<PinholeVehicle> = None;
        loop {
            let r: f64 = rng.random_range(0.0..1.0);
            let kind = if r < KINDS[0].2 {
                0
            } else if r < KINDS[0].2 + KINDS[1].2 {
                1
            } else {
                2
            };
            let ((lo, hi), width_m, _) = KINDS[kind];
            let length_m = rng.random_range(lo..hi);
            let speed_mps = base + rng.random_range(-2.0..2.0);
            let mut v = PinholeVehicle {
                id: 0,
                lane,
                direction: default_directions()[lane as usize].clone(),
                length_m,
                width_m,
                speed_mps,
                class: class_of(length_m),
                enter_s: t,
                line_s: 0.0,
                headway_s: None,
                gap_s: None,
                colour: COLOURS[rng.random_range(0..COLOURS.len())],
            };
            // Push the entry later until the ground gap to the leader holds all along.
            if let Some(p) = &prev {
                while !clear(p, &v, duration) {
                    v.enter_s += 0.1;
                }
            }
            v.line_s = line_time(&v);
            if v.line_s + 2.0 > duration {
                break;
            }
            t = v.enter_s + rng.random_range(0.5..3.0);
            prev = Some(v.clone());
            all.push(v);
        }
    }
    all.sort_by(|a, b| a.enter_s.total_cmp(&b.enter_s));
    for (i, v) in all.iter_mut().enumerate() {
        v.id = i as u64 + 1;
    }
    for lane in 0..2 {
        let mut leader: Option<(f64, f64, f64)> = None;
        let mut lane_vs: Vec<&mut PinholeVehicle> =
            all.iter_mut().filter(|v| v.lane == lane).collect();
        lane_vs.sort_by(|a, b| a.line_s.total_cmp(&b.line_s));
        for v in lane_vs {
            if let Some((t, l, s)) = leader {
                v.headway_s = Some(v.line_s - t);
                v.gap_s = Some(v.line_s - t - l / s);
            }
            leader = Some((v.line_s, v.length_m, v.speed_mps));
        }
    }
    all
}

/// Whether `b`, entering after `a` in the same lane, stays [`MIN_GAP_M`] behind it while both are
/// on the road (sampled every 0.05 s).
fn clear(a: &PinholeVehicle, b: &PinholeVehicle, duration: f64) -> bool {
    let mut t = b.enter_s;
    while t < duration + 5.0 {
        match (a.near_y(t), b.near_y(t)) {
            (Some(ya), Some(yb)) => {
                let gap = if a.lane == 0 {
                    yb - (ya + a.length_m)
                } else {
                    ya - (yb + b.length_m)
                };
                if gap < MIN_GAP_M {
                    return false;
                }
            }
            (None, _) | (_, None) => {
                if t > b.enter_s + 1.0 && b.near_y(t).is_none() {
                    return true;
                }
            }
        }
        t += 0.05;
    }
    true
}

/// When the end nearest the camera passes [`LINE_Y_M`].
fn line_time(v: &PinholeVehicle) -> f64 {
    let travel = if v.lane == 0 {
        FAR_Y_M - v.length_m - LINE_Y_M
    } else {
        LINE_Y_M + 10.0
    };
    v.enter_s + travel / v.speed_mps
}

/// Per lane and interval, the share of time a vehicle's footprint overlaps the zone
/// `LINE_Y_M ± zone / 2`.
fn occupancy_truth(c: &PinholeConfig, vehicles: &[PinholeVehicle]) -> Vec<OccupancyTruth> {
    let duration = c.frames as f64 / c.fps;
    let z = c.zone_length_m / 2.0;
    let n = (duration / c.interval_s).ceil() as usize;
    let mut out = Vec::new();
    for lane in 0..2u32 {
        let zones: Vec<(f64, f64)> = vehicles
            .iter()
            .filter(|v| v.lane == lane)
            .map(|v| {
                // Towards the camera the near end is the front: it enters the zone z / v before
                // the line, the rear leaves (z + length) / v after. Away, the near end is the
                // rear: the front enters (z + length) / v before, the rear leaves z / v after.
                let (before, after) = if v.lane == 0 {
                    (z, z + v.length_m)
                } else {
                    (z + v.length_m, z)
                };
                (
                    v.line_s - before / v.speed_mps,
                    v.line_s + after / v.speed_mps,
                )
            })
            .collect();
        for k in 0..n {
            let (t0, t1) = (k as f64 * c.interval_s, (k + 1) as f64 * c.interval_s);
            let mut covered = 0.0;
            for &(a, b) in &zones {
                covered += (b.min(t1) - a.max(t0)).max(0.0);
            }
            out.push(OccupancyTruth {
                lane,
                start_s: t0,
                occupancy_pct: 100.0 * covered / c.interval_s,
            });
        }
    }
    out
}

/// Writes `scene` under `dir`: `input/in000001.png` .. (1-based, as CDnet) and `truth.json`
/// ([`PinholeTruth`]).
pub fn write_pinhole(scene: &PinholeScene, dir: &std::path::Path) -> std::io::Result<()> {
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
