//! Golden outputs: short runs whose exported files must stay the same to the byte, so that a change
//! meant to keep behaviour (a refactoring, a faster kernel) can prove it did.
//!
//! Each case runs `roadwatch run -q INPUT -c CONFIG --out OUT` and compares `tracks.csv` (every
//! object of every frame with its track), `tracks.json` (track summaries), `crossings.csv`,
//! `counts.csv` and a hash of `background.png` (the final background model) with the files in
//! `tests/golden/CASE/`. The synthetic cases need nothing but the binary; the CDnet highway cases
//! read `../shared/data` and skip with a message when it is absent (they fail under `CI=true`; see
//! `roadwatch_testkit::shared_data`).
//!
//! A change that is *meant* to alter behaviour regenerates the files and states why in its
//! commit:
//!
//! ```sh
//! ROADWATCH_BLESS=1 cargo test --release -p roadwatch-cli --test golden
//! git diff --stat crates/roadwatch-cli/tests/golden
//! ```

use roadwatch_testkit::shared_data;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Exported files compared byte for byte.
const FILES: [&str; 4] = ["tracks.csv", "tracks.json", "crossings.csv", "counts.csv"];

fn roadwatch() -> Command {
    Command::new(env!("CARGO_BIN_EXE_roadwatch"))
}

fn golden_dir(case: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(case)
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// FNV-1a, 64 bits, as hex: a stable fingerprint of a binary output.
fn fnv1a(bytes: &[u8]) -> String {
    format!("{:016x}\n", roadwatch_testkit::fnv1a(bytes))
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The first line where two texts differ, for a readable failure.
fn first_difference(expected: &[u8], actual: &[u8]) -> String {
    let e = String::from_utf8_lossy(expected);
    let a = String::from_utf8_lossy(actual);
    for (i, (le, la)) in e.lines().zip(a.lines()).enumerate() {
        if le != la {
            return format!("line {}:\n  golden: {le}\n  now:    {la}", i + 1);
        }
    }
    format!(
        "golden has {} lines, now {}",
        e.lines().count(),
        a.lines().count()
    )
}

/// Runs one case and compares (or, with `ROADWATCH_BLESS=1`, rewrites) its golden files.
fn check(case: &str, input: &Path, config: &Path, extra: &[&str]) {
    let out = tempfile::tempdir().expect("tempdir");
    let o = roadwatch()
        .args(["run", "-q"])
        .arg(input)
        .arg("-c")
        .arg(config)
        .args(extra)
        .arg("--out")
        .arg(out.path())
        .output()
        .expect("roadwatch runs");
    assert!(
        o.status.success(),
        "{case}: run failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let mut produced: Vec<(String, Vec<u8>)> = FILES
        .iter()
        .map(|f| (f.to_string(), read(&out.path().join(f))))
        .collect();
    produced.push((
        "background.png.fnv1a".into(),
        fnv1a(&read(&out.path().join("background.png"))).into_bytes(),
    ));
    let dir = golden_dir(case);
    if std::env::var("ROADWATCH_BLESS").is_ok_and(|v| v == "1") {
        std::fs::create_dir_all(&dir).expect("golden dir");
        for (name, bytes) in &produced {
            std::fs::write(dir.join(name), bytes).expect("write golden");
        }
        eprintln!("{case}: golden files rewritten in {}", dir.display());
        return;
    }
    for (name, bytes) in &produced {
        let golden = read(&dir.join(name));
        assert!(
            &golden == bytes,
            "{case}/{name} differs from the golden file ({}); if the change is meant, regenerate \
             with ROADWATCH_BLESS=1 (see this file's docs)",
            first_difference(&golden, bytes)
        );
    }
}

/// Writes a synthetic scene with `roadwatch synth` and returns its folder.
fn synth(dir: &Path, args: &[&str]) -> PathBuf {
    let scene = dir.join("scene");
    let o = roadwatch()
        .arg("synth")
        .arg(&scene)
        .args(args)
        .output()
        .expect("roadwatch synth runs");
    assert!(
        o.status.success(),
        "synth failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    scene
}

#[test]
fn golden_synthetic_separated() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = synth(dir.path(), &["--seed", "7", "--frames", "200"]);
    check(
        "synthetic_separated",
        &scene.join("input"),
        &scene.join("roadwatch.toml"),
        &[],
    );
}

#[test]
fn golden_synthetic_overtaking() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = synth(
        dir.path(),
        &["--seed", "3", "--mode", "overtaking", "--frames", "300"],
    );
    check(
        "synthetic_overtaking",
        &scene.join("input"),
        &scene.join("roadwatch.toml"),
        &[],
    );
}

#[test]
fn golden_highway_frames() {
    let Some(highway) = shared_data::require("golden_highway_frames", "cdnet/highway") else {
        return;
    };
    check(
        "highway_frames",
        &highway,
        &repo().join("configs/highway.toml"),
        &[],
    );
}

#[test]
#[cfg(feature = "h264")]
fn golden_highway_1080p_scaled() {
    let Some(video) = shared_data::require(
        "golden_highway_1080p_scaled",
        "video/highway_1080p_high.mp4",
    ) else {
        return;
    };
    check(
        "highway_1080p_scaled",
        &video,
        &repo().join("configs/highway.toml"),
        &["--max-frames", "200"],
    );
}
