//! Tracker and counter together on the CDnet highway ground-truth masks (motion = 255), with the
//! library's segmentation for the objects and its greedy matcher on the distance to the
//! predicted centroid.

use super::{Tracker, TrackerConfig};
use crate::components::Connectivity;
use crate::count::{
    Counter, CountingConfig, CountingLine, DEFAULT_HYSTERESIS_PX, default_directions,
};
use crate::frame::{FrameMeta, Mask, RgbFrame};
use crate::matching::{CostMatrix, Matcher, MatchingConfig, MatchingMethod};
use crate::object::DetectedObject;
use crate::segment::{HoleFilling, SegmentConfig, Segmenter};
use std::collections::{BTreeMap, BTreeSet};

/// From the first scored frame (`temporalROI.txt`; earlier masks carry no motion labels), about
/// 20 s of traffic (half the sequence, to keep debug test runs short).
const FRAMES: std::ops::RangeInclusive<u64> = 470..=1100;

/// The segmentation of the test: 8-connected components of at least 50 pixels, holes kept and
/// nothing merged, i.e. the plain components of the ground-truth motion.
fn segment_config() -> SegmentConfig {
    SegmentConfig {
        min_area_px: 50,
        connectivity: Connectivity::Eight,
        holes: HoleFilling::Keep,
        merge_gap_px: 0,
    }
}

/// Greedy matching of `objects` to the tracker's previous level on the distance from each
/// track's predicted centroid, over the pairs the tracker finds plausible: one assignment entry
/// per object, as [`Tracker::update`] takes it.
fn assign_nearest(
    tracker: &Tracker,
    objects: &[DetectedObject],
    frame: u64,
    costs: &mut CostMatrix,
    matcher: &mut Matcher,
    pairs: &mut Vec<(usize, usize)>,
) -> Vec<Option<usize>> {
    costs.reset(objects.len(), tracker.previous_level().len());
    for (i, o) in objects.iter().enumerate() {
        for t in 0..tracker.previous_level().len() {
            if tracker.is_plausible(t, o, frame) {
                let p = tracker.predicted_centroid(t, frame);
                costs.set(i, t, (o.centroid.0 - p.0).hypot(o.centroid.1 - p.1));
            }
        }
    }
    // Every scored (finite) distance may be matched: the tracker's gate is the only limit.
    let cfg = MatchingConfig {
        method: MatchingMethod::Greedy,
        max_dissimilarity: f32::MAX,
        ..MatchingConfig::default()
    };
    matcher.assign_into(costs, &cfg, pairs);
    let mut assignment = vec![None; objects.len()];
    for &(i, t) in pairs.iter() {
        assignment[i] = Some(t);
    }
    assignment
}

#[test]
fn every_vehicle_crosses_three_lines_once_in_order() {
    let Some(groundtruth) = roadwatch_testkit::shared_data::require(
        "every_vehicle_crosses_three_lines_once_in_order",
        "cdnet/highway/groundtruth",
    ) else {
        return;
    };
    // All traffic on highway comes towards the camera (down the image): horizontal lines at
    // y = 100, 150, 200 across the whole frame must each count the same vehicles, "down"
    // only, in that order in time.
    let ys = [100.0, 150.0, 200.0];
    let lines = ys
        .iter()
        .enumerate()
        .map(|(i, &y)| CountingLine {
            name: format!("y{i}"),
            start: [0.0, y],
            end: [320.0, y],
            lanes: vec![],
            directions: default_directions(),
        })
        .collect();
    let cfg = CountingConfig {
        lines,
        ..Default::default()
    };
    cfg.validate_in_frame(320, 240).unwrap();
    let reference = cfg.reference_point;
    let mut counter = Counter::new(cfg).unwrap();
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let mut crossings = Vec::new();
    let mut summaries = Vec::new();
    let mut obs = Vec::new();
    let mut born_at = BTreeMap::new();
    let (mut segmenter, seg) = (Segmenter::new(), segment_config());
    let colours = RgbFrame::new(320, 240);
    let (mut costs, mut matcher, mut pairs) = (CostMatrix::default(), Matcher::new(), Vec::new());
    for f in FRAMES {
        let path = groundtruth.join(format!("gt{f:06}.png"));
        let img = image::open(&path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .to_luma8();
        let (w, h) = img.dimensions();
        let fg: Vec<u8> = img.as_raw().iter().map(|&v| u8::from(v == 255)).collect();
        let mask = Mask::from_raw(w, h, fg).unwrap();
        let objects = segmenter.segment(&mask, &colours, &seg).unwrap();
        let meta = FrameMeta {
            index: f,
            pts_seconds: f as f64 / 30.0,
        };
        let assignment =
            assign_nearest(&tracker, &objects, f, &mut costs, &mut matcher, &mut pairs);
        let update = tracker.update(meta, objects, &assignment);
        tracker.observations(&update, reference, &mut obs);
        for (o, m) in obs.iter().zip(&update.matched_previous) {
            if m.is_none() {
                born_at.insert(o.track_id, o.point);
            }
        }
        let ended: Vec<u64> = update.ended_ids().collect();
        crossings.extend(counter.update(meta, &obs, &ended));
        summaries.extend(update.ended);
    }
    let at_end = tracker.finish();
    let alive_at_end: BTreeSet<u64> = at_end.iter().map(|s| s.id).collect();
    summaries.extend(at_end);

    assert!(
        crossings.iter().all(|c| c.direction == "down"),
        "{crossings:?}"
    );
    let mut per_line: Vec<BTreeMap<u64, u64>> = vec![BTreeMap::new(); ys.len()];
    for c in &crossings {
        let li = c.line[1..].parse::<usize>().unwrap();
        assert!(
            per_line[li].insert(c.track_id, c.frame).is_none(),
            "track {} counted twice on {}",
            c.track_id,
            c.line
        );
    }
    let counted: BTreeSet<u64> = per_line.iter().flat_map(|m| m.keys().copied()).collect();
    assert!(!counted.is_empty());
    let h = DEFAULT_HYSTERESIS_PX;
    for id in &counted {
        let s = summaries.iter().find(|s| s.id == *id).unwrap();
        assert!(s.confirmed, "track {id}");
        let frames: Vec<Option<u64>> = per_line.iter().map(|m| m.get(id).copied()).collect();
        let crossed: Vec<usize> = (0..ys.len()).filter(|&i| frames[i].is_some()).collect();
        let (first, last) = (crossed[0], crossed[crossed.len() - 1]);
        // The lines crossed are consecutive, in time order, within the track's life.
        assert_eq!(
            crossed,
            (first..=last).collect::<Vec<_>>(),
            "track {id}: {frames:?}"
        );
        for w in crossed.windows(2) {
            assert!(frames[w[0]] < frames[w[1]], "track {id}: {frames:?}");
        }
        assert!(s.first_frame <= frames[first].unwrap());
        assert!(frames[last].unwrap() <= s.last_frame);
        // Skipping an earlier line only if born beyond it (split from a merged blob).
        if first > 0 {
            assert!(
                born_at[id].1 >= ys[first - 1] - h,
                "track {id}: born at {:?}",
                born_at[id]
            );
        }
        // Missing a later line only if still in view when the stream ends.
        if last + 1 < ys.len() {
            assert!(
                alive_at_end.contains(id),
                "track {id} lost before line {}",
                last + 1
            );
        }
    }
    // The totals agree with the crossings.
    let totals = counter.totals();
    for (li, m) in per_line.iter().enumerate() {
        assert_eq!(totals[2 * li].count, m.len() as u64);
        assert_eq!(totals[2 * li + 1].count, 0);
    }
}
