//! Speed of the BT.601 4:2:0 (limited range) Y'CbCr -> RGB conversion at 1920x1080: milliseconds
//! per frame, wall clock and this thread's CPU time. A speed report, not a check.
//!
//! ```sh
//! cargo run --release -p roadwatch-io --example yuv_speed
//! ```
//!
//! The converter is private to the crate, so this example times it through the public
//! `Y4mSource`: it writes a Y4M file of 20 synthetic 1080p frames (the planes of the former unit
//! test) to a temporary folder and decodes it 10 times, 200 frames in all. The figure therefore
//! includes reading the file (from the page cache) and the frame buffers, which the former test
//! (calling the converter on one buffer) did not.

use roadwatch_io::source::{FrameSource, Y4mSource};
use std::io::Write;

/// This thread's user + system CPU time in seconds (Linux; 0 elsewhere).
fn thread_cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap_or_default();
    let after = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = after.split_whitespace().collect();
    // Fields 14 and 15 (utime, stime, clock ticks) are the 12th and 13th after the command name.
    let tick = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn main() {
    let (w, h) = (1920u32, 1080u32);
    let y: Vec<u8> = (0..w * h).map(|i| (i % 251) as u8).collect();
    let u: Vec<u8> = (0..w * h / 4).map(|i| (i % 241) as u8).collect();
    let v = u.clone();
    let (frames_in_file, passes) = (20u32, 10u32);
    let dir = tempfile::tempdir().expect("temporary folder");
    let path = dir.path().join("yuv420_1080p.y4m");
    {
        let mut file = std::io::BufWriter::new(std::fs::File::create(&path).expect("y4m file"));
        writeln!(file, "YUV4MPEG2 W{w} H{h} F30:1 Ip A1:1 C420").expect("write");
        for _ in 0..frames_in_file {
            file.write_all(b"FRAME\n").expect("write");
            for plane in [&y, &u, &v] {
                file.write_all(plane).expect("write");
            }
        }
        file.flush().expect("write");
    }
    let path = path.to_string_lossy().into_owned();
    let t = std::time::Instant::now();
    let cpu = thread_cpu_seconds();
    let mut n = 0u32;
    for _ in 0..passes {
        let mut src = Y4mSource::open(&path).expect("y4m opens");
        while let Some(frame) = src.next_frame().expect("y4m frame") {
            std::hint::black_box(&frame);
            n += 1;
        }
    }
    assert_eq!(n, frames_in_file * passes);
    println!(
        "yuv_to_rgb 1080p (through Y4mSource): {:.2} ms/frame wall, {:.2} ms/frame CPU",
        t.elapsed().as_secs_f64() * 1000.0 / f64::from(n),
        (thread_cpu_seconds() - cpu) * 1000.0 / f64::from(n)
    );
}
