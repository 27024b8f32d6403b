//! The annotated video of a run (feature `render`): every processed frame composed by the
//! [`Annotator`] (input with boxes, track ids, trails and counting lines, beside the current
//! background and the foreground mask) and written as an MP4 or a PNG sequence.

use super::{FrameNeeds, FrameView, RunEnd, RunInfo, Sink, SinkError};
use crate::render::{Annotator, FrameWriter, Mp4Writer, PngSequenceWriter, RenderError};
use roadwatch::RgbFrame;
use roadwatch::resample::upscale_rgb_nearest;
use std::path::PathBuf;

/// Centroids kept in each track's trail (roadwatch choice: about one second of video).
pub const TRAIL_LEN: usize = 30;

/// Where the composed frames go.
enum Target {
    /// An MP4 file, created at the first frame, when the composed size is known.
    Mp4 {
        path: PathBuf,
        /// Frame rate used when the input has none.
        fallback_fps: f64,
        /// The input's frame rate, from `begin`.
        fps: Option<f64>,
        /// Boxed: the encoder state is large next to the PNG variant.
        writer: Option<Box<Mp4Writer>>,
    },
    /// A numbered PNG sequence.
    Png(PngSequenceWriter),
}

/// Writes the annotated video; the annotator is made at `begin` from the run's counting lines.
pub struct AnnotatedSink {
    annotator: Option<Annotator>,
    target: Target,
}

impl std::fmt::Debug for AnnotatedSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kind = match &self.target {
            Target::Mp4 { path, .. } => format!("mp4 {}", path.display()),
            Target::Png(w) => format!("png {}", w.frame_path(1).display()),
        };
        f.debug_struct("AnnotatedSink")
            .field("target", &kind)
            .finish_non_exhaustive()
    }
}

impl AnnotatedSink {
    /// An H.264 MP4 at `path`, at the input's frame rate (or `fallback_fps` when it has none).
    pub fn mp4(path: impl Into<PathBuf>, fallback_fps: f64) -> Self {
        AnnotatedSink {
            annotator: None,
            target: Target::Mp4 {
                path: path.into(),
                fallback_fps,
                fps: None,
                writer: None,
            },
        }
    }

    /// A PNG sequence `dir/frameNNNNNN.png`; creates `dir` (and its parents) now.
    pub fn png(dir: impl Into<PathBuf>) -> Result<Self, SinkError> {
        Ok(AnnotatedSink {
            annotator: None,
            target: Target::Png(PngSequenceWriter::new(dir.into())?),
        })
    }

    fn writer(&mut self, width: u32, height: u32) -> Result<&mut dyn FrameWriter, RenderError> {
        Ok(match &mut self.target {
            Target::Mp4 {
                path,
                fallback_fps,
                fps,
                writer,
            } => {
                if writer.is_none() {
                    let fps = fps.unwrap_or(*fallback_fps);
                    *writer = Some(Box::new(Mp4Writer::create(&*path, width, height, fps)?));
                }
                match writer {
                    Some(w) => w.as_mut(),
                    None => unreachable!("created above"),
                }
            }
            Target::Png(w) => w,
        })
    }
}

impl Sink for AnnotatedSink {
    fn needs(&self) -> FrameNeeds {
        FrameNeeds {
            image: true,
            mask: true,
            background: true,
        }
    }

    fn begin(&mut self, run: &RunInfo) -> Result<(), SinkError> {
        self.annotator = Some(Annotator::new(run.lines.clone(), TRAIL_LEN));
        if let Target::Mp4 { fps, .. } = &mut self.target {
            *fps = run.fps;
        }
        Ok(())
    }

    /// Composes and writes the frame; a frame without a mask (none yet) writes nothing. Without
    /// a background model the input frame stands in for it.
    fn frame(&mut self, frame: &FrameView<'_>) -> Result<(), SinkError> {
        let Some(mask) = frame.mask_at_input_size() else {
            return Ok(());
        };
        let (Some(image), Some(annotator)) = (frame.image, self.annotator.as_mut()) else {
            return Err(SinkError::Usage {
                path: PathBuf::from("annotated video"),
                message: "a frame came without its image, or before begin".into(),
            });
        };
        let background = match frame.background {
            Some(bg) => upscaled_background(bg, frame.scale, image).map_err(RenderError::from)?,
            None => image.clone(),
        };
        annotator.set_camera_shift(frame.camera_shift);
        let composed = annotator.annotate(image, &background, &mask, frame.report)?;
        self.writer(composed.width(), composed.height())?
            .write(&composed)?;
        Ok(())
    }

    fn skipped_frame(&mut self, _index: u64, _reason: &str) -> Result<(), SinkError> {
        Ok(())
    }

    fn finish(&mut self, _end: &RunEnd) -> Result<(), SinkError> {
        match &mut self.target {
            Target::Mp4 { writer, .. } => {
                if let Some(w) = writer.as_mut() {
                    w.finish()?;
                }
            }
            Target::Png(w) => w.finish()?,
        }
        Ok(())
    }
}

/// A processed-size background at the input frame's size (nearest neighbour).
fn upscaled_background(
    background: &RgbFrame,
    scale: u32,
    frame: &RgbFrame,
) -> Result<RgbFrame, roadwatch::frame::FrameError> {
    if scale <= 1 {
        return Ok(background.clone());
    }
    let mut up = RgbFrame::new(frame.width(), frame.height());
    upscale_rgb_nearest(background, scale, &mut up)?;
    Ok(up)
}
