//! The six steps of the paper per frame, composed: detection (steps 2, 3, 4 and 6), dissimilarity by
//! the genetic algorithm against the previous object level (step 4), matching (step 5), tracks and
//! counting lines.
//!
//! [`Pipeline`] owns every buffer and all state; [`Pipeline::process`] takes one frame and returns a
//! [`FrameReport`]. Nothing here reads files, prints or looks at the clock.
//!
//! Internally a frame goes through two stages: **detection** ([`Pipeline::detect`]: optional
//! reduction to the processing scale, then steps 2, 3, 4-segmentation and the background update of
//! step 6) and **association** ([`Pipeline::associate`]: GA dissimilarities, matching, tracks and
//! counting lines). Detection of frame `t + 1` depends only on the background, which detection of
//! frame `t` updated, not on the association of frame `t`; so [`Pipeline::process_overlapped`] runs
//! the two stages of consecutive frames on two threads, with outputs identical to [`Pipeline::process`].
//!
//! **Processing scale** ([`InputConfig`]): frames much wider than the paper's (about 320-480 pixels)
//! are box-averaged by an integer factor `f` first ([`crate::resample`]), every stage runs at the
//! reduced size (so every pixel-valued parameter of detection, GA and tracking is in *processed*
//! pixels), and every output geometry is mapped back to *input* pixels: boxes and areas are scaled
//! by `f` and `f * f`, points `p` (centroids, counter reference points) go to `f * p + (f - 1) / 2`
//! (the centre of the block), displacements, shifts and path lengths are scaled by `f`. Counting
//! lines and their hysteresis are in input pixels. With `f = 1` (any frame up to 719 pixels wide
//! under the default) nothing is resampled or mapped.

use crate::background::BackgroundConfig;
use crate::castshadow::CastShadowConfig;
use crate::config::{ConfigError, check_range};
use crate::count::{CountTotal, Counter, CountingConfig, ReferencePoint, TrackObservation};
use crate::detect::{DetectionConfig, Detector};
use crate::dissimilarity::{DissimilarityConfig, PairProblem};
use crate::frame::{DiffImage, FrameError, FrameMeta, Mask, RgbFrame, check_size};
use crate::ga::{GaConfig, GaWorkspace};
use crate::illumination::IlluminationConfig;
use crate::matching::{CostMatrix, Matcher, MatchingConfig};
use crate::morphology::CleaningConfig;
use crate::object::{BBox, DetectedObject};
use crate::report::{FrameReport, MatchRecord, ObjectRecord, TrackSummary, Transform};
use crate::resample::{MAX_FACTOR, downscale_box, downscaled_size};
use crate::segment::SegmentConfig;
use crate::smooth::FilterConfig;
use crate::threshold::ThresholdConfig;
use crate::track::{Tracker, TrackerConfig, TrackerUpdate};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use thiserror::Error;

/// Default processing scale: [`ProcessingScale::Auto`] (roadwatch choice: the pipeline's pixel
/// defaults are calibrated for frames about 320-480 pixels wide, like the paper's; see
/// [`DEFAULT_AUTO_TARGET_WIDTH_PX`]).
pub const DEFAULT_SCALE: ProcessingScale = ProcessingScale::Auto;

/// Processed width [`ProcessingScale::Auto`] aims at, pixels (roadwatch choice: the top of the
/// 320-480 range the defaults were tuned on; 1920 -> factor 4, 480 px; 1280 -> 3, 426 px;
/// 640 -> 1).
pub const DEFAULT_AUTO_TARGET_WIDTH_PX: u32 = 480;

/// By how much frames are reduced before processing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "ScaleRepr", into = "ScaleRepr")]
pub enum ProcessingScale {
    /// `f = clamp(round(width / 480), 1, 8)`: the integer factor that brings the width nearest
    /// [`DEFAULT_AUTO_TARGET_WIDTH_PX`] (1 up to 719 pixels, so 320x240 is processed as is).
    /// Written `"auto"` in config files.
    #[default]
    Auto,
    /// This factor, 1..=8 (1 = process at the input size). Written as an integer.
    Factor(u32),
}

/// Config-file form of [`ProcessingScale`]: `"auto"` or an integer.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum ScaleRepr {
    Name(String),
    Factor(u32),
}

impl TryFrom<ScaleRepr> for ProcessingScale {
    type Error = String;
    fn try_from(r: ScaleRepr) -> Result<Self, String> {
        match r {
            ScaleRepr::Name(s) if s == "auto" => Ok(Self::Auto),
            ScaleRepr::Name(s) => Err(format!(
                "unknown scale {s:?}: expected \"auto\" or a factor 1..=8"
            )),
            ScaleRepr::Factor(f) => Ok(Self::Factor(f)),
        }
    }
}

impl From<ProcessingScale> for ScaleRepr {
    fn from(s: ProcessingScale) -> Self {
        match s {
            ProcessingScale::Auto => ScaleRepr::Name("auto".into()),
            ProcessingScale::Factor(f) => ScaleRepr::Factor(f),
        }
    }
}

impl ProcessingScale {
    /// The factor used for frames `width` pixels wide.
    pub fn factor_for(&self, width: u32) -> u32 {
        match *self {
            Self::Auto => {
                let t = DEFAULT_AUTO_TARGET_WIDTH_PX;
                ((width + t / 2) / t).clamp(1, MAX_FACTOR)
            }
            Self::Factor(f) => f.clamp(1, MAX_FACTOR),
        }
    }
}

/// How input frames are prepared before the stages run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InputConfig {
    /// Processing scale: `"auto"` or an integer factor 1..=8 (module documentation).
    pub scale: ProcessingScale,
}

impl Default for InputConfig {
    fn default() -> Self {
        Self {
            scale: DEFAULT_SCALE,
        }
    }
}

impl InputConfig {
    /// Checks the factor's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let ProcessingScale::Factor(f) = self.scale {
            check_range("input.scale", f, 1, MAX_FACTOR)?;
        }
        Ok(())
    }
}

/// Every parameter of the pipeline, one section per stage. Each section's defaults are documented
/// where the section is defined; the TOML config file maps onto this struct section by section.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    /// Processing scale of the input frames.
    pub input: InputConfig,
    /// Step 6: the selective running-average background.
    pub background: BackgroundConfig,
    /// Step 3: smoothing of the difference image.
    pub filter: FilterConfig,
    /// Step 3: threshold of the smoothed difference image.
    pub threshold: ThresholdConfig,
    /// Step 3 (roadwatch addition): suppression of illumination changes (moving tree shadows,
    /// shadow fringes) among the pixels the hysteresis grows, by a texture test.
    pub shadow: IlluminationConfig,
    /// Step 3: cleaning of the binary mask.
    pub cleaning: CleaningConfig,
    /// Step 3 (roadwatch addition): peeling of cast shadows from the cleaned mask.
    pub cast_shadow: CastShadowConfig,
    /// Step 4: connected components and minimum area.
    pub segmentation: SegmentConfig,
    /// Step 4: the dissimilarity coefficient (eq. 3 under eq. 4).
    pub dissimilarity: DissimilarityConfig,
    /// Step 4: the genetic algorithm that finds the transform of eq. 4.
    pub ga: GaConfig,
    /// Step 5: pairing of current and previous objects.
    pub matching: MatchingConfig,
    /// Tracks across frames (roadwatch addition over the paper's two levels).
    pub tracking: TrackerConfig,
    /// Counting lines (in input pixels).
    pub counting: CountingConfig,
}

impl PipelineConfig {
    /// Checks every section.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.input.validate()?;
        self.detection().validate()?;
        self.dissimilarity.validate()?;
        self.ga.validate()?;
        self.matching.validate()?;
        self.tracking.validate()?;
        self.counting.validate()?;
        Ok(())
    }

    /// The detection sections (steps 2, 3, 4-segmentation and 6) as one config.
    pub fn detection(&self) -> DetectionConfig {
        DetectionConfig {
            background: self.background.clone(),
            filter: self.filter.clone(),
            threshold: self.threshold.clone(),
            shadow: self.shadow.clone(),
            cleaning: self.cleaning.clone(),
            cast_shadow: self.cast_shadow.clone(),
            segmentation: self.segmentation.clone(),
        }
    }
}

/// A frame could not be processed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PipelineError {
    /// The frame buffer is unusable.
    #[error(transparent)]
    Frame(#[from] FrameError),
    /// The counting lines do not fit the frame.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// Score of one (current object, previous-level track) pair.
#[derive(Debug, Clone, Copy)]
struct PairScore {
    dissimilarity: f32,
    transform: Transform,
    evaluations: u32,
}

/// Running totals of the work done, for summaries and benchmarks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct PipelineStats {
    /// Frames processed.
    pub frames: u64,
    /// Objects detected over all frames.
    pub objects: u64,
    /// Object pairs scored by the genetic algorithm.
    pub pairs_scored: u64,
    /// Objective evaluations made by the genetic algorithm.
    pub ga_evaluations: u64,
    /// Matches made.
    pub matches: u64,
}

/// The detection stage's result for one frame, ready for [`Pipeline::associate`]: objects in
/// processed pixels, with the scale needed to map them back.
#[derive(Debug)]
pub struct Detected {
    meta: FrameMeta,
    threshold: f32,
    objects: Vec<DetectedObject>,
    scale: u32,
}

impl Detected {
    /// The frame's index and time.
    pub fn meta(&self) -> FrameMeta {
        self.meta
    }

    /// The threshold applied to the smoothed difference.
    pub fn threshold(&self) -> f32 {
        self.threshold
    }

    /// The objects found, in processed pixels.
    pub fn objects(&self) -> &[DetectedObject] {
        &self.objects
    }

    /// The processing scale factor the frame was reduced by (1 = not reduced).
    pub fn scale(&self) -> u32 {
        self.scale
    }
}

/// Detection stage: resampling, then the detector.
struct Front {
    input: InputConfig,
    counting: CountingConfig,
    detector: Detector,
    /// The reduced frame, when the factor is above 1.
    reduced: Option<RgbFrame>,
    scale: u32,
    checked_size: Option<(u32, u32)>,
}

impl Front {
    fn detect(&mut self, meta: FrameMeta, frame: &RgbFrame) -> Result<Detected, PipelineError> {
        if self.checked_size != Some(frame.size()) {
            self.counting
                .validate_in_frame(frame.width(), frame.height())?;
            let f = self.input.scale.factor_for(frame.width());
            let (w, h) = downscaled_size(frame.width(), frame.height(), f);
            if f > 1 {
                check_size(w, h)?;
                self.reduced = Some(RgbFrame::new(w, h));
            } else {
                self.reduced = None;
            }
            self.scale = f;
            self.checked_size = Some(frame.size());
        }
        let image = match self.reduced.as_mut() {
            Some(buf) => {
                downscale_box(frame, self.scale, buf)?;
                &*buf
            }
            None => frame,
        };
        let d = self.detector.detect(image)?;
        Ok(Detected {
            meta,
            threshold: d.threshold,
            objects: d.objects,
            scale: self.scale,
        })
    }
}

/// Per-thread buffers of the GA: the workspace and one prepared pair.
struct PairScratch {
    workspace: GaWorkspace,
    problem: PairProblem,
}

thread_local! {
    static PAIR_SCRATCH: RefCell<PairScratch> = RefCell::new(PairScratch {
        workspace: GaWorkspace::new(),
        problem: PairProblem::empty(),
    });
}

/// Association stage: GA, matching, tracks, counting; all buffers kept between frames.
struct Back {
    dissimilarity: DissimilarityConfig,
    ga: GaConfig,
    matching: MatchingConfig,
    /// `matching` without the dissimilarity limit (costs past it are never set).
    unlimited: MatchingConfig,
    gate: f32,
    reference: ReferencePoint,
    tracker: Tracker,
    counter: Counter,
    stats: PipelineStats,
    matcher: Matcher,
    costs: CostMatrix,
    candidates: Vec<(usize, usize)>,
    scores: Vec<PairScore>,
    distances: Vec<f32>,
    pairs: Vec<(usize, usize)>,
    row_used: Vec<bool>,
    col_used: Vec<bool>,
    near: Vec<(f32, usize)>,
    assignment: Vec<Option<usize>>,
    pair_score: Vec<Option<(PairScore, (f32, f32))>>,
    update: TrackerUpdate,
    observations: Vec<TrackObservation>,
    ended_ids: Vec<u64>,
}

/// Maps processed-pixel geometry back to input pixels (module documentation).
#[derive(Debug, Clone, Copy)]
struct Unscale(u32);

impl Unscale {
    fn point(self, p: (f32, f32)) -> (f32, f32) {
        if self.0 == 1 {
            return p;
        }
        let f = self.0 as f32;
        let c = (f - 1.0) * 0.5;
        (p.0 * f + c, p.1 * f + c)
    }

    fn length(self, v: f32) -> f32 {
        v * self.0 as f32
    }

    fn area(self, a: u32) -> u32 {
        a.saturating_mul(self.0 * self.0)
    }

    fn bbox(self, b: BBox) -> BBox {
        let f = self.0;
        BBox {
            x: b.x * f,
            y: b.y * f,
            width: b.width * f,
            height: b.height * f,
        }
    }

    fn summary(self, mut t: TrackSummary) -> TrackSummary {
        if self.0 > 1 {
            t.path_length_px = self.length(t.path_length_px);
            t.mean_area_px *= (self.0 * self.0) as f32;
        }
        t
    }
}

impl Back {
    fn associate(&mut self, detected: Detected) -> FrameReport {
        let Detected {
            meta,
            threshold,
            objects,
            scale,
        } = detected;
        let unscale = Unscale(scale);
        let Self {
            dissimilarity: dcfg,
            ga: gcfg,
            matching: mcfg,
            unlimited,
            gate,
            reference,
            tracker,
            counter,
            stats,
            matcher,
            costs,
            candidates,
            scores,
            distances,
            pairs,
            row_used,
            col_used,
            near,
            assignment,
            pair_score,
            update,
            observations,
            ended_ids,
        } = self;

        // Step 4: dissimilarity of every plausible (current, previous-level) pair, by the GA.
        let previous = tracker.previous_level();
        let cols = previous.len();
        let rows = objects.len();
        candidates.clear();
        for (r, o) in objects.iter().enumerate() {
            for c in 0..cols {
                if tracker.is_plausible(c, o, meta.index) {
                    candidates.push((r, c));
                }
            }
        }
        candidates
            .par_iter()
            .map(|&(r, c)| {
                PAIR_SCRATCH.with_borrow_mut(|s| {
                    s.problem.prepare(&objects[r], &previous[c].last, dcfg);
                    let mut rng = ChaCha8Rng::seed_from_u64(pair_seed(gcfg.seed, meta.index, r, c));
                    let sol = s.workspace.optimise(&s.problem, gcfg, &mut rng);
                    PairScore {
                        dissimilarity: sol.dissimilarity,
                        transform: sol.transform,
                        evaluations: sol.evaluations,
                    }
                })
            })
            .collect_into_vec(scores);
        // Pairing cost: the paper's dissimilarity, pairs past its threshold rejected, plus the
        // (roadwatch) motion term; then the recovery pass by position alone.
        distances.clear();
        distances.extend(candidates.iter().map(|&(r, c)| {
            let p = tracker.predicted_centroid(c, meta.index);
            let o = objects[r].centroid;
            ((o.0 - p.0).powi(2) + (o.1 - p.1).powi(2)).sqrt()
        }));
        costs.reset(rows, cols);
        for (k, &(r, c)) in candidates.iter().enumerate() {
            let d = scores[k].dissimilarity;
            if d <= mcfg.max_dissimilarity {
                costs.set(r, c, d + mcfg.position_weight * distances[k] / *gate);
            }
        }
        matcher.assign_into(costs, unlimited, pairs);
        if mcfg.recovery_radius_px > 0.0 {
            row_used.clear();
            row_used.resize(rows, false);
            col_used.clear();
            col_used.resize(cols, false);
            for &(r, c) in pairs.iter() {
                row_used[r] = true;
                col_used[c] = true;
            }
            near.clear();
            near.extend(
                (0..candidates.len())
                    .filter(|&k| distances[k] <= mcfg.recovery_radius_px)
                    .map(|k| (distances[k], k)),
            );
            near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for &(_, k) in near.iter() {
                let (r, c) = candidates[k];
                if !row_used[r] && !col_used[c] {
                    row_used[r] = true;
                    col_used[c] = true;
                    pairs.push((r, c));
                }
            }
        }
        assignment.clear();
        assignment.resize(rows, None);
        pair_score.clear();
        pair_score.resize(rows, None);
        for &(r, c) in pairs.iter() {
            assignment[r] = Some(c);
            // Candidates were generated in (row, column) order.
            let k = candidates.binary_search(&(r, c)).ok();
            pair_score[r] = k.map(|k| (scores[k], previous[c].last.centroid));
        }
        stats.frames += 1;
        stats.objects += rows as u64;
        stats.pairs_scored += candidates.len() as u64;
        stats.ga_evaluations += scores.iter().map(|s| s.evaluations as u64).sum::<u64>();
        stats.matches += pairs.len() as u64;

        let mut records: Vec<ObjectRecord> = objects
            .iter()
            .map(|o| ObjectRecord {
                index: o.index,
                track_id: 0,
                bbox: unscale.bbox(o.bbox),
                centroid: unscale.point(o.centroid),
                area_px: unscale.area(o.area_px),
                mean_rgb: o.mean_rgb,
            })
            .collect();

        // Tracks: the current level becomes the previous level of the next frame.
        tracker.update_into(meta, objects, assignment, update);
        tracker.observations(update, *reference, observations);
        if scale > 1 {
            for o in observations.iter_mut() {
                o.point = unscale.point(o.point);
            }
        }
        let mut matches = Vec::with_capacity(pairs.len());
        for (i, rec) in records.iter_mut().enumerate() {
            rec.track_id = update.track_ids[i];
            if let (Some((prev_frame, prev_index)), Some((score, prev_centroid))) =
                (update.matched_previous[i], pair_score[i])
            {
                let prev = unscale.point(prev_centroid);
                let mut transform = score.transform;
                transform.dx = unscale.length(transform.dx);
                transform.dy = unscale.length(transform.dy);
                matches.push(MatchRecord {
                    object_index: rec.index,
                    previous_frame: prev_frame,
                    previous_index: prev_index,
                    track_id: rec.track_id,
                    dissimilarity: score.dissimilarity,
                    transform,
                    displacement: (rec.centroid.0 - prev.0, rec.centroid.1 - prev.1),
                });
            }
        }
        ended_ids.clear();
        ended_ids.extend(update.ended_ids());
        let crossings = counter.update(meta, observations, ended_ids);
        let ended_tracks = std::mem::take(&mut update.ended)
            .into_iter()
            .map(|t| unscale.summary(t))
            .collect();
        FrameReport {
            meta,
            threshold,
            objects: records,
            matches,
            crossings,
            ended_tracks,
        }
    }
}

/// The whole per-frame pipeline with its state.
pub struct Pipeline {
    config: PipelineConfig,
    front: Front,
    back: Back,
}

/// Seed of the generator for one pair: mixes the run seed, the frame and both indices (splitmix64),
/// so pairs can be scored in any order or in parallel with the same result.
fn pair_seed(seed: u64, frame: u64, row: usize, col: usize) -> u64 {
    let mut z = seed ^ frame.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z ^= (row as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9)
        ^ (col as u64).wrapping_mul(0x94D0_49BB_1331_11EB);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Pipeline {
    /// Validates the config, then builds the stages.
    pub fn new(config: PipelineConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let detector = Detector::new(config.detection())?;
        let tracker = Tracker::new(config.tracking.clone())?;
        let counter = Counter::new(config.counting.clone())?;
        let front = Front {
            input: config.input.clone(),
            counting: config.counting.clone(),
            detector,
            reduced: None,
            scale: 1,
            checked_size: None,
        };
        let back = Back {
            dissimilarity: config.dissimilarity.clone(),
            ga: config.ga.clone(),
            matching: config.matching.clone(),
            unlimited: MatchingConfig {
                max_dissimilarity: f32::MAX,
                ..config.matching.clone()
            },
            gate: config.tracking.max_displacement_px.max(1.0),
            reference: config.counting.reference_point,
            tracker,
            counter,
            stats: PipelineStats::default(),
            matcher: Matcher::new(),
            costs: CostMatrix::new(0, 0),
            candidates: Vec::new(),
            scores: Vec::new(),
            distances: Vec::new(),
            pairs: Vec::new(),
            row_used: Vec::new(),
            col_used: Vec::new(),
            near: Vec::new(),
            assignment: Vec::new(),
            pair_score: Vec::new(),
            update: TrackerUpdate::default(),
            observations: Vec::new(),
            ended_ids: Vec::new(),
        };
        Ok(Self {
            config,
            front,
            back,
        })
    }

    /// The config in force.
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// The detection stages, for rendering their background, difference and mask (at the
    /// processed size, see [`scale`](Self::scale)).
    pub fn detector(&self) -> &Detector {
        &self.front.detector
    }

    /// The processing scale factor of the last frame detected (1 before the first frame).
    pub fn scale(&self) -> u32 {
        self.front.scale
    }

    /// Counts so far per line, lane and direction.
    pub fn totals(&self) -> Vec<CountTotal> {
        self.back.counter.totals()
    }

    /// Work done so far.
    pub fn stats(&self) -> PipelineStats {
        self.back.stats
    }

    /// Runs the six steps on one frame: [`detect`](Self::detect) then
    /// [`associate`](Self::associate).
    pub fn process(
        &mut self,
        meta: FrameMeta,
        frame: &RgbFrame,
    ) -> Result<FrameReport, PipelineError> {
        let detected = self.detect(meta, frame)?;
        Ok(self.associate(detected))
    }

    /// The detection stage of one frame: checks the counting lines against a new frame size,
    /// reduces the frame to the processing scale, detects the objects and updates the background.
    ///
    /// Every detected frame should then go through [`associate`](Self::associate), in frame order;
    /// detection may run ahead of association by one frame (that is what
    /// [`process_overlapped`](Self::process_overlapped) does).
    ///
    /// # Errors
    /// [`PipelineError::Config`] if the counting lines do not fit a new frame size;
    /// [`PipelineError::Frame`] for an unusable frame buffer or one smaller than the scale factor.
    pub fn detect(&mut self, meta: FrameMeta, frame: &RgbFrame) -> Result<Detected, PipelineError> {
        self.front.detect(meta, frame)
    }

    /// The association stage of one detected frame: GA dissimilarities, matching, tracks and
    /// counting lines; the report is in input pixels.
    pub fn associate(&mut self, detected: Detected) -> FrameReport {
        self.back.associate(detected)
    }

    /// Detects `frame` while associating `pending` (the detection of the previous frame, if any)
    /// on another rayon task ([`rayon::join`]; on a one-thread pool they run one after the other).
    ///
    /// Returns the report of `pending` and the detection of `frame`, to pass as `pending` with
    /// the next frame (and finally to [`associate`](Self::associate)). The reports are identical
    /// to those of [`process`](Self::process) on the same frames.
    pub fn process_overlapped(
        &mut self,
        pending: Option<Detected>,
        meta: FrameMeta,
        frame: &RgbFrame,
    ) -> (Option<FrameReport>, Result<Detected, PipelineError>) {
        let Self { front, back, .. } = self;
        let (detected, report) = match pending {
            Some(p) => {
                let (d, r) = rayon::join(|| front.detect(meta, frame), || back.associate(p));
                (d, Some(r))
            }
            None => (front.detect(meta, frame), None),
        };
        (report, detected)
    }

    /// Ends every open track at the end of the stream and returns their summaries.
    pub fn finish(&mut self) -> Vec<TrackSummary> {
        let back = &mut self.back;
        let unscale = Unscale(self.front.scale);
        let ended: Vec<TrackSummary> = back
            .tracker
            .finish()
            .into_iter()
            .map(|t| unscale.summary(t))
            .collect();
        let ids: Vec<u64> = ended.iter().map(|t| t.id).collect();
        back.counter.update(FrameMeta::default(), &[], &ids);
        ended
    }

    /// The current background as an RGB image (processed size).
    pub fn background_rgb(&self) -> Option<RgbFrame> {
        self.front.detector.background().map(|b| b.to_rgb())
    }

    /// The final foreground mask of the last frame detected (processed size).
    pub fn mask(&self) -> Option<&Mask> {
        self.front.detector.mask()
    }

    /// The difference image of the last frame detected (processed size).
    pub fn difference(&self) -> Option<&DiffImage> {
        self.front.detector.difference()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::count::CountingLine;
    use crate::resample::upscale_rgb_nearest;

    const W: u32 = 320;
    const H: u32 = 240;
    const LINE_Y: f32 = 120.25;

    /// A textured road with two textured vehicles driving down two lanes (speeds 4 and 3 px per
    /// frame) across a horizontal line at `LINE_Y`; frame 0 is empty (the initial background).
    fn frame(i: u32) -> RgbFrame {
        let mut f = RgbFrame::new(W, H);
        for y in 0..H {
            for x in 0..W {
                let n = (x * 7 + y * 13) % 17;
                f.put_pixel(x, y, [90 + n as u8, 100 + (n as u8 / 2), 95]);
            }
        }
        let vehicles = [
            (60u32, 4i32, 3u32, [200u8, 40, 40]),
            (200, 3, 12, [30, 60, 210]),
        ];
        for (x0, speed, start, colour) in vehicles {
            if i < start {
                continue;
            }
            let top = 8 + speed * (i - start) as i32;
            for dy in 0..16i32 {
                for dx in 0..26u32 {
                    let y = top + dy;
                    if !(0..H as i32).contains(&y) {
                        continue;
                    }
                    let t = ((dx * 5 + dy as u32 * 3) % 9) as u8 * 6;
                    let c = [
                        colour[0].saturating_add(t),
                        colour[1].saturating_add(t),
                        colour[2],
                    ];
                    f.put_pixel(x0 + dx, y as u32, c);
                }
            }
        }
        f
    }

    fn config(scale: u32) -> PipelineConfig {
        let s = scale as f32;
        let c = (s - 1.0) * 0.5;
        let mut cfg = PipelineConfig {
            input: InputConfig {
                scale: ProcessingScale::Factor(scale),
            },
            ..PipelineConfig::default()
        };
        cfg.counting.lines = vec![CountingLine {
            name: "line".into(),
            start: [0.0 * s + c, LINE_Y * s + c],
            end: [(W - 1) as f32 * s + c, LINE_Y * s + c],
            lanes: vec![0.5],
            directions: crate::count::default_directions(),
        }];
        cfg.counting.hysteresis_px *= s;
        cfg
    }

    fn run_sequential(
        cfg: PipelineConfig,
        scale: u32,
        frames: u32,
    ) -> (Vec<FrameReport>, Pipeline) {
        let mut p = Pipeline::new(cfg).unwrap();
        let mut big = RgbFrame::new(W * scale, H * scale);
        let reports = (0..frames)
            .map(|i| {
                let meta = FrameMeta {
                    index: i as u64,
                    pts_seconds: i as f64 / 30.0,
                };
                let f = frame(i);
                if scale > 1 {
                    upscale_rgb_nearest(&f, scale, &mut big).unwrap();
                    p.process(meta, &big).unwrap()
                } else {
                    p.process(meta, &f).unwrap()
                }
            })
            .collect();
        (reports, p)
    }

    #[test]
    fn upscaled_scene_at_scale_3_gives_the_same_counts_in_input_pixels() {
        let (small, mut ps) = run_sequential(config(1), 1, 70);
        let (big, mut pb) = run_sequential(config(3), 3, 70);
        assert_eq!(pb.scale(), 3);
        assert_eq!(ps.scale(), 1);
        let totals = ps.totals();
        // Both vehicles cross the line downwards, one in each lane.
        assert_eq!(totals.iter().map(|t| t.count).sum::<u64>(), 2, "{totals:?}");
        assert_eq!(pb.totals(), totals);
        assert_eq!(pb.stats(), ps.stats());
        for (a, b) in small.iter().zip(&big) {
            assert_eq!(a.crossings, b.crossings);
            assert_eq!(a.objects.len(), b.objects.len());
            for (o, q) in a.objects.iter().zip(&b.objects) {
                assert_eq!(q.bbox.x, 3 * o.bbox.x);
                assert_eq!(q.bbox.width, 3 * o.bbox.width);
                assert_eq!(
                    q.centroid,
                    (3.0 * o.centroid.0 + 1.0, 3.0 * o.centroid.1 + 1.0)
                );
                assert_eq!(q.area_px, 9 * o.area_px);
                assert_eq!(q.track_id, o.track_id);
            }
            for (m, n) in a.matches.iter().zip(&b.matches) {
                assert!((n.displacement.0 - 3.0 * m.displacement.0).abs() < 1e-3);
                assert!((n.displacement.1 - 3.0 * m.displacement.1).abs() < 1e-3);
                assert_eq!(n.dissimilarity, m.dissimilarity);
            }
        }
        let (es, eb) = (ps.finish(), pb.finish());
        assert_eq!(es.len(), eb.len());
        for (s, b) in es.iter().zip(&eb) {
            assert_eq!(b.path_length_px, 3.0 * s.path_length_px);
        }
    }

    #[test]
    fn overlapped_processing_equals_sequential() {
        let (sequential, ps) = run_sequential(config(1), 1, 60);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let (overlapped, po) = pool.install(|| {
            let mut p = Pipeline::new(config(1)).unwrap();
            let mut reports = Vec::new();
            let mut pending = None;
            for i in 0..60 {
                let meta = FrameMeta {
                    index: i as u64,
                    pts_seconds: i as f64 / 30.0,
                };
                let (report, detected) = p.process_overlapped(pending.take(), meta, &frame(i));
                reports.extend(report);
                pending = Some(detected.unwrap());
            }
            if let Some(d) = pending {
                reports.push(p.associate(d));
            }
            (reports, p)
        });
        assert!(sequential.iter().any(|r| !r.matches.is_empty()));
        assert_eq!(overlapped, sequential);
        assert_eq!(po.totals(), ps.totals());
        assert_eq!(po.stats(), ps.stats());
    }

    #[test]
    fn auto_scale_rule_and_config_forms() {
        let auto = ProcessingScale::Auto;
        for (w, f) in [
            (320, 1),
            (480, 1),
            (719, 1),
            (720, 2),
            (1280, 3),
            (1920, 4),
            (3840, 8),
            (9999, 8),
        ] {
            assert_eq!(auto.factor_for(w), f, "width {w}");
        }
        let json = serde_json::to_string(&InputConfig::default()).unwrap();
        assert_eq!(json, r#"{"scale":"auto"}"#);
        let two: InputConfig = serde_json::from_str(r#"{"scale": 2}"#).unwrap();
        assert_eq!(two.scale, ProcessingScale::Factor(2));
        assert!(serde_json::from_str::<InputConfig>(r#"{"scale": "big"}"#).is_err());
        for bad in [0, 9] {
            let cfg = InputConfig {
                scale: ProcessingScale::Factor(bad),
            };
            assert!(cfg.validate().is_err());
        }
        assert!(InputConfig::default().validate().is_ok());
    }

    #[test]
    fn frames_smaller_than_the_factor_are_rejected() {
        let mut p = Pipeline::new(PipelineConfig {
            input: InputConfig {
                scale: ProcessingScale::Factor(8),
            },
            ..PipelineConfig::default()
        })
        .unwrap();
        let err = p.process(FrameMeta::default(), &RgbFrame::new(7, 40));
        assert!(matches!(err, Err(PipelineError::Frame(_))), "{err:?}");
    }
}
