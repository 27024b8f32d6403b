//! `roadwatch report DB`: charts, trajectory map and an HTML page from a stored run. `DB` is an
//! SQLite file, or a PostgreSQL URL whose run is first copied into a temporary SQLite store of
//! the same schema ([`copy_run_to_sqlite`](roadwatch_io::store::postgres::copy_run_to_sqlite)).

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
#[cfg(feature = "report")]
use std::path::{Path, PathBuf};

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
    let copy = PostgresCopy::of(args)?;
    // `shown`: the store as messages name it (a URL without its password).
    let (db, shown, default_out) = match &copy {
        Some(c) => (c.db.clone(), c.shown.clone(), PathBuf::from("report")),
        None => (
            args.db.clone(),
            args.db.clone(),
            args.db.parent().unwrap_or(Path::new("")).join("report"),
        ),
    };
    let store = SqliteReader::open(&db).exit(Exit::Input)?;
    let runs = store.runs().exit(Exit::Input)?;
    let run = match args.run {
        Some(id) => runs
            .iter()
            .find(|r| r.id == id)
            .with_context(|| format!("{}: no run {id}", shown.display()))
            .exit(Exit::Input)?,
        None => runs
            .last()
            .with_context(|| format!("{}: the database holds no run", shown.display()))
            .exit(Exit::Input)?,
    };
    let state = RunState::of_row(&shown, run);
    state.warn();
    let crossings = store.crossings(run.id).exit(Exit::Input)?;
    let mut paths: BTreeMap<u64, Vec<(f32, f32)>> = BTreeMap::new();
    for (track, _frame, cx, cy) in store.track_points(run.id).exit(Exit::Input)? {
        paths.entry(track).or_default().push((cx, cy));
    }
    let bg_path = args
        .db
        .parent()
        .unwrap_or(Path::new(""))
        .join("background.png");
    let background = if copy.is_none() && bg_path.exists() {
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
    let out = args.out.clone().unwrap_or(default_out);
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

/// A PostgreSQL run copied into a temporary SQLite store (removed when dropped).
#[cfg(feature = "report")]
struct PostgresCopy {
    db: PathBuf,
    dir: PathBuf,
    shown: PathBuf,
}

#[cfg(feature = "report")]
impl PostgresCopy {
    /// The copy of `args.run` (default: the newest) when `args.db` is a PostgreSQL URL.
    #[cfg(feature = "postgres")]
    fn of(args: &ReportArgs) -> Result<Option<Self>> {
        use roadwatch_io::store::postgres::{copy_run_to_sqlite, is_postgres_url, redact};
        let Some(url) = args.db.to_str().filter(|u| is_postgres_url(u)) else {
            return Ok(None);
        };
        let dir = std::env::temp_dir().join(format!("roadwatch-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("{}: cannot create", dir.display()))
            .exit(Exit::Output)?;
        let copy = PostgresCopy {
            db: dir.join("run.db"),
            dir,
            shown: redact(url).into(),
        };
        let _ = std::fs::remove_file(&copy.db);
        copy_run_to_sqlite(url, args.run, &copy.db).exit(Exit::Input)?;
        Ok(Some(copy))
    }

    #[cfg(not(feature = "postgres"))]
    fn of(_args: &ReportArgs) -> Result<Option<Self>> {
        Ok(None)
    }
}

#[cfg(feature = "report")]
impl Drop for PostgresCopy {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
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
