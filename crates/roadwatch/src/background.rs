//! The background model and its selective running-average update (paper, step 6):
//! `B(t+1) = B(t) + [a1 * (1 - M) + a2 * M] * (F(t) - B(t))` per channel, with `M` the object mask.
//!
//! The model is kept in `f32` so that small rates keep moving it (an 8-bit model stalls when
//! `rate * |F - B| < 0.5`).

use crate::config::{ConfigError, check_range};
use crate::filter::MAX_RADIUS_PX;
use crate::frame::{FrameError, Mask, RgbFrame, check_same_size};
use crate::morphology::dilate;
use crate::object::BBox;
use crate::par::{PARALLEL_BAND_PX, simd_kernel};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Default update rate `a1` off objects, per frame, 0..=1 (paper, step 6: a fast rate away from
/// objects lets the model follow lighting; roadwatch's value 0.15 halves a frame's weight in ~4
/// frames. Measured with the other defaults on CDnet highway (`roadwatch eval cdnet`): F 0.9455 at
/// 0.05, 0.9496 at 0.1, 0.9514 at 0.15, 0.9514 at 0.2, 0.9465 at 0.3: a slow model lags the
/// drifting daylight and the swaying trees, and the far end of the road, covered by vehicles most
/// of the time, keeps stale values; too fast a model takes in the edges of vehicles the mask
/// misses. The synthetic scenes of the tests keep exact counts and no identity switches from 0.05
/// to 0.15; at 0.2 one identity switch appears).
pub const DEFAULT_RATE_OFF_OBJECTS: f32 = 0.15;
/// Default update rate `a2` on objects, per frame, 0..=1 (paper, step 6: much smaller than `a1`
/// so passing vehicles are not absorbed; a stopped vehicle fades into the background over ~17 s at
/// 30 fps. Measured on CDnet highway: 0.001 and 0.004 both lose ~0.01 of F, 0.01 loses 0.09).
pub const DEFAULT_RATE_ON_OBJECTS: f32 = 0.002;
/// Default growth of the object mask before the update, in pixels (roadwatch choice, measured on
/// CDnet highway: no growth. Growing the mask slows the update around every blob, so ghosts left by
/// vehicles in the first frame cannot erode from their edges and linger for hundreds of frames:
/// F 0.951 at 0 px, 0.933 at 1 px, 0.927 at 2 px, 0.920 at 5 px).
pub const DEFAULT_MASK_GROWTH_PX: u32 = 0;

/// Default number of frames whose per-value temporal median is the first background
/// ([`crate::bootstrap`]; roadwatch's addition: 1 is the paper's copy of the first frame), and the
/// frames the default [`BootstrapMode::Replay`] holds. 45 frames are 1.5 s of a 30 fps camera (an
/// odd count, so the median is one sample). Measured with the other defaults, on the generalisation
/// suite's first-frame scenes (10 seeds, every frame's boxes scored, the held ones included):
/// replay over 45 frames 0 identity switches, 0.8% / 0.0% count errors; over 31 frames 18 and
/// 1.7% / 1.9% (a median of 31 frames still holds the slower vehicles of a busy lane); the
/// progressive bootstrap over 31 frames 70 and 3.3% / 2.9%. Earlier, progressive over 31 frames:
/// SBI HighwayI (traffic from the first frame, every frame scored) F 0.517 with the first frame's
/// copy, 0.735 with a median of 31 frames (no shadow model); CDnet highway 0.9514 -> 0.9510 (its
/// first 470 frames are not scored); on SBI a median of 30 frames is within 30 grey levels of the
/// whole clip's median on 99.5% of the pixels, of 60 frames (every 2nd) on 99.8%.
pub const DEFAULT_BOOTSTRAP_FRAMES: u32 = 45;
/// Most frames the bootstrap may keep (memory: one byte per value per frame at the processing
/// scale, 45 x 230 KB = 10 MB at 320x240, 45 x 389 KB = 17.5 MB for a 1080p or 4K input at the
/// default scale; fewer if they would take more than
/// [`MAX_BOOTSTRAP_BYTES`](crate::bootstrap::MAX_BOOTSTRAP_BYTES)).
pub const MAX_BOOTSTRAP_FRAMES: u32 = 63;
/// Default spacing of the bootstrap's frames (every frame; measured on SBI HighwayI with 31 frames
/// and the soft-shadow model: F 0.873 every frame, 0.866 every 2nd, 0.859 every 3rd: its frames are
/// scored from the first one, and a wider spacing leaves the early ones with fewer samples;
/// measured with the bootstrap reseeding at 1, 2, 4, ... samples).
pub const DEFAULT_BOOTSTRAP_STRIDE: u32 = 1;

/// How the frames of the bootstrap are detected (`background.bootstrap_mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BootstrapMode {
    /// Each frame is detected when it comes, against the best background so far: the first
    /// frame, then the median of 7, 15, 31, ... frames ([`crate::bootstrap`]). The detector
    /// alone ([`crate::detect::Detector`], `roadwatch eval cdnet`) always bootstraps this way.
    Progressive,
    /// The default (roadwatch choice, issue 9: vehicles in the first frame). The pipeline holds
    /// the bootstrap's frames (their reports are placeholders,
    /// [`FrameReport::held`](crate::records::FrameReport::held)), and once it has all
    /// `bootstrap_frames` of them detects each again, in order, against their median and hands
    /// them to the tracker: the first frames' vehicles leave no ghosts of the first frame or of
    /// partial medians. The report of the bootstrap's last frame carries the held frames' full
    /// reports ([`FrameReport::replayed`](crate::records::FrameReport::replayed)); a stream that
    /// ends first has them replayed by
    /// [`Pipeline::replay_held`](crate::pipeline::Pipeline::replay_held). Memory: the held frames
    /// at the processing scale, one byte per value each, in one buffer that is also the median's
    /// (31 x 230 KB = 7 MB at 320x240, 31 x 389 KB = 12 MB for a 1080p input at the default scale),
    /// at most [`MAX_BOOTSTRAP_BYTES`](crate::bootstrap::MAX_BOOTSTRAP_BYTES). Reports come
    /// `bootstrap_frames` frames late during the bootstrap only (about 1 s at 30 fps); a live
    /// stream that reconnects keeps its background and is not held again.
    #[default]
    Replay,
}

/// Default radius of the camera-shake registration ([`crate::register`]), pixels: each frame is
/// aligned to the background by the best whole-pixel shift within `-4..=4` in x and y (0 = off;
/// a camera shaking by 2 px is up to 4 px from the frame the background started from).
/// Roadwatch choice, measured on the generalisation suite's jitter scenes (1-2 px shake) and on
/// every real sequence of the scorecard (see the README).
pub const DEFAULT_REGISTER_PX: u32 = 4;
/// Largest registration radius accepted (the search is `(2r + 1)^2` shifts).
pub const MAX_REGISTER_PX: u32 = 8;

/// Default number of consecutive frames a pixel must be on objects to count as *standing* (a
/// stopped vehicle or a ghost rather than a passing vehicle). Roadwatch choice: a vehicle 40 px
/// long passing at 2 px a frame covers a pixel for 20 frames.
pub const DEFAULT_STANDING_FRAMES: u32 = 45;
/// Default number of consecutive frames a standing pixel stays foreground, not absorbed, before it
/// is taken into the background at the rate off objects (issue 9: a queue at a light must stay
/// foreground and be counted when it leaves; a parked car must become background). Roadwatch
/// choice: 30 s at 30 fps; the generalisation suite's queues stand for 10 s.
pub const DEFAULT_HOLD_FRAMES: u32 = 900;
/// Largest difference (sum over R, G, B) between a standing pixel of the frame and the background
/// of an adjacent pixel off objects for the pixel to be a ghost's edge (the frame there looks like
/// the road next to it), which is then copied into the background: a ghost erodes by a pixel a
/// frame from its edges. Roadwatch choice: the sensor noise of three channels, well below the
/// contrast of a vehicle.
pub const GHOST_MATCH: f32 = 24.0;
/// Radius in pixels around standing pixels in which pixels off objects are not updated either:
/// the smoothed difference misses a stopped vehicle's outline, which would otherwise be absorbed
/// at the rate off objects and melt the vehicle from its edges inwards. Roadwatch choice.
pub const STANDING_MARGIN_PX: usize = 2;
/// Default number of consecutive frames a pixel must be on objects, *and still* (its frame within
/// [`GHOST_MATCH`] of itself), for its margin ([`STANDING_MARGIN_PX`]) to be frozen before it is
/// standing (`background.standing_margin_from_frames`; issue 9, queues):
/// [`DEFAULT_STANDING_FRAMES`], the margin of standing pixels only, which keeps the real-data
/// scorecard as it was. A vehicle stopping in a queue is on objects for 45 frames before it
/// stands, and meanwhile the outline the smoothed difference misses is taken into the background
/// at the rate off objects: the vehicle melts from its edges inwards (the next pixels' smoothed
/// difference falls below the threshold, from about 13 frames after it stopped) and its edge then
/// looks like a ghost's; a queue's vehicle is gone about 30 frames after it stopped, and is a new
/// track, or none, when it leaves. Measured on the generalisation suite (10 seeds, 2026-12-20),
/// queues counted down of 160 / identity switches: 148 / 70 at 45; with the stillness test 160 / 4
/// at 5, 160 / 5 at 10, 155 / 29 at 15; without it (the margin frozen whatever the pixel shows)
/// 160 / 2 at 5 and 160 / 4 at 10, but then the small far vehicles of `Distance` get 3 switches at
/// 5 and 1 at 10 (their slow blobs are on objects for more than 10 frames; the switches fall where
/// a vehicle enters at the top over the partly absorbed vehicle before it, seeds 4, 5 and 9), with
/// the stillness test 1 at 5 and 0 at 10 and 15 (a moving vehicle's pixels restart their count
/// whenever a window, an end or a border passes over them). At 10 with the stillness test every
/// condition that passes at 45 still passes (plain, cast shadow, sway, JPEG, jitter, distance);
/// not the default because of the real data (`../shared/tools/scorecard.sh`): CDnet highway F
/// 0.9580 -> 0.9578 (0.9571 at 15, 0.9580 at 20; the same with a stillness tolerance of 12 or 48),
/// webcam_tunnelligure.mp4 9 of 9 -> 8 of 9 (one false count fewer in lane 0, so its event F1
/// 0.778 -> 0.824, but one count fewer in all; 9 of 9 from 15), highway_bgslibrary.avi y110 event
/// F1 0.846 -> 0.885, the other rows equal. Since the bootstrap replay (45 frames) CDnet highway
/// F 0.9580 -> 0.9550 at 10 (2026-12-21, `eval cdnet`, and `run --masks` then `eval cdnet
/// --masks`: 0.9552): 34,272 false positive pixels more over the scored frames, nearly all one
/// ghost at the top right corner (a vehicle of the bootstrap's median that left): its pixels are
/// still from the moment they are a ghost, so its margin is frozen after 10 frames while it still
/// holds a fifth of the vehicle's contrast; its edge then never matches the road beside it and it
/// stays, about 68 px a frame, instead of eroding by frame 189. The margin of stopped vehicles is
/// therefore frozen where a tracker saw them move in ([`StoppedMargin::Tracks`]), not by stillness.
pub const DEFAULT_STANDING_MARGIN_FROM_FRAMES: u32 = DEFAULT_STANDING_FRAMES;

/// Where the margin ([`STANDING_MARGIN_PX`]) of pixels on objects is frozen before they are
/// standing (`background.stopped_margin`; issue 9, queues).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StoppedMargin {
    /// The default (roadwatch choice): inside the boxes of the tracks that were seen moving in
    /// and now stand ([`Background::update_protected`]; the pipeline passes them from its
    /// tracker, the detector alone has none): a vehicle stopping in a queue keeps its outline out
    /// of the model from the first frames it stands, while a ghost (a region that never moved,
    /// such as a vehicle of the bootstrap's median that left) is left to erode from its edges.
    #[default]
    Tracks,
    /// Nowhere: only the margin of standing pixels, and the early margin of
    /// `standing_margin_from_frames`.
    Off,
}

/// Configuration of the selective running average.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BackgroundConfig {
    /// `a1`: update rate where the grown mask is 0, per frame, 0..=1.
    pub rate_off_objects: f32,
    /// `a2`: update rate where the grown mask is 1, per frame, 0..=1.
    pub rate_on_objects: f32,
    /// Dilation radius of the object mask before the update, 0..=[`MAX_RADIUS_PX`] pixels.
    pub mask_growth_px: u32,
    /// Frames whose temporal median is the first background, 1..=[`MAX_BOOTSTRAP_FRAMES`]
    /// (1 = the paper's copy of the first frame).
    pub bootstrap_frames: u32,
    /// Take every `bootstrap_stride`-th frame into the bootstrap, 1..=30 (with
    /// [`BootstrapMode::Replay`], every frame is held and taken).
    pub bootstrap_stride: u32,
    /// How the bootstrap's frames are detected: held and replayed against the final median (the
    /// default) or as they come.
    pub bootstrap_mode: BootstrapMode,
    /// Radius in pixels of the search for a global shift of each frame against the background
    /// (camera shake, [`crate::register`]), 0..=[`MAX_REGISTER_PX`]; 0 = off.
    pub register_px: u32,
    /// Consecutive frames on objects after which a pixel is *standing* (stopped vehicle or
    /// ghost): it is then not updated at all (it stays foreground), except a ghost's edge, copied
    /// from the frame. 0 = off (the paper's update: `rate_on_objects` on every object pixel).
    pub standing_frames: u32,
    /// Consecutive frames on objects after which a standing pixel is absorbed at
    /// `rate_off_objects` (a parked vehicle becomes background); at least `standing_frames`.
    pub hold_frames: u32,
    /// Consecutive frames on objects, with the frame there within [`GHOST_MATCH`] of itself, after
    /// which the pixels off objects within [`STANDING_MARGIN_PX`] of a pixel are not updated,
    /// before it is standing (a vehicle stopping in a queue keeps its outline out of the model; a
    /// moving one, whose pixels change as it passes, does not); 1..=`standing_frames`
    /// (`standing_frames` = the margin of standing pixels only).
    pub standing_margin_from_frames: u32,
    /// Whether the margin of the pixels on objects inside the boxes of stopped tracks is frozen
    /// ([`StoppedMargin`]).
    pub stopped_margin: StoppedMargin,
}

impl Default for BackgroundConfig {
    fn default() -> Self {
        Self {
            rate_off_objects: DEFAULT_RATE_OFF_OBJECTS,
            rate_on_objects: DEFAULT_RATE_ON_OBJECTS,
            mask_growth_px: DEFAULT_MASK_GROWTH_PX,
            bootstrap_frames: DEFAULT_BOOTSTRAP_FRAMES,
            bootstrap_stride: DEFAULT_BOOTSTRAP_STRIDE,
            bootstrap_mode: BootstrapMode::Replay,
            register_px: DEFAULT_REGISTER_PX,
            standing_frames: DEFAULT_STANDING_FRAMES,
            hold_frames: DEFAULT_HOLD_FRAMES,
            standing_margin_from_frames: DEFAULT_STANDING_MARGIN_FROM_FRAMES,
            stopped_margin: StoppedMargin::Tracks,
        }
    }
}

impl BackgroundConfig {
    /// Checks both rates are in 0..=1, the growth radius is supported and the bootstrap fits.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "background.rate_off_objects",
            self.rate_off_objects,
            0.0,
            1.0,
        )?;
        check_range("background.rate_on_objects", self.rate_on_objects, 0.0, 1.0)?;
        check_range(
            "background.mask_growth_px",
            self.mask_growth_px,
            0,
            MAX_RADIUS_PX,
        )?;
        check_range(
            "background.bootstrap_frames",
            self.bootstrap_frames,
            1,
            MAX_BOOTSTRAP_FRAMES,
        )?;
        check_range("background.bootstrap_stride", self.bootstrap_stride, 1, 30)?;
        check_range(
            "background.register_px",
            self.register_px,
            0,
            MAX_REGISTER_PX,
        )?;
        check_range(
            "background.standing_frames",
            self.standing_frames,
            0,
            65_000,
        )?;
        if self.standing_frames > 0 {
            check_range(
                "background.hold_frames",
                self.hold_frames,
                self.standing_frames,
                65_000,
            )?;
            check_range(
                "background.standing_margin_from_frames",
                self.standing_margin_from_frames,
                1,
                self.standing_frames,
            )?;
        }
        Ok(())
    }
}

/// A model value as an 8-bit one: rounded, clamped to `0..=255`.
#[inline]
pub(crate) fn to_u8(v: f32) -> u8 {
    (v + 0.5).clamp(0.0, 255.0) as u8
}

/// The background image, `f32` RGB interleaved, 0.0..=255.0.
#[derive(Debug, Clone, PartialEq)]
pub struct Background {
    width: u32,
    height: u32,
    data: Vec<f32>,
    grown: Mask,
    /// Per pixel, the consecutive frames it has been on objects (saturating).
    age: Vec<u16>,
    /// Scratch: standing pixels, their rates and their model before this update.
    standing: Vec<(u32, f32, [f32; 3])>,
    /// Scratch: 1 on the pixels listed in `standing` (cleared after each update).
    listed: Vec<u8>,
    /// Scratch: pixels on objects and still for `standing_margin_from_frames` frames or more but
    /// not standing yet, whose margin is frozen too.
    sources: Vec<u32>,
    /// Scratch: the chunks of [`AGE_CHUNK_PX`] pixels holding such pixels or standing ones.
    long_chunks: Vec<u32>,
    /// Per pixel on objects, the consecutive frames its frame value has stayed within
    /// [`GHOST_MATCH`] of `still_ref` (saturating); empty until an update's
    /// `standing_margin_from_frames` is below `standing_frames`.
    still: Vec<u16>,
    /// Per pixel, RGB: the frame value the pixel's stillness is measured against.
    still_ref: Vec<u8>,
    /// Scratch: one bit per pixel, a row of 64-pixel words after the other: the pixels whose
    /// margin is frozen (standing ones and `sources`).
    seeds: Vec<u64>,
    /// Scratch: one row of `seeds` grown by the margin.
    margin_row: Vec<u64>,
}

impl Background {
    /// A background copied from `frame` (paper: the first frame is the initial background).
    pub fn from_frame(frame: &RgbFrame) -> Self {
        let (width, height) = frame.size();
        Self {
            width,
            height,
            data: frame.as_raw().iter().map(|&v| v as f32).collect(),
            grown: Mask::new(width, height),
            age: vec![0; width as usize * height as usize],
            standing: Vec::new(),
            sources: Vec::new(),
            long_chunks: Vec::new(),
            listed: vec![0; width as usize * height as usize],
            still: Vec::new(),
            still_ref: Vec::new(),
            seeds: Vec::new(),
            margin_row: Vec::new(),
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// `(width, height)`.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The model, `R G B R G B ...` as `f32`.
    pub fn as_raw(&self) -> &[f32] {
        &self.data
    }

    /// The model, for stages that replace it whole (the bootstrap's median).
    pub(crate) fn as_raw_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// The model rounded to 8 bits, for display.
    pub fn to_rgb(&self) -> RgbFrame {
        let data = self.data.iter().map(|&v| to_u8(v)).collect();
        // The length is width * height * 3 by construction.
        RgbFrame::from_raw(self.width, self.height, data)
            .unwrap_or_else(|_| RgbFrame::new(self.width, self.height))
    }

    /// The object mask after growth used by the last [`Background::update`].
    pub fn grown_mask(&self) -> &Mask {
        &self.grown
    }

    /// Applies one selective update with `frame` and the object mask `mask` (1 = object), both of
    /// the model's size. `mask` is first dilated by `cfg.mask_growth_px`.
    pub fn update(
        &mut self,
        frame: &RgbFrame,
        mask: &Mask,
        cfg: &BackgroundConfig,
    ) -> Result<(), FrameError> {
        self.update_protected(frame, mask, cfg, &[])
    }

    /// [`Background::update`], with `stopped`: the boxes (in the model's pixels) of vehicles
    /// that were seen moving and now stand. With [`StoppedMargin::Tracks`] and `standing_frames`
    /// above 0, the pixels off objects within [`STANDING_MARGIN_PX`] of a pixel on objects inside
    /// one of them are not updated (the outline of a stopped vehicle that the smoothed difference
    /// misses stays out of the model; the pixels on objects keep their own rates).
    pub fn update_protected(
        &mut self,
        frame: &RgbFrame,
        mask: &Mask,
        cfg: &BackgroundConfig,
        stopped: &[BBox],
    ) -> Result<(), FrameError> {
        check_same_size(self.size(), frame.size())?;
        check_same_size(self.size(), mask.size())?;
        dilate(mask, &mut self.grown, cfg.mask_growth_px)?;
        let (a1, a2) = (cfg.rate_off_objects, cfg.rate_on_objects);
        if cfg.standing_frames > 0 {
            let stopped = if cfg.stopped_margin == StoppedMargin::Tracks {
                stopped
            } else {
                &[]
            };
            self.find_standing(frame, cfg, stopped);
        }
        let f = frame.as_raw();
        let m = self.grown.as_raw();
        let band = PARALLEL_BAND_PX;
        if m.len() >= 2 * band {
            // Large frames: bands of rows on the rayon pool (same result, any thread count).
            self.data
                .par_chunks_mut(3 * band)
                .zip(f.par_chunks(3 * band))
                .zip(m.par_chunks(band))
                .for_each(|((b, f), m)| blend_band(b, f, m, a1, a2));
        } else {
            blend_band(&mut self.data, f, m, a1, a2);
        }
        // Standing pixels: their own rate instead of `a2`, from the model before the blend.
        for &(i, rate, before) in &self.standing {
            let i = 3 * i as usize;
            for (c, b) in before.into_iter().enumerate() {
                self.data[i + c] = b + rate * (f[i + c] as f32 - b);
            }
        }
        Ok(())
    }

    /// Updates the per-pixel ages with the grown mask and lists the standing pixels with their
    /// rates: `rate_off_objects` past `hold_frames`, 1 on a ghost's edge (the frame matches the
    /// background of a 4-neighbour off objects within [`GHOST_MATCH`]), else 0.
    fn find_standing(&mut self, frame: &RgbFrame, cfg: &BackgroundConfig, stopped: &[BBox]) {
        self.standing.clear();
        let m = self.grown.as_raw();
        let (w, h) = (self.width as usize, self.height as usize);
        let (f, b) = (frame.as_raw(), &self.data);
        let standing = cfg.standing_frames.min(u16::MAX as u32) as u16;
        let hold = cfg.hold_frames.min(u16::MAX as u32) as u16;
        let margin_from = cfg.standing_margin_from_frames.min(u32::from(standing)) as u16;
        self.sources.clear();
        // The ages in one vectorised pass; only the chunks it lists hold a pixel on objects for
        // more than `margin_from` frames (a few on a road of moving traffic).
        age_pixels(&mut self.age, m, margin_from, &mut self.long_chunks);
        if margin_from < standing {
            if self.still.len() != m.len() {
                // Allocated with the first update that asks for the early margin: the default
                // (the margin of standing pixels only) never reads them.
                self.still = vec![0; m.len()];
                self.still_ref = vec![0; 3 * m.len()];
            }
            still_pixels(&self.age, m, f, &mut self.still, &mut self.still_ref);
        }
        for &k in &self.long_chunks {
            let k = k as usize * AGE_CHUNK_PX;
            let ages = self
                .age
                .get(k..(k + AGE_CHUNK_PX).min(m.len()))
                .unwrap_or(&[]);
            for (i, &a) in (k..).zip(ages) {
                if a <= margin_from {
                    continue;
                }
                if a <= standing {
                    // Still as long: its margin is frozen already, its own rate stays the rate on
                    // objects.
                    if self.still[i] >= margin_from {
                        self.sources.push(i as u32);
                    }
                    continue;
                }
                let rate = if a > hold {
                    cfg.rate_off_objects
                } else {
                    let (x, y) = (i % w, i / w);
                    let near = [
                        (x > 0).then(|| i - 1),
                        (x + 1 < w).then(|| i + 1),
                        (y > 0).then(|| i - w),
                        (y + 1 < h).then(|| i + w),
                    ];
                    // A vehicle a tracker saw move in and stand is not a ghost.
                    let tracked = stopped.iter().any(|s| {
                        (s.x as usize..(s.x + s.width) as usize).contains(&x)
                            && (s.y as usize..(s.y + s.height) as usize).contains(&y)
                    });
                    let ghost = !tracked
                        && near.into_iter().flatten().any(|q| {
                            m[q] == 0
                                && (0..3)
                                    .map(|c| (f[3 * i + c] as f32 - b[3 * q + c]).abs())
                                    .sum::<f32>()
                                    < GHOST_MATCH
                        });
                    if ghost { 1.0 } else { 0.0 }
                };
                self.standing
                    .push((i as u32, rate, [b[3 * i], b[3 * i + 1], b[3 * i + 2]]));
                self.listed[i] = 1;
            }
        }
        // Pixels on objects inside the boxes of stopped tracks (their margin is frozen too).
        for b in stopped {
            let (x0, x1) = ((b.x as usize).min(w), ((b.x + b.width) as usize).min(w));
            for y in (b.y as usize).min(h)..((b.y + b.height) as usize).min(h) {
                let row = y * w + x0..y * w + x1;
                for (i, &mv) in row.clone().zip(&m[row]) {
                    if mv != 0 {
                        self.sources.push(i as u32);
                    }
                }
            }
        }
        // The margin around standing pixels and long-covered ones: off objects, not updated.
        // The seeds as bits, grown by the margin a row of words at a time; a pixel of the margin
        // is listed once (`listed`), so the order it is found in changes nothing.
        let r = STANDING_MARGIN_PX;
        let words = w.div_ceil(64);
        self.seeds.clear();
        self.seeds.resize(words * h, 0);
        let (mut y_first, mut y_last) = (usize::MAX, 0);
        let seeds = self
            .standing
            .iter()
            .map(|s| s.0)
            .chain(self.sources.iter().copied());
        for i in seeds {
            let (x, y) = (i as usize % w, i as usize / w);
            self.seeds[y * words + x / 64] |= 1 << (x % 64);
            (y_first, y_last) = (y_first.min(y), y_last.max(y));
        }
        if y_first <= y_last {
            self.margin_row.clear();
            self.margin_row.resize(words, 0);
            for qy in y_first.saturating_sub(r)..(y_last + r + 1).min(h) {
                let near = qy.saturating_sub(r)..(qy + r + 1).min(h);
                for (k, out) in self.margin_row.iter_mut().enumerate() {
                    *out = near.clone().fold(0, |v, sy| v | self.seeds[sy * words + k]);
                }
                for k in 0..words {
                    let v = self.margin_row[k];
                    let (before, after) = (
                        k.checked_sub(1).map_or(0, |j| self.margin_row[j]),
                        self.margin_row.get(k + 1).copied().unwrap_or(0),
                    );
                    let mut grown = v;
                    for d in 1..=r as u32 {
                        grown |= v << d | v >> d | before >> (64 - d) | after << (64 - d);
                    }
                    let mut bits = grown;
                    while bits != 0 {
                        let x = k * 64 + bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        if x >= w {
                            break;
                        }
                        let q = qy * w + x;
                        if m[q] == 0 && self.listed[q] == 0 {
                            self.listed[q] = 1;
                            self.standing.push((
                                q as u32,
                                0.0,
                                [b[3 * q], b[3 * q + 1], b[3 * q + 2]],
                            ));
                        }
                    }
                }
            }
        }
        for &(i, _, _) in &self.standing {
            self.listed[i as usize] = 0;
        }
    }
}

/// One frame of stillness for the pixels on objects (`m != 0`, `age` already this frame's): the
/// count restarts at 0, with `still_ref` set to the frame, where the pixel has just come on
/// objects (`age <= 1`) or its frame differs from `still_ref` by [`GHOST_MATCH`] or more (sum
/// over R, G, B), else it counts one more frame. Off objects the values are stale, and restart
/// when the pixel comes back on objects. Chunks of 16 pixels without objects are skipped.
fn still_pixels(age: &[u16], m: &[u8], f: &[u8], still: &mut [u16], still_ref: &mut [u8]) {
    const P: usize = 16;
    for (k, mc) in m.chunks(P).enumerate() {
        if all_zero(mc) {
            continue;
        }
        for (j, &mv) in mc.iter().enumerate() {
            let i = k * P + j;
            if mv == 0 {
                continue;
            }
            let (fi, ri) = (&f[3 * i..3 * i + 3], &mut still_ref[3 * i..3 * i + 3]);
            let d: u32 = fi
                .iter()
                .zip(ri.iter())
                .map(|(&a, &b)| a.abs_diff(b) as u32)
                .sum();
            if age[i] <= 1 || d as f32 >= GHOST_MATCH {
                ri.copy_from_slice(fi);
                still[i] = 0;
            } else {
                still[i] = still[i].saturating_add(1);
            }
        }
    }
}

/// `age + 1` (saturating) on objects (`m != 0`), 0 elsewhere, without a branch (a select the
/// compiler would turn into a jump per pixel): the sum is masked with all ones or all zeros.
#[inline(always)]
fn next_age(age: u16, m: u8) -> u16 {
    age.saturating_add(1) & u16::from(m != 0).wrapping_neg()
}

/// Pixels per chunk of [`age_pixels`]' list (one 256-bit vector of ages).
const AGE_CHUNK_PX: usize = 16;

simd_kernel! {
    /// One frame of ages: `age + 1` (saturating) on objects (`m != 0`), 0 elsewhere; lists in
    /// `long` (cleared first) the indices of the chunks of [`AGE_CHUNK_PX`] pixels that hold an
    /// age above `limit`, in increasing order.
    fn age_pixels(age: &mut [u16], m: &[u8], limit: u16, long: &mut Vec<u32>) {
        const P: usize = AGE_CHUNK_PX;
        long.clear();
        let body = age.len().min(m.len()) / P * P;
        let (ab, at) = age.split_at_mut(body);
        for (k, (ac, mc)) in ab.chunks_exact_mut(P).zip(m.chunks_exact(P)).enumerate() {
            // Fixed-size chunks: the loop is a few vector instructions, without branches.
            let (Ok(ac), Ok(mc)) = (<&mut [u16; P]>::try_from(ac), <&[u8; P]>::try_from(mc)) else {
                continue;
            };
            let mut top = 0u16;
            for (a, &mv) in ac.iter_mut().zip(mc) {
                *a = next_age(*a, mv);
                top = top.max(*a);
            }
            if top > limit {
                long.push(k as u32);
            }
        }
        let mut top = 0u16;
        for (a, &mv) in at.iter_mut().zip(&m[body..]) {
            *a = next_age(*a, mv);
            top = top.max(*a);
        }
        if top > limit {
            long.push((body / P) as u32);
        }
    }
}

/// Whether 16 mask bytes are all 0, with one 16-byte load (an `all` or a byte-wise fold tests
/// byte by byte).
#[inline(always)]
fn all_zero(m: &[u8]) -> bool {
    <[u8; 16]>::try_from(m).map_or_else(
        |_| m.iter().all(|&v| v == 0),
        |a| u128::from_le_bytes(a) == 0,
    )
}

simd_kernel! {
    /// `b += a * (f - b)` per value, `a = a2` on object pixels (`m != 0`) and `a1` elsewhere.
    fn blend_band(data: &mut [f32], f: &[u8], m: &[u8], a1: f32, a2: f32) {
        // Eight pixels (24 values) at a time: a chunk without objects (most of a road) is a plain
        // vectorised blend at rate a1; others get per-value rates from fixed-size arrays.
        const P: usize = 16;
        let body = m.len() / P * P;
        for ((bc, fc), mc) in data[..3 * body]
            .chunks_exact_mut(3 * P)
            .zip(f.chunks_exact(3 * P))
            .zip(m[..body].chunks_exact(P))
        {
            if all_zero(mc) {
                for (b, &f) in bc.iter_mut().zip(fc) {
                    *b += a1 * (f as f32 - *b);
                }
            } else {
                let mut a = [0f32; 3 * P];
                for (ac, &m) in a.chunks_exact_mut(3).zip(mc) {
                    ac.fill(if m != 0 { a2 } else { a1 });
                }
                for ((b, &f), &a) in bc.iter_mut().zip(fc).zip(&a) {
                    *b += a * (f as f32 - *b);
                }
            }
        }
        for (i, &mv) in m.iter().enumerate().skip(body) {
            let a = if mv != 0 { a2 } else { a1 };
            for c in 0..3 {
                let j = 3 * i + c;
                data[j] += a * (f[j] as f32 - data[j]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn parallel_bands_equal_one_pass() {
        let (w, h) = (640u32, 240u32);
        let n = (w * h) as usize;
        let frame =
            RgbFrame::from_raw(w, h, (0..3 * n).map(|i| (i * 7 % 251) as u8).collect()).unwrap();
        let mask = Mask::from_raw(w, h, (0..n).map(|i| u8::from(i % 13 < 4)).collect()).unwrap();
        let cfg = BackgroundConfig {
            mask_growth_px: 0,
            ..BackgroundConfig::default()
        };
        let mut bg = Background::from_frame(&RgbFrame::new(w, h));
        bg.update(&frame, &mask, &cfg).unwrap();
        let mut whole = vec![0f32; 3 * n];
        blend_band(
            &mut whole,
            frame.as_raw(),
            mask.as_raw(),
            cfg.rate_off_objects,
            cfg.rate_on_objects,
        );
        assert_eq!(bg.as_raw(), &whole[..]);
    }

    use super::*;
    use proptest::prelude::*;

    #[test]
    fn selective_update_by_hand() {
        let bg_frame = RgbFrame::from_raw(2, 2, vec![100; 12]).unwrap();
        let mut bg = Background::from_frame(&bg_frame);
        assert_eq!(bg.as_raw(), &[100.0; 12]);
        #[rustfmt::skip]
        let frame = RgbFrame::from_raw(2, 2, vec![
            200, 0, 100,   150, 150, 150,
            100, 100, 100, 0, 0, 0,
        ]).unwrap();
        let mask = Mask::from_raw(2, 2, vec![0, 1, 0, 0]).unwrap();
        let cfg = BackgroundConfig {
            rate_off_objects: 0.5,
            rate_on_objects: 0.1,
            mask_growth_px: 0,
            ..BackgroundConfig::default()
        };
        bg.update(&frame, &mask, &cfg).unwrap();
        // Pixel 0 off objects: 100 + 0.5*(200-100) = 150; 100 + 0.5*(0-100) = 50; 100.
        // Pixel 1 on the object: 100 + 0.1*(150-100) = 105.
        // Pixel 3 off objects: 100 + 0.5*(0-100) = 50.
        #[rustfmt::skip]
        let expected = [
            150.0, 50.0, 100.0,  105.0, 105.0, 105.0,
            100.0, 100.0, 100.0, 50.0, 50.0, 50.0,
        ];
        assert_eq!(bg.as_raw(), &expected);
        // With growth 1 the whole 2x2 frame is on the object: 0.1 everywhere.
        let grow = BackgroundConfig {
            mask_growth_px: 1,
            ..cfg
        };
        bg.update(&frame, &mask, &grow).unwrap();
        // Pixel 0: 150 + 0.1*(200-150) = 155; 50 + 0.1*(0-50) = 45.
        assert!((bg.as_raw()[0] - 155.0).abs() < 1e-4);
        assert!((bg.as_raw()[1] - 45.0).abs() < 1e-4);
        // Pixel 3: 50 + 0.1*(0-50) = 45.
        assert!((bg.as_raw()[9] - 45.0).abs() < 1e-4);
        assert_eq!(bg.grown_mask().as_raw(), &[1, 1, 1, 1]);
        assert_eq!(bg.to_rgb().pixel(0, 0), [155, 45, 100]);
        assert!(bg.update(&frame, &Mask::new(1, 2), &cfg).is_err());
    }

    #[test]
    fn chunked_update_matches_the_equation() {
        // 5x4 = 20 pixels: two 8-pixel chunks (one without objects) and a remainder of 4.
        let bv: Vec<u8> = (0..60).map(|i| (i * 53 % 256) as u8).collect();
        let fv: Vec<u8> = (0..60).map(|i| (i * 29 % 256) as u8).collect();
        let mv: Vec<u8> = (0..20).map(|i| u8::from(i >= 8 && i % 3 == 0)).collect();
        let mut bg = Background::from_frame(&RgbFrame::from_raw(5, 4, bv.clone()).unwrap());
        let cfg = BackgroundConfig {
            rate_off_objects: 0.25,
            rate_on_objects: 0.125,
            mask_growth_px: 0,
            ..BackgroundConfig::default()
        };
        let f = RgbFrame::from_raw(5, 4, fv.clone()).unwrap();
        bg.update(&f, &Mask::from_raw(5, 4, mv.clone()).unwrap(), &cfg)
            .unwrap();
        for j in 0..60 {
            let a = if mv[j / 3] == 1 { 0.125 } else { 0.25 };
            let want = bv[j] as f32 + a * (fv[j] as f32 - bv[j] as f32);
            assert!((bg.as_raw()[j] - want).abs() < 1e-4, "value {j}");
        }
    }

    /// An 8x8 frame of grey 100 with the 4x4 square at (2, 2) of grey `inside`, and its mask.
    fn square(inside: u8) -> (RgbFrame, Mask) {
        let mut f = RgbFrame::from_raw(8, 8, vec![100; 192]).unwrap();
        let mut m = Mask::new(8, 8);
        for y in 2..6 {
            for x in 2..6 {
                f.put_pixel(x, y, [inside; 3]);
                m.set(x, y, 1);
            }
        }
        (f, m)
    }

    #[test]
    fn a_stopped_object_stays_out_of_the_model_until_the_hold_ends() {
        let (frame, mask) = square(200);
        let grey = RgbFrame::from_raw(8, 8, vec![100; 192]).unwrap();
        let run = |cfg: &BackgroundConfig, frames: u32| {
            let mut bg = Background::from_frame(&grey);
            for _ in 0..frames {
                bg.update(&frame, &mask, cfg).unwrap();
            }
            bg.as_raw()[(3 * 8 + 3) * 3]
        };
        let cfg = BackgroundConfig {
            hold_frames: 200,
            ..BackgroundConfig::default()
        };
        // 45 frames at a2 = 0.002: 100 + 100 (1 - 0.998^45) = 108.6, then frozen.
        let standing = run(&cfg, 45);
        assert!((standing - 108.6).abs() < 0.1, "{standing}");
        assert_eq!(run(&cfg, 150), standing);
        // Past the hold it is absorbed at a1 = 0.15.
        assert!(run(&cfg, 230) > 190.0);
        // The paper's update keeps taking it in at a2.
        let paper = BackgroundConfig {
            standing_frames: 0,
            ..cfg
        };
        assert!(run(&paper, 150) > 125.0);
    }

    #[test]
    fn an_early_margin_keeps_a_slowing_vehicles_outline_out_of_the_model() {
        // The square stands on the road; the pixel left of it, off objects, shows the vehicle's
        // outline (200) the mask misses.
        let (mut frame, mask) = square(200);
        frame.put_pixel(1, 3, [200; 3]);
        let grey = RgbFrame::from_raw(8, 8, vec![100; 192]).unwrap();
        let outline = |from: u32| {
            let cfg = BackgroundConfig {
                standing_margin_from_frames: from,
                ..BackgroundConfig::default()
            };
            assert!(cfg.validate().is_ok());
            let mut bg = Background::from_frame(&grey);
            for _ in 0..20 {
                bg.update(&frame, &mask, &cfg).unwrap();
            }
            bg.as_raw()[(3 * 8 + 1) * 3]
        };
        // Margin of standing pixels only: the outline is absorbed at a1 within 20 frames.
        assert!(outline(DEFAULT_STANDING_FRAMES) > 190.0);
        // Frozen once the square has been on objects for 5 frames: 100 + 100 (1 - 0.85^5) = 155.6.
        let early = outline(5);
        assert!((early - 155.6).abs() < 0.1, "{early}");
        let bad = BackgroundConfig {
            standing_margin_from_frames: 0,
            ..BackgroundConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn a_stopped_tracks_box_keeps_the_outline_out_and_is_no_ghost() {
        // The square stands on the road, its outline (200) left of it off objects; a tracker
        // saw it move in and stand: its box is passed.
        let (mut frame, mask) = square(200);
        frame.put_pixel(1, 3, [200; 3]);
        let grey = RgbFrame::from_raw(8, 8, vec![100; 192]).unwrap();
        let square_box = [BBox {
            x: 2,
            y: 2,
            width: 4,
            height: 4,
        }];
        let outline = |cfg: &BackgroundConfig, boxes: &[BBox]| {
            let mut bg = Background::from_frame(&grey);
            for _ in 0..20 {
                bg.update_protected(&frame, &mask, cfg, boxes).unwrap();
            }
            bg.as_raw()[(3 * 8 + 1) * 3]
        };
        let cfg = BackgroundConfig::default();
        assert_eq!(cfg.stopped_margin, StoppedMargin::Tracks);
        // Frozen from the first update.
        assert_eq!(outline(&cfg, &square_box), 100.0);
        // Without the box, or with the rule off, it is absorbed at a1.
        assert!(outline(&cfg, &[]) > 190.0);
        let off = BackgroundConfig {
            stopped_margin: StoppedMargin::Off,
            ..BackgroundConfig::default()
        };
        assert!(outline(&off, &square_box) > 190.0);
        // A standing region inside the box does not erode from its edges as a ghost's would:
        // the model keeps what it had.
        let (with_square, _) = square(200);
        let mut bg = Background::from_frame(&with_square);
        for _ in 0..=cfg.standing_frames {
            bg.update_protected(&grey, &mask, &cfg, &square_box)
                .unwrap();
        }
        assert!(bg.as_raw()[(3 * 8 + 2) * 3] > 190.0);
    }

    #[test]
    fn a_moving_objects_margin_is_not_frozen_early() {
        // The square stays on objects but what it shows changes every other frame (a vehicle
        // passing: its windows and ends go by); the pixel left of it shows a steady outline.
        let (mut bright, mask) = square(200);
        let (mut dim, _) = square(140);
        bright.put_pixel(1, 3, [200; 3]);
        dim.put_pixel(1, 3, [200; 3]);
        let grey = RgbFrame::from_raw(8, 8, vec![100; 192]).unwrap();
        let cfg = BackgroundConfig {
            standing_margin_from_frames: 5,
            ..BackgroundConfig::default()
        };
        let mut bg = Background::from_frame(&grey);
        for k in 0..20 {
            let frame = if k % 2 == 0 { &bright } else { &dim };
            bg.update(frame, &mask, &cfg).unwrap();
        }
        // Not still: the outline follows the frame at a1 (100 + 100 (1 - 0.85^20) = 196.1).
        let outline = bg.as_raw()[(3 * 8 + 1) * 3];
        assert!((outline - 196.1).abs() < 0.1, "{outline}");
    }

    #[test]
    fn a_ghost_erodes_from_its_edges() {
        // The model holds a square the frame no longer shows; the detector marks it.
        let (with_square, mask) = square(200);
        let road = RgbFrame::from_raw(8, 8, vec![100; 192]).unwrap();
        let mut bg = Background::from_frame(&with_square);
        let cfg = BackgroundConfig::default();
        for _ in 0..=cfg.standing_frames {
            bg.update(&road, &mask, &cfg).unwrap();
        }
        let at = |x: usize, y: usize| bg.as_raw()[(y * 8 + x) * 3];
        // Its edge (next to pixels off objects) is copied from the frame; the inside waits.
        assert_eq!(at(2, 3), 100.0);
        assert_eq!(at(5, 5), 100.0);
        assert!(at(3, 3) > 190.0, "{}", at(3, 3));
    }

    #[test]
    fn small_rates_do_not_stall() {
        let mut bg = Background::from_frame(&RgbFrame::from_raw(1, 1, vec![100; 3]).unwrap());
        let f = RgbFrame::from_raw(1, 1, vec![101; 3]).unwrap();
        let m = Mask::new(1, 1);
        let cfg = BackgroundConfig {
            rate_off_objects: 0.001,
            ..Default::default()
        };
        for _ in 0..1000 {
            bg.update(&f, &m, &cfg).unwrap();
        }
        // 100 + (1 - 0.999^1000) = 100.632...
        assert!((bg.as_raw()[0] - 100.632).abs() < 1e-2);
    }

    #[test]
    fn validation() {
        assert!(BackgroundConfig::default().validate().is_ok());
        let bad = BackgroundConfig {
            rate_off_objects: 1.5,
            ..Default::default()
        };
        assert!(bad.validate().is_err());
    }

    /// A frame of `w x h` pixels, any values.
    fn arb_frame(w: u32, h: u32) -> impl Strategy<Value = RgbFrame> {
        proptest::collection::vec(any::<u8>(), (w * h * 3) as usize)
            .prop_map(move |v| RgbFrame::from_raw(w, h, v).unwrap())
    }

    /// A mask of `w x h` pixels in which each 16-pixel chunk of the kernel is, with probability
    /// `1 - objects`, empty (the object-free fast path), else a random mix of background and
    /// object pixels of any nonzero value (the general path).
    fn arb_mask(w: u32, h: u32) -> impl Strategy<Value = Mask> {
        let n = (w * h) as usize;
        let objects = prop_oneof![Just(0.0), Just(1.0), 0.0f64..=1.0];
        objects.prop_flat_map(move |p| {
            (
                proptest::collection::vec(proptest::bool::weighted(p), n.div_ceil(16)),
                proptest::collection::vec((any::<bool>(), 1u8..=255), n),
            )
                .prop_map(move |(chunks, px)| {
                    let v = px
                        .iter()
                        .enumerate()
                        .map(|(i, &(set, v))| if chunks[i / 16] && set { v } else { 0 })
                        .collect();
                    Mask::from_raw(w, h, v).unwrap()
                })
        })
    }

    proptest! {
        /// The ages' vector pass against the plain rule pixel by pixel, and its list of chunks
        /// against the chunks' largest ages, on lengths around the chunk size.
        #[test]
        fn ages_and_long_chunks_equal_the_rule(
            cells in proptest::collection::vec((0u16..=u16::MAX, any::<bool>()), 0..100),
            limit in 0u16..50,
        ) {
            let mut age: Vec<u16> = cells.iter().map(|&(a, _)| if a % 3 == 0 { a } else { a % 60 }).collect();
            let m: Vec<u8> = cells.iter().map(|&(a, on)| if on { 1 + (a % 255) as u8 } else { 0 }).collect();
            let want: Vec<u16> = age
                .iter()
                .zip(&m)
                .map(|(&a, &mv)| if mv != 0 { a.saturating_add(1) } else { 0 })
                .collect();
            let want_long: Vec<u32> = want
                .chunks(AGE_CHUNK_PX)
                .enumerate()
                .filter(|(_, c)| c.iter().any(|&a| a > limit))
                .map(|(k, _)| k as u32)
                .collect();
            let mut long = vec![7];
            age_pixels(&mut age, &m, limit, &mut long);
            prop_assert_eq!(age, want);
            prop_assert_eq!(long, want_long);
        }

        /// Frames of up to 200x20 pixels (many 16-pixel chunks of the vector body, plus a tail),
        /// with and without objects in a chunk, against the update's equation
        /// `b + a * (f - b)` in `f32`, exactly (the kernel promises the same operations in the
        /// same order, hence the same bits). The model is first moved off integer values.
        #[test]
        fn vector_body_and_tail_equal_the_equation(
            (f0, f1, frame, mask) in (1u32..=200, 1u32..=20).prop_flat_map(|(w, h)| {
                (arb_frame(w, h), arb_frame(w, h), arb_frame(w, h), arb_mask(w, h))
            }),
            a1 in 0.0f32..=1.0,
            a2 in 0.0f32..=1.0,
        ) {
            let (w, h) = frame.size();
            let mut bg = Background::from_frame(&f0);
            let cfg = BackgroundConfig {
                rate_off_objects: a1,
                rate_on_objects: a2,
                mask_growth_px: 0,
                ..BackgroundConfig::default()
            };
            bg.update(&f1, &Mask::new(w, h), &cfg).unwrap();
            let before = bg.as_raw().to_vec();
            bg.update(&frame, &mask, &cfg).unwrap();
            let (f, m) = (frame.as_raw(), mask.as_raw());
            for (j, (&got, &b)) in bg.as_raw().iter().zip(&before).enumerate() {
                let a = if m[j / 3] != 0 { a2 } else { a1 };
                let want = b + a * (f[j] as f32 - b);
                prop_assert_eq!(
                    got.to_bits(), want.to_bits(),
                    "value {} of {}x{}: {} != {}", j, w, h, got, want
                );
            }
        }
    }
}
