//! Traces the default pipeline on one generalisation scene: `condition_trace CONDITION SEED
//! [FRAMES] [SOFT_SHADOW_JSON]` (the last replaces the `soft_shadow` section) prints, for the first `FRAMES` frames (default 0), the true boxes and the reported
//! objects, then every change of the track a true vehicle is matched to (IoU >= 0.5, greedy by
//! IoU), with its frame: where identity switches come from; and the crossings counted (with the
//! frame each is timed at), then the true ones. `CONDITION` is a [`Condition`] name
//! as printed by the generalisation suite (`FirstFrame`, `Queue`, ...).

use roadwatch::pipeline::{Pipeline, PipelineConfig};
use roadwatch_testkit::{Condition, Scene, SceneConfig};
use std::collections::BTreeMap;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(condition) = args
        .first()
        .and_then(|n| Condition::ALL.into_iter().find(|c| format!("{c:?}") == *n))
    else {
        eprintln!("usage: condition_trace CONDITION SEED [FRAMES]");
        return ExitCode::from(2);
    };
    let seed = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let shown: u32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let scene = match Scene::new(SceneConfig::with_condition(condition, seed)) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let mut config = PipelineConfig::default();
    if let Some(json) = args.get(3) {
        match serde_json::from_str(json) {
            Ok(soft) => config.detection.soft_shadow = soft,
            Err(e) => {
                eprintln!("soft_shadow json: {e}");
                return ExitCode::from(2);
            }
        }
    }
    config.counting.lines = scene.counting_lines();
    // As the suite counts (`run_scene`): the scene's true crossings are those of the box centres.
    config.counting.reference_point = roadwatch::count::ReferencePoint::Centroid;
    let mut pipeline = match Pipeline::new(config) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let mut frame = scene.render(0);
    // True id -> the track it was last matched to.
    let mut last: BTreeMap<u64, u64> = BTreeMap::new();
    for i in 0..scene.frames() {
        if scene.render_into(i, &mut frame).is_err() {
            return ExitCode::from(1);
        }
        let Ok(report) = pipeline.process(scene.frame_meta(i), &frame) else {
            return ExitCode::from(1);
        };
        // The bootstrap replay's held frames come with its last one, each under its own index.
        for report in report.into_frames() {
            let i = report.meta.index as u32;
            let truth = scene.boxes_in(i);
            if i < shown {
                let t: Vec<String> = truth
                    .iter()
                    .map(|g| format!("{}@{:?}", g.id, g.bbox))
                    .collect();
                let o: Vec<String> = report
                    .objects
                    .iter()
                    .map(|o| format!("t{}@{:?}", o.track_id, o.bbox))
                    .collect();
                println!(
                    "frame {i}: truth {}\n          found {}",
                    t.join(" "),
                    o.join(" ")
                );
            }
            for c in &report.crossings {
                println!(
                    "frame {i}: track {} counted at {} lane {} {} (frame {})",
                    c.track_id, c.line, c.lane, c.direction, c.frame
                );
            }
            let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
            for (a, g) in truth.iter().enumerate() {
                for (b, o) in report.objects.iter().enumerate() {
                    let iou = g.bbox.iou(&o.bbox);
                    if iou >= 0.5 {
                        pairs.push((iou, a, b));
                    }
                }
            }
            pairs.sort_by(|x, y| y.0.total_cmp(&x.0));
            let (mut ga, mut ob) = (vec![false; truth.len()], vec![false; report.objects.len()]);
            for (_, a, b) in pairs {
                if ga[a] || ob[b] {
                    continue;
                }
                ga[a] = true;
                ob[b] = true;
                let (id, track) = (truth[a].id, report.objects[b].track_id);
                if let Some(prev) = last.insert(id, track).filter(|&p| p != track) {
                    println!("frame {i}: vehicle {id} track {prev} -> {track}");
                }
            }
        }
    }
    pipeline.finish();
    println!("truth crossings: {}", scene.crossings_json());
    let d = pipeline.detector();
    for line in d
        .cast_shadow_summary()
        .into_iter()
        .chain(d.soft_shadow_summary())
    {
        println!("detected: {line}");
    }
    ExitCode::SUCCESS
}
