//! I/O at the edges of roadwatch: frame sources (image folders, MP4/H.264, Y4M, ffmpeg) and sinks
//! (SQLite store, CSV/JSON/MOT exports, rendering).
#![deny(missing_docs)]

//!
//! Cargo features (all on by default): `h264` (native MP4/H.264 decoding), `render` (the
//! annotated video), `report` (charts and the HTML report) and `http` (the live page and API,
//! [`serve`]). Without one, the matching input or
//! output gives an error that names the feature.

pub mod cdnet;
pub mod queue;
#[cfg(feature = "render")]
pub mod render;
#[cfg(feature = "report")]
pub mod report;
#[cfg(feature = "http")]
pub mod serve;
pub mod sink;
pub mod source;
pub mod store;

/// Embedded font: DejaVu Sans (Bitstream Vera licence, see `assets/DejaVuSans-LICENSE.txt`).
#[cfg(any(feature = "render", feature = "report"))]
pub(crate) const FONT_TTF: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
