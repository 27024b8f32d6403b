//! The detection stages of one frame together (paper, steps 2, 3, 4-segmentation and 6): difference
//! against the background, smoothing, threshold, illumination-change suppression, soft-shadow
//! removal, binary cleaning, cast-shadow peeling, connected components, then the selective
//! background update with the final mask (and the removed shadows, kept at the rate on objects).
//!
//! The background starts as the temporal median of the first frames ([`crate::bootstrap`]): the
//! first frame is its own background, and the median of the frames seen replaces the model at 7,
//! 15, 31, ... frames and at the last one of `background.bootstrap_frames`.

use crate::background::{Background, BackgroundConfig};
use crate::bootstrap::{MedianBootstrap, samples_within_budget};
use crate::castshadow::{
    CastDirection, CastShadowConfig, CastShadowScratch, SideVotes, peel_cast_shadows,
};
use crate::config::ConfigError;
use crate::difference::{MAX_DIFFERENCE, difference};
use crate::filter::FilterScratch;
use crate::frame::{DiffImage, FrameError, Mask, RgbFrame};
use crate::illumination::{
    IlluminationConfig, IlluminationScratch, suppress_illumination_changes_with,
};
use crate::merge::merge_close_objects;
use crate::morphology::{CleaningConfig, clean};
use crate::object::{BBox, DetectedObject};
use crate::segment::{SegmentConfig, Segmenter};
use crate::smooth::{FilterConfig, smooth_bounded};
use crate::softshadow::{
    SoftShadowConfig, SoftShadowMode, SoftShadowScratch, SoftShadowVote, hold_shadow_rims,
    keep_enclosed_regions, keep_split_blobs, keep_untextured_regions, remove_soft_shadows,
};
use crate::threshold::{
    HysteresisScratch, ThresholdConfig, ThresholdMethod, apply_hysteresis, apply_threshold,
    choose_threshold,
};
use serde::{Deserialize, Serialize};

/// Configuration of all detection stages.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectionConfig {
    /// Selective running-average background (step 6).
    pub background: BackgroundConfig,
    /// Smoothing of the differential image (step 3).
    pub filter: FilterConfig,
    /// Threshold of the smoothed difference (step 3).
    pub threshold: ThresholdConfig,
    /// Illumination-change suppression on the thresholded mask (moving tree shadows and shadow
    /// fringes the hysteresis grew; cast shadows are peeled by `cast_shadow`).
    pub shadow: IlluminationConfig,
    /// Removal of soft shadows (darker road of the background's colour) from the thresholded mask.
    pub soft_shadow: SoftShadowConfig,
    /// Binary cleaning of the mask (step 3).
    pub cleaning: CleaningConfig,
    /// Peeling of cast shadows from the cleaned mask.
    pub cast_shadow: CastShadowConfig,
    /// Connected components and minimum area (step 4).
    pub segmentation: SegmentConfig,
}

impl DetectionConfig {
    /// Validates every stage's configuration.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.background.validate()?;
        self.filter.validate()?;
        self.threshold.validate()?;
        self.shadow.validate()?;
        self.soft_shadow.validate()?;
        self.cleaning.validate()?;
        self.cast_shadow.validate()?;
        self.segmentation.validate()
    }
}

/// What [`Detector::detect`] found in one frame.
#[derive(Debug)]
pub struct DetectorOutput<'a> {
    /// The threshold applied to the smoothed difference (difference units, `>=` is foreground).
    pub threshold: f32,
    /// The objects, indexed `0..` in raster order of their first pixel.
    pub objects: Vec<DetectedObject>,
    /// The final foreground mask: the cleaned mask without the removed shadows, restricted to the
    /// kept objects (components smaller than the minimum area are removed). The background update
    /// used it together with the removed shadows.
    pub mask: &'a Mask,
}

#[derive(Debug, Clone)]
struct State {
    bg: Background,
    diff: DiffImage,
    smoothed: DiffImage,
    raw: Mask,
    mask: Mask,
    /// The cast shadows peeled off the cleaned mask.
    peeled: Mask,
    /// The soft shadows removed from the thresholded mask.
    soft: Mask,
    /// What the background update treats as objects: `mask`, `peeled` and `soft`.
    slow: Mask,
    /// The median bootstrap, until it has all its frames.
    bootstrap: Option<MedianBootstrap>,
    /// Frames detected since the background started (the first one included).
    frames: u64,
}

impl State {
    fn new(frame: &RgbFrame, cfg: &BackgroundConfig) -> Result<Self, FrameError> {
        let (w, h) = frame.size();
        let bootstrap = if cfg.bootstrap_frames > 1 {
            let n = samples_within_budget(cfg.bootstrap_frames, (w, h));
            let mut b = MedianBootstrap::new(n, (w, h));
            b.push(frame)?;
            Some(b)
        } else {
            None
        };
        Ok(Self {
            bg: Background::from_frame(frame),
            diff: DiffImage::new(w, h),
            smoothed: DiffImage::new(w, h),
            raw: Mask::new(w, h),
            mask: Mask::new(w, h),
            peeled: Mask::new(w, h),
            soft: Mask::new(w, h),
            slow: Mask::new(w, h),
            bootstrap,
            frames: 1,
        })
    }

    /// After a frame's update: takes the frame into the bootstrap when its turn comes, and
    /// replaces the background by the median at the bootstrap's points (module documentation).
    fn bootstrap(&mut self, frame: &RgbFrame, stride: u32) -> Result<(), FrameError> {
        let turn = self.frames % u64::from(stride) == 0;
        self.frames += 1;
        let Some(b) = self.bootstrap.as_mut() else {
            return Ok(());
        };
        if turn {
            b.push(frame)?;
            if b.reseeds_at(b.count()) {
                b.median_into(self.bg.as_raw_mut())?;
            }
        }
        if b.is_full() {
            self.bootstrap = None;
        }
        Ok(())
    }
}

/// Runs the detection stages frame after frame; owns the background and every buffer.
///
/// The background starts as the first frame (which therefore has no objects), is replaced by the
/// median of the first frames while they come in (module documentation), and restarts whenever
/// the frame size changes or [`Detector::reset`] is called.
#[derive(Debug, Clone)]
pub struct Detector {
    cfg: DetectionConfig,
    state: Option<State>,
    scratch: FilterScratch,
    hysteresis: HysteresisScratch,
    cast_shadow: CastShadowScratch,
    /// The side the cast shadows are peeled from: the config's, or with `"auto"` the vote's
    /// decision (none until it is taken).
    cast_direction: CastDirection,
    /// The vote of `direction = "auto"`, also taken with `"none"` to report the side the scene
    /// shows (without peeling).
    side_votes: Option<SideVotes>,
    /// Whether that vote is still open.
    voting: bool,
    shadow: IlluminationScratch,
    soft: SoftShadowScratch,
    /// Whether the soft-shadow stage runs now: `enabled = true`, or with `"auto"` while the
    /// scene is measured (`auto_while_measuring`) and after a decision for it.
    soft_on: bool,
    /// The measurement of `enabled = "auto"`, also taken with `false` to report what the scene
    /// shows (`None` with `true`)
    soft_vote: Option<SoftShadowVote>,
    /// Whether that measurement is still open.
    soft_voting: bool,
    segmenter: Segmenter,
    /// Boxes of the vehicles that stand, for the next background update
    /// ([`Detector::set_stopped`]).
    stopped: Vec<BBox>,
}

impl Detector {
    /// A detector with a validated configuration.
    pub fn new(cfg: DetectionConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        let auto = cfg.cast_shadow.direction == CastDirection::Auto;
        let soft_measured = cfg.soft_shadow.enabled != SoftShadowMode::On;
        Ok(Self {
            soft_on: match cfg.soft_shadow.enabled {
                SoftShadowMode::On => true,
                SoftShadowMode::Off => false,
                SoftShadowMode::Auto => cfg.soft_shadow.auto_while_measuring,
            },
            soft_vote: soft_measured.then(SoftShadowVote::default),
            soft_voting: soft_measured,
            cast_direction: if auto {
                CastDirection::None
            } else {
                cfg.cast_shadow.direction
            },
            side_votes: (auto || cfg.cast_shadow.direction == CastDirection::None)
                .then(SideVotes::default),
            voting: auto || cfg.cast_shadow.direction == CastDirection::None,
            cfg,
            state: None,
            scratch: FilterScratch::new(),
            hysteresis: HysteresisScratch::new(),
            cast_shadow: CastShadowScratch::new(),
            shadow: IlluminationScratch::new(),
            soft: SoftShadowScratch::new(),
            segmenter: Segmenter::new(),
            stopped: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DetectionConfig {
        &self.cfg
    }

    /// The side cast shadows are peeled from now: the configured one, or with `direction =
    /// "auto"` the one the scene showed (`None` while the vote runs and when no side stood out).
    pub fn cast_direction(&self) -> CastDirection {
        self.cast_direction
    }

    /// With `direction = "auto"` or `"none"`, the vote (final once it has decided; `None` with a
    /// side set by hand).
    pub fn side_votes(&self) -> Option<&SideVotes> {
        self.side_votes.as_ref()
    }

    /// With `direction = "auto"` or `"none"`, one line saying what the scene showed: the side
    /// found (with the dark shares of the four sides) and whether it is peeled, or that the vote
    /// is still open; `None` with a side set by hand.
    pub fn cast_shadow_summary(&self) -> Option<String> {
        let v = self.side_votes.as_ref()?;
        let auto = self.cfg.cast_shadow.direction == CastDirection::Auto;
        let s = v.shares();
        Some(if self.voting {
            format!(
                "cast shadows: not decided ({} of {} frames with blobs seen), none peeled",
                v.frames,
                crate::castshadow::AUTO_FRAMES
            )
        } else {
            let found = v.decide().unwrap_or(CastDirection::None);
            format!(
                "cast shadows {} (share of dark blob edges: down {:.2}, up {:.2}, left {:.2}, right {:.2}){}",
                found.name(),
                s[0],
                s[1],
                s[2],
                s[3],
                if auto || found == CastDirection::None {
                    ""
                } else {
                    ", not peeled ([cast_shadow] direction = \"none\"; \"auto\" peels them)"
                }
            )
        })
    }

    /// Whether the soft-shadow stage runs now (with `enabled = "auto"`: while the scene is
    /// measured, then as decided).
    pub fn soft_shadows_on(&self) -> bool {
        self.soft_on
    }

    /// With `enabled = "auto"` or `false`, the measurement (final once decided; `None` with
    /// `true`).
    pub fn soft_shadow_vote(&self) -> Option<&SoftShadowVote> {
        self.soft_vote.as_ref()
    }

    /// With soft shadows `enabled = "auto"` or `false`, one line saying what the first frames of
    /// the scene showed ([`SoftShadowVote`]) and whether the stage runs; `None` with `true`.
    pub fn soft_shadow_summary(&self) -> Option<String> {
        let v = self.soft_vote.as_ref()?;
        let ss = &self.cfg.soft_shadow;
        let figures = format!(
            "share of the foreground that is soft shadow {:.3} over {} frames, on from {:.3}; beside the vehicles in {} blobs, side consistency {:.2}, length {:.2} of the vehicle",
            v.share(),
            v.frames,
            ss.auto_min_share,
            v.offset_blobs,
            v.side_consistency(),
            v.mean_offset_ratio(),
        );
        let auto = ss.enabled == SoftShadowMode::Auto;
        Some(if self.soft_voting {
            format!(
                "soft shadows: not decided ({figures}), {} meanwhile",
                if self.soft_on { "removed" } else { "kept" }
            )
        } else if auto {
            format!(
                "soft shadows {} ({figures})",
                if self.soft_on { "on" } else { "off" }
            )
        } else {
            let hint = if v.decide(ss.auto_min_share) == Some(true) {
                "; enabled = \"auto\" would turn them on"
            } else {
                ""
            };
            format!("soft shadows off ([soft_shadow] enabled = false; {figures}{hint})")
        })
    }

    /// The background model (after the last update), `None` before the first frame.
    pub fn background(&self) -> Option<&Background> {
        self.state.as_ref().map(|s| &s.bg)
    }

    /// The last raw differential image `|F - B|`, `None` before the first frame.
    pub fn difference(&self) -> Option<&DiffImage> {
        self.state.as_ref().map(|s| &s.diff)
    }

    /// The last smoothed differential image, `None` before the first frame.
    pub fn smoothed(&self) -> Option<&DiffImage> {
        self.state.as_ref().map(|s| &s.smoothed)
    }

    /// The last thresholded mask after illumination-change suppression and before cleaning, `None`
    /// before the first frame.
    pub fn raw_mask(&self) -> Option<&Mask> {
        self.state.as_ref().map(|s| &s.raw)
    }

    /// The final foreground mask of the last frame (the one the background update used, with the
    /// peeled cast shadows besides), `None` before the first frame.
    pub fn mask(&self) -> Option<&Mask> {
        self.state.as_ref().map(|s| &s.mask)
    }

    /// Starts a new background from `bg` (the median of held frames,
    /// [`BootstrapMode::Replay`](crate::background::BootstrapMode::Replay)), without a bootstrap:
    /// the next frame of its size is detected against it.
    pub(crate) fn start_from(&mut self, bg: Background) {
        let (w, h) = bg.size();
        self.state = Some(State {
            bg,
            diff: DiffImage::new(w, h),
            smoothed: DiffImage::new(w, h),
            raw: Mask::new(w, h),
            mask: Mask::new(w, h),
            peeled: Mask::new(w, h),
            soft: Mask::new(w, h),
            slow: Mask::new(w, h),
            bootstrap: None,
            frames: 1,
        });
    }

    /// The boxes (processed pixels) of the vehicles a tracker saw move in and now stand, for the
    /// background updates from the next frame on (`background.stopped_margin`,
    /// [`Background::update_protected`]); the detector alone has none.
    pub fn set_stopped(&mut self, boxes: impl IntoIterator<Item = BBox>) {
        self.stopped.clear();
        self.stopped.extend(boxes);
    }

    /// Forgets the background; the next frame starts a new one.
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// Detects the moving objects of `frame`, then updates the background with the final mask.
    pub fn detect(&mut self, frame: &RgbFrame) -> Result<DetectorOutput<'_>, FrameError> {
        let fresh = !matches!(&self.state, Some(s) if s.bg.size() == frame.size());
        if fresh {
            self.state = Some(State::new(frame, &self.cfg.background)?);
        }
        let Self {
            cfg,
            state,
            scratch,
            hysteresis,
            cast_shadow,
            cast_direction,
            side_votes,
            voting,
            shadow,
            soft,
            soft_on,
            soft_vote,
            soft_voting,
            segmenter,
            stopped,
        } = self;
        let Some(st) = state.as_mut() else {
            unreachable!("state was just set")
        };
        let (threshold, objects) = if fresh {
            // B = F: the difference is zero, nothing moves, the update is a no-op.
            st.diff.fill(0);
            st.smoothed.fill(0);
            st.raw.fill(0);
            st.mask.fill(0);
            st.peeled.fill(0);
            st.soft.fill(0);
            let t = match cfg.threshold.method {
                ThresholdMethod::Fixed => cfg.threshold.fixed_value,
                ThresholdMethod::Otsu => cfg.threshold.floor,
            };
            (t, Vec::new())
        } else {
            difference(frame, &st.bg, &mut st.diff)?;
            smooth_bounded(
                &st.diff,
                &mut st.smoothed,
                &cfg.filter,
                scratch,
                Some(MAX_DIFFERENCE),
            )?;
            let t = choose_threshold(&st.smoothed, &cfg.threshold);
            let low = cfg.threshold.hysteresis_low;
            if low > 0.0 && low < t {
                apply_hysteresis(&st.smoothed, t, low, &mut st.raw, hysteresis)?;
            } else {
                apply_threshold(&st.smoothed, t, &mut st.raw)?;
            }
            suppress_illumination_changes_with(
                frame,
                &st.bg,
                &st.smoothed,
                t,
                &mut st.raw,
                &cfg.shadow,
                shadow,
            )?;
            let soft_active = *soft_on;
            if soft_active || *soft_voting {
                // Measured with `enabled = false` too: the test itself runs.
                let test = SoftShadowConfig {
                    enabled: SoftShadowMode::On,
                    ..cfg.soft_shadow.clone()
                };
                remove_soft_shadows(frame, &st.bg, &mut st.raw, &mut st.soft, &test)?;
                keep_untextured_regions(frame, &st.bg, &mut st.raw, &mut st.soft, &test, soft)?;
                keep_split_blobs(
                    &mut st.raw,
                    &mut st.soft,
                    cfg.soft_shadow.min_split_part_px,
                    soft,
                )?;
                if let Some(vote) = soft_vote.as_mut().filter(|_| *soft_voting) {
                    if st.frames >= crate::softshadow::AUTO_FIRST_FRAME {
                        vote.add(&st.raw, &st.soft, soft)?;
                    }
                    let ss = &cfg.soft_shadow;
                    if let Some(on) = vote.decide(ss.auto_min_share) {
                        *soft_on = on && ss.enabled == SoftShadowMode::Auto;
                        *soft_voting = false;
                    }
                }
                if soft_active {
                    // After the vote, which measures the scene as the other guards leave it.
                    // While `"auto"` measures, nothing the foreground surrounds one pixel past
                    // a shadow's rim is taken (`measuring_ring_px`, see `softshadow`).
                    let ss = &cfg.soft_shadow;
                    let (ring, max) = if ss.enabled == SoftShadowMode::Auto && *soft_voting {
                        (ss.measuring_ring_px, ss.measuring_max_enclosure)
                    } else {
                        (ss.enclosure_ring_px, ss.max_enclosure)
                    };
                    keep_enclosed_regions(&mut st.raw, &mut st.soft, ring, max, soft)?;
                }
                if !soft_active {
                    // Measured only: the removed pixels go back into the mask.
                    for (m, r) in st.raw.as_raw_mut().iter_mut().zip(st.soft.as_raw_mut()) {
                        *m |= *r;
                        *r = 0;
                    }
                }
            } else {
                // Nothing removed (a decision against the stage leaves no stale pixels).
                st.soft.fill(0);
            }
            clean(&st.raw, &mut st.mask, &cfg.cleaning, scratch)?;
            if let Some(votes) = side_votes.as_mut().filter(|_| *voting) {
                votes.add(frame, &st.bg, &st.mask, &cfg.cast_shadow)?;
                if let Some(d) = votes.decide() {
                    if cfg.cast_shadow.direction == CastDirection::Auto {
                        *cast_direction = d;
                    }
                    *voting = false;
                }
            }
            if *cast_direction != CastDirection::None {
                let peel_cfg = CastShadowConfig {
                    direction: *cast_direction,
                    ..cfg.cast_shadow.clone()
                };
                peel_cast_shadows(
                    frame,
                    &st.bg,
                    &mut st.mask,
                    &mut st.peeled,
                    &peel_cfg,
                    cast_shadow,
                )?;
            }
            let objects = segmenter.segment(&st.mask, frame, &cfg.segmentation)?;
            let objects = merge_close_objects(objects, frame, cfg.segmentation.merge_gap_px)?;
            // The cleaned mask restricted to the kept objects: `labels != 0`.
            segmenter.restrict_mask(&mut st.mask);
            if cfg.cast_shadow.enabled() || soft_active {
                // The shadows stay at the rate on objects (see `castshadow`, `softshadow`): the
                // update's mask is the objects and the removed shadows (the reported mask stays).
                for (((u, &m), &p), &s) in st
                    .slow
                    .as_raw_mut()
                    .iter_mut()
                    .zip(st.mask.as_raw())
                    .zip(st.peeled.as_raw())
                    .zip(st.soft.as_raw())
                {
                    *u = m | p | s;
                }
                if soft_active {
                    hold_shadow_rims(&st.raw, &st.soft, &mut st.slow, soft)?;
                }
                st.bg
                    .update_protected(frame, &st.slow, &cfg.background, stopped.as_slice())?;
            } else {
                st.bg
                    .update_protected(frame, &st.mask, &cfg.background, stopped.as_slice())?;
            }
            st.bootstrap(frame, cfg.background.bootstrap_stride)?;
            (t, objects)
        };
        Ok(DetectorOutput {
            threshold,
            objects,
            mask: &st.mask,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grey(w: u32, h: u32, v: u8) -> RgbFrame {
        RgbFrame::from_raw(w, h, vec![v; (w * h * 3) as usize]).unwrap()
    }

    /// No smoothing, so thresholded blocks have exact edges; a fixed threshold of 40 and a majority
    /// vote of radius `cleaning_px`; the paper's first-frame background (no bootstrap), so that
    /// one update can be checked against the formula.
    fn exact_edges(cleaning_px: u32) -> DetectionConfig {
        DetectionConfig {
            background: BackgroundConfig {
                bootstrap_frames: 1,
                ..Default::default()
            },
            filter: FilterConfig {
                kind: crate::smooth::SmoothingFilter::None,
                ..Default::default()
            },
            threshold: ThresholdConfig {
                method: crate::threshold::ThresholdMethod::Fixed,
                fixed_value: 40.0,
                ..Default::default()
            },
            cleaning: CleaningConfig {
                method: crate::morphology::CleaningMethod::Majority,
                radius_px: cleaning_px,
            },
            ..Default::default()
        }
    }

    #[test]
    fn finds_a_square_on_a_flat_road_and_restarts_on_resize() {
        // A 5x5 majority vote.
        let mut d = Detector::new(exact_edges(2)).unwrap();
        let road = grey(40, 30, 100);
        let first = d.detect(&road).unwrap();
        assert!(first.objects.is_empty());
        assert!(first.mask.as_raw().iter().all(|&v| v == 0));
        let mut f = road.clone();
        // A saturated red 10x8 block at (12, 9): difference sqrt(155^2 + 100^2 + 100^2) = 209.8.
        for y in 9..17 {
            for x in 12..22 {
                f.put_pixel(x, y, [255, 0, 0]);
            }
        }
        let det = d.detect(&f).unwrap();
        assert_eq!(det.objects.len(), 1);
        let o = &det.objects[0];
        assert_eq!(
            o.bbox,
            crate::BBox {
                x: 12,
                y: 9,
                width: 10,
                height: 8
            }
        );
        // The 5x5 majority vote rounds the block's corners: 80 - 4 * 3 = 68 pixels.
        assert_eq!(o.area_px, 68);
        assert_eq!(det.threshold, 40.0);
        assert_eq!(det.mask.as_raw().iter().filter(|&&v| v == 1).count(), 68);
        // The road under the block moved at the slow rate only.
        let bg = d.background().unwrap();
        let i = 3 * (12 * 40 + 16);
        assert!((bg.as_raw()[i] - (100.0 + 155.0 * DEFAULT_A2)).abs() < 1e-3);
        assert_eq!(d.difference().unwrap().get(16, 12), 210);
        // A new size restarts the background: no objects.
        assert!(d.detect(&grey(20, 10, 50)).unwrap().objects.is_empty());
        assert_eq!(d.background().unwrap().size(), (20, 10));
    }

    #[test]
    fn a_peeled_cast_shadow_leaves_the_objects_but_stays_in_the_update() {
        let mut cfg = exact_edges(0);
        cfg.threshold.hysteresis_low = 0.0;
        cfg.cast_shadow.direction = crate::castshadow::CastDirection::Down;
        let mut d = Detector::new(cfg).unwrap();
        let road = grey(30, 30, 120);
        d.detect(&road).unwrap();
        let mut f = road.clone();
        // A white 10x8 vehicle at (10, 5) and its shadow (grey 15, 1/8 of the road) 4 rows deep
        // below it.
        for x in 10..20 {
            for y in 5..13 {
                f.put_pixel(x, y, [250, 250, 250]);
            }
            for y in 13..17 {
                f.put_pixel(x, y, [15, 15, 15]);
            }
        }
        let det = d.detect(&f).unwrap();
        assert_eq!(det.objects.len(), 1);
        let o = &det.objects[0];
        assert_eq!((o.bbox.y, o.bbox.height, o.area_px), (5, 8, 80));
        assert_eq!(det.mask.get(15, 14), 0);
        // Under the shadow the background moved at the rate on objects, off it at the fast rate.
        let bg = d.background().unwrap().as_raw();
        let at = |x: usize, y: usize| bg[3 * (y * 30 + x)];
        assert!((at(15, 14) - (120.0 - 105.0 * DEFAULT_A2)).abs() < 1e-3);
        assert!((at(15, 25) - 120.0).abs() < 1e-3);
    }

    /// A vehicle parked in the first frame drives off in the second: with the paper's copy of the
    /// first frame its place stays a ghost object at the slow rate; with the median bootstrap the
    /// ghost is gone once the median is taken (5 samples, 4 of them road) and never returns.
    #[test]
    fn the_median_bootstrap_removes_the_ghost_of_a_vehicle_in_the_first_frame() {
        let road = grey(40, 30, 100);
        let mut first = road.clone();
        for y in 9..17 {
            for x in 12..22 {
                first.put_pixel(x, y, [255, 0, 0]);
            }
        }
        let ghosts = |bootstrap_frames: u32| -> Vec<usize> {
            let mut cfg = exact_edges(2);
            cfg.background.bootstrap_frames = bootstrap_frames;
            let mut d = Detector::new(cfg).unwrap();
            assert!(d.detect(&first).unwrap().objects.is_empty());
            (0..40)
                .map(|_| d.detect(&road).unwrap().objects.len())
                .collect()
        };
        let paper = ghosts(1);
        assert!(paper.iter().all(|&n| n == 1), "{paper:?}");
        let median = ghosts(5);
        // Frames 2 to 5 are detected against the first frame; the median of all 5 samples (the
        // bootstrap's last, taken with frame 5) is road.
        assert_eq!(median[..4], [1, 1, 1, 1], "{median:?}");
        assert!(median[4..].iter().all(|&n| n == 0), "{median:?}");
    }

    #[test]
    fn bootstrap_settings_are_checked_naming_the_key() {
        let mut cfg = DetectionConfig::default();
        cfg.background.bootstrap_frames = 0;
        let e = Detector::new(cfg.clone()).unwrap_err().to_string();
        assert!(e.contains("background.bootstrap_frames"), "{e}");
        cfg.background.bootstrap_frames = 31;
        cfg.background.bootstrap_stride = 0;
        let e = Detector::new(cfg).unwrap_err().to_string();
        assert!(e.contains("background.bootstrap_stride"), "{e}");
    }

    /// Frames of `w x h` with a noisy road and blocks of several colours that move, from an LCG.
    fn moving_blocks(w: u32, h: u32, frames: u32) -> Vec<RgbFrame> {
        let mut seed = 99u32;
        let mut next = move || {
            seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            seed >> 16
        };
        (0..frames)
            .map(|t| {
                let mut f = RgbFrame::new(w, h);
                for v in f.as_raw_mut() {
                    *v = 90 + (next() % 12) as u8;
                }
                for k in 0..6u32 {
                    let (bx, by) = (
                        (17 + 53 * k + 9 * t) % (w - 30),
                        (11 + 37 * k + 3 * t) % (h - 20),
                    );
                    let c = [(40 * k) as u8, 200, (255 - 30 * k) as u8];
                    for y in by..by + 12 + k {
                        for x in bx..bx + 20 + 2 * k {
                            // A hole in some blocks, so that hole filling runs.
                            if k % 2 == 0 || (x - bx) % 7 != 3 || (y - by) % 5 != 2 {
                                f.put_pixel(x, y, c);
                            }
                        }
                    }
                }
                f
            })
            .collect()
    }

    #[test]
    fn one_and_two_threads_give_identical_results() {
        // 640x240 is split into row bands by every banded stage.
        let frames = moving_blocks(640, 240, 8);
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let mut d = Detector::new(DetectionConfig::default()).unwrap();
                let mut out = Vec::new();
                for f in &frames {
                    let det = d.detect(f).unwrap();
                    out.push((det.mask.clone(), det.objects.clone()));
                }
                let bg: Vec<u32> = d
                    .background()
                    .unwrap()
                    .as_raw()
                    .iter()
                    .map(|v| v.to_bits())
                    .collect();
                (
                    out,
                    bg,
                    d.smoothed().unwrap().clone(),
                    d.raw_mask().unwrap().clone(),
                )
            })
        };
        let (one, two) = (run(1), run(2));
        assert!(
            one.0.iter().map(|(_, o)| o.len()).sum::<usize>() >= 8,
            "objects found"
        );
        assert_eq!(one.0.len(), two.0.len());
        for ((m1, o1), (m2, o2)) in one.0.iter().zip(&two.0) {
            assert_eq!(m1, m2);
            assert_eq!(o1, o2);
        }
        assert_eq!(one.1, two.1);
        assert_eq!(one.2, two.2);
        assert_eq!(one.3, two.3);
    }

    const DEFAULT_A2: f32 = crate::background::DEFAULT_RATE_ON_OBJECTS;

    #[test]
    fn config_round_trips_and_rejects_unknown_fields() {
        let cfg = DetectionConfig::default();
        let json = serde_json::to_string(&cfg).unwrap();
        assert_eq!(serde_json::from_str::<DetectionConfig>(&json).unwrap(), cfg);
        assert!(serde_json::from_str::<DetectionConfig>(r#"{"bogus": 1}"#).is_err());
        let partial: DetectionConfig =
            serde_json::from_str(r#"{"filter": {"kind": "median"}}"#).unwrap();
        assert_eq!(partial.filter.kind, crate::smooth::SmoothingFilter::Median);
        assert_eq!(
            partial.filter.radius_px,
            crate::smooth::DEFAULT_SMOOTHING_RADIUS_PX
        );
        let bad = DetectionConfig {
            segmentation: SegmentConfig {
                min_area_px: 0,
                ..Default::default()
            },
            ..Default::default()
        };
        assert!(Detector::new(bad).is_err());
    }
}
