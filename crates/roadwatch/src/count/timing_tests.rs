//! Tests of how a passage is timed: by the middle of the vehicle, with the lane from the
//! reference point.

use super::tests::{config, crossing, line, meta, obs};
use super::*;

/// A confirmed observation of a box whose bottom centre is `(x, bottom)` and whose box centre is
/// `half` px above it (the reference point is the bottom, as by default).
fn boxed(id: u64, x: f32, bottom: f32, half: f32) -> TrackObservation {
    TrackObservation {
        centre: (x, bottom - half),
        centroid: (x, bottom - half),
        ..obs(id, x, bottom, true)
    }
}

#[test]
fn a_passage_is_timed_by_the_box_centre_either_way() {
    // Down: the bottom (the front) meets the line at frame 2, the box centre at frame 5.
    let mut c = Counter::new(config(vec![line("L", &[0.5])])).unwrap();
    let mut got = Vec::new();
    for f in 0..9u64 {
        let bottom = 92.0 + 4.0 * f as f32;
        got.extend(c.update(meta(f), &[boxed(1, 50.0, bottom, 10.0)], &[]));
    }
    assert_eq!(got, vec![crossing(1, 0, "down", 5)]);
    // Up: the box centre meets the line at frame 3, the bottom (the rear) at frame 5; the lane
    // is where the bottom met the line.
    let mut got = Vec::new();
    for f in 0..9u64 {
        let bottom = 120.0 - 4.0 * f as f32;
        got.extend(c.update(meta(f), &[boxed(2, 150.0, bottom, 8.0)], &[]));
    }
    assert_eq!(got, vec![crossing(2, 1, "up", 3)]);
}

#[test]
fn a_track_lost_half_way_over_the_line_is_counted_at_the_reference_time() {
    // The front passes the line at frame 2 and the track ends with the middle of the vehicle
    // short of it (the tracker lost the vehicle): counted, at the front's time.
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    let mut got = Vec::new();
    for f in 0..5u64 {
        let bottom = 96.0 + 2.0 * f as f32;
        got.extend(c.update(meta(f), &[boxed(1, 50.0, bottom, 12.0)], &[]));
    }
    assert!(got.is_empty(), "{got:?}");
    got.extend(c.update(meta(5), &[], &[1]));
    assert_eq!(got, vec![crossing(1, 0, "down", 2)]);
}

#[test]
fn a_vehicle_half_way_over_the_line_when_the_stream_ends_is_not_counted() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    for f in 0..5u64 {
        let bottom = 96.0 + 2.0 * f as f32;
        assert!(
            c.update(meta(f), &[boxed(1, 50.0, bottom, 12.0)], &[])
                .is_empty()
        );
    }
    c.finish();
    assert_eq!(c.tracked(), 0);
    assert!(c.totals().iter().all(|t| t.count == 0));
}
