//! The genetic algorithm against the exhaustive optimum on real object pairs: vehicles of the CDnet 2014
//! `highway` sequence, cut out with the published ground-truth masks, paired with themselves in the
//! previous frame.
//!
//! Run with `cargo test -p roadwatch --release --test ga_highway -- --nocapture` to see the table
//! (pairs compare at most 128 pixels here, to keep the 30 exhaustive searches quick). Needs
//! `cdnet/highway` of the shared data (`roadwatch_testkit::shared_data`): skipped when it is absent,
//! failed under `CI=true`. The reports that were ignored tests here are examples
//! (`cargo run --release -p roadwatch --example NAME`): `ga_speed_report` (evaluations per second
//! and time per pair at the defaults), `ga_settings_sweep` (how often several GA settings reach the
//! optimum) and `dissimilarity_distribution` (same- versus different-vehicle dissimilarities).

mod ga_pairs;

use ga_pairs::{highway_pairs, test_dissimilarity};
use roadwatch::dissimilarity::PairProblem;
use roadwatch::ga::{CHROMOSOME_COUNT, GaConfig, GaWorkspace, exhaustive};
use roadwatch_testkit::shared_data;

#[test]
fn ga_reaches_the_exhaustive_optimum_on_highway_pairs() {
    let Some(dir) = shared_data::require(
        "ga_reaches_the_exhaustive_optimum_on_highway_pairs",
        "cdnet/highway",
    ) else {
        return;
    };
    let pairs = highway_pairs(&dir);
    assert!(
        pairs.len() >= 20,
        "only {} pairs found in the highway ground truth",
        pairs.len()
    );
    let cfg = GaConfig::default();
    let dcfg = test_dissimilarity();
    let mut rng = cfg.rng();
    let mut ws = GaWorkspace::new();
    let mut ratios = Vec::new();
    let mut max_evals = 0u32;
    println!(
        "{:>5} {:>6} {:>6} {:>4} {:>8} {:>8} {:>7} {:>6}  {:<26} {:<26}",
        "frame",
        "area_c",
        "area_p",
        "smp",
        "ga",
        "exh",
        "ratio",
        "evals",
        "ga transform",
        "exh transform"
    );
    for (f, cur, prev) in &pairs {
        let problem = PairProblem::new(cur, prev, &dcfg);
        let ga = ws.optimise(&problem, &cfg, &mut rng);
        let ex = exhaustive(&problem, &cfg.calibration);
        assert!(
            ga.dissimilarity >= ex.dissimilarity,
            "the GA cannot beat the exhaustive optimum"
        );
        let ratio = if ex.dissimilarity > 0.0 {
            ga.dissimilarity / ex.dissimilarity
        } else if ga.dissimilarity == 0.0 {
            1.0
        } else {
            f32::INFINITY
        };
        ratios.push(ratio);
        max_evals = max_evals.max(ga.evaluations);
        let show = |t: &roadwatch::Transform| {
            format!("k=({:.2},{:.2}) d=({:+},{:+})", t.kx, t.ky, t.dx, t.dy)
        };
        println!(
            "{f:>5} {:>6} {:>6} {:>4} {:>8.4} {:>8.4} {:>7.4} {:>6}  {:<26} {:<26}",
            cur.area_px,
            prev.area_px,
            problem.samples(),
            ga.dissimilarity,
            ex.dissimilarity,
            ratio,
            ga.evaluations,
            show(&ga.transform),
            show(&ex.transform)
        );
    }
    ratios.sort_by(f32::total_cmp);
    let median = ratios[ratios.len() / 2];
    let within = ratios.iter().filter(|&&r| r <= 1.05).count();
    println!(
        "pairs {}, median ratio {median:.4}, within 5%: {within}, worst {:.4}, max evaluations {max_evals} ({:.3}% of 2^20)",
        ratios.len(),
        ratios[ratios.len() - 1],
        100.0 * max_evals as f64 / CHROMOSOME_COUNT as f64
    );
    assert!(median <= 1.05, "median GA/exhaustive ratio {median}");
    assert!(
        max_evals as f64 <= 0.02 * CHROMOSOME_COUNT as f64,
        "{max_evals} evaluations"
    );
}
