//! `write_report` with traffic measures: a calibrated run gets the five measure charts (PNG of
//! the expected size with bars drawn, SVG inline in the page) and an origin-destination table
//! read from a store's `od_movements`; a run without calibration or zones gets the sentences
//! saying why instead, and no speed or length chart.
#![cfg(feature = "report")]

use roadwatch_io::report::{
    CalibrationKind, MEASURE_CHART_HEIGHT_PX, MEASURE_CHART_WIDTH_PX, MeasureChart, MeasuresData,
    ReportData, write_report,
};
use roadwatch_io::store::{SCHEMA_SQL, SpotSpeedRow, SqliteReader, StoredInterval, VehicleRow};

/// Whether a pixel is the bars' blue fill.
fn bar(p: &image::Rgb<u8>) -> bool {
    p.0[2] > p.0[0].saturating_add(100) && p.0[1] > p.0[0].saturating_add(50)
}

fn measures(calibration: CalibrationKind) -> MeasuresData {
    let calibrated = calibration == CalibrationKind::Points;
    let mut m = MeasuresData::empty(calibration);
    m.class_names = vec!["short".into(), "medium".into(), "long".into()];
    for k in 0..12u64 {
        let speed = calibrated.then_some(70.0 + 2.5 * k as f64);
        let length = calibrated.then_some(if k % 4 == 0 { 12.0 } else { 4.5 });
        m.vehicles.push(VehicleRow {
            track_id: k,
            first_pts: k as f64 * 5.0,
            last_pts: k as f64 * 5.0 + 2.0,
            class: length.map(|l| if l > 6.55 { "medium" } else { "short" }.to_string()),
            length_m: length,
            mean_speed_kmh: speed,
        });
        m.spots.push(SpotSpeedRow {
            track_id: k,
            line: "main".into(),
            lane: (k % 2) as u32,
            direction: "down".into(),
            time_s: k as f64 * 5.0 + 1.0,
            speed_kmh: speed,
        });
    }
    for start in [0.0, 30.0] {
        for lane in [Some(0), Some(1), None] {
            m.intervals.push(StoredInterval {
                line: "main".into(),
                lane,
                direction: "down".into(),
                start_s: start,
                interval_s: 30.0,
                volume: if lane.is_none() { 6 } else { 3 },
                mean_speed_kmh: calibrated.then_some(80.0 + start / 10.0),
                v85_kmh: calibrated.then_some(88.0 + start / 10.0),
                occupancy_pct: (calibrated && lane.is_some()).then_some(4.0 + start / 10.0),
            });
        }
    }
    m
}

fn data(m: MeasuresData) -> ReportData {
    let mut d = ReportData::new("measures", 320, 240);
    d.duration_s = 60.0;
    d.measures = Some(m);
    d
}

/// A store holding (if `with_od`) an `od_movements` table of exactly the schema the zones write.
fn od_store(dir: &std::path::Path, with_od: bool) -> SqliteReader {
    let path = dir.join("od.db");
    let conn = rusqlite::Connection::open(&path).expect("db");
    conn.execute_batch(SCHEMA_SQL).expect("schema");
    conn.execute_batch(&format!(
        "PRAGMA application_id = {}; PRAGMA user_version = {};
         CREATE TABLE od_movements (run_id INTEGER NOT NULL, start_s REAL NOT NULL,
             end_s REAL NOT NULL, origin TEXT NOT NULL, destination TEXT NOT NULL,
             class TEXT, count INTEGER NOT NULL);
         INSERT INTO od_movements VALUES (1, 0, 30, 'north', 'east', 'short', 7);
         INSERT INTO od_movements VALUES (1, 30, 60, 'north', 'east', 'short', 2);
         INSERT INTO od_movements VALUES (1, 0, 30, 'south', 'west', 'long', 4);
         INSERT INTO od_movements VALUES (2, 0, 30, 'south', 'east', 'short', 99);",
        roadwatch_io::store::APPLICATION_ID,
        roadwatch_io::store::SCHEMA_VERSION
    ))
    .expect("od table");
    if !with_od {
        conn.execute_batch("DROP TABLE od_movements").expect("drop");
    }
    drop(conn);
    SqliteReader::open(&path).expect("reader")
}

#[test]
fn calibrated_run_gets_every_measure_chart_and_the_od_table() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut m = measures(CalibrationKind::Points);
    m.od = od_store(dir.path(), true).od_movements(1).expect("read od");
    let out = dir.path().join("report");
    let files = write_report(&data(m), &out).expect("report");
    assert_eq!(files.measure_charts.len(), 2 * MeasureChart::ALL.len());
    for chart in MeasureChart::ALL {
        let png = out.join(format!("{}.png", chart.file_stem()));
        let img = image::open(&png).expect("valid png").to_rgb8();
        assert_eq!(
            img.dimensions(),
            (MEASURE_CHART_WIDTH_PX, MEASURE_CHART_HEIGHT_PX)
        );
        if chart != MeasureChart::SpeedOverTime && chart != MeasureChart::Occupancy {
            assert!(
                img.pixels().filter(|p| bar(p)).count() > 500,
                "{}: no bars",
                chart.file_stem()
            );
        }
        assert!(out.join(format!("{}.svg", chart.file_stem())).is_file());
    }
    let html = std::fs::read_to_string(&files.html).expect("html");
    for chart in MeasureChart::ALL {
        assert!(
            html.contains(&format!("<figure id=\"{}\">\n<svg", chart.file_stem())),
            "{} not inline",
            chart.file_stem()
        );
        assert!(!html.contains(&format!("id=\"no-{}\"", chart.file_stem())));
    }
    // 12 speeds 70..97.5 km/h: median 83.75.
    assert!(
        html.contains("12 values: median 83.8 km/h"),
        "speed figures"
    );
    // OD of run 1 only: north->east 9, south->west 4.
    assert!(html.contains("<table id=\"od\">"));
    assert!(html.contains(">9</td>") && html.contains(">4</td>"));
    assert!(!html.contains(">99<"), "another run's movements");
    assert!(html.contains("per class: long 4, short 9"));
    assert!(!html.contains("No zones configured"));
}

#[test]
fn uncalibrated_run_says_why_instead_of_speed_and_length_charts() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("report");
    let files = write_report(&data(measures(CalibrationKind::None)), &out).expect("report");
    let html = std::fs::read_to_string(&files.html).expect("html");
    for chart in [
        MeasureChart::SpeedHistogram,
        MeasureChart::SpeedOverTime,
        MeasureChart::ClassShares,
        MeasureChart::Occupancy,
    ] {
        assert!(!out.join(format!("{}.png", chart.file_stem())).exists());
        let sentence = format!(
            "id=\"no-{}\">The run has no <code>[calibration]</code>",
            chart.file_stem()
        );
        assert!(html.contains(&sentence), "{sentence}");
    }
    // Headways need no calibration.
    assert!(out.join("headways.png").is_file());
    assert!(html.contains("<figure id=\"headways\">"));
    assert!(html.contains("id=\"no-od\">No zones configured"));
}

#[test]
fn store_without_od_table_reads_as_no_zones() {
    let dir = tempfile::tempdir().expect("temp dir");
    let store = od_store(dir.path(), false);
    assert!(!store.has_table("od_movements").expect("query"));
    assert_eq!(store.od_movements(1).expect("read"), None);
}
