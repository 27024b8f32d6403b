//! Many workers, one PostgreSQL store: four `roadwatch worker --queue` processes take eight
//! recorded videos from the job queue, one is SIGKILLed mid-job, and every video still ends with
//! exactly one complete run whose rows equal a single `roadwatch run` into SQLite of the same
//! video. Also `worker --cameras FILE --camera ID`. The server is the test's own
//! (`roadwatch_testkit::pg_server`): skipped without PostgreSQL, failed under `CI=true`.
#![cfg(feature = "postgres")]

use roadwatch_io::sink::RunStatus;
use roadwatch_io::store::SqliteReader;
use roadwatch_io::store::postgres::PgReader;
use roadwatch_testkit::pg_server;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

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

/// A recorded video of a synthetic scene: `DIR/sN.mp4` (ffmpeg, H.264) or, without ffmpeg, its
/// frame folder; and its config.
fn video(dir: &Path, seed: u32, frames: u32) -> (String, PathBuf) {
    let scene = dir.join(format!("s{seed}"));
    ok(roadwatch().arg("synth").arg(&scene).args([
        "--seed",
        &seed.to_string(),
        "--frames",
        &frames.to_string(),
    ]));
    let mp4 = dir.join(format!("s{seed}.mp4"));
    let encoded = Command::new("ffmpeg")
        .args([
            "-hide_banner",
            "-loglevel",
            "error",
            "-framerate",
            "30",
            "-i",
        ])
        .arg(scene.join("input/in%06d.png"))
        .args(["-c:v", "libx264", "-pix_fmt", "yuv420p", "-g", "30"])
        .arg(&mp4)
        .stdin(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    let input = if encoded { mp4 } else { scene.join("input") };
    (
        input.to_string_lossy().into_owned(),
        scene.join("roadwatch.toml"),
    )
}

/// The measure tables and their row order, compared between the stores.
const MEASURE_TABLES: [(&str, &str); 4] = [
    ("vehicles", "track_id"),
    ("spot_speeds", "track_id, line, time_s"),
    ("intervals", "line, lane NULLS FIRST, direction, start_s"),
    ("peak_hours", "line, direction, day"),
];

/// The measure rows of run `id` of an SQLite store, as `PgReader::rows` writes them.
fn sqlite_measure_rows(reader: &SqliteReader, id: i64) -> Vec<String> {
    let mut out = Vec::new();
    for (table, order) in MEASURE_TABLES {
        let mut stmt = reader
            .connection()
            .prepare(&format!(
                "SELECT * FROM {table} WHERE run_id = ?1 ORDER BY {order}"
            ))
            .unwrap();
        let n = stmt.column_count();
        let rows = stmt
            .query_map([id], |r| {
                let cells = (1..n)
                    .map(|i| r.get_ref(i).map(|v| format!("{v:?}")))
                    .collect::<rusqlite::Result<Vec<String>>>()?;
                Ok(format!("{table}: {}", cells.join(",")))
            })
            .unwrap();
        out.extend(rows.map(Result::unwrap));
    }
    out
}

/// The rows of the only run of a single-worker SQLite run of `input`.
fn single_run_rows(dir: &Path, i: usize, input: &str, config: &Path) -> Vec<String> {
    let db = dir.join(format!("single{i}.db"));
    ok(roadwatch()
        .args(["run", input, "-q", "--config"])
        .arg(config)
        .arg("--out")
        .arg(dir.join(format!("single{i}")))
        .arg("--db")
        .arg(&db));
    let reader = SqliteReader::open(&db).unwrap();
    let runs = reader.runs().unwrap();
    assert_eq!(runs.len(), 1);
    assert_eq!(runs[0].status, RunStatus::Complete);
    let mut rows = reader.run_rows(runs[0].id).unwrap();
    rows.extend(sqlite_measure_rows(&reader, runs[0].id));
    rows
}

#[test]
fn four_workers_one_killed_every_video_has_one_complete_run_equal_to_sqlite() {
    let Some(server) = pg_server::require("four_workers_one_killed") else {
        return;
    };
    let url = server.create_db("queue");
    let dir = tempfile::tempdir().unwrap();
    let videos: Vec<(String, PathBuf)> = (1..=8).map(|s| video(dir.path(), s, 360)).collect();
    for (input, config) in &videos {
        ok(roadwatch()
            .args(["queue", "add", "--db", &url, "--config"])
            .arg(config)
            .arg(input));
    }
    let mut workers: Vec<std::process::Child> = (0..4)
        .map(|w| {
            roadwatch()
                .args(["worker", "--queue", "--until-done", "--db", &url])
                .args(["--lease", "2", "--poll", "0.2", "--threads", "1"])
                .args(["--worker-id", &format!("w{w}")])
                .arg("--out")
                .arg(dir.path().join("out"))
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    // Kill the worker of the first job seen with at least one committed batch and not finished.
    let mut admin = PgReader::open(&url).unwrap();
    let deadline = Instant::now() + Duration::from_secs(300);
    let (victim, killed_job) = loop {
        assert!(Instant::now() < deadline, "no job was seen mid-run");
        let row = admin
            .client()
            .query_opt(
                "SELECT j.worker, j.id FROM jobs j JOIN runs r ON r.id = j.run_id
                 WHERE j.status = 'running' AND r.status = 'incomplete' AND r.frames >= 100
                 ORDER BY j.id LIMIT 1",
                &[],
            )
            .unwrap();
        if let Some(row) = row {
            let worker: String = row.get(0);
            break (worker[1..].parse::<usize>().unwrap(), row.get::<_, i64>(1));
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    workers[victim].kill().unwrap();
    workers[victim].wait().unwrap();
    // The others take the killed job over once its lease expires, then exit (--until-done).
    for (w, child) in workers.iter_mut().enumerate() {
        if w == victim {
            continue;
        }
        let status = loop {
            if let Some(status) = child.try_wait().unwrap() {
                break status;
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                panic!("worker w{w} did not finish: the queue was not drained");
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        assert!(status.success(), "worker w{w}: {status}");
    }

    let jobs: Vec<(i64, String, String, i32)> = admin
        .client()
        .query(
            "SELECT id, input, status, attempts FROM jobs ORDER BY id",
            &[],
        )
        .unwrap()
        .iter()
        .map(|r| (r.get(0), r.get(1), r.get(2), r.get(3)))
        .collect();
    assert_eq!(jobs.len(), 8);
    for (id, input, status, attempts) in &jobs {
        assert_eq!(status, "done", "job {id} ({input})");
        let expected = if *id == killed_job { 2 } else { 1 };
        assert_eq!(*attempts, expected, "job {id}");
    }
    let runs = admin.runs().unwrap();
    for (i, (input, config)) in videos.iter().enumerate() {
        let abs = std::fs::canonicalize(input)
            .unwrap()
            .to_string_lossy()
            .into_owned();
        let of: Vec<_> = runs.iter().filter(|r| r.input == abs).collect();
        let complete: Vec<_> = of
            .iter()
            .filter(|r| r.status == RunStatus::Complete)
            .collect();
        assert_eq!(complete.len(), 1, "{abs}: {of:?}");
        let partial: Vec<_> = of
            .iter()
            .filter(|r| r.status != RunStatus::Complete)
            .collect();
        if jobs[i].0 == killed_job {
            assert_eq!(partial.len(), 1, "{abs}");
            let error = partial[0].error.as_deref().unwrap_or_default();
            assert!(error.starts_with("superseded"), "{error}");
        } else {
            assert!(partial.is_empty(), "{abs}: {partial:?}");
        }
        let mut rows = admin.run_rows(complete[0].id).unwrap();
        for (table, order) in MEASURE_TABLES {
            rows.extend(admin.rows(table, order, complete[0].id).unwrap());
        }
        assert!(rows.iter().any(|r| r.starts_with("intervals:")), "{abs}");
        assert!(rows.iter().any(|r| r.starts_with("crossings:")), "{abs}");
        assert_eq!(rows, single_run_rows(dir.path(), i, input, config), "{abs}");
    }
}

#[test]
fn a_camera_of_the_cameras_file_runs_with_its_lines() {
    let dir = tempfile::tempdir().unwrap();
    let (input, config) = video(dir.path(), 3, 60);
    let cameras = dir.path().join("cameras.toml");
    std::fs::write(
        &cameras,
        format!(
            "[[cameras]]\nid = \"north\"\ninput = {input:?}\nconfig = {:?}\n\
             lines = [{{ name = \"gate\", start = [0.0, 120.0], end = [320.0, 120.0] }}]\n\
             [[cameras]]\nid = \"south\"\ninput = {input:?}\n",
            config.to_string_lossy()
        ),
    )
    .unwrap();
    let db = dir.path().join("cams.db");
    ok(roadwatch()
        .args(["worker", "--cameras"])
        .arg(&cameras)
        .args(["--camera", "north", "--db"])
        .arg(&db)
        .arg("--out")
        .arg(dir.path().join("out")));
    let reader = SqliteReader::open(&db).unwrap();
    let runs = reader.runs().unwrap();
    assert_eq!(runs.len(), 1);
    assert_eq!(runs[0].input, input);
    let lines = reader.lines(runs[0].id).unwrap();
    assert_eq!(
        lines.iter().map(|l| l.name.as_str()).collect::<Vec<_>>(),
        ["gate"]
    );
    assert!(dir.path().join("out/north/crossings.csv").is_file());
    // An unknown camera: a usage error naming the file and the ids it has.
    let out = roadwatch()
        .args(["worker", "--cameras"])
        .arg(&cameras)
        .args(["--camera", "west"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cameras.toml") && err.contains("north, south"),
        "{err}"
    );
}
