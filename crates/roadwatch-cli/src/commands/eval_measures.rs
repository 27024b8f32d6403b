//! `roadwatch eval measures TRUTH RUN` scores a run's traffic measures against a pinhole scene's
//! truth; `roadwatch synth --pinhole` writes such a scene.

use crate::args::{EvalMeasuresArgs, SynthArgs};
use crate::config_file;
use crate::exit::{Exit, WithExit};
use anyhow::{Context, Result};
use roadwatch_io::sink::measures::{MEASURES_JSON, MeasuresFile};
use roadwatch_testkit::measures_eval::score;
use roadwatch_testkit::pinhole::{PinholeConfig, PinholeScene, PinholeTruth, write_pinhole};

fn read_text(path: &std::path::Path) -> Result<String> {
    std::fs::read_to_string(path)
        .with_context(|| format!("cannot read {}", path.display()))
        .exit(Exit::Input)
}

pub fn command(args: &EvalMeasuresArgs) -> Result<Exit> {
    let truth: PinholeTruth = serde_json::from_str(&read_text(&args.truth)?)
        .with_context(|| format!("{}: not a pinhole truth.json", args.truth.display()))
        .exit(Exit::Input)?;
    let path = args.run.join(MEASURES_JSON);
    let run: MeasuresFile = serde_json::from_str(&read_text(&path)?)
        .with_context(|| format!("{}: not a measures.json", path.display()))
        .exit(Exit::Input)?;
    let s = score(&truth, &run.vehicles, &run.intervals)
        .map_err(|m| anyhow::anyhow!("{}: {m}", args.run.display()))
        .exit(Exit::Input)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&s)?);
        return Ok(Exit::Success);
    }
    outln!(
        "vehicles        {} true, {} measured crossings, {} matched",
        s.truth_vehicles,
        s.measured_crossings,
        s.matched
    );
    outln!(
        "mean speed      |error| mean {:.2} km/h, max {:.2} km/h, bias {:+.2} km/h ({} without)",
        s.speed_mean_abs_kmh,
        s.speed_max_abs_kmh,
        s.speed_bias_kmh,
        s.speeds_missing
    );
    outln!(
        "spot speed      |error| mean {:.2} km/h, max {:.2} km/h",
        s.spot_mean_abs_kmh,
        s.spot_max_abs_kmh
    );
    outln!(
        "length          |error| mean {:.2} m, bias {:+.2} m; class accuracy {:.1}%",
        s.length_mean_abs_m,
        s.length_bias_m,
        100.0 * s.class_accuracy
    );
    outln!(
        "headway         |error| median {:.3} s, max {:.3} s ({} headways)",
        s.headway_median_abs_s,
        s.headway_max_abs_s,
        s.headways
    );
    outln!(
        "occupancy       |error| mean {:.2} points, max {:.2} points ({} lane intervals)",
        s.occupancy_mean_abs_pts,
        s.occupancy_max_abs_pts,
        s.occupancy_intervals
    );
    Ok(Exit::Success)
}

/// `roadwatch synth --pinhole OUT`: frames, truth.json and a roadwatch.toml with the line, the
/// calibration points and the truth's interval.
pub fn synth_pinhole(args: &SynthArgs) -> Result<Exit> {
    let mut cfg = PinholeConfig {
        seed: args.seed,
        ..PinholeConfig::default()
    };
    if let Some(f) = args.frames {
        cfg.frames = f.clamp(1, 100_000);
    }
    let scene = PinholeScene::new(cfg);
    write_pinhole(&scene, &args.out)
        .with_context(|| format!("cannot write the scene to {}", args.out.display()))
        .exit(Exit::Output)?;
    let truth = scene.truth();
    let config = truth.pipeline_config();
    let path = args.out.join("roadwatch.toml");
    std::fs::write(&path, config_file::to_toml(&config)?)
        .with_context(|| format!("cannot write {}", path.display()))
        .exit(Exit::Output)?;
    outln!(
        "wrote {} frames, {} vehicles to {} (run it with: roadwatch run {} --fps {} --config {} --out OUT, then roadwatch eval measures {} OUT)",
        scene.frames(),
        truth.vehicles.len(),
        args.out.display(),
        args.out.join("input").display(),
        truth.config.fps,
        path.display(),
        args.out.join("truth.json").display()
    );
    Ok(Exit::Success)
}
