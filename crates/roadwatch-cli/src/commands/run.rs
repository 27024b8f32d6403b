//! `roadwatch run`: open the source -> build the pipeline -> build the sinks (from the options) ->
//! loop over the frames -> finish; with progress, Ctrl-C handling and a summary. Every output
//! (SQLite store, CSV/JSON exports, annotated video, mask and background PNGs) is a
//! [`Sink`] driven by one [`MultiSink`].

use crate::args::{RenderKind, RunArgs};
use crate::config_file;
use crate::exit::{Exit, Tagged, WithExit};
use crate::summary::{RunSummary, print_summary};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use roadwatch::pipeline::{DetectedFrame, Pipeline, PipelineConfig, PipelineError};
use roadwatch_io::sink::{
    BackgroundPngSink, CsvJsonSink, FrameView, MaskPngSink, MultiSink, RunEnd, RunInfo, RunStatus,
    Sink, SinkError, SqliteWriter,
};
use roadwatch_io::source::{
    DecodeError, FrameSource, SourceFrame, SourceInfo, SourceOptions, open_source_with,
};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Everything `run` needs besides the config.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub input: String,
    pub out: PathBuf,
    pub db: Option<PathBuf>,
    pub fps: f64,
    pub max_frames: Option<u64>,
    pub render: Option<RenderKind>,
    pub masks: bool,
    pub quiet: bool,
}

/// `roadwatch run` entry point.
pub fn command(args: &RunArgs) -> Result<Exit> {
    if let Some(n) = args.threads {
        crate::commands::start_threads(n)?;
    }
    let config = config_file::load(args.config.as_deref())?;
    let opts = RunOptions {
        input: args.input.clone(),
        out: args.out.clone(),
        db: args.db.clone(),
        fps: args.fps,
        max_frames: args.max_frames,
        render: args.render,
        masks: args.masks,
        quiet: args.quiet,
    };
    let summary = execute(config, &opts)?;
    print_summary(&summary)?;
    Ok(summary.exit())
}

fn now_rfc3339() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}

fn interrupt_flag() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        // If a handler cannot be installed (already installed), Ctrl-C just kills the run; the
        // database still holds every committed batch.
        let _ = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst));
        flag
    })
    .clone()
}

fn create_out_dir(out: &Path) -> Result<()> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create output folder {}", out.display()))
        .exit(Exit::Output)?;
    // Fail early, before decoding anything, if the folder is not writable.
    let probe = out.join(".roadwatch-write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("output folder {} is not writable", out.display()))
        .exit(Exit::Output)?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// Runs the pipeline over a whole input and stores everything.
pub fn execute(config: PipelineConfig, opts: &RunOptions) -> Result<RunSummary> {
    let started = Instant::now();
    let source = open_input(opts)?;
    let info = source.info().clone();
    create_out_dir(&opts.out)?;
    let db_path = opts
        .db
        .clone()
        .unwrap_or_else(|| opts.out.join("roadwatch.db"));
    let mut pipeline = build_pipeline(&config, &info, opts)?;
    let mut sinks = build_sinks(opts, &db_path)?;
    sinks
        .begin(&run_info(&config, &info, opts)?)
        .exit(Exit::Output)?;
    let bar = progress_bar(opts.quiet, info.frame_count);
    let mut run = RunLoop::new(RunSummary::new(&opts.input, &opts.out, &db_path));
    let mut frames = Decoder::spawn(source).exit(Exit::Input)?;
    run.drive(&mut pipeline, &mut sinks, &mut frames, opts, &bar)?;
    frames.finish();
    bar.finish_and_clear();
    run.finish(pipeline, sinks, started, &opts.input)
}

fn open_input(opts: &RunOptions) -> Result<Box<dyn FrameSource>> {
    open_source_with(
        &opts.input,
        &SourceOptions {
            image_fps: opts.fps,
        },
    )
    .map_err(anyhow::Error::new)
    .exit(Exit::Input)
}

fn build_pipeline(
    config: &PipelineConfig,
    info: &SourceInfo,
    opts: &RunOptions,
) -> Result<Pipeline> {
    let pipeline = Pipeline::new(config.clone())
        .with_context(|| "invalid config")
        .exit(Exit::Usage)?;
    pipeline
        .config()
        .counting
        .validate_in_frame(info.width, info.height)
        .with_context(|| {
            format!(
                "counting lines do not fit the {}x{} frames of {}",
                info.width, info.height, opts.input
            )
        })
        .exit(Exit::Usage)?;
    Ok(pipeline)
}

/// Every output of the run, in the order they receive each call: the SQLite store, the
/// CSV/JSON exports, the mask PNGs, the annotated video, the final background PNG.
fn build_sinks(opts: &RunOptions, db_path: &Path) -> Result<MultiSink> {
    // Checked first: a build without rendering refuses `--render` before creating any file.
    let render = opts
        .render
        .map(|kind| render_sink(kind, opts))
        .transpose()?;
    let mut sinks = MultiSink::new();
    sinks.push(Box::new(SqliteWriter::create(db_path).exit(Exit::Output)?));
    sinks.push(Box::new(CsvJsonSink::create(&opts.out).exit(Exit::Output)?));
    if opts.masks {
        let masks = MaskPngSink::create(opts.out.join("masks")).exit(Exit::Output)?;
        sinks.push(Box::new(masks));
    }
    if let Some(render) = render {
        sinks.push(render);
    }
    sinks.push(Box::new(BackgroundPngSink::new(
        opts.out.join("background.png"),
    )));
    Ok(sinks)
}

/// The annotated video: `OUT/annotated.mp4` (created at the first frame, when the composed size
/// is known) or `OUT/annotated/frameNNNNNN.png`.
#[cfg(feature = "render")]
fn render_sink(kind: RenderKind, opts: &RunOptions) -> Result<Box<dyn Sink>> {
    use roadwatch_io::sink::AnnotatedSink;
    Ok(match kind {
        RenderKind::Png => {
            Box::new(AnnotatedSink::png(opts.out.join("annotated")).exit(Exit::Output)?)
        }
        RenderKind::Mp4 => Box::new(AnnotatedSink::mp4(opts.out.join("annotated.mp4"), opts.fps)),
    })
}

#[cfg(not(feature = "render"))]
fn render_sink(_kind: RenderKind, _opts: &RunOptions) -> Result<Box<dyn Sink>> {
    Err(anyhow::anyhow!(
        "this roadwatch was built without rendering support (--render); rebuild with --features render"
    ))
    .exit(Exit::Usage)
}

fn run_info(config: &PipelineConfig, info: &SourceInfo, opts: &RunOptions) -> Result<RunInfo> {
    Ok(RunInfo {
        input: opts.input.clone(),
        config_json: serde_json::to_string(config)?,
        version: env!("CARGO_PKG_VERSION").to_string(),
        started_at: now_rfc3339(),
        width: info.width,
        height: info.height,
        fps: info.fps,
        lines: config.counting.lines.clone(),
    })
}

fn progress_bar(quiet: bool, frame_count: Option<u64>) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(frame_count.unwrap_or(0))
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} frames {per_sec} ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Bookkeeping of the frame loop: the summary, the first failure, the processing time.
struct RunLoop {
    summary: RunSummary,
    failure: Option<anyhow::Error>,
    processing: Duration,
    /// Frames handed to the pipeline successfully (when overlapped, one more than reported).
    processed: u64,
}

impl RunLoop {
    fn new(summary: RunSummary) -> Self {
        RunLoop {
            summary,
            failure: None,
            processing: Duration::ZERO,
            processed: 0,
        }
    }

    /// Reads, processes and delivers frames until the end of the stream, `--max-frames`, Ctrl-C
    /// or a failure (kept in `self.failure`). Errs only when a skipped frame cannot be stored.
    fn drive(
        &mut self,
        pipeline: &mut Pipeline,
        sinks: &mut MultiSink,
        frames: &mut Decoder,
        opts: &RunOptions,
        bar: &ProgressBar,
    ) -> Result<()> {
        let interrupted = interrupt_flag();
        // Sinks that need the detector's images of the frame being reported get one frame at a
        // time; otherwise detection of frame t + 1 overlaps the association of frame t
        // (identical reports).
        let needs = sinks.needs();
        let mut pending: Option<DetectedFrame> = None;
        loop {
            if interrupted.load(Ordering::SeqCst) {
                self.summary.interrupted = true;
                break;
            }
            if opts.max_frames.is_some_and(|m| self.processed >= m) {
                break;
            }
            let frame = match frames.next() {
                Ok(Some(f)) => f,
                Ok(None) => break,
                Err(e) if e.is_recoverable() => {
                    bar.suspend(|| eprintln!("roadwatch: warning: {e}; frame skipped"));
                    self.summary.skipped += 1;
                    let index = match &e {
                        DecodeError::CorruptFrame { index, .. } => *index,
                        _ => self.processed + self.summary.skipped,
                    };
                    sinks
                        .skipped_frame(index, &e.to_string())
                        .exit(Exit::Output)?;
                    continue;
                }
                Err(e) => {
                    self.failure = Some(anyhow::Error::new(e));
                    break;
                }
            };
            let step = if needs.any() {
                self.step(pipeline, sinks, &frame, opts)
            } else {
                self.step_overlapped(pipeline, sinks, &mut pending, &frame, opts)
            };
            if let Err(e) = step {
                self.failure = Some(e);
                break;
            }
            bar.inc(1);
        }
        // The last frame detected ahead; not after a storage failure (nothing more is stored then).
        if let Some(d) = pending.take() {
            let stored_ok = self.failure.as_ref().is_none_or(|e| !is_output_error(e));
            if stored_ok {
                let t0 = Instant::now();
                let report = pipeline.associate(d);
                self.processing += t0.elapsed();
                if let Err(e) = self.deliver(&FrameView::of(&report), sinks) {
                    self.failure.get_or_insert(e);
                }
            }
        }
        Ok(())
    }

    /// One frame, detected while the previous one is associated; delivers the previous report.
    fn step_overlapped(
        &mut self,
        pipeline: &mut Pipeline,
        sinks: &mut MultiSink,
        pending: &mut Option<DetectedFrame>,
        frame: &SourceFrame,
        opts: &RunOptions,
    ) -> Result<()> {
        let t0 = Instant::now();
        let (report, detected) =
            pipeline.process_overlapped(pending.take(), frame.meta, &frame.image);
        self.processing += t0.elapsed();
        if let Some(report) = report {
            self.deliver(&FrameView::of(&report), sinks)?;
        }
        *pending = Some(detected.map_err(|e| frame_error(e, opts, frame))?);
        self.processed += 1;
        Ok(())
    }

    /// One frame, processed whole; its report goes out with the images the sinks need.
    fn step(
        &mut self,
        pipeline: &mut Pipeline,
        sinks: &mut MultiSink,
        frame: &SourceFrame,
        opts: &RunOptions,
    ) -> Result<()> {
        let t0 = Instant::now();
        let report = pipeline
            .process(frame.meta, &frame.image)
            .map_err(|e| frame_error(e, opts, frame))?;
        self.processing += t0.elapsed();
        self.processed += 1;
        let needs = sinks.needs();
        let background = if needs.background {
            pipeline.background_rgb()
        } else {
            None
        };
        let view = FrameView {
            report: &report,
            image: needs.image.then_some(&frame.image),
            mask: if needs.mask { pipeline.mask() } else { None },
            background: background.as_ref(),
            scale: pipeline.scale(),
        };
        self.deliver(&view, sinks)
    }

    /// Adds one report to the summary and the sinks.
    fn deliver(&mut self, frame: &FrameView<'_>, sinks: &mut MultiSink) -> Result<()> {
        self.summary.add_frame(frame.report);
        sinks
            .frame(frame)
            .map_err(|e| anyhow::Error::new(Tagged::output(e)))
    }

    /// Hands the final background to the sinks, ends the run in every sink and returns the
    /// summary, or the run's failure.
    fn finish(
        mut self,
        mut pipeline: Pipeline,
        mut sinks: MultiSink,
        started: Instant,
        input: &str,
    ) -> Result<RunSummary> {
        if let Some(bg) = pipeline.background_rgb() {
            if let Err(e) = sinks.final_background(&bg) {
                eprintln!("roadwatch: warning: {}", with_source(&e));
            }
        }
        let remaining = pipeline.finish();
        let summary = &mut self.summary;
        summary.add_tracks(&remaining);
        summary.totals = pipeline.totals();
        summary.stats = pipeline.stats();
        summary.detected = pipeline
            .detector()
            .cast_shadow_summary()
            .into_iter()
            .collect();
        summary.processing_seconds = self.processing.as_secs_f64();
        summary.wall_seconds = started.elapsed().as_secs_f64();
        if summary.frames == 0 && self.failure.is_none() {
            self.failure = Some(anyhow::anyhow!("{input}: no frames could be read"));
        }
        let status = if self.failure.is_none() && !summary.interrupted {
            RunStatus::Complete
        } else {
            RunStatus::Incomplete
        };
        let end = RunEnd {
            status,
            ended_at: now_rfc3339(),
            frames: summary.frames,
            skipped_frames: summary.skipped,
            remaining_tracks: remaining,
            error: self.failure.as_ref().map(|e| format!("{e:#}")),
        };
        sinks.finish(&end).exit(Exit::Output)?;
        if let Some(err) = self.failure {
            // The failure is what matters; a closed stdout must not hide it.
            let _ = print_summary(&self.summary);
            let exit = if is_output_error(&err) {
                Exit::Output
            } else {
                Exit::Input
            };
            return Err(err).exit(exit);
        }
        Ok(self.summary)
    }
}

/// A pipeline error on one frame, naming the input and the frame.
fn frame_error(e: PipelineError, opts: &RunOptions, frame: &SourceFrame) -> anyhow::Error {
    anyhow::Error::new(e).context(format!("{}: frame {}", opts.input, frame.meta.index))
}

/// Whether the error came from an output (a sink), not from the input.
fn is_output_error(e: &anyhow::Error) -> bool {
    e.chain().any(|e| e.downcast_ref::<Tagged>().is_some())
}

/// The error's message and its direct cause: `cannot write PATH: CAUSE`.
fn with_source(e: &SinkError) -> String {
    match std::error::Error::source(e) {
        Some(source) => format!("{e}: {source}"),
        None => e.to_string(),
    }
}

/// Item the decoding thread sends.
type Decoded = Result<Option<SourceFrame>, DecodeError>;

/// Frames decoded ahead on their own thread, through a bounded channel, in the source's order and
/// with its errors unchanged.
pub(crate) struct Decoder {
    rx: Option<std::sync::mpsc::Receiver<Decoded>>,
    handle: Option<std::thread::JoinHandle<()>>,
    done: bool,
}

/// Frames decoded ahead of processing (roadwatch choice: enough to absorb the decoder's jitter;
/// each 1080p frame is 6 MB).
const DECODE_AHEAD_FRAMES: usize = 3;

impl Decoder {
    pub(crate) fn spawn(mut source: Box<dyn FrameSource>) -> Result<Self> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Decoded>(DECODE_AHEAD_FRAMES);
        let handle = std::thread::Builder::new()
            .name("roadwatch-decode".into())
            .spawn(move || {
                loop {
                    let item = source.next_frame();
                    let last = match &item {
                        Ok(None) => true,
                        Ok(Some(_)) => false,
                        Err(e) => !e.is_recoverable(),
                    };
                    if tx.send(item).is_err() || last {
                        break;
                    }
                }
            });
        Ok(Self {
            rx: Some(rx),
            handle: Some(handle.context("cannot start the decoding thread")?),
            done: false,
        })
    }

    /// The source's next item; `Ok(None)` once the stream (or the thread) ended.
    pub(crate) fn next(&mut self) -> Decoded {
        if self.done {
            return Ok(None);
        }
        match self.rx.as_ref().map(|rx| rx.recv()) {
            Some(Ok(item)) => {
                if matches!(&item, Ok(None)) || matches!(&item, Err(e) if !e.is_recoverable()) {
                    self.done = true;
                }
                item
            }
            _ => {
                self.done = true;
                Ok(None)
            }
        }
    }

    /// Stops reading: the thread ends at its next send. Waits for it only if the stream was read
    /// to its end (a live source could block it in a read forever).
    pub(crate) fn finish(&mut self) {
        self.rx = None;
        if let Some(h) = self.handle.take() {
            if self.done {
                let _ = h.join();
            }
        }
    }
}

impl Tagged {
    fn output(e: impl Into<anyhow::Error>) -> Self {
        Tagged {
            exit: Exit::Output,
            inner: e.into(),
        }
    }
}
