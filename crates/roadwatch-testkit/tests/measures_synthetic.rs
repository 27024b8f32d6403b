//! Traffic measures on ten seeded pinhole scenes with metric truth (issue 10's targets): mean
//! absolute speed error at most 1 km/h and the largest at most 3 km/h, length classes right for
//! 95% of the vehicles, median headway error at most 0.1 s, occupancy within 2 points.
//! `cargo test --release -p roadwatch-testkit --test measures_synthetic -- --nocapture` prints
//! the figures.

use roadwatch::measures::MeasureCollector;
use roadwatch::pipeline::Pipeline;
use roadwatch_testkit::measures_eval::{MeasureScore, score};
use roadwatch_testkit::pinhole::{PinholeConfig, PinholeScene};

fn run(seed: u64) -> MeasureScore {
    let scene = PinholeScene::new(PinholeConfig {
        seed,
        ..PinholeConfig::default()
    });
    let truth = scene.truth();
    let config = truth.pipeline_config();
    let ctx = config
        .measure_context((truth.config.width, truth.config.height))
        .expect("calibration");
    let mut collector = MeasureCollector::new(ctx);
    let mut pipeline = Pipeline::new(config).expect("config");
    for i in 0..scene.frames() {
        let report = pipeline
            .process(scene.frame_meta(i), &scene.render(i))
            .expect("process");
        for r in report.into_frames() {
            collector.frame(&r);
        }
    }
    let (vehicles, intervals) = collector.finish();
    score(truth, &vehicles, &intervals).expect("score")
}

#[test]
fn measures_on_ten_calibrated_pinhole_scenes() {
    let scores: Vec<MeasureScore> = (1..=10).map(run).collect();
    let mut all_speed = Vec::new();
    let (mut truth_n, mut matched, mut correct) = (0usize, 0usize, 0.0);
    let mut heads = Vec::new();
    let mut occ_max = 0.0f64;
    let mut speed_max = 0.0f64;
    let mut spot_max = 0.0f64;
    let mut spot_sum = 0.0;
    for (k, s) in scores.iter().enumerate() {
        println!(
            "seed {:2}: {} vehicles, {} matched, {} missing speeds; speed mean |e| {:.2} km/h max {:.2} bias {:+.2}; spot mean {:.2} max {:.2}; length mean |e| {:.2} m bias {:+.2}; class {:.3}; headway median {:.3} s max {:.3} ({}); occupancy mean {:.2} max {:.2} pts ({})",
            k + 1,
            s.truth_vehicles,
            s.matched,
            s.speeds_missing,
            s.speed_mean_abs_kmh,
            s.speed_max_abs_kmh,
            s.speed_bias_kmh,
            s.spot_mean_abs_kmh,
            s.spot_max_abs_kmh,
            s.length_mean_abs_m,
            s.length_bias_m,
            s.class_accuracy,
            s.headway_median_abs_s,
            s.headway_max_abs_s,
            s.headways,
            s.occupancy_mean_abs_pts,
            s.occupancy_max_abs_pts,
            s.occupancy_intervals
        );
        truth_n += s.truth_vehicles;
        matched += s.matched;
        correct += s.class_accuracy * s.truth_vehicles as f64;
        all_speed.push((s.speed_mean_abs_kmh, s.matched - s.speeds_missing));
        spot_sum += s.spot_mean_abs_kmh * (s.matched - s.speeds_missing) as f64;
        speed_max = speed_max.max(s.speed_max_abs_kmh);
        spot_max = spot_max.max(s.spot_max_abs_kmh);
        heads.push(s.headway_median_abs_s);
        occ_max = occ_max.max(s.occupancy_max_abs_pts);
    }
    let n_speed: usize = all_speed.iter().map(|s| s.1).sum();
    let speed_mean = all_speed.iter().map(|(m, n)| m * *n as f64).sum::<f64>() / n_speed as f64;
    let spot_mean = spot_sum / n_speed as f64;
    let accuracy = correct / truth_n as f64;
    heads.sort_by(f64::total_cmp);
    let head_median = heads[heads.len() / 2];
    println!(
        "all: {truth_n} vehicles, {matched} matched, {n_speed} with speeds; mean speed |e| {speed_mean:.2} km/h, max {speed_max:.2}; spot |e| {spot_mean:.2} km/h, max {spot_max:.2}; class accuracy {accuracy:.3}; median of the scenes' median headway errors {head_median:.3} s; occupancy max error {occ_max:.2} pts"
    );
    assert!(
        matched as f64 >= 0.95 * truth_n as f64,
        "matched {matched} of {truth_n}"
    );
    assert!(speed_mean <= 1.0, "mean speed error {speed_mean}");
    assert!(speed_max <= 3.0, "max speed error {speed_max}");
    assert!(spot_mean <= 1.0, "mean spot speed error {spot_mean}");
    assert!(spot_max <= 3.0, "max spot speed error {spot_max}");
    assert!(accuracy >= 0.95, "class accuracy {accuracy}");
    assert!(head_median <= 0.1, "headway error {head_median}");
    assert!(occ_max <= 2.0, "occupancy error {occ_max}");
}
