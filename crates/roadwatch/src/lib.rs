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
#![deny(missing_docs)]

pub mod background;
pub mod bootstrap;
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
pub mod merge;
pub mod morphology;
pub mod object;
pub mod observation;
pub(crate) mod par;
pub mod pipeline;
pub mod records;
pub mod resample;
pub mod segment;
pub mod smooth;
pub mod softshadow;
pub mod threshold;
pub mod track;

pub use frame::{DiffImage, FrameError, FrameMeta, LabelMap, Mask, Plane, RgbFrame};
pub use object::{BBox, DetectedObject};
pub use records::{Crossing, FrameReport, MatchRecord, ObjectRecord, TrackSummary, Transform};
