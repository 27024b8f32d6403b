//! CDnet 2014 `highway` (baseline): the detector with its DEFAULT configuration, scored like the
//! benchmark (temporal and spatial regions of interest, shadows negative, unknown pixels ignored).
//!
//! Needs `cdnet/highway` of the shared data (see `roadwatch_testkit::shared_data`): skipped with a
//! message when it is absent, failed when it is absent under `CI=true`. The speed and tuning
//! scripts that were ignored tests here are the examples `cdnet_detect_speed`, `cdnet_sweep` and
//! `cdnet_stage_times`.

mod cdnet_sequence;

use cdnet_sequence::{Sequence, load, print, score, score_with_shadow_fp};
use roadwatch::detect::DetectionConfig;
use roadwatch_testkit::shared_data;

#[test]
fn highway_default_config_f_measure() {
    let Some(dir) = shared_data::require("highway_default_config_f_measure", "cdnet/highway")
    else {
        return;
    };
    let seq = load(&dir);
    assert_eq!(seq.frames.len(), 1700);
    let (c, fp_shadow) = score_with_shadow_fp(&seq, &DetectionConfig::default());
    let m = c.metrics();
    print("highway default", &c, &m);
    let n_shadow = shadow_pixels(&seq);
    println!(
        "  labelled shadow pixels marked foreground: {fp_shadow} of {n_shadow} ({:.4})",
        fp_shadow as f64 / n_shadow as f64
    );
    assert!(m.f_measure >= 0.90, "F-measure {:.4} < 0.90", m.f_measure);
    assert!(m.f_measure >= 0.94, "F-measure {:.4} < 0.94", m.f_measure);
}

/// Labelled shadow (50) pixels inside the spatial region of interest over the scored frames.
fn shadow_pixels(seq: &Sequence) -> u64 {
    seq.gt
        .iter()
        .map(|gt| {
            gt.iter()
                .zip(&seq.roi)
                .filter(|(g, r)| **g == 50 && **r != 0)
                .count() as u64
        })
        .sum()
}

/// The texture test removes illumination changes (moving tree shadows, shadow fringes) from the
/// hysteresis growth: at least 10% fewer false positives than with the suppression off, at a
/// cost of under 0.2% of the true positives.
#[test]
fn highway_shadow_suppression_removes_false_positives() {
    let Some(dir) = shared_data::require(
        "highway_shadow_suppression_removes_false_positives",
        "cdnet/highway",
    ) else {
        return;
    };
    let seq = load(&dir);
    let on = score(&seq, &DetectionConfig::default());
    let mut cfg = DetectionConfig::default();
    cfg.shadow.enabled = false;
    let off = score(&seq, &cfg);
    print("shadow suppression on", &on, &on.metrics());
    print("shadow suppression off", &off, &off.metrics());
    assert!(
        (on.fp as f64) <= 0.9 * off.fp as f64,
        "false positives {} vs {} without suppression",
        on.fp,
        off.fp
    );
    assert!(
        (on.tp as f64) >= 0.998 * off.tp as f64,
        "true positives {} vs {} without suppression",
        on.tp,
        off.tp
    );
    assert!(on.metrics().f_measure > off.metrics().f_measure);
}
