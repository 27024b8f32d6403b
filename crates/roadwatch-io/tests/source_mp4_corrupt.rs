//! Damaged MP4s keep the frames a decoder can survive (issue 13, point 3): made from the shared
//! `video/highway_baseline.mp4` (1700 frames) with a corrupt first NAL length, 20 flipped bytes in
//! the media data at several seeds, and a truncation, each decoded by roadwatch and by
//! `ffmpeg -v error -i X -f framemd5 -`. roadwatch must keep at least 95% of ffmpeg's frames.
//!
//! Needs the shared data (skipped when absent, see `roadwatch_testkit::shared_data`) and the
//! `ffmpeg` program (skipped when missing, except under `CI=true`, where it is installed).
#![cfg(feature = "h264")]

use std::path::Path;
use std::process::Command;

use roadwatch_io::source::{FrameSource, open_source};
use roadwatch_testkit::shared_data;

/// Share of ffmpeg's frames that roadwatch must keep (the target).
const MIN_SHARE: f64 = 0.95;

/// Frames ffmpeg decodes from `path`, or `None` when ffmpeg is not installed (outside CI).
fn ffmpeg_frames(path: &Path) -> Option<usize> {
    let out = Command::new("ffmpeg")
        .args(["-nostdin", "-v", "error", "-i"])
        .arg(path)
        .args(["-map", "0:v:0", "-f", "framemd5", "-"])
        .output();
    let out = match out {
        Ok(o) => o,
        Err(e) => {
            assert!(
                std::env::var("CI").as_deref() != Ok("true"),
                "ffmpeg is needed under CI: {e}"
            );
            eprintln!("skipped: ffmpeg not found ({e})");
            return None;
        }
    };
    let text = String::from_utf8_lossy(&out.stdout);
    Some(
        text.lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .count(),
    )
}

/// Frames roadwatch decodes from `path`, the corrupt frames it reported (each once) and the
/// frames it concealed.
fn roadwatch_frames(path: &Path) -> (usize, usize, u64) {
    let path = path.to_string_lossy().into_owned();
    let Ok(mut src) = open_source(&path) else {
        return (0, 0, 0);
    };
    let (mut frames, mut corrupt) = (0, 0);
    loop {
        match src.next_frame() {
            Ok(Some(_)) => frames += 1,
            Ok(None) => break,
            Err(e) if e.is_recoverable() => {
                assert!(e.to_string().contains(&path), "{e}");
                assert!(!e.to_string().contains("Backtrace"), "{e}");
                corrupt += 1;
            }
            Err(e) => {
                assert!(e.to_string().contains(&path), "{e}");
                break;
            }
        }
    }
    (frames, corrupt, src.concealed_frames())
}

/// A small deterministic generator (xorshift64*), so that each seed damages the same bytes.
fn next(state: &mut u64) -> u64 {
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    state.wrapping_mul(0x2545_f491_4f6c_dd1d)
}

/// Start of the `mdat` payload and the first sample's offset (read from `stco`).
fn layout(bytes: &[u8]) -> (usize, usize) {
    let mdat = bytes.windows(4).position(|w| w == b"mdat").unwrap() + 4;
    let stco = bytes.windows(4).position(|w| w == b"stco").unwrap();
    let first = u32::from_be_bytes(bytes[stco + 12..stco + 16].try_into().unwrap()) as usize;
    (mdat, first)
}

/// Damaged copies of the shared file, by name: `flips` selects the 20-flipped-byte cases, the
/// others are the corrupt first NAL length and the truncation.
fn cases(test: &str, flips: bool) -> Option<Vec<(String, Vec<u8>)>> {
    let src = shared_data::require(test, "video/highway_baseline.mp4")?;
    let bytes = std::fs::read(&src).unwrap();
    let (mdat, first_sample) = layout(&bytes);
    let mut cases: Vec<(String, Vec<u8>)> = Vec::new();
    if flips {
        for seed in [1u64, 2, 3, 4] {
            let mut b = bytes.clone();
            let mut state = 0x9e37_79b9_7f4a_7c15 ^ seed;
            for _ in 0..20 {
                let at = mdat + (next(&mut state) % (b.len() - mdat) as u64) as usize;
                b[at] ^= 1 << (next(&mut state) % 8);
            }
            cases.push((format!("20 flipped bytes, seed {seed}"), b));
        }
    } else {
        let mut b = bytes.clone();
        b[first_sample..first_sample + 4].copy_from_slice(&[0x7f, 0xff, 0xff, 0xff]);
        cases.push(("first NAL length".into(), b));
        cases.push(("cut at 60%".into(), bytes[..bytes.len() * 6 / 10].to_vec()));
    }
    Some(cases)
}

/// Decodes each case with ffmpeg and roadwatch; fails listing those below [`MIN_SHARE`].
fn compare(cases: &[(String, Vec<u8>)]) {
    let dir = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for (i, (name, data)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("case{i}.mp4"));
        std::fs::write(&path, data).unwrap();
        let Some(reference) = ffmpeg_frames(&path) else {
            return;
        };
        let (got, corrupt, concealed) = roadwatch_frames(&path);
        println!(
            "{name}: ffmpeg {reference} frames, roadwatch {got} ({corrupt} reported corrupt, \
             {concealed} concealed)"
        );
        if (got as f64) < MIN_SHARE * reference as f64 {
            failures.push(format!("{name}: {got} of ffmpeg's {reference}"));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn bad_nal_length_and_truncation_keep_95_percent_of_the_frames_ffmpeg_decodes() {
    // Before the NAL resync, the corrupt first length lost all 1700 frames (ffmpeg: 1450).
    let test = "bad_nal_length_and_truncation_keep_95_percent_of_the_frames_ffmpeg_decodes";
    if let Some(cases) = cases(test, false) {
        compare(&cases);
    }
}

/// With error concealment off, openh264 drops every frame after a decode error up to the next IDR
/// (it sets `bReferenceLostAtT0Flag`, welsDecoderExt.cpp): 444 to 909 of ffmpeg's 1700 were kept
/// before `source/h264_decoder.rs` turned concealment on.
#[test]
fn flipped_bytes_keep_95_percent_of_the_frames_ffmpeg_decodes() {
    let test = "flipped_bytes_keep_95_percent_of_the_frames_ffmpeg_decodes";
    if let Some(cases) = cases(test, true) {
        compare(&cases);
    }
}
