//! Writes synthetic frames into a SQLite store forever, for the crash test
//! (`tests/sink_crash.rs`), which SIGKILLs it after a few batches.
//!
//! Usage: `store_writer DB BATCH_FRAMES SLEEP_MS`. After every committed batch it prints
//! `committed <frames>` on stdout; halfway through every batch (transaction open, frames written
//! but not committed) it prints `half <frames>` and sleeps `SLEEP_MS` milliseconds, so a kill then
//! lands inside an open transaction.

use roadwatch::count::CountingLine;
use roadwatch::frame::FrameMeta;
use roadwatch::object::BBox;
use roadwatch::records::{Crossing, FrameReport, MatchRecord, ObjectRecord, Transform};
use roadwatch_io::sink::{FrameView, RunInfo, Sink, SqliteConfig, SqliteWriter};
use std::io::Write;
use std::process::ExitCode;

fn report(index: u64) -> FrameReport {
    let objects = (0..3u32)
        .map(|i| ObjectRecord {
            index: i,
            track_id: index / 10 * 3 + u64::from(i) + 1,
            bbox: BBox {
                x: 10 * i,
                y: (index % 200) as u32,
                width: 12,
                height: 9,
            },
            centroid: (10.0 * i as f32 + 6.0, (index % 200) as f32 + 4.5),
            area_px: 100,
            mean_rgb: [100.0, 110.0, 120.0],
        })
        .collect();
    let matches = (0..3u32)
        .map(|i| MatchRecord {
            object_index: i,
            previous_frame: index.saturating_sub(1),
            previous_index: i,
            track_id: index / 10 * 3 + u64::from(i) + 1,
            dissimilarity: 0.1,
            transform: Transform::IDENTITY,
            displacement: (0.0, 1.0),
        })
        .collect();
    let crossings = if index % 10 == 5 {
        vec![Crossing {
            track_id: index / 10 * 3 + 1,
            line: "main".into(),
            lane: 0,
            direction: "down".into(),
            frame: index,
            pts_seconds: index as f64 / 25.0,
        }]
    } else {
        vec![]
    };
    FrameReport {
        meta: FrameMeta {
            index,
            pts_seconds: index as f64 / 25.0,
        },
        threshold: 30.0,
        objects,
        matches,
        crossings,
        ended_tracks: vec![],
        held: false,
        replayed: Vec::new(),
    }
}

fn run(db: &str, batch_frames: u32, sleep_ms: u64) -> Result<(), Box<dyn std::error::Error>> {
    let mut store = SqliteWriter::create_with_config(
        db,
        SqliteConfig {
            batch_frames,
            ..SqliteConfig::default()
        },
    )?;
    store.begin(&RunInfo {
        input: "synthetic".into(),
        config_json: "{}".into(),
        version: concat!("store_writer ", env!("CARGO_PKG_VERSION")).into(),
        started_at: "2026-01-01T00:00:00Z".into(),
        width: 320,
        height: 240,
        fps: Some(25.0),
        lines: vec![CountingLine {
            name: "main".into(),
            start: [0.0, 120.0],
            end: [320.0, 120.0],
            lanes: vec![],
            directions: roadwatch::count::default_directions(),
        }],
    })?;
    let mut stdout = std::io::stdout();
    for index in 0u64.. {
        store.frame(&FrameView::of(&report(index)))?;
        let done = index + 1;
        let batch = u64::from(batch_frames);
        if done % batch == 0 {
            // The store committed the batch inside `frame`.
            writeln!(stdout, "committed {done}")?;
            stdout.flush()?;
        } else if done % batch == batch / 2 {
            writeln!(stdout, "half {done}")?;
            stdout.flush()?;
            std::thread::sleep(std::time::Duration::from_millis(sleep_ms));
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let (Some(db), Some(batch), Some(sleep)) = (args.get(1), args.get(2), args.get(3)) else {
        eprintln!("usage: store_writer DB BATCH_FRAMES SLEEP_MS");
        return ExitCode::from(2);
    };
    let (Ok(batch), Ok(sleep)) = (batch.parse::<u32>(), sleep.parse::<u64>()) else {
        eprintln!("BATCH_FRAMES and SLEEP_MS must be numbers");
        return ExitCode::from(2);
    };
    match run(db, batch, sleep) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("store_writer: {e}");
            ExitCode::FAILURE
        }
    }
}
