//! ChangeDetection.net 2014 sequence folders: `input/in000001.jpg`, `groundtruth/gt000001.png`,
//! `ROI.bmp`, `temporalROI.txt` (the first and last scored frame, 1-based).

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

/// One CDnet sequence folder.
#[derive(Debug, Clone)]
pub struct CdnetSequence {
    dir: PathBuf,
    name: String,
    roi: Plane<u8>,
    first_scored: u32,
    last_scored: u32,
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
        let text = std::fs::read_to_string(&troi_path).map_err(|e| CdnetError::Unreadable {
            path: troi_path.clone(),
            why: e.to_string(),
        })?;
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
        let roi = read_gray_image(&dir.join("ROI.bmp"))?;
        let name = dir
            .canonicalize()
            .ok()
            .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "sequence".to_string());
        Ok(Self {
            dir: dir.to_path_buf(),
            name,
            roi,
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

    /// The last frame number to process (the last scored one), 1-based.
    pub fn last_frame(&self) -> u32 {
        self.last_scored
    }

    /// Whether frame `index` (1-based) is inside the temporal ROI.
    pub fn is_scored(&self, index: u32) -> bool {
        (self.first_scored..=self.last_scored).contains(&index)
    }

    /// The scored frame numbers, 1-based.
    pub fn scored_frames(&self) -> std::ops::RangeInclusive<u32> {
        self.first_scored..=self.last_scored
    }

    /// Input frame `index` (1-based).
    pub fn input(&self, index: u32) -> Result<RgbFrame, CdnetError> {
        read_rgb_image(&self.dir.join("input").join(format!("in{index:06}.jpg")))
    }

    /// Ground-truth labels of frame `index` (1-based): 0, 50, 85, 170, 255.
    pub fn ground_truth(&self, index: u32) -> Result<Plane<u8>, CdnetError> {
        read_gray_image(
            &self
                .dir
                .join("groundtruth")
                .join(format!("gt{index:06}.png")),
        )
    }
}
