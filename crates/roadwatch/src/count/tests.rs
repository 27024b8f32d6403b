//! Tests of the counter: line geometry and configuration, passages and hysteresis, vehicles
//! carried through merges and splits, and property tests of straight and random paths.

use super::*;
use crate::frame::{Mask, RgbFrame};
use crate::object::{BBox, DetectedObject};
use proptest::prelude::*;

/// Horizontal line from (0, 100) to (200, 100): above is left, below is right.
pub(super) fn line(name: &str, lanes: &[f32]) -> CountingLine {
    CountingLine {
        name: name.to_string(),
        start: [0.0, 100.0],
        end: [200.0, 100.0],
        lanes: lanes.to_vec(),
        directions: default_directions(),
    }
}

pub(super) fn config(lines: Vec<CountingLine>) -> CountingConfig {
    CountingConfig {
        lines,
        reference_point: ReferencePoint::Centroid,
        hysteresis_px: 3.0,
    }
}

pub(super) fn meta(index: u64) -> FrameMeta {
    FrameMeta {
        index,
        pts_seconds: index as f64 / 25.0,
    }
}

pub(super) fn obs(track_id: u64, x: f32, y: f32, confirmed: bool) -> TrackObservation {
    TrackObservation::new(track_id, (x, y), confirmed)
}

/// Runs one confirmed track along `path` (one point per frame from frame 0) and returns the
/// crossings; the track ends after the last point.
fn run(counter: &mut Counter, id: u64, path: &[(f32, f32)]) -> Vec<Crossing> {
    let mut all = Vec::new();
    for (f, &(x, y)) in path.iter().enumerate() {
        all.extend(counter.update(meta(f as u64), &[obs(id, x, y, true)], &[]));
    }
    counter.update(meta(path.len() as u64), &[], &[id]);
    all
}

fn vertical(x: f32, ys: &[f32]) -> Vec<(f32, f32)> {
    ys.iter().map(|&y| (x, y)).collect()
}

pub(super) fn crossing(id: u64, lane: u32, direction: &str, frame: u64) -> Crossing {
    Crossing {
        track_id: id,
        line: "L".to_string(),
        lane,
        direction: direction.to_string(),
        frame,
        pts_seconds: frame as f64 / 25.0,
    }
}

#[test]
fn left_to_right_counts_directions_0() {
    let mut c = Counter::new(config(vec![line("L", &[0.5])])).unwrap();
    let path = vertical(50.0, &[80.0, 85.0, 90.0, 95.0, 100.0, 105.0, 110.0, 115.0]);
    assert_eq!(run(&mut c, 1, &path), vec![crossing(1, 0, "down", 4)]);
}

#[test]
fn right_to_left_counts_directions_1() {
    let mut c = Counter::new(config(vec![line("L", &[0.5])])).unwrap();
    let path = vertical(150.0, &[120.0, 110.0, 104.0, 100.0, 96.0, 90.0]);
    assert_eq!(run(&mut c, 7, &path), vec![crossing(7, 1, "up", 3)]);
    // The passage frame is the first with the point beyond the line when it jumps over it.
    let path = vertical(150.0, &[120.0, 110.0, 102.0, 98.0, 90.0]);
    assert_eq!(run(&mut c, 8, &path), vec![crossing(8, 1, "up", 3)]);
}

#[test]
fn custom_direction_names() {
    let mut l = line("L", &[]);
    l.directions = ["southbound".to_string(), "northbound".to_string()];
    let mut c = Counter::new(config(vec![l])).unwrap();
    let down = run(&mut c, 1, &vertical(10.0, &[90.0, 110.0]));
    let up = run(&mut c, 2, &vertical(10.0, &[110.0, 90.0]));
    assert_eq!(down[0].direction, "southbound");
    assert_eq!(up[0].direction, "northbound");
}

#[test]
fn lanes_from_where_the_path_meets_the_line() {
    let mut c = Counter::new(config(vec![line("L", &[0.25, 0.5, 0.75])])).unwrap();
    // Fractions 0.1, 0.3, 0.6, 0.9 and exactly on the 0.5 boundary (lane after it).
    for (id, x, lane) in [
        (1, 20.0, 0),
        (2, 60.0, 1),
        (3, 120.0, 2),
        (4, 180.0, 3),
        (5, 100.0, 2),
    ] {
        let got = run(&mut c, id, &vertical(x, &[90.0, 110.0]));
        assert_eq!(got.len(), 1, "track {id}");
        assert_eq!(got[0].lane, lane, "track {id}");
    }
    // A diagonal step from (20, 90) to (60, 110) meets the line at x = 40 (fraction 0.2):
    // lane 0, although the end point lies over lane 1. From (20, 90) to (80, 110) it meets
    // at x = 50, exactly on the 0.25 boundary: lane 1.
    let got = run(&mut c, 6, &[(20.0, 90.0), (60.0, 110.0)]);
    assert_eq!(got[0].lane, 0);
    let got = run(&mut c, 7, &[(20.0, 90.0), (80.0, 110.0)]);
    assert_eq!(got[0].lane, 1);
}

#[test]
fn jitter_inside_the_band_is_not_counted() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    let path = vertical(
        50.0,
        &[
            90.0, 98.0, 102.0, 99.0, 101.0, 97.5, 102.5, 100.0, 98.0, 90.0,
        ],
    );
    assert!(run(&mut c, 1, &path).is_empty());
    // Starting on the far side and jittering back: nothing either.
    let path = vertical(50.0, &[110.0, 102.0, 98.0, 101.0, 99.0, 110.0]);
    assert!(run(&mut c, 2, &path).is_empty());
    assert!(c.totals().iter().all(|t| t.count == 0));
}

#[test]
fn jitter_across_the_band_is_counted_once() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    let path = vertical(50.0, &[90.0, 95.0, 105.0, 95.0, 105.0, 95.0, 105.0, 110.0]);
    assert_eq!(run(&mut c, 1, &path), vec![crossing(1, 0, "down", 2)]);
    let counts: Vec<u64> = c.totals().iter().map(|t| t.count).collect();
    assert_eq!(counts, vec![1, 0]);
}

#[test]
fn stop_and_go_is_counted_once() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    let path = vertical(
        50.0,
        &[
            80.0, 90.0, 96.0, 96.0, 96.0, // stops before the line
            99.0, 100.0, 100.0, 100.0, 101.0, // creeps onto it and stands there
            104.0, 104.0, 104.0, 104.5, // stops just past the band
            110.0, 120.0,
        ],
    );
    // It reached the line at frame 6, stood on it and left it downwards.
    assert_eq!(run(&mut c, 1, &path), vec![crossing(1, 0, "down", 6)]);
    // Rolling back over the line before leaving: the passage is the last time it went over.
    let path = vertical(
        50.0,
        &[
            90.0, 96.0, 96.0, 100.0, 101.0, 99.5, 99.5, 102.0, 104.0, 104.0, 120.0,
        ],
    );
    assert_eq!(run(&mut c, 2, &path), vec![crossing(2, 0, "down", 7)]);
}

#[test]
fn a_track_turning_back_is_counted_once() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    let path = vertical(50.0, &[90.0, 110.0, 90.0, 110.0, 90.0]);
    assert_eq!(run(&mut c, 1, &path), vec![crossing(1, 0, "down", 1)]);
}

#[test]
fn unconfirmed_passage_is_counted_on_confirmation_with_the_passage_frame() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    let ys = [90.0, 95.0, 101.0, 106.0, 112.0, 118.0, 124.0];
    for (f, &y) in ys.iter().enumerate() {
        let confirmed = f >= 5;
        let got = c.update(meta(f as u64), &[obs(3, 50.0, y, confirmed)], &[]);
        if f == 5 {
            assert_eq!(got, vec![crossing(3, 0, "down", 2)]);
        } else {
            assert!(got.is_empty(), "frame {f}: {got:?}");
        }
    }
    assert_eq!(c.totals()[0].count, 1);
}

#[test]
fn unconfirmed_passage_undone_before_confirmation_is_dropped() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    // Down at frame 1, back up at frame 2, both unconfirmed: nothing pending.
    let ys = [90.0, 110.0, 90.0, 90.0, 90.0];
    for (f, &y) in ys.iter().enumerate() {
        let got = c.update(meta(f as u64), &[obs(1, 50.0, y, f >= 3)], &[]);
        assert!(got.is_empty(), "frame {f}: {got:?}");
    }
    // Down again once confirmed: counted then, once.
    let got = c.update(meta(5), &[obs(1, 50.0, 110.0, true)], &[]);
    assert_eq!(got, vec![crossing(1, 0, "down", 5)]);
    // Down, up, down while unconfirmed: the last passage is the one that stands.
    let ys = [90.0, 110.0, 90.0, 110.0, 115.0];
    let mut got = Vec::new();
    for (f, &y) in ys.iter().enumerate() {
        got.extend(c.update(meta(f as u64), &[obs(2, 50.0, y, f >= 4)], &[]));
    }
    assert_eq!(got, vec![crossing(2, 0, "down", 3)]);
}

#[test]
fn unconfirmed_track_that_ends_is_never_counted() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    c.update(meta(0), &[obs(4, 50.0, 90.0, false)], &[]);
    assert!(
        c.update(meta(1), &[obs(4, 50.0, 110.0, false)], &[])
            .is_empty()
    );
    assert!(c.update(meta(2), &[], &[4]).is_empty());
    assert_eq!(c.tracked(), 0);
    assert!(c.totals().iter().all(|t| t.count == 0));
}

#[test]
fn a_path_beside_the_segment_is_not_counted() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    assert!(run(&mut c, 1, &vertical(201.0, &[90.0, 100.0, 110.0])).is_empty());
    assert!(run(&mut c, 2, &vertical(-1.0, &[110.0, 100.0, 90.0])).is_empty());
    // A diagonal path whose ends project onto the segment but which meets the line beyond it.
    assert!(run(&mut c, 3, &[(190.0, 50.0), (230.0, 102.0), (190.0, 150.0)]).is_empty());
    // The segment's end points themselves count (extended by nothing, shortened by nothing).
    assert_eq!(run(&mut c, 4, &vertical(200.0, &[90.0, 110.0])).len(), 1);
    assert_eq!(run(&mut c, 5, &vertical(0.0, &[90.0, 110.0])).len(), 1);
}

#[test]
fn a_split_track_starting_beyond_the_line_is_not_counted() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    // Track 1 crosses; at frame 3 its blob splits and track 2 starts below the line.
    let mut got = Vec::new();
    let ys1 = [90.0, 96.0, 103.0, 108.0, 114.0];
    for (f, &y) in ys1.iter().enumerate() {
        let mut o = vec![obs(1, 50.0, y, true)];
        if f >= 3 {
            o.push(obs(2, 50.0, y + 12.0, true));
        }
        got.extend(c.update(meta(f as u64), &o, &[]));
    }
    assert_eq!(got, vec![crossing(1, 0, "down", 2)]);
    // A track born inside the band and leaving it downwards has passed nothing either.
    assert!(run(&mut c, 3, &vertical(50.0, &[101.0, 106.0, 112.0])).is_empty());
    assert!(run(&mut c, 4, &vertical(50.0, &[99.0, 106.0, 112.0])).is_empty());
}

/// An observation of a new track born from `merged` and `split` parents.
fn born(id: u64, x: f32, y: f32, merged: &[u64], split: &[u64]) -> TrackObservation {
    TrackObservation {
        merged_from: Parents::from_slice(merged),
        split_from: Parents::from_slice(split),
        ..obs(id, x, y, true)
    }
}

#[test]
fn parents_hold_at_most_max_parents() {
    let mut p = Parents::default();
    assert!(p.is_empty());
    for id in 1..=MAX_PARENTS as u64 {
        assert!(p.push(id));
    }
    assert!(!p.push(99));
    assert_eq!(p.as_slice(), &[1, 2, 3, 4]);
    assert_eq!(
        Parents::from_slice(&[5, 6, 7, 8, 9]).as_slice(),
        &[5, 6, 7, 8]
    );
}

#[test]
fn a_merge_born_inside_the_band_counts_every_vehicle_it_carries() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    let mut got = Vec::new();
    // Two vehicles come down side by side, settled above the line.
    for (f, y) in [(0, 80.0), (1, 88.0), (2, 96.0)] {
        let o = [obs(1, 40.0, y, true), obs(2, 80.0, y - 6.0, true)];
        got.extend(c.update(meta(f), &o, &[]));
    }
    // Frame 3: one blob, born inside the band; the two tracks are not seen again.
    got.extend(c.update(meta(3), &[born(3, 60.0, 101.0, &[1, 2], &[])], &[]));
    for (f, y) in [(4, 106.0), (5, 112.0)] {
        got.extend(c.update(meta(f), &[obs(3, 60.0, y, true)], &[]));
    }
    got.extend(c.update(meta(9), &[], &[1, 2, 3]));
    // Both vehicles passed; the passage frame is where the blob's path met the line.
    assert_eq!(
        got,
        vec![crossing(3, 0, "down", 3), crossing(3, 0, "down", 3)]
    );
    // Without the parents the blob would have passed nothing (born inside the band).
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    assert!(run(&mut c, 3, &vertical(60.0, &[101.0, 106.0, 112.0])).is_empty());
}

#[test]
fn a_vehicle_re_born_is_counted_once() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    let mut got = Vec::new();
    for (f, y) in [(0, 80.0), (1, 90.0), (2, 100.0), (3, 110.0)] {
        got.extend(c.update(meta(f), &[obs(1, 50.0, y, true)], &[]));
    }
    // Lost after its passage and re-born under a new id: the vehicle was counted already.
    got.extend(c.update(meta(4), &[born(2, 50.0, 115.0, &[1], &[])], &[1]));
    for (f, y) in [(5, 120.0), (6, 130.0)] {
        got.extend(c.update(meta(f), &[obs(2, 50.0, y, true)], &[]));
    }
    assert_eq!(got, vec![crossing(1, 0, "down", 2)]);
    // Lost before the line and re-born on it: counted once, by the new track.
    let mut got = Vec::new();
    for (f, y) in [(10, 80.0), (11, 90.0)] {
        got.extend(c.update(meta(f), &[obs(5, 150.0, y, true)], &[]));
    }
    got.extend(c.update(meta(12), &[born(6, 150.0, 102.0, &[5], &[])], &[5]));
    got.extend(c.update(meta(13), &[obs(6, 150.0, 110.0, true)], &[]));
    assert_eq!(got, vec![crossing(6, 0, "down", 12)]);
}

/// Track 1, a platoon coming up the image over the line at y = 100 at 4 px a frame, is cut in
/// frame 6 (its centroid still below the line): `front` is the front vehicle's new track, born
/// above the line (`cut`: from a part of the cut blob), observed before the platoon's track goes
/// on with the rear vehicle. Returns the crossings of frames 0 to 11.
fn platoon_cut_over_the_line(front: TrackObservation, parent_from: f32) -> Vec<Crossing> {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    let mut got = Vec::new();
    for f in 0..6u64 {
        let y = parent_from - 4.0 * f as f32;
        got.extend(c.update(meta(f), &[obs(1, 50.0, y, true)], &[]));
    }
    let front_id = front.track_id;
    got.extend(c.update(meta(6), &[front, obs(1, 50.0, 112.0, true)], &[]));
    for f in 7..12u64 {
        let (yf, yr) = (92.0 - 4.0 * (f - 6) as f32, 112.0 - 4.0 * (f - 6) as f32);
        let o = [obs(front_id, 50.0, yf, true), obs(1, 50.0, yr, true)];
        got.extend(c.update(meta(f), &o, &[]));
    }
    got
}

#[test]
fn a_vehicle_cut_from_a_blob_beyond_a_line_the_blob_came_over_is_counted() {
    let cut = TrackObservation {
        cut: true,
        ..born(2, 50.0, 92.0, &[], &[1])
    };
    // The front vehicle crossed inside the platoon's blob: counted when its track is born, timed
    // by the platoon's speed (4.8 px a frame from 130 to 106: 8 px beyond, 2 frames ago); the
    // rear vehicle by its own passage in frame 9.
    let got = platoon_cut_over_the_line(cut, 130.0);
    let frames: Vec<(u64, u64)> = got.iter().map(|x| (x.track_id, x.frame)).collect();
    assert_eq!(frames, vec![(2, 4), (1, 9)]);
    assert!(got.iter().all(|x| x.direction == "up" && x.lane == 0));
    // Its time: frame 4 at the stream's 25 frames a second.
    assert!((got[0].pts_seconds - 4.0 / 25.0).abs() < 1e-9);
    // Not from a cut (a new blob beside the platoon, say), a track born beyond passed nothing.
    let beside = born(2, 50.0, 92.0, &[], &[1]);
    assert_eq!(
        platoon_cut_over_the_line(beside, 130.0),
        vec![crossing(1, 0, "up", 9)]
    );
    // A platoon first seen inside the band (from y = 102) has come from no side of the line: its
    // front vehicle passed nothing that can be told.
    assert!(
        platoon_cut_over_the_line(cut, 102.0)
            .iter()
            .all(|x| x.track_id == 1)
    );
}

#[test]
fn a_vehicle_cut_from_a_blob_inside_the_band_on_its_side_is_counted_when_it_passes() {
    // A platoon comes up towards the line at y = 100, 4 px a frame, its centroid far below; in
    // frame 6 its front vehicle is cut off 1.5 px short of the line (inside the band, on the side
    // the blob came from), then drives over it. The rear vehicles stay below.
    let run = |cut: bool| {
        let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
        let mut got = Vec::new();
        for f in 0..6u64 {
            got.extend(c.update(meta(f), &[obs(1, 50.0, 150.0 - 4.0 * f as f32, true)], &[]));
        }
        let front = TrackObservation {
            cut,
            ..born(2, 50.0, 101.5, &[], &[1])
        };
        got.extend(c.update(meta(6), &[front, obs(1, 50.0, 126.0, true)], &[]));
        for f in 7..11u64 {
            let k = (f - 6) as f32;
            let o = [
                obs(2, 50.0, 101.5 - 4.0 * k, true),
                obs(1, 50.0, 126.0 - 4.0 * k, true),
            ];
            got.extend(c.update(meta(f), &o, &[]));
        }
        got
    };
    // Its path starts on the side its blob came from: its passage is counted, in frame 7.
    assert_eq!(run(true), vec![crossing(2, 0, "up", 7)]);
    // Not from a part of a cut blob (a new blob beside the platoon), a track born inside the
    // band has come from no side: nothing is counted.
    assert!(run(false).is_empty());
}

#[test]
fn a_static_blob_is_not_carried_as_a_vehicle() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    // A flickering background blob that never moves.
    for f in 0..10 {
        let y = 80.0 + (f % 2) as f32;
        c.update(meta(f), &[obs(1, 50.0, y, true)], &[]);
    }
    // A vehicle drives over it: the new blob is the vehicle alone.
    let mut got = c.update(meta(10), &[born(2, 50.0, 90.0, &[1], &[])], &[]);
    got.extend(c.update(meta(11), &[obs(2, 50.0, 110.0, true)], &[]));
    assert_eq!(got, vec![crossing(2, 0, "down", 11)]);
}

#[test]
fn a_slow_vehicle_followed_far_is_carried_through_a_merge() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    // A vehicle crawls down 60 px over 200 frames (0.3 px a frame, under MIN_VEHICLE_SPEED_PX),
    // stopping short of the line.
    for f in 0..200u64 {
        c.update(meta(f), &[obs(1, 50.0, 30.0 + 0.3 * f as f32, true)], &[]);
    }
    // Its blob is re-born (with another vehicle, say) just past the line: the vehicle moves on to
    // the new track and its passage is counted.
    let mut got = c.update(meta(200), &[born(2, 50.0, 104.0, &[1], &[])], &[1]);
    got.extend(c.update(meta(201), &[obs(2, 50.0, 108.0, true)], &[]));
    assert_eq!(got, vec![crossing(2, 0, "down", 200)]);
    // Had it crawled only 30 px (under MIN_VEHICLE_FAR_TRAVEL_PX), it would have stayed behind
    // as a background blob: nothing is counted.
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    for f in 0..200u64 {
        c.update(meta(f), &[obs(1, 50.0, 60.0 + 0.15 * f as f32, true)], &[]);
    }
    let mut got = c.update(meta(200), &[born(2, 50.0, 104.0, &[1], &[])], &[1]);
    got.extend(c.update(meta(201), &[obs(2, 50.0, 108.0, true)], &[]));
    assert!(got.is_empty(), "{got:?}");
}

#[test]
fn a_split_of_a_counted_merge_counts_nothing_more() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    let mut got = Vec::new();
    for (f, y) in [(0, 70.0), (1, 80.0)] {
        let o = [obs(1, 40.0, y, true), obs(2, 80.0, y - 20.0, true)];
        got.extend(c.update(meta(f), &o, &[]));
    }
    // One blob holding both crosses the line: both counted.
    got.extend(c.update(meta(2), &[born(3, 60.0, 90.0, &[1, 2], &[])], &[1, 2]));
    got.extend(c.update(meta(3), &[obs(3, 60.0, 110.0, true)], &[]));
    assert_eq!(got.len(), 2);
    // The rear vehicle comes out of the blob before the line and then passes it.
    let mut later = c.update(
        meta(4),
        &[obs(3, 40.0, 120.0, true), born(4, 80.0, 95.0, &[], &[3])],
        &[],
    );
    later.extend(c.update(
        meta(5),
        &[obs(3, 40.0, 130.0, true), obs(4, 80.0, 110.0, true)],
        &[],
    ));
    assert!(later.is_empty(), "{later:?}");
    // A split off a blob holding one vehicle is a vehicle of its own.
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    c.update(meta(0), &[obs(1, 40.0, 80.0, true)], &[]);
    let mut got = c.update(
        meta(1),
        &[obs(1, 40.0, 85.0, true), born(2, 80.0, 90.0, &[], &[1])],
        &[],
    );
    got.extend(c.update(meta(2), &[obs(2, 80.0, 110.0, true)], &[]));
    assert_eq!(got, vec![crossing(2, 0, "down", 2)]);
}

#[test]
fn a_vehicle_goes_back_to_its_track_when_the_merge_ends_first() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    for (f, y) in [(0, 60.0), (1, 70.0), (2, 80.0)] {
        c.update(meta(f), &[obs(1, 50.0, y, true)], &[]);
    }
    // A passing contact: a new blob takes the vehicle, then vanishes before the line.
    c.update(meta(3), &[born(2, 50.0, 85.0, &[1], &[])], &[]);
    assert!(
        c.update(meta(4), &[obs(1, 50.0, 88.0, true)], &[2])
            .is_empty()
    );
    let got = c.update(meta(5), &[obs(1, 50.0, 110.0, true)], &[]);
    assert_eq!(got, vec![crossing(1, 0, "down", 5)]);
}

#[test]
fn a_vehicle_follows_a_pair_that_merges_and_parts_twice() {
    // Track 1 carries vehicle 1; a blob born over it (2) takes it; 1 is seen again and takes
    // it back; then 1 is missed while 2 goes on alone, seen again without a vehicle: it takes
    // the vehicle back in turn (it came back to 1 from 2). Track 2 then passes the line.
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    for (f, y) in [(0, 60.0), (1, 70.0), (2, 80.0)] {
        c.update(meta(f), &[obs(1, 50.0, y, true)], &[]);
    }
    c.update(meta(3), &[born(2, 50.0, 84.0, &[1], &[])], &[]);
    c.update(
        meta(4),
        &[obs(1, 50.0, 86.0, true), obs(2, 50.0, 87.0, true)],
        &[],
    );
    let mut got = Vec::new();
    for (f, y) in [(5, 92.0), (6, 104.0), (7, 110.0)] {
        got.extend(c.update(meta(f), &[obs(2, 50.0, y, true)], &[]));
    }
    got.extend(c.update(meta(8), &[], &[1, 2]));
    assert_eq!(got, vec![crossing(2, 0, "down", 6)]);
}

#[test]
fn the_direction_must_agree_with_the_centroid_motion() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    // A tall blob reaching the bottom of the view whose box shrinks to a fragment near its
    // middle: the reference point jumps up over the line, the centroid does not move.
    let mut got = Vec::new();
    for (f, y) in [(0, 239.0), (1, 239.0), (2, 134.0), (3, 90.0)] {
        let o = TrackObservation {
            centroid: (50.0, 128.0 + f as f32 * 0.5),
            ..obs(1, 50.0, y, true)
        };
        got.extend(c.update(meta(f), &o_slice(&o), &[]));
    }
    assert!(got.is_empty(), "{got:?}");
}

fn o_slice(o: &TrackObservation) -> [TrackObservation; 1] {
    [*o]
}

#[test]
fn missed_frames_in_between_are_bridged() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    c.update(meta(0), &[obs(1, 50.0, 90.0, true)], &[]);
    for f in 1..5 {
        assert!(c.update(meta(f), &[], &[]).is_empty());
    }
    let got = c.update(meta(5), &[obs(1, 50.0, 110.0, true)], &[]);
    assert_eq!(got, vec![crossing(1, 0, "down", 5)]);
}

#[test]
fn zero_hysteresis_counts_any_side_change() {
    let mut cfg = config(vec![line("L", &[])]);
    cfg.hysteresis_px = 0.0;
    let mut c = Counter::new(cfg).unwrap();
    assert_eq!(run(&mut c, 1, &vertical(50.0, &[99.0, 101.0])).len(), 1);
}

#[test]
fn each_line_counts_separately() {
    let mut l2 = line("M", &[]);
    l2.start = [0.0, 150.0];
    l2.end = [200.0, 150.0];
    let mut c = Counter::new(config(vec![line("L", &[]), l2])).unwrap();
    let got = run(&mut c, 1, &vertical(50.0, &[90.0, 110.0, 140.0, 160.0]));
    let lines: Vec<(&str, u64)> = got.iter().map(|x| (x.line.as_str(), x.frame)).collect();
    assert_eq!(lines, vec![("L", 1), ("M", 3)]);
}

#[test]
fn ended_tracks_are_forgotten() {
    let mut c = Counter::new(config(vec![line("L", &[])])).unwrap();
    c.update(
        meta(0),
        &[obs(1, 50.0, 90.0, true), obs(2, 60.0, 90.0, true)],
        &[],
    );
    assert_eq!(c.tracked(), 2);
    c.update(meta(1), &[obs(2, 60.0, 91.0, true)], &[1]);
    assert_eq!(c.tracked(), 1);
}

#[test]
fn totals_cover_every_line_lane_and_direction_in_order() {
    let mut l2 = line("M", &[]);
    l2.start = [0.0, 150.0];
    l2.end = [200.0, 150.0];
    l2.directions = ["a".to_string(), "b".to_string()];
    let mut c = Counter::new(config(vec![line("L", &[0.5]), l2])).unwrap();
    run(&mut c, 1, &vertical(150.0, &[110.0, 90.0]));
    run(&mut c, 2, &vertical(150.0, &[140.0, 160.0]));
    run(&mut c, 3, &vertical(150.0, &[140.0, 160.0]));
    let t: Vec<(String, u32, String, u64)> = c
        .totals()
        .into_iter()
        .map(|t| (t.line, t.lane, t.direction, t.count))
        .collect();
    let s = |x: &str| x.to_string();
    assert_eq!(
        t,
        vec![
            (s("L"), 0, s("down"), 0),
            (s("L"), 0, s("up"), 0),
            (s("L"), 1, s("down"), 0),
            (s("L"), 1, s("up"), 1),
            (s("M"), 0, s("a"), 2),
            (s("M"), 0, s("b"), 0),
        ]
    );
}

#[test]
fn reference_points_of_an_object() {
    let o = DetectedObject {
        index: 0,
        bbox: BBox {
            x: 10,
            y: 20,
            width: 5,
            height: 4,
        },
        centroid: (12.5, 21.0),
        area_px: 12,
        mean_rgb: [0.0; 3],
        mask: Mask::new(1, 1),
        patch: RgbFrame::new(1, 1),
    };
    assert_eq!(ReferencePoint::Centroid.point(&o), (12.5, 21.0));
    // Columns 10..=14, rows 20..=23.
    assert_eq!(ReferencePoint::BottomCentre.point(&o), (12.0, 23.0));
    assert_eq!(ReferencePoint::default(), ReferencePoint::BottomCentre);
}

#[test]
fn geometry_helpers_follow_the_side_convention() {
    let l = line("L", &[0.5]);
    assert!(l.signed_distance((50.0, 90.0)) < 0.0); // above: left
    assert_eq!(l.signed_distance((50.0, 110.0)), 10.0); // below: right
    assert_eq!(l.fraction((50.0, 0.0)), 0.25);
    assert_eq!(l.lane_count(), 2);
    assert_eq!((l.lane_at(0.49), l.lane_at(0.5)), (0, 1));
}

fn invalid_field(cfg: &CountingConfig) -> String {
    match cfg.validate() {
        Err(ConfigError::Invalid { field, .. }) => field,
        Ok(()) => panic!("accepted {cfg:?}"),
    }
}

#[test]
fn validation_rejects_bad_lines() {
    assert_eq!(CountingConfig::default().validate(), Ok(()));
    assert_eq!(config(vec![line("L", &[0.3, 0.6])]).validate(), Ok(()));
    let dup = config(vec![line("L", &[]), line("L", &[])]);
    assert_eq!(invalid_field(&dup), "counting.lines[1].name");
    let mut short = line("S", &[]);
    short.end = [0.5, 100.0];
    assert_eq!(invalid_field(&config(vec![short])), "counting.lines[0]");
    let mut nan = line("N", &[]);
    nan.start[0] = f32::NAN;
    assert_eq!(invalid_field(&config(vec![nan])), "counting.lines[0]");
    for lanes in [
        &[0.5, 0.5][..],
        &[0.6, 0.3],
        &[0.0],
        &[1.0],
        &[f32::NAN],
        &[-0.2],
    ] {
        let cfg = config(vec![line("A", &[]), line("B", lanes)]);
        assert!(
            invalid_field(&cfg).starts_with("counting.lines[1].lanes["),
            "{lanes:?}"
        );
    }
    let mut same = line("D", &[]);
    same.directions = ["x".to_string(), "x".to_string()];
    assert_eq!(
        invalid_field(&config(vec![same])),
        "counting.lines[0].directions"
    );
    assert_eq!(
        invalid_field(&config(vec![line(" ", &[])])),
        "counting.lines[0].name"
    );
    let mut neg = config(vec![]);
    neg.hysteresis_px = -1.0;
    assert_eq!(invalid_field(&neg), "counting.hysteresis_px");
    assert!(Counter::new(neg).is_err());
}

#[test]
fn a_line_outside_the_frame_is_an_error_naming_it() {
    let mut l = line("east exit", &[]);
    l.end = [330.0, 100.0];
    let cfg = config(vec![line("L", &[]), l]);
    assert_eq!(cfg.validate(), Ok(()));
    assert_eq!(cfg.validate_in_frame(400, 300), Ok(()));
    assert_eq!(cfg.validate_in_frame(330, 100), Ok(())); // on the border
    match cfg.validate_in_frame(320, 240) {
        Err(ConfigError::Invalid { field, message }) => {
            assert_eq!(field, "counting.lines[1].end");
            assert!(message.contains("east exit"), "{message}");
        }
        other => panic!("{other:?}"),
    }
    assert!(cfg.validate_in_frame(400, 99).is_err());
}

#[test]
fn config_from_json() {
    let cfg: CountingConfig = serde_json::from_str(
        r#"{"lines": [{"name": "L", "start": [0, 100], "end": [200, 100], "lanes": [0.5]}],
            "reference_point": "bottom_centre"}"#,
    )
    .unwrap();
    assert_eq!(cfg.lines[0], line("L", &[0.5]));
    assert_eq!(cfg.reference_point, ReferencePoint::BottomCentre);
    assert_eq!(cfg.hysteresis_px, DEFAULT_HYSTERESIS_PX);
    let c: CountingConfig = serde_json::from_str(r#"{"reference_point": "centroid"}"#).unwrap();
    assert_eq!(c.reference_point, ReferencePoint::Centroid);
    assert!(serde_json::from_str::<CountingConfig>(r#"{"hysteresis": 1}"#).is_err());
}

/// Where the segment `a -> b` meets the counting line, as `(fraction along the line,
/// fraction along a -> b)`, solved directly as a 2x2 system (Cramer's rule).
fn intersect(l: &CountingLine, a: (f32, f32), b: (f32, f32)) -> Option<(f64, f64)> {
    let (sx, sy) = (l.start[0] as f64, l.start[1] as f64);
    let (ux, uy) = (l.end[0] as f64 - sx, l.end[1] as f64 - sy);
    let (vx, vy) = (b.0 as f64 - a.0 as f64, b.1 as f64 - a.1 as f64);
    // s * u - t * v = a - start
    let (rx, ry) = (a.0 as f64 - sx, a.1 as f64 - sy);
    let det = ux * (-vy) - (-vx) * uy;
    if det.abs() < 1e-9 {
        return None;
    }
    let s = (rx * (-vy) - (-vx) * ry) / det;
    let t = (ux * ry - uy * rx) / det;
    Some((s, t))
}

proptest! {
    #[test]
    fn straight_paths_are_counted_iff_they_pass_through_the_segment(
        ax in -100.0f32..300.0, ay in 0.0f32..90.0,
        bx in -100.0f32..300.0, by in 110.0f32..200.0,
        steps in 1usize..30,
        reverse in any::<bool>(),
    ) {
        let l = line("L", &[0.25, 0.5, 0.75]);
        let (a, b) = if reverse { ((bx, by), (ax, ay)) } else { ((ax, ay), (bx, by)) };
        let (s, _) = intersect(&l, a, b).unwrap();
        // Stay clear of the segment ends and lane boundaries, where rounding decides.
        for edge in [0.0, 0.25, 0.5, 0.75, 1.0] {
            prop_assume!((s - edge).abs() > 1e-3);
        }
        let path: Vec<(f32, f32)> = (0..=steps)
            .map(|k| {
                let t = k as f32 / steps as f32;
                (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
            })
            .collect();
        let mut c = Counter::new(config(vec![l.clone()])).unwrap();
        let got = run(&mut c, 1, &path);
        if (0.0..=1.0).contains(&s) {
            prop_assert_eq!(got.len(), 1);
            let expected_lane = [0.25, 0.5, 0.75].iter().filter(|&&e| s >= e).count() as u32;
            prop_assert_eq!(got[0].lane, expected_lane);
            prop_assert_eq!(&got[0].direction, if reverse { "up" } else { "down" });
            // The passage frame is the first sample on or beyond the line.
            let first = path
                .iter()
                .position(|&p| if reverse { p.1 <= 100.0 } else { p.1 >= 100.0 })
                .unwrap() as u64;
            prop_assert_eq!(got[0].frame, first);
        } else {
            prop_assert!(got.is_empty());
        }
    }

    #[test]
    fn any_path_is_counted_at_most_once_and_never_inside_the_band(
        xs in proptest::collection::vec(-50.0f32..250.0, 2..40),
        ys in proptest::collection::vec(40.0f32..160.0, 40),
        band_only in any::<bool>(),
    ) {
        let l = line("L", &[0.5]);
        let path: Vec<(f32, f32)> = xs
            .iter()
            .zip(&ys)
            .map(|(&x, &y)| (x, if band_only { 100.0 + (y - 100.0) / 20.0 } else { y }))
            .collect();
        let mut c = Counter::new(config(vec![l])).unwrap();
        let got = run(&mut c, 1, &path);
        prop_assert!(got.len() <= 1);
        if band_only {
            prop_assert!(got.is_empty());
        }
        if let Some(x) = got.first() {
            // Counted towards the side of some later sample beyond the band.
            let f = x.frame as usize;
            let down = x.direction == "down";
            let beyond = path[f..].iter().any(|p| if down { p.1 > 103.0 } else { p.1 < 97.0 });
            prop_assert!(beyond);
        }
    }
}

#[test]
fn more_lines_than_the_limit_are_refused() {
    let lines: Vec<_> = (0..=MAX_LINES)
        .map(|i| line(&format!("l{i}"), &[]))
        .collect();
    let err = config(lines).validate().unwrap_err();
    assert!(err.to_string().contains("counting.lines"), "{err}");
    let lines: Vec<_> = (0..MAX_LINES)
        .map(|i| line(&format!("l{i}"), &[]))
        .collect();
    assert_eq!(config(lines).validate(), Ok(()));
}

#[test]
fn duplicate_name_found_among_many_lines() {
    let mut lines: Vec<_> = (0..MAX_LINES)
        .map(|i| line(&format!("l{i}"), &[]))
        .collect();
    lines[200].name = "l7".into();
    let err = config(lines).validate().unwrap_err();
    assert!(
        err.to_string().contains("counting.lines[200].name"),
        "{err}"
    );
}

#[test]
fn more_lanes_than_the_limit_are_refused() {
    let n = MAX_LANES as usize;
    let bounds: Vec<f32> = (1..=n).map(|i| i as f32 / (n + 1) as f32).collect();
    let err = config(vec![line("L", &bounds)]).validate().unwrap_err();
    assert!(err.to_string().contains("counting.lines[0].lanes"), "{err}");
    assert_eq!(config(vec![line("L", &bounds[1..])]).validate(), Ok(()));
}

#[test]
fn points_and_directions_need_exactly_two_values() {
    let parse = |start: &str, dirs: &str| {
        toml::from_str::<CountingConfig>(&format!(
            "[[lines]]\nname = \"a\"\nstart = {start}\nend = [100, 10]\ndirections = {dirs}\n"
        ))
    };
    assert!(parse("[0, 10]", r#"["in", "out"]"#).is_ok());
    let err = parse("[0, 10, 5]", r#"["in", "out"]"#).unwrap_err();
    assert!(err.to_string().contains("found 3 values"), "{err}");
    assert!(err.to_string().contains("start"), "{err}");
    assert!(parse("[0]", r#"["in", "out"]"#).is_err());
    let err = parse("[0, 10]", r#"["in", "out", "up"]"#).unwrap_err();
    assert!(err.to_string().contains("2 direction names"), "{err}");
}
