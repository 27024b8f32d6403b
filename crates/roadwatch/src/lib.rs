//! # roadwatch
//!
//! Motion detection, vehicle tracking and counting for fixed traffic cameras, after Mamica and
//! Walkowiak, *A genetic algorithm for motion detection*. The library holds the pure pipeline
//! stages over frame buffers; decoding, storage and rendering live in `roadwatch-io`.
//!
//! Per frame ([`pipeline::Pipeline::process`]):
//! 1. two object levels (previous, current) — [`track`];
//! 2. differential image, RGB vector length 0..441 — [`difference`];
//! 3. pre-processing: smoothing, threshold, illumination-change suppression, binary cleaning,
//!    cast-shadow peeling — [`smooth`], [`threshold`], [`illumination`], [`morphology`],
//!    [`castshadow`] (square windows shared by smoothing and cleaning: [`filter`]);
//! 4. segmentation (run-length components, merging of close objects) and GA-based dissimilarity —
//!    [`segment`], [`components`], [`merge`], [`dissimilarity`], [`ga`];
//! 5. matching — [`matching`]; tracks and counting lines — [`track`], [`count`];
//! 6. selective background update — [`background`].
//!
//! Frames much wider than the paper's are first box-averaged to the processing scale —
//! [`resample`], [`pipeline::InputConfig`]; outputs stay in input pixels. The per-pixel stages
//! share their row bands and SIMD dispatch — `par` (internal).
//!
//! ## Quick start
//!
//! A [`pipeline::Pipeline`] takes frames one by one and returns a [`FrameReport`] per frame (objects,
//! matches, counted crossings, ended tracks; the bootstrap's first frames are held and reported
//! together with its last one, see [`FrameReport::into_frames`]); [`pipeline::Pipeline::totals`] gives the counts per
//! line, lane and direction. The config ([`pipeline::PipelineConfig`]) is what `roadwatch.toml`
//! maps onto; every section is one stage's `XxxConfig`, with its `DEFAULT_*` constants and
//! `validate`. Here a red car drives down a grey road across a counting line:
//!
//! ```
//! use roadwatch::count::{CountingLine, default_directions};
//! use roadwatch::pipeline::{Pipeline, PipelineConfig};
//! use roadwatch::{FrameMeta, RgbFrame};
//!
//! /// A 64x64 grey road with a 10x10 red car whose top edge is at `y`.
//! fn road_with_car(y: u32) -> RgbFrame {
//!     let mut frame = RgbFrame::new(64, 64);
//!     for py in 0..64 {
//!         for px in 0..64 {
//!             let car = (27..37).contains(&px) && (y..y + 10).contains(&py);
//!             frame.put_pixel(px, py, if car { [200, 30, 30] } else { [100, 100, 100] });
//!         }
//!     }
//!     frame
//! }
//!
//! let mut config = PipelineConfig::default();
//! config.counting.lines.push(CountingLine {
//!     name: "main".into(),
//!     start: [0.0, 32.0],
//!     end: [64.0, 32.0],
//!     lanes: vec![],
//!     directions: default_directions(), // ["down", "up"]
//! });
//! let mut pipeline = Pipeline::new(config)?;
//! let mut reports = Vec::new();
//! let road = RgbFrame::from_raw(64, 64, vec![100; 64 * 64 * 3])?;
//! reports.extend(pipeline.process(FrameMeta::default(), &road)?.into_frames());
//! for i in 1..12u64 {
//!     let meta = FrameMeta { index: i, pts_seconds: i as f64 / 25.0 };
//!     // A report per frame; `into_frames` gives the frames it delivers.
//!     reports.extend(pipeline.process(meta, &road_with_car(4 * i as u32))?.into_frames());
//! }
//! // The default bootstrap holds the first 31 frames and detects them again against their
//! // median (the road): the frames of a stream this short are reported when it ends.
//! reports.extend(pipeline.replay_held().into_iter().flat_map(|r| r.into_frames()));
//! assert_eq!(reports.len(), 12);
//! for r in &reports[1..] {
//!     assert_eq!(r.objects.len(), 1, "frame {}: the car", r.meta.index);
//! }
//! let totals = pipeline.totals();
//! assert_eq!((totals[0].line.as_str(), totals[0].direction.as_str()), ("main", "down"));
//! assert_eq!(totals[0].count, 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Detection alone (steps 2, 3, 4-segmentation and 6), without tracks: [`detect::Detector`].
//!
//! ```
//! use roadwatch::detect::{DetectionConfig, Detector};
//! use roadwatch::RgbFrame;
//!
//! let mut detector = Detector::new(DetectionConfig::default())?;
//! let road = RgbFrame::from_raw(64, 64, vec![100; 64 * 64 * 3])?;
//! assert!(detector.detect(&road)?.objects.is_empty()); // the first frame is the background
//! let mut frame = road.clone();
//! for y in 20..30 {
//!     for x in 20..30 {
//!         frame.put_pixel(x, y, [200, 30, 30]);
//!     }
//! }
//! let found = detector.detect(&frame)?;
//! assert_eq!(found.objects.len(), 1);
//! assert!(found.objects[0].area_px >= 100); // the car, a little grown by the smoothing
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Scoring: [`eval::cdnet`] (pixel masks against CDnet ground truth), [`eval::mot`] (tracks against
//! MOTChallenge boxes), [`eval::counts`] (counted crossings against true ones).
#![deny(missing_docs)]

pub mod background;
pub mod bootstrap;
pub mod calibration;
pub mod castshadow;
pub mod components;
pub mod config;
pub mod count;
pub mod detect;
pub mod difference;
pub mod dissimilarity;
pub mod eval;
pub mod filter;
pub mod frame;
pub mod ga;
pub mod illumination;
pub mod matching;
pub mod measures;
pub mod merge;
pub mod morphology;
pub mod object;
pub mod observation;
pub(crate) mod par;
pub mod pipeline;
pub mod records;
pub mod register;
pub mod resample;
pub mod segment;
pub mod smooth;
pub mod softshadow;
pub mod split;
pub mod threshold;
pub mod track;
pub mod zones;

pub use frame::{DiffImage, FrameError, FrameMeta, LabelMap, Mask, Plane, RgbFrame};
pub use object::{BBox, DetectedObject};
pub use records::{Crossing, FrameReport, MatchRecord, ObjectRecord, TrackSummary, Transform};
