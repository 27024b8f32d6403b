//! The origin-destination (turning movement) matrix: per track its trip from its first zone to
//! the last other zone it visited, counted per interval and class.

use super::ZoneVisit;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The class of a movement whose vehicle has no length class.
pub const UNCLASSIFIED: &str = "unclassified";

/// One vehicle's movement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trip {
    /// Track id.
    pub track_id: u64,
    /// Zone of the first visit.
    pub origin: String,
    /// Zone of the last visit to a zone other than the origin.
    pub destination: String,
    /// When the vehicle entered its origin, seconds.
    pub start_s: f64,
    /// Length class, or [`UNCLASSIFIED`].
    pub class: String,
}

/// One cell of the matrix: vehicles of one class from one zone to another in one interval.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OdMovement {
    /// Start of the interval, seconds of stream time (a multiple of the interval).
    pub start_s: f64,
    /// End of the interval, seconds.
    pub end_s: f64,
    /// Origin zone.
    pub origin: String,
    /// Destination zone.
    pub destination: String,
    /// Length class, or [`UNCLASSIFIED`].
    pub class: String,
    /// Vehicles.
    pub count: u64,
}

/// The trip of a track from its `visits` (sorted by entry time): the first visit's zone to the
/// zone of the last visit elsewhere; `None` when it visited fewer than two zones.
pub fn trip(visits: &[ZoneVisit], class: Option<&str>) -> Option<Trip> {
    let first = visits.first()?;
    let last = visits.iter().rev().find(|v| v.zone != first.zone)?;
    Some(Trip {
        track_id: first.track_id,
        origin: first.zone.clone(),
        destination: last.zone.clone(),
        start_s: first.enter_s,
        class: class.unwrap_or(UNCLASSIFIED).to_string(),
    })
}

/// The non-empty cells of the matrix of `trips` over intervals of `interval_s`, sorted by
/// interval, origin, destination and class.
pub fn od_matrix(trips: &[Trip], interval_s: f64) -> Vec<OdMovement> {
    let mut cells: BTreeMap<(i64, &str, &str, &str), u64> = BTreeMap::new();
    for t in trips {
        let k = (t.start_s / interval_s).floor() as i64;
        *cells
            .entry((k, &t.origin, &t.destination, &t.class))
            .or_default() += 1;
    }
    cells
        .into_iter()
        .map(|((k, o, d, c), count)| OdMovement {
            start_s: k as f64 * interval_s,
            end_s: (k + 1) as f64 * interval_s,
            origin: o.to_string(),
            destination: d.to_string(),
            class: c.to_string(),
            count,
        })
        .collect()
}
