//! Traffic measures from tracks and counted crossings: per vehicle (ground track, spot speeds,
//! mean speed, length, length class; [`measure_vehicle`]) and per line, lane, direction and
//! interval (volume, flow, speeds, classes, headways, gaps, occupancy; per day the peak hour;
//! [`aggregate`]). Pure: the run's sink feeds it a track's boxes when the track ends.
//!
//! Everything metric needs a calibration ([`crate::calibration`]); without one, speeds, lengths,
//! classes, gaps and occupancy are `None`, never guessed. Volumes and time headways need none.
//!
//! The **reference point** of a vehicle is the bottom centre of its box: the point of the box
//! nearest the camera, and the one point of it that lies on the road (the box's top is the roof,
//! above the ground), so it is the one a homography of the ground plane maps to the right place.
//! For a vehicle driving towards the camera it is the front, driving away the rear; headways are
//! measured with it (front to front, or rear to rear).

mod accumulate;
mod collect;
mod footprint;
mod interval;
mod robust;
#[cfg(test)]
mod tests;
mod vehicle;

pub use accumulate::IntervalAccumulator;
pub use collect::{HOLD_BACK_S, MeasureCollector};
pub use interval::{IntervalReport, IntervalRow, PeakHour, aggregate};
pub use robust::{percentile, theil_sen};
pub use vehicle::{GroundPoint, SpotSpeed, TrackPoint, VehicleMeasure, measure_vehicle};

use crate::calibration::{Calibration, CalibrationConfig};
use crate::config::{ConfigError, check_range};
use crate::count::CountingLine;
use serde::{Deserialize, Serialize};

/// Default aggregation interval, seconds: 15 minutes, the period count data is exchanged in
/// (FHWA *Traffic Monitoring Guide*, 2022, section 3; the peak hour factor is defined on it).
pub const DEFAULT_INTERVAL_S: f64 = 900.0;
/// Default speed-bin edges, km/h (roadwatch choice: 10 km/h bins over urban and rural limits up
/// to motorway speeds; a last open bin above the last edge).
pub const DEFAULT_SPEED_BINS_KMH: [f64; 8] = [0.0, 30.0, 50.0, 60.0, 70.0, 90.0, 110.0, 130.0];
/// Default length of a lane's detection zone along the road, metres: a loop detector's 6 ft
/// (1.83 m) rounded up to 2 m (roadwatch choice).
pub const DEFAULT_ZONE_LENGTH_M: f64 = 2.0;
/// Default half width of the time window around a crossing that its spot speed is fitted over,
/// seconds (roadwatch choice: 25 frames at 25 fps, enough to average out a pixel of jitter).
pub const DEFAULT_SPOT_WINDOW_S: f64 = 0.5;

/// A length class: vehicles up to `max_m` (and above the previous class's limit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LengthClass {
    /// Class name.
    pub name: String,
    /// Upper limit, metres (exclusive); `None` for the last, open class.
    pub max_m: Option<f64>,
}

/// The default length classes: the four-bin scheme recommended for US states by Hallenbeck et al.,
/// *Length-Based Vehicle Classification Schemes and Length Bin Boundaries*, Transportation
/// Research Record 2339 (2013), pp. 19-29, adopted by the FHWA *Traffic Monitoring Guide*:
/// motorcycles below 7 ft (2.13 m), short vehicles 7-21.5 ft (to 6.55 m, cars, pick-ups, vans),
/// medium 21.5-49 ft (to 14.94 m, single-unit trucks, buses), long above 49 ft (combinations).
pub fn default_length_classes() -> Vec<LengthClass> {
    [
        ("motorcycle", Some(2.13)),
        ("short", Some(6.55)),
        ("medium", Some(14.94)),
        ("long", None),
    ]
    .into_iter()
    .map(|(name, max_m)| LengthClass {
        name: name.to_string(),
        max_m,
    })
    .collect()
}

/// The `[measures]` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MeasuresConfig {
    /// Aggregation interval, seconds of stream time.
    pub interval_s: f64,
    /// Speed-bin edges, km/h, increasing; bin `k` is `[edge k, edge k+1)`, the last is open.
    pub speed_bins_kmh: Vec<f64>,
    /// Length classes in increasing order of their limits, the last open.
    pub length_classes: Vec<LengthClass>,
    /// Length of a lane's detection zone along the road, centred on the line, metres.
    pub zone_length_m: f64,
    /// Half width of the spot-speed window, seconds.
    pub spot_window_s: f64,
}

impl Default for MeasuresConfig {
    fn default() -> Self {
        Self {
            interval_s: DEFAULT_INTERVAL_S,
            speed_bins_kmh: DEFAULT_SPEED_BINS_KMH.to_vec(),
            length_classes: default_length_classes(),
            zone_length_m: DEFAULT_ZONE_LENGTH_M,
            spot_window_s: DEFAULT_SPOT_WINDOW_S,
        }
    }
}

impl MeasuresConfig {
    /// Checks ranges and orders; field names are prefixed `measures.`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("measures.interval_s", self.interval_s, 1.0, 86_400.0)?;
        check_range("measures.zone_length_m", self.zone_length_m, 0.0, 100.0)?;
        check_range("measures.spot_window_s", self.spot_window_s, 0.04, 10.0)?;
        if self.speed_bins_kmh.is_empty()
            || !self.speed_bins_kmh.iter().all(|v| v.is_finite())
            || self.speed_bins_kmh.windows(2).any(|w| w[0] >= w[1])
        {
            return Err(ConfigError::invalid(
                "measures.speed_bins_kmh",
                "needs one or more finite edges in increasing order",
            ));
        }
        let n = self.length_classes.len();
        if n == 0 {
            return Err(ConfigError::invalid(
                "measures.length_classes",
                "needs at least one class",
            ));
        }
        let mut prev = 0.0;
        for (i, c) in self.length_classes.iter().enumerate() {
            let field = format!("measures.length_classes[{i}]");
            if c.name.trim().is_empty() {
                return Err(ConfigError::invalid(field, "a class needs a name"));
            }
            match (c.max_m, i + 1 == n) {
                (None, true) => {}
                (None, false) => {
                    return Err(ConfigError::invalid(
                        format!("{field}.max_m"),
                        "only the last class may be open (no max_m)",
                    ));
                }
                (Some(m), _) if !(m.is_finite() && m > prev) => {
                    return Err(ConfigError::invalid(
                        format!("{field}.max_m"),
                        format!("{m} must be finite and above the previous limit ({prev})"),
                    ));
                }
                (Some(m), _) => prev = m,
            }
        }
        Ok(())
    }

    /// The class of a vehicle `length_m` long (a length beyond a closed last class gets none).
    pub fn class_of(&self, length_m: f64) -> Option<&str> {
        self.length_classes
            .iter()
            .find(|c| c.max_m.is_none_or(|m| length_m < m))
            .map(|c| c.name.as_str())
    }

    /// The speed bin of `kmh` (index into [`MeasuresConfig::speed_bins_kmh`]); `None` below the
    /// first edge.
    pub fn speed_bin(&self, kmh: f64) -> Option<usize> {
        let k = self.speed_bins_kmh.partition_point(|&e| e <= kmh);
        k.checked_sub(1)
    }

    /// Names of the speed bins, e.g. `30-50` and `130+`.
    pub fn speed_bin_names(&self) -> Vec<String> {
        let e = &self.speed_bins_kmh;
        (0..e.len())
            .map(|k| match e.get(k + 1) {
                Some(hi) => format!("{}-{}", e[k], hi),
                None => format!("{}+", e[k]),
            })
            .collect()
    }
}

/// What the measures are computed with: the calibration, the counting lines and the frame size.
#[derive(Debug, Clone)]
pub struct MeasureContext {
    /// The calibration, if any.
    pub calibration: Option<Calibration>,
    /// The counting lines, input pixels.
    pub lines: Vec<CountingLine>,
    /// The measures settings.
    pub config: MeasuresConfig,
    /// Frame `(width, height)`, input pixels: boxes touching its border are cut by it and are
    /// left out of positions and lengths.
    pub frame_size: (u32, u32),
}

impl MeasureContext {
    /// The context of a camera's `calibration` (checked against the names of its counting
    /// `lines`), its `lines` and `measures` settings, for frames of `frame_size` (the pipeline's
    /// `PipelineConfig::measure_context` builds it from a whole config).
    pub fn new(
        calibration: &CalibrationConfig,
        lines: &[CountingLine],
        measures: &MeasuresConfig,
        frame_size: (u32, u32),
    ) -> Result<Self, ConfigError> {
        let names: Vec<&str> = lines.iter().map(|l| l.name.as_str()).collect();
        Ok(Self {
            calibration: Calibration::from_config(calibration, &names)?,
            lines: lines.to_vec(),
            config: measures.clone(),
            frame_size,
        })
    }
}

/// Metres per second to kilometres per hour.
pub const MPS_TO_KMH: f64 = 3.6;
