//! A folder of JPEG/PNG/BMP frames in natural order (`in2.jpg` before `in10.jpg`), also the CDnet
//! layout (a folder holding `input/in000001.jpg` ...). Frames are decoded lazily, one per call.

use std::cmp::Ordering;
use std::path::{Path, PathBuf};

use image::{ImageReader, Limits};
use roadwatch::frame::MAX_FRAME_SIDE_PX;
use roadwatch::{FrameMeta, RgbFrame};

use super::{DEFAULT_IMAGE_FPS, DecodeError, FrameSource, SourceFrame, SourceInfo, SourceKind};

/// File extensions read as frames (case-insensitive).
const EXTENSIONS: [&str; 4] = ["jpg", "jpeg", "png", "bmp"];

/// Compares file names in natural order: runs of digits compare by value (`in2` < `in10`), other
/// text by bytes; ties (`in01` vs `in1`) are broken by the plain byte order.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (ab, bb) = (a.as_bytes(), b.as_bytes());
    let (mut i, mut j) = (0, 0);
    while i < ab.len() && j < bb.len() {
        if ab[i].is_ascii_digit() && bb[j].is_ascii_digit() {
            let si = i;
            while i < ab.len() && ab[i].is_ascii_digit() {
                i += 1;
            }
            let sj = j;
            while j < bb.len() && bb[j].is_ascii_digit() {
                j += 1;
            }
            let na = trim_zeros(&ab[si..i]);
            let nb = trim_zeros(&bb[sj..j]);
            let ord = na.len().cmp(&nb.len()).then_with(|| na.cmp(nb));
            if ord != Ordering::Equal {
                return ord;
            }
        } else {
            let ord = ab[i].cmp(&bb[j]);
            if ord != Ordering::Equal {
                return ord;
            }
            i += 1;
            j += 1;
        }
    }
    (ab.len() - i).cmp(&(bb.len() - j)).then_with(|| a.cmp(b))
}

fn trim_zeros(d: &[u8]) -> &[u8] {
    let n = d.iter().take_while(|&&c| c == b'0').count();
    &d[n..]
}

fn is_frame_file(p: &Path) -> bool {
    p.is_file()
        && p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| EXTENSIONS.iter().any(|x| x.eq_ignore_ascii_case(e)))
}

/// The frame files of `dir`, in natural order of their names.
fn list_frames(dir: &Path, shown: &str) -> Result<Vec<PathBuf>, DecodeError> {
    let entries = std::fs::read_dir(dir).map_err(|e| DecodeError::io(shown, e))?;
    let mut files = Vec::new();
    for entry in entries {
        let p = entry.map_err(|e| DecodeError::io(shown, e))?.path();
        if is_frame_file(&p) {
            files.push(p);
        }
    }
    files.sort_by(|a, b| {
        let name = |p: &PathBuf| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        natural_cmp(&name(a), &name(b))
    });
    Ok(files)
}

fn limits() -> Limits {
    let mut l = Limits::default();
    l.max_image_width = Some(MAX_FRAME_SIDE_PX);
    l.max_image_height = Some(MAX_FRAME_SIDE_PX);
    l
}

fn reader(p: &Path) -> Result<ImageReader<std::io::BufReader<std::fs::File>>, String> {
    let mut r = ImageReader::open(p)
        .map_err(|e| e.to_string())?
        .with_guessed_format()
        .map_err(|e| e.to_string())?;
    r.limits(limits());
    Ok(r)
}

/// A folder of image frames; pts = index / fps.
#[derive(Debug)]
pub struct ImageSequence {
    info: SourceInfo,
    files: Vec<PathBuf>,
    next: usize,
    fps: f64,
}

impl ImageSequence {
    /// Opens the folder `dir`, or `dir/input` when that sub-folder holds frames (the CDnet layout,
    /// where `dir` itself holds `ROI.bmp`). `fps` defaults to [`DEFAULT_IMAGE_FPS`].
    ///
    /// The size is read from the first frame's header; frames are decoded on demand.
    ///
    /// # Errors
    /// [`DecodeError::NotFound`] if `dir` does not exist, [`DecodeError::NoFrames`] if it holds no
    /// JPEG/PNG/BMP file, [`DecodeError::Unsupported`] if `fps` is not positive or the first frame's
    /// header cannot be read or its size is out of range.
    pub fn open(dir: &str, fps: Option<f64>) -> Result<Self, DecodeError> {
        let fps = fps.unwrap_or(DEFAULT_IMAGE_FPS);
        if fps.partial_cmp(&0.0) != Some(Ordering::Greater) || !fps.is_finite() {
            return Err(DecodeError::unsupported(
                dir,
                format!("frame rate {fps} must be > 0"),
            ));
        }
        let root = Path::new(dir);
        let meta = std::fs::metadata(root).map_err(|e| DecodeError::io(dir, e))?;
        if !meta.is_dir() {
            return Err(DecodeError::unsupported(dir, "not a directory"));
        }
        // CDnet layout: the frames are in `input/`, beside `ROI.bmp` and `groundtruth/`.
        let cdnet = root.join("input");
        let mut files = if cdnet.is_dir() {
            list_frames(&cdnet, dir)?
        } else {
            Vec::new()
        };
        if files.is_empty() {
            files = list_frames(root, dir)?;
        }
        let first = files.first().ok_or_else(|| DecodeError::NoFrames {
            path: dir.to_owned(),
        })?;
        let (width, height) = reader(first)
            .and_then(|r| r.into_dimensions().map_err(|e| e.to_string()))
            .map_err(|why| {
                DecodeError::unsupported(dir, format!("first frame {}: {why}", first.display()))
            })?;
        roadwatch::frame::check_size(width, height).map_err(|e| {
            DecodeError::unsupported(dir, format!("first frame {}: {e}", first.display()))
        })?;
        Ok(Self {
            info: SourceInfo {
                path: dir.to_owned(),
                kind: SourceKind::ImageSequence,
                width,
                height,
                fps: Some(fps),
                frame_count: Some(files.len() as u64),
            },
            files,
            next: 0,
            fps,
        })
    }

    /// The frame files in the order they are read.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }
}

impl FrameSource for ImageSequence {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn next_frame(&mut self) -> Result<Option<SourceFrame>, DecodeError> {
        let Some(file) = self.files.get(self.next) else {
            return Ok(None);
        };
        let index = self.next as u64;
        self.next += 1;
        let corrupt = |why: String| DecodeError::CorruptFrame {
            path: self.info.path.clone(),
            index,
            why: format!("{}: {why}", file.display()),
        };
        let img = reader(file)
            .and_then(|r| r.decode().map_err(|e| e.to_string()))
            .map_err(corrupt)?;
        let (w, h) = (img.width(), img.height());
        if (w, h) != (self.info.width, self.info.height) {
            // A size change ends the stream: the caller must re-open (and re-size its buffers).
            self.next = self.files.len();
            return Err(DecodeError::SizeChanged {
                path: self.info.path.clone(),
                index,
                from: (self.info.width, self.info.height),
                to: (w, h),
            });
        }
        let rgb = img.into_rgb8();
        let image = RgbFrame::from_raw(w, h, rgb.into_raw()).map_err(|e| corrupt(e.to_string()))?;
        Ok(Some(SourceFrame {
            meta: FrameMeta {
                index,
                pts_seconds: index as f64 / self.fps,
            },
            image,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order() {
        let mut v = vec![
            "in10.jpg",
            "in2.jpg",
            "in1.jpg",
            "a.jpg",
            "in002.jpg",
            "in000001.jpg",
            "b1x.png",
        ];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            v,
            [
                "a.jpg",
                "b1x.png",
                "in000001.jpg",
                "in1.jpg",
                "in002.jpg",
                "in2.jpg",
                "in10.jpg"
            ]
        );
        assert_eq!(natural_cmp("x9", "x10"), Ordering::Less);
        assert_eq!(natural_cmp("x", "x1"), Ordering::Less);
        assert_eq!(
            natural_cmp("f99999999999999999999999", "f100000000000000000000000"),
            Ordering::Less
        );
    }
}
