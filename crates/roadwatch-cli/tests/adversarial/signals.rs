//! SIGTERM, SIGHUP and SIGINT end a run like Ctrl-C: exports written, the run stored and marked
//! incomplete, exit 130; reports and evaluations of that run then say it is incomplete.

use crate::harness::{bin, db_state, long_scene as scene, wait};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A GA slow enough (90,000 chromosomes a pair) that the 200-frame scene is still running when
/// the signal comes (over a minute on 2 busy cores; a frame takes a fraction of a second).
const SLOW: &str = "[ga]\npopulation = 300\ngenerations = 299\nstall_generations = 0\n";

/// Starts a run, waits until its run row is stored, sends `signal` with `kill`, and returns the
/// outcome and the output folder.
fn signalled(signal: &str, dir: &Path) -> (crate::harness::Outcome, std::path::PathBuf) {
    let out_dir = dir.join("out");
    let cfg = dir.join("slow.toml");
    std::fs::write(&cfg, SLOW).unwrap();
    let child = bin()
        .arg("run")
        .arg(scene().join("input"))
        .arg("-c")
        .arg(&cfg)
        .arg("-o")
        .arg(&out_dir)
        .args(["-q", "--threads", "1"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let db = out_dir.join("roadwatch.db");
    let deadline = Instant::now() + Duration::from_secs(60);
    // The run row is written at the start, with the handler installed before it.
    while !run_row_exists(&db) {
        assert!(Instant::now() < deadline, "no run row after 60 s");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(3000));
    let status = std::process::Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    (wait(child, 60), out_dir)
}

fn run_row_exists(db: &Path) -> bool {
    db.exists()
        && rusqlite::Connection::open(db)
            .and_then(|c| c.query_row("SELECT COUNT(*) FROM runs", [], |r| r.get::<_, i64>(0)))
            .is_ok_and(|n| n > 0)
}

/// The state every signalled run must leave.
fn check_interrupted(signal: &str) {
    let dir = tempfile::tempdir().unwrap();
    let (out, out_dir) = signalled(signal, dir.path());
    out.expect(130, "(interrupted)");
    let (status, frames, stored) = db_state(&out_dir.join("roadwatch.db"));
    assert_eq!(status, "incomplete", "SIG{signal}");
    assert!(frames > 0 && frames < 200, "SIG{signal}: {frames} frames");
    assert_eq!(
        frames, stored,
        "SIG{signal}: runs.frames and the stored frames"
    );
    for f in ["tracks.csv", "crossings.json", "counts.csv", "summary.json"] {
        assert!(out_dir.join(f).is_file(), "SIG{signal}: no {f}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["status"], "incomplete", "SIG{signal}");
}

#[test]
fn sigterm_ends_a_run_like_ctrl_c() {
    check_interrupted("TERM");
}

#[test]
fn sighup_ends_a_run_like_ctrl_c() {
    check_interrupted("HUP");
}

#[test]
fn sigint_ends_a_run_like_ctrl_c() {
    check_interrupted("INT");
}

#[test]
fn reports_and_evals_of_an_interrupted_run_say_so() {
    let dir = tempfile::tempdir().unwrap();
    let (out, out_dir) = signalled("TERM", dir.path());
    assert_eq!(out.code, Some(130), "{out:#?}");
    let db = out_dir.join("roadwatch.db");
    let truth = scene().join("crossings.json");
    let r = crate::harness::run(&["report".as_ref(), db.as_os_str()], 60);
    r.expect(0, "incomplete");
    assert!(
        r.stderr.contains("warning") && r.stderr.contains("incomplete"),
        "{r:#?}"
    );
    for run_arg in [db.as_os_str(), out_dir.as_os_str()] {
        let e = crate::harness::run(
            &[
                "eval".as_ref(),
                "counts".as_ref(),
                truth.as_os_str(),
                run_arg,
                "--json".as_ref(),
            ],
            30,
        );
        e.expect(0, "warning: ");
        assert!(e.stderr.contains("incomplete"), "{e:#?}");
        let json: serde_json::Value = serde_json::from_str(&e.stdout).unwrap();
        assert_eq!(json["run_status"], "incomplete", "{e:#?}");
    }
    let mot = out_dir.join("tracks_mot.txt");
    let gt = scene().join("gt/gt.txt");
    let m = crate::harness::run(
        &[
            "eval".as_ref(),
            "mot".as_ref(),
            gt.as_os_str(),
            mot.as_os_str(),
            "--json".as_ref(),
        ],
        30,
    );
    m.expect(0, "incomplete");
    let json: serde_json::Value = serde_json::from_str(&m.stdout).unwrap();
    assert_eq!(json["run_status"], "incomplete", "{m:#?}");
}

/// A live source that stalls (a named pipe nobody writes to any more) must not delay a stop: the
/// run ends within a second of SIGTERM with every frame it was given stored.
#[test]
fn sigterm_ends_a_run_whose_live_source_stalled() {
    use std::io::Write;
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("live.y4m");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    let out_dir = dir.path().join("out");
    let child = bin()
        .arg("run")
        .arg(&fifo)
        .arg("-o")
        .arg(&out_dir)
        .arg("-q")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Opening blocks until the run opens its end.
    let mut writer = std::fs::OpenOptions::new().write(true).open(&fifo).unwrap();
    writer
        .write_all(b"YUV4MPEG2 W64 H48 F30:1 C420jpeg\n")
        .unwrap();
    let frame = vec![128u8; 64 * 48 * 3 / 2];
    for _ in 0..40 {
        writer.write_all(b"FRAME\n").unwrap();
        writer.write_all(&frame).unwrap();
    }
    writer.flush().unwrap();
    let db = out_dir.join("roadwatch.db");
    let deadline = Instant::now() + Duration::from_secs(30);
    while !run_row_exists(&db) {
        assert!(Instant::now() < deadline, "no run row after 30 s");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(1500));
    let status = std::process::Command::new("kill")
        .args(["-TERM".to_string(), child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let t0 = Instant::now();
    let out = wait(child, 20);
    drop(writer);
    out.expect(130, "(interrupted)");
    assert!(t0.elapsed() < Duration::from_secs(5), "{:?}", t0.elapsed());
    assert_eq!(
        db_state(&db),
        ("incomplete".to_string(), 40, 40),
        "{out:#?}"
    );
    assert!(out_dir.join("summary.json").is_file());
}
