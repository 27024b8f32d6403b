//! Speed of the GA on the CDnet highway vehicle pairs at the defaults: evaluations per second and
//! time per pair (wall clock and thread CPU time), the allocating `optimise` and one exhaustive
//! search for comparison. A timing report, not a check.
//!
//! ```sh
//! cargo run --release -p roadwatch --example ga_speed_report
//! ```
//!
//! Needs `cdnet/highway` of the shared data (`roadwatch_testkit::shared_data`).

#[allow(dead_code)] // not every example uses every item
#[path = "../tests/ga_pairs/mod.rs"]
mod ga_pairs;

use ga_pairs::highway_pairs;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use roadwatch::dissimilarity::{DissimilarityConfig, PairProblem};
use roadwatch::ga::{GaConfig, GaWorkspace, exhaustive, optimise};
use roadwatch_testkit::shared_data;
use std::time::Instant;

/// CPU time of this thread in seconds, from `/proc/thread-self/schedstat` (Linux), if readable: on a
/// shared machine it is a fairer clock than the wall clock.
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

fn main() {
    let Some(dir) = shared_data::require("ga_speed_report", "cdnet/highway") else {
        return;
    };
    let pairs = highway_pairs(&dir);
    let cfg = GaConfig::default();
    let dcfg = DissimilarityConfig::default();
    let problems: Vec<PairProblem> = pairs
        .iter()
        .map(|(_, c, p)| PairProblem::new(c, p, &dcfg))
        .collect();
    let samples: usize = problems.iter().map(|p| p.samples()).sum();
    println!(
        "{} pairs, {:.0} samples per pair on average",
        problems.len(),
        samples as f64 / problems.len() as f64
    );
    let mut ws = GaWorkspace::new();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let rounds = 20;
    let mut evaluations = 0u64;
    let cpu0 = thread_cpu_seconds();
    let start = Instant::now();
    for _ in 0..rounds {
        for p in &problems {
            evaluations += ws.optimise(p, &cfg, &mut rng).evaluations as u64;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let cpu = cpu0.and_then(|c0| thread_cpu_seconds().map(|c1| c1 - c0));
    let runs = (rounds * problems.len()) as f64;
    println!(
        "GA at defaults: {runs} runs, {:.0} evaluations/run; wall clock: {:.2} M evaluations/s, \
         {:.0} us per pair",
        evaluations as f64 / runs,
        evaluations as f64 / wall / 1e6,
        wall / runs * 1e6
    );
    if let Some(cpu) = cpu {
        println!(
            "GA at defaults, thread CPU time: {:.2} M evaluations/s, {:.0} us per pair",
            evaluations as f64 / cpu / 1e6,
            cpu / runs * 1e6
        );
    }
    // The allocating wrapper, for comparison.
    let start = Instant::now();
    for p in &problems {
        let _ = optimise(p, &cfg, &mut rng);
    }
    println!(
        "optimise() with fresh buffers: {:.0} us per pair (wall clock)",
        start.elapsed().as_secs_f64() / problems.len() as f64 * 1e6
    );
    let start = Instant::now();
    let ex = exhaustive(&problems[0], &cfg.calibration);
    println!(
        "exhaustive: {:.0} ms per pair, wall clock on {} rayon threads ({} evaluations, {} samples)",
        start.elapsed().as_secs_f64() * 1e3,
        rayon::current_num_threads(),
        ex.evaluations,
        problems[0].samples()
    );
}
