//! CSV/JSON/MOT exports of the hand-made run, a cut run, and a fan-out next to the SQLite store.

mod sink_fixture;

use roadwatch::records::Crossing;
use roadwatch_io::sink::export::{ExportSummary, LineCount, TrackRecord};
use roadwatch_io::sink::{
    CsvJsonSink, ExportConfig, FrameView, MultiSink, RunStatus, Sink, SinkError, SqliteWriter,
};
use sink_fixture::*;
use std::path::Path;

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(str::to_string)
        .collect()
}

#[test]
fn export_files_have_the_expected_rows() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out/nested");
    let mut sink = CsvJsonSink::create(&out).unwrap();
    write_run(&mut sink, "cam1.mp4", RunStatus::Complete).unwrap();

    let tracks = lines(&out.join("tracks.csv"));
    assert_eq!(tracks[0], "frame,pts,track_id,x,y,w,h,cx,cy,area");
    assert_eq!(tracks.len(), 1 + 8);
    // Frame 250 is at 10 s; object 1 of it: track 2, box (150, 40, 20, 10), centroid (159.5, 44.5).
    assert_eq!(tracks[1], "250,10,1,5,90,20,10,14.5,94.5,150");
    assert_eq!(tracks[2], "250,10,2,150,40,20,10,159.5,44.5,151");
    assert_eq!(tracks[8], "3250,130,7,300,230,20,10,309.5,234.5,152");

    let mot = lines(&out.join("tracks_mot.txt"));
    assert_eq!(mot.len(), 8);
    assert_eq!(mot[0], "251,1,5,90,20,10,1,-1,-1,-1");
    assert_eq!(mot[5], "3251,5,40,190,20,10,1,-1,-1,-1");

    let cross = lines(&out.join("crossings.csv"));
    assert_eq!(cross[0], "frame,pts,track_id,line,lane,direction");
    assert_eq!(cross.len(), 1 + 6);
    assert_eq!(cross[3], "1250,59.99,3,north,1,up");
    assert_eq!(cross[6], "3250,130,5,\"south, exit\",0,in");

    let skipped = lines(&out.join("skipped.csv"));
    assert_eq!(
        skipped,
        ["frame,reason", "3000,\"corrupt NAL unit, frame dropped\""]
    );

    let counts = lines(&out.join("counts.csv"));
    let mut expected = vec!["interval_start_s,line,lane,direction,count".to_string()];
    expected.extend(PER_MINUTE.iter().map(|(s, l, lane, d, n)| {
        let l = if l.contains(',') {
            format!("\"{l}\"")
        } else {
            l.to_string()
        };
        format!("{s},{l},{lane},{d},{n}")
    }));
    assert_eq!(counts, expected);

    let json: Vec<Crossing> =
        serde_json::from_str(&std::fs::read_to_string(out.join("crossings.json")).unwrap())
            .unwrap();
    assert_eq!(json, crossings());

    let tracks_json: Vec<TrackRecord> =
        serde_json::from_str(&std::fs::read_to_string(out.join("tracks.json")).unwrap()).unwrap();
    let ids: Vec<(u64, bool)> = tracks_json
        .iter()
        .map(|t| (t.summary.id, t.open_at_end))
        .collect();
    assert_eq!(
        ids,
        [
            (1, false),
            (2, false),
            (3, false),
            (4, false),
            (5, true),
            (6, true),
            (7, true)
        ]
    );
    assert_eq!(tracks_json[4].summary, remaining_tracks()[0]);

    let summary: ExportSummary =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary.status, RunStatus::Complete);
    assert_eq!(summary.input, "cam1.mp4");
    assert_eq!((summary.frames, summary.skipped_frames), (5, 1));
    assert_eq!(summary.objects, 8);
    assert_eq!((summary.tracks, summary.confirmed_tracks), (7, 5));
    assert_eq!(summary.crossings, 6);
    assert_eq!(summary.interval_s, 60.0);
    assert_eq!(summary.error, None);
    // Every lane and direction of the configured lines, zeros included.
    let lc = |line: &str, lane, direction: &str, count| LineCount {
        line: line.into(),
        lane,
        direction: direction.into(),
        count,
    };
    assert_eq!(
        summary.counts,
        [
            lc("north", 0, "down", 3),
            lc("north", 0, "up", 0),
            lc("north", 1, "down", 0),
            lc("north", 1, "up", 2),
            lc("south, exit", 0, "in", 1),
            lc("south, exit", 0, "out \"x\"", 0),
        ]
    );
}

#[test]
fn counts_interval_is_configurable() {
    let dir = tempfile::tempdir().unwrap();
    let config = ExportConfig {
        interval_s: 30.0,
        ..ExportConfig::default()
    };
    let mut sink = CsvJsonSink::create_with_config(dir.path(), config).unwrap();
    write_run(&mut sink, "x", RunStatus::Incomplete).unwrap();
    assert_eq!(
        lines(&dir.path().join("counts.csv")),
        [
            "interval_start_s,line,lane,direction,count",
            "0,north,0,down,1",
            "30,north,0,down,1",
            "30,north,1,up,1",
            "60,north,0,down,1",
            "120,north,1,up,1",
            "120,\"south, exit\",0,in,1",
        ]
    );
    let summary: ExportSummary =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary.status, RunStatus::Incomplete);
    assert_eq!(summary.error.as_deref(), Some("decoder gave up"));
}

#[test]
fn a_cut_run_keeps_its_flushed_rows() {
    let dir = tempfile::tempdir().unwrap();
    let config = ExportConfig {
        flush_frames: 2,
        ..ExportConfig::default()
    };
    let mut sink = CsvJsonSink::create_with_config(dir.path(), config).unwrap();
    sink.begin(&run_info("cut")).unwrap();
    let reports = reports();
    sink.frame(&FrameView::of(&reports[0])).unwrap();
    // Not flushed yet: only the header is on disk.
    assert_eq!(lines(&dir.path().join("tracks.csv")).len(), 1);
    sink.frame(&FrameView::of(&reports[1])).unwrap();
    // Flushed after the second frame, with the sink still open (as if the process died now).
    assert_eq!(lines(&dir.path().join("tracks.csv")).len(), 1 + 4);
    assert_eq!(lines(&dir.path().join("tracks_mot.txt")).len(), 4);
    assert_eq!(lines(&dir.path().join("crossings.csv")).len(), 1 + 3);
    assert!(!dir.path().join("summary.json").exists());
    sink.frame(&FrameView::of(&reports[2])).unwrap();
    drop(sink);
    // Dropping without finish still flushes the buffers.
    assert_eq!(lines(&dir.path().join("tracks.csv")).len(), 1 + 5);
}

#[test]
fn fan_out_to_store_and_files_agrees() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("rw.db");
    let out = dir.path().join("export");
    let mut multi = MultiSink::new();
    multi.push(Box::new(SqliteWriter::create(&db).unwrap()));
    multi.push(Box::new(CsvJsonSink::create(&out).unwrap()));
    write_run(&mut multi, "both", RunStatus::Complete).unwrap();
    drop(multi);
    let store = roadwatch_io::store::SqliteReader::open(&db).unwrap();
    let run = &store.runs().unwrap()[0];
    let from_db: Vec<String> = store
        .counts_per_interval(run.id, 60.0)
        .unwrap()
        .into_iter()
        .map(|c| {
            let l = if c.line.contains(',') {
                format!("\"{}\"", c.line)
            } else {
                c.line
            };
            format!(
                "{},{l},{},{},{}",
                c.interval_start_s, c.lane, c.direction, c.count
            )
        })
        .collect();
    assert_eq!(lines(&out.join("counts.csv"))[1..], from_db[..]);
    let json: Vec<Crossing> =
        serde_json::from_str(&std::fs::read_to_string(out.join("crossings.json")).unwrap())
            .unwrap();
    assert_eq!(json, store.crossings(run.id).unwrap());
}

#[test]
fn unwritable_folders_give_errors_naming_the_path() {
    let proc_dir = Path::new("/proc/roadwatch-out");
    let err = CsvJsonSink::create(proc_dir).unwrap_err();
    assert!(matches!(err, SinkError::Io { .. }), "{err:?}");
    assert!(err.to_string().contains("/proc/roadwatch-out"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("plain.txt");
    std::fs::write(&file, "x").unwrap();
    let under = file.join("out");
    let err = CsvJsonSink::create(&under).unwrap_err();
    assert!(
        err.to_string().contains(&under.display().to_string()),
        "{err}"
    );
}

#[test]
fn calls_out_of_order_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    let mut sink = CsvJsonSink::create(dir.path()).unwrap();
    assert!(matches!(
        sink.frame(&FrameView::of(&reports()[0])),
        Err(SinkError::Usage { .. })
    ));
    assert!(matches!(
        sink.finish(&run_end(RunStatus::Complete)),
        Err(SinkError::Usage { .. })
    ));
    sink.begin(&run_info("a")).unwrap();
    assert!(matches!(
        sink.begin(&run_info("b")),
        Err(SinkError::Usage { .. })
    ));
}

#[test]
fn a_track_reported_twice_is_listed_once_with_its_last_report() {
    let dir = tempfile::tempdir().unwrap();
    let mut sink = CsvJsonSink::create(dir.path()).unwrap();
    sink.begin(&run_info("twice")).unwrap();
    let reports = reports();
    for r in &reports {
        sink.frame(&FrameView::of(r)).unwrap();
    }
    // Track 1 ended during the run; report it again, changed, among those open at the end.
    let first = reports
        .iter()
        .flat_map(|r| r.ended_tracks.iter())
        .find(|t| t.id == 1)
        .expect("the fixture ends track 1 during the run")
        .clone();
    let mut again = first.clone();
    again.last_frame += 100;
    let mut end = run_end(RunStatus::Complete);
    end.remaining_tracks.push(again.clone());
    sink.finish(&end).unwrap();
    let tracks_json: Vec<TrackRecord> =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("tracks.json")).unwrap())
            .unwrap();
    let ones: Vec<&TrackRecord> = tracks_json.iter().filter(|t| t.summary.id == 1).collect();
    assert_eq!(ones.len(), 1);
    assert_eq!(ones[0].summary, again);
    assert!(ones[0].open_at_end);
    let ids: Vec<u64> = tracks_json.iter().map(|t| t.summary.id).collect();
    assert_eq!(ids, [1, 2, 3, 4, 5, 6, 7]);
}

#[test]
fn a_second_sink_on_a_folder_is_refused_naming_the_run_that_holds_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut first = CsvJsonSink::create(dir.path()).unwrap();
    first.begin(&run_info("cam1.mp4")).unwrap();
    let err = CsvJsonSink::create(dir.path()).unwrap_err();
    assert!(matches!(err, SinkError::InUse { .. }), "{err:?}");
    let message = err.to_string();
    assert!(
        message.contains(&dir.path().display().to_string()),
        "{message}"
    );
    assert!(
        message.contains(&format!("pid {}, run of cam1.mp4", std::process::id())),
        "{message}"
    );
    // The refused sink wrote nothing: the first run's files are whole and its own.
    first.frame(&FrameView::of(&reports()[0])).unwrap();
    first.finish(&run_end(RunStatus::Complete)).unwrap();
    assert_eq!(lines(&dir.path().join("tracks.csv")).len(), 1 + 2);
    // Dropping the sink releases the folder.
    drop(first);
    let mut again = CsvJsonSink::create(dir.path()).unwrap();
    write_run(&mut again, "cam2.mp4", RunStatus::Complete).unwrap();
}

#[test]
fn end_files_are_replaced_whole_or_not_at_all() {
    let dir = tempfile::tempdir().unwrap();
    let mut sink = CsvJsonSink::create(dir.path()).unwrap();
    write_run(&mut sink, "cam1.mp4", RunStatus::Complete).unwrap();
    let summary = dir.path().join("summary.json");
    let before = std::fs::read(&summary).unwrap();
    // The next run cannot write its summary (its temporary file's name is taken by a folder):
    // the previous summary stays as it was, and no temporary file is left.
    let tmp = dir.path().join(".summary.json.tmp");
    std::fs::create_dir(&tmp).unwrap();
    let err = write_run(&mut sink, "cam2.mp4", RunStatus::Complete).unwrap_err();
    assert!(err.to_string().contains(".summary.json.tmp"), "{err}");
    assert_eq!(std::fs::read(&summary).unwrap(), before);
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp") && n != ".summary.json.tmp")
        .collect();
    assert_eq!(names, Vec::<String>::new());
    // The other end files of the second run were replaced whole.
    let tracks: Vec<TrackRecord> =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("tracks.json")).unwrap())
            .unwrap();
    assert_eq!(tracks.len(), 7);
}

#[test]
fn a_store_that_finishes_after_a_failed_output_records_the_failure() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let db = dir.path().join("run.db");
    let mut multi = MultiSink::new();
    multi.push(Box::new(CsvJsonSink::create(&out).unwrap()));
    multi.push(Box::new(SqliteWriter::create(&db).unwrap()));
    std::fs::create_dir(out.join(".counts.csv.tmp")).unwrap();
    let err = write_run(&mut multi, "cam1.mp4", RunStatus::Complete).unwrap_err();
    assert!(err.to_string().contains(".counts.csv.tmp"), "{err}");
    drop(multi);
    let store = roadwatch_io::store::SqliteReader::open(&db).unwrap();
    let run = &store.runs().unwrap()[0];
    assert_eq!(run.status, RunStatus::Incomplete);
    let recorded = run.error.clone().unwrap_or_default();
    assert!(recorded.contains(".counts.csv.tmp"), "{recorded:?}");
    // Everything else was stored.
    assert_eq!(store.frame_count(run.id).unwrap(), 5);
    assert_eq!(run.frames, 5);
    assert_eq!(run.skipped_frames, 1);
}
