//! Native MP4/H.264 decoding against the CDnet highway JPEG frames. Needs `video/` and
//! `cdnet/highway/input` of the shared data (`roadwatch_testkit::shared_data`): skipped when they
//! are absent, failed under `CI=true`. The decoding speed report that was an ignored test here is
//! the example `mp4_decode_speed`.
#![cfg(feature = "h264")]

use roadwatch_io::source::{
    DecodeError, FrameSource, Mp4Source, SourceFrame, SourceKind, open_source,
};
use roadwatch_testkit::shared_data;

/// Mean absolute difference per channel sample allowed between a decoded frame and its JPEG (grey
/// levels). Both are lossy encodings of the same source; a wrong frame or colour conversion gives far
/// more.
const MAX_MEAN_ABS_DIFF: f64 = 6.0;

/// `video/NAME` of the shared data, or `None` (skipped, see `shared_data::require`).
fn video(test: &str, name: &str) -> Option<String> {
    let p = shared_data::require(test, &format!("video/{name}"))?;
    assert!(p.is_file(), "test data missing: {}", p.display());
    Some(p.to_string_lossy().into_owned())
}

/// Whether the CDnet highway JPEG frames, which [`jpeg`] reads, are there (skipped if not).
fn jpegs(test: &str) -> bool {
    shared_data::require(test, "cdnet/highway/input").is_some()
}

fn jpeg(index: u64) -> Vec<u8> {
    let p = shared_data::root().join(format!("cdnet/highway/input/in{:06}.jpg", index + 1));
    image::open(&p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .into_rgb8()
        .into_raw()
}

fn mean_abs_diff(a: &[u8], b: &[u8]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(&x, &y)| u64::from(x.abs_diff(y)))
        .sum::<u64>() as f64
        / a.len() as f64
}

fn decode_all(src: &mut dyn FrameSource) -> Vec<SourceFrame> {
    let mut frames = Vec::new();
    while let Some(f) = src.next_frame().unwrap_or_else(|e| panic!("{e}")) {
        frames.push(f);
    }
    frames
}

fn check_pts(frames: &[SourceFrame]) {
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.meta.index, i as u64);
    }
    assert!(
        frames[0].meta.pts_seconds.abs() < 1e-9,
        "first pts {}",
        frames[0].meta.pts_seconds
    );
    for w in frames.windows(2) {
        let d = w[1].meta.pts_seconds - w[0].meta.pts_seconds;
        assert!(
            (d - 1.0 / 30.0).abs() < 1e-3,
            "pts step {d} at frame {}",
            w[1].meta.index
        );
    }
}

/// Checks every frame against its JPEG; returns (mean, max) of the per-frame mean absolute differences.
fn check_against_jpegs(frames: &[SourceFrame], name: &str) -> (f64, f64) {
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    for f in frames {
        let d = mean_abs_diff(f.image.as_raw(), &jpeg(f.meta.index));
        assert!(
            d < MAX_MEAN_ABS_DIFF,
            "{name}: frame {} differs from its JPEG by {d:.2}",
            f.meta.index
        );
        sum += d;
        max = max.max(d);
    }
    // Order: a frame is closer to its own JPEG than to the JPEG 5 frames later (cars move).
    for f in frames
        .iter()
        .step_by(97)
        .filter(|f| f.meta.index + 5 < 1700)
    {
        let own = mean_abs_diff(f.image.as_raw(), &jpeg(f.meta.index));
        let later = mean_abs_diff(f.image.as_raw(), &jpeg(f.meta.index + 5));
        assert!(
            own < later,
            "{name}: frame {} is closer to a later JPEG ({own:.2} vs {later:.2})",
            f.meta.index
        );
    }
    let mean = sum / frames.len() as f64;
    println!(
        "{name}: {} frames, mean abs diff to JPEG mean {mean:.3}, max {max:.3}",
        frames.len()
    );
    (mean, max)
}

#[test]
fn baseline_mp4_matches_jpeg_frames() {
    let Some(path) = video("baseline_mp4_matches_jpeg_frames", "highway_baseline.mp4") else {
        return;
    };
    if !jpegs("baseline_mp4_matches_jpeg_frames") {
        return;
    }
    let mut src = open_source(&path).unwrap();
    let info = src.info().clone();
    assert_eq!(info.kind, SourceKind::Mp4H264);
    assert_eq!((info.width, info.height), (320, 240));
    assert_eq!(info.frame_count, Some(1700));
    assert!((info.fps.unwrap() - 30.0).abs() < 1e-6);
    let frames = decode_all(&mut src);
    assert_eq!(frames.len(), 1700);
    assert!(frames.iter().all(|f| f.image.size() == (320, 240)));
    check_pts(&frames);
    check_against_jpegs(&frames, "highway_baseline.mp4");
}

#[test]
fn high_profile_mp4_with_b_frames_matches_jpeg_frames() {
    let Some(path) = video(
        "high_profile_mp4_with_b_frames_matches_jpeg_frames",
        "highway_high.mp4",
    ) else {
        return;
    };
    if !jpegs("high_profile_mp4_with_b_frames_matches_jpeg_frames") {
        return;
    }
    let mut src = open_source(&path).unwrap();
    assert_eq!(src.info().kind, SourceKind::Mp4H264);
    let frames = decode_all(&mut src);
    assert_eq!(frames.len(), 1700);
    assert!(frames.iter().all(|f| f.image.size() == (320, 240)));
    check_pts(&frames);
    check_against_jpegs(&frames, "highway_high.mp4");
}

#[test]
fn full_hd_mp4_decodes_600_frames() {
    let Some(path) = video("full_hd_mp4_decodes_600_frames", "highway_1080p_high.mp4") else {
        return;
    };
    let mut src = open_source(&path).unwrap();
    assert_eq!((src.info().width, src.info().height), (1920, 1080));
    let mut n = 0u64;
    let mut last_pts = -1.0;
    while let Some(f) = src.next_frame().unwrap() {
        assert_eq!(f.image.size(), (1920, 1080));
        assert_eq!(f.meta.index, n);
        assert!(f.meta.pts_seconds > last_pts);
        last_pts = f.meta.pts_seconds;
        n += 1;
    }
    assert_eq!(n, 600);
}

#[test]
fn truncated_mp4_gives_its_frames_then_an_error_naming_it() {
    let test = "truncated_mp4_gives_its_frames_then_an_error_naming_it";
    let (Some(baseline), Some(high)) = (
        video(test, "highway_baseline.mp4"),
        video(test, "highway_high.mp4"),
    ) else {
        return;
    };
    if !jpegs(test) {
        return;
    }
    for (name, path) in [
        ("highway_baseline.mp4", baseline),
        ("highway_high.mp4", high),
    ] {
        let bytes = std::fs::read(path).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let cut = dir.path().join(format!("cut_{name}"));
        std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
        let cut = cut.to_string_lossy().into_owned();
        let mut src = open_source(&cut).unwrap();
        let mut frames = Vec::new();
        let err = loop {
            match src.next_frame() {
                Ok(Some(f)) => frames.push(f),
                Ok(None) => panic!("{name}: truncated file ended without an error"),
                Err(e) => break e,
            }
        };
        assert!(
            matches!(err, DecodeError::Truncated { .. }),
            "{name}: {err:?}"
        );
        assert!(!err.is_recoverable());
        assert!(err.to_string().contains(&cut), "{err}");
        println!("{name}: {} frames before: {err}", frames.len());
        assert!(
            frames.len() > 800 && frames.len() < 1700,
            "{name}: {} frames",
            frames.len()
        );
        check_pts(&frames);
        for f in frames.iter().step_by(50) {
            let d = mean_abs_diff(f.image.as_raw(), &jpeg(f.meta.index));
            assert!(d < MAX_MEAN_ABS_DIFF, "{name}: frame {}: {d}", f.meta.index);
        }
        assert!(src.next_frame().unwrap().is_none());
    }
}

/// Offset in the file of sample `sample` (1-based) of the video track, found by its bytes.
fn sample_offset(bytes: &[u8], sample: u32) -> usize {
    let mut r =
        mp4::Mp4Reader::read_header(std::io::Cursor::new(bytes), bytes.len() as u64).unwrap();
    let track = r.tracks().keys().copied().next().unwrap();
    let s = r.read_sample(track, sample).unwrap().unwrap();
    let needle = &s.bytes[..64.min(s.bytes.len())];
    bytes
        .windows(needle.len())
        .position(|w| w == needle)
        .unwrap()
}

#[test]
fn corrupt_sample_is_recoverable_and_decoding_goes_on() {
    let Some(baseline) = video(
        "corrupt_sample_is_recoverable_and_decoding_goes_on",
        "highway_baseline.mp4",
    ) else {
        return;
    };
    if !jpegs("corrupt_sample_is_recoverable_and_decoding_goes_on") {
        return;
    }
    let bytes = std::fs::read(baseline).unwrap();
    let mut broken = bytes.clone();
    // Sample 851 (frame index 850): its first NAL length now overruns the sample.
    let at = sample_offset(&bytes, 851);
    broken[at..at + 4].copy_from_slice(&[0x7f, 0xff, 0xff, 0xff]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("corrupt.mp4");
    std::fs::write(&path, &broken).unwrap();
    let path = path.to_string_lossy().into_owned();
    let mut src = open_source(&path).unwrap();
    let mut frames = Vec::new();
    let mut errors = Vec::new();
    loop {
        match src.next_frame() {
            Ok(Some(f)) => frames.push(f),
            Ok(None) => break,
            Err(e) => {
                assert!(e.is_recoverable(), "{e}");
                assert!(e.to_string().contains(&path));
                errors.push(e);
            }
        }
    }
    println!(
        "{} frames, {} corrupt: first {}",
        frames.len(),
        errors.len(),
        errors[0]
    );
    assert!(
        matches!(errors[0], DecodeError::CorruptFrame { index: 850, .. }),
        "{:?}",
        errors[0]
    );
    assert_eq!(frames.len() + errors.len(), 1700);
    assert!(
        frames
            .iter()
            .take(850)
            .enumerate()
            .all(|(i, f)| f.meta.index == i as u64)
    );
    assert!(frames.last().unwrap().meta.index == 1699);
    // The frames before the damage are intact, and so are those after the decoder recovers (at
    // the next IDR frame; until then openh264 conceals: the P frames whose reference is lost are
    // decoded from the frame before it, and counted as concealed).
    let last_error = errors
        .iter()
        .map(|e| match e {
            DecodeError::CorruptFrame { index, .. } => *index,
            _ => unreachable!(),
        })
        .max()
        .unwrap();
    assert!(
        last_error < 1300,
        "decoder never recovered: last error at {last_error}"
    );
    for f in frames
        .iter()
        .filter(|f| f.meta.index < 850 || f.meta.index > last_error + src.concealed_frames())
        .step_by(25)
    {
        let d = mean_abs_diff(f.image.as_raw(), &jpeg(f.meta.index));
        assert!(d < MAX_MEAN_ABS_DIFF, "frame {}: {d}", f.meta.index);
    }
}

#[test]
fn oversized_header_is_rejected_before_allocating() {
    let Some(baseline) = video(
        "oversized_header_is_rejected_before_allocating",
        "highway_baseline.mp4",
    ) else {
        return;
    };
    let mut bytes = std::fs::read(baseline).unwrap();
    // The avc1 sample entry: type, then 24 bytes before the 16-bit width and height.
    // (The first "avc1" is a brand in ftyp; the sample entry is inside stsd.)
    let stsd = bytes.windows(4).position(|w| w == b"stsd").unwrap();
    let at = stsd + bytes[stsd..].windows(4).position(|w| w == b"avc1").unwrap() + 4 + 24;
    assert_eq!(
        &bytes[at..at + 4],
        &[1, 64, 0, 240],
        "320x240 expected in the avc1 box"
    );
    bytes[at..at + 4].copy_from_slice(&[0xff, 0xff, 0xff, 0xff]);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.mp4");
    std::fs::write(&path, &bytes).unwrap();
    let path = path.to_string_lossy().into_owned();
    for result in [
        Mp4Source::open(&path).map(|s| s.info().clone()),
        open_source(&path).map(|s| s.info().clone()),
    ] {
        match result {
            Err(e @ DecodeError::Unsupported { .. }) => {
                assert!(e.to_string().contains("65535x65535"), "{e}");
                assert!(e.to_string().contains(&path), "{e}");
            }
            other => panic!("expected Unsupported, got {other:?}"),
        }
    }
}

#[test]
fn non_mp4_file_is_unsupported() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fake.mp4");
    std::fs::write(
        &path,
        b"\x00\x00\x00\x10ftypisom\x00\x00\x00\x00\x00\x00\x00\x08free",
    )
    .unwrap();
    let path = path.to_string_lossy().into_owned();
    match Mp4Source::open(&path) {
        Err(e @ DecodeError::Unsupported { .. }) => assert!(e.to_string().contains("moov"), "{e}"),
        other => panic!(
            "expected Unsupported, got {:?}",
            other.map(|s| s.info().clone())
        ),
    }
    std::fs::write(&path, [0u8; 3]).unwrap();
    assert!(Mp4Source::open(&path).is_err());
}
