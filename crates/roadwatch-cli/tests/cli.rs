//! The `roadwatch` command end to end: the demo, hard inputs (each with its message and exit code)
//! and a run killed with SIGKILL. The tests that read the shared data (CDnet highway frames, an
//! MP4) skip when it is absent and fail under `CI=true` (`roadwatch_testkit::shared_data`).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use roadwatch_testkit::shared_data;

fn roadwatch() -> Command {
    Command::new(env!("CARGO_BIN_EXE_roadwatch"))
}

/// The CDnet highway sequence, or `None` (skipped, see `shared_data::require`).
fn highway(test: &str) -> Option<PathBuf> {
    shared_data::require(test, "cdnet/highway")
}

fn run(args: &[&str]) -> Output {
    roadwatch().args(args).output().expect("roadwatch runs")
}

/// `roadwatch run -q INPUT --out OUT`.
fn run_quiet(input: impl AsRef<Path>, out: impl AsRef<Path>) -> Output {
    roadwatch()
        .args(["run", "-q"])
        .arg(input.as_ref())
        .arg("--out")
        .arg(out.as_ref())
        .output()
        .expect("roadwatch runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn demo_runs_and_counts_every_vehicle() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = run(&["demo", "-q", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("TOTAL"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["status"], "complete", "{summary}");
    assert!(out.join("run/roadwatch.db").exists());
    assert!(out.join("scene/gt/gt.txt").exists());
}

#[test]
fn missing_input_names_the_file_and_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    let o = run_quiet("/nonexistent/clip.mp4", dir.path());
    assert_eq!(o.status.code(), Some(3));
    assert!(
        stderr(&o).contains("/nonexistent/clip.mp4"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn empty_folder_has_no_frames_and_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("frames");
    std::fs::create_dir(&input).unwrap();
    let o = run_quiet(&input, dir.path().join("o"));
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("frames"), "{}", stderr(&o));
}

/// `roadwatch run` of `input` with the config `text`: exit code 2 and `expect` in the message.
fn config_error(input: &Path, text: &str, expect: &str) {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, text).unwrap();
    let o = run(&[
        "run",
        "-q",
        input.to_str().unwrap(),
        "-c",
        cfg.to_str().unwrap(),
        "--out",
        dir.path().join("o").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains(expect), "expected {expect:?} in: {e}");
}

#[test]
fn config_with_an_unknown_key_names_it_and_the_file() {
    let Some(input) = highway("config_with_an_unknown_key_names_it_and_the_file") else {
        return;
    };
    config_error(&input, "[ga]\npopulaton = 30\n", "populaton");
    config_error(&input, "[ga]\npopulaton = 30\n", "bad.toml");
}

#[test]
fn config_with_an_out_of_range_value_names_the_field() {
    let Some(input) = highway("config_with_an_out_of_range_value_names_the_field") else {
        return;
    };
    config_error(
        &input,
        "[ga]\nmutation_probability = 2.0\n",
        "mutation_probability",
    );
}

#[test]
fn counting_line_outside_the_frame_names_the_line() {
    let Some(input) = highway("counting_line_outside_the_frame_names_the_line") else {
        return;
    };
    config_error(
        &input,
        "[[counting.lines]]\nname = \"far\"\nstart = [0.0, 100.0]\nend = [900.0, 100.0]\n",
        "far",
    );
}

#[test]
fn unwritable_output_folder_exits_4_naming_it() {
    let Some(input) = highway("unwritable_output_folder_exits_4_naming_it") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let out = file.join("out");
    let o = run(&[
        "run",
        "-q",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--max-frames",
        "3",
    ]);
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    assert!(stderr(&o).contains("a-file"), "{}", stderr(&o));
}

#[test]
fn a_run_killed_with_sigkill_leaves_a_valid_incomplete_database() {
    let Some(input) = highway("a_run_killed_with_sigkill_leaves_a_valid_incomplete_database")
    else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("roadwatch.db");
    let mut child = roadwatch()
        .args([
            "run",
            "-q",
            input.to_str().unwrap(),
            "--out",
            dir.path().to_str().unwrap(),
        ])
        .spawn()
        .unwrap();
    // Wait until at least two batches are committed, then kill.
    let started = std::time::Instant::now();
    loop {
        std::thread::sleep(std::time::Duration::from_millis(100));
        let frames = roadwatch_io::store::SqliteReader::open(&db)
            .ok()
            .and_then(|s| s.runs().ok())
            .and_then(|r| r.last().map(|r| r.frames))
            .unwrap_or(0);
        if frames >= 200 {
            break;
        }
        assert!(
            started.elapsed().as_secs() < 120,
            "the run stored no frames"
        );
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended ({status}) before it could be killed");
        }
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    let store = roadwatch_io::store::SqliteReader::open(&db).unwrap();
    assert_eq!(store.integrity_check().unwrap(), vec!["ok".to_string()]);
    let runs = store.runs().unwrap();
    let last = runs.last().unwrap();
    assert_eq!(last.status, roadwatch_io::sink::RunStatus::Incomplete);
    let stored = store.frame_count(last.id).unwrap();
    assert!((200..1700).contains(&stored), "{stored} frames stored");
}

/// Copies the JPEGs `first..first + count` of the folder `src` to `dir`.
fn copy_frames(src: &Path, dir: &Path, first: u32, count: u32) {
    std::fs::create_dir_all(dir).unwrap();
    for i in first..first + count {
        let name = format!("in{i:06}.jpg");
        std::fs::copy(src.join(&name), dir.join(&name)).unwrap();
    }
}

fn open_last_run(
    db: &Path,
) -> (
    roadwatch_io::store::SqliteReader,
    roadwatch_io::store::RunRow,
) {
    let store = roadwatch_io::store::SqliteReader::open(db).unwrap();
    let run = store.runs().unwrap().pop().expect("a run is stored");
    (store, run)
}

#[test]
#[cfg(feature = "h264")]
fn truncated_mp4_keeps_the_decoded_frames_and_exits_3() {
    let Some(baseline) = shared_data::require(
        "truncated_mp4_keeps_the_decoded_frames_and_exits_3",
        "video/highway_baseline.mp4",
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let full = std::fs::read(baseline).unwrap();
    let clip = dir.path().join("cut.mp4");
    std::fs::write(&clip, &full[..full.len() * 6 / 10]).unwrap();
    let out = dir.path().join("o");
    let o = run_quiet(&clip, &out);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("cut.mp4"), "{}", stderr(&o));
    let (store, run) = open_last_run(&out.join("roadwatch.db"));
    assert_eq!(run.status, roadwatch_io::sink::RunStatus::Incomplete);
    let frames = store.frame_count(run.id).unwrap();
    assert!(frames > 500 && frames < 1700, "{frames} frames stored");
    assert!(run.error.unwrap_or_default().contains("cut.mp4"));
}

#[test]
fn corrupt_frame_in_the_middle_is_skipped_counted_and_exits_5() {
    let Some(jpegs) = shared_data::require(
        "corrupt_frame_in_the_middle_is_skipped_counted_and_exits_5",
        "cdnet/highway/input",
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("frames");
    copy_frames(&jpegs, &input, 1, 6);
    std::fs::write(input.join("in000004.jpg"), b"not a jpeg at all").unwrap();
    let out = dir.path().join("o");
    let o = run_quiet(&input, &out);
    assert_eq!(o.status.code(), Some(5), "{}", stderr(&o));
    assert!(stderr(&o).contains("in000004.jpg"), "{}", stderr(&o));
    let (store, run) = open_last_run(&out.join("roadwatch.db"));
    assert_eq!(run.status, roadwatch_io::sink::RunStatus::Complete);
    assert_eq!((run.frames, run.skipped_frames), (5, 1));
    assert_eq!(store.frame_count(run.id).unwrap(), 5);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["skipped_frames"], 1, "{summary}");
}

#[test]
fn frame_size_change_mid_stream_stops_with_a_message_and_keeps_what_was_stored() {
    let Some(jpegs) = shared_data::require(
        "frame_size_change_mid_stream_stops_with_a_message_and_keeps_what_was_stored",
        "cdnet/highway/input",
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("frames");
    copy_frames(&jpegs, &input, 1, 4);
    image::RgbImage::new(64, 48)
        .save(input.join("in000005.png"))
        .unwrap();
    let out = dir.path().join("o");
    let o = run_quiet(&input, &out);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("frames") && e.contains("64x48") && e.contains("320x240"),
        "{e}"
    );
    assert_eq!(
        e.matches("64x48").count(),
        1,
        "the message is printed once: {e}"
    );
    let (store, run) = open_last_run(&out.join("roadwatch.db"));
    assert_eq!(run.status, roadwatch_io::sink::RunStatus::Incomplete);
    assert_eq!(store.frame_count(run.id).unwrap(), 4);
}

#[test]
fn unsupported_codec_without_ffmpeg_says_how_to_install_it() {
    let dir = tempfile::tempdir().unwrap();
    let clip = dir.path().join("camera.avi");
    std::fs::write(&clip, b"RIFF....AVI ").unwrap();
    let o = roadwatch()
        .args([
            "run",
            "-q",
            clip.to_str().unwrap(),
            "--out",
            dir.path().join("o").to_str().unwrap(),
        ])
        .env("ROADWATCH_FFMPEG", "/nonexistent/ffmpeg")
        .env("ROADWATCH_FFPROBE", "/nonexistent/ffprobe")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("camera.avi") && e.contains("ffmpeg") && e.contains("install"),
        "{e}"
    );
}

#[test]
fn eval_mot_scores_hand_made_files() {
    // Two frames, one truth box each; the prediction finds frame 1 and misses frame 2:
    // TP 1, FN 1, FP 0, IDSW 0 -> MOTA = 1 - 1/2 = 0.5.
    let dir = tempfile::tempdir().unwrap();
    let gt = dir.path().join("gt.txt");
    let pred = dir.path().join("pred.txt");
    std::fs::write(
        &gt,
        "1,1,10,10,20,20,1,-1,-1,-1\n2,1,12,10,20,20,1,-1,-1,-1\n",
    )
    .unwrap();
    std::fs::write(&pred, "1,7,10,10,20,20,1,-1,-1,-1\n").unwrap();
    let o = run(&[
        "eval",
        "mot",
        gt.to_str().unwrap(),
        pred.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let m: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(m["mota"], 0.5, "{m}");
    assert_eq!(m["misses"], 1, "{m}");
    assert_eq!(m["id_switches"], 0, "{m}");
}

#[test]
fn eval_counts_scores_a_run_folder_against_truth() {
    // Truth: two crossings in lane 0 down; the run counted one of them (frame 12 vs 10: within
    // the tolerance of 5) and one in lane 1 that never happened.
    let dir = tempfile::tempdir().unwrap();
    let truth = dir.path().join("truth.json");
    std::fs::write(
        &truth,
        r#"{"lines": {"main": [0, 100, 320, 100]}, "crossings": [
            {"line": "main", "frame": 10, "lane": 0, "direction": "down"},
            {"line": "main", "frame": 50, "lane": 0, "direction": "down"}]}"#,
    )
    .unwrap();
    let run_dir = dir.path().join("run");
    std::fs::create_dir(&run_dir).unwrap();
    std::fs::write(
        run_dir.join("crossings.json"),
        r#"[{"track_id": 3, "line": "main", "lane": 0, "direction": "down", "frame": 12, "pts_seconds": 0.4},
            {"track_id": 4, "line": "main", "lane": 1, "direction": "down", "frame": 70, "pts_seconds": 2.3}]"#,
    )
    .unwrap();
    let o = run(&[
        "eval",
        "counts",
        truth.to_str().unwrap(),
        run_dir.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let overall = &r["overall"];
    assert_eq!(
        (overall["true_count"].as_u64(), overall["counted"].as_u64()),
        (Some(2), Some(2)),
        "{r}"
    );
    assert_eq!(overall["matched"], 1, "{r}");
    assert_eq!(overall["precision"], 0.5, "{r}");
    assert_eq!(overall["recall"], 0.5, "{r}");
}

#[test]
fn eval_cdnet_scores_written_masks_like_a_fresh_run() {
    // Masks written by `run --masks` on highway score the same F-measure and shadow score as `eval
    // cdnet` running the detector itself (same frames, same defaults).
    let Some(seq) = highway("eval_cdnet_scores_written_masks_like_a_fresh_run") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = run(&[
        "run",
        "-q",
        seq.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--masks",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let f = |args: &[&str]| -> serde_json::Value {
        let o = run(args);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let masks = out.join("masks");
    let scored = f(&[
        "eval",
        "cdnet",
        "--json",
        seq.to_str().unwrap(),
        "--masks",
        masks.to_str().unwrap(),
    ]);
    let fresh = f(&["eval", "cdnet", "--json", seq.to_str().unwrap()]);
    let (fs, ff) = (
        scored["overall"]["f_measure"].as_f64().unwrap(),
        fresh["overall"]["f_measure"].as_f64().unwrap(),
    );
    // The issue's accuracy target on highway, held by the defaults.
    assert!(fs >= 0.95, "F {fs}");
    assert!((fs - ff).abs() < 1e-9, "masks {fs} vs fresh {ff}");
    // The shadow score is the same from both, and no object is mostly hard shadow.
    assert_eq!(scored["overall_shadow"], fresh["overall_shadow"]);
    let sh = &fresh["overall_shadow"];
    assert!(sh["objects"].as_u64().unwrap() > 1000, "{sh}");
    assert_eq!(sh["shadow_objects"].as_u64(), Some(0), "{sh}");
}

/// `eval cdnet` detects as `run` does, the bootstrap replay included: on a synthetic scene whose
/// every frame is scored, from the first, the masks `run --masks` writes for the frames the
/// replay held score exactly as `eval cdnet`'s own detection of them.
#[test]
fn eval_cdnet_scores_the_frames_of_the_bootstrap_like_run() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("scene");
    let o = run(&[
        "synth",
        seq.to_str().unwrap(),
        "--seed",
        "7",
        "--frames",
        "200",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let score = |extra: &[&str]| -> serde_json::Value {
        let o = run(&[&["eval", "cdnet", "--json", seq.to_str().unwrap()], extra].concat());
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let fresh = score(&[]);
    let out = dir.path().join("o");
    let o = run(&[
        "run",
        "-q",
        seq.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--masks",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let scored = score(&["--masks", out.join("masks").to_str().unwrap()]);
    // Every frame's pixels, the 45 held ones among them (seed 7's first vehicles cross the line
    // in frames 37 and 40), in both.
    let m = &fresh["overall"];
    assert!(m["f_measure"].as_f64().unwrap() > 0.5, "{m}");
    assert_eq!(fresh["overall"], scored["overall"]);
    assert_eq!(fresh["overall_shadow"], scored["overall_shadow"]);
}

#[test]
fn a_closed_stdout_ends_quietly() {
    // `roadwatch config | head -0`: the reader is gone before the first write.
    for args in [&["config"][..], &["eval", "mot", "--help"][..]] {
        let mut child = roadwatch()
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("roadwatch starts");
        drop(child.stdout.take());
        let o = child.wait_with_output().unwrap();
        let err = stderr(&o);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(o.status.code(), Some(0), "{args:?}: {err}");
    }
}

/// `--threads` is bounded (issue 13): a typo such as 10000 used to start 10,000 threads and stall
/// the machine; 0 and 10000 are refused before anything runs, exit 2, naming the option.
#[test]
fn threads_outside_their_bound_are_refused_naming_the_option() {
    for n in ["0", "10000", "many"] {
        for cmd in [
            &["run", "missing-input"][..],
            &["eval", "cdnet", "missing-seq"][..],
        ] {
            let o = roadwatch()
                .args(cmd)
                .args(["--threads", n])
                .output()
                .expect("roadwatch runs");
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{cmd:?} --threads {n}: {err}");
            assert!(err.contains("--threads"), "{err}");
        }
    }
    let o = run(&["run", "--threads", "10000", "x"]);
    assert!(stderr(&o).contains("1..=256"), "{}", stderr(&o));
}

/// Options whose values would be scored or drawn silently wrong are refused (issue 13, point 8
/// and 9): `eval mot --iou nan` / `0` / `1.5` and `report --interval 0` / `-5` / `inf` exit 2
/// naming the option, before any file is read.
#[test]
fn nonsensical_iou_and_interval_are_refused_naming_the_option() {
    for v in ["nan", "0", "1.5", "x"] {
        let o = run(&["eval", "mot", "gt.txt", "pred.txt", "--iou", v]);
        assert_eq!(o.status.code(), Some(2), "--iou {v}: {}", stderr(&o));
        assert!(stderr(&o).contains("--iou"), "{}", stderr(&o));
    }
    for v in ["0", "-5", "inf", "nan"] {
        let o = run(&["report", "missing.db", &format!("--interval={v}")]);
        assert_eq!(o.status.code(), Some(2), "--interval {v}: {}", stderr(&o));
        assert!(stderr(&o).contains("--interval"), "{}", stderr(&o));
    }
}

/// A stream shorter than the bootstrap (the default replay holds its first 45 frames, then
/// detects them again against their median): its frames are detected when it ends, and their
/// objects, tracks and crossings are stored and exported like those of any other frame.
#[test]
fn a_stream_shorter_than_the_bootstrap_stores_and_exports_its_crossings_and_tracks() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene");
    let o = run(&[
        "synth",
        scene.to_str().unwrap(),
        "--seed",
        "7",
        "--frames",
        "200",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // The first 44 frames of seed 7's scene, whose first vehicles cross the line in frames 37
    // and 40, and the truth of those frames.
    const FRAMES: u64 = 44;
    let input = dir.path().join("short");
    std::fs::create_dir_all(&input).unwrap();
    for i in 1..=FRAMES {
        let name = format!("in{i:06}.png");
        std::fs::copy(scene.join("input").join(&name), input.join(&name)).unwrap();
    }
    let mut truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(scene.join("crossings.json")).unwrap())
            .unwrap();
    let crossings = truth["crossings"].as_array_mut().unwrap();
    crossings.retain(|c| c["frame"].as_u64().unwrap() < FRAMES);
    assert_eq!(crossings.len(), 2, "{crossings:?}");
    let truth_file = dir.path().join("truth.json");
    std::fs::write(&truth_file, truth.to_string()).unwrap();
    let out = dir.path().join("out");
    let o = roadwatch()
        .args(["run", "-q"])
        .arg(&input)
        .arg("-c")
        .arg(scene.join("roadwatch.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .expect("roadwatch runs");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // The exports: every true crossing counted, each in its own frame; objects from the frames
    // of the hold.
    let o = run(&[
        "eval",
        "counts",
        truth_file.to_str().unwrap(),
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let overall = &r["overall"];
    assert_eq!(overall["true_count"], 2, "{r}");
    assert_eq!(overall["counted"], overall["true_count"], "{r}");
    assert_eq!(overall["matched"], overall["true_count"], "{r}");
    let csv = std::fs::read_to_string(out.join("crossings.csv")).unwrap();
    let frames: Vec<u64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(frames.iter().all(|&f| f < FRAMES), "{csv}");
    let tracks = std::fs::read_to_string(out.join("tracks.csv")).unwrap();
    let object_frames: std::collections::BTreeSet<u64> = tracks
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(
        object_frames.len() > 20 && object_frames.iter().all(|&f| f < FRAMES),
        "{tracks}"
    );
    // The store: the same crossings, every frame, the tracks.
    let (store, run) = open_last_run(&out.join("roadwatch.db"));
    assert_eq!(run.status, roadwatch_io::sink::RunStatus::Complete);
    let stored: Vec<u64> = store
        .crossings(run.id)
        .unwrap()
        .iter()
        .map(|c| c.frame)
        .collect();
    assert_eq!(stored, frames);
    assert_eq!(store.frame_count(run.id).unwrap(), FRAMES);
    assert!(store.tracks(run.id).unwrap().iter().any(|t| t.confirmed));
}
