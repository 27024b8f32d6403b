//! A run killed with SIGKILL in the middle of a batch leaves a valid store holding every frame of
//! its committed batches, marked incomplete.

use roadwatch_io::sink::{RunStatus, SqliteWriter};
use roadwatch_io::store::SqliteReader;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};

/// The `store_writer` example, (re)built by cargo into this test binary's target folder and
/// profile, so that a test run alone (`cargo test --test sink_crash`) never uses a stale binary.
fn store_writer() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    let profile_dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("test binary lives in <target>/<profile>/deps");
    let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") | None => "dev".to_string(),
        Some(other) => other.to_string(),
    };
    let target_dir = profile_dir.parent().expect("target dir");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .args([
            "build",
            "--quiet",
            "-p",
            "roadwatch-io",
            "--example",
            "store_writer",
        ])
        .args(["--profile", &profile])
        .arg("--target-dir")
        .arg(target_dir)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .status()
        .expect("run cargo to build the store_writer example");
    assert!(status.success(), "building the store_writer example failed");
    let bin = profile_dir
        .join("examples")
        .join(format!("store_writer{}", std::env::consts::EXE_SUFFIX));
    assert!(bin.exists(), "{} is missing", bin.display());
    bin
}

#[test]
fn sigkill_mid_batch_leaves_valid_incomplete_store_with_whole_batches() {
    const BATCH: u64 = 40;
    const BATCHES_BEFORE_KILL: u64 = 3;
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("crash.db");
    let mut child = Command::new(store_writer())
        .arg(&db)
        .arg(BATCH.to_string())
        .arg("300")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut committed = 0u64;
    let mut killed_at_half = None;
    for line in BufReader::new(stdout).lines() {
        let line = line.unwrap();
        if let Some(n) = line.strip_prefix("committed ") {
            committed = n.parse().unwrap();
        } else if let Some(n) = line.strip_prefix("half ") {
            if committed >= BATCHES_BEFORE_KILL * BATCH {
                // The writer now sleeps inside an open transaction holding BATCH / 2 frames.
                child.kill().unwrap(); // SIGKILL on Unix
                killed_at_half = Some(n.parse::<u64>().unwrap());
                break;
            }
        }
    }
    let status = child.wait().unwrap();
    assert!(!status.success(), "writer ended on its own: {status}");
    let half = killed_at_half.expect("writer stopped before the kill");
    assert_eq!(half, committed + BATCH / 2);

    let store = SqliteReader::open(&db).unwrap();
    assert_eq!(store.integrity_check().unwrap(), ["ok"]);
    let runs = store.runs().unwrap();
    assert_eq!(runs.len(), 1);
    let run = &runs[0];
    assert_eq!(run.status, RunStatus::Incomplete);
    assert_eq!(run.ended_at, None);
    let frames = store.frame_count(run.id).unwrap();
    assert!(frames > 0);
    assert_eq!(
        frames % BATCH,
        0,
        "{frames} frames is not a whole number of batches"
    );
    // At least the batches reported committed; normally exactly those (the kill lands while the
    // writer sleeps halfway through the next batch).
    assert!(frames >= committed, "{frames} < {committed}");
    assert_eq!(run.frames, frames, "runs.frames is updated with each batch");
    let points = store.track_points(run.id).unwrap();
    assert_eq!(points.len() as u64, 3 * frames);
    let crossings = store.crossings(run.id).unwrap();
    assert_eq!(crossings.len() as u64, frames / 10);
    assert_eq!(store.lines(run.id).unwrap().len(), 1);
    drop(store);

    // The file takes a new run after the crash, keeping the killed one.
    let mut store = SqliteWriter::create(&db).unwrap();
    use roadwatch_io::sink::{RunEnd, RunInfo, Sink};
    store
        .begin(&RunInfo {
            input: "second".into(),
            config_json: "{}".into(),
            version: "t".into(),
            started_at: "2026-01-02T00:00:00Z".into(),
            width: 1,
            height: 1,
            fps: None,
            lines: vec![],
        })
        .unwrap();
    store
        .finish(&RunEnd {
            status: RunStatus::Complete,
            ended_at: "2026-01-02T00:00:01Z".into(),
            frames: 0,
            skipped_frames: 0,
            remaining_tracks: vec![],
            error: None,
        })
        .unwrap();
    let store = SqliteReader::open(&db).unwrap();
    let runs = store.runs().unwrap();
    assert_eq!(runs.len(), 2);
    assert_eq!(runs[0].status, RunStatus::Incomplete);
    assert_eq!(runs[1].status, RunStatus::Complete);
    assert_eq!(store.frame_count(runs[0].id).unwrap(), frames);
    assert_eq!(store.integrity_check().unwrap(), ["ok"]);
}
