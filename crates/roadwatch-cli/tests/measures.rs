//! Traffic measures end to end: a pinhole scene written by `synth --pinhole`, run with its
//! calibration and scored by `eval measures`; `calibrate` drawing a config's points; and a
//! degenerate calibration refused with exit 2 and the reason.

use std::process::{Command, Output};

fn roadwatch() -> Command {
    Command::new(env!("CARGO_BIN_EXE_roadwatch"))
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn a_pinhole_scene_is_measured_and_scored() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene");
    let out = dir.path().join("out");
    ok(&roadwatch()
        .args(["synth", "--pinhole", "--seed", "4", "--frames", "300"])
        .arg(&scene)
        .output()
        .unwrap());
    ok(&roadwatch()
        .args(["run", "-q", "--fps", "25"])
        .arg(scene.join("input"))
        .arg("--config")
        .arg(scene.join("roadwatch.toml"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap());
    for f in [
        "vehicles.csv",
        "intervals.csv",
        "peak_hours.csv",
        "measures.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let header = std::fs::read_to_string(out.join("intervals.csv")).unwrap();
    assert!(header.starts_with("station,lane,direction,start_s,end_s,volume,"));
    let json = ok(&roadwatch()
        .args(["eval", "measures", "--json"])
        .arg(scene.join("truth.json"))
        .arg(&out)
        .output()
        .unwrap());
    let s: serde_json::Value = serde_json::from_str(&json).unwrap();
    let truth = s["truth_vehicles"].as_u64().unwrap();
    assert!(truth >= 4, "{s}");
    assert_eq!(s["matched"].as_u64(), Some(truth), "{s}");
    assert!(s["speed_max_abs_kmh"].as_f64().unwrap() <= 3.0, "{s}");
    assert!(s["class_accuracy"].as_f64().unwrap() >= 0.95, "{s}");
    let png = dir.path().join("cal.png");
    let text = ok(&roadwatch()
        .arg("calibrate")
        .arg(scene.join("roadwatch.toml"))
        .arg(scene.join("input"))
        .arg("-o")
        .arg(&png)
        .args(["--grid", "5"])
        .output()
        .unwrap());
    assert!(text.contains("reprojection error mean 0.00 px"), "{text}");
    assert!(png.is_file());
}

#[test]
fn a_degenerate_calibration_is_refused_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("bad.toml");
    std::fs::write(
        &config,
        "[calibration]\npoints = [\n  { image = [0.0, 100.0], ground = [0.0, 0.0] },\n  { image = [50.0, 100.0], ground = [1.0, 0.0] },\n  { image = [100.0, 100.0], ground = [2.0, 0.0] },\n  { image = [100.0, 200.0], ground = [2.0, 5.0] },\n]\n",
    )
    .unwrap();
    let o = roadwatch()
        .args(["run", "-q", "no-such-input", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("collinear"), "{err}");
    assert!(!err.contains("Invalid {"), "no Debug dump: {err}");
}
