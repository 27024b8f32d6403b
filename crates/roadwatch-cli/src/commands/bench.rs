//! `roadwatch bench`: frames per second of the detection stages and of the whole pipeline at three
//! sizes of synthetic frames and on the first 300 CDnet highway frames (frames already in memory),
//! with 1 and 2 threads, and with 2 threads overlapping the
//! detection of a frame with the association of the previous one ("overlap", as `roadwatch run`
//! does); end to end with decoding for the MP4 files in ../shared/data/video ("e2e", at the default
//! processing scale `s=auto(factor)`, and the 1080p file also at `s=1`; with "overlap" decoding runs
//! on its own thread too); decoding alone at 1080p; GA evaluations per second; peak memory. Prints a
//! table.
//!
//! The detection and pipeline rows are the steady state of a running camera: the first frames,
//! through the background bootstrap (31 frames by default), are a warm-up; the `its bootstrap` rows
//! give the detection rate over them (the median is computed at 7, 15 and 31 frames: a one-time
//! cost when a camera starts). The e2e rows include it.

use super::run::Decoder;
use crate::args::BenchArgs;
use crate::exit::Exit;
use anyhow::Result;
use roadwatch::FrameMeta;
use roadwatch::RgbFrame;
use roadwatch::detect::Detector;
use roadwatch::pipeline::{Pipeline, PipelineConfig, ProcessingScale};
use roadwatch_testkit::{Scene, SceneConfig};
use std::time::Instant;

/// Peak resident set size of this process in MiB (Linux `VmHWM`), if known.
pub fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn frames_for(width: u32, height: u32, count: u32) -> Result<Vec<RgbFrame>> {
    let scene = Scene::new(SceneConfig {
        width,
        height,
        frames: count.max(300),
        seed: 7,
        ..SceneConfig::default()
    })?;
    Ok((0..count).map(|i| scene.render(i)).collect())
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> Result<T> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    Ok(pool.install(f))
}

/// Frames the background bootstrap takes with the default config (its median is computed at a
/// few of them: a one-time cost when a camera starts, measured on its own row).
fn bootstrap_frames() -> usize {
    let bg = PipelineConfig::default().detection.background;
    (bg.bootstrap_frames * bg.bootstrap_stride) as usize
}

/// Detection frames per second in the steady state, and during the background bootstrap.
fn detection_fps(frames: &[RgbFrame], total: u32) -> Result<(f64, f64)> {
    let mut det = Detector::new(PipelineConfig::default().detection)?;
    let next = |i: usize| &frames[1 + i % (frames.len() - 1)];
    // Warm-up: background from the first frame and the bootstrap's median, buffers sized.
    let t0 = Instant::now();
    det.detect(&frames[0])?;
    let warm = bootstrap_frames();
    for i in 0..warm {
        std::hint::black_box(det.detect(next(i))?.objects.len());
    }
    let bootstrap = (warm + 1) as f64 / t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    for i in warm..warm + total as usize {
        std::hint::black_box(det.detect(next(i))?.objects.len());
    }
    Ok((total as f64 / t0.elapsed().as_secs_f64(), bootstrap))
}

/// The whole pipeline at the default config (processing scale `auto`) over `total` frames; returns
/// the fps, the GA evaluations per second and the scale factor used.
fn pipeline_fps(frames: &[RgbFrame], total: u32, overlap: bool) -> Result<(f64, f64, u32)> {
    let mut p = Pipeline::new(PipelineConfig::default())?;
    p.process(FrameMeta::default(), &frames[0])?;
    // Frames are taken in order, forwards then backwards, so motion stays continuous; the first
    // ones, through the background bootstrap, are a warm-up.
    let n = frames.len();
    let warm = bootstrap_frames();
    let mut pending = None;
    let mut t0 = Instant::now();
    let mut evals_before = 0;
    for i in 0..warm + total as usize {
        if i == warm {
            t0 = Instant::now();
            evals_before = p.stats().ga_evaluations;
        }
        let k = i % (2 * n - 2);
        let k = if k < n { k } else { 2 * n - 2 - k };
        let meta = FrameMeta {
            index: i as u64 + 1,
            pts_seconds: (i + 1) as f64 / 30.0,
        };
        if overlap {
            let (report, detected) = p.process_overlapped(pending.take(), meta, &frames[k]);
            std::hint::black_box(report);
            pending = Some(detected?);
        } else {
            std::hint::black_box(p.process(meta, &frames[k])?);
        }
    }
    if let Some(d) = pending {
        std::hint::black_box(p.associate(d));
    }
    let secs = t0.elapsed().as_secs_f64();
    Ok((
        total as f64 / secs,
        (p.stats().ga_evaluations - evals_before) as f64 / secs,
        p.scale(),
    ))
}

/// End to end over an MP4 file: decoding (on its own thread when `overlap`, as `roadwatch run`
/// does) and the pipeline at `scale`; returns the fps and the factor used.
fn e2e_fps(path: &std::path::Path, scale: ProcessingScale, overlap: bool) -> Result<(f64, u32)> {
    let src = roadwatch_io::source::open_source(&path.display().to_string())?;
    let mut cfg = PipelineConfig::default();
    cfg.input.scale = scale;
    let mut p = Pipeline::new(cfg)?;
    let t0 = Instant::now();
    let mut n = 0u64;
    if overlap {
        let mut frames = Decoder::spawn(src)?;
        let mut pending = None;
        while let Some(f) = frames.next()? {
            let (report, detected) = p.process_overlapped(pending.take(), f.meta, &f.image);
            std::hint::black_box(report);
            pending = Some(detected?);
            n += 1;
        }
        if let Some(d) = pending {
            std::hint::black_box(p.associate(d));
        }
        frames.finish();
    } else {
        let mut src = src;
        while let Some(f) = src.next_frame()? {
            std::hint::black_box(p.process(f.meta, &f.image)?);
            n += 1;
        }
    }
    Ok((n as f64 / t0.elapsed().as_secs_f64(), p.scale()))
}

/// Decoding alone (H.264 to RGB), frames per second.
fn decode_fps(path: &std::path::Path) -> Result<f64> {
    let mut src = roadwatch_io::source::open_source(&path.display().to_string())?;
    let t0 = Instant::now();
    let mut n = 0u64;
    while let Some(f) = src.next_frame()? {
        std::hint::black_box(f);
        n += 1;
    }
    Ok(n as f64 / t0.elapsed().as_secs_f64())
}

/// Current resident set size of this process in MiB (Linux `VmRSS`), if known.
fn rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// The whole pipeline over `total` frames of a looping synthetic scene, with the resident memory
/// printed every tenth of the way.
fn soak(total: u64) -> Result<Exit> {
    let scene = Scene::new(SceneConfig {
        seed: 11,
        ..SceneConfig::default()
    })?;
    let n = scene.frames() as u64;
    let mut frame = scene.render(0);
    let mut p = Pipeline::new(PipelineConfig::default())?;
    let step = (total / 10).max(1);
    let t0 = Instant::now();
    outln!(
        "{:>10} {:>10} {:>10} {:>10}",
        "frames",
        "RSS MiB",
        "tracks",
        "fps"
    );
    let mut tracks = 0u64;
    for i in 0..total {
        scene.render_into((i % n) as u32, &mut frame)?;
        let meta = FrameMeta {
            index: i,
            pts_seconds: i as f64 / 30.0,
        };
        let report = p.process(meta, &frame)?;
        tracks += report
            .into_frames()
            .map(|r| r.ended_tracks.len() as u64)
            .sum::<u64>();
        if (i + 1) % step == 0 || i + 1 == total {
            let fps = (i + 1) as f64 / t0.elapsed().as_secs_f64();
            let rss = rss_mib()
                .map(|r| format!("{r:.1}"))
                .unwrap_or_else(|| "?".into());
            outln!("{:>10} {:>10} {:>10} {:>10.0}", i + 1, rss, tracks, fps);
        }
    }
    Ok(Exit::Success)
}

/// One row of the table: workload, threads, fps, ms per frame and GA evaluations per second
/// (`-` for workloads without the GA).
fn row(workload: &str, threads: usize, fps: f64, ga_evals: Option<f64>) -> std::io::Result<()> {
    let evals = ga_evals.map_or_else(|| "-".to_string(), |e| format!("{e:.0}"));
    outln!(
        "{:<34} {:>8} {:>10.0} {:>10.3} {:>12}",
        workload,
        threads,
        fps,
        1000.0 / fps,
        evals
    );
    Ok(())
}

pub fn command(args: &BenchArgs) -> Result<Exit> {
    if let Some(total) = args.soak {
        return soak(total);
    }
    let sizes: &[(u32, u32)] = if args.quick {
        &[(320, 240)]
    } else {
        &[(320, 240), (1280, 720), (1920, 1080)]
    };
    outln!(
        "{:<34} {:>8} {:>10} {:>10} {:>12}",
        "workload",
        "threads",
        "fps",
        "ms/frame",
        "GA evals/s"
    );
    for &(w, h) in sizes {
        let frames = frames_for(w, h, 60)?;
        let total = if w >= 1280 {
            args.frames.min(150)
        } else {
            args.frames * 4
        };
        for threads in [1, 2] {
            let (fps, bootstrap) = in_pool(threads, || detection_fps(&frames, total))??;
            row(&format!("detection {w}x{h}"), threads, fps, None)?;
            row(
                &format!("  its bootstrap {w}x{h}"),
                threads,
                bootstrap,
                None,
            )?;
        }
        for (threads, overlap) in [(1, false), (2, false), (2, true)] {
            let (fps, evals, factor) = in_pool(threads, || pipeline_fps(&frames, total, overlap))??;
            let label = if overlap { " overlap" } else { "" };
            row(
                &format!("pipeline {w}x{h} s=auto({factor}){label}"),
                threads,
                fps,
                Some(evals),
            )?;
        }
    }
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data");
    let highway = std::path::Path::new(data).join("cdnet/highway/input");
    if highway.is_dir() {
        let mut frames = Vec::new();
        for i in 1..=300u32 {
            frames.push(roadwatch_io::cdnet::read_rgb_image(
                &highway.join(format!("in{i:06}.jpg")),
            )?);
        }
        for threads in [1, 2] {
            let (fps, _) = in_pool(threads, || detection_fps(&frames, args.frames * 4))??;
            row("detection highway", threads, fps, None)?;
        }
        for (threads, overlap) in [(1, false), (2, false), (2, true)] {
            let (fps, evals, _) =
                in_pool(threads, || pipeline_fps(&frames, args.frames * 4, overlap))??;
            let label = if overlap { " overlap" } else { "" };
            row(
                &format!("pipeline highway{label}"),
                threads,
                fps,
                Some(evals),
            )?;
        }
        drop(frames);
        for (file, scale) in [
            ("highway_baseline.mp4", ProcessingScale::Auto),
            ("highway_high.mp4", ProcessingScale::Auto),
            ("highway_1080p_high.mp4", ProcessingScale::Auto),
            ("highway_1080p_high.mp4", ProcessingScale::Factor(1)),
        ] {
            let path = std::path::Path::new(data).join("video").join(file);
            if !path.exists() {
                continue;
            }
            let scale_label = match scale {
                ProcessingScale::Auto => "auto".to_string(),
                ProcessingScale::Factor(f) => f.to_string(),
            };
            let mut rows = vec![(1, false), (2, false), (2, true)];
            if scale == ProcessingScale::Factor(1) {
                rows = vec![(2, true)];
            }
            for (threads, overlap) in rows {
                let (fps, factor) = in_pool(threads, || e2e_fps(&path, scale, overlap))??;
                let label = if overlap { " overlap" } else { "" };
                row(
                    &format!("e2e {file} s={scale_label}({factor}){label}"),
                    threads,
                    fps,
                    None,
                )?;
            }
        }
        let path = std::path::Path::new(data)
            .join("video")
            .join("highway_1080p_high.mp4");
        if path.exists() {
            let fps = decode_fps(&path)?;
            row("decode only highway_1080p_high.mp4", 1, fps, None)?;
        }
    } else {
        outln!(
            "({} not found: highway and MP4 rows skipped)",
            highway.display()
        );
    }
    if let Some(rss) = peak_rss_mib() {
        outln!("peak memory (RSS) of this process: {rss:.0} MiB");
    }
    Ok(Exit::Success)
}
