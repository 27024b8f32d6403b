//! Closed standard streams: `roadwatch run ... 2>&1 | head -0` must not panic (exit 101). A lost
//! message is lost; the exit code stays the one `exit.rs` documents, and the results are stored.

use crate::harness::{bin, db_state, scene, wait};
use std::path::Path;
use std::process::Stdio;

/// Runs `roadwatch ARGS` with stdout and stderr pipes whose reading ends are closed at once.
fn run_with_closed_pipes(args: &[&std::ffi::OsStr]) -> Option<i32> {
    let mut child = bin()
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn roadwatch");
    drop(child.stdout.take());
    drop(child.stderr.take());
    wait(child, 60).code
}

#[test]
fn closed_stdout_and_stderr_do_not_panic_a_run() {
    let dir = tempfile::tempdir().unwrap();
    // An error: the message goes to the closed stderr; the exit code is the input error's.
    let missing = dir.path().join("missing.mp4");
    let out = dir.path().join("out0");
    let code = run_with_closed_pipes(&[
        "run".as_ref(),
        missing.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(code, Some(3), "a missing input with closed pipes");

    // A run with a warning (one corrupt frame, skipped) and a summary, both to closed pipes.
    let input = dir.path().join("input");
    std::fs::create_dir(&input).unwrap();
    let mut names: Vec<_> = std::fs::read_dir(scene().join("input"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    names.sort();
    for (i, src) in names.iter().take(30).enumerate() {
        let dst = input.join(src.file_name().unwrap());
        if i == 10 {
            std::fs::write(&dst, b"not an image").unwrap();
        } else {
            std::fs::copy(src, &dst).unwrap();
        }
    }
    let out = dir.path().join("out1");
    let code = run_with_closed_pipes(&[
        "run".as_ref(),
        input.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
    ]);
    assert_eq!(
        code,
        Some(5),
        "a run with a skipped frame exits 5, stdout and stderr closed"
    );
    assert!(Path::new(&out.join("summary.json")).is_file());
    let (status, frames, stored) = db_state(&out.join("roadwatch.db"));
    assert_eq!((status.as_str(), frames, stored), ("complete", 29, 29));
}
