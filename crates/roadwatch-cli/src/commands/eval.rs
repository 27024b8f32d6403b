//! `roadwatch eval`: CDnet change-detection metrics, CLEAR-MOT/IDF1, counting-line counts.

use crate::args::{EvalCdnetArgs, EvalCommand, EvalCountsArgs, EvalMotArgs};
use crate::config_file;
use crate::exit::{Exit, WithExit};
use crate::run_state::RunState;
use anyhow::{Context, Result};
use roadwatch::Crossing;
use roadwatch::FrameMeta;
use roadwatch::components::{Connectivity, RunComponents, label_components};
use roadwatch::eval::cdnet::{Confusion, Metrics, ShadowScore};
use roadwatch::eval::counts::CountTruth;
use roadwatch::eval::mot::{evaluate, parse_mot};
use roadwatch::pipeline::{Pipeline, PipelineConfig, ReplayedImage};
use roadwatch::register::to_frame_coordinates;
use roadwatch::resample::upscale_nearest;
use roadwatch::{LabelMap, Mask};
use roadwatch_io::cdnet::CdnetSequence;
use roadwatch_io::source::DEFAULT_IMAGE_FPS;
use roadwatch_io::store::SqliteReader;
use std::path::Path;
use std::time::{Duration, Instant};

pub fn command(cmd: EvalCommand) -> Result<Exit> {
    match cmd {
        EvalCommand::Cdnet(a) => cdnet(&a),
        EvalCommand::Mot(a) => mot(&a),
        EvalCommand::Counts(a) => counts(&a),
        EvalCommand::Measures(a) => super::eval_measures::command(&a),
    }
}

/// A truth or prediction file, at most [`MAX_TRUTH_BYTES`](crate::files::MAX_TRUTH_BYTES).
fn read(path: &Path) -> Result<String> {
    crate::files::read_text(path, crate::files::MAX_TRUTH_BYTES, "file").exit(Exit::Input)
}

fn cdnet(args: &EvalCdnetArgs) -> Result<Exit> {
    if let Some(n) = args.threads {
        crate::commands::start_threads(n)?;
    }
    let config = config_file::load(args.config.as_deref())?;
    let state = args.masks.as_deref().and_then(RunState::of_output);
    if let Some(s) = &state {
        s.warn();
    }
    let mut total = Confusion::default();
    let mut total_shadow = ShadowScore::default();
    let mut rows = Vec::new();
    let mut comps = RunComponents::new();
    let mut per_object = Vec::new();
    let mut labels = LabelMap::new(1, 1);
    for seq_dir in &args.sequences {
        let seq = CdnetSequence::open(seq_dir).exit(Exit::Input)?;
        let name = seq.name().to_string();
        let mut conf = Confusion::default();
        let mut shadow = ShadowScore::default();
        // The mask's 8-connected components, for the shadow score.
        let mut score_shadow = |mask: &Mask, gt: &[u8], roi: &[u8]| -> Result<()> {
            if labels.size() != mask.size() {
                labels = LabelMap::new(mask.width(), mask.height());
            }
            let n = label_components(mask, &mut labels, Connectivity::Eight, &mut comps)?;
            shadow.add_frame(labels.as_raw(), n, gt, roi, &mut per_object)?;
            Ok(())
        };
        let mut detecting = Duration::ZERO;
        let mut frames = 0u64;
        if let Some(masks) = &args.masks {
            let dir = masks.join(&name);
            let dir = if dir.is_dir() { dir } else { masks.clone() };
            for index in seq.scored_frames() {
                let mask = roadwatch_io::cdnet::read_mask(&dir, index).exit(Exit::Input)?;
                let gt = seq.ground_truth(index).exit(Exit::Input)?;
                conf.add_frame(mask.as_raw(), gt.as_raw(), seq.roi().as_raw())
                    .with_context(|| {
                        format!(
                            "{}: frame {index}: mask, ground truth and ROI sizes differ",
                            seq_dir.display()
                        )
                    })
                    .exit(Exit::Input)?;
                score_shadow(&mask, gt.as_raw(), seq.roi().as_raw()).exit(Exit::Input)?;
                frames += 1;
            }
        } else {
            let seq = &seq;
            detecting = detect_sequence(seq_dir, seq, &config, |index, mask| {
                frames += 1;
                if !seq.is_scored(index) {
                    return Ok(());
                }
                let gt = seq.ground_truth(index).exit(Exit::Input)?;
                conf.add_frame(mask.as_raw(), gt.as_raw(), seq.roi().as_raw())
                    .with_context(|| {
                        format!(
                            "{}: frame {index}: frame, ground truth and ROI sizes differ",
                            seq_dir.display()
                        )
                    })
                    .exit(Exit::Input)?;
                score_shadow(mask, gt.as_raw(), seq.roi().as_raw()).exit(Exit::Input)
            })?;
        }
        let secs = detecting.as_secs_f64();
        total.merge(&conf);
        total_shadow.merge(&shadow);
        let fps = if secs > 0.0 {
            Some(frames as f64 / secs)
        } else {
            None
        };
        rows.push((name, conf.metrics(), fps, shadow));
    }
    let overall = total.metrics();
    if args.json {
        let seqs: Vec<_> = rows
            .iter()
            .map(|(n, m, fps, sh)| {
                serde_json::json!({"sequence": n, "metrics": m, "detection_fps": fps,
                    "shadow": shadow_json(sh)})
            })
            .collect();
        outln!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"sequences": seqs,
                "overall": overall, "overall_shadow": shadow_json(&total_shadow),
                "run_status": state.map(|s| s.status)}))?
        );
    } else {
        outln!(
            "{:<14} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8}",
            "sequence",
            "Recall",
            "Spec",
            "FPR",
            "FNR",
            "PWC",
            "Prec",
            "F",
            "det. fps"
        );
        let line = |n: &str, m: &Metrics, fps: Option<f64>| -> std::io::Result<()> {
            outln!(
                "{:<14} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>7.4} {:>8}",
                n,
                m.recall,
                m.specificity,
                m.fpr,
                m.fnr,
                m.pwc,
                m.precision,
                m.f_measure,
                fps.map(|f| format!("{f:.0}")).unwrap_or_default()
            );
            Ok(())
        };
        for (n, m, fps, _) in &rows {
            line(n, m, *fps)?;
        }
        if rows.len() > 1 {
            line("overall", &overall, None)?;
        }
        outln!();
        outln!("hard shadows (label 50; scored as static above):");
        for (n, _, _, sh) in &rows {
            outln!(
                "{:<14} {:.2}% of shadow pixels marked foreground ({} of {}); {} of {} objects mostly shadow",
                n,
                100.0 * sh.detected_fraction(),
                sh.shadow_detected_px,
                sh.shadow_px,
                sh.shadow_objects,
                sh.objects
            );
        }
    }
    Ok(Exit::Success)
}

/// Detects every frame of `seq` as `roadwatch run` does with `config` (processing scale,
/// registration, the bootstrap replay, the tracks' stopped vehicles), and gives `each` every frame's index and final mask at the
/// input size, in frame order. The frames the bootstrap replay holds come when it detects them
/// again. Returns the time spent detecting (the association is not timed).
fn detect_sequence(
    seq_dir: &Path,
    seq: &CdnetSequence,
    config: &PipelineConfig,
    mut each: impl FnMut(u32, &Mask) -> Result<()>,
) -> Result<Duration> {
    let mut pipeline = Pipeline::new(config.clone()).exit(Exit::Usage)?;
    pipeline.keep_replayed_images();
    let mut held = Vec::new();
    let mut busy = Duration::ZERO;
    let mut size = (0, 0);
    let mut scale = 1;
    // The masks are in the background's coordinates; the ground truth is in each frame's own,
    // which a camera that shook or slid had moved by its shift.
    let deliver = |each: &mut dyn FnMut(u32, &Mask) -> Result<()>,
                   held: &mut Vec<u32>,
                   replayed: Vec<ReplayedImage>,
                   scale,
                   size| {
        held.drain(..).zip(replayed).try_for_each(|(index, r)| {
            let mask = to_frame_coordinates(&r.mask, r.camera_shift);
            each(index, &input_size(mask, scale, size))
        })
    };
    for (position, index) in seq.frames().enumerate() {
        let frame = seq.input(index).exit(Exit::Input)?;
        size = frame.size();
        // The frame's place in the folder and its time, as `run`'s image source gives them (the
        // GA's seeds depend on the index, so the same tracks need the same numbering).
        let meta = FrameMeta {
            index: position as u64,
            pts_seconds: position as f64 / DEFAULT_IMAGE_FPS,
        };
        let t0 = Instant::now();
        let detected = pipeline
            .detect(meta, &frame)
            .with_context(|| format!("{}: frame {index}", seq_dir.display()))
            .exit(Exit::Input)?;
        busy += t0.elapsed();
        scale = detected.scale();
        let is_held = detected.is_held();
        // Associated too, untimed: the tracks the detector reads (the stopped vehicles whose
        // outline `background.stopped_margin` keeps out of the model) are those `run` has.
        pipeline.associate(detected);
        held.push(index);
        if is_held {
            continue;
        }
        let replayed = pipeline.take_replayed_images();
        if !replayed.is_empty() {
            deliver(&mut each, &mut held, replayed, scale, size)?;
        } else if let Some(mask) = pipeline.mask() {
            // The usual frame: its mask is the pipeline's own, copied only when moved or scaled
            // up.
            held.clear();
            let shift = pipeline.camera_shift();
            if shift != (0, 0) {
                each(
                    index,
                    &input_size(to_frame_coordinates(mask, shift), scale, size),
                )?;
            } else if scale <= 1 {
                each(index, mask)?;
            } else {
                each(index, &input_size(mask.clone(), scale, size))?;
            }
        }
    }
    if !held.is_empty() {
        // A sequence shorter than the bootstrap: its frames are detected against their median.
        let t0 = Instant::now();
        pipeline.replay_held();
        busy += t0.elapsed();
        let replayed = pipeline.take_replayed_images();
        deliver(&mut each, &mut held, replayed, scale, size)?;
    }
    Ok(busy)
}

/// A processed-size mask at the input size (nearest neighbour), as the ground truth is.
fn input_size(mask: Mask, scale: u32, (w, h): (u32, u32)) -> Mask {
    if scale <= 1 {
        return mask;
    }
    let mut up = Mask::new(w, h);
    match upscale_nearest(&mask, scale, &mut up) {
        Ok(()) => up,
        Err(_) => mask,
    }
}

/// The shadow score as JSON, with its fraction.
fn shadow_json(s: &ShadowScore) -> serde_json::Value {
    serde_json::json!({
        "shadow_px": s.shadow_px,
        "shadow_detected_px": s.shadow_detected_px,
        "shadow_detected_fraction": s.detected_fraction(),
        "objects": s.objects,
        "shadow_objects": s.shadow_objects,
    })
}

fn mot(args: &EvalMotArgs) -> Result<Exit> {
    let gt = parse_mot(&read(&args.gt)?)
        .with_context(|| format!("{}", args.gt.display()))
        .exit(Exit::Input)?;
    let pred = parse_mot(&read(&args.pred)?)
        .with_context(|| format!("{}", args.pred.display()))
        .exit(Exit::Input)?;
    let state = RunState::of_output(&args.pred);
    if let Some(s) = &state {
        s.warn();
    }
    let m = evaluate(&gt, &pred, args.iou);
    if args.json {
        let mut json = serde_json::to_value(&m)?;
        if let Some(s) = &state {
            json["run_status"] = s.status.into();
        }
        outln!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        out!("{}", m.to_table());
    }
    Ok(Exit::Success)
}

/// Crossings of a run, from its database (last run) or its output folder's crossings.json, and
/// whether the run finished.
fn load_crossings(run: &Path) -> Result<(Vec<Crossing>, RunState)> {
    if run.is_dir() {
        let p = run.join("crossings.json");
        let crossings = serde_json::from_str(&read(&p)?)
            .with_context(|| format!("{}", p.display()))
            .exit(Exit::Input)?;
        return Ok((crossings, RunState::of_folder(run)));
    }
    let store = SqliteReader::open(run).exit(Exit::Input)?;
    let runs = store.runs().exit(Exit::Input)?;
    let last = runs
        .last()
        .with_context(|| format!("{}: the database holds no run", run.display()))
        .exit(Exit::Input)?;
    let crossings = store.crossings(last.id).exit(Exit::Input)?;
    Ok((crossings, RunState::of_row(run, last)))
}

/// Reads a counts truth file: a JSON object with `crossings` (required) and `lines`, nothing else.
fn read_truth(path: &Path) -> Result<CountTruth> {
    let text = read(path)?;
    // serde reads a struct from a JSON array too (by position): `[]` must not be a truth.
    if !text.trim_start().starts_with('{') {
        return Err(anyhow::anyhow!(
            "{}: a counts truth is a JSON object {{\"lines\": ..., \"crossings\": [...]}}",
            path.display()
        ))
        .exit(Exit::Input);
    }
    serde_json::from_str(&text)
        .with_context(|| format!("{}", path.display()))
        .exit(Exit::Input)
}

fn counts(args: &EvalCountsArgs) -> Result<Exit> {
    let truth = read_truth(&args.truth)?;
    let (predicted, state) = load_crossings(&args.run)?;
    state.warn();
    let report = truth.evaluate(&predicted, args.tolerance);
    if args.json {
        let mut json = serde_json::to_value(&report)?;
        json["run_status"] = state.status.into();
        outln!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        out!("{}", report.to_table());
    }
    Ok(Exit::Success)
}
