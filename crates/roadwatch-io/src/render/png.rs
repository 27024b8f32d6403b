//! Annotated frames as a numbered PNG sequence: `frame000001.png`, `frame000002.png`, ...

use super::{FrameWriter, RenderError};
use image::ImageEncoder;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use roadwatch::frame::RgbFrame;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Writes each frame to `dir/frameNNNNNN.png`, numbered from 1.
#[derive(Debug)]
pub struct PngSequenceWriter {
    dir: PathBuf,
    next: u64,
    finished: bool,
}

impl PngSequenceWriter {
    /// Creates `dir` (and its parents) if needed.
    pub fn new(dir: impl AsRef<Path>) -> Result<Self, RenderError> {
        let dir = dir.as_ref().to_path_buf();
        std::fs::create_dir_all(&dir).map_err(|source| RenderError::Io {
            path: dir.clone(),
            source,
        })?;
        Ok(Self {
            dir,
            next: 1,
            finished: false,
        })
    }

    /// The path the `n`-th frame (from 1) is written to.
    pub fn frame_path(&self, n: u64) -> PathBuf {
        self.dir.join(format!("frame{n:06}.png"))
    }

    /// Frames written so far.
    pub fn frames_written(&self) -> u64 {
        self.next - 1
    }
}

/// Writes one RGB frame as a PNG file (fast compression: these are video frames).
pub(crate) fn write_png(path: &Path, frame: &RgbFrame) -> Result<(), RenderError> {
    let file = File::create(path).map_err(|source| RenderError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = BufWriter::new(file);
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(
            frame.as_raw(),
            frame.width(),
            frame.height(),
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|source| RenderError::Png {
            path: path.to_path_buf(),
            source,
        })?;
    out.into_inner().map_err(|e| RenderError::Io {
        path: path.to_path_buf(),
        source: e.into_error(),
    })?;
    Ok(())
}

impl FrameWriter for PngSequenceWriter {
    fn write(&mut self, frame: &RgbFrame) -> Result<(), RenderError> {
        if self.finished {
            return Err(RenderError::Finished {
                path: self.dir.clone(),
            });
        }
        let path = self.frame_path(self.next);
        write_png(&path, frame)?;
        self.next += 1;
        Ok(())
    }

    fn finish(&mut self) -> Result<(), RenderError> {
        self.finished = true;
        Ok(())
    }
}
