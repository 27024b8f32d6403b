//! `roadwatch run` against stores and folders it must share or refuse: a foreign `--db`, three
//! runs into one `--db` at once, two runs on one `--out`, and a disk that fills up mid-run. Each
//! case asserts the exit code, the message and the state of the database.

use roadwatch_io::store::SqliteReader;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn roadwatch() -> Command {
    Command::new(env!("CARGO_BIN_EXE_roadwatch"))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A synthetic scene of `frames` frames (`roadwatch synth`): its input folder and config.
fn scene(dir: &Path, frames: u32) -> (PathBuf, PathBuf) {
    let scene = dir.join("scene");
    let o = roadwatch()
        .args(["synth", "--seed", "7", "--frames", &frames.to_string()])
        .arg(&scene)
        .output()
        .unwrap();
    assert!(o.status.success(), "synth: {}", stderr(&o));
    (scene.join("input"), scene.join("roadwatch.toml"))
}

/// `roadwatch run -q INPUT -c CONFIG --out OUT [--db DB]`.
fn run_cmd(input: &Path, config: &Path, out: &Path, db: Option<&Path>) -> Command {
    let mut c = roadwatch();
    c.args(["run", "-q"])
        .arg(input)
        .arg("-c")
        .arg(config)
        .arg("--out")
        .arg(out);
    if let Some(db) = db {
        c.arg("--db").arg(db);
    }
    c
}

/// FNV-1a of a file's bytes.
fn hash(path: &Path) -> u64 {
    roadwatch_testkit::fnv1a(&std::fs::read(path).unwrap())
}

fn side(path: &Path, suffix: &str) -> PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(suffix);
    PathBuf::from(p)
}

/// Every row of a run in every table, without the run id and times, in a fixed order.
fn dump(db: &Path, run_id: i64) -> Vec<String> {
    let store = SqliteReader::open(db).unwrap();
    let mut out = store.run_rows(run_id).unwrap();
    let run = store.run(run_id).unwrap().unwrap();
    out.push(format!(
        "runs: {:?},{},{},{:?}",
        run.status, run.frames, run.skipped_frames, run.error
    ));
    out
}

#[test]
fn a_foreign_db_is_refused_with_exit_4_and_left_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    let (input, config) = scene(dir.path(), 30);
    let db = dir.path().join("theirs.db");
    let conn = rusqlite::Connection::open(&db).unwrap();
    conn.execute_batch(
        "CREATE TABLE runs (id INTEGER PRIMARY KEY, who TEXT); \
         INSERT INTO runs (who) VALUES ('them');",
    )
    .unwrap();
    drop(conn);
    let before = hash(&db);
    let o = run_cmd(&input, &config, &dir.path().join("out"), Some(&db))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains(&db.display().to_string()), "{err}");
    assert!(err.contains("not a roadwatch store"), "{err}");
    assert!(err.contains("tables: runs"), "{err}");
    assert_eq!(hash(&db), before, "the foreign file was changed");
    for suffix in ["-wal", "-shm", "-journal"] {
        assert!(!side(&db, suffix).exists(), "{suffix} left behind");
    }
}

/// Runs `input` alone, then three times at once into one new `--db`: every run must exit 0 and
/// hold exactly the rows of the single run.
fn three_writers(dir: &Path, input: &Path, config: Option<&Path>) {
    let cmd = |out: &str, db: &Path| {
        let mut c = roadwatch();
        c.args(["run", "-q"]).arg(input);
        if let Some(config) = config {
            c.arg("-c").arg(config);
        }
        c.arg("--out").arg(dir.join(out)).arg("--db").arg(db);
        c
    };
    let single = dir.join("single.db");
    let o = cmd("solo", &single).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let expected = dump(&single, 1);

    // Three processes, one file that none has created yet.
    let shared = dir.join("shared.db");
    let children: Vec<Child> = (0..3)
        .map(|i| {
            cmd(&format!("out{i}"), &shared)
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for child in children {
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    }
    let store = SqliteReader::open(&shared).unwrap();
    let runs = store.runs().unwrap();
    assert_eq!(runs.len(), 3);
    for run in &runs {
        assert_eq!(dump(&shared, run.id), expected, "run {}", run.id);
    }
    assert_eq!(store.integrity_check().unwrap(), ["ok"]);
}

#[test]
fn three_runs_into_one_db_at_once_all_complete_with_a_single_runs_rows() {
    let dir = tempfile::tempdir().unwrap();
    let (input, config) = scene(dir.path(), 200);
    three_writers(dir.path(), &input, Some(&config));
}

/// The case: three runs of the 1700-frame MP4 into one file (before the fix, two of three
/// died with `database is locked` within seconds).
#[test]
fn three_runs_of_an_mp4_into_one_db_at_once_all_complete() {
    let Some(mp4) = roadwatch_testkit::shared_data::require(
        "three_runs_of_an_mp4_into_one_db_at_once_all_complete",
        "video/highway_baseline.mp4",
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    three_writers(dir.path(), &mp4, None);
}

#[test]
fn a_second_run_on_the_same_out_is_refused_at_once_naming_the_first() {
    let dir = tempfile::tempdir().unwrap();
    let (input, config) = scene(dir.path(), 400);
    let out = dir.path().join("out");
    let mut first = run_cmd(&input, &config, &out, Some(&dir.path().join("first.db")))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // The first run holds the folder once its lock file names its input.
    let lock = out.join(".roadwatch.lock");
    let t0 = Instant::now();
    while !std::fs::read_to_string(&lock).is_ok_and(|s| s.contains("run of")) {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the first run never began"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let second_db = dir.path().join("second.db");
    let o = run_cmd(&input, &config, &out, Some(&second_db))
        .output()
        .unwrap();
    let still_running = first.try_wait().unwrap().is_none();
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains(&out.display().to_string()), "{err}");
    assert!(err.contains(&format!("pid {}", first.id())), "{err}");
    assert!(!second_db.exists(), "the refused run created its database");
    let status = first.wait().unwrap();
    assert_eq!(status.code(), Some(0));
    assert!(
        still_running,
        "the first run ended before the second was tried"
    );
    // The first run's exports are whole and its own.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "complete", "{summary}");
    let rows = std::fs::read_to_string(out.join("tracks.csv"))
        .unwrap()
        .lines()
        .count() as u64;
    assert_eq!(Some(rows - 1), summary["objects"].as_u64());
}

#[test]
fn a_disk_that_fills_up_reports_the_real_cause_and_keeps_the_books() {
    let dir = tempfile::tempdir().unwrap();
    let (input, config) = scene(dir.path(), 200);
    let out = dir.path().join("out");
    // Files may grow to 400 KiB (`ulimit -f`, SIGXFSZ ignored so writes fail with EFBIG): the
    // store's WAL fills up mid-run, as on a full disk.
    let o = Command::new("sh")
        .arg("-c")
        .arg("ulimit -f 400 && trap '' XFSZ && exec \"$@\"")
        .arg("sh")
        .arg(env!("CARGO_BIN_EXE_roadwatch"))
        .args(["run", "-q"])
        .arg(&input)
        .arg("-c")
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(!err.contains("no transaction is active"), "{err}");
    assert!(
        err.contains("disk I/O error") || err.contains("full"),
        "{err}"
    );
    let db = out.join("roadwatch.db");
    let store = SqliteReader::open(&db).unwrap();
    let run = &store.runs().unwrap()[0];
    assert_eq!(run.status.as_str(), "incomplete");
    let recorded = run.error.clone().unwrap_or_default();
    assert!(
        err.contains(recorded.trim()) && !recorded.is_empty(),
        "runs.error {recorded:?} is not the reported error {err}"
    );
    let stored = store.frame_count(run.id).unwrap();
    assert!(stored > 0 && stored < 200, "{stored}");
    assert_eq!(
        run.frames, stored,
        "runs.frames must equal the frames stored"
    );
    // The frames stored are 0..stored, none missing (every index stored or skipped).
    let max: i64 = store
        .connection()
        .query_row(
            "SELECT MAX(frame_index) FROM frames WHERE run_id = ?1",
            [run.id],
            |r| r.get(0),
        )
        .unwrap();
    assert_eq!(max as u64 + 1, stored + run.skipped_frames);
    assert_eq!(store.integrity_check().unwrap(), ["ok"]);
}

#[test]
fn a_mask_that_cannot_be_written_ends_the_run_with_its_error_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let (input, config) = scene(dir.path(), 60);
    let out = dir.path().join("out");
    // The 40th mask's file name is taken by a folder (root ignores permissions, not this).
    std::fs::create_dir_all(out.join("masks/bin000040.png")).unwrap();
    let o = run_cmd(&input, &config, &out, None)
        .arg("--masks")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("bin000040.png"), "{err}");
    let store = SqliteReader::open(out.join("roadwatch.db")).unwrap();
    let run = &store.runs().unwrap()[0];
    assert_eq!(run.status.as_str(), "incomplete");
    let recorded = run.error.clone().unwrap_or_default();
    assert!(
        recorded.contains("bin000040.png"),
        "runs.error is {recorded:?}"
    );
    // Frames 0..=39 reached every output before the run stopped; all are stored and counted.
    assert_eq!(store.frame_count(run.id).unwrap(), 40);
    assert_eq!(run.frames, 40);
}
