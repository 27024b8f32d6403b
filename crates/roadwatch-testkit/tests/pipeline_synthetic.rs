//! The whole pipeline on seeded synthetic scenes whose truth is exact: counts per line, lane and
//! direction, and identity switches (CLEAR-MOT) against the scenes' ground truth.

use roadwatch::eval::counts::{CountReport, CountTruth};
use roadwatch::eval::mot::{MotMetrics, evaluate, parse_mot};
use roadwatch::pipeline::PipelineConfig;
use roadwatch_testkit::{Scene, SceneConfig, SceneMode, SceneRun, run_scene};

struct Outcome {
    counts: CountReport,
    mot: MotMetrics,
    lanes: usize,
    true_crossings: usize,
}

fn run_seeded(seed: u64, mode: SceneMode) -> Outcome {
    let scene = Scene::new(SceneConfig {
        seed,
        mode,
        ..SceneConfig::default()
    })
    .expect("scene");
    let SceneRun { crossings, boxes } = run_scene(&scene, PipelineConfig::default());
    let truth: CountTruth = serde_json::from_str(&scene.crossings_json()).expect("truth json");
    let gt = parse_mot(&scene.mot_text()).expect("gt");
    let lanes = scene.counting_lines()[0].lanes.len() + 1;
    Outcome {
        counts: truth.evaluate(&crossings, 5),
        mot: evaluate(&gt, &boxes, 0.5),
        lanes,
        true_crossings: truth.crossings.len(),
    }
}

#[test]
fn separated_scenes_count_exactly_with_no_identity_switch() {
    let mut failures = Vec::new();
    for seed in 1..=10 {
        let o = run_seeded(seed, SceneMode::Separated);
        println!(
            "seed {seed}: {} true crossings, {} lanes, IDSW {}, MOTA {:.3}, IDF1 {:.3}",
            o.true_crossings, o.lanes, o.mot.id_switches, o.mot.mota, o.mot.idf1
        );
        print!("{}", o.counts.to_table());
        assert!(
            o.true_crossings >= 20 && o.lanes >= 3,
            "scene {seed} too small"
        );
        for row in &o.counts.rows {
            if row.stats.counted != row.stats.true_count {
                failures.push(format!(
                    "seed {seed} {} lane {} {}: counted {} true {}",
                    row.line, row.lane, row.direction, row.stats.counted, row.stats.true_count
                ));
            }
        }
        if o.mot.id_switches != 0 {
            failures.push(format!(
                "seed {seed}: {} identity switches",
                o.mot.id_switches
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn overtaking_scenes_count_within_five_percent() {
    let (mut truth, mut counted, mut abs_err) = (0u64, 0u64, 0u64);
    for seed in 101..=110 {
        let o = run_seeded(seed, SceneMode::Overtaking);
        for row in &o.counts.rows {
            truth += row.stats.true_count;
            counted += row.stats.counted;
            abs_err += row.stats.true_count.abs_diff(row.stats.counted);
        }
        println!(
            "seed {seed}: IDSW {}, MOTA {:.3}\n{}",
            o.mot.id_switches,
            o.mot.mota,
            o.counts.to_table()
        );
    }
    let err = abs_err as f64 / truth as f64 * 100.0;
    println!(
        "overtaking: {truth} true, {counted} counted, sum of per-row absolute errors {abs_err} = {err:.2}%"
    );
    assert!(err <= 5.0, "count error {err:.2}% > 5%");
}
