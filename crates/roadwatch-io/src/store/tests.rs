//! Unit tests of the store: the views and queries over an in-memory database.

use super::SqliteReader;
use super::schema::ensure_schema;
use rusqlite::{Connection, params};
use std::path::{Path, PathBuf};

fn mem_store() -> SqliteReader {
    let conn = Connection::open_in_memory().unwrap();
    ensure_schema(&conn, Path::new(":memory:"), std::time::Duration::ZERO).unwrap();
    SqliteReader::from_connection(conn, PathBuf::from(":memory:"))
}

fn insert_crossing(store: &SqliteReader, run_id: i64, pts: f64, line: &str, dir: &str) {
    store
        .connection()
        .execute(
            "INSERT INTO runs (id, input, config_json, version, started_at, status, width, height)
             VALUES (?1, 'x', '{}', 'v', 't', 'incomplete', 1, 1) ON CONFLICT DO NOTHING",
            [run_id],
        )
        .unwrap();
    store
        .connection()
        .execute(
            "INSERT INTO crossings (run_id, track_id, line, lane, direction, frame_index, pts)
             VALUES (?1, 1, ?2, 0, ?3, 0, ?4)",
            params![run_id, line, dir, pts],
        )
        .unwrap();
}

#[test]
fn per_minute_view_floors_pts_including_negative() {
    let store = mem_store();
    for pts in [0.0, 59.9, 60.0, 61.0, 119.99, 120.0, -0.5] {
        insert_crossing(&store, 1, pts, "a", "up");
    }
    let mut stmt = store
        .connection()
        .prepare("SELECT interval_start_s, count FROM counts_per_minute ORDER BY 1")
        .unwrap();
    let rows: Vec<(f64, u64)> = stmt
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(rows, [(-60.0, 1), (0.0, 2), (60.0, 3), (120.0, 1)]);
    let per_min = store.counts_per_interval(1, 60.0).unwrap();
    let got: Vec<(f64, u64)> = per_min
        .iter()
        .map(|c| (c.interval_start_s, c.count))
        .collect();
    assert_eq!(got, rows);
    let per_half = store.counts_per_interval(1, 30.0).unwrap();
    let got: Vec<(f64, u64)> = per_half
        .iter()
        .map(|c| (c.interval_start_s, c.count))
        .collect();
    assert_eq!(
        got,
        [
            (-30.0, 1),
            (0.0, 1),
            (30.0, 1),
            (60.0, 2),
            (90.0, 1),
            (120.0, 1)
        ]
    );
    assert!(store.counts_per_interval(1, 0.0).is_err());
    assert!(store.counts_per_interval(1, f64::NAN).is_err());
}

#[test]
fn documented_example_queries_run() {
    let store = mem_store();
    insert_crossing(&store, 1, 3.0, "a", "up");
    let queries = [
        "SELECT id, input, status, frames, skipped_frames FROM runs ORDER BY id DESC LIMIT 1",
        "SELECT line, direction, interval_start_s, SUM(count) AS vehicles
         FROM counts_per_minute WHERE run_id = 1
         GROUP BY line, direction, interval_start_s ORDER BY interval_start_s, line, direction",
        "SELECT line, lane, direction,
                (CAST(pts / 900 AS INTEGER) - (CAST(pts / 900 AS INTEGER) > pts / 900)) * 900 AS start_s,
                COUNT(*) AS vehicles
         FROM crossings WHERE run_id = 1 GROUP BY line, lane, direction, start_s",
        "SELECT id, path_length_px / MAX(last_frame - first_frame, 1) AS px_per_frame
         FROM tracks WHERE run_id = 1 AND confirmed ORDER BY id",
        "SELECT track_id, AVG(disp_x / (frame_index - previous_frame)) AS vx,
                AVG(disp_y / (frame_index - previous_frame)) AS vy
         FROM matches WHERE run_id = 1 GROUP BY track_id",
        "SELECT frame_index, cx, cy FROM objects WHERE run_id = 1 AND track_id = 5 ORDER BY frame_index",
        "SELECT c.direction, COUNT(*) FROM crossings c
         JOIN tracks t ON t.run_id = c.run_id AND t.id = c.track_id
         WHERE c.run_id = 1 AND t.size_class = 'large' GROUP BY c.direction",
        "SELECT frame_index, pts, object_count, threshold FROM frames
         WHERE run_id = 1 ORDER BY object_count DESC LIMIT 10",
    ];
    for q in queries {
        let mut stmt = store
            .connection()
            .prepare(q)
            .unwrap_or_else(|e| panic!("{q}: {e}"));
        let _ = stmt.query_map([], |_| Ok(())).unwrap().count();
    }
    let row: (String, i64) = store
        .connection()
        .query_row(
            "SELECT line, SUM(count) FROM counts_per_minute WHERE run_id = 1 GROUP BY line",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .unwrap();
    assert_eq!(row, ("a".to_string(), 1));
}
