//! How input frames are prepared before the stages run: the processing scale (see
//! [`crate::pipeline`]'s module documentation).

use crate::config::{ConfigError, check_range};
use crate::resample::MAX_FACTOR;
use serde::{Deserialize, Serialize};

/// Default processing scale: [`ProcessingScale::Auto`] (roadwatch choice: the pipeline's pixel
/// defaults are calibrated for frames about 320-480 pixels wide, like the paper's; see
/// [`DEFAULT_AUTO_TARGET_WIDTH_PX`]).
pub const DEFAULT_SCALE: ProcessingScale = ProcessingScale::Auto;

/// Processed width [`ProcessingScale::Auto`] aims at, pixels (roadwatch choice: the top of the
/// 320-480 range the defaults were tuned on; 1920 -> factor 4, 480 px; 1280 -> 3, 426 px;
/// 640 -> 1).
pub const DEFAULT_AUTO_TARGET_WIDTH_PX: u32 = 480;

/// By how much frames are reduced before processing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(try_from = "ScaleRepr", into = "ScaleRepr")]
pub enum ProcessingScale {
    /// `f = clamp(round(width / 480), 1, 8)`: the integer factor that brings the width nearest
    /// [`DEFAULT_AUTO_TARGET_WIDTH_PX`] (1 up to 719 pixels, so 320x240 is processed as is).
    /// Written `"auto"` in config files.
    #[default]
    Auto,
    /// This factor, 1..=8 (1 = process at the input size). Written as an integer.
    Factor(u32),
}

/// Config-file form of [`ProcessingScale`]: `"auto"` or an integer.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum ScaleRepr {
    Name(String),
    Factor(u32),
}

impl TryFrom<ScaleRepr> for ProcessingScale {
    type Error = String;
    fn try_from(r: ScaleRepr) -> Result<Self, String> {
        match r {
            ScaleRepr::Name(s) if s == "auto" => Ok(Self::Auto),
            ScaleRepr::Name(s) => Err(format!(
                "unknown scale {s:?}: expected \"auto\" or a factor 1..=8"
            )),
            ScaleRepr::Factor(f) => Ok(Self::Factor(f)),
        }
    }
}

impl From<ProcessingScale> for ScaleRepr {
    fn from(s: ProcessingScale) -> Self {
        match s {
            ProcessingScale::Auto => ScaleRepr::Name("auto".into()),
            ProcessingScale::Factor(f) => ScaleRepr::Factor(f),
        }
    }
}

impl ProcessingScale {
    /// The factor used for frames `width` pixels wide.
    pub fn factor_for(&self, width: u32) -> u32 {
        match *self {
            Self::Auto => {
                let t = DEFAULT_AUTO_TARGET_WIDTH_PX;
                ((width + t / 2) / t).clamp(1, MAX_FACTOR)
            }
            Self::Factor(f) => f.clamp(1, MAX_FACTOR),
        }
    }
}

/// How input frames are prepared before the stages run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InputConfig {
    /// Processing scale: `"auto"` or an integer factor 1..=8 (module documentation).
    pub scale: ProcessingScale,
}

impl Default for InputConfig {
    fn default() -> Self {
        Self {
            scale: DEFAULT_SCALE,
        }
    }
}

impl InputConfig {
    /// Checks the factor's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if let ProcessingScale::Factor(f) = self.scale {
            check_range("input.scale", f, 1, MAX_FACTOR)?;
        }
        Ok(())
    }
}
