//! Image files of a run: the foreground mask of every frame ([`MaskPngSink`]) and the final
//! background model ([`BackgroundPngSink`]), as PNG.

use super::{FrameNeeds, FrameView, RunEnd, RunInfo, Sink, SinkError};
use roadwatch::{Mask, RgbFrame};
use std::path::{Path, PathBuf};

/// Writes the foreground mask of every processed frame, at the input size, to
/// `dir/binNNNNNN.png` (numbered from 1 like CDnet's ground truth: frame index + 1), 255 for
/// foreground and 0 for background.
#[derive(Debug)]
pub struct MaskPngSink {
    dir: PathBuf,
}

impl MaskPngSink {
    /// Creates `dir` (and its parents) if needed.
    pub fn create(dir: impl AsRef<Path>) -> Result<Self, SinkError> {
        let dir = dir.as_ref().to_path_buf();
        std::fs::create_dir_all(&dir).map_err(|source| SinkError::Io {
            path: dir.clone(),
            source,
        })?;
        Ok(MaskPngSink { dir })
    }

    /// The file the mask of frame `index` (0-based) goes to.
    pub fn mask_path(&self, index: u64) -> PathBuf {
        self.dir.join(format!("bin{:06}.png", index + 1))
    }
}

impl Sink for MaskPngSink {
    fn needs(&self) -> FrameNeeds {
        FrameNeeds {
            image: true,
            mask: true,
            background: false,
        }
    }

    fn begin(&mut self, _run: &RunInfo) -> Result<(), SinkError> {
        Ok(())
    }

    /// Writes the frame's mask; a frame without a mask (none yet) writes nothing.
    fn frame(&mut self, frame: &FrameView<'_>) -> Result<(), SinkError> {
        let Some(mask) = frame.mask_at_input_size() else {
            return Ok(());
        };
        write_mask_png(&self.mask_path(frame.report.meta.index), &mask)
    }

    fn skipped_frame(&mut self, _index: u64, _reason: &str) -> Result<(), SinkError> {
        Ok(())
    }

    fn finish(&mut self, _end: &RunEnd) -> Result<(), SinkError> {
        Ok(())
    }
}

fn write_mask_png(path: &Path, mask: &Mask) -> Result<(), SinkError> {
    let data: Vec<u8> = mask
        .as_raw()
        .iter()
        .map(|&v| if v != 0 { 255 } else { 0 })
        .collect();
    let img = image::GrayImage::from_raw(mask.width(), mask.height(), data).ok_or_else(|| {
        SinkError::Usage {
            path: path.to_path_buf(),
            message: "mask buffer has the wrong size".into(),
        }
    })?;
    img.save(path).map_err(|source| SinkError::Image {
        path: path.to_path_buf(),
        source,
    })
}

/// Writes the background model at the end of the stream ([`Sink::final_background`], processed
/// size) to one PNG file.
#[derive(Debug)]
pub struct BackgroundPngSink {
    path: PathBuf,
}

impl BackgroundPngSink {
    /// A sink writing to `path` (nothing is created before the end of the run).
    pub fn new(path: impl Into<PathBuf>) -> Self {
        BackgroundPngSink { path: path.into() }
    }

    /// The file written.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Sink for BackgroundPngSink {
    fn begin(&mut self, _run: &RunInfo) -> Result<(), SinkError> {
        Ok(())
    }

    fn frame(&mut self, _frame: &FrameView<'_>) -> Result<(), SinkError> {
        Ok(())
    }

    fn skipped_frame(&mut self, _index: u64, _reason: &str) -> Result<(), SinkError> {
        Ok(())
    }

    fn final_background(&mut self, background: &RgbFrame) -> Result<(), SinkError> {
        let Some(img) = image::RgbImage::from_raw(
            background.width(),
            background.height(),
            background.as_raw().to_vec(),
        ) else {
            return Ok(());
        };
        img.save(&self.path).map_err(|source| SinkError::Image {
            path: self.path.clone(),
            source,
        })
    }

    fn finish(&mut self, _end: &RunEnd) -> Result<(), SinkError> {
        Ok(())
    }
}
