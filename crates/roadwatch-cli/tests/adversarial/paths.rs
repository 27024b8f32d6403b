//! Paths that are not UTF-8 are accepted (input, --out, --db, -c); unusable paths are errors
//! with their exit code.

use crate::harness::{db_state, run, scene};
use std::ffi::{OsStr, OsString};
use std::os::unix::ffi::OsStrExt;
use std::path::Path;

/// A name with a byte that is not UTF-8.
fn latin1(stem: &str) -> OsString {
    let mut b = stem.as_bytes().to_vec();
    b.extend_from_slice(b"-caf\xe9");
    OsStr::from_bytes(&b).to_owned()
}

#[test]
fn non_utf8_input_out_db_and_config_are_accepted() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join(latin1("frames"));
    std::fs::create_dir(&input).unwrap();
    for i in 1..=8 {
        let name = format!("in{i:06}.png");
        std::fs::copy(scene().join("input").join(&name), input.join(&name)).unwrap();
    }
    let out_dir = dir.path().join(latin1("out"));
    let db = dir.path().join(latin1("store"));
    let cfg = dir.path().join(latin1("config"));
    std::fs::write(&cfg, "[ga]\npopulation = 20\n").unwrap();
    let out = run(
        &[
            "run".as_ref(),
            input.as_os_str(),
            "-o".as_ref(),
            out_dir.as_os_str(),
            "--db".as_ref(),
            db.as_os_str(),
            "-c".as_ref(),
            cfg.as_os_str(),
            "-q".as_ref(),
        ],
        60,
    );
    out.expect(0, "8 processed");
    assert_eq!(db_state(&db), ("complete".to_string(), 8, 8));
    assert!(out_dir.join("tracks.csv").is_file());
    let c = rusqlite::Connection::open(&db).unwrap();
    let stored: String = c
        .query_row("SELECT input FROM runs", [], |r| r.get(0))
        .unwrap();
    assert!(stored.ends_with("frames-caf\u{fffd}"), "{stored}");
}

#[test]
fn missing_input_exits_3_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    run(
        &[
            "run".as_ref(),
            "/nonexistent/frames".as_ref(),
            "-o".as_ref(),
            out_dir.as_os_str(),
            "-q".as_ref(),
        ],
        30,
    )
    .expect(3, "/nonexistent/frames");
}

#[test]
fn output_folder_that_is_a_file_exits_4_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    std::fs::write(&out_dir, b"").unwrap();
    let input = scene().join("input");
    run(
        &[
            "run".as_ref(),
            input.as_os_str(),
            "-o".as_ref(),
            out_dir.as_os_str(),
            "-q".as_ref(),
        ],
        30,
    )
    .expect(4, &out_dir.display().to_string());
}

#[test]
fn report_beside_a_missing_database_exits_3() {
    let out = run(
        &[
            "report".as_ref(),
            Path::new("/nonexistent/x.db").as_os_str(),
        ],
        30,
    );
    out.expect(3, "/nonexistent/x.db");
}
