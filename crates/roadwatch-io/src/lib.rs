//! I/O at the edges of roadwatch: frame sources (image folders, MP4/H.264, Y4M, ffmpeg) and sinks
//! (SQLite store, CSV/JSON/MOT exports, rendering).
#![deny(missing_docs)]

pub mod cdnet;
pub mod render;
pub mod report;
pub mod sink;
pub mod source;
