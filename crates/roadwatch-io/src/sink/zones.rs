//! The zones' CSV exports, written by the [`MeasuresSink`](super::MeasuresSink) of a run with
//! `[[zones]]`:
//!
//! | file | content |
//! | --- | --- |
//! | `od.csv` | the origin-destination matrix, one row per non-empty cell: `start_s,end_s,origin,destination,class,count` (`class` is `unclassified` without a point calibration) |
//! | `zone_visits.csv` | one row per stay of a vehicle in a zone: `track_id,zone,enter_frame,leave_frame,enter_s,leave_s,dwell_s` |

use super::measures::csv_text;
use roadwatch::zones::{ZoneReport, ZoneVisit};
use std::fmt::Write as _;

/// The OD matrix as CSV.
pub const OD_CSV: &str = "od.csv";
/// The zone visits as CSV.
pub const ZONE_VISITS_CSV: &str = "zone_visits.csv";

/// `od.csv`.
pub fn od_csv(z: &ZoneReport) -> String {
    let mut s = String::from("start_s,end_s,origin,destination,class,count\n");
    for m in &z.movements {
        let _ = writeln!(
            s,
            "{:.0},{:.0},{},{},{},{}",
            m.start_s,
            m.end_s,
            csv_text(&m.origin),
            csv_text(&m.destination),
            csv_text(&m.class),
            m.count
        );
    }
    s
}

/// The header of `zone_visits.csv`.
pub(super) const ZONE_VISITS_HEADER: &str =
    "track_id,zone,enter_frame,leave_frame,enter_s,leave_s,dwell_s\n";

/// `zone_visits.csv`.
pub fn zone_visits_csv(z: &ZoneReport) -> String {
    format!("{ZONE_VISITS_HEADER}{}", zone_visit_rows(&z.visits))
}

/// The rows of `zone_visits.csv` for `visits`.
pub(super) fn zone_visit_rows(visits: &[ZoneVisit]) -> String {
    let mut s = String::new();
    for v in visits {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.3},{:.3},{:.3}",
            v.track_id,
            csv_text(&v.zone),
            v.enter_frame,
            v.leave_frame,
            v.enter_s,
            v.leave_s,
            v.dwell_s
        );
    }
    s
}
