//! The whole pipeline over the CDnet highway frames, with a digest of everything it produced (every
//! frame's report and final mask, and the last background to the bit) and its speed: prints only.
//! Two builds that print the same digest gave the same outputs; the run is short enough to profile
//! (`valgrind --tool=callgrind`).
//!
//! ```sh
//! cargo run --release -p roadwatch --example pipeline_digest [-- FRAMES [overlap] [CONFIG.toml]]
//! ```
//!
//! `FRAMES` (default all 1,700) are taken from the first; `overlap` runs
//! `Pipeline::process_overlapped` on a pool of 2 threads (default: `process` on the current
//! thread); `CONFIG.toml` replaces the default config (e.g. `configs/highway.toml`). Needs
//! `cdnet/highway` of the shared data (`roadwatch_testkit::shared_data`).

#[allow(dead_code)] // not every example uses every item
#[path = "../tests/cdnet_sequence/mod.rs"]
mod cdnet_sequence;

use cdnet_sequence::read_frame;
use roadwatch::pipeline::{Pipeline, PipelineConfig};
use roadwatch::{FrameMeta, RgbFrame};
use roadwatch_testkit::shared_data;
use std::hash::{DefaultHasher, Hash, Hasher};
use std::time::Instant;

fn main() {
    let Some(dir) = shared_data::require("pipeline_digest", "cdnet/highway") else {
        return;
    };
    let args: Vec<String> = std::env::args().skip(1).collect();
    let count: u32 = args
        .first()
        .map_or(1700, |a| a.parse().expect("FRAMES is a number"));
    let overlap = args.iter().any(|a| a == "overlap");
    let config =
        args.iter()
            .find(|a| a.ends_with(".toml"))
            .map_or_else(PipelineConfig::default, |p| {
                toml::from_str(&std::fs::read_to_string(p).expect("config file"))
                    .expect("valid config")
            });
    let frames: Vec<RgbFrame> = (1..=count).map(|i| read_frame(&dir, i)).collect();
    let mut p = Pipeline::new(config).expect("valid config");
    let mut h = DefaultHasher::new();
    let mut digest = |p: &Pipeline, report: &roadwatch::records::FrameReport| {
        format!("{report:?}").hash(&mut h);
        if let Some(m) = p.mask() {
            m.as_raw().hash(&mut h);
        }
    };
    let meta = |i: usize| FrameMeta {
        index: i as u64,
        pts_seconds: i as f64 / 30.0,
    };
    let t0 = Instant::now();
    if overlap {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("pool");
        pool.install(|| {
            let mut pending = None;
            for (i, f) in frames.iter().enumerate() {
                let (report, detected) = p.process_overlapped(pending.take(), meta(i), f);
                if let Some(r) = report {
                    // The mask is the frame's just detected, not the report's: hash reports only.
                    format!("{r:?}").hash(&mut h);
                }
                pending = Some(detected.expect("frame"));
            }
            if let Some(d) = pending {
                let r = p.associate(d);
                format!("{r:?}").hash(&mut h);
            }
        });
    } else {
        for (i, f) in frames.iter().enumerate() {
            let r = p.process(meta(i), f).expect("frame");
            digest(&p, &r);
        }
    }
    let secs = t0.elapsed().as_secs_f64();
    let stats = p.stats();
    let tracks = p.finish();
    format!("{tracks:?}").hash(&mut h);
    if let Some(bg) = p.detector().background() {
        for v in bg.as_raw() {
            v.to_bits().hash(&mut h);
        }
    }
    println!(
        "{count} frames{}: digest {:016x}, {:.0} fps (hashing included)",
        if overlap { " overlapped" } else { "" },
        h.finish(),
        f64::from(count) / secs
    );
    let frames_with_pairs = stats.frames.max(1) as f64;
    println!(
        "{} objects, {} pairs scored by the GA ({:.2} a frame), {} GA evaluations ({:.0} a pair)",
        stats.objects,
        stats.pairs_scored,
        stats.pairs_scored as f64 / frames_with_pairs,
        stats.ga_evaluations,
        stats.ga_evaluations as f64 / stats.pairs_scored.max(1) as f64
    );
}
