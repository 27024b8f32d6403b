//! `roadwatch report postgres://...`: the report of a run stored in PostgreSQL is the report of
//! the same run stored in SQLite (the run is copied into a temporary SQLite store of the same
//! schema first). A real server (`roadwatch_testkit::pg_server`); without PostgreSQL the test
//! skips, under `CI=true` it fails.
#![cfg(feature = "postgres")]

use roadwatch_testkit::pg_server;
use std::path::Path;
use std::process::Command;

fn roadwatch() -> Command {
    Command::new(env!("CARGO_BIN_EXE_roadwatch"))
}

fn ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The report's files, by name, with their bytes.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect();
    out.sort();
    out
}

#[test]
fn the_report_of_a_postgresql_run_is_the_report_of_the_same_run_in_sqlite() {
    let Some(server) = pg_server::require("report_postgres") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene");
    ok(roadwatch()
        .arg("synth")
        .arg(&scene)
        .args(["--seed", "3", "--frames", "240"]));
    let url = server.create_db("report");
    let run = |db: &str, out: &str| {
        ok(roadwatch()
            .arg("run")
            .arg(scene.join("input"))
            .arg("-c")
            .arg(scene.join("roadwatch.toml"))
            .arg("--db")
            .arg(db)
            .arg("-o")
            .arg(tmp.path().join(out))
            .arg("-q"));
    };
    let sqlite = tmp.path().join("rw.db");
    run(&sqlite.to_string_lossy(), "a");
    run(&url, "b");

    let report = |db: &str, out: &str| {
        ok(roadwatch()
            .arg("report")
            .arg(db)
            .arg("--out")
            .arg(tmp.path().join(out)))
    };
    let said = report(&url, "pg");
    assert!(said.contains("report written to"), "{said}");
    report(&sqlite.to_string_lossy(), "sqlite");
    let (pg, lite) = (
        files(&tmp.path().join("pg")),
        files(&tmp.path().join("sqlite")),
    );
    assert!(pg.iter().any(|(n, _)| n.ends_with(".html")), "{pg:?}");
    let names = |f: &[(String, Vec<u8>)]| f.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&pg), names(&lite));
    for ((name, a), (_, b)) in pg.iter().zip(&lite) {
        assert!(
            a == b,
            "{name} differs between the PostgreSQL and the SQLite report"
        );
    }

    // A run the database does not hold: an input error naming it.
    let out = roadwatch()
        .arg("report")
        .arg(&url)
        .args(["--run", "99", "--out"])
        .arg(tmp.path().join("none"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("no run 99"), "{err}");
}
