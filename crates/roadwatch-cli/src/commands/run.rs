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
use roadwatch::RgbFrame;
use roadwatch::measures::MeasureContext;
use roadwatch::pipeline::{DetectedFrame, Pipeline, PipelineConfig, PipelineError, ReplayedImage};
use roadwatch::records::FrameReport;
use roadwatch::resample::upscale_rgb_nearest;
use roadwatch::zones::ZoneContext;
use roadwatch_io::sink::{
    BackgroundPngSink, CsvJsonSink, FrameView, MaskPngSink, MeasuresSink, MultiSink, RunEnd,
    RunInfo, RunStatus, Sink, SinkError,
};
use roadwatch_io::source::{
    DecodeError, FfmpegPrograms, FrameSource, LiveConfig, LiveEvent, LiveMonitor, LiveSource,
    SourceFrame, SourceInfo, SourceOptions, is_stream_input, open_source_with,
};
use roadwatch_io::store::Retention;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Everything `run` needs besides the config.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The input as the run is called (stored, printed).
    pub input: String,
    /// What is opened instead of `input`, if not `input` itself (a UTF-8 alias of a path that is
    /// not UTF-8; see `input_path`).
    pub open_as: Option<String>,
    pub out: PathBuf,
    pub db: Option<PathBuf>,
    pub fps: f64,
    pub max_frames: Option<u64>,
    pub render: Option<RenderKind>,
    pub masks: bool,
    pub quiet: bool,
    /// The job of the queue this run is for (`roadwatch worker --queue`), if any.
    pub job: Option<roadwatch_io::queue::JobFence>,
    /// `--http`: the live state the server shows, fed by a live sink.
    pub live: Option<Arc<roadwatch_io::sink::LiveState>>,
    /// `[live]`: how a stream input reconnects.
    pub reconnect: LiveConfig,
    /// `[store]`: how long per-frame rows are kept (before the defaults by input kind).
    pub retention: Retention,
}

/// `roadwatch run` entry point.
pub fn command(args: &RunArgs) -> Result<Exit> {
    if let Some(n) = args.threads {
        crate::commands::start_threads(n)?;
    }
    let config = config_file::load(args.config.as_deref())?;
    let sections = config_file::load_run_sections(args.config.as_deref())?;
    let input = crate::input_path::Input::new(&args.input).exit(Exit::Input)?;
    // Started before the input is opened (a live source may block until it delivers).
    let server = super::serve::start_for_run(&args.live)?;
    let opts = RunOptions {
        input: input.name.clone(),
        open_as: Some(input.open_as.clone()).filter(|a| *a != input.name),
        out: args.out.clone(),
        db: args.db.clone(),
        fps: args.fps,
        max_frames: args.max_frames,
        render: args.render,
        masks: args.masks,
        quiet: args.quiet,
        job: None,
        live: server.as_ref().map(|s| s.live.clone()),
        reconnect: sections.live,
        retention: sections.store,
    };
    let summary = execute(config, &opts)?;
    // A closed stdout loses the summary, not the run's exit code (its results are stored).
    match print_summary(&summary) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => return Err(e.into()),
        _ => {}
    }
    Ok(summary.exit())
}

fn now_rfc3339() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}

/// The flag of [`interrupt_flag`], once its handler is installed.
static INTERRUPT: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();

/// Set by SIGINT (Ctrl-C), SIGTERM and SIGHUP (ctrlc's `termination` feature): the run stops
/// after the frame in hand, writes its exports, is marked incomplete and exits 130. Installed
/// before the input is opened, so a service manager's stop is never the default (fatal) action.
fn interrupt_flag() -> Arc<AtomicBool> {
    INTERRUPT
        .get_or_init(|| {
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
    interrupt_flag();
    let (source, live) = open_input(opts)?;
    let info = source.info().clone();
    create_out_dir(&opts.out)?;
    let db_path = opts
        .db
        .clone()
        .unwrap_or_else(|| opts.out.join("roadwatch.db"));
    let mut pipeline = build_pipeline(&config, &info, opts)?;
    let measures = measure_context(&config, &info, opts)?;
    let zones = config
        .zone_context((info.width, info.height))
        .with_context(|| {
            format!(
                "zones do not fit the {}x{} frames of {}",
                info.width, info.height, opts.input
            )
        })
        .exit(Exit::Usage)?;
    let mut sinks = build_sinks(opts, &db_path, measures, zones, live.is_some())?;
    sinks
        .begin(&run_info(&config, &info, opts)?)
        .exit(Exit::Output)?;
    let bar = progress_bar(opts.quiet, info.frame_count);
    let shown_db = super::store::shown(&db_path);
    let mut run = RunLoop::new(RunSummary::new(&opts.input, &opts.out, &shown_db));
    run.live = live;
    let mut frames = Decoder::spawn(source).exit(Exit::Input)?;
    run.drive(&mut pipeline, &mut sinks, &mut frames, opts, &bar)?;
    frames.finish();
    bar.finish_and_clear();
    run.summary.concealed = frames.concealed();
    if run.summary.concealed > 0 {
        errln!(
            "roadwatch: warning: {}: {} frames were repaired by the decoder's error concealment \
             (damaged data in the stream); they are processed, with some pixels estimated",
            opts.input,
            run.summary.concealed
        );
    }
    run.finish(pipeline, sinks, started, &opts.input)
}

/// The input's source; a stream input (URL, device) is a [`LiveSource`] that reconnects, with
/// the monitor of its gaps.
fn open_input(opts: &RunOptions) -> Result<(Box<dyn FrameSource>, Option<LiveMonitor>)> {
    let name = opts.open_as.as_deref().unwrap_or(&opts.input);
    if is_stream_input(name) {
        let quiet = opts.quiet;
        let input = opts.input.clone();
        let page = opts.live.clone();
        let source = LiveSource::open(name, &FfmpegPrograms::from_env(), &opts.reconnect)
            .map_err(anyhow::Error::new)
            .exit(Exit::Input)?
            .with_notify(Box::new(move |e| {
                if let (LiveEvent::Resumed(_), Some(page)) = (e, &page) {
                    page.record_reconnect();
                }
                if !quiet {
                    errln!("roadwatch: warning: {input}: {}", live_message(e));
                }
            }));
        let monitor = source.monitor();
        return Ok((Box::new(source), Some(monitor)));
    }
    let source = open_source_with(
        name,
        &SourceOptions {
            image_fps: opts.fps,
        },
    )
    .map_err(anyhow::Error::new)
    .exit(Exit::Input)?;
    Ok((source, None))
}

/// A live stream's event as a warning line.
fn live_message(e: &LiveEvent<'_>) -> String {
    match e {
        LiveEvent::Lost { frame, reason } => {
            format!("stream lost after frame {frame}: {reason}; reconnecting")
        }
        LiveEvent::AttemptFailed {
            attempt,
            why,
            retry_in,
        } => format!(
            "reconnection attempt {attempt} failed: {why}; next in {:.1} s",
            retry_in.as_secs_f64()
        ),
        LiveEvent::Resumed(g) => format!(
            "stream back at frame {} after {:.1} s ({} attempts)",
            g.start_frame, g.duration_s, g.attempts
        ),
    }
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

/// Every output of the run, in the order they receive each call: the CSV/JSON exports, the
/// traffic measures' exports, the mask PNGs, the annotated video, the final background PNG, the
/// SQLite store. The exports come first because they lock the output folder (a second run on it
/// is refused before it writes anything); the store comes last so that it finishes last,
/// recording any failure of the others.
fn build_sinks(
    opts: &RunOptions,
    db_path: &Path,
    measures: MeasureContext,
    zones: Option<ZoneContext>,
    live: bool,
) -> Result<MultiSink> {
    // Checked first: a build without rendering refuses `--render` before creating any file.
    let render = opts
        .render
        .map(|kind| render_sink(kind, opts))
        .transpose()?;
    let mut sinks = MultiSink::new();
    sinks.push(Box::new(CsvJsonSink::create(&opts.out).exit(Exit::Output)?));
    sinks.push(Box::new(
        MeasuresSink::new(&opts.out, measures.clone()).with_zones(zones.clone()),
    ));
    let store = super::store::open_store(
        db_path,
        measures,
        zones,
        opts.retention.resolved(live),
        opts.job.as_ref(),
    )?;
    if opts.masks {
        let masks = MaskPngSink::create(opts.out.join("masks")).exit(Exit::Output)?;
        sinks.push(Box::new(masks));
    }
    if let Some(render) = render {
        sinks.push(render);
    }
    if let Some(live) = &opts.live {
        sinks.push(Box::new(roadwatch_io::sink::LiveSink::new(live.clone())));
    }
    sinks.push(Box::new(BackgroundPngSink::new(
        opts.out.join("background.png"),
    )));
    sinks.push(store);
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

/// The traffic measures' context; a point calibration's reprojection error is reported on
/// stderr (unless quiet).
fn measure_context(
    config: &PipelineConfig,
    info: &SourceInfo,
    opts: &RunOptions,
) -> Result<MeasureContext> {
    let ctx = config
        .measure_context((info.width, info.height))
        .with_context(|| "invalid config")
        .exit(Exit::Usage)?;
    if let (Some(g), false) = (
        ctx.calibration.as_ref().and_then(|c| c.ground()),
        opts.quiet,
    ) {
        errln!(
            "calibration: {} points, reprojection error mean {:.2} px, max {:.2} px",
            config.calibration.points.len(),
            g.mean_error_px,
            g.max_error_px
        );
    }
    Ok(ctx)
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
    /// Index the next frame should have: one past the last frame read or skipped.
    next_index: u64,
    /// Frames recorded as skipped because the source passed over them; one the source reports
    /// as corrupt later (out of order) is not recorded twice.
    gap_filled: std::collections::BTreeSet<u64>,
    /// A live input's gaps, recorded as they close.
    live: Option<LiveMonitor>,
    /// The input size of the frames (for the bootstrap replay's images).
    input_size: (u32, u32),
}

impl RunLoop {
    fn new(summary: RunSummary) -> Self {
        RunLoop {
            summary,
            failure: None,
            processing: Duration::ZERO,
            processed: 0,
            next_index: 0,
            gap_filled: std::collections::BTreeSet::new(),
            live: None,
            input_size: (0, 0),
        }
    }

    /// Hands the live input's closed gaps (and with `open`, the one in progress) to the sinks.
    fn record_gaps(&mut self, sinks: &mut MultiSink, open: bool) -> Result<()> {
        let Some(monitor) = &self.live else {
            return Ok(());
        };
        let mut gaps = monitor.take_closed();
        gaps.extend(monitor.open_gap().filter(|_| open));
        for gap in &gaps {
            sinks
                .gap(gap)
                .map_err(|e| anyhow::Error::new(Tagged::output(e)))?;
        }
        Ok(())
    }

    /// Records frame `index` as skipped in the summary and the sinks.
    fn skip(&mut self, sinks: &mut MultiSink, index: u64, reason: &str) -> Result<()> {
        self.summary.skipped += 1;
        self.next_index = self.next_index.max(index + 1);
        sinks
            .skipped_frame(index, reason)
            .map_err(|e| anyhow::Error::new(Tagged::output(e)))
    }

    /// Records the frames between the last one seen and `index` (the next one read) as skipped.
    fn skip_gap(&mut self, sinks: &mut MultiSink, index: u64) -> Result<()> {
        for missing in self.next_index..index {
            self.skip(
                sinks,
                missing,
                "not decoded: lost in a corrupt part of the stream",
            )?;
            self.gap_filled.insert(missing);
        }
        // Out-of-order reports come within a few frames (the decoder's reordering window).
        if self.gap_filled.len() > 4096 {
            self.gap_filled = self.gap_filled.split_off(&index.saturating_sub(256));
        }
        self.next_index = self.next_index.max(index + 1);
        Ok(())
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
        if needs.image || needs.mask {
            pipeline.keep_replayed_images();
        }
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
                Ok(Some(f)) => {
                    // Frames the source passed over without a word (lost in a corrupt stretch)
                    // are recorded as skipped: every index is either stored or skipped.
                    if let Err(e) = self
                        .skip_gap(sinks, f.meta.index)
                        .and_then(|()| self.record_gaps(sinks, false))
                    {
                        self.failure = Some(e);
                        break;
                    }
                    f
                }
                Ok(None) => {
                    // A source stalled in a read (a live stream) gives way to a signal.
                    if interrupted.load(Ordering::SeqCst) {
                        self.summary.interrupted = true;
                    }
                    break;
                }
                Err(e) if e.is_recoverable() => {
                    bar.suspend(|| errln!("roadwatch: warning: {e}; frame skipped"));
                    let index = match &e {
                        DecodeError::CorruptFrame { index, .. } => *index,
                        _ => self.next_index,
                    };
                    if self.gap_filled.remove(&index) {
                        continue;
                    }
                    if let Err(e) = self.skip(sinks, index, &e.to_string()) {
                        self.failure = Some(e);
                        break;
                    }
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
                if let Err(e) = self.deliver_all(report, sinks) {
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
            self.deliver_all(report, sinks)?;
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
        let mut report = pipeline
            .process(frame.meta, &frame.image)
            .map_err(|e| frame_error(e, opts, frame))?;
        self.processing += t0.elapsed();
        self.processed += 1;
        let needs = sinks.needs();
        let replayed = std::mem::take(&mut report.replayed);
        if !replayed.is_empty() {
            let images = pipeline.take_replayed_images();
            self.deliver_replayed(replayed, &images, sinks, pipeline.scale())?;
        }
        self.input_size = frame.image.size();
        if report.held {
            // Reported with the bootstrap's last frame.
            return Ok(());
        }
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
            camera_shift: camera_shift_at_input(pipeline),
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

    /// Delivers the reports of every frame `report` carries, without images (a frame held by
    /// the bootstrap replay delivers nothing: its report comes with the bootstrap's last frame).
    fn deliver_all(&mut self, report: FrameReport, sinks: &mut MultiSink) -> Result<()> {
        for r in report.into_frames() {
            self.deliver(&FrameView::of(&r), sinks)?;
        }
        Ok(())
    }

    /// Delivers the reports of the frames the bootstrap replay held, in order, each with its
    /// image and mask if the pipeline kept them (`images`, in the same order; the images are
    /// upscaled from the processing scale to the input size).
    fn deliver_replayed(
        &mut self,
        replayed: Vec<FrameReport>,
        images: &[ReplayedImage],
        sinks: &mut MultiSink,
        scale: u32,
    ) -> Result<()> {
        let size = self.input_size;
        let mut up = None;
        for (k, r) in replayed.iter().enumerate() {
            let held = images.get(k);
            let image = match held {
                Some(r) if scale > 1 => {
                    let up = up.get_or_insert_with(|| RgbFrame::new(size.0, size.1));
                    upscale_rgb_nearest(&r.image, scale, up)?;
                    Some(&*up)
                }
                Some(r) => Some(&r.image),
                None => None,
            };
            let view = FrameView {
                report: r,
                image,
                mask: held.map(|r| &r.mask),
                background: None,
                scale,
                // The replayed images are aligned to the background already.
                camera_shift: (0, 0),
            };
            self.deliver(&view, sinks)?;
        }
        Ok(())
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
        // A stream shorter than the bootstrap replay: its held frames are detected and reported
        // now (not after a storage failure: nothing more is stored then).
        if self.failure.as_ref().is_none_or(|e| !is_output_error(e)) {
            let t0 = Instant::now();
            let replayed = pipeline.replay_held();
            self.processing += t0.elapsed();
            if let Some(mut report) = replayed {
                let mut frames = std::mem::take(&mut report.replayed);
                frames.push(report);
                let images = pipeline.take_replayed_images();
                let scale = pipeline.scale();
                let delivered = self.deliver_replayed(frames, &images, &mut sinks, scale);
                if let Err(e) = delivered {
                    self.failure.get_or_insert(e);
                }
            }
        }
        if let Some(bg) = pipeline.background_rgb() {
            if let Err(e) = sinks.final_background(&bg) {
                errln!("roadwatch: warning: {}", with_source(&e));
            }
        }
        if let Err(e) = self.record_gaps(&mut sinks, true) {
            errln!("roadwatch: warning: {e:#}");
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
            .chain(pipeline.detector().soft_shadow_summary())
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
            error: self.failure.as_ref().map(crate::exit::message),
        };
        let finished = sinks.finish(&end);
        if let Some(err) = self.failure {
            // The run's first failure is the one reported; a later one at finish is a warning.
            if let Err(e) = &finished {
                errln!("roadwatch: warning: {}", with_source(e));
            }
            // The failure is what matters; a closed stdout must not hide it.
            let _ = print_summary(&self.summary);
            let exit = if is_output_error(&err) {
                Exit::Output
            } else {
                Exit::Input
            };
            return Err(err).exit(exit);
        }
        finished.exit(Exit::Output)?;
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
    /// The source's count of concealed frames, as of its last frame.
    concealed: Arc<std::sync::atomic::AtomicU64>,
    handle: Option<std::thread::JoinHandle<()>>,
    done: bool,
}

/// How often a wait for the next frame looks at the interrupt flag.
const SIGNAL_POLL: Duration = Duration::from_millis(100);

/// Frames decoded ahead of processing (roadwatch choice: enough to absorb the decoder's jitter;
/// each 1080p frame is 6 MB).
const DECODE_AHEAD_FRAMES: usize = 3;

impl Decoder {
    pub(crate) fn spawn(mut source: Box<dyn FrameSource>) -> Result<Self> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Decoded>(DECODE_AHEAD_FRAMES);
        let concealed = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let count = concealed.clone();
        let handle = std::thread::Builder::new()
            .name("roadwatch-decode".into())
            .spawn(move || {
                loop {
                    let item = source.next_frame();
                    count.store(source.concealed_frames(), Ordering::SeqCst);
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
            concealed,
            handle: Some(handle.context("cannot start the decoding thread")?),
            done: false,
        })
    }

    /// The source's next item; `Ok(None)` once the stream (or the thread) ended, or when a
    /// signal came while waiting for it (a stalled live source must not delay a stop).
    pub(crate) fn next(&mut self) -> Decoded {
        use std::sync::mpsc::RecvTimeoutError;
        if self.done {
            return Ok(None);
        }
        // Only where `run` installed the handler (not in `bench`, where Ctrl-C kills).
        let interrupted = || INTERRUPT.get().is_some_and(|f| f.load(Ordering::SeqCst));
        let received = self.rx.as_ref().map(|rx| {
            loop {
                match rx.recv_timeout(SIGNAL_POLL) {
                    Err(RecvTimeoutError::Timeout) if interrupted() => {
                        return Err(RecvTimeoutError::Timeout);
                    }
                    Err(RecvTimeoutError::Timeout) => continue,
                    other => return other,
                }
            }
        });
        match received {
            Some(Err(RecvTimeoutError::Timeout)) => Ok(None),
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

    /// Frames the source repaired by error concealment, among those decoded so far.
    pub(crate) fn concealed(&self) -> u64 {
        self.concealed.load(Ordering::SeqCst)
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

/// The last frame's camera shift at the input size (`Pipeline::camera_shift` is in processed
/// pixels).
fn camera_shift_at_input(pipeline: &Pipeline) -> (i32, i32) {
    let (dx, dy) = pipeline.camera_shift();
    let f = pipeline.scale() as i32;
    (dx * f, dy * f)
}
