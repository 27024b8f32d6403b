//! Tests of the splitter on literal blobs: tracks merged into one blob keep a part each, a
//! platoon that arrives merged is cut at its notches once the size of one vehicle is known there,
//! and a lorry of the same length stays whole.

use super::*;
use crate::frame::{FrameMeta, Mask, RgbFrame};
use crate::segment::{HoleFilling, SegmentConfig, Segmenter};
use crate::track::{Tracker, TrackerConfig};

/// The one object of a frame `w` x `h` whose foreground is `rects` (x0, y0, x1, y1 exclusive).
fn blob(w: u32, h: u32, rects: &[(u32, u32, u32, u32)]) -> DetectedObject {
    let mut objs = objects(w, h, rects);
    assert_eq!(objs.len(), 1);
    objs.pop().unwrap()
}

/// A car 16 px wide and 20 long at rows `y..y + 20`, with rounded corners as the cleaning
/// leaves them (the first and last two rows 2 px narrower on each side).
fn car(x: u32, y: u32) -> Vec<(u32, u32, u32, u32)> {
    vec![
        (x + 2, y, x + 14, y + 2),
        (x, y + 2, x + 16, y + 18),
        (x + 2, y + 18, x + 14, y + 20),
    ]
}

fn meta(i: u64) -> FrameMeta {
    FrameMeta {
        index: i,
        pts_seconds: i as f64 / 30.0,
    }
}

/// A splitter that has learned cars 16 x 20 moving down around column 40, rows 40-80.
fn taught() -> Splitter {
    let mut s = Splitter::new(true, 1.8);
    s.extent = (200, 200);
    for t in 1..=6 {
        for y in [40.0, 56.0, 72.0] {
            s.model.observe(t, (48.0, y), 16, 20, (0.0, 2.0));
        }
    }
    s
}

#[test]
fn a_platoon_that_arrives_merged_is_cut_at_its_notches() {
    let mut s = taught();
    let mut rects = car(40, 30);
    rects.extend(car(40, 50));
    rects.extend(car(40, 70));
    let o = blob(120, 120, &rects);
    // Asked for in frames 3 and 4, cut in the third frame in a row.
    for f in 3..5 {
        assert_eq!(s.split(vec![o.clone()], &[], f).len(), 1, "frame {f}");
    }
    let parts = s.split(vec![o], &[], 5);
    assert_eq!(
        parts.len(),
        3,
        "{:?}",
        parts.iter().map(|p| p.bbox).collect::<Vec<_>>()
    );
    for (i, p) in parts.iter().enumerate() {
        assert_eq!(p.index, i as u32);
        assert_eq!(p.bbox.height, 20);
        assert_eq!(p.bbox.y, 30 + 20 * i as u32);
        assert_eq!(p.area_px, 16 * 16 + 2 * 2 * 12);
    }
    assert_eq!(s.was_cut(), &[true; 3]);
    assert_eq!(s.stats(), (1, 3));
}

#[test]
fn a_lorry_as_long_as_two_cars_stays_whole() {
    let mut s = taught();
    // 40 px long, flat sides: no valley.
    let o = blob(
        120,
        120,
        &[(42, 40, 54, 42), (40, 42, 56, 78), (42, 78, 54, 80)],
    );
    for f in 3..=5 {
        let parts = s.split(vec![o.clone()], &[], f);
        assert_eq!(parts, vec![o.clone()]);
        assert_eq!(s.was_cut(), &[false]);
    }
}

#[test]
fn a_joint_that_codec_noise_opens_in_single_frames_cuts_nothing() {
    // A lorry as long as two cars whose profile shows a notch in every other frame (compression
    // noise at one spot): never three frames in a row, so never cut; the same notch in three
    // frames in a row is a joint.
    let mut s = taught();
    let flat = blob(
        120,
        120,
        &[(42, 40, 54, 42), (40, 42, 56, 78), (42, 78, 54, 80)],
    );
    let mut rects = car(40, 40);
    rects.extend(car(40, 60));
    let notched = blob(120, 120, &rects);
    for f in 0..8u64 {
        let o = if f % 2 == 0 {
            notched.clone()
        } else {
            flat.clone()
        };
        assert_eq!(s.split(vec![o], &[], f).len(), 1, "frame {f}");
    }
    // Two frames in a row, then a frame not seen: the run starts again.
    for f in [8, 9, 11, 12] {
        assert_eq!(s.split(vec![notched.clone()], &[], f).len(), 1, "frame {f}");
    }
    assert_eq!(s.split(vec![notched], &[], 13).len(), 2);
}

#[test]
fn a_sliver_of_a_blob_is_no_vehicle_of_its_own() {
    // Two cars' length, but the first "car" is 4 px wide: a fringe, not a vehicle.
    let mut s = taught();
    let mut rects = vec![(46, 30, 50, 50)];
    rects.extend(car(40, 50));
    let o = blob(120, 120, &rects);
    for f in 0..5u64 {
        assert_eq!(s.split(vec![o.clone()], &[], f).len(), 1, "frame {f}");
    }
}

#[test]
fn nothing_is_cut_where_no_size_is_known_or_when_off() {
    let mut rects = car(40, 30);
    rects.extend(car(40, 50));
    let o = blob(120, 120, &rects);
    let mut fresh = Splitter::new(true, 1.8);
    assert_eq!(fresh.split(vec![o.clone()], &[], 5).len(), 1);
    let mut off = taught();
    off.enabled = false;
    assert_eq!(off.split(vec![o], &[], 5).len(), 1);
}

#[test]
fn two_tracks_merged_into_one_blob_keep_a_part_each() {
    // Two cars driving down nose to tail, seen apart for four frames, then as one blob.
    let cfg = TrackerConfig::default();
    let mut tracker = Tracker::new(cfg).unwrap();
    let mut s = Splitter::new(true, 1.8);
    for f in 0..4u64 {
        let y = 10 + 2 * f as u32;
        let a = blob(120, 160, &car(40, y));
        let b = blob(120, 160, &car(40, y + 20));
        let objs = s.split(vec![a, b], tracker.previous_level(), f);
        assert_eq!(objs.len(), 2);
        let assignment: Vec<Option<usize>> = if f == 0 {
            vec![None, None]
        } else {
            vec![Some(0), Some(1)]
        };
        let mut objs = objs;
        for (i, o) in objs.iter_mut().enumerate() {
            o.index = i as u32;
        }
        tracker.update(meta(f), objs, &assignment);
    }
    // Frame 4: one blob, rows 18..58.
    let mut rects = car(40, 18);
    rects.extend(car(40, 38));
    let merged = blob(120, 160, &rects);
    let parts = s.split(vec![merged], tracker.previous_level(), 4);
    assert_eq!(parts.len(), 2);
    assert_eq!(parts[0].bbox.y, 18);
    assert_eq!(parts[1].bbox.y, 38);
    assert!(parts.iter().all(|p| p.bbox.height == 20));
}

#[test]
fn two_tracks_on_one_vehicle_never_split_it() {
    // Two confirmed tracks whose boxes (20 long) are predicted 6 px apart: one vehicle seen
    // twice, not two vehicles.
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let mut s = Splitter::new(true, 1.8);
    for f in 0..4u64 {
        let a = blob(120, 160, &[(40, 10, 56, 30)]);
        let mut b = blob(120, 160, &[(40, 16, 56, 36)]);
        b.index = 1;
        let assignment = if f == 0 {
            vec![None, None]
        } else {
            vec![Some(0), Some(1)]
        };
        tracker.update(meta(f), vec![a, b], &assignment);
    }
    let whole = blob(120, 160, &[(40, 10, 56, 36)]);
    assert_eq!(s.split(vec![whole], tracker.previous_level(), 4).len(), 1);
}

/// Runs `frames` through a splitter and a tracker, each frame's objects continuing the tracks
/// nearest their centroids (within 12 px) or starting new ones; returns the last frame's parts.
fn follow(
    s: &mut Splitter,
    tracker: &mut Tracker,
    frames: &[Vec<DetectedObject>],
) -> Vec<DetectedObject> {
    let mut last = Vec::new();
    for (f, objs) in frames.iter().enumerate() {
        let f = f as u64;
        let parts = s.split(objs.clone(), tracker.previous_level(), f);
        let level = tracker.previous_level();
        let mut taken = vec![false; level.len()];
        let assignment: Vec<Option<usize>> = parts
            .iter()
            .map(|p| {
                let best = (0..level.len())
                    .filter(|&t| !taken[t])
                    .map(|t| {
                        let c = level[t].predicted_centroid(f);
                        (t, (p.centroid.0 - c.0).hypot(p.centroid.1 - c.1))
                    })
                    .filter(|&(_, d)| d < 12.0)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(t, _)| t);
                if let Some(t) = best {
                    taken[t] = true;
                }
                best
            })
            .collect();
        let update = tracker.update(meta(f), parts.clone(), &assignment);
        s.learn(tracker.previous_level(), &update.level_index);
        last = parts;
    }
    last
}

#[test]
fn vehicles_merged_corner_to_corner_keep_their_own_pixels() {
    // Two cars driving down in neighbouring lanes, the second one 20 px behind and 16 px to the
    // right: seen apart, then touching corner to corner. A cut along one axis would hand a
    // corner of one car to the other; the pixels go to the nearest predicted box instead.
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let mut s = Splitter::new(true, 1.8);
    let mut frames = Vec::new();
    for f in 0..5u32 {
        let y = 10 + 2 * f;
        let a = blob(120, 160, &car(40, y + 20));
        let b = blob(120, 160, &car(58, y + 1));
        frames.push(vec![a, b]);
    }
    // Frame 5: the second car is 2 px to the left, its corner on the first car's.
    let mut rects = car(40, 40);
    rects.push((54, 38, 56, 42)); // the touching corners
    rects.extend(car(56, 21));
    frames.push(vec![blob(120, 160, &rects)]);
    let parts = follow(&mut s, &mut tracker, &frames);
    assert_eq!(
        parts.len(),
        2,
        "{:?}",
        parts.iter().map(|p| p.bbox).collect::<Vec<_>>()
    );
    let mut boxes: Vec<BBox> = parts.iter().map(|p| p.bbox).collect();
    boxes.sort_by_key(|b| b.x);
    // Each part is its car, give or take the pixels where the corners touch: neither reaches far
    // into the other's rows, as a cut between columns or rows would make it.
    let (a, b) = (boxes[0], boxes[1]);
    assert!(
        a.x == 40 && a.width == 16 && (38..=40).contains(&a.y),
        "{boxes:?}"
    );
    assert_eq!(a.y + a.height, 60, "{boxes:?}");
    // The second car is placed where its own pixels are (x 56), so the touching corners' pixels
    // left of it (x 54-55, rows 38-41) may go to either car.
    assert!(
        (54..=56).contains(&b.x) && b.y == 21 && b.y + b.height <= 42,
        "{boxes:?}"
    );
}

#[test]
fn a_cut_once_made_is_kept_while_its_tracks_stay_apart() {
    // A platoon of two that arrives merged is cut at its notch; in the next frames the notch is
    // filled (codec noise), and the profile alone would not cut it, but the tracks of its parts,
    // not yet confirmed, keep it cut.
    let mut s = taught();
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let mut frames = Vec::new();
    for f in 0..MIN_EVIDENCE_FRAMES {
        let mut rects = car(40, 30 + f);
        rects.extend(car(40, 50 + f));
        frames.push(vec![blob(120, 120, &rects)]);
    }
    let first = frames.len() as u32;
    for f in first..first + 3 {
        let y = 30 + 2 * f;
        // Flat sides from the first car's top to the second car's bottom: no notch.
        frames.push(vec![blob(
            120,
            120,
            &[
                (42, y, 54, y + 2),
                (40, y + 2, 56, y + 38),
                (42, y + 38, 54, y + 40),
            ],
        )]);
    }
    let parts = follow(&mut s, &mut tracker, &frames);
    assert_eq!(
        parts.len(),
        2,
        "{:?}",
        parts.iter().map(|p| p.bbox).collect::<Vec<_>>()
    );
    // Without the first frame's cut, the same blob stays whole.
    let mut fresh = taught();
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    assert_eq!(
        follow(&mut fresh, &mut tracker, &frames[first as usize..]).len(),
        1
    );
}

/// The boxes, top first, of the last frame's parts when `frames` run through a splitter taught
/// cars ([`taught`]) and a tracker.
fn taught_boxes(frames: &[Vec<DetectedObject>]) -> Vec<BBox> {
    let mut s = taught();
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let mut boxes: Vec<BBox> = follow(&mut s, &mut tracker, frames)
        .iter()
        .map(|p| p.bbox)
        .collect();
    boxes.sort_by_key(|b| b.y);
    boxes
}

/// Frames of a car leading two vehicles of `len` rows each down the image, a pixel a frame: for
/// the first `MIN_EVIDENCE_FRAMES + 2` frames the two touch flat (one run of rows, no notch),
/// then as many frames with their joint showing. Returns the frames and how many hide the joint.
fn car_then_pair(len: u32) -> (Vec<Vec<DetectedObject>>, usize) {
    let shown = MIN_EVIDENCE_FRAMES + 2;
    let frames = (0..2 * shown)
        .map(|f| {
            let y = 24 + f;
            let mut r = car(40, y);
            if f < shown {
                r.extend(car_of(40, y + 20, 2 * len));
            } else {
                r.extend(car_of(40, y + 20, len));
                r.extend(car_of(40, y + 20 + len, len));
            }
            vec![blob(120, 140, &r)]
        })
        .collect();
    (frames, shown as usize)
}

#[test]
fn a_part_cut_by_size_is_cut_again_when_its_own_joint_shows() {
    // Three cars arrive merged; at first only the joint between the first and the second shows a
    // notch (the last two touch flat), so the first cut makes two parts, the last two cars in
    // one. Once their joint shows too, the tracks keep the first cut and that part is cut again
    // by size: three parts, as the tracks would not cut it, since one track holds both cars.
    let (frames, hidden) = car_then_pair(20);
    let first = taught_boxes(&frames[..hidden]);
    assert_eq!(first.len(), 2, "{first:?}");
    assert!(
        first.iter().any(|b| (38..=41).contains(&b.height)),
        "{first:?}"
    );
    let boxes = taught_boxes(&frames);
    assert_eq!(boxes.len(), 3, "{boxes:?}");
    assert!(
        boxes.iter().all(|b| (19..=21).contains(&b.height)),
        "{boxes:?}"
    );
}

#[test]
fn a_part_cut_by_size_needs_less_length_to_be_cut_again() {
    // As above, but the last two cars are 17 rows long each: their part is 1.7 vehicles long,
    // under `split_min_ratio` (1.8) and over `MIN_AGAIN_RATIO`, so it is cut again, while the
    // same two cars arriving on their own stay one blob.
    let (frames, _) = car_then_pair(17);
    let boxes = taught_boxes(&frames);
    assert_eq!(boxes.len(), 3, "{boxes:?}");
    let alone: Vec<Vec<DetectedObject>> = (0..2 * MIN_EVIDENCE_FRAMES)
        .map(|f| {
            let mut r = car_of(40, 44 + f, 17);
            r.extend(car_of(40, 61 + f, 17));
            vec![blob(120, 140, &r)]
        })
        .collect();
    assert_eq!(taught_boxes(&alone).len(), 1);
}

#[test]
fn a_vehicle_no_track_holds_yet_gets_a_part_of_its_own() {
    // Two cars followed apart, nose to tail 3 px apart, then one blob with a third car, never
    // seen before, right behind the second: its pixels are far from both predicted boxes.
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let mut s = Splitter::new(true, 1.8);
    let mut frames = Vec::new();
    for f in 0..5u32 {
        let y = 10 + 2 * f;
        frames.push(vec![
            blob(120, 200, &car(40, y)),
            blob(120, 200, &car(40, y + 23)),
        ]);
    }
    let mut rects = car(40, 20);
    rects.push((46, 40, 50, 43)); // the first two touch
    rects.extend(car(40, 43));
    rects.extend(car(40, 63));
    frames.push(vec![blob(120, 200, &rects)]);
    let parts = follow(&mut s, &mut tracker, &frames);
    let boxes: Vec<BBox> = parts.iter().map(|p| p.bbox).collect();
    assert_eq!(parts.len(), 3, "{boxes:?}");
    let mut ys: Vec<u32> = boxes.iter().map(|b| b.y).collect();
    ys.sort_unstable();
    assert_eq!(ys[0], 20, "{boxes:?}");
    assert!((41..=43).contains(&ys[1]) && ys[2] >= 63, "{boxes:?}");
}

/// A car 16 px wide and `len` long at rows `y..y + len`, rounded as [`car`].
fn car_of(x: u32, y: u32, len: u32) -> Vec<(u32, u32, u32, u32)> {
    vec![
        (x + 2, y, x + 14, y + 2),
        (x, y + 2, x + 16, y + len - 2),
        (x + 2, y + len - 2, x + 14, y + len),
    ]
}

#[test]
fn a_blob_at_the_border_the_traffic_crosses_is_not_cut_by_size() {
    // Two cars' length with a notch, against the top border (vehicles entering, or the ghost of
    // an entry beside one): its length is cut by the border, so nothing is cut; 2 px lower, the
    // same blob is.
    let mut s = taught();
    let mut rects = car(40, 0);
    rects.extend(car(40, 20));
    let o = blob(120, 120, &rects);
    for f in 0..5u64 {
        assert_eq!(s.split(vec![o.clone()], &[], f).len(), 1, "frame {f}");
    }
    let mut s = taught();
    let mut rects = car(40, 2);
    rects.extend(car(40, 22));
    let o = blob(120, 120, &rects);
    assert_eq!(
        (0..5u64)
            .map(|f| s.split(vec![o.clone()], &[], f).len())
            .last(),
        Some(2)
    );
}

#[test]
fn one_long_car_is_no_platoon_where_cars_vary_in_length() {
    // A car of 20 px and one of 17 px nose to tail: 1.85 cars of the median 20 px. Where a third
    // of the cars seen alone were 30 px long, that is less than a long car and half a car more,
    // so it stays whole; where all were 20 px, it is cut.
    let mut rects = car(40, 30);
    rects.extend(car_of(40, 50, 17));
    let o = blob(120, 120, &rects);
    let mut uniform = taught();
    let cut = (0..5u64)
        .map(|f| uniform.split(vec![o.clone()], &[], f).len())
        .last();
    assert_eq!(cut, Some(2));
    let mut varied = taught();
    for t in 7..=9 {
        for y in [40.0, 56.0] {
            varied.model.observe(t, (48.0, y), 16, 30, (0.0, 2.0));
        }
    }
    for f in 0..5u64 {
        assert_eq!(varied.split(vec![o.clone()], &[], f).len(), 1, "frame {f}");
    }
}

#[test]
fn tracks_merged_into_one_blob_are_placed_by_their_own_pixels() {
    // Two cars driving down nose to tail at 2 px a frame, seen apart, then one blob in which
    // both have stopped: their predicted boxes are 2 px too far down, but each car's own pixels
    // fit the blob where it is, so the cut is at the joint, not 2 px into the second car.
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let mut s = Splitter::new(true, 1.8);
    let mut frames = Vec::new();
    for f in 0..5u32 {
        let y = 10 + 2 * f;
        frames.push(vec![
            blob(120, 200, &car(40, y)),
            blob(120, 200, &car(40, y + 21)),
        ]);
    }
    // Frame 5: stopped where frame 4 had them, the gap closed by a 4 px bridge.
    let mut rects = car(40, 18);
    rects.push((46, 38, 50, 39));
    rects.extend(car(40, 39));
    frames.push(vec![blob(120, 200, &rects)]);
    let parts = follow(&mut s, &mut tracker, &frames);
    let mut boxes: Vec<BBox> = parts.iter().map(|p| p.bbox).collect();
    boxes.sort_by_key(|b| b.y);
    assert_eq!(parts.len(), 2, "{boxes:?}");
    // The bridge row 38 may go to either car.
    assert_eq!(boxes[0].y, 18, "{boxes:?}");
    assert!(
        (38..=39).contains(&(boxes[0].y + boxes[0].height)),
        "{boxes:?}"
    );
    assert!((38..=39).contains(&boxes[1].y), "{boxes:?}");
    assert_eq!(boxes[1].y + boxes[1].height, 59, "{boxes:?}");
}

#[test]
fn a_vehicle_dragging_a_trail_is_not_cut_from_it() {
    // A car moving down 2 px a frame, its blob dragging a trail that starts where the car was
    // (a ghost left behind, notched where it meets the car): the front moves, the rear does not,
    // so nothing is cut; two cars moving together are.
    let mut s = taught();
    for f in 0..8u32 {
        let mut rects = car_of(40, 30, 20 + 2 * f);
        rects.extend(car(40, 50 + 2 * f));
        let o = blob(120, 140, &rects);
        assert_eq!(s.split(vec![o], &[], f as u64).len(), 1, "frame {f}");
    }
    let mut s = taught();
    let n = (0..5u32)
        .map(|f| {
            let mut rects = car(40, 30 + 2 * f);
            rects.extend(car(40, 50 + 2 * f));
            s.split(vec![blob(120, 140, &rects)], &[], f as u64).len()
        })
        .last();
    assert_eq!(n, Some(2));
}

/// The objects of a frame `w` x `h` whose foreground is `rects`, each component its own.
fn objects(w: u32, h: u32, rects: &[(u32, u32, u32, u32)]) -> Vec<DetectedObject> {
    let mut m = Mask::new(w, h);
    for &(x0, y0, x1, y1) in rects {
        for y in y0..y1 {
            for x in x0..x1 {
                m.set(x, y, 1);
            }
        }
    }
    let f = RgbFrame::from_raw(w, h, vec![100; (w * h * 3) as usize]).unwrap();
    let cfg = SegmentConfig {
        min_area_px: 1,
        holes: HoleFilling::Keep,
        merge_gap_px: 0,
        ..SegmentConfig::default()
    };
    Segmenter::new().segment(&m, &f, &cfg).unwrap()
}

#[test]
fn the_front_and_rear_of_one_car_rejoin_and_two_cars_nose_to_tail_do_not() {
    let mut s = taught();
    // A 20 px car whose middle rows 49-52 match the road: a front of 9 rows and a rear of 7,
    // 4 px apart, more than the merge of close objects bridges.
    let halves = objects(120, 120, &[(40, 40, 56, 49), (40, 53, 56, 60)]);
    assert_eq!(halves.len(), 2);
    let joined = s.split(halves, &[], 3);
    assert_eq!(joined.len(), 1);
    assert_eq!(
        joined[0].bbox,
        BBox {
            x: 40,
            y: 40,
            width: 16,
            height: 20
        }
    );
    assert_eq!(joined[0].area_px, 16 * 16);
    assert_eq!(s.was_cut(), &[false]);
    // Two cars of the size learned there, 4 px apart: each is a whole vehicle.
    let mut rects = car(40, 36);
    rects.extend(car(40, 60));
    let pair = objects(120, 120, &rects);
    assert_eq!(pair.len(), 2);
    assert_eq!(s.split(pair, &[], 4).len(), 2);
    // Pieces side by side (two lanes) are not one behind the other.
    let beside = objects(120, 120, &[(40, 40, 48, 50), (52, 40, 60, 50)]);
    assert_eq!(s.split(beside, &[], 5).len(), 2);
}

/// A splitter whose size model has seen eight cars 16 columns wide moving down at column 48,
/// passing `rows`: five `short` rows long and three `long`, so the median is `short` and the upper
/// quartile `long`.
fn taught_lengths(short: u32, long: u32, rows: [f32; 3]) -> Splitter {
    let mut s = Splitter::new(true, 1.8);
    s.extent = (200, 200);
    for t in 1..=8 {
        let h = if t > 5 { long } else { short };
        for y in rows {
            s.model.observe(t, (48.0, y), 16, h, (0.0, 2.0));
        }
    }
    s
}

#[test]
fn the_front_and_rear_of_a_long_car_rejoin() {
    // Cars of 20 rows and, three in eight, 24 there: the median 20, the upper quartile 24.
    let mut s = taught_lengths(20, 24, [40.0, 56.0, 72.0]);
    let e = s.model.expected((48.0, 50.0)).expect("taught");
    assert_eq!((e.height, e.long_height), (20.0, 24.0));
    // A 26-row car whose rows 52-55 match the road: a front of 12 rows and a rear of 10, 4 px
    // apart; together 1.3 of the median car, under 1.25 of a long one.
    let halves = objects(120, 120, &[(40, 40, 56, 52), (40, 56, 56, 66)]);
    assert_eq!(halves.len(), 2);
    assert_eq!(s.split(halves.clone(), &[], 3).len(), 1);
    // Judged by the median car alone they would stay apart.
    let (front, rear) = (&halves[0].bbox, &halves[1].bbox);
    assert!(!join::pieces_of_one(front, rear, Axis::Rows, 20.0, 20.0));
    assert!(join::pieces_of_one(front, rear, Axis::Rows, 20.0, 24.0));
}

#[test]
fn a_car_whose_dark_roof_is_a_third_of_it_rejoins_and_a_wider_gap_stays_apart() {
    // Cars of 28 rows and, three in eight, 36: the median 28, the upper quartile 36.
    let mut s = taught_lengths(28, 36, [56.0, 72.0, 88.0]);
    let e = s.model.expected((48.0, 70.0)).expect("taught");
    assert_eq!((e.height, e.long_height), (28.0, 36.0));
    // A front of 8 rows and a rear of 13, 8 rows apart: the gap 0.29 of the median car (a
    // generalisation scene's car, seed 13, fell apart so for a frame, and its front became a
    // track of its own that was counted too).
    let car = objects(120, 120, &[(40, 53, 56, 61), (40, 69, 56, 82)]);
    assert_eq!(car.len(), 2);
    assert_eq!(s.split(car, &[], 3).len(), 1);
    // 11 rows apart, 0.39 of a car: two things, not one vehicle.
    let apart = objects(120, 120, &[(40, 50, 56, 58), (40, 69, 56, 82)]);
    assert_eq!(s.split(apart, &[], 4).len(), 2);
}

#[test]
fn each_half_of_a_blob_has_its_own_centroid() {
    // A wide near car (rows 40..60, columns 10..40) behind which a narrow far one (rows 20..40,
    // columns 20..30) is merged: the halves along the rows are the two cars.
    let o = blob(100, 100, &[(20, 20, 30, 40), (10, 40, 40, 60)]);
    let [far, near] = cut::half_centroids(&o, Axis::Rows);
    assert_eq!(far, (24.5, 29.5));
    assert_eq!(near, (24.5, 49.5));
    // Along the columns the left half holds columns 10..25 of the near car and 20..25 of the far.
    let [left, right] = cut::half_centroids(&o, Axis::Columns);
    assert!(left.0 < 20.0 && right.0 > 29.0, "{left:?} {right:?}");
}
