//! Native MP4/H.264 decoding speed on the shared data's highway MP4s (320x240 Baseline and High,
//! 1920x1080 High): frames per second, wall clock and this thread's CPU time. A speed report, not
//! a check.
//!
//! ```sh
//! cargo run --release -p roadwatch-io --example mp4_decode_speed
//! ```
//!
//! Needs `video/` of the shared data (`roadwatch_testkit::shared_data`); a missing file is skipped.

use roadwatch_io::source::open_source;
use roadwatch_testkit::shared_data;

/// This thread's user + system CPU time in seconds (Linux; 0 elsewhere), so that the speed report
/// means something on a loaded machine.
fn thread_cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap_or_default();
    let after = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = after.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn main() {
    for name in [
        "highway_baseline.mp4",
        "highway_high.mp4",
        "highway_1080p_high.mp4",
    ] {
        let Some(path) = shared_data::require("mp4_decode_speed", &format!("video/{name}")) else {
            continue;
        };
        let mut src = open_source(&path.to_string_lossy()).unwrap();
        let t = std::time::Instant::now();
        let cpu = thread_cpu_seconds();
        let mut n = 0u64;
        while src.next_frame().unwrap().is_some() {
            n += 1;
        }
        let s = t.elapsed().as_secs_f64();
        let c = thread_cpu_seconds() - cpu;
        println!(
            "{name}: {n} frames in {s:.2} s wall = {:.0} fps; {c:.2} s CPU = {:.0} fps",
            n as f64 / s,
            n as f64 / c
        );
    }
}
