//! The generalisation suite's measure of one condition under a bootstrap setting:
//! `bootstrap_replay CONDITION [progressive|replay] [FRAMES]` runs the default pipeline with
//! `background.bootstrap_mode` and `background.bootstrap_frames` set (default: replay, 45) on the
//! condition's 10 seeds and prints per seed the identity switches and the wrong lanes, then the
//! total identity switches and the count error per line and direction, summed as the suite sums
//! them (`tests/generalisation.rs`). `CONDITION` is a [`Condition`] name (`FirstFrame`, ...).

use roadwatch::background::BootstrapMode;
use roadwatch::eval::counts::CountTruth;
use roadwatch::eval::mot::{MotBox, evaluate, parse_mot};
use roadwatch::pipeline::PipelineConfig;
use roadwatch_testkit::{Condition, Scene, SceneConfig, SceneRun, run_scene};
use std::collections::BTreeMap;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(condition) = args
        .first()
        .and_then(|n| Condition::ALL.into_iter().find(|c| format!("{c:?}") == *n))
    else {
        eprintln!("usage: bootstrap_replay CONDITION [progressive|replay] [FRAMES]");
        return ExitCode::from(2);
    };
    let mode = match args.get(1).map(String::as_str) {
        None | Some("replay") => BootstrapMode::Replay,
        Some("progressive") => BootstrapMode::Progressive,
        Some(other) => {
            eprintln!("mode {other:?}: progressive or replay");
            return ExitCode::from(2);
        }
    };
    let frames: u32 = match args.get(2).map(|s| s.parse()) {
        None => 45,
        Some(Ok(n)) => n,
        Some(Err(e)) => {
            eprintln!("frames: {e}");
            return ExitCode::from(2);
        }
    };
    let mut config = PipelineConfig::default();
    config.detection.background.bootstrap_mode = mode;
    config.detection.background.bootstrap_frames = frames;
    if let Err(e) = config.validate() {
        eprintln!("{e}");
        return ExitCode::from(2);
    }
    let mut per: BTreeMap<(String, String), (u64, u64, u64)> = BTreeMap::new();
    let mut idsw = 0;
    for seed in 1..=10u64 {
        let scene = match Scene::new(SceneConfig::with_condition(condition, seed)) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                return ExitCode::from(2);
            }
        };
        let SceneRun { crossings, boxes } = run_scene(&scene, config.clone());
        let (Ok(truth), Ok(gt)) = (
            serde_json::from_str::<CountTruth>(&scene.crossings_json()),
            parse_mot(&scene.mot_text()),
        ) else {
            eprintln!("seed {seed}: the scene's truth does not parse");
            return ExitCode::from(1);
        };
        let boxes: Vec<MotBox> = boxes;
        let mot = evaluate(&gt, &boxes, 0.5);
        idsw += mot.id_switches;
        let mut wrong = Vec::new();
        for row in &truth.evaluate(&crossings, 5).rows {
            let e = per
                .entry((row.line.clone(), row.direction.clone()))
                .or_default();
            e.0 += row.stats.true_count;
            e.1 += row.stats.counted;
            e.2 += row.stats.abs_count_error;
            if row.stats.abs_count_error != 0 {
                wrong.push(format!(
                    "lane {} {} {}/{}",
                    row.lane, row.direction, row.stats.counted, row.stats.true_count
                ));
            }
        }
        println!(
            "seed {seed:2}: IDSW {} MOTA {:.3} {}",
            mot.id_switches,
            mot.mota,
            wrong.join(", ")
        );
    }
    println!("{condition:?}, {mode:?} over {frames} frames: IDSW {idsw}");
    for ((line, dir), (t, c, abs)) in per {
        let err = abs as f64 / t.max(1) as f64 * 100.0;
        println!("  {line} {dir}: {c} counted of {t}, absolute errors {abs} = {err:.1}%");
    }
    ExitCode::SUCCESS
}
