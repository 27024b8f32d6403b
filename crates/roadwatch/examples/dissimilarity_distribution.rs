//! The GA dissimilarity of same-vehicle pairs (nearest centroid in the previous frame) and of
//! different-vehicle pairs (every other object of the previous frame) on CDnet highway, at the
//! defaults; used to choose `matching::DEFAULT_MAX_DISSIMILARITY`.
//!
//! ```sh
//! cargo run --release -p roadwatch --example dissimilarity_distribution
//! ```
//!
//! Needs `cdnet/highway` of the shared data (`roadwatch_testkit::shared_data`).

#[allow(dead_code)] // not every example uses every item
#[path = "../tests/ga_pairs/mod.rs"]
mod ga_pairs;

use ga_pairs::{MAX_STEP_PX, dist, load_frame, objects};
use roadwatch::dissimilarity::{DissimilarityConfig, PairProblem};
use roadwatch::ga::{GaConfig, GaWorkspace};
use roadwatch_testkit::shared_data;

fn main() {
    let Some(dir) = shared_data::require("dissimilarity_distribution", "cdnet/highway") else {
        return;
    };
    let cfg = GaConfig::default();
    let dcfg = DissimilarityConfig::default();
    let mut ws = GaWorkspace::new();
    let mut rng = cfg.rng();
    let (mut same, mut other) = (Vec::new(), Vec::new());
    for f in (471..=1700).step_by(23) {
        let (prev_frame, prev_gt) = load_frame(&dir, f - 1);
        let (cur_frame, cur_gt) = load_frame(&dir, f);
        let prev = objects(&prev_frame, &prev_gt);
        for cur in objects(&cur_frame, &cur_gt) {
            let Some(nearest) = (0..prev.len())
                .min_by(|&a, &b| dist(&prev[a], &cur).total_cmp(&dist(&prev[b], &cur)))
            else {
                continue;
            };
            for (i, p) in prev.iter().enumerate() {
                let problem = PairProblem::new(&cur, p, &dcfg);
                let d = ws.optimise(&problem, &cfg, &mut rng).dissimilarity;
                if i == nearest && dist(p, &cur) <= MAX_STEP_PX {
                    same.push(d);
                } else if i != nearest {
                    other.push(d);
                }
            }
        }
    }
    for (name, v) in [
        ("same vehicle", &mut same),
        ("different vehicles", &mut other),
    ] {
        v.sort_by(f32::total_cmp);
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        println!(
            "{name}: n {}, min {:.3} p5 {:.3} p25 {:.3} median {:.3} p75 {:.3} p95 {:.3} max {:.3}",
            v.len(),
            v[0],
            q(0.05),
            q(0.25),
            q(0.5),
            q(0.75),
            q(0.95),
            v[v.len() - 1]
        );
        for t in [0.15f32, 0.2, 0.25, 0.3] {
            println!(
                "  share <= {t}: {:.3}",
                v.iter().filter(|&&d| d <= t).count() as f64 / v.len() as f64
            );
        }
    }
}
