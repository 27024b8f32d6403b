//! Scores every configuration of a JSON-lines file named by `ROADWATCH_SWEEP` (one
//! `DetectionConfig` per line) on CDnet highway; for tuning the defaults.
//!
//! ```sh
//! ROADWATCH_SWEEP=configs.jsonl cargo run --release -p roadwatch --example cdnet_sweep
//! ```
//!
//! Needs `cdnet/highway` of the shared data (`roadwatch_testkit::shared_data`).

#[allow(dead_code)] // not every example uses every item
#[path = "../tests/cdnet_sequence/mod.rs"]
mod cdnet_sequence;

use cdnet_sequence::{load, print, score_with_shadow_fp};
use roadwatch::detect::DetectionConfig;
use roadwatch_testkit::shared_data;

fn main() {
    let Ok(path) = std::env::var("ROADWATCH_SWEEP") else {
        eprintln!("set ROADWATCH_SWEEP to a JSON-lines file of DetectionConfig");
        std::process::exit(2);
    };
    let text = std::fs::read_to_string(&path).expect("sweep file");
    let Some(dir) = shared_data::require("cdnet_sweep", "cdnet/highway") else {
        return;
    };
    let seq = load(&dir);
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let cfg: DetectionConfig = serde_json::from_str(line).expect("config line");
        let (c, fp_shadow) = score_with_shadow_fp(&seq, &cfg);
        print(line, &c, &c.metrics());
        println!("  of which FP on labelled shadows: {fp_shadow}");
    }
}
