//! Tests of the tracker: configuration, ids, misses and ends, confirmation, summaries and size
//! classes, velocity and gating, level indices, merge and split parents, determinism.

use super::*;
use crate::frame::{Mask, RgbFrame};
use crate::records::SizeClass;

fn obj(index: u32, cx: f32, cy: f32, area_px: u32) -> DetectedObject {
    DetectedObject {
        index,
        bbox: BBox {
            x: (cx - 2.0).max(0.0) as u32,
            y: (cy - 2.0).max(0.0) as u32,
            width: 5,
            height: 5,
        },
        centroid: (cx, cy),
        area_px,
        mean_rgb: [100.0, 100.0, 100.0],
        mask: Mask::new(1, 1),
        patch: RgbFrame::new(1, 1),
    }
}

fn meta(index: u64) -> FrameMeta {
    FrameMeta {
        index,
        pts_seconds: index as f64 / 25.0,
    }
}

fn tracker() -> Tracker {
    Tracker::new(TrackerConfig::default()).unwrap()
}

#[test]
fn default_config_is_valid_and_bad_values_are_rejected() {
    assert_eq!(TrackerConfig::default().validate(), Ok(()));
    let bad = [
        TrackerConfig {
            min_observations: 0,
            ..Default::default()
        },
        TrackerConfig {
            max_displacement_px: f32::NAN,
            ..Default::default()
        },
        TrackerConfig {
            max_displacement_px: -1.0,
            ..Default::default()
        },
        TrackerConfig {
            size_small_max_area_px: 8000,
            size_medium_max_area_px: 7000,
            ..Default::default()
        },
        TrackerConfig {
            velocity_smoothing: 0.0,
            ..Default::default()
        },
    ];
    for cfg in bad {
        assert!(cfg.validate().is_err(), "{cfg:?}");
        assert!(Tracker::new(cfg).is_err());
    }
}

#[test]
fn config_round_trips_and_rejects_unknown_fields() {
    let cfg = TrackerConfig {
        max_missed_frames: 2,
        ..Default::default()
    };
    let json = serde_json::to_string(&cfg).unwrap();
    assert_eq!(serde_json::from_str::<TrackerConfig>(&json).unwrap(), cfg);
    let partial: TrackerConfig = serde_json::from_str(r#"{"min_observations": 7}"#).unwrap();
    assert_eq!(partial.min_observations, 7);
    assert_eq!(partial.max_missed_frames, DEFAULT_MAX_MISSED_FRAMES);
    assert!(serde_json::from_str::<TrackerConfig>(r#"{"max_missed": 1}"#).is_err());
}

#[test]
fn ids_start_at_one_and_new_objects_get_new_ids() {
    let mut t = tracker();
    let u = t.update(
        meta(0),
        vec![obj(0, 10.0, 10.0, 50), obj(1, 100.0, 10.0, 50)],
        &[None, None],
    );
    assert_eq!(u.track_ids, vec![1, 2]);
    assert_eq!(u.matched_previous, vec![None, None]);
    assert_eq!(u.level_index, vec![0, 1]);
    let ids: Vec<u64> = t.previous_level().iter().map(|tr| tr.id).collect();
    assert_eq!(ids, vec![1, 2]);
}

#[test]
fn ids_persist_across_a_missed_frame() {
    let mut t = tracker();
    t.update(meta(0), vec![obj(0, 10.0, 10.0, 50)], &[None]);
    // Frame 1: the object is not seen.
    let u1 = t.update(meta(1), vec![], &[]);
    assert!(u1.ended.is_empty());
    assert_eq!(t.previous_level()[0].missed, 1);
    // Frame 2: seen again, matched to the track.
    let u2 = t.update(meta(2), vec![obj(3, 14.0, 10.0, 50)], &[Some(0)]);
    assert_eq!(u2.track_ids, vec![1]);
    assert_eq!(u2.matched_previous, vec![Some((0, 0))]);
    let tr = &t.previous_level()[0];
    assert_eq!(tr.missed, 0);
    assert_eq!(tr.last_frame, 2);
    assert_eq!(tr.last.index, 3);
    // Velocity is per frame: 4 px over 2 frames.
    assert_eq!(tr.velocity, (2.0, 0.0));
    assert_eq!(t.predicted_centroid(0, 4), (18.0, 10.0));
}

#[test]
fn tracks_end_after_the_missed_limit() {
    let cfg = TrackerConfig {
        max_missed_frames: 2,
        ..Default::default()
    };
    let mut t = Tracker::new(cfg).unwrap();
    t.update(meta(0), vec![obj(0, 10.0, 10.0, 50)], &[None]);
    assert!(t.update(meta(1), vec![], &[]).ended.is_empty());
    assert!(t.update(meta(2), vec![], &[]).ended.is_empty());
    let u = t.update(meta(3), vec![], &[]);
    assert_eq!(u.ended.len(), 1);
    let s = &u.ended[0];
    assert_eq!((s.id, s.first_frame, s.last_frame), (1, 0, 0));
    assert_eq!(s.observations, 1);
    assert!(!s.confirmed);
    assert!(t.previous_level().is_empty());
    // A later object gets a fresh id: ids are never reused.
    let u = t.update(meta(4), vec![obj(0, 10.0, 10.0, 50)], &[None]);
    assert_eq!(u.track_ids, vec![2]);
}

#[test]
fn zero_missed_frames_ends_a_track_when_first_missed() {
    let cfg = TrackerConfig {
        max_missed_frames: 0,
        ..Default::default()
    };
    let mut t = Tracker::new(cfg).unwrap();
    t.update(meta(0), vec![obj(0, 10.0, 10.0, 50)], &[None]);
    assert_eq!(t.update(meta(1), vec![], &[]).ended.len(), 1);
}

#[test]
fn confirmation_after_min_observations() {
    let mut t = tracker(); // min_observations = 3
    let u = t.update(meta(0), vec![obj(0, 10.0, 10.0, 50)], &[None]);
    assert_eq!(u.confirmed, vec![false]);
    let u = t.update(meta(1), vec![obj(0, 12.0, 10.0, 50)], &[Some(0)]);
    assert_eq!(u.confirmed, vec![false]);
    assert_eq!(t.confirmed(1), Some(false));
    let u = t.update(meta(2), vec![obj(0, 14.0, 10.0, 50)], &[Some(0)]);
    assert_eq!(u.confirmed, vec![true]);
    assert_eq!(t.confirmed(1), Some(true));
    // Stays confirmed through a miss.
    t.update(meta(3), vec![], &[]);
    assert_eq!(t.confirmed(1), Some(true));
    assert_eq!(t.confirmed(99), None);
}

#[test]
fn min_observations_one_confirms_at_once() {
    let cfg = TrackerConfig {
        min_observations: 1,
        ..Default::default()
    };
    let mut t = Tracker::new(cfg).unwrap();
    let u = t.update(meta(0), vec![obj(0, 10.0, 10.0, 50)], &[None]);
    assert_eq!(u.confirmed, vec![true]);
}

#[test]
fn path_length_area_and_size_class_in_the_summary() {
    let mut t = tracker();
    // 3-4-5 steps: (0,0) -> (3,4) -> (6,8) -> missed -> (12,16) = 5 + 5 + 10.
    t.update(meta(10), vec![obj(0, 0.0, 0.0, 100)], &[None]);
    t.update(meta(11), vec![obj(0, 3.0, 4.0, 200)], &[Some(0)]);
    t.update(meta(12), vec![obj(0, 6.0, 8.0, 2400)], &[Some(0)]);
    t.update(meta(13), vec![], &[]);
    t.update(meta(14), vec![obj(0, 12.0, 16.0, 700)], &[Some(0)]);
    let s = t.finish();
    assert_eq!(s.len(), 1);
    let s = &s[0];
    assert_eq!(s.path_length_px, 20.0);
    assert_eq!(s.observations, 4);
    assert_eq!((s.first_frame, s.last_frame), (10, 14));
    assert_eq!((s.first_pts, s.last_pts), (10.0 / 25.0, 14.0 / 25.0));
    assert_eq!(s.mean_area_px, 850.0); // (100 + 200 + 2400 + 700) / 4
    assert_eq!(s.size_class, SizeClass::Medium);
    assert!(s.confirmed);
    assert!(t.previous_level().is_empty());
}

#[test]
fn size_classes_follow_the_limits() {
    let cfg = TrackerConfig::default();
    assert_eq!(
        cfg.size_class(DEFAULT_SIZE_SMALL_MAX_AREA_PX),
        SizeClass::Small
    );
    assert_eq!(
        cfg.size_class(DEFAULT_SIZE_SMALL_MAX_AREA_PX + 1),
        SizeClass::Medium
    );
    assert_eq!(
        cfg.size_class(DEFAULT_SIZE_MEDIUM_MAX_AREA_PX),
        SizeClass::Medium
    );
    assert_eq!(
        cfg.size_class(DEFAULT_SIZE_MEDIUM_MAX_AREA_PX + 1),
        SizeClass::Large
    );
}

#[test]
fn velocity_is_smoothed() {
    let mut t = tracker(); // smoothing 0.5
    t.update(meta(0), vec![obj(0, 0.0, 0.0, 50)], &[None]);
    t.update(meta(1), vec![obj(0, 4.0, 0.0, 50)], &[Some(0)]);
    assert_eq!(t.previous_level()[0].velocity, (4.0, 0.0));
    t.update(meta(2), vec![obj(0, 6.0, 2.0, 50)], &[Some(0)]);
    // 0.5 * (2, 2) + 0.5 * (4, 0)
    assert_eq!(t.previous_level()[0].velocity, (3.0, 1.0));
}

#[test]
fn gating_around_the_predicted_centroid() {
    let cfg = TrackerConfig {
        max_displacement_px: 40.0,
        ..TrackerConfig::default()
    };
    let mut t = Tracker::new(cfg).unwrap();
    t.update(meta(0), vec![obj(0, 100.0, 100.0, 50)], &[None]);
    t.update(meta(1), vec![obj(0, 110.0, 100.0, 50)], &[Some(0)]);
    // Predicted at frame 2: (120, 100); the radius is inclusive.
    assert!(!t.is_plausible(0, &obj(0, 150.0, 130.0, 50), 2)); // 42.4 px away
    assert!(t.is_plausible(0, &obj(0, 144.0, 132.0, 50), 2)); // 40 px away
    assert!(t.is_plausible(0, &obj(0, 160.0, 100.0, 50), 2));
    assert!(!t.is_plausible(0, &obj(0, 161.0, 100.0, 50), 2));
    assert!(t.is_plausible(0, &obj(0, 80.0, 100.0, 50), 2));
    assert!(!t.is_plausible(0, &obj(0, 79.0, 100.0, 50), 2));
    // Without the prediction the last centroid (110, 100) would accept 79 px.
    assert!(!t.is_plausible(5, &obj(0, 120.0, 100.0, 50), 2));
}

#[test]
fn bad_assignments_start_new_tracks() {
    let mut t = tracker();
    t.update(meta(0), vec![obj(0, 10.0, 10.0, 50)], &[None]);
    // Two objects claim track 0, a third names a track that does not exist, a fourth has
    // no entry at all.
    let u = t.update(
        meta(1),
        vec![
            obj(0, 11.0, 10.0, 50),
            obj(1, 12.0, 10.0, 50),
            obj(2, 13.0, 10.0, 50),
            obj(3, 14.0, 10.0, 50),
        ],
        &[Some(0), Some(0), Some(7)],
    );
    assert_eq!(u.track_ids, vec![1, 2, 3, 4]);
    assert_eq!(u.matched_previous, vec![Some((0, 0)), None, None, None]);
    assert_eq!(t.previous_level().len(), 4);
}

#[test]
fn level_index_points_at_the_object_after_removals() {
    let cfg = TrackerConfig {
        max_missed_frames: 0,
        ..Default::default()
    };
    let mut t = Tracker::new(cfg).unwrap();
    t.update(
        meta(0),
        vec![obj(0, 10.0, 10.0, 50), obj(1, 50.0, 10.0, 50)],
        &[None, None],
    );
    // Track 1 (index 0) is missed and ends; track 2 continues; one new object.
    let u = t.update(
        meta(1),
        vec![obj(0, 90.0, 10.0, 50), obj(1, 52.0, 10.0, 50)],
        &[None, Some(1)],
    );
    assert_eq!(u.ended.len(), 1);
    assert_eq!(u.ended[0].id, 1);
    assert_eq!(u.track_ids, vec![3, 2]);
    for (i, &li) in u.level_index.iter().enumerate() {
        let tr = &t.previous_level()[li];
        assert_eq!(tr.id, u.track_ids[i]);
        assert_eq!(tr.last.index, i as u32);
    }
    let mut obs = Vec::new();
    t.observations(&u, ReferencePoint::Centroid, &mut obs);
    assert_eq!(
        obs,
        vec![
            TrackObservation::new(3, (90.0, 10.0), false),
            TrackObservation::new(2, (52.0, 10.0), false),
        ]
    );
}

fn boxed(index: u32, x: u32, y: u32, w: u32, h: u32) -> DetectedObject {
    DetectedObject {
        bbox: BBox {
            x,
            y,
            width: w,
            height: h,
        },
        ..obj(index, (x + w / 2) as f32, (y + h / 2) as f32, w * h)
    }
}

#[test]
fn new_tracks_name_the_tracks_they_merged_from_or_split_off() {
    let mut t = tracker();
    // Two confirmed vehicles moving down side by side, plus an unconfirmed blob.
    for f in 0..3u64 {
        let y = 10 + 4 * f as u32;
        let asg = if f == 0 {
            vec![None, None]
        } else {
            vec![Some(0), Some(1)]
        };
        t.update(
            meta(f),
            vec![boxed(0, 10, y, 10, 10), boxed(1, 24, y, 10, 10)],
            &asg,
        );
    }
    t.update(meta(3), vec![boxed(0, 60, 60, 4, 4)], &[None]);
    // Frame 4: one blob holding both predicted centroids (and the unconfirmed blob's).
    let u = t.update(meta(4), vec![boxed(0, 8, 20, 30, 16)], &[None]);
    assert_eq!(u.track_ids, vec![4]);
    assert_eq!(u.merged_from[0].as_slice(), &[1, 2]);
    assert!(u.split_from[0].is_empty());
    // Frame 5: the blob continues and a new object appears inside its previous box.
    let u = t.update(
        meta(5),
        vec![boxed(0, 8, 24, 20, 14), boxed(1, 30, 26, 6, 6)],
        &[Some(3), None],
    );
    assert_eq!(u.track_ids, vec![4, 5]);
    assert!(u.merged_from.iter().all(|p| p.is_empty()));
    assert!(u.split_from[0].is_empty());
    assert_eq!(u.split_from[1].as_slice(), &[4]);
    let mut obs = Vec::new();
    t.observations(&u, ReferencePoint::Centroid, &mut obs);
    assert_eq!(obs[1].split_from.as_slice(), &[4]);
    assert_eq!(obs[1].centroid, (33.0, 29.0));
}

#[test]
fn finish_ends_all_in_id_order() {
    let mut t = tracker();
    t.update(
        meta(0),
        vec![obj(0, 10.0, 10.0, 50), obj(1, 50.0, 10.0, 50)],
        &[None, None],
    );
    t.update(meta(1), vec![obj(0, 200.0, 10.0, 50)], &[None]);
    let ids: Vec<u64> = t.finish().iter().map(|s| s.id).collect();
    assert_eq!(ids, vec![1, 2, 3]);
    assert!(t.finish().is_empty());
}

#[test]
fn update_into_reuses_the_buffer_and_matches_update() {
    let mut a = tracker();
    let mut b = tracker();
    let mut out = TrackerUpdate::default();
    for f in 0..12u64 {
        let objs = if f % 5 == 4 {
            vec![]
        } else {
            vec![obj(0, f as f32 * 2.0, 5.0, 40), obj(1, 90.0, f as f32, 40)]
        };
        let asg: Vec<Option<usize>> = (0..objs.len())
            .map(|i| (i < a.previous_level().len()).then_some(i))
            .collect();
        let expected = a.update(meta(f), objs.clone(), &asg);
        b.update_into(meta(f), objs, &asg, &mut out);
        assert_eq!(out, expected, "frame {f}");
    }
}

#[test]
fn same_input_same_output() {
    let run = || {
        let mut t = tracker();
        let mut log = Vec::new();
        for f in 0..30u64 {
            let x = f as f32 * 3.0;
            let mut objs = vec![obj(0, x, 20.0, 60)];
            let mut asg = vec![if f == 0 { None } else { Some(0) }];
            if f % 4 == 0 {
                objs.push(obj(1, 300.0 - x, 80.0, 400));
                asg.push(None);
            }
            // Drop the first object every 7th frame to exercise misses.
            if f % 7 == 3 {
                objs.remove(0);
                asg.remove(0);
            }
            let n_prev = t.previous_level().len();
            let asg: Vec<Option<usize>> =
                asg.into_iter().map(|a| a.filter(|&i| i < n_prev)).collect();
            log.push(t.update(meta(f), objs, &asg));
        }
        (log, t.finish())
    };
    assert_eq!(run(), run());
}

#[test]
fn a_box_cut_by_the_top_border_is_followed_by_its_inner_edge() {
    // A vehicle entering at the top: the box grows down from y = 0 by 2 rows a frame, so its
    // centroid moves by only 1 px a frame.
    let mut t = tracker();
    t.set_frame_size(320, 240);
    for (f, h) in [(0u64, 10u32), (1, 12), (2, 14)] {
        let a = if f == 0 { None } else { Some(0) };
        t.update(meta(f), vec![boxed(0, 100, 0, 8, h)], &[a]);
    }
    let track = &t.previous_level()[0];
    assert_eq!(track.edge_velocity, [0.0, 0.0, 0.0, 2.0]);
    // Frame 3: the blob has split into the ghost left at the edge (rows 0-6) and the vehicle
    // (rows 8-15): the vehicle's bottom edge is where the inner edge goes, the ghost's is not.
    let ghost = boxed(0, 100, 0, 8, 7);
    let vehicle = boxed(1, 100, 8, 8, 8);
    let (dg, dv) = (
        t.motion_distance(0, &ghost, 3),
        t.motion_distance(0, &vehicle, 3),
    );
    assert!(dv < 0.5, "vehicle {dv}");
    assert!(dg > 8.0, "ghost {dg}");
    // Inside the frame a box is followed by its centroid, as before.
    let inside = boxed(0, 100, 50, 8, 8);
    let mut u = tracker();
    u.set_frame_size(320, 240);
    u.update(meta(0), vec![inside], &[None]);
    let moved = boxed(0, 100, 53, 8, 8);
    assert_eq!(u.motion_distance(0, &moved, 1), 3.0);
}

/// A tracker following one vehicle that leaves at the bottom of a 100-row frame, its box's top
/// edge at rows 88, 91, 94, ... (3 rows a frame) in frames 0 to `frames - 1`.
fn leaving_at_the_bottom(frames: u32) -> Tracker {
    let mut t = tracker();
    t.set_frame_size(320, 100);
    for f in 0..frames {
        let y = 88 + 3 * f;
        let a = if f == 0 { None } else { Some(0) };
        t.update(meta(u64::from(f)), vec![boxed(0, 100, y, 8, 100 - y)], &[a]);
    }
    t
}

#[test]
fn a_track_predicted_past_the_border_may_not_take_the_next_vehicle_there() {
    // Seen last in frame 2 with its top at row 94, then missed (too few rows left to be a blob).
    let mut t = leaving_at_the_bottom(3);
    let next = boxed(0, 100, 90, 8, 10); // the next vehicle of the lane, reaching the border
    // Frame 3: the top edge is predicted at row 97, inside: the track may still be continued.
    assert!(t.is_plausible(0, &next, 3));
    // Frame 4 (missed in frame 3): predicted at row 100, gone; the next vehicle's blob is not its
    // to take, whatever the dissimilarity says.
    t.update(meta(3), vec![], &[]);
    assert!(!t.is_plausible(0, &next, 4));
}

#[test]
fn a_track_that_leaves_through_a_border_ends_when_missed_past_it() {
    let mut t = leaving_at_the_bottom(4);
    assert!(!t.previous_level()[0].has_left(3, Some((320, 100))));
    // Frame 4: the top edge is predicted at row 100, past the border: the track ends at once
    // instead of waiting `max_missed_frames` for the next vehicle of the lane.
    let up = t.update(meta(4), vec![], &[]);
    assert_eq!(up.ended_ids().collect::<Vec<_>>(), vec![1]);
    // A track missed inside the frame is kept.
    let mut u = tracker();
    u.set_frame_size(320, 100);
    u.update(meta(0), vec![boxed(0, 100, 40, 8, 8)], &[None]);
    u.update(meta(1), vec![boxed(0, 100, 43, 8, 8)], &[Some(0)]);
    let up = u.update(meta(2), vec![], &[]);
    assert!(up.ended.is_empty());
}
