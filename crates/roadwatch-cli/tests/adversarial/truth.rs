//! Bad truth and prediction files, bad databases and CDnet folders: exit 3 naming the file, each
//! cause said once, no Debug dump; reports and evaluations of a run say when it is incomplete.

use crate::harness::{Outcome, finished_run, run, scene};
use std::path::Path;

/// `eval counts TRUTH RUN` with truth text `text`.
fn eval_counts(text: &[u8], run_dir: &Path) -> Outcome {
    let dir = tempfile::tempdir().unwrap();
    let truth = dir.path().join("truth.json");
    std::fs::write(&truth, text).unwrap();
    run(
        &[
            "eval".as_ref(),
            "counts".as_ref(),
            truth.as_os_str(),
            run_dir.as_os_str(),
        ],
        30,
    )
}

#[test]
fn counts_truth_that_is_not_an_object_is_refused() {
    for text in ["[]", "[{\"line\": \"a\"}, []]", "3", "\"crossings\""] {
        eval_counts(text.as_bytes(), finished_run()).expect(3, "truth.json");
    }
}

#[test]
fn counts_truth_with_a_misspelled_or_missing_key_is_refused() {
    let run_dir = finished_run();
    eval_counts(br#"{"lines": {}, "crosings": []}"#, run_dir).expect(3, "unknown field `crosings`");
    eval_counts(br#"{"lines": {}}"#, run_dir).expect(3, "missing field `crossings`");
    eval_counts(
        br#"{"crossings": [{"line": "a", "frame": 3, "lane": 0, "direction": "up", "frmae": 1}]}"#,
        run_dir,
    )
    .expect(3, "frmae");
    eval_counts(b"{\"crossings\": [", run_dir).expect(3, "truth.json");
    eval_counts(b"\xff\xfe", run_dir).expect(3, "not UTF-8");
}

#[test]
fn counts_truth_without_crossings_is_a_truth() {
    let out = eval_counts(br#"{"crossings": []}"#, finished_run());
    out.expect(0, "TOTAL");
    assert!(!out.stderr.contains("warning"), "{out:#?}");
}

#[test]
fn endless_truth_is_refused_by_size() {
    let out = run(&["eval", "counts", "/dev/zero", "x"], 30);
    out.expect(3, "/dev/zero is larger than 64 MiB");
    let out = run(&["eval", "mot", "/dev/zero", "/dev/zero"], 30);
    out.expect(3, "/dev/zero is larger than 64 MiB");
}

#[test]
fn mot_file_with_a_bad_line_names_the_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let gt = dir.path().join("gt.txt");
    std::fs::write(&gt, "1,1,0,0,10,10,1,-1,-1,-1\n2,1,0,0,NaN,10,1\n").unwrap();
    run(
        &[
            "eval".as_ref(),
            "mot".as_ref(),
            gt.as_os_str(),
            gt.as_os_str(),
        ],
        30,
    )
    .expect(3, "line 2");
}

#[test]
fn a_file_that_is_not_a_database_is_named_with_its_cause_once() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("notdb.db");
    std::fs::write(&db, vec![b'x'; 4096]).unwrap();
    let truth = scene().join("crossings.json");
    for args in [
        vec!["report".as_ref(), db.as_os_str()],
        vec![
            "eval".as_ref(),
            "counts".as_ref(),
            truth.as_os_str(),
            db.as_os_str(),
        ],
    ] {
        let out = run(&args, 30);
        out.expect(3, "notdb.db");
        assert_eq!(
            out.stderr.matches("file is not a database").count(),
            1,
            "{out:#?}"
        );
    }
}

#[test]
fn a_database_without_a_run_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("empty.db");
    std::fs::copy(finished_run().join("roadwatch.db"), &db).unwrap();
    rusqlite::Connection::open(&db)
        .unwrap()
        .execute_batch("DELETE FROM crossings; DELETE FROM lines; DELETE FROM frames; DELETE FROM objects; DELETE FROM matches; DELETE FROM tracks; DELETE FROM skipped_frames; DELETE FROM runs;")
        .unwrap();
    let truth = scene().join("crossings.json");
    run(&["report".as_ref(), db.as_os_str()], 30).expect(3, "holds no run");
    run(
        &[
            "eval".as_ref(),
            "counts".as_ref(),
            truth.as_os_str(),
            db.as_os_str(),
        ],
        30,
    )
    .expect(3, "holds no run");
}

#[test]
fn report_lists_its_files_without_a_debug_dump() {
    let dir = tempfile::tempdir().unwrap();
    let db = finished_run().join("roadwatch.db");
    let out_dir = dir.path().join("report");
    let out = run(
        &[
            "report".as_ref(),
            db.as_os_str(),
            "-o".as_ref(),
            out_dir.as_os_str(),
        ],
        60,
    );
    out.expect(0, "report.html");
    assert!(
        !out.stdout.contains('{') && !out.stdout.contains("ReportFiles"),
        "{out:#?}"
    );
    assert!(!out.stderr.contains("incomplete"), "{out:#?}");
    assert!(out_dir.join("report.html").is_file());
}

/// A CDnet-like folder of 3 frames with the temporal ROI `troi` and an ROI of value `roi`.
fn cdnet_folder(troi: &str, roi: u8) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for sub in ["input", "groundtruth"] {
        std::fs::create_dir(dir.path().join(sub)).unwrap();
    }
    for i in 1..=3 {
        image::RgbImage::from_pixel(16, 12, image::Rgb([90, 90, 90]))
            .save(dir.path().join(format!("input/in{i:06}.jpg")))
            .unwrap();
        image::GrayImage::from_pixel(16, 12, image::Luma([0]))
            .save(dir.path().join(format!("groundtruth/gt{i:06}.png")))
            .unwrap();
    }
    image::GrayImage::from_pixel(16, 12, image::Luma([roi]))
        .save(dir.path().join("ROI.bmp"))
        .unwrap();
    std::fs::write(dir.path().join("temporalROI.txt"), troi).unwrap();
    dir
}

#[test]
fn cdnet_with_nothing_to_score_is_refused() {
    for (troi, roi, needle) in [
        ("7 9", 255, "holds no frame"),
        ("3 1", 255, "holds no frame"),
        ("1 3", 0, "all black"),
    ] {
        let seq = cdnet_folder(troi, roi);
        run(
            &["eval".as_ref(), "cdnet".as_ref(), seq.path().as_os_str()],
            60,
        )
        .expect(3, needle);
    }
    let seq = cdnet_folder("1 3", 255);
    run(
        &["eval".as_ref(), "cdnet".as_ref(), seq.path().as_os_str()],
        60,
    )
    .expect(0, "Recall");
}
