//! `write_report` on hand-made data: every file is written, PNGs are valid images of the expected
//! size, the HTML holds the table numbers and the embedded pictures, paths are drawn in their
//! direction's colour.
#![cfg(feature = "report")]

use base64::Engine as _;
use roadwatch::count::CountingLine;
use roadwatch::frame::RgbFrame;
use roadwatch::records::Crossing;
use roadwatch_io::report::{ReportData, UNCOUNTED_COLOUR, series_colour, write_report};

fn crossing(track_id: u64, line: &str, lane: u32, direction: &str, pts: f64) -> Crossing {
    Crossing {
        track_id,
        line: line.into(),
        lane,
        direction: direction.into(),
        frame: (pts * 25.0) as u64,
        pts_seconds: pts,
    }
}

fn data() -> ReportData {
    let mut bg = RgbFrame::new(320, 240);
    bg.as_raw_mut().fill(100);
    let mut d = ReportData::new("Highway <test>", 320, 240);
    d.background = Some(bg);
    d.lines = vec![
        CountingLine {
            name: "north".into(),
            start: [0.0, 120.0],
            end: [320.0, 120.0],
            lanes: vec![0.5],
            directions: ["down".into(), "up".into()],
        },
        CountingLine {
            name: "exit".into(),
            start: [160.0, 0.0],
            end: [160.0, 60.0],
            lanes: vec![],
            directions: ["west".into(), "east".into()],
        },
    ];
    // north: down lane 0 x2, down lane 1 x1, up lane 1 x2; exit: east x1. Over 5 minutes.
    d.crossings = vec![
        crossing(1, "north", 0, "down", 10.0),
        crossing(2, "north", 0, "down", 70.0),
        crossing(3, "north", 1, "down", 75.0),
        crossing(4, "north", 1, "up", 130.0),
        crossing(5, "north", 1, "up", 290.0),
        crossing(6, "exit", 0, "east", 200.0),
    ];
    d.track_paths = vec![
        (1, vec![(50.0, 100.0), (50.0, 140.0)]),
        (4, vec![(250.0, 140.0), (250.0, 100.0)]),
        (9, vec![(20.0, 200.0), (120.0, 200.0)]),
    ];
    d.duration_s = 300.0;
    d
}

#[test]
fn report_writes_all_files_with_tables_and_embedded_images() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("report");
    let files = write_report(&data(), &out).expect("report written");
    for p in [
        &files.html,
        &files.counts_png,
        &files.counts_svg,
        &files.trajectories_png,
    ] {
        assert!(p.starts_with(&out) && p.is_file(), "{}", p.display());
    }
    let counts = image::open(&files.counts_png).expect("valid png").to_rgb8();
    assert_eq!(counts.dimensions(), (900, 450));
    assert!(
        counts.pixels().any(|p| p.0 == series_colour(0)),
        "series drawn"
    );
    let traj = image::open(&files.trajectories_png)
        .expect("valid png")
        .to_rgb8();
    assert_eq!(traj.dimensions(), (640, 480));
    // Scale 2; background 100 dimmed to 55 %. Track 1 goes down (series 0), track 4 up (series 1),
    // track 9 crossed nothing.
    assert_eq!(traj.get_pixel(600, 400).0, [55, 55, 55]);
    assert_eq!(traj.get_pixel(100, 220).0, series_colour(0));
    assert_eq!(traj.get_pixel(500, 260).0, series_colour(1));
    assert_eq!(traj.get_pixel(150, 400).0, UNCOUNTED_COLOUR);

    let svg = std::fs::read_to_string(&files.counts_svg).expect("svg");
    assert!(svg.contains("<svg"));
    let html = std::fs::read_to_string(&files.html).expect("html");
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("<h1>Highway &lt;test&gt;</h1>"));
    assert!(html.contains("id=\"total\"><b>6</b>"), "total");
    assert!(html.contains("id=\"tracks\">3<"), "tracks");
    // Totals per line and direction.
    for (line, dir, n) in [
        ("north", "down", 3),
        ("north", "up", 2),
        ("exit", "west", 0),
        ("exit", "east", 1),
    ] {
        let row = format!("{line}</td><td>{dir}</td><td class=\"n\">{n}</td>");
        assert!(html.contains(&row), "missing {row}");
    }
    // Per lane of "north": lane 0: 2 down, 0 up; lane 1: 1 down, 2 up; totals 3, 2, 5.
    assert!(html.contains(
        "<tr><td>0</td><td class=\"n\">2</td><td class=\"n\">0</td><td class=\"n\">2</td></tr>"
    ));
    assert!(html.contains(
        "<tr><td>1</td><td class=\"n\">1</td><td class=\"n\">2</td><td class=\"n\">3</td></tr>"
    ));
    assert!(html.contains(
        "<td>All lanes</td><td class=\"n\">3</td><td class=\"n\">2</td><td class=\"n\">5</td>"
    ));
    // Per minute: north down 1, 2, 0, 0, 0.
    assert!(html.contains("<tr><td>60</td><td class=\"n\">2</td><td class=\"n\">0</td><td class=\"n\">0</td><td class=\"n\">0</td></tr>"));
    // Inline SVG and the trajectories PNG as a data URI, byte for byte.
    assert!(html.contains("<svg"));
    let traj_bytes = std::fs::read(&files.trajectories_png).expect("png");
    let uri = format!(
        "src=\"data:image/png;base64,{}\"",
        base64::engine::general_purpose::STANDARD.encode(&traj_bytes)
    );
    assert!(html.contains(&uri), "trajectories not embedded");
    assert!(
        !html.contains("src=\"trajectories.png\""),
        "must be self-contained"
    );
}

#[test]
fn report_without_background_or_crossings_still_writes() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut d = ReportData::new("empty", 160, 120);
    d.duration_s = 12.0;
    d.interval_s = 5.0;
    let files = write_report(&d, dir.path()).expect("report written");
    let traj = image::open(&files.trajectories_png)
        .expect("valid png")
        .to_rgb8();
    assert_eq!(traj.dimensions(), (640, 480));
    let html = std::fs::read_to_string(&files.html).expect("html");
    assert!(html.contains("id=\"total\"><b>0</b>"));
}

#[test]
fn report_rejects_bad_data() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut d = ReportData::new("bad", 160, 120);
    d.interval_s = -1.0;
    assert!(write_report(&d, dir.path()).is_err());
    let mut d = ReportData::new("bad", 160, 120);
    d.background = Some(RgbFrame::new(10, 10));
    assert!(write_report(&d, dir.path()).is_err());
}
