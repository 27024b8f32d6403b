//! The generalisation suite (issue 9, point 7): the whole pipeline with its defaults on scenes
//! that each stress one failure of a camera nobody tuned for ([`Condition`]), 10 seeds each.
//! Target (issue 9, "done when"): the counts within 2% per line and direction in every
//! condition (the sum over seeds and lanes of the absolute count errors, so that an over-count
//! in one scene does not hide an under-count in another), and no identity switch where
//! vehicles never touch (every condition but platoons).
//!
//! Each condition is its own test, so a failure names it. Conditions the pipeline does not meet
//! yet are `#[ignore]`d with their measured figures; the target is not loosened for them.
//!
//! The defaults were tuned against seeds 1 to 10. `ROADWATCH_SUITE_FIRST_SEED=11` runs the same
//! ten scenes a condition from seed 11 on (any first seed: 11 to 20, 21 to 30, ...), scenes no
//! default was ever tuned on: the figure on data the tuning did not see.

use roadwatch::eval::counts::{CountReport, CountTruth};
use roadwatch::eval::mot::{evaluate, parse_mot};
use roadwatch::pipeline::PipelineConfig;
use roadwatch_testkit::{Condition, PLATOON_MAX_GAP_PX, Scene, SceneConfig, SceneRun, run_scene};
use std::collections::BTreeMap;

/// Seeds per condition (issue 9: 10 seeds each).
const SEEDS: u64 = 10;
/// The environment variable that moves the seeds (module documentation).
const FIRST_SEED_VAR: &str = "ROADWATCH_SUITE_FIRST_SEED";

/// The first seed: 1, or the value of [`FIRST_SEED_VAR`] (a bad value fails the test, naming it,
/// rather than silently running the tuned seeds).
fn first_seed() -> u64 {
    match std::env::var(FIRST_SEED_VAR) {
        Err(_) => 1,
        Ok(v) => v.trim().parse().unwrap_or_else(|_| {
            panic!("{FIRST_SEED_VAR}={v:?}: not a whole number (a first seed such as 11)")
        }),
    }
}

/// Largest count error per line and direction, percent (issue 9).
const MAX_COUNT_ERROR_PERCENT: f64 = 2.0;
/// Frames a counted crossing may be from the true one.
const TOLERANCE_FRAMES: u64 = 5;

/// One scene's outcome.
struct Outcome {
    counts: CountReport,
    id_switches: u64,
    mota: f64,
}

fn run(scene: &Scene) -> Outcome {
    let SceneRun { crossings, boxes } = run_scene(scene, PipelineConfig::default());
    let truth: CountTruth = serde_json::from_str(&scene.crossings_json()).expect("truth json");
    let gt = parse_mot(&scene.mot_text()).expect("gt");
    let mot = evaluate(&gt, &boxes, 0.5);
    Outcome {
        counts: truth.evaluate(&crossings, TOLERANCE_FRAMES),
        id_switches: mot.id_switches,
        mota: mot.mota,
    }
}

/// Checks that the scene has what its condition promises.
fn check_scene(condition: Condition, scene: &Scene) {
    match condition {
        Condition::FirstFrame => assert!(
            !scene.boxes_in(0).is_empty(),
            "no vehicle in the first frame"
        ),
        Condition::Platoon => {
            let g = scene.min_gap_px().expect("vehicles");
            assert!(g <= PLATOON_MAX_GAP_PX, "closest gap {g} px");
        }
        Condition::Plain | Condition::Queue | Condition::Distance | Condition::CastShadow => {
            assert!(scene.min_gap_px().is_some_and(|g| g >= 8));
        }
        _ => {}
    }
}

/// The failures of a condition against the target: counts, and identity switches.
struct Failures {
    counts: Vec<String>,
    id_switches: Vec<String>,
}

/// Runs a condition on its seeds, prints its table and returns the failures against the target.
fn measure(condition: Condition) -> Failures {
    // (line, direction) -> (true, counted, sum of per-scene-and-lane absolute errors)
    let mut per: BTreeMap<(String, String), (u64, u64, u64)> = BTreeMap::new();
    let (mut idsw, mut mota) = (0u64, 0.0f64);
    let mut lines = String::new();
    let first = first_seed();
    for seed in first..first + SEEDS {
        let scene = Scene::new(SceneConfig::with_condition(condition, seed)).expect("scene");
        check_scene(condition, &scene);
        let o = run(&scene);
        idsw += o.id_switches;
        mota += o.mota / SEEDS as f64;
        let mut wrong = Vec::new();
        for row in &o.counts.rows {
            let e = per
                .entry((row.line.clone(), row.direction.clone()))
                .or_default();
            e.0 += row.stats.true_count;
            e.1 += row.stats.counted;
            e.2 += row.stats.abs_count_error;
            if row.stats.abs_count_error != 0 {
                wrong.push(format!(
                    "lane {} {} {}/{}",
                    row.lane, row.direction, row.stats.counted, row.stats.true_count
                ));
            }
        }
        lines.push_str(&format!(
            "  seed {seed:2}: IDSW {} MOTA {:.3} {}\n",
            o.id_switches,
            o.mota,
            wrong.join(", ")
        ));
    }
    let mut counts = Vec::new();
    let name = format!("{condition:?}");
    let mut table = String::new();
    for ((line, dir), (t, c, abs)) in &per {
        let err = *abs as f64 / (*t).max(1) as f64 * 100.0;
        table.push_str(&format!(
            "| {name:<10} | {line} | {dir:<4} | {t:4} | {c:4} | {abs:3} | {err:5.1}% |\n"
        ));
        if err > MAX_COUNT_ERROR_PERCENT {
            counts.push(format!(
                "{name} {line} {dir}: {c} counted of {t}, absolute errors {abs} = {err:.1}%"
            ));
        }
    }
    println!(
        "{name}: {SEEDS} seeds from {first}, IDSW {idsw}, mean MOTA {mota:.3}\n{lines}| condition | line | dir | true | counted | abs err | error |\n{table}"
    );
    let mut id_switches = Vec::new();
    if idsw > 0 && !condition.vehicles_touch() {
        id_switches.push(format!("{name}: {idsw} identity switches"));
    }
    Failures {
        counts,
        id_switches,
    }
}

/// The whole target: counts and identity switches.
fn assert_target(condition: Condition) {
    let f = measure(condition);
    let all: Vec<&String> = f.counts.iter().chain(&f.id_switches).collect();
    assert!(all.is_empty(), "{all:#?}");
}

#[test]
fn plain() {
    assert_target(Condition::Plain);
}

#[test]
fn cast_shadows_on_one_side() {
    assert_target(Condition::CastShadow);
}

#[test]
fn swaying_texture() {
    assert_target(Condition::Sway);
}

#[test]
fn jpeg_compression() {
    assert_target(Condition::Jpeg);
}

/// Counts exact and no identity switch since the tracks at the frame's borders follow their
/// inner edge and end when predicted past the border (`Track::motion_distance`,
/// `Track::has_left`); before, 3 identity switches (seed 3: a track that had just left at the
/// top took the next vehicle of its lane there), and 647 before the registration of
/// `background.register_px`, with 52.5% / 42.5% count errors.
#[test]
fn camera_jitter() {
    assert_target(Condition::Jitter);
}

/// A camera that slides 40 px sideways and 16 px up or down over the clip while it shakes by a
/// pixel: the registration follows it beyond its search radius (`register`: the window moves
/// with the camera, what the camera no longer sees is the background's).
#[test]
fn camera_drift() {
    assert_target(Condition::Drift);
}

/// A camera knocked by 12 px sideways and 8 px up or down in one frame, half-way through the
/// clip, that stays there: the window's sums show no clear minimum, the registration searches
/// ±16 px and the camera rests at its new place.
#[test]
fn camera_knocked() {
    assert_target(Condition::Knock);
}

/// Counts exact and no identity switch since the tracks at the frame's borders follow their
/// inner edge (`Track::motion_distance`); before, 2 identity switches (seeds 2 and 9: a small
/// vehicle entering at the top left a ghost at the edge, and the ghost kept its track when the
/// blob split).
#[test]
fn small_vehicles_far_away() {
    assert_target(Condition::Distance);
}

/// Met since the bootstrap replay is the default (`background.bootstrap_mode = "replay"`, 45
/// frames: the first frames are held, then detected again against their median; every frame's
/// boxes scored, the held ones included): 0 identity switches, down 119 of 120 (0.8%), up 104 of
/// 104. Before, with the progressive bootstrap over 31 frames: down 118 of 120 counted, 4 wrong
/// (3.3%), up 101 of 104, 3 wrong (2.9%), 70 identity switches: the first frame was the
/// background until the median of 7, 15 and 31 frames replaced it, and the first frame's vehicles
/// were ghosts in the meantime (every switch, seeds 1 to 3 traced with the `condition_trace`
/// example, in frames 4 to 31, on vehicles of the first frame). Tried 2026-12-20: the median at
/// every sample from the 7th on, 47 switches, 2.5% / 1.0% (with
/// `background.standing_margin_from_frames = 5`); only at the 31st, 66 switches, 5.0% / 4.8%;
/// the replay over 31 frames, 18 switches and 1.7% / 1.9% (a median of 31 frames still holds the
/// slower vehicles of a busy lane).
#[test]
fn vehicles_in_the_first_frame() {
    assert_target(Condition::FirstFrame);
}

/// Met since 2026-12-21 (twelfth session): down 160 of 160, up 80 of 80, 0 identity switches.
/// The last one (seed 9, frames 169-171) was a vehicle of an up lane fallen apart into a front
/// of 11 rows and a rear of 9, 3 px apart: 23 rows together, over 1.25 of the median vehicle
/// there (18) but not of a long one, by which two pieces are now judged (`split/join.rs`,
/// `MAX_JOINED_LENGTH` of the size model's upper quartile). Eleventh session: 1 switch; seed 8's two were gone
/// since the splitter rejoins the front and rear of one vehicle (`split/join.rs`: pieces one
/// behind the other, each under 0.7 of a vehicle there, by the size model or by the one track
/// predicted between them). Before that, 3 identity switches,
/// since `background.stopped_margin = "tracks"`: the margin of a vehicle the tracker saw move in
/// and stand is frozen from the first frames it stands, and its edges are no ghost's. The 3
/// switches are not on queued vehicles (traced with the `condition_trace` example): seed 8,
/// frames 180-190, and seed 9, frames 169-170, a moving vehicle of an up lane whose colour is
/// close to the road's falls apart into two blobs 3 px apart (`segmentation.merge_gap_px = 3`
/// joins gaps of up to 2 px), the upper part starts a fragment track, and when the two join again
/// the fragment takes the whole vehicle; the masks are the same with `stopped_margin = "off"`.
/// Before (`"off"`, 2026-12-16): down 148 of 160 (7.5%), 70 identity switches (85 of 160 and 298
/// before the standing pixels of `background.standing_frames`): a vehicle stopping in the queue
/// is on objects for 45 frames before it stands, its outline is taken into the background
/// meanwhile, it melts from its edges inwards (from about 13 frames after it stopped, seed 1) and
/// its edge then passes for a ghost's: it is gone within about 30 frames of stopping. Also tried:
/// `background.standing_margin_from_frames = 10` (the margin frozen early wherever the pixel is
/// still, without tracks): 160 of 160, 5 switches, but CDnet highway F 0.9580 -> 0.9550 under the
/// replay (a ghost of the bootstrap's median at the top right corner never erodes: its margin is
/// frozen before it has converged) and webcam_tunnelligure 9 -> 8 of 9; a ghost's edge only
/// where the background 2 or 3 pixels outwards matches the frame: 158 of 160 and 25 switches.
#[test]
fn queue_stops_for_ten_seconds() {
    assert_target(Condition::Queue);
}

// Not met yet (measured 2026-12-16 with the defaults, 10 seeds; run with `--ignored`). The target
// is the issue's, not loosened.

/// Measured: with the defaults (`tracking.split_merged` off) down 94 of 122 (23.0%), up 86 of
/// 118 (27.1%); with `tracking.split_merged = true` (the `split` module) down 107 of 122, 15
/// wrong (12.3%), up 99 of 118, 19 wrong (16.1%) (2026-12-20; 13.1% / 18.6% before its cut by
/// nearest predicted box and kept cuts); since a cut by size needs 3 frames in a row of asking
/// (`split::MIN_EVIDENCE_FRAMES`, against codec noise), down 101 of 122 (17.2%), up 96 of 118
/// (18.6%). With `split_merged` on by default (2026-12-21: boxes placed by the tracks' own
/// pixels, no cut by size at the border the traffic crosses, nor of a blob shorter than a long
/// vehicle there and half a vehicle, nor of one whose ends move apart), down 103 of 122 (15.6%),
/// up 93 of 118 (21.2%); since the size model borrows from the same rows of other lanes where a
/// lane has too few samples (thirteenth session), down 106 of 122 (13.1%), up 93 of 118 (21.2%);
/// since the width across of a blob cut by size is its mean width (area over length), not its
/// box's, which the slant of a lane widens, down 111 of 122 (9.0%), up 96 of 118 (18.6%);
/// since a vehicle cut from a blob beyond a line the blob came over is counted (fourteenth
/// session: cut after it crossed inside the blob), down 111 of 122 (9.0%), up 107 of 118 (9.3%);
/// since a joint is also where both edges of the blob move sideways the same way (sixteenth
/// session), down 115 of 122 (5.7%), up 109 of 118 (7.6%); with a valley from 15% deep (was 20%),
/// up 110 of 118 (6.8%); since the part of a vehicle cut by size is tried by size again
/// (seventeenth session), down 117 of 122 (4.1%), up 112 of 118 (5.1%); since such a part is
/// cut from 1.6 vehicles long (`split::MIN_AGAIN_RATIO`), down 118 of 122 (3.3%); since a
/// vehicle cut from a blob inside a line's hysteresis band starts settled on the side its blob
/// came from, up 114 of 118 (3.4%).
/// A platoon is one blob from the moment it enters, and what stays uncut is mostly where the
/// size model knows no vehicle yet (the first platoon of seed 1 enters before any vehicle has
/// been seen alone), or where a platoon followed whole has taught the model its own length.
/// Identity switches are not asserted: the vehicles touch.
#[test]
#[ignore = "3.3% / 3.4% count errors (23.0% / 27.1% with split_merged off): merged platoons"]
fn platoons_with_small_gaps() {
    assert_target(Condition::Platoon);
}
