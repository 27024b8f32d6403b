//! Writes a synthetic scene and prints a summary: `make_scene DIR [SEED]
//! [separated|overtaking|CONDITION]`, `CONDITION` a generalisation condition by name as the
//! suite prints it (`Platoon`, `Queue`, ...).

use roadwatch_testkit::{Condition, Scene, SceneConfig, SceneMode, write_scene};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let Some(dir) = args.next().map(PathBuf::from) else {
        eprintln!("usage: make_scene DIR [SEED] [separated|overtaking|CONDITION]");
        return ExitCode::from(2);
    };
    let seed = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let config = match args.next().as_deref() {
        Some("overtaking") => SceneConfig {
            seed,
            mode: SceneMode::Overtaking,
            ..SceneConfig::default()
        },
        None | Some("separated") => SceneConfig {
            seed,
            ..SceneConfig::default()
        },
        Some(name) => match Condition::ALL
            .into_iter()
            .find(|c| format!("{c:?}") == name)
        {
            Some(c) => SceneConfig::with_condition(c, seed),
            None => {
                eprintln!("make_scene: unknown mode or condition {name:?}");
                return ExitCode::from(2);
            }
        },
    };
    let scene = match Scene::new(config) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let vehicles = scene.vehicles();
    let mut out = std::io::stdout().lock();
    let mut summary = || -> std::io::Result<()> {
        writeln!(
            out,
            "{} vehicles, {} boxes, {} crossings, min gap {:?} px",
            vehicles.len(),
            scene.ground_truth().len(),
            scene.crossings().len(),
            scene.min_gap_px()
        )?;
        for v in &vehicles {
            writeln!(
                out,
                "  #{:2} {:?} {:?} lane {} {:.0}x{:.0} px {:.2} px/frame frames {}..={} overtakes {:?}",
                v.id,
                v.kind,
                v.direction,
                v.lane,
                v.length_px,
                v.width_px,
                v.speed_px_per_frame,
                v.first_frame,
                v.last_frame,
                v.overtakes
            )?;
        }
        Ok(())
    };
    // A closed pipe (`| head`) is not an error worth reporting.
    let _ = summary();
    if let Err(e) = write_scene(&scene, &dir) {
        eprintln!("{}: {e}", dir.display());
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}
