//! `roadwatch worker`: one worker process, placed by an existing scheduler (systemd, Kubernetes;
//! see `deploy/`). `--cameras FILE --camera ID` runs that camera of the cameras file;
//! `--queue --db postgres://...` takes recorded files from the job queue
//! (`roadwatch_io::queue`) one at a time, under a lease it renews, until it is stopped (or, with
//! `--until-done`, until no job is queued or running).

use crate::args::WorkerArgs;
use crate::exit::{Exit, WithExit};
use crate::summary::print_summary;
use anyhow::{Context, Result};
use roadwatch::count::CountingLine;
use serde::Deserialize;
use std::path::{Path, PathBuf};

use super::run::{RunOptions, execute};

/// The cameras file (TOML): an optional default store and one `[[cameras]]` table per camera.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CamerasFile {
    /// Default `--db` of the workers (a path or `postgres://...`).
    #[serde(default)]
    pub db: Option<String>,
    /// The cameras.
    pub cameras: Vec<Camera>,
}

/// One camera of the cameras file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Unique id (`--camera ID`; also the name of its output folder).
    pub id: String,
    /// What `roadwatch run` would be given: a stream URL, a device or a file.
    pub input: String,
    /// Its config file, relative to the cameras file; the defaults when absent.
    #[serde(default)]
    pub config: Option<PathBuf>,
    /// Counting lines replacing those of the config, when given.
    #[serde(default)]
    pub lines: Option<Vec<CountingLine>>,
}

/// Reads a cameras file, checking that the ids are unique and usable as folder names.
pub fn load_cameras(path: &Path) -> Result<CamerasFile> {
    let text = crate::files::read_text(path, crate::files::MAX_CONFIG_BYTES, "cameras file")
        .exit(Exit::Usage)?;
    let file: CamerasFile = toml::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}", e.to_string().trim_end()))
        .with_context(|| format!("cameras file {}", path.display()))
        .exit(Exit::Usage)?;
    let mut seen = std::collections::BTreeSet::new();
    for c in &file.cameras {
        let usable = !c.id.is_empty()
            && c.id
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch))
            && !c.id.starts_with('.');
        if !usable {
            return Err(anyhow::anyhow!(
                "cameras file {}: camera id {:?} must be letters, digits, '-', '_' or '.'",
                path.display(),
                c.id
            ))
            .exit(Exit::Usage);
        }
        if !seen.insert(c.id.as_str()) {
            return Err(anyhow::anyhow!(
                "cameras file {}: camera id {:?} is given twice",
                path.display(),
                c.id
            ))
            .exit(Exit::Usage);
        }
    }
    Ok(file)
}

/// `roadwatch worker` entry point.
pub fn command(args: &WorkerArgs) -> Result<Exit> {
    if let Some(n) = args.threads {
        crate::commands::start_threads(n)?;
    }
    match (&args.cameras, args.queue) {
        (Some(file), false) => camera(args, file),
        (None, true) => queue(args),
        _ => Err(anyhow::anyhow!(
            "roadwatch worker needs either --cameras FILE --camera ID or --queue --db URL"
        ))
        .exit(Exit::Usage),
    }
}

/// Runs one camera of the cameras file to the end of its input.
fn camera(args: &WorkerArgs, file: &Path) -> Result<Exit> {
    let cameras = load_cameras(file)?;
    let Some(id) = args.camera.as_deref() else {
        return Err(anyhow::anyhow!("--cameras needs --camera ID")).exit(Exit::Usage);
    };
    let Some(cam) = cameras.cameras.iter().find(|c| c.id == id) else {
        let ids: Vec<&str> = cameras.cameras.iter().map(|c| c.id.as_str()).collect();
        return Err(anyhow::anyhow!(
            "cameras file {}: no camera {id:?} (it has: {})",
            file.display(),
            ids.join(", ")
        ))
        .exit(Exit::Usage);
    };
    let base = file.parent().unwrap_or(Path::new("."));
    let mut config =
        crate::config_file::load(cam.config.as_ref().map(|c| base.join(c)).as_deref())?;
    if let Some(lines) = &cam.lines {
        config.counting.lines = lines.clone();
        config
            .validate()
            .with_context(|| format!("cameras file {}: camera {id}", file.display()))
            .exit(Exit::Usage)?;
    }
    let db = db_arg(args).or_else(|| cameras.db.clone().map(PathBuf::from));
    let opts = options(args, cam.input.clone(), args.out.join(&cam.id), db, None);
    let summary = execute(config, &opts)?;
    print_summary(&summary)?;
    Ok(summary.exit())
}

fn options(
    args: &WorkerArgs,
    input: String,
    out: PathBuf,
    db: Option<PathBuf>,
    job: Option<roadwatch_io::queue::JobFence>,
) -> RunOptions {
    RunOptions {
        input,
        open_as: None,
        out,
        db,
        fps: args.fps,
        max_frames: None,
        render: None,
        masks: false,
        quiet: true,
        job,
        live: None,
        reconnect: Default::default(),
        retention: Default::default(),
    }
}

/// Environment variable giving the store when `--db` is absent (so that a URL with a password
/// can come from a Kubernetes Secret or a systemd `EnvironmentFile`, not the command line).
pub const DB_ENV: &str = "ROADWATCH_DB";

/// `--db`, else [`DB_ENV`] when set and not empty.
fn db_arg(args: &WorkerArgs) -> Option<PathBuf> {
    args.db.clone().or_else(|| {
        std::env::var_os(DB_ENV)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    })
}

/// This worker's name in the queue: `--worker-id`, else `HOST:PID`.
#[cfg_attr(not(feature = "postgres"), allow(dead_code))]
fn worker_id(args: &WorkerArgs) -> String {
    if let Some(id) = &args.worker_id {
        return id.clone();
    }
    let host = std::env::var("HOSTNAME")
        .ok()
        .or_else(|| std::fs::read_to_string("/etc/hostname").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "worker".into());
    format!("{host}:{}", std::process::id())
}

#[cfg(not(feature = "postgres"))]
fn queue(_args: &WorkerArgs) -> Result<Exit> {
    Err(anyhow::anyhow!(
        "this roadwatch was built without PostgreSQL support (worker --queue); rebuild with --features postgres"
    ))
    .exit(Exit::Usage)
}

/// Claims and runs jobs until stopped (or, with `--until-done`, until none is queued or
/// running).
#[cfg(feature = "postgres")]
fn queue(args: &WorkerArgs) -> Result<Exit> {
    use roadwatch_io::queue::{LeaseKeeper, Queue};
    use std::time::Duration;
    let db = db_arg(args);
    let Some(db) = db.as_deref().filter(|d| super::store::is_postgres(d)) else {
        return Err(anyhow::anyhow!(
            "worker --queue needs --db postgres://... or ROADWATCH_DB (the queue lives in the PostgreSQL store)"
        ))
        .exit(Exit::Usage);
    };
    let url = db.to_str().unwrap_or_default().to_string();
    let lease = Duration::from_secs_f64(args.lease);
    let poll = Duration::from_secs_f64(args.poll);
    let me = worker_id(args);
    let mut queue = Queue::open(&url, 120_000).exit(Exit::Output)?;
    let mut worst = Exit::Success;
    loop {
        let Some(job) = queue
            .claim(&me, lease, args.max_attempts)
            .exit(Exit::Output)?
        else {
            if args.until_done && queue.pending().exit(Exit::Output)? == 0 {
                break;
            }
            std::thread::sleep(poll);
            continue;
        };
        let fence = job.fence.clone();
        errln!(
            "roadwatch worker {me}: job {} (attempt {}): {}",
            fence.job_id,
            fence.attempt,
            job.input
        );
        let keeper = LeaseKeeper::start(&url, fence.clone(), lease).exit(Exit::Output)?;
        let out = args
            .out
            .join(format!("job-{}-{}", fence.job_id, fence.attempt));
        let result =
            crate::config_file::load(job.config.as_deref().map(Path::new)).and_then(|config| {
                execute(
                    config,
                    &options(
                        args,
                        job.input.clone(),
                        out,
                        Some(db.to_path_buf()),
                        Some(fence.clone()),
                    ),
                )
            });
        drop(keeper);
        match result {
            Ok(summary) => {
                let exit = summary.exit();
                errln!(
                    "roadwatch worker {me}: job {} ended: {} frames, {} crossings",
                    fence.job_id,
                    summary.frames,
                    summary.crossings
                );
                if exit == Exit::Interrupted {
                    return Ok(exit);
                }
                if exit != Exit::Success {
                    worst = exit;
                }
            }
            Err(e) => {
                let message = crate::exit::message(&e);
                errln!(
                    "roadwatch worker {me}: job {} failed: {message}",
                    fence.job_id
                );
                // A failure before the run began (config, input) fails the job here; one after
                // was recorded with the run. Either way the worker goes on with the next job.
                let _ = queue.fail(&fence, &message);
                worst = crate::exit::code_of(&e);
            }
        }
    }
    Ok(worst)
}
