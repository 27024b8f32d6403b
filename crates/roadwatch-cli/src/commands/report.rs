//! `roadwatch report DB`: charts, trajectory map and an HTML page from a stored run.

use crate::args::ReportArgs;
use crate::exit::{Exit, WithExit};
#[cfg(feature = "report")]
use crate::run_state::RunState;
#[cfg(feature = "report")]
use anyhow::Context;
use anyhow::Result;
#[cfg(feature = "report")]
use roadwatch_io::report::{CalibrationKind, MeasuresData, ReportData, write_report};
#[cfg(feature = "report")]
use roadwatch_io::store::SqliteReader;
#[cfg(feature = "report")]
use std::collections::BTreeMap;

/// `roadwatch report` in a build without the `report` feature: a usage error saying so.
#[cfg(not(feature = "report"))]
pub fn command(_args: &ReportArgs) -> Result<Exit> {
    Err(anyhow::anyhow!(
        "this roadwatch was built without report support; rebuild with --features report"
    ))
    .exit(Exit::Usage)
}

#[cfg(feature = "report")]
pub fn command(args: &ReportArgs) -> Result<Exit> {
    let store = SqliteReader::open(&args.db).exit(Exit::Input)?;
    let runs = store.runs().exit(Exit::Input)?;
    let run = match args.run {
        Some(id) => runs
            .iter()
            .find(|r| r.id == id)
            .with_context(|| format!("{}: no run {id}", args.db.display()))
            .exit(Exit::Input)?,
        None => runs
            .last()
            .with_context(|| format!("{}: the database holds no run", args.db.display()))
            .exit(Exit::Input)?,
    };
    let state = RunState::of_row(&args.db, run);
    state.warn();
    let crossings = store.crossings(run.id).exit(Exit::Input)?;
    let mut paths: BTreeMap<u64, Vec<(f32, f32)>> = BTreeMap::new();
    for (track, _frame, cx, cy) in store.track_points(run.id).exit(Exit::Input)? {
        paths.entry(track).or_default().push((cx, cy));
    }
    let dir = args
        .db
        .parent()
        .map(|p| p.to_path_buf())
        .unwrap_or_default();
    let bg_path = dir.join("background.png");
    let background = if bg_path.exists() {
        roadwatch_io::cdnet::read_rgb_image(&bg_path).ok()
    } else {
        None
    };
    let fps = run.fps.unwrap_or(30.0);
    let data = ReportData {
        title: format!("roadwatch run {} — {}", run.id, run.input),
        background,
        width: run.width,
        height: run.height,
        lines: store.lines(run.id).exit(Exit::Input)?,
        crossings,
        track_paths: paths.into_iter().collect(),
        duration_s: run.frames as f64 / fps,
        interval_s: args.interval,
        measures: measures(&store, run).exit(Exit::Input)?,
    };
    let out = args.out.clone().unwrap_or_else(|| dir.join("report"));
    let files = write_report(&data, &out).exit(Exit::Output)?;
    outln!("report written to {}", out.display());
    for file in [
        &files.html,
        &files.counts_png,
        &files.counts_svg,
        &files.trajectories_png,
    ]
    .into_iter()
    .chain(&files.measure_charts)
    {
        outln!("  {}", file.display());
    }
    if state.warning.is_some() {
        outln!(
            "run {} is incomplete: the report covers only its stored frames",
            run.id
        );
    }
    Ok(Exit::Success)
}

/// The run's traffic measures from the store; `None` for a store without the measures tables.
#[cfg(feature = "report")]
fn measures(
    store: &SqliteReader,
    run: &roadwatch_io::store::RunRow,
) -> Result<Option<MeasuresData>, roadwatch_io::store::ReadError> {
    let (Some(vehicles), Some(spots), Some(intervals)) = (
        store.vehicles(run.id)?,
        store.spot_speeds(run.id)?,
        store.intervals(run.id)?,
    ) else {
        return Ok(None);
    };
    let config: serde_json::Value = serde_json::from_str(&run.config_json).unwrap_or_default();
    let class_names = config["measures"]["length_classes"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|c| c["name"].as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    Ok(Some(MeasuresData {
        calibration: CalibrationKind::from_config_json(&run.config_json),
        vehicles,
        spots,
        intervals,
        class_names,
        // Every store has the table since zones exist; a run without zones has no matrix.
        od: if config["zones"].as_array().is_some_and(|z| !z.is_empty()) {
            store.od_movements(run.id)?
        } else {
            None
        },
    }))
}
