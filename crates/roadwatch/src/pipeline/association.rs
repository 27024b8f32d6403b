//! The association stage of the pipeline: GA dissimilarities against the previous object level
//! (step 4), matching (step 5), tracks and counting lines, as named steps run in order by
//! [`AssociationStage::associate`]. Every per-frame buffer lives in one [`AssociationScratch`].

use super::detection::DetectedFrame;
use super::unscale::Unscale;
use super::{PipelineConfig, PipelineStats};
use crate::count::{Counter, ReferencePoint, TrackObservation};
use crate::dissimilarity::{DissimilarityConfig, PairProblem};
use crate::frame::FrameMeta;
use crate::ga::{GaConfig, GaWorkspace};
use crate::matching::{CostMatrix, Matcher, MatchingConfig};
use crate::object::{BBox, DetectedObject};
use crate::records::{Crossing, FrameReport, MatchRecord, ObjectRecord, TrackSummary, Transform};
use crate::split::Splitter;
use crate::track::{Track, Tracker, TrackerUpdate};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::cell::RefCell;

/// Score of one (current object, previous-level track) pair.
#[derive(Debug, Clone, Copy)]
struct PairScore {
    dissimilarity: f32,
    transform: Transform,
    evaluations: u32,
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

/// The per-frame buffers of the association stage, kept between frames so that steady state
/// allocates little. Rows are the frame's objects, columns the previous level's tracks.
#[derive(Default)]
struct AssociationScratch {
    /// Buffers of the matching and the recovery pass.
    matcher: Matcher,
    /// Pairing cost of every candidate pair that passed the dissimilarity threshold.
    costs: CostMatrix,
    /// The plausible `(row, column)` pairs, in (row, column) order.
    candidates: Vec<(usize, usize)>,
    /// GA score of each candidate.
    scores: Vec<PairScore>,
    /// Distance of each candidate's object to its track's prediction (`Tracker::motion_distance`), processed pixels.
    distances: Vec<f32>,
    /// The matched `(row, column)` pairs.
    pairs: Vec<(usize, usize)>,
    /// Track index of each object, if matched.
    assignment: Vec<Option<usize>>,
    /// Of each matched object: its pair's score and the previous centroid (processed pixels).
    pair_score: Vec<Option<(PairScore, (f32, f32))>>,
    /// What the tracker did this frame.
    update: TrackerUpdate,
    /// Reference points of the tracks for the counter, input pixels.
    observations: Vec<TrackObservation>,
    /// Ids of the tracks that ended this frame.
    ended_ids: Vec<u64>,
}

/// Association stage: GA, matching, tracks, counting; all buffers kept between frames.
pub(super) struct AssociationStage {
    dissimilarity: DissimilarityConfig,
    ga: GaConfig,
    matching: MatchingConfig,
    /// `matching` without the dissimilarity limit (costs past it are never set).
    unlimited: MatchingConfig,
    gate: f32,
    reference: ReferencePoint,
    pub(super) tracker: Tracker,
    pub(super) counter: Counter,
    pub(super) stats: PipelineStats,
    /// Merged vehicles cut apart before the association.
    splitter: Splitter,
    scratch: AssociationScratch,
    /// Calls of [`AssociationStage::associate`] so far.
    calls: u64,
    /// The boxes of the stopped tracks after the last call and the one before, each with the
    /// number of calls made when it was taken ([`AssociationStage::stopped_for`]).
    stopped: [(u64, Vec<BBox>); 2],
}

/// Speed (smoothed, pixels per frame) below which a track stands (`background.stopped_margin`).
/// Roadwatch choice: a fifth of the slowest vehicle speed of the testkit's scenes, above the
/// centroid's jitter on a standing blob.
pub(super) const STOPPED_SPEED_PX: f32 = 0.5;

/// Whether a track was seen moving in and now stands: confirmed, seen in its last frame, slower
/// than [`STOPPED_SPEED_PX`], and at least its own length (the larger side of its box) from
/// where it was first seen. A ghost (a region of the background that left) never moved, and is
/// not protected: it erodes from its edges (`background::GHOST_MATCH`).
fn stands(t: &Track) -> bool {
    let (vx, vy) = t.velocity;
    let (dx, dy) = (
        t.last.centroid.0 - t.first_centroid.0,
        t.last.centroid.1 - t.first_centroid.1,
    );
    let size = t.last.bbox.width.max(t.last.bbox.height) as f32;
    t.confirmed && t.missed == 0 && vx.hypot(vy) < STOPPED_SPEED_PX && dx.hypot(dy) >= size
}

impl AssociationStage {
    /// The stage for a validated config, with its tracker and counter.
    pub(super) fn new(config: &PipelineConfig, tracker: Tracker, counter: Counter) -> Self {
        Self {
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
            splitter: Splitter::new(
                config.tracking.split_merged,
                config.tracking.split_min_ratio,
            ),
            scratch: AssociationScratch::default(),
            calls: 0,
            stopped: [(0, Vec::new()), (0, Vec::new())],
        }
    }

    /// The boxes (processed pixels) of the tracks that stood after the association of two frames
    /// before the `n`-th detection (0-based): the newest taken with fewer than `n` calls. The
    /// same whether detection runs after the previous frame's association
    /// ([`super::Pipeline::process`]) or beside it ([`super::Pipeline::process_overlapped`]).
    pub(super) fn stopped_for(&self, n: u64) -> &[BBox] {
        self.stopped
            .iter()
            .filter(|(calls, _)| *calls < n)
            .max_by_key(|(calls, _)| *calls)
            .map_or(&[], |(_, b)| b.as_slice())
    }

    /// Takes the boxes of the tracks that stand now, after a call.
    fn take_stopped(&mut self) {
        self.calls += 1;
        self.stopped.swap(0, 1);
        let (calls, boxes) = &mut self.stopped[1];
        *calls = self.calls;
        boxes.clear();
        boxes.extend(
            self.tracker
                .previous_level()
                .iter()
                .filter(|t| stands(t))
                .map(|t| t.last.bbox),
        );
    }

    /// Associates one detected frame with the tracks ([`super::Pipeline::associate`]); the
    /// report is in input pixels.
    ///
    /// A frame held by the bootstrap replay is reported without objects, marked
    /// [`held`](FrameReport::held); a frame that carries replayed ones (the bootstrap's last, or
    /// the first of a new size during the hold) associates them first, in order, and its report
    /// carries their reports in [`replayed`](FrameReport::replayed).
    pub(super) fn associate(&mut self, mut detected: DetectedFrame) -> FrameReport {
        let replayed: Vec<FrameReport> = std::mem::take(&mut detected.replayed)
            .into_iter()
            .map(|d| self.associate_one(d))
            .collect();
        let mut report = if detected.held {
            FrameReport {
                meta: detected.meta,
                threshold: detected.threshold,
                held: true,
                ..FrameReport::default()
            }
        } else {
            self.associate_one(detected)
        };
        report.replayed = replayed;
        self.take_stopped();
        report
    }

    /// Associates one detected frame (not held, without replayed ones).
    fn associate_one(&mut self, detected: DetectedFrame) -> FrameReport {
        let DetectedFrame {
            meta,
            threshold,
            objects,
            scale,
            size,
            ..
        } = detected;
        let unscale = Unscale(scale);
        self.tracker.set_frame_size(size.0, size.1);
        let objects = self
            .splitter
            .split(objects, self.tracker.previous_level(), meta.index);
        self.gate_pairs(meta, &objects);
        self.score_pairs(meta, &objects);
        self.build_costs(meta, &objects);
        self.match_pairs(objects.len());
        self.collect_assignment(objects.len());
        self.count_work(objects.len());
        let mut records = object_records(&objects, unscale);
        self.update_tracks(meta, objects, unscale);
        let matches = self.match_records(&mut records, unscale);
        let crossings = self.count_crossings(meta);
        let ended_tracks = self.ended_tracks(unscale);
        FrameReport {
            meta,
            threshold,
            objects: records,
            matches,
            crossings,
            ended_tracks,
            held: false,
            replayed: Vec::new(),
        }
    }

    /// Step 4, gating: the plausible (current, previous-level) pairs, in (row, column) order.
    fn gate_pairs(&mut self, meta: FrameMeta, objects: &[DetectedObject]) {
        let Self {
            tracker, scratch, ..
        } = self;
        let cols = tracker.previous_level().len();
        let candidates = &mut scratch.candidates;
        candidates.clear();
        for (r, o) in objects.iter().enumerate() {
            for c in 0..cols {
                if tracker.is_plausible(c, o, meta.index) {
                    candidates.push((r, c));
                }
            }
        }
    }

    /// Step 4: dissimilarity of every candidate pair, by the GA (in parallel, each pair with its
    /// own seed).
    fn score_pairs(&mut self, meta: FrameMeta, objects: &[DetectedObject]) {
        let Self {
            dissimilarity: dcfg,
            ga: gcfg,
            tracker,
            scratch,
            ..
        } = self;
        let previous = tracker.previous_level();
        scratch
            .candidates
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
            .collect_into_vec(&mut scratch.scores);
    }

    /// Pairing cost: the paper's dissimilarity, pairs past its threshold rejected, plus the
    /// (roadwatch) motion term, the distance to the track's prediction over the gate.
    fn build_costs(&mut self, meta: FrameMeta, objects: &[DetectedObject]) {
        let Self {
            matching: mcfg,
            gate,
            tracker,
            scratch,
            ..
        } = self;
        let AssociationScratch {
            costs,
            candidates,
            scores,
            distances,
            ..
        } = scratch;
        distances.clear();
        distances.extend(
            candidates
                .iter()
                .map(|&(r, c)| tracker.motion_distance(c, &objects[r], meta.index)),
        );
        costs.reset(objects.len(), tracker.previous_level().len());
        for (k, &(r, c)) in candidates.iter().enumerate() {
            let d = scores[k].dissimilarity;
            if d <= mcfg.max_dissimilarity {
                costs.set(r, c, d + mcfg.position_weight * distances[k] / *gate);
            }
        }
    }

    /// Step 5: matching on the costs, then the recovery pass by position alone
    /// ([`Matcher::recover_by_position`]).
    fn match_pairs(&mut self, rows: usize) {
        let cols = self.tracker.previous_level().len();
        let AssociationScratch {
            matcher,
            costs,
            candidates,
            distances,
            pairs,
            ..
        } = &mut self.scratch;
        matcher.assign_into(costs, &self.unlimited, pairs);
        matcher.recover_by_position(
            rows,
            cols,
            candidates,
            distances,
            self.matching.recovery_radius_px,
            pairs,
        );
    }

    /// Per object: its track index, if matched, and its pair's score with the previous centroid.
    fn collect_assignment(&mut self, rows: usize) {
        let previous = self.tracker.previous_level();
        let AssociationScratch {
            candidates,
            scores,
            pairs,
            assignment,
            pair_score,
            ..
        } = &mut self.scratch;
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
    }

    /// Adds this frame's work to the running totals.
    fn count_work(&mut self, rows: usize) {
        let (stats, s) = (&mut self.stats, &self.scratch);
        stats.frames += 1;
        stats.objects += rows as u64;
        stats.pairs_scored += s.candidates.len() as u64;
        stats.ga_evaluations += s.scores.iter().map(|s| s.evaluations as u64).sum::<u64>();
        stats.matches += s.pairs.len() as u64;
    }

    /// Tracks: the current level becomes the previous level of the next frame; then the tracks'
    /// reference points for the counter, in input pixels.
    fn update_tracks(&mut self, meta: FrameMeta, objects: Vec<DetectedObject>, unscale: Unscale) {
        let Self {
            reference,
            tracker,
            splitter,
            scratch,
            ..
        } = self;
        let AssociationScratch {
            assignment,
            update,
            observations,
            ..
        } = scratch;
        tracker.update_into(meta, objects, assignment, update);
        splitter.learn(tracker.previous_level(), &update.level_index);
        tracker.observations(update, *reference, observations);
        for (o, &cut) in observations.iter_mut().zip(splitter.was_cut()) {
            o.cut = cut;
        }
        if unscale.0 > 1 {
            for o in observations.iter_mut() {
                o.point = unscale.point(o.point);
                o.centre = unscale.point(o.centre);
            }
        }
    }

    /// Sets each record's track id and builds the match records (input pixels).
    fn match_records(&self, records: &mut [ObjectRecord], unscale: Unscale) -> Vec<MatchRecord> {
        let AssociationScratch {
            pairs,
            pair_score,
            update,
            ..
        } = &self.scratch;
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
        matches
    }

    /// Counting lines: the crossings of this frame, given the tracks' points and ended tracks.
    fn count_crossings(&mut self, meta: FrameMeta) -> Vec<Crossing> {
        let AssociationScratch {
            update,
            observations,
            ended_ids,
            ..
        } = &mut self.scratch;
        ended_ids.clear();
        ended_ids.extend(update.ended_ids());
        self.counter.update(meta, observations, ended_ids)
    }

    /// The summaries of the tracks that ended this frame, in input pixels.
    fn ended_tracks(&mut self, unscale: Unscale) -> Vec<TrackSummary> {
        std::mem::take(&mut self.scratch.update.ended)
            .into_iter()
            .map(|t| unscale.summary(t))
            .collect()
    }
}

/// The report records of the frame's objects, in input pixels (track ids set later).
fn object_records(objects: &[DetectedObject], unscale: Unscale) -> Vec<ObjectRecord> {
    objects
        .iter()
        .map(|o| ObjectRecord {
            index: o.index,
            track_id: 0,
            bbox: unscale.bbox(o.bbox),
            centroid: unscale.point(o.centroid),
            area_px: unscale.area(o.area_px),
            mean_rgb: o.mean_rgb,
        })
        .collect()
}
