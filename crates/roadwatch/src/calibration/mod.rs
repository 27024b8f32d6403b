//! Camera calibration: from image pixels to metres on the road.
//!
//! Two forms, chosen in the `[calibration]` section of the config ([`CalibrationConfig`]):
//! - **points**: four or more image points with their ground coordinates in metres (any planar
//!   frame: e.g. `X` across the road, `Y` along it). They give a [`Homography`] by the normalised
//!   direct linear transform (Hartley normalisation, least squares beyond four points); the fit
//!   reports its reprojection error in pixels ([`GroundCalibration`]) and rejects a set with a
//!   repeated point, three collinear points out of four, or an ill-conditioned system
//!   ([`MAX_CONDITION`]) with a [`CalibrationError`]. This gives ground positions, hence speeds
//!   and lengths.
//! - **two lines a known distance apart** (`lines_distance_m`): the time a vehicle takes from one
//!   counting line to the other gives its speed. It gives metres along the direction of travel
//!   between those two lines only, so **speed but not length** (nor ground tracks, occupancy or
//!   gaps from lengths): those stay absent.
//!
//! Without a `[calibration]` section nothing metric is measured: speeds and lengths are `None`,
//! never guessed from a pixel scale.

mod homography;
#[cfg(test)]
mod tests;

pub use homography::{Homography, MAX_CONDITION, MIN_TRIANGLE_FRACTION};

use crate::config::ConfigError;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// One calibration point: where a ground point is in the image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationPoint {
    /// Image position `[x, y]`, input pixels.
    pub image: [f64; 2],
    /// Ground position `[X, Y]`, metres.
    pub ground: [f64; 2],
}

/// The `[calibration]` section: `points = [{ image = [x, y], ground = [X, Y] }, ...]` (four or
/// more), or `lines_distance_m` with the two counting lines `lines` (by default the first two).
/// Empty by default: no calibration.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationConfig {
    /// Image-to-ground correspondences.
    pub points: Vec<CalibrationPoint>,
    /// Distance between two counting lines along the direction of travel, metres.
    pub lines_distance_m: Option<f64>,
    /// Names of the two lines `lines_distance_m` is measured between (default: the first two
    /// counting lines).
    pub lines: Vec<String>,
}

/// Smallest accepted distance between two calibrated lines, metres.
pub const MIN_LINES_DISTANCE_M: f64 = 0.5;

/// Why a set of calibration points gives no usable homography.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CalibrationError {
    /// Fewer than four points.
    #[error("calibration.points: {0} points given, a homography needs at least 4")]
    TooFewPoints(usize),
    /// A coordinate is NaN or infinite.
    #[error("calibration.points[{0}]: a coordinate is not finite")]
    NonFinite(usize),
    /// Two points are the same.
    #[error("calibration.points[{i}] and [{j}] have the same {which} position")]
    Repeated {
        /// `image` or `ground`.
        which: &'static str,
        /// First point.
        i: usize,
        /// Second point.
        j: usize,
    },
    /// Three of four points lie on one line.
    #[error(
        "calibration.points[{}], [{}] and [{}] are collinear in the {which}: with four points no three may lie on one line (add a point or move one)",
        points[0], points[1], points[2]
    )]
    Collinear {
        /// `image` or `ground`.
        which: &'static str,
        /// The three points.
        points: [usize; 3],
    },
    /// The normalised system does not determine the homography.
    #[error(
        "calibration.points: the system is ill-conditioned (condition number {condition:.3e} above {MAX_CONDITION:e}); spread the points over the road and check their coordinates"
    )]
    IllConditioned {
        /// Condition number found.
        condition: f64,
    },
    /// The fitted homography cannot be inverted (or maps a point to infinity).
    #[error("calibration.points: the fitted homography is singular")]
    Singular,
}

impl From<CalibrationError> for ConfigError {
    fn from(e: CalibrationError) -> Self {
        ConfigError::invalid("calibration", e.to_string())
    }
}

/// A fitted point calibration: the homography both ways and how well it fits its points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundCalibration {
    /// Image pixels to ground metres.
    pub to_ground: Homography,
    /// Ground metres to image pixels.
    pub to_image: Homography,
    /// Mean distance in pixels between each image point and its ground point mapped back.
    pub mean_error_px: f64,
    /// Largest such distance, pixels.
    pub max_error_px: f64,
    /// Condition number of the normalised system (see [`MAX_CONDITION`]).
    pub condition: f64,
    /// One calibration point's image position (on the ground side of the horizon).
    pub reference: [f64; 2],
}

impl GroundCalibration {
    /// Fits the homography of `points`; see the module docs for the checks.
    pub fn fit(points: &[CalibrationPoint]) -> Result<Self, CalibrationError> {
        if points.len() < 4 {
            return Err(CalibrationError::TooFewPoints(points.len()));
        }
        for (i, p) in points.iter().enumerate() {
            if !p.image.iter().chain(&p.ground).all(|v| v.is_finite()) {
                return Err(CalibrationError::NonFinite(i));
            }
        }
        let image: Vec<[f64; 2]> = points.iter().map(|p| p.image).collect();
        let ground: Vec<[f64; 2]> = points.iter().map(|p| p.ground).collect();
        homography::check_spread(&image, "image")?;
        homography::check_spread(&ground, "ground")?;
        let (to_ground, condition) = homography::dlt(&image, &ground)?;
        let to_image = to_ground.inverse().ok_or(CalibrationError::Singular)?;
        let mut sum = 0.0;
        let mut max = 0.0f64;
        for p in points {
            let back = to_image.apply(p.ground).ok_or(CalibrationError::Singular)?;
            let e = ((back[0] - p.image[0]).powi(2) + (back[1] - p.image[1]).powi(2)).sqrt();
            sum += e;
            max = max.max(e);
        }
        Ok(Self {
            to_ground,
            to_image,
            mean_error_px: sum / points.len() as f64,
            max_error_px: max,
            condition,
            reference: points[0].image,
        })
    }

    /// Ground position in metres of image point `p`; `None` at or above the horizon.
    pub fn ground(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        if !self.to_ground.same_side(p, self.reference) {
            return None;
        }
        self.to_ground.apply(p)
    }

    /// Image position of ground point `g`, pixels.
    pub fn image(&self, g: [f64; 2]) -> Option<[f64; 2]> {
        self.to_image.apply(g)
    }
}

/// A usable calibration, made from a [`CalibrationConfig`] by [`Calibration::from_config`].
#[derive(Debug, Clone, PartialEq)]
pub enum Calibration {
    /// Image points to ground metres: speeds, lengths, tracks.
    Ground(GroundCalibration),
    /// Two counting lines a known distance apart: speeds only.
    Lines {
        /// First line's name.
        from: String,
        /// Second line's name.
        to: String,
        /// Distance between them along the direction of travel, metres.
        distance_m: f64,
    },
}

impl Calibration {
    /// The calibration the config describes, `Ok(None)` when it describes none. `line_names` are
    /// the counting lines' names, in order (for `lines_distance_m`).
    pub fn from_config(
        cfg: &CalibrationConfig,
        line_names: &[&str],
    ) -> Result<Option<Self>, ConfigError> {
        match (cfg.points.is_empty(), cfg.lines_distance_m) {
            (true, None) => {
                if !cfg.lines.is_empty() {
                    return Err(ConfigError::invalid(
                        "calibration.lines",
                        "names lines but `lines_distance_m` is not given",
                    ));
                }
                Ok(None)
            }
            (false, Some(_)) => Err(ConfigError::invalid(
                "calibration",
                "give either `points` or `lines_distance_m`, not both",
            )),
            (false, None) => Ok(Some(Calibration::Ground(GroundCalibration::fit(
                &cfg.points,
            )?))),
            (true, Some(d)) => {
                if !(d.is_finite() && d >= MIN_LINES_DISTANCE_M) {
                    return Err(ConfigError::invalid(
                        "calibration.lines_distance_m",
                        format!("{d} is not a distance of at least {MIN_LINES_DISTANCE_M} m"),
                    ));
                }
                let (from, to) = match cfg.lines.as_slice() {
                    [] if line_names.len() >= 2 => (line_names[0], line_names[1]),
                    [] => {
                        return Err(ConfigError::invalid(
                            "calibration.lines_distance_m",
                            format!(
                                "needs two counting lines, the config has {}",
                                line_names.len()
                            ),
                        ));
                    }
                    [a, b] => (a.as_str(), b.as_str()),
                    other => {
                        return Err(ConfigError::invalid(
                            "calibration.lines",
                            format!("names {} lines, it needs exactly 2", other.len()),
                        ));
                    }
                };
                for name in [from, to] {
                    if !line_names.contains(&name) {
                        return Err(ConfigError::invalid(
                            "calibration.lines",
                            format!("`{name}` is not a counting line"),
                        ));
                    }
                }
                if from == to {
                    return Err(ConfigError::invalid(
                        "calibration.lines",
                        "the two lines must differ",
                    ));
                }
                Ok(Some(Calibration::Lines {
                    from: from.to_string(),
                    to: to.to_string(),
                    distance_m: d,
                }))
            }
        }
    }

    /// The point calibration, if this is one.
    pub fn ground(&self) -> Option<&GroundCalibration> {
        match self {
            Calibration::Ground(g) => Some(g),
            Calibration::Lines { .. } => None,
        }
    }
}
