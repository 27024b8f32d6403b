//! The six steps of the paper per frame, composed: detection (steps 2, 3, 4 and 6), dissimilarity by
//! the genetic algorithm against the previous object level (step 4), matching (step 5), tracks and
//! counting lines.
//!
//! [`Pipeline`] owns every buffer and all state; [`Pipeline::process`] takes one frame and returns a
//! [`FrameReport`]. Nothing here reads files, prints or looks at the clock.

use crate::background::BackgroundConfig;
use crate::config::ConfigError;
use crate::count::{CountTotal, Counter, CountingConfig};
use crate::detect::{DetectionConfig, Detector};
use crate::dissimilarity::{DissimilarityConfig, PairProblem};
use crate::filter::{CleaningConfig, FilterConfig};
use crate::frame::{DiffImage, FrameError, FrameMeta, Mask, RgbFrame};
use crate::ga::{GaConfig, GaWorkspace};
use crate::matching::{self, CostMatrix, MatchingConfig};
use crate::report::{FrameReport, MatchRecord, ObjectRecord, TrackSummary, Transform};
use crate::segment::SegmentConfig;
use crate::shadow::ShadowConfig;
use crate::threshold::ThresholdConfig;
use crate::track::{Tracker, TrackerConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Every parameter of the pipeline, one section per stage. Each section's defaults are documented
/// where the section is defined; the TOML config file maps onto this struct section by section.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    /// Step 6: the selective running-average background.
    pub background: BackgroundConfig,
    /// Step 3: smoothing of the difference image.
    pub filter: FilterConfig,
    /// Step 3: threshold of the smoothed difference image.
    pub threshold: ThresholdConfig,
    /// Step 3 (roadwatch addition): removal of cast shadows from the mask.
    pub shadow: ShadowConfig,
    /// Step 3: cleaning of the binary mask.
    pub cleaning: CleaningConfig,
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
    /// Counting lines.
    pub counting: CountingConfig,
}

impl PipelineConfig {
    /// Checks every section.
    pub fn validate(&self) -> Result<(), ConfigError> {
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

/// The whole per-frame pipeline with its state.
pub struct Pipeline {
    config: PipelineConfig,
    detector: Detector,
    tracker: Tracker,
    counter: Counter,
    checked_size: Option<(u32, u32)>,
    stats: PipelineStats,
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
        Ok(Self {
            config,
            detector,
            tracker,
            counter,
            checked_size: None,
            stats: PipelineStats::default(),
        })
    }

    /// The config in force.
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// The detection stages, for rendering their background, difference and mask.
    pub fn detector(&self) -> &Detector {
        &self.detector
    }

    /// Counts so far per line, lane and direction.
    pub fn totals(&self) -> Vec<CountTotal> {
        self.counter.totals()
    }

    /// Work done so far.
    pub fn stats(&self) -> PipelineStats {
        self.stats
    }

    /// Runs the six steps on one frame.
    pub fn process(
        &mut self,
        meta: FrameMeta,
        frame: &RgbFrame,
    ) -> Result<FrameReport, PipelineError> {
        if self.checked_size != Some(frame.size()) {
            self.config
                .counting
                .validate_in_frame(frame.width(), frame.height())?;
            self.checked_size = Some(frame.size());
        }
        let detection = self.detector.detect(frame)?;
        let threshold = detection.threshold;
        let objects = detection.objects;

        // Step 4: dissimilarity of every plausible (current, previous-level) pair, by the GA.
        let previous = self.tracker.previous_level();
        let cols = previous.len();
        let rows = objects.len();
        let candidates: Vec<(usize, usize)> = (0..rows)
            .flat_map(|r| (0..cols).map(move |c| (r, c)))
            .filter(|&(r, c)| self.tracker.is_plausible(c, &objects[r], meta.index))
            .collect();
        let (dcfg, gcfg) = (&self.config.dissimilarity, &self.config.ga);
        let scores: Vec<PairScore> = candidates
            .par_iter()
            .map_init(GaWorkspace::new, |workspace, &(r, c)| {
                let problem = PairProblem::new(&objects[r], &previous[c].last, dcfg);
                let mut rng = ChaCha8Rng::seed_from_u64(pair_seed(gcfg.seed, meta.index, r, c));
                let s = workspace.optimise(&problem, gcfg, &mut rng);
                PairScore {
                    dissimilarity: s.dissimilarity,
                    transform: s.transform,
                    evaluations: s.evaluations,
                }
            })
            .collect();
        // Pairing cost: the paper's dissimilarity, pairs past its threshold rejected, plus the
        // (roadwatch) motion term; then the recovery pass by position alone.
        let mcfg = &self.config.matching;
        let gate = self.config.tracking.max_displacement_px.max(1.0);
        let distances: Vec<f32> = candidates
            .iter()
            .map(|&(r, c)| {
                let p = self.tracker.predicted_centroid(c, meta.index);
                let o = objects[r].centroid;
                ((o.0 - p.0).powi(2) + (o.1 - p.1).powi(2)).sqrt()
            })
            .collect();
        let mut costs = CostMatrix::new(rows, cols);
        for (k, &(r, c)) in candidates.iter().enumerate() {
            let d = scores[k].dissimilarity;
            if d <= mcfg.max_dissimilarity {
                costs.set(r, c, d + mcfg.position_weight * distances[k] / gate);
            }
        }
        let unlimited = MatchingConfig {
            max_dissimilarity: f32::MAX,
            ..mcfg.clone()
        };
        let mut pairs = matching::assign(&costs, &unlimited);
        if mcfg.recovery_radius_px > 0.0 {
            let mut row_used = vec![false; rows];
            let mut col_used = vec![false; cols];
            for &(r, c) in &pairs {
                row_used[r] = true;
                col_used[c] = true;
            }
            let mut near: Vec<(f32, usize)> = (0..candidates.len())
                .filter(|&k| distances[k] <= mcfg.recovery_radius_px)
                .map(|k| (distances[k], k))
                .collect();
            near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for (_, k) in near {
                let (r, c) = candidates[k];
                if !row_used[r] && !col_used[c] {
                    row_used[r] = true;
                    col_used[c] = true;
                    pairs.push((r, c));
                }
            }
        }
        let mut assignment = vec![None; rows];
        let mut pair_score = vec![None; rows];
        for &(r, c) in &pairs {
            assignment[r] = Some(c);
            // Candidates were generated in (row, column) order.
            let k = candidates.binary_search(&(r, c)).ok();
            pair_score[r] = k.map(|k| (scores[k], previous[c].last.centroid));
        }
        self.stats.frames += 1;
        self.stats.objects += rows as u64;
        self.stats.pairs_scored += candidates.len() as u64;
        self.stats.ga_evaluations += scores.iter().map(|s| s.evaluations as u64).sum::<u64>();
        self.stats.matches += pairs.len() as u64;

        let mut records: Vec<ObjectRecord> = objects
            .iter()
            .map(|o| ObjectRecord {
                index: o.index,
                track_id: 0,
                bbox: o.bbox,
                centroid: o.centroid,
                area_px: o.area_px,
                mean_rgb: o.mean_rgb,
            })
            .collect();

        // Tracks: the current level becomes the previous level of the next frame.
        let update = self.tracker.update(meta, objects, &assignment);
        let mut observations = Vec::with_capacity(rows);
        self.tracker.observations(
            &update,
            self.config.counting.reference_point,
            &mut observations,
        );
        let mut matches = Vec::with_capacity(pairs.len());
        for (i, rec) in records.iter_mut().enumerate() {
            rec.track_id = update.track_ids[i];
            if let (Some((prev_frame, prev_index)), Some((score, prev_centroid))) =
                (update.matched_previous[i], pair_score[i])
            {
                matches.push(MatchRecord {
                    object_index: rec.index,
                    previous_frame: prev_frame,
                    previous_index: prev_index,
                    track_id: rec.track_id,
                    dissimilarity: score.dissimilarity,
                    transform: score.transform,
                    displacement: (
                        rec.centroid.0 - prev_centroid.0,
                        rec.centroid.1 - prev_centroid.1,
                    ),
                });
            }
        }
        let ended_ids: Vec<u64> = update.ended_ids().collect();
        let crossings = self.counter.update(meta, &observations, &ended_ids);
        Ok(FrameReport {
            meta,
            threshold,
            objects: records,
            matches,
            crossings,
            ended_tracks: update.ended,
        })
    }

    /// Ends every open track at the end of the stream and returns their summaries.
    pub fn finish(&mut self) -> Vec<TrackSummary> {
        let ended = self.tracker.finish();
        let ids: Vec<u64> = ended.iter().map(|t| t.id).collect();
        self.counter.update(FrameMeta::default(), &[], &ids);
        ended
    }

    /// The current background as an RGB image.
    pub fn background_rgb(&self) -> Option<RgbFrame> {
        self.detector.background().map(|b| b.to_rgb())
    }

    /// The final foreground mask of the last frame.
    pub fn mask(&self) -> Option<&Mask> {
        self.detector.mask()
    }

    /// The difference image of the last frame.
    pub fn difference(&self) -> Option<&DiffImage> {
        self.detector.difference()
    }
}
