//! # roadwatch
//!
//! Motion detection, vehicle tracking and counting for fixed traffic cameras, after Mamica and
//! Walkowiak, *A genetic algorithm for motion detection*. The library holds the pure pipeline
//! stages over frame buffers; decoding, storage and rendering live in `roadwatch-io`.
//!
//! Per frame ([`pipeline::Pipeline::process`]):
//! 1. two object levels (previous, current) — [`track`];
//! 2. differential image, RGB vector length 0..441 — [`difference`];
//! 3. pre-processing: filter, threshold, binary cleaning — [`filter`], [`threshold`], [`shadow`],
//!    [`castshadow`];
//! 4. segmentation and GA-based dissimilarity — [`segment`], [`dissimilarity`], [`ga`];
//! 5. matching — [`matching`]; tracks and counting lines — [`track`], [`count`];
//! 6. selective background update — [`background`].
//!
//! Frames much wider than the paper's are first box-averaged to the processing scale —
//! [`resample`], [`pipeline::InputConfig`]; outputs stay in input pixels.
#![deny(missing_docs)]

pub mod background;
pub mod bootstrap;
pub mod castshadow;
pub mod config;
pub mod count;
pub mod detect;
pub mod difference;
pub mod dissimilarity;
pub mod eval;
pub mod filter;
pub mod frame;
pub mod ga;
pub mod matching;
pub mod object;
pub mod pipeline;
pub mod report;
pub mod resample;
pub mod segment;
pub mod shadow;
pub mod softshadow;
pub mod threshold;
pub mod track;

pub use frame::{DiffImage, FrameError, FrameMeta, LabelMap, Mask, Plane, RgbFrame};
pub use object::{BBox, DetectedObject};
pub use report::{Crossing, FrameReport, MatchRecord, ObjectRecord, TrackSummary, Transform};
