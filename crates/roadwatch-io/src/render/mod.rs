//! Rendering: the annotated video of the paper's Fig. 4 (input with boxes, track ids, trails and
//! counting lines, beside the current background and the foreground mask) and the writers that
//! store it (a PNG sequence, or an H.264 MP4 encoded in-process with OpenH264).

mod annotate;
pub mod calibration;
mod draw;
mod mp4;
mod png;

pub use annotate::{
    Annotator, LINE_COLOUR, Layout, MASK_COLOUR, MIN_FONT_PX, TEXT_COLOUR, track_colour,
};
pub use mp4::{DEFAULT_MP4_BITS_PER_PIXEL, DEFAULT_MP4_KEYFRAME_INTERVAL_S, Mp4Writer};
pub use png::PngSequenceWriter;

use roadwatch::frame::FrameError;
use std::path::PathBuf;
use thiserror::Error;

/// Something went wrong while annotating or writing frames. Errors about files name the file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RenderError {
    /// A file or folder could not be created or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A PNG file could not be encoded.
    #[error("{path}: PNG encoding failed: {source}")]
    Png {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: image::ImageError,
    },
    /// The H.264 encoder failed.
    #[error("{path}: H.264 encoding failed: {message}")]
    Encode {
        /// The MP4 file being written.
        path: PathBuf,
        /// OpenH264's message.
        message: String,
    },
    /// The MP4 container could not be written.
    #[error("{path}: MP4 writing failed: {source}")]
    Mp4 {
        /// The MP4 file being written.
        path: PathBuf,
        /// The underlying error.
        source: ::mp4::Error,
    },
    /// A frame does not have the size the writer was opened with.
    #[error("{path}: frame is {got:?}, the video is {expected:?}")]
    FrameSize {
        /// The file being written.
        path: PathBuf,
        /// The writer's `(width, height)`.
        expected: (u32, u32),
        /// The frame's `(width, height)`.
        got: (u32, u32),
    },
    /// H.264 (4:2:0) needs even, non-zero sizes that fit the container.
    #[error(
        "{path}: video size {width}x{height} must be even, non-zero and at most 16384 per side"
    )]
    BadVideoSize {
        /// The file being written.
        path: PathBuf,
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
    /// The frame rate is not a positive finite number.
    #[error("{path}: frame rate {fps} is not positive")]
    BadFrameRate {
        /// The file being written.
        path: PathBuf,
        /// The rate given, frames per second.
        fps: f64,
    },
    /// `write` was called after `finish`.
    #[error("{path}: writer already finished")]
    Finished {
        /// The file or folder.
        path: PathBuf,
    },
    /// The inputs of [`Annotator::annotate`] disagree in size.
    #[error("annotate: {0}")]
    Frame(#[from] FrameError),
}

/// Where annotated frames go: a PNG sequence, an MP4 file, ...
pub trait FrameWriter {
    /// Appends one frame.
    fn write(&mut self, frame: &roadwatch::frame::RgbFrame) -> Result<(), RenderError>;
    /// Flushes and closes the output; later `write`s fail. Calling it twice is harmless.
    fn finish(&mut self) -> Result<(), RenderError>;
}
