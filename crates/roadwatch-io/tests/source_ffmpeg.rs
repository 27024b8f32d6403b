//! Decoding through the ffmpeg program. Skips (with a printed reason) when ffmpeg is not installed.

use std::path::PathBuf;
use std::process::Command;

use roadwatch_io::source::{
    DecodeError, FfmpegPrograms, FfmpegSource, FrameSource, SourceKind, open_source,
};
use roadwatch_testkit::shared_data;

/// The CDnet highway JPEG frames, or `None` (skipped, see `shared_data::require`).
fn jpeg_dir(test: &str) -> Option<PathBuf> {
    shared_data::require(test, "cdnet/highway/input")
}

fn mean_abs_diff(a: &[u8], b: &[u8]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(&x, &y)| u64::from(x.abs_diff(y)))
        .sum::<u64>() as f64
        / a.len() as f64
}

fn ffmpeg_or_skip() -> bool {
    if FfmpegPrograms::from_env().available() {
        return true;
    }
    println!("SKIPPED: ffmpeg/ffprobe not found on PATH (apt-get install ffmpeg)");
    false
}

#[test]
fn avi_made_by_ffmpeg_decodes_close_to_the_jpegs() {
    if !ffmpeg_or_skip() {
        return;
    }
    let Some(jpeg_dir) = jpeg_dir("avi_made_by_ffmpeg_decodes_close_to_the_jpegs") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let avi = dir.path().join("highway100.avi");
    let status = Command::new(FfmpegPrograms::from_env().ffmpeg)
        .args([
            "-nostdin",
            "-v",
            "error",
            "-framerate",
            "30",
            "-start_number",
            "1",
            "-i",
        ])
        .arg(jpeg_dir.join("in%06d.jpg"))
        .args(["-frames:v", "100", "-c:v", "mpeg4", "-q:v", "2"])
        .arg(&avi)
        .status()
        .unwrap();
    assert!(status.success());
    let mut src = open_source(&avi.to_string_lossy()).unwrap();
    let info = src.info().clone();
    assert_eq!(info.kind, SourceKind::Ffmpeg);
    assert_eq!((info.width, info.height), (320, 240));
    assert!((info.fps.unwrap() - 30.0).abs() < 1e-6);
    let mut n = 0u64;
    let mut max: f64 = 0.0;
    let mut last_pts = -1.0;
    while let Some(f) = src.next_frame().unwrap() {
        assert_eq!(f.meta.index, n);
        if n == 0 {
            assert!(f.meta.pts_seconds.abs() < 1e-9);
        } else {
            assert!(
                (f.meta.pts_seconds - last_pts - 1.0 / 30.0).abs() < 2e-3,
                "pts {} after {last_pts}",
                f.meta.pts_seconds
            );
        }
        last_pts = f.meta.pts_seconds;
        let want = image::open(jpeg_dir.join(format!("in{:06}.jpg", n + 1)))
            .unwrap()
            .into_rgb8();
        let d = mean_abs_diff(f.image.as_raw(), want.as_raw());
        assert!(d < 6.0, "frame {n}: mean abs diff {d}");
        max = max.max(d);
        n += 1;
    }
    println!("avi (mpeg4 q2): {n} frames, max mean abs diff to JPEG {max:.3}");
    assert_eq!(n, 100);
}

#[test]
fn mp4_through_ffmpeg_matches_native_frame_count() {
    if !ffmpeg_or_skip() {
        return;
    }
    let Some(path) = shared_data::require(
        "mp4_through_ffmpeg_matches_native_frame_count",
        "video/highway_high.mp4",
    ) else {
        return;
    };
    assert!(path.is_file(), "test data missing: {}", path.display());
    let mut src = FfmpegSource::open(&path.to_string_lossy()).unwrap();
    assert_eq!(src.info().frame_count, Some(1700));
    let mut n = 0;
    let mut last = -1.0;
    while let Some(f) = src.next_frame().unwrap() {
        assert!(f.meta.pts_seconds > last);
        last = f.meta.pts_seconds;
        n += 1;
    }
    assert_eq!(n, 1700);
    assert!((last - 1699.0 / 30.0).abs() < 1e-3, "last pts {last}");
}

#[test]
fn garbage_input_is_an_ffmpeg_error_naming_it() {
    if !ffmpeg_or_skip() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("junk.avi");
    std::fs::write(&p, vec![7u8; 5000]).unwrap();
    let path = p.to_string_lossy().into_owned();
    match open_source(&path) {
        Err(e @ (DecodeError::Ffmpeg { .. } | DecodeError::Unsupported { .. })) => {
            assert!(e.to_string().contains(&path), "{e}")
        }
        other => panic!(
            "expected an ffmpeg error, got {:?}",
            other.map(|s| s.info().clone())
        ),
    }
}

#[test]
fn dropping_an_unfinished_source_kills_ffmpeg() {
    if !ffmpeg_or_skip() {
        return;
    }
    let Some(path) = shared_data::require(
        "dropping_an_unfinished_source_kills_ffmpeg",
        "video/highway_baseline.mp4",
    ) else {
        return;
    };
    let mut src = FfmpegSource::open(&path.to_string_lossy()).unwrap();
    assert!(src.next_frame().unwrap().is_some());
    drop(src); // must return promptly (the child is killed, not waited for to the end)
}

/// An AVI with B-frames, whose packets carry no pts (as in `highway_bgslibrary.avi`): frame times
/// come from the decoder, in order, one frame period apart (issue 9: the sorted packet list once
/// put frame 561 of such a file 19 s before frame 560).
#[test]
fn avi_whose_packets_carry_no_pts_gets_increasing_frame_times() {
    if !ffmpeg_or_skip() {
        return;
    }
    let programs = FfmpegPrograms::from_env();
    let dir = tempfile::tempdir().unwrap();
    let avi = dir.path().join("bframes.avi");
    let status = Command::new(&programs.ffmpeg)
        .args(["-nostdin", "-v", "error", "-f", "lavfi", "-i"])
        .arg("testsrc=size=160x120:rate=30")
        .args(["-frames:v", "90", "-c:v", "mpeg4", "-bf", "2", "-q:v", "5"])
        .arg(&avi)
        .status()
        .unwrap();
    assert!(status.success());
    // The precondition: some packets of the file have no pts.
    let listing = Command::new(&programs.ffprobe)
        .args([
            "-v",
            "error",
            "-show_entries",
            "packet=pts_time",
            "-of",
            "csv=p=0",
        ])
        .arg(&avi)
        .output()
        .unwrap();
    let listing = String::from_utf8_lossy(&listing.stdout);
    assert!(
        listing
            .lines()
            .any(|l| l.trim().trim_end_matches(',') == "N/A"),
        "expected packets without pts: {listing}"
    );
    let mut src = FfmpegSource::open(&avi.to_string_lossy()).unwrap();
    let mut pts = Vec::new();
    while let Some(frame) = src.next_frame().unwrap() {
        assert_eq!(frame.meta.index, pts.len() as u64);
        pts.push(frame.meta.pts_seconds);
    }
    assert_eq!(pts.len(), 90);
    for (i, p) in pts.iter().enumerate() {
        let want = i as f64 / 30.0;
        assert!((p - want).abs() < 1e-6, "frame {i}: pts {p}, want {want}");
    }
}
