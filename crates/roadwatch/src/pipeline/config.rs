//! The whole-pipeline config tree ([`PipelineConfig`]) and its config-file form.

use super::InputConfig;
use crate::background::BackgroundConfig;
use crate::calibration::{Calibration, CalibrationConfig};
use crate::castshadow::CastShadowConfig;
use crate::config::ConfigError;
use crate::count::CountingConfig;
use crate::detect::DetectionConfig;
use crate::dissimilarity::DissimilarityConfig;
use crate::ga::GaConfig;
use crate::illumination::IlluminationConfig;
use crate::matching::MatchingConfig;
use crate::measures::{MeasureContext, MeasuresConfig};
use crate::morphology::CleaningConfig;
use crate::segment::SegmentConfig;
use crate::smooth::FilterConfig;
use crate::softshadow::SoftShadowConfig;
use crate::threshold::ThresholdConfig;
use crate::track::TrackerConfig;
use crate::zones::{ZoneConfig, ZoneContext, validate_zones};
use serde::{Deserialize, Serialize};

/// Every parameter of the pipeline, one section per stage. Each section's defaults are documented
/// where the section is defined; the TOML config file maps onto this struct section by section.
///
/// The detection sections (steps 2, 3, 4-segmentation and 6) are one [`DetectionConfig`], whose
/// sections are written at the top level of the file (`[background]`, `[filter]`, ...) like the
/// others: serialized flattened, and read through the private file form `PipelineConfigFile`
/// (serde's `flatten` cannot deny unknown fields with their names, positions and the list of
/// expected ones, so reading goes through one flat struct that can, moved into this tree).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(from = "PipelineConfigFile")]
pub struct PipelineConfig {
    /// Processing scale of the input frames.
    pub input: InputConfig,
    /// Steps 2, 3, 4-segmentation and 6: background, filter, threshold, shadow, soft_shadow,
    /// cleaning, cast_shadow and segmentation sections.
    #[serde(flatten)]
    pub detection: DetectionConfig,
    /// Step 4: the dissimilarity coefficient (eq. 3 under eq. 4).
    pub dissimilarity: DissimilarityConfig,
    /// Step 4: the genetic algorithm that finds the transform of eq. 4.
    pub ga: GaConfig,
    /// Step 5: pairing of current and previous objects.
    pub matching: MatchingConfig,
    /// Tracks across frames (roadwatch addition over the paper's two levels).
    pub tracking: TrackerConfig,
    /// Counting lines (in input pixels).
    pub counting: CountingConfig,
    /// Camera calibration, image pixels to ground metres (none by default).
    pub calibration: CalibrationConfig,
    /// Traffic measures: intervals, speed bins, length classes, detection zones.
    pub measures: MeasuresConfig,
    /// Zones (`[[zones]]`, input pixels) for visits, occupancy, queues and turning movements
    /// (none by default).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub zones: Vec<ZoneConfig>,
}

impl PipelineConfig {
    /// Checks every section; errors name the keys as the config file spells them.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.input.validate()?;
        self.detection.validate()?;
        self.dissimilarity.validate()?;
        self.ga.validate()?;
        self.matching.validate()?;
        // The tracker names its keys `tracker.*`; the file's section is `[tracking]`.
        self.tracking
            .validate()
            .map_err(|e| e.in_section("tracker", "tracking"))?;
        self.counting.validate()?;
        let names: Vec<&str> = self
            .counting
            .lines
            .iter()
            .map(|l| l.name.as_str())
            .collect();
        Calibration::from_config(&self.calibration, &names)?;
        self.measures.validate()?;
        validate_zones(&self.zones)?;
        Ok(())
    }

    /// The traffic measures' context of this camera for frames of `frame_size` (input pixels):
    /// its calibration (checked), counting lines and measures settings.
    pub fn measure_context(&self, frame_size: (u32, u32)) -> Result<MeasureContext, ConfigError> {
        MeasureContext::new(
            &self.calibration,
            &self.counting.lines,
            &self.measures,
            frame_size,
        )
    }

    /// The zones' context for frames of `frame_size` (zones checked against it), `None` when no
    /// zone is configured.
    pub fn zone_context(&self, frame_size: (u32, u32)) -> Result<Option<ZoneContext>, ConfigError> {
        if self.zones.is_empty() {
            return Ok(None);
        }
        ZoneContext::new(&self.zones, self.measure_context(frame_size)?).map(Some)
    }
}

/// What a config file holds: every section at the top level, in [`PipelineConfig`]'s order
/// (deserialization only; unknown sections and keys are rejected with their name and position).
#[derive(Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct PipelineConfigFile {
    input: InputConfig,
    background: BackgroundConfig,
    filter: FilterConfig,
    threshold: ThresholdConfig,
    shadow: IlluminationConfig,
    soft_shadow: SoftShadowConfig,
    cleaning: CleaningConfig,
    cast_shadow: CastShadowConfig,
    segmentation: SegmentConfig,
    dissimilarity: DissimilarityConfig,
    ga: GaConfig,
    matching: MatchingConfig,
    tracking: TrackerConfig,
    counting: CountingConfig,
    calibration: CalibrationConfig,
    measures: MeasuresConfig,
    zones: Vec<ZoneConfig>,
}

impl From<PipelineConfigFile> for PipelineConfig {
    fn from(f: PipelineConfigFile) -> Self {
        Self {
            input: f.input,
            detection: DetectionConfig {
                background: f.background,
                filter: f.filter,
                threshold: f.threshold,
                shadow: f.shadow,
                soft_shadow: f.soft_shadow,
                cleaning: f.cleaning,
                cast_shadow: f.cast_shadow,
                segmentation: f.segmentation,
            },
            dissimilarity: f.dissimilarity,
            ga: f.ga,
            matching: f.matching,
            tracking: f.tracking,
            counting: f.counting,
            calibration: f.calibration,
            measures: f.measures,
            zones: f.zones,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracking_errors_name_the_file_section() {
        let mut cfg = PipelineConfig::default();
        cfg.tracking.velocity_smoothing = 2.0;
        let err = cfg.validate().unwrap_err().to_string();
        assert!(err.contains("`tracking.velocity_smoothing`"), "{err}");
        cfg.tracking.velocity_smoothing = 0.5;
        cfg.tracking.size_small_max_area_px = cfg.tracking.size_medium_max_area_px;
        let err = cfg.validate().unwrap_err().to_string();
        assert!(
            err.contains("`tracking.size_small_max_area_px`")
                && err.contains("below tracking.size_medium_max_area_px")
                && !err.contains("tracker."),
            "{err}"
        );
    }
}
