//! Zones and turning movements (issue 10, point 4): named polygons in the image, and from the
//! tracks that pass through them, per vehicle the zones it entered and left with frame, time and
//! dwell ([`ZoneVisit`]); per zone and interval the occupancy and the queue ([`ZoneInterval`]);
//! and the origin-destination matrix per interval and class ([`OdMovement`]). Pure: the run's
//! sinks feed a [`ZoneCollector`] the frame reports.
//!
//! A vehicle is in a zone when its **reference point** is: the bottom centre of its box, where
//! it meets the road, the same point the traffic measures use
//! ([`crate::measures::TrackPoint::reference`]). Boxes cut by the frame's left, right or bottom
//! border are left out (their bottom centre is not where the vehicle meets the road), as the
//! measures leave them out of positions.
//!
//! **Origin and destination.** A track's visits are taken in time order; its origin is the zone
//! of its first visit, its destination the zone of its last visit to another zone. A track seen
//! in one zone only (or in none) is not a movement. A movement is counted in the interval in
//! which the vehicle entered its origin, under the length class of the vehicle
//! ([`crate::measures::measure_vehicle`] over its whole track; `unclassified` without a point
//! calibration or when its length could not be measured).

mod collect;
mod occupancy;
mod od;
mod polygon;
#[cfg(test)]
mod tests;
mod visits;

pub use collect::{ZoneCollector, ZoneReport};
pub use occupancy::ZoneInterval;
pub use od::{OdMovement, Trip, UNCLASSIFIED, od_matrix, trip};
pub use polygon::Polygon;
pub use visits::{ZoneSample, ZoneVisit, track_visits};

use crate::config::ConfigError;
use crate::measures::MeasureContext;
use serde::{Deserialize, Serialize};

/// Most zones a config may have (the counting lines' limit, `count::MAX_LINES`: every zone is
/// tested against every tracked vehicle in every frame).
pub const MAX_ZONES: usize = 256;
/// Most vertices of one zone (roadwatch choice: a junction's approach is a handful; the
/// simplicity check is quadratic in them).
pub const MAX_ZONE_POINTS: usize = 64;

/// One `[[zones]]` entry: a name and a polygon in image pixels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZoneConfig {
    /// Zone name, unique among the zones.
    pub name: String,
    /// Vertices `[x, y]` in order, input pixels; at least three, a simple polygon.
    pub points: Vec<[f64; 2]>,
}

/// Checks the number of zones (at most [`MAX_ZONES`]), names (non-empty, unique) and polygons
/// (3 to [`MAX_ZONE_POINTS`] finite vertices, simple). Field names in errors are `zones[i]...`.
pub fn validate_zones(zones: &[ZoneConfig]) -> Result<(), ConfigError> {
    if zones.len() > MAX_ZONES {
        return Err(ConfigError::invalid(
            "zones",
            format!("{} zones; at most {MAX_ZONES} are allowed", zones.len()),
        ));
    }
    let mut names = std::collections::HashSet::with_capacity(zones.len());
    for (i, z) in zones.iter().enumerate() {
        let field = format!("zones[{i}]");
        if z.name.trim().is_empty() {
            return Err(ConfigError::invalid(
                format!("{field}.name"),
                "a zone needs a name",
            ));
        }
        if !names.insert(z.name.as_str()) {
            return Err(ConfigError::invalid(
                format!("{field}.name"),
                format!("zone name `{}` is used twice", z.name),
            ));
        }
        let points = format!("{field}.points");
        let n = z.points.len();
        if !(3..=MAX_ZONE_POINTS).contains(&n) {
            return Err(ConfigError::invalid(
                points,
                format!(
                    "zone `{}` has {n} points; a zone needs 3 to {MAX_ZONE_POINTS}",
                    z.name
                ),
            ));
        }
        if let Some(p) = z.points.iter().find(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(ConfigError::invalid(
                points,
                format!("zone `{}` point [{}, {}] is not finite", z.name, p[0], p[1]),
            ));
        }
        if !Polygon::new(z.points.clone()).is_simple() {
            return Err(ConfigError::invalid(
                points,
                format!(
                    "zone `{}` is not a simple polygon (its edges cross or touch, a point repeats, \
                     or it has no area)",
                    z.name
                ),
            ));
        }
    }
    Ok(())
}

/// Checks that every zone's points lie within a `width` x `height` frame (`0 <= x <= width`,
/// `0 <= y <= height`); the error names the zone.
pub fn validate_zones_in_frame(
    zones: &[ZoneConfig],
    width: u32,
    height: u32,
) -> Result<(), ConfigError> {
    let (w, h) = (width as f64, height as f64);
    for (i, z) in zones.iter().enumerate() {
        for (k, p) in z.points.iter().enumerate() {
            if !(p[0] >= 0.0 && p[0] <= w && p[1] >= 0.0 && p[1] <= h) {
                return Err(ConfigError::invalid(
                    format!("zones[{i}].points[{k}]"),
                    format!(
                        "zone `{}` point [{}, {}] is outside the {width}x{height} frame",
                        z.name, p[0], p[1]
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// A checked zone.
#[derive(Debug, Clone, PartialEq)]
pub struct Zone {
    /// Name.
    pub name: String,
    /// Polygon, input pixels.
    pub polygon: Polygon,
}

/// What zones are measured with: the zones and the measures' context (calibration, interval,
/// length classes, frame size).
#[derive(Debug, Clone)]
pub struct ZoneContext {
    /// The zones, in config order.
    pub zones: Vec<Zone>,
    /// The measures' context.
    pub measures: MeasureContext,
}

impl ZoneContext {
    /// The context of `zones` (validated, and against `measures.frame_size`) measured with
    /// `measures`.
    pub fn new(zones: &[ZoneConfig], measures: MeasureContext) -> Result<Self, ConfigError> {
        validate_zones(zones)?;
        let (w, h) = measures.frame_size;
        validate_zones_in_frame(zones, w, h)?;
        Ok(Self {
            zones: zones
                .iter()
                .map(|z| Zone {
                    name: z.name.clone(),
                    polygon: Polygon::new(z.points.clone()),
                })
                .collect(),
            measures,
        })
    }

    /// The indices of the zones containing image point `p`.
    pub fn zones_at(&self, p: [f64; 2]) -> impl Iterator<Item = usize> + '_ {
        self.zones
            .iter()
            .enumerate()
            .filter(move |(_, z)| z.polygon.contains(p))
            .map(|(i, _)| i)
    }
}
