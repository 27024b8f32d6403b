//! Command-line arguments (clap derive). Flags map onto the config in `commands::run` only.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Finds, follows and counts the vehicles seen by a fixed traffic camera.
#[derive(Debug, Parser)]
#[command(name = "roadwatch", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Runs the pipeline on a video, a Y4M file or a folder of frames and stores what it finds.
    Run(RunArgs),
    /// Generates a synthetic scene, runs the whole pipeline on it and scores it against the truth.
    Demo(DemoArgs),
    /// Writes a synthetic traffic scene with exact ground truth (frames, gt.txt, crossings.json).
    Synth(SynthArgs),
    /// Scores detections, tracks or counts against ground truth.
    #[command(subcommand)]
    Eval(EvalCommand),
    /// Draws charts, a trajectory map and an HTML page from a run's database.
    Report(ReportArgs),
    /// Measures the speed of each stage and of the whole pipeline.
    Bench(BenchArgs),
    /// Draws a config's calibration (ground grid and points) over a frame of the input.
    Calibrate(CalibrateArgs),
    /// Prints the default config file (TOML), every key with its default.
    Config,
    /// Serves the runs of a store: the page, the JSON API and Prometheus metrics.
    Serve(ServeArgs),
    /// One worker process: runs a camera of a cameras file, or recorded files from the job queue
    /// (placed by systemd, Kubernetes, ...: see deploy/).
    Worker(WorkerArgs),
    /// The job queue of recorded files in a PostgreSQL store.
    #[command(subcommand)]
    Queue(QueueCommand),
}

#[derive(Debug, Args)]
pub struct WorkerArgs {
    /// Cameras file (TOML, `[[cameras]]` with id, input, config, lines); with --camera.
    #[arg(long, conflicts_with = "queue")]
    pub cameras: Option<PathBuf>,
    /// The camera of --cameras to run.
    #[arg(long, requires = "cameras")]
    pub camera: Option<String>,
    /// Take recorded files from the job queue in --db (PostgreSQL) until stopped.
    #[arg(long)]
    pub queue: bool,
    /// Store: an SQLite file or postgres://... (the queue needs PostgreSQL). Default: the
    /// ROADWATCH_DB environment variable, else (a camera) the cameras file's `db`, else
    /// OUT/ID/roadwatch.db.
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// Output folder: OUT/ID for a camera, OUT/job-ID-ATTEMPT for a job.
    #[arg(long, short, default_value = "roadwatch-out")]
    pub out: PathBuf,
    /// Lease of a claimed job, seconds (renewed every third of it while working).
    #[arg(long, default_value_t = 60.0, value_parser = parse_interval)]
    pub lease: f64,
    /// Claims of one job before it is failed, 1..=1000: a job whose lease expired this many
    /// times (every worker that took it died or hung) is marked failed instead of taken again.
    #[arg(long, default_value_t = roadwatch_io::queue::DEFAULT_MAX_ATTEMPTS,
          value_parser = clap::value_parser!(i32).range(1..=1000))]
    pub max_attempts: i32,
    /// Wait between looks at an empty queue, seconds.
    #[arg(long, default_value_t = 5.0, value_parser = parse_interval)]
    pub poll: f64,
    /// Exit once no job is queued or running (instead of waiting for more).
    #[arg(long)]
    pub until_done: bool,
    /// This worker's name in the queue (default HOST:PID).
    #[arg(long)]
    pub worker_id: Option<String>,
    /// Frame rate for image folders, above 0 and at most 10000.
    #[arg(long, default_value_t = 30.0, value_parser = parse_fps)]
    pub fps: f64,
    /// Worker threads, 1..=256 (default: all cores).
    #[arg(long, value_parser = parse_threads)]
    pub threads: Option<usize>,
}

#[derive(Debug, Subcommand)]
pub enum QueueCommand {
    /// Enqueues recorded files, one job each.
    Add {
        /// The PostgreSQL store (postgres://...).
        #[arg(long)]
        db: PathBuf,
        /// Config file for these jobs (checked now; workers read it from this path).
        #[arg(long, short)]
        config: Option<PathBuf>,
        /// The files.
        #[arg(required = true)]
        files: Vec<String>,
    },
    /// Lists the jobs and their status.
    Status {
        /// The PostgreSQL store (postgres://...).
        #[arg(long)]
        db: PathBuf,
    },
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// Input: an MP4/Y4M file, a folder of JPEG/PNG frames (or a CDnet sequence folder), or anything
    /// ffmpeg reads (AVI, MKV, rtsp:// URLs, /dev/video0) when ffmpeg is installed.
    /// (A path need not be UTF-8.)
    pub input: std::ffi::OsString,
    /// Config file (TOML); see `roadwatch config` for every key.
    #[arg(long, short)]
    pub config: Option<PathBuf>,
    /// Output folder: roadwatch.db, tracks.csv, crossings.csv, counts.csv, summary.json, ...
    #[arg(long, short, default_value = "roadwatch-out")]
    pub out: PathBuf,
    /// SQLite database to write (default OUT/roadwatch.db); several runs can share one file.
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// Frame rate for image folders (their frames carry no timestamps), above 0 and at most 10000.
    #[arg(long, default_value_t = 30.0, value_parser = parse_fps)]
    pub fps: f64,
    /// Stop after this many frames.
    #[arg(long)]
    pub max_frames: Option<u64>,
    /// Also write an annotated video (input, ids, trails, lines; background; mask).
    #[arg(long, value_enum)]
    pub render: Option<RenderKind>,
    /// Write the final foreground mask of every frame as PNG into OUT/masks (for `eval cdnet --masks`).
    #[arg(long)]
    pub masks: bool,
    /// Worker threads, 1..=256 (default: all cores).
    #[arg(long, value_parser = parse_threads)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    #[command(flatten)]
    pub live: HttpArgs,
}

/// `run --http`: the live page and API while the run goes.
#[derive(Debug, Args)]
pub struct HttpArgs {
    /// Serve the live page, JSON API and metrics on ADDR (e.g. 127.0.0.1:8080; port 0: any free
    /// port) while the run goes. An address other than loopback needs --token.
    #[arg(long, value_name = "ADDR")]
    pub http: Option<String>,
    /// Token every HTTP request must carry (`Authorization: Bearer TOKEN` or `?token=TOKEN`);
    /// default $ROADWATCH_TOKEN.
    #[arg(long)]
    pub token: Option<String>,
    /// Most annotated frames per second sent to the live view, above 0 and at most 60.
    #[arg(long, default_value_t = 5.0, value_parser = parse_live_fps)]
    pub http_fps: f64,
}

#[derive(Debug, Args)]
pub struct ServeArgs {
    /// The store (SQLite database) to serve, read-only.
    #[arg(long)]
    pub db: PathBuf,
    /// Address to listen on; an address other than loopback needs --token.
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:8080")]
    pub http: String,
    /// Token every request must carry (`Authorization: Bearer TOKEN` or `?token=TOKEN`);
    /// default $ROADWATCH_TOKEN.
    #[arg(long)]
    pub token: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RenderKind {
    /// OUT/annotated.mp4 (H.264).
    Mp4,
    /// OUT/annotated/frame000001.png ...
    Png,
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder for the scene and the run.
    #[arg(long, short, default_value = "roadwatch-demo")]
    pub out: PathBuf,
    /// Seed of the synthetic scene.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Scene kind.
    #[arg(long, value_enum, default_value_t = SceneModeArg::Separated)]
    pub mode: SceneModeArg,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SceneModeArg {
    /// Vehicles never touch in the image.
    Separated,
    /// Faster vehicles overtake slower ones; they may touch and occlude.
    Overtaking,
}

#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Folder to write (input/, gt/gt.txt, crossings.json, scene.json, roadwatch.toml).
    pub out: PathBuf,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, value_enum, default_value_t = SceneModeArg::Separated)]
    pub mode: SceneModeArg,
    /// Number of frames.
    #[arg(long)]
    pub frames: Option<u32>,
    /// Number of vehicles.
    #[arg(long)]
    pub vehicles: Option<u32>,
    /// Number of lanes (at least 3).
    #[arg(long)]
    pub lanes: Option<u32>,
    /// A pinhole-camera scene with metric truth (truth.json; for `roadwatch eval measures`)
    /// instead; `--frames` applies, `--mode`, `--vehicles` and `--lanes` do not.
    #[arg(long)]
    pub pinhole: bool,
    /// A junction scene through the pinhole camera (four arms, turning vehicles, one zone per
    /// arm; truth.json with the OD matrix and dwell times) instead; `--frames` applies.
    #[arg(long, conflicts_with = "pinhole")]
    pub junction: bool,
}

#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// CDnet 2014 change-detection metrics on sequences (folders with input/, groundtruth/, ROI.bmp,
    /// temporalROI.txt): runs the pipeline, or scores masks already written.
    Cdnet(EvalCdnetArgs),
    /// CLEAR-MOT (MOTA, MOTP, switches, fragmentations, MT/ML) and IDF1 on MOTChallenge files.
    Mot(EvalMotArgs),
    /// Counting-line counts against a truth JSON: totals, error %, event precision/recall.
    Counts(EvalCountsArgs),
    /// Traffic measures (speeds, length classes, headways, occupancy) against a pinhole scene's
    /// truth.json.
    Measures(EvalMeasuresArgs),
}

#[derive(Debug, Args)]
pub struct EvalMeasuresArgs {
    /// Truth JSON (`roadwatch synth --pinhole` writes truth.json).
    pub truth: PathBuf,
    /// The run's output folder (measures.json).
    pub run: PathBuf,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Config file with a `[calibration]` section holding points.
    pub config: PathBuf,
    /// Input (video, folder of frames or an image): its first frame is drawn on.
    pub input: String,
    /// PNG to write (default: calibration.png in the current folder).
    #[arg(long, short, default_value = "calibration.png")]
    pub out: PathBuf,
    /// Side of the grid squares, metres (above 0).
    #[arg(long, default_value_t = 1.0, value_parser = parse_interval)]
    pub grid: f64,
}

#[derive(Debug, Args)]
pub struct EvalCdnetArgs {
    /// Sequence folders.
    #[arg(required = true)]
    pub sequences: Vec<PathBuf>,
    /// Score the masks in this folder (`DIR/SEQUENCE_NAME/bin000001.png`, or `DIR/bin000001.png`) instead of running.
    #[arg(long)]
    pub masks: Option<PathBuf>,
    /// Config file for the pipeline.
    #[arg(long, short)]
    pub config: Option<PathBuf>,
    /// Worker threads, 1..=256 (default: all cores).
    #[arg(long, value_parser = parse_threads)]
    pub threads: Option<usize>,
    /// Output as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct EvalMotArgs {
    /// Ground truth, MOTChallenge gt.txt.
    pub gt: PathBuf,
    /// Predictions, MOTChallenge format (e.g. OUT/tracks_mot.txt).
    pub pred: PathBuf,
    /// IoU needed for a match, in (0, 1].
    #[arg(long, default_value_t = 0.5, value_parser = parse_iou)]
    pub iou: f64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct EvalCountsArgs {
    /// Truth JSON (the testkit's crossings.json format).
    pub truth: PathBuf,
    /// A run: its output folder (crossings.json) or its database.
    pub run: PathBuf,
    /// A counted crossing matches a true one within this many frames.
    #[arg(long, default_value_t = 5)]
    pub tolerance: u64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The run's store: an SQLite file, or a PostgreSQL URL (`postgres://...`).
    pub db: PathBuf,
    /// Run id (default: the last run in the file).
    #[arg(long)]
    pub run: Option<i64>,
    /// Output folder (default: beside the SQLite file, report/; for PostgreSQL, ./report).
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// Interval of the counts over time, seconds (above 0).
    #[arg(long, default_value_t = 60.0, value_parser = parse_interval)]
    pub interval: f64,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Frames per measurement.
    #[arg(long, default_value_t = 300)]
    pub frames: u32,
    /// Only the quick sizes (320x240).
    #[arg(long)]
    pub quick: bool,
    /// Instead of the table: run the whole pipeline on this many synthetic 320x240 frames and
    /// print the resident memory every tenth of the way (memory must stay flat).
    #[arg(long)]
    pub soak: Option<u64>,
}

/// Most worker threads `--threads` accepts: far more than any machine roadwatch runs on has cores,
/// few enough that a typo (`--threads 10000`) cannot stall the machine.
pub const MAX_THREADS: usize = 256;

/// Parses `--threads`: an integer in 1..=[`MAX_THREADS`].
fn parse_threads(s: &str) -> Result<usize, String> {
    let n: usize = s
        .parse()
        .map_err(|_| format!("{s:?} is not a number of threads"))?;
    if (1..=MAX_THREADS).contains(&n) {
        Ok(n)
    } else {
        Err(format!(
            "{n} threads is outside 1..={MAX_THREADS} (this machine has {} cores)",
            std::thread::available_parallelism().map_or(1, |c| c.get())
        ))
    }
}

/// Parses `--iou`: a number in (0, 1] (NaN and 0 would match everything or nothing silently).
fn parse_iou(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(format!("{s} is outside (0, 1]"))
    }
}

/// Parses `--interval`: a finite number of seconds above 0.
fn parse_interval(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{s} s is not a positive interval"))
    }
}

/// Parses `--fps`: a frame rate above 0 and at most 10000 (the range image folders accept).
fn parse_fps(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if v > 0.0 && v <= 10_000.0 {
        Ok(v)
    } else {
        Err(format!("{s} frames per second is outside (0, 10000]"))
    }
}

/// Parses `--http-fps`: a rate above 0 and at most 60 frames per second.
fn parse_live_fps(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if v > 0.0 && v <= 60.0 {
        Ok(v)
    } else {
        Err(format!("{s} frames per second is outside (0, 60]"))
    }
}
