//! `roadwatch eval measures TRUTH RUN` scores a run's traffic measures against a pinhole scene's
//! truth, or its zones against a junction scene's (a truth with `zones`: the OD matrix, dwell
//! times and occupancy); `roadwatch synth --pinhole` writes a pinhole scene.

use crate::args::{EvalMeasuresArgs, SynthArgs};
use crate::config_file;
use crate::exit::{Exit, WithExit};
use anyhow::{Context, Result};
use roadwatch_io::sink::measures::{MEASURES_JSON, MeasuresFile};
use roadwatch_testkit::junction::{JunctionScene, JunctionTruth, junction_camera, write_junction};
use roadwatch_testkit::measures_eval::score;
use roadwatch_testkit::pinhole::{PinholeConfig, PinholeScene, PinholeTruth, write_pinhole};
use roadwatch_testkit::zones_eval::{ZoneScore, score_zones};

fn read_text(path: &std::path::Path) -> Result<String> {
    std::fs::read_to_string(path)
        .with_context(|| format!("cannot read {}", path.display()))
        .exit(Exit::Input)
}

pub fn command(args: &EvalMeasuresArgs) -> Result<Exit> {
    let text = read_text(&args.truth)?;
    let path = args.run.join(MEASURES_JSON);
    let run: MeasuresFile = serde_json::from_str(&read_text(&path)?)
        .with_context(|| format!("{}: not a measures.json", path.display()))
        .exit(Exit::Input)?;
    let is_junction =
        serde_json::from_str::<serde_json::Value>(&text).is_ok_and(|v| v.get("zones").is_some());
    if is_junction {
        let truth: JunctionTruth = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a junction truth.json", args.truth.display()))
            .exit(Exit::Input)?;
        let Some(zones) = &run.zones else {
            return Err(anyhow::anyhow!(
                "{}: the run has no zones (run the scene with its zones in the config)",
                path.display()
            ))
            .exit(Exit::Input);
        };
        let s = score_zones(&truth, zones)
            .map_err(|m| anyhow::anyhow!("{}: {m}", args.run.display()))
            .exit(Exit::Input)?;
        return print_zones(&s, args.json);
    }
    let truth: PinholeTruth = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a pinhole truth.json", args.truth.display()))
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

fn print_zones(s: &ZoneScore, json: bool) -> Result<Exit> {
    if json {
        outln!("{}", serde_json::to_string_pretty(s)?);
        return Ok(Exit::Success);
    }
    outln!(
        "movements       {} true, {} measured",
        s.truth_movements,
        s.measured_movements
    );
    outln!(
        "OD matrix       {} of {} cells exact, |error| {} ({} over origin and destination only)",
        s.od_cells_exact,
        s.od_cells,
        s.od_abs_error,
        s.od_abs_error_any_class
    );
    outln!(
        "visits          {} true, {} measured, {} matched",
        s.truth_visits,
        s.measured_visits,
        s.matched_visits
    );
    outln!(
        "dwell           |error| mean {:.3} s, max {:.3} s; entry |error| mean {:.3} s",
        s.dwell_mean_abs_s,
        s.dwell_max_abs_s,
        s.enter_mean_abs_s
    );
    outln!(
        "occupancy       |error| mean {:.2} points, max {:.2} points ({} zone intervals)",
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

/// `roadwatch synth --junction OUT`: frames, truth.json and a roadwatch.toml with the zones, the
/// calibration points and the truth's interval.
pub fn synth_junction(args: &SynthArgs) -> Result<Exit> {
    let mut cfg = junction_camera(args.seed);
    if let Some(f) = args.frames {
        cfg.frames = f.clamp(1, 100_000);
    }
    let scene = JunctionScene::new(cfg);
    write_junction(&scene, &args.out)
        .with_context(|| format!("cannot write the scene to {}", args.out.display()))
        .exit(Exit::Output)?;
    let truth = scene.truth();
    let path = args.out.join("roadwatch.toml");
    std::fs::write(&path, config_file::to_toml(&truth.pipeline_config())?)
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
