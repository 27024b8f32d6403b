//! How often several GA settings reach the exhaustive optimum on the CDnet highway vehicle pairs
//! (4 seeds each); used to choose the defaults. Slow: one exhaustive search per pair.
//!
//! ```sh
//! cargo run --release -p roadwatch --example ga_settings_sweep
//! ```
//!
//! Needs `cdnet/highway` of the shared data (`roadwatch_testkit::shared_data`).

#[allow(dead_code)] // not every example uses every item
#[path = "../tests/ga_pairs/mod.rs"]
mod ga_pairs;

use ga_pairs::{highway_pairs, test_dissimilarity};
use roadwatch::dissimilarity::PairProblem;
use roadwatch::ga::{GaConfig, Refinement, exhaustive, optimise};
use roadwatch_testkit::shared_data;

fn main() {
    let Some(dir) = shared_data::require("ga_settings_sweep", "cdnet/highway") else {
        return;
    };
    let pairs = highway_pairs(&dir);
    let dcfg = test_dissimilarity();
    let problems: Vec<PairProblem> = pairs
        .iter()
        .map(|(_, c, p)| PairProblem::new(c, p, &dcfg))
        .collect();
    let cal = GaConfig::default().calibration;
    let optimum: Vec<f32> = problems
        .iter()
        .map(|p| exhaustive(p, &cal).dissimilarity)
        .collect();
    for (population, generations, fitness_offset) in [
        (30u32, 40u32, 0.01f64),
        (40, 30, 0.01),
        (40, 40, 0.01),
        (40, 40, 0.001),
        (40, 40, 0.05),
        (60, 60, 0.01),
    ] {
        for refinement in [Refinement::None, Refinement::HillClimb] {
            let mut ratios = Vec::new();
            let mut evaluations = 0u64;
            for seed in 0..4u64 {
                let cfg = GaConfig {
                    population,
                    generations,
                    fitness_offset,
                    refinement,
                    seed,
                    ..GaConfig::default()
                };
                let mut rng = cfg.rng();
                for (p, best) in problems.iter().zip(&optimum) {
                    let s = optimise(p, &cfg, &mut rng);
                    ratios.push(s.dissimilarity / best);
                    evaluations += s.evaluations as u64;
                }
            }
            ratios.sort_by(f32::total_cmp);
            let n = ratios.len();
            println!(
                "{population}x{generations} C={fitness_offset} {refinement:?}: median {:.4} p75 {:.4} \
                 p90 {:.4} max {:.4}, within 5% {}/{n}, exact {}, evaluations/run {:.0}",
                ratios[n / 2],
                ratios[n * 3 / 4],
                ratios[n * 9 / 10],
                ratios[n - 1],
                ratios.iter().filter(|&&r| r <= 1.05).count(),
                ratios.iter().filter(|&&r| r <= 1.0).count(),
                evaluations as f64 / n as f64
            );
        }
    }
}
