//! Tests of the whole pipeline: scale, overlap, config forms.

use super::*;
use crate::background::StoppedMargin;
use crate::count::CountingLine;
use crate::resample::upscale_rgb_nearest;

const W: u32 = 320;
const H: u32 = 240;
const LINE_Y: f32 = 120.25;

/// A textured road with two textured vehicles driving down two lanes (speeds 4 and 3 px per
/// frame) across a horizontal line at `LINE_Y`; frame 0 is empty (the initial background).
fn frame(i: u32) -> RgbFrame {
    let mut f = RgbFrame::new(W, H);
    for y in 0..H {
        for x in 0..W {
            let n = (x * 7 + y * 13) % 17;
            f.put_pixel(x, y, [90 + n as u8, 100 + (n as u8 / 2), 95]);
        }
    }
    let vehicles = [
        (60u32, 4i32, 3u32, [200u8, 40, 40]),
        (200, 3, 12, [30, 60, 210]),
    ];
    for (x0, speed, start, colour) in vehicles {
        if i < start {
            continue;
        }
        let top = 8 + speed * (i - start) as i32;
        for dy in 0..16i32 {
            for dx in 0..26u32 {
                let y = top + dy;
                if !(0..H as i32).contains(&y) {
                    continue;
                }
                let t = ((dx * 5 + dy as u32 * 3) % 9) as u8 * 6;
                let c = [
                    colour[0].saturating_add(t),
                    colour[1].saturating_add(t),
                    colour[2],
                ];
                f.put_pixel(x0 + dx, y as u32, c);
            }
        }
    }
    f
}

fn config(scale: u32) -> PipelineConfig {
    let s = scale as f32;
    let c = (s - 1.0) * 0.5;
    let mut cfg = PipelineConfig {
        input: InputConfig {
            scale: ProcessingScale::Factor(scale),
        },
        ..PipelineConfig::default()
    };
    cfg.counting.lines = vec![CountingLine {
        name: "line".into(),
        start: [0.0 * s + c, LINE_Y * s + c],
        end: [(W - 1) as f32 * s + c, LINE_Y * s + c],
        lanes: vec![0.5],
        directions: crate::count::default_directions(),
    }];
    cfg.counting.hysteresis_px *= s;
    cfg
}

fn run_sequential(cfg: PipelineConfig, scale: u32, frames: u32) -> (Vec<FrameReport>, Pipeline) {
    let mut p = Pipeline::new(cfg).unwrap();
    let mut big = RgbFrame::new(W * scale, H * scale);
    let reports = (0..frames)
        .map(|i| {
            let meta = FrameMeta {
                index: i as u64,
                pts_seconds: i as f64 / 30.0,
            };
            let f = frame(i);
            if scale > 1 {
                upscale_rgb_nearest(&f, scale, &mut big).unwrap();
                p.process(meta, &big).unwrap()
            } else {
                p.process(meta, &f).unwrap()
            }
        })
        .collect();
    (reports, p)
}

#[test]
fn upscaled_scene_at_scale_3_gives_the_same_counts_in_input_pixels() {
    let (small, mut ps) = run_sequential(config(1), 1, 70);
    let (big, mut pb) = run_sequential(config(3), 3, 70);
    assert_eq!(pb.scale(), 3);
    assert_eq!(ps.scale(), 1);
    let totals = ps.totals();
    // Both vehicles cross the line downwards, one in each lane.
    assert_eq!(totals.iter().map(|t| t.count).sum::<u64>(), 2, "{totals:?}");
    assert_eq!(pb.totals(), totals);
    assert_eq!(pb.stats(), ps.stats());
    for (a, b) in small.iter().zip(&big) {
        assert_eq!(a.crossings, b.crossings);
        assert_eq!(a.objects.len(), b.objects.len());
        for (o, q) in a.objects.iter().zip(&b.objects) {
            assert_eq!(q.bbox.x, 3 * o.bbox.x);
            assert_eq!(q.bbox.width, 3 * o.bbox.width);
            assert_eq!(
                q.centroid,
                (3.0 * o.centroid.0 + 1.0, 3.0 * o.centroid.1 + 1.0)
            );
            assert_eq!(q.area_px, 9 * o.area_px);
            assert_eq!(q.track_id, o.track_id);
        }
        for (m, n) in a.matches.iter().zip(&b.matches) {
            assert!((n.displacement.0 - 3.0 * m.displacement.0).abs() < 1e-3);
            assert!((n.displacement.1 - 3.0 * m.displacement.1).abs() < 1e-3);
            assert_eq!(n.dissimilarity, m.dissimilarity);
        }
    }
    let (es, eb) = (ps.finish(), pb.finish());
    assert_eq!(es.len(), eb.len());
    for (s, b) in es.iter().zip(&eb) {
        assert_eq!(b.path_length_px, 3.0 * s.path_length_px);
    }
}

#[test]
fn overlapped_processing_equals_sequential() {
    let (sequential, ps) = run_sequential(config(1), 1, 60);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let (overlapped, po) = pool.install(|| {
        let mut p = Pipeline::new(config(1)).unwrap();
        let mut reports = Vec::new();
        let mut pending = None;
        for i in 0..60 {
            let meta = FrameMeta {
                index: i as u64,
                pts_seconds: i as f64 / 30.0,
            };
            let (report, detected) = p.process_overlapped(pending.take(), meta, &frame(i));
            reports.extend(report);
            pending = Some(detected.unwrap());
        }
        if let Some(d) = pending {
            reports.push(p.associate(d));
        }
        (reports, p)
    });
    assert!(sequential.iter().any(|r| !r.matches.is_empty()));
    assert_eq!(overlapped, sequential);
    assert_eq!(po.totals(), ps.totals());
    assert_eq!(po.stats(), ps.stats());
}

/// The road of [`frame`] with one textured vehicle driving down 3 px a frame from frame 50 (after
/// the bootstrap) and standing from frame 80 on.
fn stopping_frame(i: u32) -> RgbFrame {
    let mut f = frame(0);
    if i < 50 {
        return f;
    }
    let top = 8 + 3 * (i.min(80) - 50);
    for dy in 0..16 {
        for dx in 0..26u32 {
            let t = ((dx * 5 + dy * 3) % 9) as u8 * 6;
            f.put_pixel(100 + dx, top + dy, [200u8.saturating_add(t), 40 + t, 40]);
        }
    }
    f
}

#[test]
fn a_stopped_vehicles_box_reaches_the_background_the_same_overlapped() {
    let run = |overlapped: bool, margin: StoppedMargin| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        pool.install(|| {
            let mut cfg = config(1);
            cfg.detection.background.stopped_margin = margin;
            let mut p = Pipeline::new(cfg).unwrap();
            let mut reports = Vec::new();
            let mut pending = None;
            let mut stood = 0;
            for i in 0..140 {
                let meta = FrameMeta {
                    index: i as u64,
                    pts_seconds: i as f64 / 30.0,
                };
                let f = stopping_frame(i);
                if overlapped {
                    let (report, detected) = p.process_overlapped(pending.take(), meta, &f);
                    reports.extend(report);
                    pending = Some(detected.unwrap());
                } else {
                    reports.push(p.process(meta, &f).unwrap());
                }
                stood += usize::from(!p.association.stopped_for(i as u64 + 1).is_empty());
            }
            if let Some(d) = pending {
                reports.push(p.associate(d));
            }
            (reports, p.background_rgb().unwrap(), stood)
        })
    };
    let (sequential, bg, stood) = run(false, StoppedMargin::Tracks);
    // The vehicle stands from frame 80: its track is handed over as stopped within a few frames.
    assert!(stood > 40, "{stood}");
    let (overlapped, bg_o, _) = run(true, StoppedMargin::Tracks);
    assert_eq!(overlapped, sequential);
    assert_eq!(bg_o, bg);
    // With the rule off the detector gets no boxes, and the background differs.
    let (_, bg_off, _) = run(false, StoppedMargin::Off);
    assert_ne!(bg_off, bg);
}

#[test]
fn auto_scale_rule_and_config_forms() {
    let auto = ProcessingScale::Auto;
    for (w, f) in [
        (320, 1),
        (480, 1),
        (719, 1),
        (720, 2),
        (1280, 3),
        (1920, 4),
        (3840, 8),
        (9999, 8),
    ] {
        assert_eq!(auto.factor_for(w), f, "width {w}");
    }
    let json = serde_json::to_string(&InputConfig::default()).unwrap();
    assert_eq!(json, r#"{"scale":"auto"}"#);
    let two: InputConfig = serde_json::from_str(r#"{"scale": 2}"#).unwrap();
    assert_eq!(two.scale, ProcessingScale::Factor(2));
    assert!(serde_json::from_str::<InputConfig>(r#"{"scale": "big"}"#).is_err());
    for bad in [0, 9] {
        let cfg = InputConfig {
            scale: ProcessingScale::Factor(bad),
        };
        assert!(cfg.validate().is_err());
    }
    assert!(InputConfig::default().validate().is_ok());
}

#[test]
fn frames_smaller_than_the_factor_are_rejected() {
    let mut p = Pipeline::new(PipelineConfig {
        input: InputConfig {
            scale: ProcessingScale::Factor(8),
        },
        ..PipelineConfig::default()
    })
    .unwrap();
    let err = p.process(FrameMeta::default(), &RgbFrame::new(7, 40));
    assert!(matches!(err, Err(PipelineError::Frame(_))), "{err:?}");
}

#[test]
fn config_tree_reads_and_writes_the_detection_sections_at_the_top_level() {
    let cfg = PipelineConfig::default();
    let json = serde_json::to_value(&cfg).unwrap();
    let top = json.as_object().unwrap();
    for key in [
        "input",
        "background",
        "filter",
        "threshold",
        "shadow",
        "cleaning",
        "cast_shadow",
        "segmentation",
        "dissimilarity",
        "ga",
        "matching",
        "tracking",
        "counting",
    ] {
        assert!(top.contains_key(key), "{key} missing from {json}");
    }
    assert!(!top.contains_key("detection"), "{json}");
    assert_eq!(serde_json::from_value::<PipelineConfig>(json).unwrap(), cfg);
    let median: PipelineConfig = serde_json::from_str(r#"{"filter": {"kind": "median"}}"#).unwrap();
    assert_eq!(
        median.detection.filter.kind,
        crate::smooth::SmoothingFilter::Median
    );
    for (bad, name) in [
        (r#"{"bogus": 1}"#, "bogus"),
        (r#"{"detection": {}}"#, "detection"),
        (r#"{"filter": {"bogus": 1}}"#, "bogus"),
    ] {
        let err = serde_json::from_str::<PipelineConfig>(bad).unwrap_err();
        assert!(err.to_string().contains(name), "{bad}: {err}");
    }
}

/// `config(1)` with the bootstrap's 45 frames held and replayed (the default mode).
fn replay_config() -> PipelineConfig {
    let mut cfg = config(1);
    assert_eq!(
        cfg.detection.background.bootstrap_mode,
        crate::background::BootstrapMode::Replay
    );
    cfg.detection.background.bootstrap_frames = 45;
    cfg
}

/// Every frame's report, in order: the replayed ones with the bootstrap's last frame.
fn flatten(reports: Vec<FrameReport>) -> Vec<FrameReport> {
    reports
        .into_iter()
        .flat_map(FrameReport::into_frames)
        .collect()
}

#[test]
fn a_replayed_bootstrap_reports_the_held_frames_with_their_own_frames() {
    let mut progressive = replay_config();
    progressive.detection.background.bootstrap_mode = crate::background::BootstrapMode::Progressive;
    let (progressive, mut pp) = run_sequential(progressive, 1, 70);
    let (replayed, mut pr) = run_sequential(replay_config(), 1, 70);
    // The held frames (0..44) have placeholder reports; their reports come with frame 44.
    for r in &replayed[..44] {
        assert!(r.held && r.objects.is_empty() && r.crossings.is_empty() && r.matches.is_empty());
        assert!(r.clone().into_frames().next().is_none());
    }
    assert_eq!(replayed[44].meta.index, 44);
    assert!(!replayed[44].held);
    assert_eq!(replayed[44].replayed.len(), 44);
    let flat = flatten(replayed);
    let indices: Vec<u64> = flat.iter().map(|r| r.meta.index).collect();
    assert_eq!(indices, (0..70).collect::<Vec<u64>>());
    // The vehicles are seen from their first frames (vehicle 1 enters in frame 3, vehicle 2 in
    // frame 12), under one track each.
    assert!(flat[3..44].iter().all(|r| !r.objects.is_empty()));
    let tracks: std::collections::BTreeSet<u64> = flat
        .iter()
        .flat_map(|r| r.objects.iter().map(|o| o.track_id))
        .collect();
    assert_eq!(tracks.len(), 2, "{tracks:?}");
    let all = |reports: &[FrameReport]| -> Vec<(u64, String, u32)> {
        reports
            .iter()
            .flat_map(|r| &r.crossings)
            .map(|c| (c.frame, c.direction.clone(), c.lane))
            .collect()
    };
    // Vehicle 1 crosses in frame 31, during the hold; vehicle 2 after it, in frame 50; each in
    // its own frame's report.
    let (a, b) = (all(&progressive), all(&flat));
    assert_eq!(b.len(), 2, "{b:?}");
    assert!(b[0].0 < 44, "{b:?}");
    for r in &flat {
        assert!(r.crossings.iter().all(|c| c.frame == r.meta.index));
    }
    assert_eq!(a, b);
    assert_eq!(pr.totals(), pp.totals());
    // Each frame is counted once.
    assert_eq!(pr.stats().frames, 70);
    assert_eq!(pr.finish().len(), pp.finish().len());
}

#[test]
fn a_replayed_bootstrap_gives_the_same_reports_overlapped_and_for_short_streams() {
    let (sequential, _) = run_sequential(replay_config(), 1, 60);
    let mut p = Pipeline::new(replay_config()).unwrap();
    let mut reports = Vec::new();
    let mut pending = None;
    for i in 0..60 {
        let meta = FrameMeta {
            index: i as u64,
            pts_seconds: i as f64 / 30.0,
        };
        let (report, detected) = p.process_overlapped(pending.take(), meta, &frame(i));
        reports.extend(report);
        pending = Some(detected.unwrap());
    }
    reports.extend(pending.map(|d| p.associate(d)));
    assert_eq!(reports, sequential);
    assert!(p.replay_held().is_none());
    // A stream of 40 frames, shorter than the bootstrap: its frames are replayed when it ends,
    // reported by `replay_held`, with vehicle 1's crossing (frame 31) in frame 31's report.
    let (short, mut ps) = run_sequential(replay_config(), 1, 40);
    assert!(short.iter().all(|r| r.held));
    assert!(ps.totals().iter().all(|t| t.count == 0));
    let last = ps.replay_held().expect("the held frames");
    assert!(ps.replay_held().is_none());
    let flat: Vec<FrameReport> = last.into_frames().collect();
    assert_eq!(flat.len(), 40);
    let crossed: Vec<u64> = flat
        .iter()
        .flat_map(|r| r.crossings.iter().map(|c| c.frame))
        .collect();
    assert_eq!(crossed.len(), 1, "{crossed:?}");
    assert_eq!(flat[crossed[0] as usize].meta.index, crossed[0]);
    assert_eq!(ps.totals().iter().map(|t| t.count).sum::<u64>(), 1);
    // The same crossing as in the longer stream (whose median is of 45 frames, not 40).
    let long: Vec<u64> = flatten(sequential)
        .iter()
        .flat_map(|r| r.crossings.iter().map(|c| c.frame))
        .filter(|&f| f < 40)
        .collect();
    assert_eq!(crossed, long);
    assert!(flat[3..].iter().all(|r| !r.objects.is_empty()));
    assert!(!ps.finish().is_empty());
}

#[test]
fn the_held_frames_stay_within_the_memory_bound() {
    use crate::bootstrap::{MAX_BOOTSTRAP_BYTES, samples_within_budget};
    // 320x240 at 45 frames: 10 MB, all held; 1920x1080 processed at full size: 10 frames fit.
    assert_eq!(samples_within_budget(45, (320, 240)), 45);
    assert_eq!(samples_within_budget(45, (480, 270)), 45);
    assert_eq!(samples_within_budget(45, (1920, 1080)), 10);
    const { assert!(10 * 1920 * 1080 * 3 <= MAX_BOOTSTRAP_BYTES) };
    assert_eq!(samples_within_budget(45, (8192, 8192)), 1);
    // A pipeline that cannot hold all its frames replays when the budget is full.
    let mut cfg = replay_config();
    cfg.detection.background.bootstrap_frames = 63;
    cfg.counting.lines.clear();
    let mut p = Pipeline::new(cfg).unwrap();
    let big = RgbFrame::new(2200, 2200); // 14.5 MB a frame: 4 fit
    let meta = |i: u64| FrameMeta {
        index: i,
        pts_seconds: i as f64,
    };
    for i in 0..3 {
        assert!(p.process(meta(i), &big).unwrap().held);
    }
    let r = p.process(meta(3), &big).unwrap();
    assert!(!r.held);
    assert_eq!(r.into_frames().count(), 4);
}

#[test]
fn a_new_frame_size_during_the_hold_replays_the_held_frames_first() {
    let mut p = Pipeline::new(replay_config()).unwrap();
    let meta = |i: u64| FrameMeta {
        index: i,
        pts_seconds: i as f64 / 30.0,
    };
    for i in 0..20 {
        assert!(p.process(meta(i.into()), &frame(i)).unwrap().held);
    }
    // Twice the size: the 20 held frames are detected against their own median and reported
    // with the first frame of the new size, which is held in turn.
    let mut big = RgbFrame::new(2 * W, 2 * H);
    upscale_rgb_nearest(&frame(20), 2, &mut big).unwrap();
    let r = p.process(meta(20), &big).unwrap();
    assert!(r.held);
    let flat: Vec<FrameReport> = r.into_frames().collect();
    let indices: Vec<u64> = flat.iter().map(|r| r.meta.index).collect();
    assert_eq!(indices, (0..20).collect::<Vec<u64>>());
    assert!(flat[3..].iter().all(|r| !r.objects.is_empty()));
    let last = p.replay_held().expect("the frame of the new size");
    assert_eq!(last.meta.index, 20);
    assert!(last.replayed.is_empty());
}
