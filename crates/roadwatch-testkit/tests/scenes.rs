//! Properties of whole synthetic scenes, checked against the rendered frames and against truth
//! recomputed here independently of the generator.

use roadwatch::BBox;
use roadwatch::count::CountingLine;
use roadwatch_testkit::{
    Direction, GtBox, MIN_GAP_PX, Scene, SceneConfig, SceneMode, TruthCrossing, write_scene,
};
use std::collections::{BTreeMap, BTreeSet};

fn scene(config: SceneConfig) -> Scene {
    Scene::new(config).expect("valid config")
}

/// Background pixels between two boxes along the axis where they are farther apart.
fn box_gap(a: &BBox, b: &BBox) -> i64 {
    let (ax0, ax1) = (a.x as i64, (a.x + a.width) as i64);
    let (ay0, ay1) = (a.y as i64, (a.y + a.height) as i64);
    let (bx0, bx1) = (b.x as i64, (b.x + b.width) as i64);
    let (by0, by1) = (b.y as i64, (b.y + b.height) as i64);
    let gx = (bx0 - ax1).max(ax0 - bx1);
    let gy = (by0 - ay1).max(ay0 - by1);
    gx.max(gy)
}

fn centre(b: &BBox) -> (f64, f64) {
    (
        b.x as f64 + (b.width as f64 - 1.0) / 2.0,
        b.y as f64 + (b.height as f64 - 1.0) / 2.0,
    )
}

fn side(l: &CountingLine, p: (f64, f64)) -> f64 {
    let (sx, sy) = (l.start[0] as f64, l.start[1] as f64);
    (l.end[0] as f64 - sx) * (p.1 - sy) - (l.end[1] as f64 - sy) * (p.0 - sx)
}

fn tracks(truth: &[GtBox]) -> BTreeMap<u64, Vec<GtBox>> {
    let mut m: BTreeMap<u64, Vec<GtBox>> = BTreeMap::new();
    for b in truth {
        m.entry(b.id).or_default().push(*b);
    }
    m
}

#[test]
fn same_seed_same_scene_other_seed_other_scene() {
    let a = scene(SceneConfig::with_seed(11));
    let b = scene(SceneConfig::with_seed(11));
    // Every fourth frame (each frame is rendered on its own, from the seed and its index).
    for i in (0..a.frames()).step_by(4) {
        assert_eq!(a.render(i), b.render(i), "frame {i}");
    }
    assert_eq!(a.ground_truth(), b.ground_truth());
    assert_eq!(a.crossings(), b.crossings());
    assert_eq!(a.mot_text(), b.mot_text());
    assert_eq!(a.crossings_json(), b.crossings_json());

    let c = scene(SceneConfig::with_seed(12));
    assert_ne!(a.ground_truth(), c.ground_truth());
    assert_ne!(a.background(), c.background());
    assert_ne!(a.render(150), c.render(150));
    // Noise differs from frame to frame.
    let d = scene(SceneConfig {
        vehicles: 1,
        ..SceneConfig::with_seed(11)
    });
    assert_ne!(d.render(0), d.render(1));
}

#[test]
fn frames_render_on_their_own_in_any_order() {
    let s = scene(SceneConfig::with_seed(5));
    let forward: Vec<_> = [3u32, 100, 200].iter().map(|&i| s.render(i)).collect();
    let mut frame = s.render(359);
    for (k, &i) in [200u32, 100, 3].iter().enumerate() {
        s.render_into(i, &mut frame).unwrap();
        assert_eq!(frame, forward[2 - k]);
    }
    assert_eq!(s.frame_meta(90).index, 90);
    assert!((s.frame_meta(90).pts_seconds - 3.0).abs() < 1e-9);
    let mut wrong = roadwatch::RgbFrame::new(16, 16);
    assert!(s.render_into(0, &mut wrong).is_err());
}

#[test]
fn separated_scenes_keep_the_gap_and_count_enough_vehicles() {
    for seed in 1..=6 {
        let s = scene(SceneConfig::with_seed(seed));
        let (w, h) = s.size();
        let mut min_gap = i64::MAX;
        for f in 0..s.frames() {
            let boxes = s.boxes_in(f);
            for (i, a) in boxes.iter().enumerate() {
                for b in &boxes[i + 1..] {
                    min_gap = min_gap.min(box_gap(&a.bbox, &b.bbox));
                }
                assert!(a.bbox.x + a.bbox.width <= w && a.bbox.y + a.bbox.height <= h);
                assert!(a.visible > 0.0 && a.visible <= 1.0);
                if a.bbox.y > 0 && a.bbox.y + a.bbox.height < h {
                    assert_eq!(a.visible, 1.0, "nothing hides a vehicle in separated mode");
                }
            }
        }
        assert!(min_gap >= MIN_GAP_PX as i64, "seed {seed}: gap {min_gap}");
        assert_eq!(s.min_gap_px().map(i64::from), Some(min_gap));
        assert!(s.boxes_in(0).is_empty(), "frame 0 shows the empty road");

        let line = &s.counting_lines()[0];
        let crossings = s.crossings();
        let all = tracks(&s.ground_truth());
        let mut passed = BTreeSet::new();
        let mut lanes = BTreeSet::new();
        for c in &crossings {
            let t = &all[&c.track];
            let (first, last) = (t[0], t[t.len() - 1]);
            // Fully passes: enters at one edge after the first frame, leaves at the other before
            // the last, and is never missing in between.
            assert!(first.frame > 0 && (last.frame as u32) < s.frames() - 1);
            assert_eq!(last.frame - first.frame + 1, t.len() as u64);
            let at_top = |b: &GtBox| b.bbox.y == 0;
            let at_bottom = |b: &GtBox| b.bbox.y + b.bbox.height == h;
            assert!(
                (at_top(&first) && at_bottom(&last)) || (at_bottom(&first) && at_top(&last)),
                "seed {seed}, track {}",
                c.track
            );
            assert!(side(line, centre(&first.bbox)) * side(line, centre(&last.bbox)) < 0.0);
            passed.insert(c.track);
            lanes.insert(c.lane);
        }
        assert!(
            passed.len() >= 20,
            "seed {seed}: {} vehicles pass",
            passed.len()
        );
        assert!(lanes.len() >= 3, "seed {seed}: lanes {lanes:?}");
    }
}

#[test]
fn other_lane_counts_and_sizes_work() {
    for (lanes, width, height) in [(3, 320, 240), (6, 320, 240), (4, 640, 480)] {
        let s = scene(SceneConfig {
            lanes,
            width,
            height,
            ..SceneConfig::with_seed(3)
        });
        assert_eq!(s.lanes_down(), lanes.div_ceil(2));
        assert!(s.min_gap_px().unwrap() >= MIN_GAP_PX, "{lanes} lanes");
        let used: BTreeSet<u32> = s.crossings().iter().map(|c| c.lane).collect();
        assert_eq!(
            used.len() as u32,
            lanes,
            "{lanes} lanes at {width}x{height}"
        );
        assert!(s.crossings().len() >= 20);
        assert_eq!(s.counting_lines()[0].lanes.len() as u32, lanes - 1);
        assert_eq!(s.render(100).size(), (width, height));
    }
}

#[test]
fn boxes_and_masks_match_the_rendered_pixels() {
    for mode in [SceneMode::Separated, SceneMode::Overtaking] {
        let s = scene(SceneConfig {
            noise_sigma: 0.0,
            illumination_drift: 0.0,
            mode,
            ..SceneConfig::with_seed(21)
        });
        let bg = s.background();
        assert_eq!(s.render(0), bg, "no vehicle, no noise, no drift");
        let (w, h) = s.size();
        for f in (0..s.frames()).step_by(9) {
            let frame = s.render(f);
            let boxes = s.boxes_in(f);
            let mask = s.truth_mask(f);
            let mut cover = vec![0u32; (w * h) as usize];
            let mut changed_in = vec![0u64; boxes.len()];
            for (k, b) in boxes.iter().enumerate() {
                let b = b.bbox;
                for y in b.y..b.y + b.height {
                    for x in b.x..b.x + b.width {
                        cover[(y * w + x) as usize] += 1;
                        if frame.pixel(x, y) != bg.pixel(x, y) {
                            changed_in[k] += 1;
                        }
                    }
                }
            }
            for y in 0..h {
                for x in 0..w {
                    let inside = cover[(y * w + x) as usize] > 0;
                    assert_eq!(mask.get(x, y) == 1, inside, "frame {f} ({x}, {y})");
                    if !inside {
                        assert_eq!(
                            frame.pixel(x, y),
                            bg.pixel(x, y),
                            "frame {f}: change outside boxes at ({x}, {y})"
                        );
                    }
                }
            }
            for (b, n) in boxes.iter().zip(changed_in) {
                if b.visible == 1.0 {
                    assert!(
                        n * 10 >= b.bbox.area() * 9,
                        "frame {f} id {}: {n} px changed",
                        b.id
                    );
                }
            }
        }
    }
}

#[test]
fn illumination_drifts_smoothly() {
    let s = scene(SceneConfig {
        noise_sigma: 0.0,
        ..SceneConfig::with_seed(4)
    });
    let mean = |f: &roadwatch::RgbFrame| {
        f.as_raw().iter().map(|&v| v as f64).sum::<f64>() / f.as_raw().len() as f64
    };
    let bg = mean(&s.background());
    let last = s.frames() - 1;
    let (m0, m1) = (mean(&s.render(0)), mean(&s.render(last)));
    assert!(
        ((m1 - m0).abs() / bg - 0.08).abs() < 0.01,
        "{m0} -> {m1} on {bg}"
    );
    for i in 1..s.frames() {
        assert!((s.gain(i) - s.gain(i - 1)).abs() < 0.001);
    }
}

#[test]
fn crossings_follow_the_box_centres() {
    for (seed, mode) in [
        (1, SceneMode::Separated),
        (2, SceneMode::Separated),
        (3, SceneMode::Overtaking),
    ] {
        let s = scene(SceneConfig {
            mode,
            ..SceneConfig::with_seed(seed)
        });
        let line = &s.counting_lines()[0];
        assert_eq!(line.name, "main");
        assert_eq!(line.directions, ["down".to_string(), "up".to_string()]);
        assert_eq!(line.start[1], line.end[1], "horizontal");
        assert!(line.start[0] < line.end[0], "drawn left to right");
        let y = line.start[1] as f64 / s.size().1 as f64;
        assert!((0.55..0.65).contains(&y));

        let vehicles = s.vehicles();
        let mut expected = Vec::new();
        for (id, t) in tracks(&s.ground_truth()) {
            for pair in t.windows(2) {
                let (p, q) = (centre(&pair[0].bbox), centre(&pair[1].bbox));
                let (sp, sq) = (side(line, p), side(line, q));
                assert!(sq != 0.0 && sp != 0.0, "the line avoids half-pixel centres");
                if sp.signum() != sq.signum() {
                    let f = (q.0 - line.start[0] as f64) / (line.end[0] - line.start[0]) as f64;
                    let lane = line.lanes.iter().filter(|&&b| f >= b as f64).count() as u32;
                    let direction = if sp < 0.0 { "down" } else { "up" };
                    let v = &vehicles[id as usize - 1];
                    assert_eq!(v.direction == Direction::Down, direction == "down");
                    expected.push(TruthCrossing {
                        line: "main".into(),
                        frame: pair[1].frame,
                        lane,
                        direction: direction.into(),
                        track: id,
                    });
                }
            }
        }
        expected.sort_by_key(|c| (c.frame, c.track));
        let got = s.crossings();
        let key = |c: &TruthCrossing| (c.frame, c.track, c.direction.clone());
        assert_eq!(
            got.iter().map(key).collect::<Vec<_>>(),
            expected.iter().map(key).collect::<Vec<_>>()
        );
        for (g, e) in got.iter().zip(&expected) {
            if mode == SceneMode::Separated {
                assert_eq!(g.lane, e.lane, "lane of track {}", g.track);
                assert_eq!(g.lane, vehicles[g.track as usize - 1].lane);
            } else {
                assert!(g.lane.abs_diff(e.lane) <= 1);
            }
        }
        // Each vehicle crosses once.
        let ids: BTreeSet<u64> = got.iter().map(|c| c.track).collect();
        assert_eq!(ids.len(), got.len());
    }
}

#[test]
fn overtaking_scenes_overtake_with_contact() {
    for seed in 1..=4 {
        let s = scene(SceneConfig {
            mode: SceneMode::Overtaking,
            ..SceneConfig::with_seed(seed)
        });
        let vehicles = s.vehicles();
        let all = tracks(&s.ground_truth());
        let mut contact_overtakes = 0;
        let mut pairs = BTreeSet::new();
        for a in &vehicles {
            for b in &vehicles {
                if a.id >= b.id || a.direction != b.direction {
                    continue;
                }
                let tb: BTreeMap<u64, &GtBox> = all[&b.id].iter().map(|g| (g.frame, g)).collect();
                let common: Vec<(&GtBox, &GtBox)> = all[&a.id]
                    .iter()
                    .filter_map(|ga| tb.get(&ga.frame).map(|gb| (ga, *gb)))
                    .collect();
                let order: BTreeSet<bool> = common
                    .iter()
                    .map(|(ga, gb)| centre(&ga.bbox).1 < centre(&gb.bbox).1)
                    .collect();
                let touch = common
                    .iter()
                    .any(|(ga, gb)| box_gap(&ga.bbox, &gb.bbox) <= 0);
                if touch {
                    pairs.insert((a.id, b.id));
                }
                if order.len() == 2 && touch {
                    contact_overtakes += 1;
                }
            }
        }
        assert!(contact_overtakes >= 1, "seed {seed}");
        // Only the planned pairs touch; the planner reports them.
        let planned: BTreeSet<(u64, u64)> = vehicles
            .iter()
            .filter_map(|v| v.overtakes.map(|o| (o.min(v.id), o.max(v.id))))
            .collect();
        assert_eq!(pairs, planned, "seed {seed}");
        assert!(s.crossings().len() >= 20, "seed {seed}");
        // Occlusion shows in the visible fractions.
        assert!(
            s.ground_truth()
                .iter()
                .any(|b| b.visible < 1.0 && b.bbox.y > 0 && b.bbox.y + b.bbox.height < 240)
        );
    }
}

#[test]
fn mot_and_crossings_json_formats() {
    let s = scene(SceneConfig::with_seed(8));
    let truth = s.ground_truth();
    let mot = s.mot_text();
    let lines: Vec<&str> = mot.lines().collect();
    assert_eq!(lines.len(), truth.len());
    for (l, b) in lines.iter().zip(&truth) {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f.len(), 10);
        assert_eq!(f[0].parse::<u64>().unwrap(), b.frame + 1);
        assert_eq!(f[1].parse::<u64>().unwrap(), b.id);
        assert_eq!(
            f[2..6],
            [b.bbox.x, b.bbox.y, b.bbox.width, b.bbox.height].map(|v| v.to_string())
        );
        assert_eq!(f[6..], ["1", "-1", "-1", "-1"]);
    }

    let v: serde_json::Value = serde_json::from_str(&s.crossings_json()).unwrap();
    let obj = v.as_object().unwrap();
    assert_eq!(obj.keys().collect::<Vec<_>>(), ["crossings", "lines"]);
    let line = &s.counting_lines()[0];
    let coords: Vec<f64> = v["lines"]["main"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(
        coords,
        [line.start[0], line.start[1], line.end[0], line.end[1]].map(|c| c as f64)
    );
    let cs = v["crossings"].as_array().unwrap();
    assert_eq!(cs.len(), s.crossings().len());
    for (j, c) in cs.iter().zip(s.crossings()) {
        let keys: BTreeSet<&str> = j.as_object().unwrap().keys().map(|k| k.as_str()).collect();
        assert_eq!(
            keys,
            BTreeSet::from(["line", "frame", "lane", "direction", "track"])
        );
        assert_eq!(j["line"], "main");
        assert_eq!(j["frame"].as_u64().unwrap(), c.frame);
        assert_eq!(j["lane"].as_u64().unwrap(), c.lane as u64);
        assert_eq!(j["direction"].as_str().unwrap(), c.direction);
        assert_eq!(j["track"].as_u64().unwrap(), c.track);
    }
}

#[test]
fn write_scene_writes_the_cdnet_layout() {
    let config = SceneConfig {
        frames: 40,
        vehicles: 6,
        ..SceneConfig::with_seed(9)
    };
    let s = scene(config.clone());
    let dir = std::env::temp_dir().join(format!("roadwatch-testkit-{}", std::process::id()));
    write_scene(&s, &dir).unwrap();
    for i in 1..=40 {
        assert!(dir.join(format!("input/in{i:06}.png")).is_file());
        assert!(dir.join(format!("groundtruth/gt{i:06}.png")).is_file());
    }
    assert!(!dir.join("input/in000041.png").exists());
    let roi = image::open(dir.join("ROI.bmp")).unwrap().to_luma8();
    assert_eq!(roi.dimensions(), s.size());
    assert!(roi.as_raw().iter().all(|&v| v == 255));
    let f = image::open(dir.join("input/in000031.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(f.as_raw(), s.render(30).as_raw());
    let m = image::open(dir.join("groundtruth/gt000031.png"))
        .unwrap()
        .to_luma8();
    let truth = s.truth_mask(30);
    assert!(
        m.as_raw()
            .iter()
            .zip(truth.as_raw())
            .all(|(&g, &t)| g == t * 255)
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("gt/gt.txt")).unwrap(),
        s.mot_text()
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("crossings.json")).unwrap(),
        s.crossings_json()
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("temporalROI.txt"))
            .unwrap()
            .trim(),
        "1 40"
    );
    let back: SceneConfig =
        serde_json::from_str(&std::fs::read_to_string(dir.join("scene.json")).unwrap()).unwrap();
    assert_eq!(back, config);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn invalid_configs_are_refused() {
    assert!(
        Scene::new(SceneConfig {
            lanes: 2,
            ..SceneConfig::default()
        })
        .is_err()
    );
    assert!(
        Scene::new(SceneConfig {
            width: 10,
            ..SceneConfig::default()
        })
        .is_err()
    );
}
