//! Running the binary with a timeout, and the shared synthetic scene.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// What one run of the binary gave.
#[derive(Debug)]
pub struct Outcome {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

impl Outcome {
    /// Asserts the exit code and that stderr (or stdout) contains `needle`.
    pub fn expect(&self, code: i32, needle: &str) -> &Self {
        assert_eq!(self.code, Some(code), "exit code; {self:#?}");
        assert!(
            self.stderr.contains(needle) || self.stdout.contains(needle),
            "message lacks {needle:?}; {self:#?}"
        );
        assert!(!self.stderr.contains("panicked"), "panic: {self:#?}");
        self
    }
}

/// The binary under test: this build's, or `ROADWATCH_ADVERSARIAL_BIN` (to run the suite against
/// another build, e.g. the one before a fix).
pub fn bin() -> Command {
    let exe = std::env::var_os("ROADWATCH_ADVERSARIAL_BIN")
        .unwrap_or_else(|| env!("CARGO_BIN_EXE_roadwatch").into());
    let mut c = Command::new(exe);
    c.env("RUST_BACKTRACE", "0");
    c
}

/// Runs `roadwatch ARGS` to its end, killed and failed after `secs` seconds.
pub fn run<S: AsRef<std::ffi::OsStr>>(args: &[S], secs: u64) -> Outcome {
    let child = bin()
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn roadwatch");
    wait(child, secs)
}

/// Waits for `child`, killing it and failing after `secs` seconds.
pub fn wait(mut child: Child, secs: u64) -> Outcome {
    let deadline = Instant::now() + Duration::from_secs(secs);
    loop {
        if child.try_wait().expect("try_wait").is_some() {
            break;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let out = child.wait_with_output().expect("output");
            panic!(
                "roadwatch did not end within {secs} s; stderr: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().expect("output");
    Outcome {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// A synthetic scene of 60 frames (320x240), made once for the whole suite.
pub fn scene() -> &'static Path {
    static SCENE: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &SCENE.get_or_init(|| synth(60)).1
}

/// A synthetic scene of 200 frames with vehicles from frame 40 or so, made once.
pub fn long_scene() -> &'static Path {
    static SCENE: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &SCENE.get_or_init(|| synth(200)).1
}

fn synth(frames: u32) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("scene");
    let frames = frames.to_string();
    let out = run(
        &[
            "synth".as_ref(),
            path.as_os_str(),
            "--frames".as_ref(),
            frames.as_ref(),
        ],
        60,
    );
    assert_eq!(out.code, Some(0), "{out:#?}");
    (dir, path)
}

/// A complete run of the scene (20 frames) into its own folder, made once.
pub fn finished_run() -> &'static Path {
    static RUN: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &RUN.get_or_init(|| {
        let dir = tempfile::tempdir().expect("tempdir");
        let out_dir = dir.path().join("out");
        let input = scene().join("input");
        let out = run(
            &[
                "run".as_ref(),
                input.as_os_str(),
                "-o".as_ref(),
                out_dir.as_os_str(),
                "-q".as_ref(),
                "--max-frames".as_ref(),
                "20".as_ref(),
            ],
            60,
        );
        assert_eq!(out.code, Some(0), "{out:#?}");
        (dir, out_dir)
    })
    .1
}

/// `(status, frames, frames stored)` of the last run in `db`.
pub fn db_state(db: &Path) -> (String, i64, i64) {
    let c = rusqlite::Connection::open(db).expect("open db");
    let (id, status, frames): (i64, String, i64) = c
        .query_row(
            "SELECT id, status, frames FROM runs ORDER BY id DESC LIMIT 1",
            [],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )
        .expect("a run");
    let stored: i64 = c
        .query_row("SELECT COUNT(*) FROM frames WHERE run_id = ?1", [id], |r| {
            r.get(0)
        })
        .expect("frames");
    (status, frames, stored)
}
