//! Zones and turning movements on ten seeded junction scenes where vehicles never touch (issue
//! 10's target): the OD matrix exact per interval, origin, destination **and class**, every
//! movement found; the dwell error held to two frames' time on average. The class comes from the
//! measures' length, the vehicle's ground footprint along its heading (so east-west vehicles,
//! driving across the image, and turning ones are measured as long as they are); the matrix
//! without classes is held as well, so a failure says which of the two broke.
//! `cargo test --release -p roadwatch-testkit --test zones_synthetic -- --nocapture` prints the
//! figures.

use roadwatch::pipeline::Pipeline;
use roadwatch::zones::ZoneCollector;
use roadwatch_testkit::junction::{JunctionScene, junction_camera};
use roadwatch_testkit::zones_eval::{ZoneScore, score_zones};

fn run(seed: u64) -> ZoneScore {
    let scene = JunctionScene::new(junction_camera(seed));
    let truth = scene.truth();
    let config = truth.pipeline_config();
    let ctx = config
        .zone_context((truth.config.width, truth.config.height))
        .expect("zones")
        .expect("the scene has zones");
    let mut collector = ZoneCollector::new(ctx);
    let mut pipeline = Pipeline::new(config).expect("config");
    for i in 0..scene.frames() {
        let report = pipeline
            .process(scene.frame_meta(i), &scene.render(i))
            .expect("process");
        for r in report.into_frames() {
            collector.frame(&r);
        }
    }
    score_zones(truth, &collector.finish()).expect("score")
}

#[test]
fn od_matrix_exact_on_ten_junction_scenes() {
    let scores: Vec<ZoneScore> = (1..=10).map(run).collect();
    let (mut truth_n, mut err, mut err_any) = (0, 0, 0);
    let (mut dwell_sum, mut matched, mut dwell_max) = (0.0, 0usize, 0.0f64);
    let mut occ_max = 0.0f64;
    for (k, s) in scores.iter().enumerate() {
        println!(
            "seed {:2}: {} true movements, {} measured; OD cells {} exact of {}, |error| {} ({} without classes); visits {} true, {} measured, {} matched; dwell |e| mean {:.3} s max {:.3}; entry |e| mean {:.3} s; occupancy |e| mean {:.2} max {:.2} pts ({})",
            k + 1,
            s.truth_movements,
            s.measured_movements,
            s.od_cells_exact,
            s.od_cells,
            s.od_abs_error,
            s.od_abs_error_any_class,
            s.truth_visits,
            s.measured_visits,
            s.matched_visits,
            s.dwell_mean_abs_s,
            s.dwell_max_abs_s,
            s.enter_mean_abs_s,
            s.occupancy_mean_abs_pts,
            s.occupancy_max_abs_pts,
            s.occupancy_intervals
        );
        for m in &s.od_mismatches {
            println!("    {m}");
        }
        truth_n += s.truth_movements;
        err += s.od_abs_error;
        err_any += s.od_abs_error_any_class;
        dwell_sum += s.dwell_mean_abs_s * s.matched_visits as f64;
        matched += s.matched_visits;
        dwell_max = dwell_max.max(s.dwell_max_abs_s);
        occ_max = occ_max.max(s.occupancy_max_abs_pts);
    }
    let dwell_mean = dwell_sum / matched as f64;
    println!(
        "all: {truth_n} movements, OD |error| {err} ({err_any} without classes); dwell |e| mean {dwell_mean:.3} s, max {dwell_max:.3} s over {matched} visits; occupancy max |e| {occ_max:.2} pts"
    );
    assert!(truth_n >= 50, "too few movements to test: {truth_n}");
    for (k, s) in scores.iter().enumerate() {
        assert_eq!(
            (s.od_abs_error_any_class, s.measured_movements),
            (0, s.truth_movements),
            "seed {}: OD matrix (origin, destination, interval) not exact",
            k + 1
        );
        assert_eq!(
            s.od_abs_error,
            0,
            "seed {}: OD matrix per class not exact: {:?}",
            k + 1,
            s.od_mismatches
        );
    }
    assert!(
        dwell_mean <= 0.08,
        "mean dwell error {dwell_mean:.3} s above two frames"
    );
}
