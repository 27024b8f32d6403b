//! `roadwatch synth` writes a synthetic scene; `roadwatch demo` writes one, runs the pipeline on it
//! and scores the run against the scene's truth.

use crate::args::{DemoArgs, SceneModeArg, SynthArgs};
use crate::commands::run::{RunOptions, execute};
use crate::config_file;
use crate::exit::{Exit, WithExit};
use crate::summary::print_summary;
use anyhow::{Context, Result};
use roadwatch::eval::counts::CountTruth;
use roadwatch::eval::mot::{evaluate, parse_mot};
use roadwatch::pipeline::PipelineConfig;
use roadwatch_testkit::{Scene, SceneConfig, SceneMode, write_scene};
use std::path::Path;

fn scene_config(seed: u64, mode: SceneModeArg) -> SceneConfig {
    SceneConfig {
        seed,
        mode: match mode {
            SceneModeArg::Separated => SceneMode::Separated,
            SceneModeArg::Overtaking => SceneMode::Overtaking,
        },
        ..SceneConfig::default()
    }
}

/// Writes the scene and a roadwatch.toml holding its counting lines; returns that config.
fn write_with_config(scene: &Scene, dir: &Path) -> Result<PipelineConfig> {
    write_scene(scene, dir)
        .with_context(|| format!("cannot write the scene to {}", dir.display()))
        .exit(Exit::Output)?;
    let mut config = PipelineConfig::default();
    config.counting.lines = scene.counting_lines();
    // The scene's true crossings are those of the box centres.
    config.counting.reference_point = roadwatch::count::ReferencePoint::Centroid;
    let path = dir.join("roadwatch.toml");
    std::fs::write(&path, config_file::to_toml(&config)?)
        .with_context(|| format!("cannot write {}", path.display()))
        .exit(Exit::Output)?;
    Ok(config)
}

pub fn synth(args: &SynthArgs) -> Result<Exit> {
    if args.junction {
        return super::eval_measures::synth_junction(args);
    }
    if args.pinhole {
        return super::eval_measures::synth_pinhole(args);
    }
    let mut cfg = scene_config(args.seed, args.mode);
    if let Some(f) = args.frames {
        cfg.frames = f;
    }
    if let Some(v) = args.vehicles {
        cfg.vehicles = v;
    }
    if let Some(l) = args.lanes {
        cfg.lanes = l;
    }
    let scene = Scene::new(cfg).exit(Exit::Usage)?;
    write_with_config(&scene, &args.out)?;
    outln!(
        "wrote {} frames, {} true crossings to {} (run it with: roadwatch run {} --config {})",
        scene.config().frames,
        scene.crossings().len(),
        args.out.display(),
        args.out.join("input").display(),
        args.out.join("roadwatch.toml").display()
    );
    Ok(Exit::Success)
}

pub fn demo(args: &DemoArgs) -> Result<Exit> {
    let scene = Scene::new(scene_config(args.seed, args.mode)).exit(Exit::Usage)?;
    let scene_dir = args.out.join("scene");
    let config = write_with_config(&scene, &scene_dir)?;
    outln!(
        "synthetic scene: {} frames, seed {}, written to {}",
        scene.config().frames,
        args.seed,
        scene_dir.display()
    );
    let opts = RunOptions {
        input: scene_dir.join("input").display().to_string(),
        open_as: None,
        out: args.out.join("run"),
        db: None,
        fps: scene.config().fps as f64,
        max_frames: None,
        render: None,
        masks: false,
        quiet: args.quiet,
        job: None,
        live: None,
        reconnect: Default::default(),
        retention: Default::default(),
    };
    let summary = execute(config, &opts)?;
    print_summary(&summary)?;

    let truth: CountTruth = serde_json::from_str(&scene.crossings_json())?;
    let crossings_path = opts.out.join("crossings.json");
    let predicted: Vec<roadwatch::Crossing> = serde_json::from_str(
        &std::fs::read_to_string(&crossings_path)
            .with_context(|| format!("cannot read {}", crossings_path.display()))?,
    )?;
    let counts = truth.evaluate(&predicted, 5);
    outln!(
        "\ncounts against the truth (event tolerance ±5 frames)\n{}",
        counts.to_table()
    );
    let gt = parse_mot(&scene.mot_text())?;
    let pred_path = opts.out.join("tracks_mot.txt");
    let pred = parse_mot(
        &std::fs::read_to_string(&pred_path)
            .with_context(|| format!("cannot read {}", pred_path.display()))?,
    )?;
    let mot = evaluate(&gt, &pred, 0.5);
    outln!("tracking against the truth (IoU 0.5)\n{}", mot.to_table());
    Ok(summary.exit())
}
