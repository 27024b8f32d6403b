//! # roadwatch-testkit
//!
//! Seeded synthetic traffic scenes whose truth is known exactly, for testing roadwatch: a textured
//! road in perspective (scale linear in `y`, 0.5 at the top to 1 at the bottom), lane markings and
//! verges; cars, vans and lorries of varied colours, sizes and speeds entering at one end of their
//! lane and leaving at the other; sensor noise and a slow illumination drift.
//!
//! ```
//! use roadwatch_testkit::{Scene, SceneConfig};
//! let scene = Scene::new(SceneConfig { frames: 60, ..SceneConfig::default() }).unwrap();
//! let frame = scene.render(10);
//! assert_eq!(frame.size(), (320, 240));
//! let boxes = scene.boxes_in(10); // the vehicles in frame 10 (0-based)
//! # let _ = boxes;
//! ```
//!
//! Truth: [`Scene::ground_truth`] (boxes per frame, MOT text via [`Scene::mot_text`]),
//! [`Scene::truth_mask`] (foreground per pixel), [`Scene::counting_lines`] and
//! [`Scene::crossings`] (when each vehicle's box centre passes the counting line).
//! [`write_scene`] writes all of it in the CDnet layout.
//!
//! For the tests on real data, [`shared_data::require`] finds `../shared/data` (or skips).
#![deny(missing_docs)]

mod config;
mod fingerprint;
mod geometry;
pub mod junction;
pub mod measures_eval;
pub mod pg_server;
pub mod pinhole;
mod plan;
mod render;
mod run;
pub mod shared_data;
mod write;
pub mod zones_eval;

pub use config::{
    Condition, DISTANCE_LINE_FRACTION, DISTANCE_SCALE_TOP, DRIFT_JITTER_PX, DRIFT_X_PX, DRIFT_Y_PX,
    FIRST_FRAME_LEAD_IN, JITTER_PX, JPEG_QUALITY, KNOCK_FRAME, KNOCK_PX, PLATOON_MAX_GAP_PX,
    PLATOON_VEHICLES, PLATOONS, QUEUE_STOP_SECONDS, QUEUE_VEHICLES, SHADOW_GAIN,
    SHADOW_WIDTH_FRACTION, SWAY_AMPLITUDE_PX, SWAY_PERIOD_FRAMES,
};
pub use config::{
    DEFAULT_FPS, DEFAULT_FRAMES, DEFAULT_HEIGHT_PX, DEFAULT_ILLUMINATION_DRIFT, DEFAULT_LANES,
    DEFAULT_NOISE_SIGMA, DEFAULT_SEED, DEFAULT_VEHICLES, DEFAULT_WIDTH_PX, MAX_FRAMES, MAX_SIDE_PX,
    MAX_VEHICLES, MIN_FRAMES, MIN_HEIGHT_PX, MIN_LANES, MIN_WIDTH_PX, SceneConfig, SceneMode,
};
pub use fingerprint::fnv1a;
pub use geometry::{
    ENTRY_MARGIN_PX, LANE_WIDTH_PX, MIN_LANE_WIDTH_PX, ROAD_FRACTION, SCALE_TOP, max_lanes,
    size_factor,
};
pub use plan::{Direction, MIN_GAP_PX, VehicleKind};
pub use run::{SceneRun, run_scene};
pub use write::write_scene;

use geometry::{Geometry, Rect, gap, shadow_rect};
use plan::Vehicle;
use render::{Livery, Sway};
use roadwatch::config::ConfigError;
use roadwatch::count::CountingLine;
use roadwatch::{BBox, FrameError, FrameMeta, Mask, RgbFrame};
use serde::{Deserialize, Serialize};

/// Name of the counting line of every scene.
pub const LINE_NAME: &str = "main";
/// Height of the counting line as a fraction of the frame height (plus a quarter pixel so that no
/// box centre, always a multiple of half a pixel, lies exactly on it). Roadwatch choice.
pub const LINE_HEIGHT_FRACTION: f32 = 0.6;
/// Seed stream of the camera jitter.
const JITTER_STREAM: u64 = 0x0717_0000_0000_0005;
/// Seed stream of the direction of the camera's slide or knock.
const DRIFT_STREAM: u64 = 0x0717_0000_0000_0006;

/// Height of the counting line of a condition as a fraction of the frame height.
pub(crate) fn line_fraction(condition: Condition) -> f32 {
    match condition {
        Condition::Distance => DISTANCE_LINE_FRACTION,
        _ => LINE_HEIGHT_FRACTION,
    }
}

/// One vehicle's box in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GtBox {
    /// 0-based frame index.
    pub frame: u64,
    /// 1-based vehicle id (vehicles are numbered in order of entry).
    pub id: u64,
    /// The vehicle's silhouette (a rectangle) clipped to the frame.
    pub bbox: BBox,
    /// Fraction 0..=1 of the whole silhouette that is visible: not outside the frame and not
    /// hidden behind a vehicle drawn over it (only in [`SceneMode::Overtaking`]). May be 0 for a
    /// vehicle fully hidden by another.
    pub visible: f32,
}

impl GtBox {
    /// The box centre `(x, y)` as the mean of its pixel coordinates, `x + (w - 1) / 2`, the same
    /// convention as [`roadwatch::DetectedObject::centroid`]; crossings are defined with it.
    pub fn centre(&self) -> (f64, f64) {
        (
            self.bbox.x as f64 + (self.bbox.width as f64 - 1.0) / 2.0,
            self.bbox.y as f64 + (self.bbox.height as f64 - 1.0) / 2.0,
        )
    }
}

/// A true counting-line crossing.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TruthCrossing {
    /// Line name.
    pub line: String,
    /// First frame (0-based) in which the vehicle's box centre is on the other side of the line.
    pub frame: u64,
    /// Lane along the line (0 from the line's start) at the point where the centre's path between
    /// the last frame before and this frame meets the line.
    pub lane: u32,
    /// Direction name per [`CountingLine`]: `directions[0]` left to right, `directions[1]` back.
    pub direction: String,
    /// The vehicle id ([`GtBox::id`]).
    pub track: u64,
}

/// What a planned vehicle is, for tests and reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleInfo {
    /// 1-based id.
    pub id: u64,
    /// Car, van or lorry.
    pub kind: VehicleKind,
    /// Down (towards the camera) or up.
    pub direction: Direction,
    /// Lane it enters in (0 = leftmost).
    pub lane: u32,
    /// Length along the road at scale 1, pixels.
    pub length_px: f32,
    /// Width at scale 1, pixels.
    pub width_px: f32,
    /// World speed, pixels at scale 1 per frame.
    pub speed_px_per_frame: f32,
    /// Body colour, RGB.
    pub colour: [u8; 3],
    /// First frame in which part of it is in the image.
    pub first_frame: u64,
    /// Last frame in which part of it is in the image.
    pub last_frame: u64,
    /// Id of the vehicle it overtakes (only in [`SceneMode::Overtaking`]).
    pub overtakes: Option<u64>,
}

/// A vehicle placed in a frame.
#[derive(Debug, Clone, Copy)]
struct Placed {
    vehicle: usize,
    rect: Rect,
}

/// A planned synthetic scene: renders any frame on its own and knows its exact truth.
#[derive(Debug, Clone)]
pub struct Scene {
    config: SceneConfig,
    geometry: Geometry,
    vehicles: Vec<Vehicle>,
    liveries: Vec<Livery>,
    /// Per frame, the vehicles in the image in draw order (far first).
    placed: Vec<Vec<Placed>>,
    background: Vec<u8>,
    noise: Vec<f32>,
    /// Boxes sorted by frame then id, and where each frame's boxes start (`frames + 1` entries).
    truth: Vec<GtBox>,
    truth_start: Vec<usize>,
    line: CountingLine,
    crossings: Vec<TruthCrossing>,
    /// Swaying verges ([`Condition::Sway`]).
    sway: Option<Sway>,
    /// Per frame, the camera shift `(dx, dy)` ([`Condition::Jitter`], [`Condition::Drift`],
    /// [`Condition::Knock`]; empty otherwise).
    jitter: Vec<(i32, i32)>,
}

impl Scene {
    /// Validates the config, plans the traffic and renders the static road.
    pub fn new(config: SceneConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let scale_top = if config.condition == Condition::Distance {
            DISTANCE_SCALE_TOP
        } else {
            SCALE_TOP
        };
        let g = Geometry::with_scale_top(config.width, config.height, config.lanes, scale_top);
        let vehicles = plan::plan(&config, &g);
        let liveries = vehicles.iter().map(Livery::of).collect();
        let mut placed: Vec<Vec<Placed>> = vec![Vec::new(); config.frames as usize];
        for (f, list) in placed.iter_mut().enumerate() {
            let mut with_y: Vec<(f64, Placed)> = vehicles
                .iter()
                .enumerate()
                .filter_map(|(i, v)| {
                    let p = v.pose(&g, f as i64)?;
                    p.rect.clip(g.width, g.height)?;
                    Some((
                        p.yc,
                        Placed {
                            vehicle: i,
                            rect: p.rect,
                        },
                    ))
                })
                .collect();
            with_y.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.vehicle.cmp(&b.1.vehicle)));
            list.extend(with_y.into_iter().map(|(_, p)| p));
        }
        let (mut truth, mut truth_start) = truth_boxes(&placed, &g);
        let line = counting_line(&g, line_fraction(config.condition));
        // The line is on the road: a shaking camera moves the vehicles in the image, not their
        // crossings, so these come from the steady camera's boxes.
        let crossings = truth_crossings(&truth, &line);
        let jitter = match config.condition {
            Condition::Jitter => jitter_offsets(config.seed, config.frames, JITTER_PX),
            Condition::Drift => drift_offsets(config.seed, config.frames),
            Condition::Knock => knock_offsets(config.seed, config.frames),
            _ => Vec::new(),
        };
        if !jitter.is_empty() {
            for (list, &(dx, dy)) in placed.iter_mut().zip(&jitter) {
                for p in list.iter_mut() {
                    p.rect = Rect {
                        x0: p.rect.x0 + dx,
                        y0: p.rect.y0 + dy,
                        x1: p.rect.x1 + dx,
                        y1: p.rect.y1 + dy,
                    };
                }
                list.retain(|p| p.rect.clip(g.width, g.height).is_some());
            }
            (truth, truth_start) = truth_boxes(&placed, &g);
            if matches!(config.condition, Condition::Drift | Condition::Knock) {
                // A sliding camera is registered to the road: the pipeline reports boxes in the
                // coordinates of the first frames, so the truth is the seen part of each vehicle
                // moved back there (within the frame).
                (truth, truth_start) = to_road(&truth, &truth_start, &jitter, &g);
            }
        }
        let sway = (config.condition == Condition::Sway).then(|| Sway::new(&g, config.seed));
        Ok(Self {
            sway,
            jitter,
            background: render::road_background(&g, config.seed),
            noise: render::noise_table(config.noise_sigma),
            config,
            geometry: g,
            vehicles,
            liveries,
            placed,
            truth,
            truth_start,
            line,
            crossings,
        })
    }

    /// The config the scene was made from.
    pub fn config(&self) -> &SceneConfig {
        &self.config
    }

    /// Number of frames.
    pub fn frames(&self) -> u32 {
        self.config.frames
    }

    /// `(width, height)` of the frames.
    pub fn size(&self) -> (u32, u32) {
        (self.config.width, self.config.height)
    }

    /// Index and presentation time (`index / fps` seconds) of frame `index`.
    pub fn frame_meta(&self, index: u32) -> FrameMeta {
        FrameMeta {
            index: index as u64,
            pts_seconds: index as f64 / self.config.fps as f64,
        }
    }

    /// The global illumination gain of frame `index`: a smooth ramp over the sequence between
    /// `1 - d/2` and `1 + d/2` (`d` = [`SceneConfig::illumination_drift`]), brightening or
    /// darkening by the seed.
    pub fn gain(&self, index: u32) -> f32 {
        let d = self.config.illumination_drift as f64;
        let n = (self.config.frames.max(2) - 1) as f64;
        let t = (index as f64 / n).min(1.0);
        let ramp = 0.5 - 0.5 * (std::f64::consts::PI * t).cos();
        let sign = if plan::mix(self.config.seed) & 1 == 0 {
            1.0
        } else {
            -1.0
        };
        (1.0 + sign * d * (ramp - 0.5)) as f32
    }

    /// Renders frame `index` (0-based). Indices past the end show the empty road.
    pub fn render(&self, index: u32) -> RgbFrame {
        let mut frame = RgbFrame::new(self.config.width, self.config.height);
        self.draw(index, frame.as_raw_mut());
        frame
    }

    /// Renders frame `index` into `frame` without allocating; fails if its size is not the scene's.
    pub fn render_into(&self, index: u32, frame: &mut RgbFrame) -> Result<(), FrameError> {
        roadwatch::frame::check_same_size(self.size(), frame.size())?;
        self.draw(index, frame.as_raw_mut());
        Ok(())
    }

    /// All frames in order.
    pub fn iter(&self) -> impl Iterator<Item = RgbFrame> + '_ {
        (0..self.config.frames).map(|i| self.render(i))
    }

    /// The empty road without gain or noise (the ideal background).
    pub fn background(&self) -> RgbFrame {
        let mut frame = RgbFrame::new(self.config.width, self.config.height);
        frame.as_raw_mut().copy_from_slice(&self.background);
        frame
    }

    fn draw(&self, index: u32, buf: &mut [u8]) {
        let (w, h) = self.size();
        match self.jitter.get(index as usize) {
            Some(&(dx, dy)) => render::copy_shifted(buf, &self.background, w, h, dx, dy),
            None => buf.copy_from_slice(&self.background),
        }
        if let Some(sway) = &self.sway {
            sway.draw(buf, w, index);
        }
        let placed = self.placed.get(index as usize).into_iter().flatten();
        for p in placed.clone().filter(|p| self.vehicles[p.vehicle].shadow) {
            render::draw_shadow(buf, w, h, &shadow_rect(&p.rect));
        }
        for p in placed {
            render::draw_vehicle(buf, w, h, &p.rect, &self.liveries[p.vehicle]);
        }
        render::expose(buf, self.gain(index), &self.noise, self.config.seed, index);
        if self.config.condition == Condition::Jpeg {
            render::jpeg_round_trip(buf, w, h, JPEG_QUALITY);
        }
    }

    /// The true foreground of frame `index`: 1 on vehicle pixels, 0 elsewhere.
    pub fn truth_mask(&self, index: u32) -> Mask {
        let (w, h) = self.size();
        let mut m = Mask::new(w, h);
        for p in self.placed.get(index as usize).into_iter().flatten() {
            if let Some(c) = p.rect.clip(w, h) {
                for y in c.y0..c.y1 {
                    let row = y as usize * w as usize;
                    m.as_raw_mut()[row + c.x0 as usize..row + c.x1 as usize].fill(1);
                }
            }
        }
        m
    }

    /// Every vehicle box of every frame, sorted by frame then id.
    pub fn ground_truth(&self) -> Vec<GtBox> {
        self.truth.clone()
    }

    /// The boxes of frame `index`, sorted by id (empty past the end).
    pub fn boxes_in(&self, index: u32) -> &[GtBox] {
        let i = index as usize;
        if i + 1 >= self.truth_start.len() {
            return &[];
        }
        &self.truth[self.truth_start[i]..self.truth_start[i + 1]]
    }

    /// The ground truth in MOTChallenge text, one line per box: `frame+1,id,x,y,w,h,1,-1,-1,-1`.
    pub fn mot_text(&self) -> String {
        let mut s = String::with_capacity(self.truth.len() * 24);
        for b in &self.truth {
            s.push_str(&format!(
                "{},{},{},{},{},{},1,-1,-1,-1\n",
                b.frame + 1,
                b.id,
                b.bbox.x,
                b.bbox.y,
                b.bbox.width,
                b.bbox.height
            ));
        }
        s
    }

    /// The counting lines: one, [`LINE_NAME`], horizontal across the road from its left edge to its
    /// right edge at [`LINE_HEIGHT_FRACTION`] of the height, lane boundaries at the lane markings,
    /// directions `["down", "up"]`.
    pub fn counting_lines(&self) -> Vec<CountingLine> {
        vec![self.line.clone()]
    }

    /// The true crossings of the counting lines, sorted by frame then track.
    pub fn crossings(&self) -> Vec<TruthCrossing> {
        self.crossings.clone()
    }

    /// The lines and true crossings as JSON: `{"lines": {"NAME": [x1,y1,x2,y2]}, "crossings":
    /// [{"line": "NAME", "frame": F, "lane": L, "direction": "down", "track": T}]}`.
    pub fn crossings_json(&self) -> String {
        let mut lines = serde_json::Map::new();
        let l = &self.line;
        lines.insert(
            l.name.clone(),
            serde_json::json!([l.start[0], l.start[1], l.end[0], l.end[1]]),
        );
        let crossings: Vec<serde_json::Value> = self
            .crossings
            .iter()
            .map(|c| {
                serde_json::json!({
                    "line": c.line, "frame": c.frame, "lane": c.lane,
                    "direction": c.direction, "track": c.track,
                })
            })
            .collect();
        serde_json::json!({ "lines": lines, "crossings": crossings }).to_string()
    }

    /// The planned vehicles, by id.
    pub fn vehicles(&self) -> Vec<VehicleInfo> {
        let mut first = vec![u64::MAX; self.vehicles.len()];
        let mut last = vec![0; self.vehicles.len()];
        for b in &self.truth {
            let i = b.id as usize - 1;
            first[i] = first[i].min(b.frame);
            last[i] = last[i].max(b.frame);
        }
        self.vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| VehicleInfo {
                id: i as u64 + 1,
                kind: v.kind,
                direction: v.dir,
                lane: v.lane,
                length_px: v.len as f32,
                width_px: v.wid as f32,
                speed_px_per_frame: v.speed as f32,
                colour: v.colour,
                first_frame: first[i],
                last_frame: last[i],
                overtakes: v.overtakes.map(|o| o as u64 + 1),
            })
            .collect()
    }

    /// Smallest gap in pixels (see [`MIN_GAP_PX`]) between two silhouettes in any frame, ignoring
    /// overtaking pairs; `None` if no two vehicles are ever in the image together.
    pub fn min_gap_px(&self) -> Option<i32> {
        let pair = |a: usize, b: usize| {
            self.vehicles[a].overtakes == Some(b) || self.vehicles[b].overtakes == Some(a)
        };
        let (w, h) = self.size();
        let mut min = None::<i32>;
        for list in &self.placed {
            for (i, a) in list.iter().enumerate() {
                for b in &list[i + 1..] {
                    if pair(a.vehicle, b.vehicle) {
                        continue;
                    }
                    if let (Some(ra), Some(rb)) = (a.rect.clip(w, h), b.rect.clip(w, h)) {
                        let g = gap(&ra, &rb);
                        min = Some(min.map_or(g, |m| m.min(g)));
                    }
                }
            }
        }
        min
    }

    /// Number of lanes that carry traffic down the image (the leftmost ones; lane numbers along
    /// the counting line are the same as the road's lanes).
    pub fn lanes_down(&self) -> u32 {
        self.geometry.n_down
    }
}

/// The boxes of a moved camera (`start[f]..start[f + 1]` those of frame `f`, as [`truth_boxes`]
/// gives them), each moved back by its frame's shift and clipped to the frame (those left empty
/// dropped), with the index of each frame's first box.
fn to_road(
    truth: &[GtBox],
    start: &[usize],
    shifts: &[(i32, i32)],
    g: &Geometry,
) -> (Vec<GtBox>, Vec<usize>) {
    let mut out: Vec<GtBox> = Vec::with_capacity(truth.len());
    let mut out_start = Vec::with_capacity(start.len());
    for (f, &(dx, dy)) in shifts.iter().enumerate() {
        out_start.push(out.len());
        for b in &truth[start[f]..start[f + 1]] {
            let moved = Rect {
                x0: b.bbox.x as i32 - dx,
                y0: b.bbox.y as i32 - dy,
                x1: (b.bbox.x + b.bbox.width) as i32 - dx,
                y1: (b.bbox.y + b.bbox.height) as i32 - dy,
            };
            if let Some(c) = moved.clip(g.width, g.height) {
                out.push(GtBox {
                    bbox: BBox {
                        x: c.x0 as u32,
                        y: c.y0 as u32,
                        width: (c.x1 - c.x0) as u32,
                        height: (c.y1 - c.y0) as u32,
                    },
                    ..*b
                });
            }
        }
    }
    out_start.push(out.len());
    (out, out_start)
}

/// Boxes of every frame (clipped silhouettes with their visible fractions) and frame offsets.
fn truth_boxes(placed: &[Vec<Placed>], g: &Geometry) -> (Vec<GtBox>, Vec<usize>) {
    let mut truth = Vec::new();
    let mut start = Vec::with_capacity(placed.len() + 1);
    for (f, list) in placed.iter().enumerate() {
        start.push(truth.len());
        let mut boxes: Vec<GtBox> = Vec::with_capacity(list.len());
        for (k, p) in list.iter().enumerate() {
            let Some(c) = p.rect.clip(g.width, g.height) else {
                continue;
            };
            let over: Vec<Rect> = list[k + 1..]
                .iter()
                .filter_map(|o| o.rect.clip(g.width, g.height))
                .filter(|o| o.intersects(&c))
                .collect();
            let shown = if over.is_empty() {
                c.area()
            } else {
                let mut n = 0i64;
                for y in c.y0..c.y1 {
                    for x in c.x0..c.x1 {
                        if !over.iter().any(|o| o.contains(x, y)) {
                            n += 1;
                        }
                    }
                }
                n
            };
            boxes.push(GtBox {
                frame: f as u64,
                id: p.vehicle as u64 + 1,
                bbox: BBox {
                    x: c.x0 as u32,
                    y: c.y0 as u32,
                    width: (c.x1 - c.x0) as u32,
                    height: (c.y1 - c.y0) as u32,
                },
                visible: (shown as f64 / p.rect.area() as f64) as f32,
            });
        }
        boxes.sort_by_key(|b| b.id);
        truth.extend(boxes);
    }
    start.push(truth.len());
    (truth, start)
}

/// Per frame, a camera shift in `-px..=px` in each axis, independent per frame.
fn jitter_offsets(seed: u64, frames: u32, px: i32) -> Vec<(i32, i32)> {
    let span = 2 * px as u64 + 1;
    (0..frames)
        .map(|i| {
            let r = plan::mix(plan::mix(seed ^ JITTER_STREAM) ^ i as u64);
            let dx = (r % span) as i32 - px;
            let dy = ((r >> 32) % span) as i32 - px;
            (dx, dy)
        })
        .collect()
}

/// The seed's direction of a camera's move in x and y, each 1 or -1.
fn move_signs(seed: u64) -> (i32, i32) {
    let r = plan::mix(seed ^ DRIFT_STREAM);
    let sign = |bit: u64| if r & bit == 0 { 1 } else { -1 };
    (sign(1), sign(2))
}

/// Per frame, the camera shift of [`Condition::Knock`]: zero, then [`KNOCK_PX`] (the seed's
/// signs) from [`KNOCK_FRAME`] on, plus a shake of up to [`DRIFT_JITTER_PX`].
fn knock_offsets(seed: u64, frames: u32) -> Vec<(i32, i32)> {
    let (sx, sy) = move_signs(seed);
    jitter_offsets(seed, frames, DRIFT_JITTER_PX)
        .into_iter()
        .enumerate()
        .map(|(i, (jx, jy))| {
            if (i as u32) < KNOCK_FRAME {
                (jx, jy)
            } else {
                (sx * KNOCK_PX.0 + jx, sy * KNOCK_PX.1 + jy)
            }
        })
        .collect()
}

/// Per frame, the camera shift of [`Condition::Drift`]: a steady slide from `(0, 0)` at the first
/// frame to [`DRIFT_X_PX`], [`DRIFT_Y_PX`] at the last (rounded to whole pixels), the seed's
/// direction in each axis, plus a shake of up to [`DRIFT_JITTER_PX`].
fn drift_offsets(seed: u64, frames: u32) -> Vec<(i32, i32)> {
    let (sx, sy) = move_signs(seed);
    let (sx, sy) = (f64::from(sx), f64::from(sy));
    let last = frames.saturating_sub(1).max(1) as f64;
    jitter_offsets(seed, frames, DRIFT_JITTER_PX)
        .into_iter()
        .enumerate()
        .map(|(i, (jx, jy))| {
            let t = i as f64 / last;
            let dx = (sx * DRIFT_X_PX as f64 * t).round() as i32;
            let dy = (sy * DRIFT_Y_PX as f64 * t).round() as i32;
            (dx + jx, dy + jy)
        })
        .collect()
}

fn counting_line(g: &Geometry, fraction: f32) -> CountingLine {
    let y = (fraction as f64 * g.height as f64).round() + 0.25;
    CountingLine {
        name: LINE_NAME.to_string(),
        start: [g.x_of(0.0, y) as f32, y as f32],
        end: [g.x_of(g.lanes as f64, y) as f32, y as f32],
        lanes: (1..g.lanes).map(|l| l as f32 / g.lanes as f32).collect(),
        directions: roadwatch::count::default_directions(),
    }
}

/// `cross(end - start, p - start)`: negative on the left, positive on the right.
fn side(line: &CountingLine, p: (f64, f64)) -> f64 {
    let (sx, sy) = (line.start[0] as f64, line.start[1] as f64);
    let (dx, dy) = (line.end[0] as f64 - sx, line.end[1] as f64 - sy);
    dx * (p.1 - sy) - dy * (p.0 - sx)
}

/// Crossings of `line` by the box centres of each vehicle, frame by frame.
fn truth_crossings(truth: &[GtBox], line: &CountingLine) -> Vec<TruthCrossing> {
    let ids = truth.iter().map(|b| b.id).max().unwrap_or(0) as usize;
    // Per vehicle: the last centre with a non-zero side.
    let mut last: Vec<Option<((f64, f64), f64)>> = vec![None; ids];
    let mut out = Vec::new();
    let (sx, sy) = (line.start[0] as f64, line.start[1] as f64);
    let (dx, dy) = (line.end[0] as f64 - sx, line.end[1] as f64 - sy);
    for b in truth {
        let i = b.id as usize - 1;
        let c = b.centre();
        let s = side(line, c);
        if s == 0.0 {
            continue;
        }
        if let Some((p, sp)) = last[i].filter(|&(_, sp)| sp.signum() != s.signum()) {
            let a = sp / (sp - s);
            let q = (p.0 + a * (c.0 - p.0), p.1 + a * (c.1 - p.1));
            let f = ((q.0 - sx) * dx + (q.1 - sy) * dy) / (dx * dx + dy * dy);
            if (0.0..=1.0).contains(&f) {
                let lane = line.lanes.iter().filter(|&&l| f >= l as f64).count() as u32;
                let direction = if sp < 0.0 {
                    line.directions[0].clone()
                } else {
                    line.directions[1].clone()
                };
                out.push(TruthCrossing {
                    line: line.name.clone(),
                    frame: b.frame,
                    lane,
                    direction,
                    track: b.id,
                });
            }
        }
        last[i] = Some((c, s));
    }
    out
}
