//! `roadwatch run`: source -> pipeline -> sinks, with progress, Ctrl-C handling and a summary.

use crate::args::{RenderKind, RunArgs};
use crate::config_file;
use crate::exit::{Exit, WithExit};
use crate::summary::{RunSummary, print_summary};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use roadwatch::pipeline::{DetectedFrame, Pipeline, PipelineConfig, PipelineError};
use roadwatch::resample::{upscale_nearest, upscale_rgb_nearest};
use roadwatch::{FrameReport, Mask, RgbFrame};
use roadwatch_io::render::{Annotator, FrameWriter, Mp4Writer, PngSequenceWriter};
use roadwatch_io::sink::export::CsvJsonSink;
use roadwatch_io::sink::sqlite::SqliteStore;
use roadwatch_io::sink::{MultiSink, RunEnd, RunInfo, RunStatus, Sink};
use roadwatch_io::source::{
    DecodeError, FrameSource, SourceFrame, SourceOptions, open_source_with,
};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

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
        rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build_global()
            .ok();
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
    let source: Box<dyn FrameSource> = open_source_with(
        &opts.input,
        &SourceOptions {
            image_fps: opts.fps,
        },
    )
    .map_err(anyhow::Error::new)
    .exit(Exit::Input)?;
    let info = source.info().clone();
    create_out_dir(&opts.out)?;
    let db_path = opts
        .db
        .clone()
        .unwrap_or_else(|| opts.out.join("roadwatch.db"));
    let mut pipeline = Pipeline::new(config.clone())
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

    let store = SqliteStore::create(&db_path).exit(Exit::Output)?;
    let exports = CsvJsonSink::create(&opts.out).exit(Exit::Output)?;
    let mut sinks = MultiSink(vec![Box::new(store), Box::new(exports)]);
    let run_info = RunInfo {
        input: opts.input.clone(),
        config_json: serde_json::to_string(&config)?,
        version: env!("CARGO_PKG_VERSION").to_string(),
        started_at: now_rfc3339(),
        width: info.width,
        height: info.height,
        fps: info.fps,
        lines: config.counting.lines.clone(),
    };
    sinks.begin(&run_info).exit(Exit::Output)?;

    let mut writer: Option<Box<dyn FrameWriter>> = match opts.render {
        None => None,
        Some(RenderKind::Png) => Some(Box::new(
            PngSequenceWriter::new(opts.out.join("annotated")).exit(Exit::Output)?,
        )),
        Some(RenderKind::Mp4) => None, // created at the first frame, when the composed size is known
    };
    let mut annotator = opts
        .render
        .map(|_| Annotator::new(config.counting.lines.clone(), 30));
    let masks_dir = opts.out.join("masks");
    if opts.masks {
        std::fs::create_dir_all(&masks_dir)
            .with_context(|| format!("cannot create {}", masks_dir.display()))
            .exit(Exit::Output)?;
    }

    let bar = if opts.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(info.frame_count.unwrap_or(0))
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} frames {per_sec} ETA {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let interrupted = interrupt_flag();
    let mut summary = RunSummary::new(&opts.input, &opts.out, &db_path);
    let mut failure: Option<anyhow::Error> = None;
    let mut processing = std::time::Duration::ZERO;
    // Rendering and mask files need the detector's images of the frame being reported, so they
    // process one frame at a time; otherwise detection of frame t + 1 overlaps the association of
    // frame t (identical reports).
    let overlap = opts.render.is_none() && !opts.masks;
    let mut pending: Option<DetectedFrame> = None;
    // Frames handed to the pipeline successfully (with `overlap`, one more than reported).
    let mut processed = 0u64;
    let mut frames = Decoder::spawn(source).exit(Exit::Input)?;

    loop {
        if interrupted.load(Ordering::SeqCst) {
            summary.interrupted = true;
            break;
        }
        if opts.max_frames.is_some_and(|m| processed >= m) {
            break;
        }
        let frame = match frames.next() {
            Ok(Some(f)) => f,
            Ok(None) => break,
            Err(e) if e.is_recoverable() => {
                bar.suspend(|| eprintln!("roadwatch: warning: {e}; frame skipped"));
                summary.skipped += 1;
                let index = match &e {
                    DecodeError::CorruptFrame { index, .. } => *index,
                    _ => processed + summary.skipped,
                };
                sinks
                    .skipped_frame(index, &e.to_string())
                    .exit(Exit::Output)?;
                continue;
            }
            Err(e) => {
                failure = Some(anyhow::Error::new(e));
                break;
            }
        };
        let t0 = Instant::now();
        let frame_error = |e: PipelineError| {
            anyhow::Error::new(e).context(format!("{}: frame {}", opts.input, frame.meta.index))
        };
        if overlap {
            let (report, detected) =
                pipeline.process_overlapped(pending.take(), frame.meta, &frame.image);
            processing += t0.elapsed();
            if let Some(report) = report {
                if let Err(e) = deliver(&report, &mut summary, &mut sinks) {
                    failure = Some(e);
                    break;
                }
            }
            match detected {
                Ok(d) => pending = Some(d),
                Err(e) => {
                    failure = Some(frame_error(e));
                    break;
                }
            }
            processed += 1;
            bar.inc(1);
            continue;
        }
        let report = match pipeline.process(frame.meta, &frame.image) {
            Ok(r) => r,
            Err(e) => {
                failure = Some(frame_error(e));
                break;
            }
        };
        processing += t0.elapsed();
        processed += 1;
        if let Err(e) = deliver(&report, &mut summary, &mut sinks) {
            failure = Some(e);
            break;
        }
        if opts.masks {
            if let Some(mask) = pipeline.mask() {
                let path = masks_dir.join(format!("bin{:06}.png", frame.meta.index + 1));
                write_mask_png(&path, &upscaled_mask(mask, pipeline.scale(), &frame.image))
                    .exit(Exit::Output)?;
            }
        }
        if let Some(annotator) = annotator.as_mut() {
            let Some(mask) = pipeline.mask() else {
                continue;
            };
            let scale = pipeline.scale();
            let mask = upscaled_mask(mask, scale, &frame.image);
            let background = match pipeline.background_rgb() {
                Some(bg) if scale > 1 => {
                    let mut up = RgbFrame::new(frame.image.width(), frame.image.height());
                    upscale_rgb_nearest(&bg, scale, &mut up).exit(Exit::Output)?;
                    up
                }
                Some(bg) => bg,
                None => frame.image.clone(),
            };
            let composed = annotator
                .annotate(&frame.image, &background, &mask, &report)
                .exit(Exit::Output)?;
            if writer.is_none() {
                let path = opts.out.join("annotated.mp4");
                let fps = info.fps.unwrap_or(opts.fps);
                writer = Some(Box::new(
                    Mp4Writer::create(&path, composed.width(), composed.height(), fps)
                        .exit(Exit::Output)?,
                ));
            }
            if let Some(w) = writer.as_mut() {
                w.write(&composed).exit(Exit::Output)?;
            }
        }
        bar.inc(1);
    }
    // The last frame detected ahead; not after a storage failure (nothing more is stored then).
    if let Some(d) = pending.take() {
        let stored_ok = failure
            .as_ref()
            .is_none_or(|e| !e.chain().any(|e| e.downcast_ref::<Tagged>().is_some()));
        if stored_ok {
            let t0 = Instant::now();
            let report = pipeline.associate(d);
            processing += t0.elapsed();
            if let Err(e) = deliver(&report, &mut summary, &mut sinks) {
                failure.get_or_insert(e);
            }
        }
    }
    frames.finish();
    bar.finish_and_clear();

    if let Some(bg) = pipeline.background_rgb() {
        let path = opts.out.join("background.png");
        if let Some(img) = image::RgbImage::from_raw(bg.width(), bg.height(), bg.into_raw()) {
            if let Err(e) = img.save(&path) {
                eprintln!("roadwatch: warning: cannot write {}: {e}", path.display());
            }
        }
    }
    let remaining = pipeline.finish();
    summary.add_tracks(&remaining);
    summary.totals = pipeline.totals();
    summary.stats = pipeline.stats();
    summary.processing_seconds = processing.as_secs_f64();
    summary.wall_seconds = started.elapsed().as_secs_f64();
    if summary.frames == 0 && failure.is_none() {
        failure = Some(anyhow::anyhow!("{}: no frames could be read", opts.input));
    }
    let status = if failure.is_none() && !summary.interrupted {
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
        error: failure.as_ref().map(|e| format!("{e:#}")),
    };
    if let Some(w) = writer.as_mut() {
        w.finish().exit(Exit::Output)?;
    }
    sinks.finish(&end).exit(Exit::Output)?;
    if let Some(err) = failure {
        // The failure is what matters; a closed stdout must not hide it.
        let _ = print_summary(&summary);
        let exit = if err.chain().any(|e| e.downcast_ref::<Tagged>().is_some()) {
            Exit::Output
        } else {
            Exit::Input
        };
        return Err(err).exit(exit);
    }
    Ok(summary)
}

use crate::exit::Tagged;

/// Adds one report to the summary and the sinks.
fn deliver(
    report: &FrameReport,
    summary: &mut RunSummary,
    sinks: &mut MultiSink,
) -> Result<(), anyhow::Error> {
    summary.add_frame(report);
    sinks
        .frame(report)
        .map_err(|e| anyhow::Error::new(Tagged::output(e)))
}

/// A processed-size mask at the input frame's size (nearest neighbour), for display and files.
fn upscaled_mask(mask: &Mask, scale: u32, frame: &RgbFrame) -> Mask {
    if scale <= 1 {
        return mask.clone();
    }
    let mut up = Mask::new(frame.width(), frame.height());
    // The input is `scale` times the mask plus a remainder below `scale`, so this cannot fail.
    if upscale_nearest(mask, scale, &mut up).is_err() {
        return mask.clone();
    }
    up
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

fn write_mask_png(path: &Path, mask: &roadwatch::Mask) -> Result<()> {
    let data: Vec<u8> = mask
        .as_raw()
        .iter()
        .map(|&v| if v != 0 { 255 } else { 0 })
        .collect();
    let img = image::GrayImage::from_raw(mask.width(), mask.height(), data)
        .context("mask buffer has the wrong size")?;
    img.save(path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}
