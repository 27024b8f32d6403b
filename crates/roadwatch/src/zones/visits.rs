//! Per-vehicle visits: when a track's reference point entered and left each zone.

use super::Zone;
use serde::{Deserialize, Serialize};

/// One usable observation of a track: frame, time and reference point (input pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneSample {
    /// Frame index.
    pub frame: u64,
    /// Presentation time, seconds.
    pub pts_seconds: f64,
    /// The reference point, input pixels.
    pub point: [f64; 2],
}

/// One stay of a vehicle in a zone: a maximal run of its observations inside the zone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZoneVisit {
    /// Track id.
    pub track_id: u64,
    /// Zone name.
    pub zone: String,
    /// First frame observed inside.
    pub enter_frame: u64,
    /// Last frame observed inside.
    pub leave_frame: u64,
    /// When the reference point crossed into the zone, seconds: interpolated linearly between
    /// the last observation outside and the first inside (the first inside's time when the track
    /// starts inside).
    pub enter_s: f64,
    /// When it crossed out, seconds, likewise (the last inside's time when the track ends inside).
    pub leave_s: f64,
    /// `leave_s - enter_s`, seconds.
    pub dwell_s: f64,
}

/// The time the segment between samples `a` and `b` meets the zone's boundary: the last meeting
/// when entering (`entering`), else the first; `None` if it does not meet it.
fn crossing_time(zone: &Zone, a: &ZoneSample, b: &ZoneSample, entering: bool) -> Option<f64> {
    let (lo, hi) = zone.polygon.boundary_crossings(a.point, b.point)?;
    let t = if entering { hi } else { lo };
    Some(a.pts_seconds + t * (b.pts_seconds - a.pts_seconds))
}

/// The visits of track `track_id` to `zones` from its usable `samples` (in time order), sorted
/// by entry time then zone order.
pub fn track_visits(zones: &[Zone], track_id: u64, samples: &[ZoneSample]) -> Vec<ZoneVisit> {
    let mut out = Vec::new();
    for zone in zones {
        let mut open: Option<(usize, f64)> = None;
        for (i, s) in samples.iter().enumerate() {
            let inside = zone.polygon.contains(s.point);
            match (inside, open) {
                (true, None) => {
                    let enter_s = i
                        .checked_sub(1)
                        .and_then(|p| crossing_time(zone, &samples[p], s, true))
                        .unwrap_or(s.pts_seconds);
                    open = Some((i, enter_s));
                }
                (false, Some((first, enter_s))) => {
                    let last = &samples[i - 1];
                    let leave_s = crossing_time(zone, last, s, false).unwrap_or(last.pts_seconds);
                    out.push(visit(
                        track_id,
                        zone,
                        &samples[first],
                        last,
                        enter_s,
                        leave_s,
                    ));
                    open = None;
                }
                _ => {}
            }
        }
        if let (Some((first, enter_s)), Some(last)) = (open, samples.last()) {
            out.push(visit(
                track_id,
                zone,
                &samples[first],
                last,
                enter_s,
                last.pts_seconds,
            ));
        }
    }
    let order = |name: &str| zones.iter().position(|z| z.name == name);
    out.sort_by(|a, b| {
        a.enter_s
            .total_cmp(&b.enter_s)
            .then(order(&a.zone).cmp(&order(&b.zone)))
    });
    out
}

fn visit(
    track_id: u64,
    zone: &Zone,
    first: &ZoneSample,
    last: &ZoneSample,
    enter_s: f64,
    leave_s: f64,
) -> ZoneVisit {
    let leave_s = leave_s.max(enter_s);
    ZoneVisit {
        track_id,
        zone: zone.name.clone(),
        enter_frame: first.frame,
        leave_frame: last.frame,
        enter_s,
        leave_s,
        dwell_s: leave_s - enter_s,
    }
}
