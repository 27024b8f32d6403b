//! Cast-shadow peeling (roadwatch addition): removes the hard shadow a vehicle casts on the road
//! from the side of its blob the shadows fall on, a direction the camera's config gives.
//!
//! Deep cast shadows (on CDnet highway the band under each vehicle keeps 10-25% of the road's
//! light) have lost the road's texture under the noise, so the [`crate::illumination`] texture test
//! cannot see them, and pixel by pixel they are as dark as a dark vehicle. What tells them apart is
//! where they are: the sun puts every vehicle's shadow on the same side of it. Walking into each
//! blob from that side (in `direction`, along every column or row), the stage skips at most
//! `rim_px` pixels that are not dark (the rim of road the smoothing and cleaning spread around the
//! blob), then removes the run of *dark* pixels that follows (frame luminance below
//! `max_brightness_ratio` times the background's) up to `max_depth_px`, together with the rim
//! before it; the rest of the blob is kept. A blob whose edge on that side is not dark loses
//! nothing.
//!
//! The peeled pixels leave the object mask (segmentation, objects, the reported mask) but the
//! background update keeps them at the rate on objects: were they updated at the rate off objects,
//! every passing shadow would darken the background and leave a ghost behind.
//!
//! Off by default (`direction = "none"`): the direction depends on the camera and the sun, so it
//! belongs to a camera's config (`configs/highway.toml` sets `"down"`). Measured on CDnet highway
//! with `direction = "down"` and the other defaults: see [`DEFAULT_MAX_DEPTH_PX`].
//!
//! `direction = "auto"` finds the side from the scene ([`SideVotes`]): over the first
//! [`AUTO_FRAMES`] frames with blobs it walks into every blob from each of the four sides, as the
//! peeling would, and counts the entries that meet a dark pixel within the rim; the side whose
//! share stands out is peeled from then on, none if no side does. Measured (the other defaults;
//! share of dark entries down / up / left / right): CDnet highway 0.56 / 0.17 / 0.24 / 0.22, so
//! `down`, F 0.9607 as with `"down"` set by hand; SBI HighwayI (long soft shadows, not dark
//! enough for this stage) 0.13 / 0.04 / 0.07 / 0.15, none; `webcam_foreste.mp4` and
//! `webcam_tunnelligure.mp4` below 0.004 on every side, none. It is not the default: the side
//! found is right on every scene, but peeling it costs counts on `highway_bgslibrary.avi` (the
//! highway scene; measured this session, `auto` finds `down` there with shares 0.58 / 0.17 / 0.24
//! / 0.22): line y170 counts 24 of 27 instead of 26 (event F1 0.902 instead of 0.943), line y110
//! 24 of 28 as without (event F1 0.808 instead of 0.846). With the default `"none"` the vote
//! still runs, only to say in the run's summary which side the scene shows.

use crate::background::Background;
use crate::config::{ConfigError, check_range};
use crate::frame::{FrameError, Mask, RgbFrame, check_same_size};
use serde::{Deserialize, Serialize};

/// The side of the vehicles their shadows fall on, in the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CastDirection {
    /// No peeling.
    #[default]
    None,
    /// Shadows below the vehicles (towards the bottom of the image): blobs are entered from the
    /// bottom.
    Down,
    /// Shadows above the vehicles.
    Up,
    /// Shadows to the left of the vehicles.
    Left,
    /// Shadows to the right of the vehicles.
    Right,
    /// Found from the scene: the side of the blobs whose edge is dark most consistently over the
    /// first [`AUTO_FRAMES`] frames with blobs ([`SideVotes`]), or no peeling when no side stands
    /// out.
    Auto,
}

impl CastDirection {
    /// The name used in config files.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Down => "down",
            Self::Up => "up",
            Self::Left => "left",
            Self::Right => "right",
            Self::Auto => "auto",
        }
    }
}

/// Frames with blobs voted on before `direction = "auto"` decides.
pub const AUTO_FRAMES: u32 = 150;
/// Fewest blob entries on the chosen side over the vote for a decision.
pub const AUTO_MIN_ENTRIES: u64 = 2000;
/// Smallest share of the entries of the chosen side that meet a dark pixel (roadwatch choice,
/// see [`SideVotes::decide`]).
pub const AUTO_MIN_DARK_SHARE: f64 = 0.15;
/// How many times the next side's share the chosen side's share must be.
pub const AUTO_MIN_LEAD: f64 = 2.0;

/// The vote of `direction = "auto"`: for each side (down, up, left, right), how many times a walk
/// into a blob from that side (every column or row, as the peeling walks) entered a blob, and how
/// many of those entries met a dark pixel within the rim (`rim_px + 1` pixels), which is where
/// the peeling would start.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SideVotes {
    /// Entries per side: down, up, left, right.
    pub entries: [u64; 4],
    /// Entries that met a dark pixel, per side.
    pub dark: [u64; 4],
    /// Frames with at least one entry.
    pub frames: u32,
}

/// The four sides in the order of [`SideVotes`].
const SIDES: [CastDirection; 4] = [
    CastDirection::Down,
    CastDirection::Up,
    CastDirection::Left,
    CastDirection::Right,
];

impl SideVotes {
    /// Adds one frame's entries (`mask` the cleaned mask, before any peeling).
    pub(crate) fn add(
        &mut self,
        frame: &RgbFrame,
        bg: &Background,
        mask: &Mask,
        cfg: &CastShadowConfig,
    ) -> Result<(), FrameError> {
        check_same_size(bg.size(), frame.size())?;
        check_same_size(bg.size(), mask.size())?;
        let (w, h) = (mask.width() as usize, mask.height() as usize);
        let (f, b, m) = (frame.as_raw(), bg.as_raw(), mask.as_raw());
        let ratio = cfg.max_brightness_ratio;
        let dark = |k: usize| {
            let lf = f[3 * k] as f32 + f[3 * k + 1] as f32 + f[3 * k + 2] as f32;
            let lb = b[3 * k] + b[3 * k + 1] + b[3 * k + 2];
            lf < ratio * lb
        };
        let reach = cfg.rim_px as usize + 1;
        let before = self.entries.iter().sum::<u64>();
        // A walk from a side enters a blob at each mask pixel whose neighbour towards that side
        // is off the mask or off the frame; from there it goes on into the blob, at most `reach`
        // pixels, while on the mask. Counted pixel by pixel in raster order (the counts do not
        // depend on the order), skipping runs of background.
        let (wi, one) = (w as isize, 1isize);
        for y in 0..h {
            let row = &m[y * w..(y + 1) * w];
            for x0 in (0..w).step_by(CHUNK_PX) {
                let chunk = &row[x0..(x0 + CHUNK_PX).min(w)];
                if chunk.iter().fold(0u8, |a, &v| a | v) == 0 {
                    continue;
                }
                for (x, _) in (x0..).zip(chunk).filter(|(_, v)| **v != 0) {
                    let k = y * w + x;
                    // Down (walking up from the bottom), up, left, right: the neighbour the walk
                    // comes from, the step into the blob and the pixels left before the border.
                    let sides = [
                        (y + 1 == h || m[k + w] == 0, -wi, y + 1),
                        (y == 0 || m[k - w] == 0, wi, h - y),
                        (x == 0 || m[k - 1] == 0, one, w - x),
                        (x + 1 == w || m[k + 1] == 0, -one, x + 1),
                    ];
                    for (side, (entry, step, left)) in sides.into_iter().enumerate() {
                        if !entry {
                            continue;
                        }
                        self.entries[side] += 1;
                        let meets_dark = (0..reach.min(left))
                            .map(|d| k.wrapping_add_signed(d as isize * step))
                            .take_while(|&q| m[q] != 0)
                            .any(dark);
                        if meets_dark {
                            self.dark[side] += 1;
                        }
                    }
                }
            }
        }
        if self.entries.iter().sum::<u64>() > before {
            self.frames += 1;
        }
        Ok(())
    }

    /// The share of the entries of each side that met a dark pixel.
    pub fn shares(&self) -> [f64; 4] {
        std::array::from_fn(|i| self.dark[i] as f64 / self.entries[i].max(1) as f64)
    }

    /// The decision once [`AUTO_FRAMES`] frames with blobs have voted (`None` before): the side
    /// with the largest dark share if it has [`AUTO_MIN_ENTRIES`] entries, a share of at least
    /// [`AUTO_MIN_DARK_SHARE`] and [`AUTO_MIN_LEAD`] times every other side's; else
    /// [`CastDirection::None`].
    pub fn decide(&self) -> Option<CastDirection> {
        if self.frames < AUTO_FRAMES {
            return None;
        }
        let s = self.shares();
        let best = (0..4).max_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap_or(0);
        let lead = (0..4)
            .filter(|&i| i != best)
            .all(|i| s[best] >= AUTO_MIN_LEAD * s[i]);
        Some(
            if self.entries[best] >= AUTO_MIN_ENTRIES && s[best] >= AUTO_MIN_DARK_SHARE && lead {
                SIDES[best]
            } else {
                CastDirection::None
            },
        )
    }
}

/// Default direction: none (roadwatch choice: it is a property of the camera and the time of day,
/// set in the camera's config).
pub const DEFAULT_DIRECTION: CastDirection = CastDirection::None;
/// Default highest brightness ratio `(R+G+B)_frame / (R+G+B)_background` of a shadow pixel, 0..=1
/// (roadwatch choice: CDnet highway's labelled hard shadows keep 8-35% of the road's light, half of
/// them below 13%, while three quarters of the vehicle pixels keep more than 32%. Measured there
/// at a depth of 6 px: F 0.9613 at 0.2, 0.9595 at 0.25, 0.9587 at 0.3).
pub const DEFAULT_MAX_BRIGHTNESS_RATIO: f32 = 0.25;
/// Default deepest run of shadow removed, pixels (roadwatch choice, measured on CDnet highway with
/// `direction = "down"` and the other defaults, `roadwatch eval cdnet -c configs/highway.toml`:
/// F 0.9616 at 4 px with 38% of the labelled shadow pixels still marked foreground, 0.9611 at
/// 5 px with 31%, 0.9595 at 6 px with 25%, 0.9542 at 8 px with 19%: deeper runs eat into the
/// dark lower part of dark vehicles, recall 0.976 at 4 px, 0.970 at 5, 0.950 at 8. Without the
/// stage: F 0.9514 with 99.98% of them marked. On the synthetic scenes, which have no cast
/// shadows, `direction = "down"` keeps exact counts and no identity switches).
pub const DEFAULT_MAX_DEPTH_PX: u32 = 5;
/// Default widest rim of non-dark pixels skipped before the shadow, pixels (roadwatch choice: the
/// 3x3 mean filter and the 7x7 majority vote of the defaults spread a blob by up to 4 pixels.
/// Measured on highway at a depth of 6 px: F 0.9565 with 3, 0.9595 with 4 and with 6).
pub const DEFAULT_RIM_PX: u32 = 4;
/// Largest supported depth and rim, pixels.
pub const MAX_PEEL_PX: u32 = 64;

/// Configuration of the cast-shadow peeling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CastShadowConfig {
    /// The side of the vehicles their shadows fall on; `none` turns the stage off.
    pub direction: CastDirection,
    /// Highest brightness ratio of a shadow pixel to the background, 0..=1.
    pub max_brightness_ratio: f32,
    /// Deepest run of shadow pixels removed, 1..=[`MAX_PEEL_PX`] pixels.
    pub max_depth_px: u32,
    /// Widest rim of non-dark pixels skipped before the shadow, 0..=[`MAX_PEEL_PX`] pixels.
    pub rim_px: u32,
}

impl Default for CastShadowConfig {
    fn default() -> Self {
        Self {
            direction: DEFAULT_DIRECTION,
            max_brightness_ratio: DEFAULT_MAX_BRIGHTNESS_RATIO,
            max_depth_px: DEFAULT_MAX_DEPTH_PX,
            rim_px: DEFAULT_RIM_PX,
        }
    }
}

impl CastShadowConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "cast_shadow.max_brightness_ratio",
            self.max_brightness_ratio,
            0.0,
            1.0,
        )?;
        check_range(
            "cast_shadow.max_depth_px",
            self.max_depth_px,
            1,
            MAX_PEEL_PX,
        )?;
        check_range("cast_shadow.rim_px", self.rim_px, 0, MAX_PEEL_PX)
    }

    /// Whether the stage does anything.
    pub fn enabled(&self) -> bool {
        self.direction != CastDirection::None
    }
}

/// Where the walk into a blob is, on one line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Outside the mask (or before the first pixel).
    Outside,
    /// In the blob's rim: that many non-dark pixels so far.
    Rim(u32),
    /// In the dark run after the rim: that many dark pixels so far.
    Dark(u32),
    /// Past the shadow (or no shadow): the rest of the blob is kept.
    Inside,
}

/// One line's walk: its phase and the step at which it entered the current blob.
#[derive(Debug, Clone, Copy)]
struct Walk {
    phase: Phase,
    entry: usize,
}

/// The per-line state of the peeling, kept between frames.
#[derive(Debug, Clone, Default)]
pub(crate) struct CastShadowScratch {
    walks: Vec<Walk>,
    busy: Vec<bool>,
}

impl CastShadowScratch {
    /// An empty scratch.
    pub fn new() -> Self {
        Self::default()
    }
}

/// The walk's rules, pixel by pixel (see the module doc).
struct Rules {
    rim: u32,
    depth: u32,
}

impl Rules {
    /// Advances `walk` by the pixel at step `t` (`in_mask`, `dark` lazily); returns the steps
    /// `entry..t` to peel when a dark run has just ended before `t`.
    #[inline(always)]
    fn step(
        &self,
        walk: &mut Walk,
        t: usize,
        in_mask: bool,
        dark: impl FnOnce() -> bool,
    ) -> Option<std::ops::Range<usize>> {
        let ended = |w: &Walk| matches!(w.phase, Phase::Dark(_)).then_some(w.entry..t);
        if !in_mask {
            let out = ended(walk);
            walk.phase = Phase::Outside;
            return out;
        }
        match walk.phase {
            Phase::Inside => None,
            Phase::Outside => {
                walk.entry = t;
                walk.phase = if dark() {
                    Phase::Dark(1)
                } else if self.rim > 0 {
                    Phase::Rim(1)
                } else {
                    Phase::Inside
                };
                // A dark run of depth 1 ends right away (the depth is at least 1).
                (walk.phase == Phase::Dark(self.depth)).then(|| {
                    walk.phase = Phase::Inside;
                    t..t + 1
                })
            }
            Phase::Rim(k) => {
                walk.phase = if dark() {
                    Phase::Dark(1)
                } else if k < self.rim {
                    Phase::Rim(k + 1)
                } else {
                    Phase::Inside
                };
                (walk.phase == Phase::Dark(self.depth)).then(|| {
                    walk.phase = Phase::Inside;
                    walk.entry..t + 1
                })
            }
            Phase::Dark(k) => {
                if k < self.depth && dark() {
                    walk.phase = Phase::Dark(k + 1);
                    (k + 1 == self.depth).then(|| {
                        walk.phase = Phase::Inside;
                        walk.entry..t + 1
                    })
                } else {
                    let out = ended(walk);
                    walk.phase = Phase::Inside;
                    out
                }
            }
        }
    }
}

/// Mask bytes checked together for foreground.
const CHUNK_PX: usize = 32;

/// Moves pixel `k` from the mask `m` to the peeled mask `p`.
#[inline(always)]
fn peel(m: &mut [u8], p: &mut [u8], k: usize) {
    m[k] = 0;
    p[k] = 1;
}

/// Removes the cast shadows from `mask` (see the module doc) and marks them in `peeled` (1 =
/// peeled, every other pixel 0); does nothing but clear `peeled` unless a direction is set.
/// `frame`, `bg`, `mask` and `peeled` must have the same size.
pub(crate) fn peel_cast_shadows(
    frame: &RgbFrame,
    bg: &Background,
    mask: &mut Mask,
    peeled: &mut Mask,
    cfg: &CastShadowConfig,
    scratch: &mut CastShadowScratch,
) -> Result<(), FrameError> {
    check_same_size(bg.size(), frame.size())?;
    check_same_size(bg.size(), mask.size())?;
    check_same_size(bg.size(), peeled.size())?;
    peeled.fill(0);
    if !cfg.enabled() {
        return Ok(());
    }
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let (f, b) = (frame.as_raw(), bg.as_raw());
    let ratio = cfg.max_brightness_ratio;
    let dark = |k: usize| {
        let lf = f[3 * k] as f32 + f[3 * k + 1] as f32 + f[3 * k + 2] as f32;
        let lb = b[3 * k] + b[3 * k + 1] + b[3 * k + 2];
        lf < ratio * lb
    };
    let rules = Rules {
        rim: cfg.rim_px,
        depth: cfg.max_depth_px,
    };
    let m = mask.as_raw_mut();
    let p = peeled.as_raw_mut();
    let CastShadowScratch { walks, busy } = scratch;
    let fresh = Walk {
        phase: Phase::Outside,
        entry: 0,
    };
    match cfg.direction {
        CastDirection::None | CastDirection::Auto => {}
        CastDirection::Down | CastDirection::Up => {
            // Rows in walking order, a walk per column; step `t` is the `t`-th row walked.
            let row_of = |t: usize| {
                if cfg.direction == CastDirection::Down {
                    h - 1 - t
                } else {
                    t
                }
            };
            walks.clear();
            walks.resize(w, fresh);
            // Chunks of columns whose walks are all outside, when their pixels are all 0 too,
            // stay so: skipped.
            busy.clear();
            busy.resize(w.div_ceil(CHUNK_PX), false);
            for t in 0..h {
                let y = row_of(t);
                for (c, busy) in busy.iter_mut().enumerate() {
                    let xs = c * CHUNK_PX..((c + 1) * CHUNK_PX).min(w);
                    let any = m[y * w + xs.start..y * w + xs.end]
                        .iter()
                        .fold(0u8, |a, &v| a | v)
                        != 0;
                    if !any && !*busy {
                        continue;
                    }
                    let mut still = false;
                    for x in xs {
                        let walk = &mut walks[x];
                        let inside = m[y * w + x] != 0;
                        if let Some(r) = rules.step(walk, t, inside, || dark(y * w + x)) {
                            // Rows already walked (or this one): peeling cannot change the walk.
                            for q in r {
                                peel(m, p, row_of(q) * w + x);
                            }
                        }
                        still |= walk.phase != Phase::Outside;
                    }
                    *busy = still;
                }
            }
            for (x, walk) in walks.iter().enumerate() {
                if let Phase::Dark(_) = walk.phase {
                    for q in walk.entry..h {
                        peel(m, p, row_of(q) * w + x);
                    }
                }
            }
        }
        CastDirection::Left | CastDirection::Right => {
            let right = cfg.direction == CastDirection::Right;
            let pos = |t: usize| if right { w - 1 - t } else { t };
            for y in 0..h {
                if m[y * w..(y + 1) * w].iter().fold(0u8, |a, &v| a | v) == 0 {
                    continue;
                }
                let mut walk = fresh;
                for t in 0..w {
                    let x = pos(t);
                    let inside = m[y * w + x] != 0;
                    if let Some(r) = rules.step(&mut walk, t, inside, || dark(y * w + x)) {
                        // Pixels already walked (or this one).
                        for q in r {
                            peel(m, p, y * w + pos(q));
                        }
                    }
                }
                if let Phase::Dark(_) = walk.phase {
                    for q in walk.entry..w {
                        peel(m, p, y * w + pos(q));
                    }
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `w x h` scene from rows of characters: `.` road (grey 120, outside the mask), `r` rim
    /// (road colour, in the mask), `s` shadow (grey 20, in the mask), `v` vehicle (grey 200, in
    /// the mask), `d` a dark vehicle part (grey 20, in the mask).
    fn scene(rows: &[&str]) -> (RgbFrame, Background, Mask) {
        let (w, h) = (rows[0].len() as u32, rows.len() as u32);
        let mut f = RgbFrame::new(w, h);
        let mut m = Mask::new(w, h);
        for (y, row) in rows.iter().enumerate() {
            for (x, c) in row.bytes().enumerate() {
                let v = match c {
                    b'.' | b'r' => 120,
                    b's' | b'd' => 20,
                    _ => 200,
                };
                f.put_pixel(x as u32, y as u32, [v, v, v]);
                m.set(x as u32, y as u32, u8::from(c != b'.'));
            }
        }
        let bg = Background::from_frame(
            &RgbFrame::from_raw(w, h, vec![120; (3 * w * h) as usize]).unwrap(),
        );
        (f, bg, m)
    }

    fn show(m: &Mask) -> Vec<String> {
        m.as_raw()
            .chunks(m.width() as usize)
            .map(|r| r.iter().map(|&v| if v == 1 { '#' } else { '.' }).collect())
            .collect()
    }

    fn peel(rows: &[&str], direction: CastDirection) -> (Vec<String>, Vec<String>) {
        let (f, bg, mut m) = scene(rows);
        let mut p = Mask::new(m.width(), m.height());
        let cfg = CastShadowConfig {
            direction,
            max_depth_px: 3,
            rim_px: 1,
            ..Default::default()
        };
        peel_cast_shadows(&f, &bg, &mut m, &mut p, &cfg, &mut CastShadowScratch::new()).unwrap();
        (show(&m), show(&p))
    }

    #[test]
    fn the_shadow_below_a_vehicle_is_peeled_with_its_rim() {
        let rows = [
            "......", //
            ".vvvv.", //
            ".vvvv.", //
            ".vddv.", // a dark part inside the vehicle
            ".vvvv.", //
            ".ssss.", //
            ".ssss.", //
            ".rrrr.", // the rim below the shadow
            "......",
        ];
        let (kept, peeled) = peel(&rows, CastDirection::Down);
        assert_eq!(
            kept,
            [
                "......", ".####.", ".####.", ".####.", ".####.", "......", "......", "......",
                "......"
            ]
        );
        assert_eq!(
            peeled,
            [
                "......", "......", "......", "......", "......", ".####.", ".####.", ".####.",
                "......"
            ]
        );
        // Entered from the top instead, the vehicle's top edge is not dark (and the dark part is
        // past the rim allowance): nothing is peeled.
        let (kept_up, peeled_up) = peel(&rows, CastDirection::Up);
        assert_eq!(kept_up, show(&scene(&rows).2));
        assert!(peeled_up.iter().all(|r| !r.contains('#')));
    }

    #[test]
    fn depth_and_rim_are_limited() {
        // Shadow 4 deep, depth limit 3: the pixel next to the vehicle stays. Rim 2 wide, rim
        // limit 1: the dark run starts after a second rim pixel, so nothing is peeled.
        let rows = ["vssssr", "vsssrr"];
        let (kept, peeled) = peel(&rows, CastDirection::Right);
        assert_eq!(kept, ["##....", "######"]);
        assert_eq!(peeled, ["..####", "......"]);
        let (kept, _) = peel(&["ssssv."], CastDirection::Left);
        assert_eq!(kept, ["...##."]);
    }

    #[test]
    fn each_blob_on_a_line_is_entered_once() {
        // Two blobs on one row, entered from the left: each loses its leading dark run; the dark
        // pixels after the first vehicle part are inside the blob and stay.
        let (kept, _) = peel(&["svsv.ssv"], CastDirection::Left);
        assert_eq!(kept, [".###...#"]);
    }

    /// The pixel indices of every line a shadow cast towards `direction` is walked along, each
    /// from the side the vehicle is on: columns from the bottom for `Down`, from the top for
    /// `Up`, rows from the right for `Right`, from the left for `Left`; none for `None`/`Auto`.
    fn lines_along(direction: CastDirection, w: usize, h: usize) -> Vec<Vec<usize>> {
        match direction {
            CastDirection::None | CastDirection::Auto => vec![],
            CastDirection::Down => (0..w)
                .map(|x| (0..h).rev().map(|y| y * w + x).collect())
                .collect(),
            CastDirection::Up => (0..w)
                .map(|x| (0..h).map(|y| y * w + x).collect())
                .collect(),
            CastDirection::Right => (0..h)
                .map(|y| (0..w).rev().map(|x| y * w + x).collect())
                .collect(),
            CastDirection::Left => (0..h)
                .map(|y| (0..w).map(|x| y * w + x).collect())
                .collect(),
        }
    }

    /// Whether pixel `k` of the frame is darker than `max_brightness_ratio` times the
    /// background's (sums over R, G, B).
    fn is_dark(f: &RgbFrame, bg: &Background, cfg: &CastShadowConfig, k: usize) -> bool {
        let p = &f.as_raw()[3 * k..3 * k + 3];
        let q = &bg.as_raw()[3 * k..3 * k + 3];
        (p[0] as f32 + p[1] as f32 + p[2] as f32) < cfg.max_brightness_ratio * (q[0] + q[1] + q[2])
    }

    /// The walk of the module doc, line by line along the direction, straight from the
    /// definition: enter each blob, skip at most `rim` non-dark pixels, then at most `depth` dark
    /// ones; peel both when there was a dark one.
    fn reference(f: &RgbFrame, bg: &Background, m: &Mask, cfg: &CastShadowConfig) -> Vec<u8> {
        let (w, h) = (m.width() as usize, m.height() as usize);
        let mut out = vec![0u8; w * h];
        let lines = lines_along(cfg.direction, w, h);
        let dark = |k: usize| is_dark(f, bg, cfg, k);
        let inm = |k: usize| m.as_raw()[k] != 0;
        for line in lines {
            let mut i = 0;
            while i < line.len() {
                if !inm(line[i]) || (i > 0 && inm(line[i - 1])) {
                    i += 1;
                    continue;
                }
                let mut j = i;
                while j < line.len()
                    && j - i < cfg.rim_px as usize
                    && inm(line[j])
                    && !dark(line[j])
                {
                    j += 1;
                }
                let d = j;
                while j < line.len()
                    && j - d < cfg.max_depth_px as usize
                    && inm(line[j])
                    && dark(line[j])
                {
                    j += 1;
                }
                if j > d {
                    for &k in &line[i..j] {
                        out[k] = 1;
                    }
                }
                i = j.max(i + 1);
            }
        }
        out
    }

    proptest::proptest! {
        /// The row-by-row walks give the line-by-line definition, every direction.
        #[test]
        fn walks_match_the_definition(
            w in 1u32..70,
            h in 1u32..40,
            dir in 0usize..4,
            rim in 0u32..4,
            depth in 1u32..5,
            seed in proptest::prelude::any::<u64>(),
        ) {
            use rand::{Rng, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let n = (w * h) as usize;
            let fr: Vec<u8> = (0..3 * n).map(|_| if rng.random_bool(0.4) { 10 } else { 150 }).collect();
            let mv: Vec<u8> = (0..n).map(|_| u8::from(rng.random_bool(0.6))).collect();
            let f = RgbFrame::from_raw(w, h, fr).unwrap();
            let bg = Background::from_frame(&RgbFrame::from_raw(w, h, vec![120; 3 * n]).unwrap());
            let m = Mask::from_raw(w, h, mv).unwrap();
            let cfg = CastShadowConfig {
                direction: SIDES[dir],
                rim_px: rim,
                max_depth_px: depth,
                ..Default::default()
            };
            let want = reference(&f, &bg, &m, &cfg);
            let (mut got, mut peeled) = (m.clone(), Mask::new(w, h));
            peel_cast_shadows(&f, &bg, &mut got, &mut peeled, &cfg, &mut CastShadowScratch::new()).unwrap();
            proptest::prop_assert_eq!(peeled.as_raw(), &want[..]);
            for ((&g, &mv), &wv) in got.as_raw().iter().zip(m.as_raw()).zip(&want) {
                proptest::prop_assert_eq!(g, mv & (wv ^ 1));
            }
        }
    }

    /// The vote's counts straight from its definition: every column walked from the bottom and
    /// from the top, every row from the left and from the right; an entry is a mask pixel after
    /// one off the mask (or the line's start), dark when one of the `rim_px + 1` pixels from it,
    /// on the mask, is dark.
    fn reference_votes(
        f: &RgbFrame,
        bg: &Background,
        m: &Mask,
        cfg: &CastShadowConfig,
    ) -> SideVotes {
        let (w, h) = (m.width() as usize, m.height() as usize);
        let lines = SIDES.map(|d| lines_along(d, w, h));
        let dark = |k: usize| is_dark(f, bg, cfg, k);
        let inm = |k: usize| m.as_raw()[k] != 0;
        let mut v = SideVotes::default();
        for (side, lines) in lines.iter().enumerate() {
            for line in lines {
                for i in 0..line.len() {
                    if !inm(line[i]) || (i > 0 && inm(line[i - 1])) {
                        continue;
                    }
                    v.entries[side] += 1;
                    let walk = line[i..].iter().take(cfg.rim_px as usize + 1);
                    if walk.take_while(|&&k| inm(k)).any(|&k| dark(k)) {
                        v.dark[side] += 1;
                    }
                }
            }
        }
        v.frames = u32::from(v.entries.iter().sum::<u64>() > 0);
        v
    }

    proptest::proptest! {
        /// The vote's raster scan counts what the line-by-line definition counts.
        #[test]
        fn votes_match_the_definition(
            w in 1u32..90,
            h in 1u32..40,
            rim in 0u32..4,
            fill in 0.0f64..1.0,
            seed in proptest::prelude::any::<u64>(),
        ) {
            use rand::{Rng, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let n = (w * h) as usize;
            let fr: Vec<u8> = (0..3 * n).map(|_| if rng.random_bool(0.4) { 10 } else { 150 }).collect();
            let mv: Vec<u8> = (0..n).map(|_| u8::from(rng.random_bool(fill))).collect();
            let f = RgbFrame::from_raw(w, h, fr).unwrap();
            let bg = Background::from_frame(&RgbFrame::from_raw(w, h, vec![120; 3 * n]).unwrap());
            let m = Mask::from_raw(w, h, mv).unwrap();
            let cfg = CastShadowConfig { rim_px: rim, ..Default::default() };
            let mut got = SideVotes::default();
            got.add(&f, &bg, &m, &cfg).unwrap();
            proptest::prop_assert_eq!(got, reference_votes(&f, &bg, &m, &cfg));
        }
    }

    /// A 60x40 road (grey 120) with four white 8x6 vehicles in the mask, each with a 3-pixel band
    /// of `band` grey below it (in the mask too) and a rim row of road below the band.
    fn vehicles_with_bands(band: u8) -> (RgbFrame, Background, Mask) {
        let (w, h) = (60u32, 40u32);
        let mut f = RgbFrame::from_raw(w, h, vec![120; (3 * w * h) as usize]).unwrap();
        let mut m = Mask::new(w, h);
        for (x0, y0) in [(4u32, 4u32), (30, 4), (10, 22), (40, 24)] {
            for x in x0..x0 + 8 {
                for y in y0..y0 + 10 {
                    let v = match y - y0 {
                        0..6 => 250,
                        6..9 => band,
                        _ => 120,
                    };
                    f.put_pixel(x, y, [v, v, v]);
                    m.set(x, y, 1);
                }
            }
        }
        let bg = Background::from_frame(
            &RgbFrame::from_raw(w, h, vec![120; (3 * w * h) as usize]).unwrap(),
        );
        (f, bg, m)
    }

    #[test]
    fn auto_finds_the_dark_side_after_its_frames_and_none_without_one() {
        let cfg = CastShadowConfig::default();
        let vote = |band: u8, frames: u32| {
            let (f, bg, m) = vehicles_with_bands(band);
            let mut v = SideVotes::default();
            // Enough entries: 4 vehicles x 8 columns per frame, 32 per side.
            for _ in 0..frames.max(AUTO_MIN_ENTRIES.div_ceil(32) as u32) {
                v.add(&f, &bg, &m, &cfg).unwrap();
            }
            v
        };
        let dark = vote(15, AUTO_FRAMES);
        assert_eq!(dark.decide(), Some(CastDirection::Down), "{dark:?}");
        // Every bottom entry meets the band after one rim row, no top entry does; the rows of the
        // band (3 of each vehicle's 10) start dark from the left and from the right.
        assert_eq!(dark.shares(), [1.0, 0.0, 0.3, 0.3]);
        // A band as bright as the road's shade (half the light) is not dark: no side.
        assert_eq!(vote(60, AUTO_FRAMES).decide(), Some(CastDirection::None));
        // Too few frames: no decision yet.
        let (f, bg, m) = vehicles_with_bands(15);
        let mut v = SideVotes::default();
        for _ in 0..AUTO_FRAMES - 1 {
            v.add(&f, &bg, &m, &cfg).unwrap();
        }
        assert_eq!(v.decide(), None);
        // An empty mask is no frame of the vote.
        v.add(&f, &bg, &Mask::new(60, 40), &cfg).unwrap();
        assert_eq!(v.frames, AUTO_FRAMES - 1);
        assert_eq!(CastDirection::Auto.name(), "auto");
    }

    #[test]
    fn none_only_clears_the_peeled_mask_and_config_is_checked() {
        let rows = ["ss", "vv"];
        let (f, bg, mut m) = scene(&rows);
        let before = m.clone();
        let mut p = Mask::new(2, 2);
        p.fill(1);
        let cfg = CastShadowConfig::default();
        assert!(!cfg.enabled());
        peel_cast_shadows(&f, &bg, &mut m, &mut p, &cfg, &mut CastShadowScratch::new()).unwrap();
        assert_eq!(m, before);
        assert!(p.as_raw().iter().all(|&v| v == 0));
        assert!(
            peel_cast_shadows(
                &f,
                &bg,
                &mut m,
                &mut Mask::new(1, 2),
                &cfg,
                &mut CastShadowScratch::new()
            )
            .is_err()
        );
        for bad in [
            CastShadowConfig {
                max_brightness_ratio: 1.5,
                ..Default::default()
            },
            CastShadowConfig {
                max_depth_px: 0,
                ..Default::default()
            },
            CastShadowConfig {
                rim_px: 65,
                ..Default::default()
            },
        ] {
            assert!(bad.validate().is_err());
        }
        assert!(CastShadowConfig::default().validate().is_ok());
    }
}
