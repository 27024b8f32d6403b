//! ChangeDetection.net 2014 sequence folders: `input/in000001.jpg`, `groundtruth/gt000001.png`,
//! `ROI.bmp`, `temporalROI.txt` (the first and last scored frame, 1-based).
//!
//! The same layout with other numbering and formats is read too: SBI 2015 as published beside
//! FgSegNet numbers its frames from 0 and stores PNG (`input/in000000.png`, `groundtruth/gt000000.png`,
//! `temporalROI.txt` = `0 440` for 440 frames). Frame numbers here are the numbers in the file
//! names; the first input file found fixes the first number and the extension, and the scored range
//! is the temporal ROI cut to the frames present.

use image::ImageReader;
use roadwatch::{Mask, Plane, RgbFrame};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// A CDnet folder or one of its files is missing or unreadable.
#[derive(Debug, Error)]
pub enum CdnetError {
    /// A file or folder the layout needs is not there.
    #[error(
        "{path}: not found (a CDnet sequence has input/, groundtruth/, ROI.bmp and temporalROI.txt)"
    )]
    Missing {
        /// The missing path.
        path: PathBuf,
    },
    /// A file could not be read or decoded.
    #[error("{path}: {why}")]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        why: String,
    },
}

fn decode(path: &Path) -> Result<image::DynamicImage, CdnetError> {
    let unreadable = |why: String| CdnetError::Unreadable {
        path: path.to_path_buf(),
        why,
    };
    ImageReader::open(path)
        .map_err(|e| unreadable(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| unreadable(e.to_string()))?
        .decode()
        .map_err(|e| unreadable(e.to_string()))
}

/// Reads an image file as RGB.
pub fn read_rgb_image(path: &Path) -> Result<RgbFrame, CdnetError> {
    let img = decode(path)?.into_rgb8();
    let (w, h) = img.dimensions();
    RgbFrame::from_raw(w, h, img.into_raw()).map_err(|e| CdnetError::Unreadable {
        path: path.to_path_buf(),
        why: e.to_string(),
    })
}

/// Reads an image file as one 8-bit channel (grey).
pub fn read_gray_image(path: &Path) -> Result<Plane<u8>, CdnetError> {
    let img = decode(path)?.into_luma8();
    let (w, h) = img.dimensions();
    Plane::from_raw(w, h, img.into_raw()).map_err(|e| CdnetError::Unreadable {
        path: path.to_path_buf(),
        why: e.to_string(),
    })
}

/// Reads the mask `DIR/bin%06d.png` (CDnet's result naming) as 0/1.
pub fn read_mask(dir: &Path, index: u32) -> Result<Mask, CdnetError> {
    let g = read_gray_image(&dir.join(format!("bin{index:06}.png")))?;
    let (w, h) = g.size();
    let data = g
        .into_raw()
        .into_iter()
        .map(|v| u8::from(v >= 128))
        .collect();
    Plane::from_raw(w, h, data).map_err(|e| CdnetError::Unreadable {
        path: dir.to_path_buf(),
        why: e.to_string(),
    })
}

/// Largest `temporalROI.txt` read, bytes (two frame numbers; the cap keeps a wrong file, or
/// `/dev/zero`, from being read whole).
const MAX_TEMPORAL_ROI_BYTES: u64 = 4096;

/// A short text file, at most [`MAX_TEMPORAL_ROI_BYTES`].
fn read_small_text(path: &Path) -> Result<String, CdnetError> {
    use std::io::Read;
    let unreadable = |why: String| CdnetError::Unreadable {
        path: path.to_path_buf(),
        why,
    };
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_TEMPORAL_ROI_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| unreadable(e.to_string()))?;
    if bytes.len() as u64 > MAX_TEMPORAL_ROI_BYTES {
        return Err(unreadable(format!(
            "larger than {MAX_TEMPORAL_ROI_BYTES} bytes; it holds two frame numbers"
        )));
    }
    String::from_utf8(bytes).map_err(|e| unreadable(e.to_string()))
}

/// One CDnet sequence folder.
#[derive(Debug, Clone)]
pub struct CdnetSequence {
    dir: PathBuf,
    name: String,
    roi: Plane<u8>,
    /// Number of the first input file (1 in CDnet, 0 in SBI).
    first_frame: u32,
    /// Extension of the input files (`jpg` in CDnet, `png` in SBI).
    input_ext: &'static str,
    first_scored: u32,
    last_scored: u32,
}

/// Input extensions tried, in order.
const INPUT_EXTENSIONS: [&str; 2] = ["jpg", "png"];

/// The first and last frame numbers and the extension of `input/in%06d.EXT`: the first number is
/// 0 or 1, the frames run on without a gap.
fn input_frames(input: &Path) -> Result<(u32, u32, &'static str), CdnetError> {
    let path = |i: u32, ext: &str| input.join(format!("in{i:06}.{ext}"));
    for ext in INPUT_EXTENSIONS {
        for first in [0, 1] {
            if path(first, ext).is_file() {
                let mut last = first;
                while path(last + 1, ext).is_file() {
                    last += 1;
                }
                return Ok((first, last, ext));
            }
        }
    }
    Err(CdnetError::Missing {
        path: input.join("in000001.jpg"),
    })
}

impl CdnetSequence {
    /// Opens the folder, reading its ROI and temporal ROI.
    pub fn open(dir: &Path) -> Result<Self, CdnetError> {
        for sub in ["input", "groundtruth", "ROI.bmp", "temporalROI.txt"] {
            let p = dir.join(sub);
            if !p.exists() {
                return Err(CdnetError::Missing { path: p });
            }
        }
        let troi_path = dir.join("temporalROI.txt");
        let text = read_small_text(&troi_path)?;
        let nums: Vec<u32> = text
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .collect();
        let [first_scored, last_scored] = nums[..] else {
            return Err(CdnetError::Unreadable {
                path: troi_path,
                why: format!("expected two frame numbers, found {text:?}"),
            });
        };
        let (first_frame, last_frame, input_ext) = input_frames(&dir.join("input"))?;
        let (first_scored, last_scored) =
            (first_scored.max(first_frame), last_scored.min(last_frame));
        if first_scored > last_scored {
            return Err(CdnetError::Unreadable {
                path: troi_path,
                why: format!(
                    "the temporal ROI {} holds no frame of input/ (frames {first_frame}..={last_frame}): nothing would be scored",
                    text.trim()
                ),
            });
        }
        let roi_path = dir.join("ROI.bmp");
        let roi = read_gray_image(&roi_path)?;
        if roi.as_raw().iter().all(|&v| v == 0) {
            return Err(CdnetError::Unreadable {
                path: roi_path,
                why: "the ROI is all black: no pixel would be scored".to_string(),
            });
        }
        let name = dir
            .canonicalize()
            .ok()
            .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "sequence".to_string());
        Ok(Self {
            dir: dir.to_path_buf(),
            name,
            roi,
            first_frame,
            input_ext,
            first_scored,
            last_scored,
        })
    }

    /// The folder's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The spatial region of interest (non-zero = scored).
    pub fn roi(&self) -> &Plane<u8> {
        &self.roi
    }

    /// The frame numbers to process: from the first input file to the last scored frame.
    pub fn frames(&self) -> std::ops::RangeInclusive<u32> {
        self.first_frame..=self.last_scored
    }

    /// Whether frame `index` (its file number) is inside the temporal ROI.
    pub fn is_scored(&self, index: u32) -> bool {
        (self.first_scored..=self.last_scored).contains(&index)
    }

    /// The scored frame numbers (file numbers).
    pub fn scored_frames(&self) -> std::ops::RangeInclusive<u32> {
        self.first_scored..=self.last_scored
    }

    /// Input frame `index` (its file number).
    pub fn input(&self, index: u32) -> Result<RgbFrame, CdnetError> {
        let name = format!("in{index:06}.{}", self.input_ext);
        read_rgb_image(&self.dir.join("input").join(name))
    }

    /// Ground-truth labels of frame `index` (its file number): 0, 50, 85, 170, 255.
    pub fn ground_truth(&self, index: u32) -> Result<Plane<u8>, CdnetError> {
        read_gray_image(
            &self
                .dir
                .join("groundtruth")
                .join(format!("gt{index:06}.png")),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sequence folder with `n` frames numbered from `first`, in `ext`, and the temporal ROI `troi`.
    fn folder(first: u32, n: u32, ext: &str, troi: &str) -> tempfile::TempDir {
        let dir = tempfile::tempdir().expect("tempdir");
        for sub in ["input", "groundtruth"] {
            std::fs::create_dir(dir.path().join(sub)).expect("mkdir");
        }
        let img = image::RgbImage::from_pixel(4, 3, image::Rgb([9, 8, 7]));
        for i in first..first + n {
            img.save(dir.path().join(format!("input/in{i:06}.{ext}")))
                .expect("frame");
            image::GrayImage::from_pixel(4, 3, image::Luma([255]))
                .save(dir.path().join(format!("groundtruth/gt{i:06}.png")))
                .expect("gt");
        }
        image::GrayImage::from_pixel(4, 3, image::Luma([255]))
            .save(dir.path().join("ROI.bmp"))
            .expect("roi");
        std::fs::write(dir.path().join("temporalROI.txt"), troi).expect("troi");
        dir
    }

    #[test]
    fn cdnet_layout_is_one_based_jpeg() {
        let dir = folder(1, 5, "jpg", "3 5");
        let seq = CdnetSequence::open(dir.path()).expect("opens");
        assert_eq!(seq.frames(), 1..=5);
        assert_eq!(seq.scored_frames(), 3..=5);
        assert!(!seq.is_scored(2));
        assert_eq!(seq.input(1).expect("frame 1").size(), (4, 3));
    }

    #[test]
    fn sbi_layout_is_zero_based_png_and_the_scored_range_is_cut_to_the_files() {
        // SBI writes `0 440` for frames 0..=439.
        let dir = folder(0, 4, "png", "0 4");
        let seq = CdnetSequence::open(dir.path()).expect("opens");
        assert_eq!(seq.frames(), 0..=3);
        assert_eq!(seq.scored_frames(), 0..=3);
        assert_eq!(seq.input(0).expect("frame 0").as_raw()[..3], [9, 8, 7]);
        assert_eq!(seq.ground_truth(3).expect("gt 3").as_raw()[0], 255);
    }

    #[test]
    fn a_temporal_roi_outside_the_frames_is_an_error() {
        for troi in ["7 9", "4 2", "0 0"] {
            let dir = folder(1, 5, "jpg", troi);
            let err = CdnetSequence::open(dir.path()).expect_err(troi);
            let msg = err.to_string();
            assert!(
                msg.contains("temporalROI.txt") && msg.contains("holds no frame"),
                "{msg}"
            );
        }
    }

    #[test]
    fn an_all_black_roi_is_an_error() {
        let dir = folder(1, 3, "jpg", "1 3");
        image::GrayImage::from_pixel(4, 3, image::Luma([0]))
            .save(dir.path().join("ROI.bmp"))
            .expect("roi");
        let err = CdnetSequence::open(dir.path()).expect_err("black roi");
        assert!(err.to_string().contains("all black"), "{err}");
    }

    #[test]
    fn an_endless_temporal_roi_is_refused() {
        let dir = folder(1, 3, "jpg", "1 3");
        std::fs::write(dir.path().join("temporalROI.txt"), " ".repeat(10_000)).expect("troi");
        let err = CdnetSequence::open(dir.path()).expect_err("big troi");
        assert!(err.to_string().contains("larger than"), "{err}");
    }

    #[test]
    fn a_folder_without_input_frames_names_the_first_expected_file() {
        let dir = folder(1, 0, "jpg", "1 2");
        let err = CdnetSequence::open(dir.path()).expect_err("no frames");
        assert!(err.to_string().contains("in000001.jpg"), "{err}");
    }
}
