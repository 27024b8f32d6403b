//! The genetic algorithm against the exhaustive optimum on real object pairs: vehicles of the CDnet 2014
//! `highway` sequence, cut out with the published ground-truth masks, paired with themselves in the
//! previous frame.
//!
//! Run with `cargo test -p roadwatch --release --test ga_highway -- --nocapture` to see the table
//! (pairs compare at most 128 pixels here, to keep the 30 exhaustive searches quick). Ignored reports,
//! run with `-- --ignored --nocapture`: `ga_speed_report` (evaluations per second and time per pair
//! at the defaults), `ga_settings_sweep` (how often several GA settings reach the optimum) and
//! `dissimilarity_distribution` (same- versus different-vehicle dissimilarities).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use roadwatch::dissimilarity::{DissimilarityConfig, PairProblem};
use roadwatch::ga::{CHROMOSOME_COUNT, GaConfig, GaWorkspace, Refinement, exhaustive, optimise};
use roadwatch::{BBox, DetectedObject, Mask, RgbFrame};
use std::path::PathBuf;
use std::time::Instant;

const MIN_AREA_PX: usize = 200;
/// Largest centroid distance between a vehicle and its previous-frame self, pixels.
const MAX_STEP_PX: f32 = 25.0;
const WANTED_PAIRS: usize = 30;
/// Pixels compared per evaluation in these tests: fewer than the default to keep 30 exhaustive searches
/// (2^20 evaluations each) quick.
const TEST_MAX_SAMPLES: u32 = 128;

fn test_dissimilarity() -> DissimilarityConfig {
    DissimilarityConfig {
        max_samples: TEST_MAX_SAMPLES,
        ..DissimilarityConfig::default()
    }
}

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/cdnet/highway"
    ))
}

fn load_frame(index: u32) -> (RgbFrame, Vec<u8>) {
    let dir = data_dir();
    let input = dir.join(format!("input/in{index:06}.jpg"));
    let gt = dir.join(format!("groundtruth/gt{index:06}.png"));
    let img = image::open(&input)
        .unwrap_or_else(|e| {
            panic!(
                "cannot read {}: {e} (is shared/data present?)",
                input.display()
            )
        })
        .to_rgb8();
    let mask = image::open(&gt)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", gt.display()))
        .to_luma8();
    assert_eq!(img.dimensions(), mask.dimensions());
    let (w, h) = img.dimensions();
    (
        RgbFrame::from_raw(w, h, img.into_raw()).unwrap(),
        mask.into_raw(),
    )
}

/// Connected components (4-neighbour flood fill) of `gt == 255` with at least `MIN_AREA_PX` pixels.
fn objects(frame: &RgbFrame, gt: &[u8]) -> Vec<DetectedObject> {
    let (w, h) = frame.size();
    let (wu, hu) = (w as usize, h as usize);
    let mut seen = vec![false; wu * hu];
    let mut out = Vec::new();
    let mut stack = Vec::new();
    let mut pixels = Vec::new();
    for start in 0..wu * hu {
        if seen[start] || gt[start] != 255 {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        pixels.clear();
        while let Some(i) = stack.pop() {
            pixels.push(i);
            let (x, y) = (i % wu, i / wu);
            let mut visit = |j: usize| {
                if !seen[j] && gt[j] == 255 {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < wu {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - wu);
            }
            if y + 1 < hu {
                visit(i + wu);
            }
        }
        if pixels.len() < MIN_AREA_PX {
            continue;
        }
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        let (mut sx, mut sy) = (0.0f64, 0.0f64);
        let mut sum = [0.0f64; 3];
        for &i in &pixels {
            let (x, y) = (i % wu, i / wu);
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
            sx += x as f64;
            sy += y as f64;
            let c = frame.pixel(x as u32, y as u32);
            for k in 0..3 {
                sum[k] += c[k] as f64;
            }
        }
        let (bw, bh) = ((x1 - x0 + 1) as u32, (y1 - y0 + 1) as u32);
        let mut mask = Mask::new(bw, bh);
        let mut patch = RgbFrame::new(bw, bh);
        for y in 0..bh {
            for x in 0..bw {
                patch.put_pixel(x, y, frame.pixel(x0 as u32 + x, y0 as u32 + y));
            }
        }
        for &i in &pixels {
            mask.set((i % wu - x0) as u32, (i / wu - y0) as u32, 1);
        }
        let n = pixels.len() as f64;
        out.push(DetectedObject {
            index: out.len() as u32,
            bbox: BBox {
                x: x0 as u32,
                y: y0 as u32,
                width: bw,
                height: bh,
            },
            centroid: ((sx / n) as f32, (sy / n) as f32),
            area_px: pixels.len() as u32,
            mean_rgb: [
                (sum[0] / n) as f32,
                (sum[1] / n) as f32,
                (sum[2] / n) as f32,
            ],
            mask,
            patch,
        });
    }
    out
}

/// Up to `WANTED_PAIRS` (frame, current, previous) pairs: each object of a sampled frame with the
/// nearest-centroid object of the frame before (the same vehicle one frame earlier).
fn highway_pairs() -> Vec<(u32, DetectedObject, DetectedObject)> {
    let mut pairs = Vec::new();
    // Every 37th frame of the scored range 470..=1700: spread over the whole sequence.
    for f in (471..=1700).step_by(37) {
        let (prev_frame, prev_gt) = load_frame(f - 1);
        let (cur_frame, cur_gt) = load_frame(f);
        let prev = objects(&prev_frame, &prev_gt);
        for cur in objects(&cur_frame, &cur_gt) {
            let nearest = prev
                .iter()
                .min_by(|a, b| dist(a, &cur).total_cmp(&dist(b, &cur)));
            if let Some(p) = nearest.filter(|p| dist(p, &cur) <= MAX_STEP_PX) {
                pairs.push((f, cur, p.clone()));
            }
        }
        if pairs.len() >= WANTED_PAIRS {
            break;
        }
    }
    pairs.truncate(WANTED_PAIRS);
    pairs
}

fn dist(a: &DetectedObject, b: &DetectedObject) -> f32 {
    let (dx, dy) = (a.centroid.0 - b.centroid.0, a.centroid.1 - b.centroid.1);
    (dx * dx + dy * dy).sqrt()
}

#[test]
fn ga_reaches_the_exhaustive_optimum_on_highway_pairs() {
    let pairs = highway_pairs();
    assert!(
        pairs.len() >= 20,
        "only {} pairs found in the highway ground truth",
        pairs.len()
    );
    let cfg = GaConfig::default();
    let dcfg = test_dissimilarity();
    let mut rng = cfg.rng();
    let mut ws = GaWorkspace::new();
    let mut ratios = Vec::new();
    let mut max_evals = 0u32;
    println!(
        "{:>5} {:>6} {:>6} {:>4} {:>8} {:>8} {:>7} {:>6}  {:<26} {:<26}",
        "frame",
        "area_c",
        "area_p",
        "smp",
        "ga",
        "exh",
        "ratio",
        "evals",
        "ga transform",
        "exh transform"
    );
    for (f, cur, prev) in &pairs {
        let problem = PairProblem::new(cur, prev, &dcfg);
        let ga = ws.optimise(&problem, &cfg, &mut rng);
        let ex = exhaustive(&problem, &cfg.calibration);
        assert!(
            ga.dissimilarity >= ex.dissimilarity,
            "the GA cannot beat the exhaustive optimum"
        );
        let ratio = if ex.dissimilarity > 0.0 {
            ga.dissimilarity / ex.dissimilarity
        } else if ga.dissimilarity == 0.0 {
            1.0
        } else {
            f32::INFINITY
        };
        ratios.push(ratio);
        max_evals = max_evals.max(ga.evaluations);
        let show = |t: &roadwatch::Transform| {
            format!("k=({:.2},{:.2}) d=({:+},{:+})", t.kx, t.ky, t.dx, t.dy)
        };
        println!(
            "{f:>5} {:>6} {:>6} {:>4} {:>8.4} {:>8.4} {:>7.4} {:>6}  {:<26} {:<26}",
            cur.area_px,
            prev.area_px,
            problem.samples(),
            ga.dissimilarity,
            ex.dissimilarity,
            ratio,
            ga.evaluations,
            show(&ga.transform),
            show(&ex.transform)
        );
    }
    ratios.sort_by(f32::total_cmp);
    let median = ratios[ratios.len() / 2];
    let within = ratios.iter().filter(|&&r| r <= 1.05).count();
    println!(
        "pairs {}, median ratio {median:.4}, within 5%: {within}, worst {:.4}, max evaluations {max_evals} ({:.3}% of 2^20)",
        ratios.len(),
        ratios[ratios.len() - 1],
        100.0 * max_evals as f64 / CHROMOSOME_COUNT as f64
    );
    assert!(median <= 1.05, "median GA/exhaustive ratio {median}");
    assert!(
        max_evals as f64 <= 0.02 * CHROMOSOME_COUNT as f64,
        "{max_evals} evaluations"
    );
}

/// CPU time of this thread in seconds, from `/proc/thread-self/schedstat` (Linux), if readable: on a
/// shared machine it is a fairer clock than the wall clock.
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

#[test]
#[ignore = "timing report, not a check; run with --ignored --nocapture in release mode"]
fn ga_speed_report() {
    let pairs = highway_pairs();
    let cfg = GaConfig::default();
    let dcfg = DissimilarityConfig::default();
    let problems: Vec<PairProblem> = pairs
        .iter()
        .map(|(_, c, p)| PairProblem::new(c, p, &dcfg))
        .collect();
    let samples: usize = problems.iter().map(|p| p.samples()).sum();
    println!(
        "{} pairs, {:.0} samples per pair on average",
        problems.len(),
        samples as f64 / problems.len() as f64
    );
    let mut ws = GaWorkspace::new();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let rounds = 20;
    let mut evaluations = 0u64;
    let cpu0 = thread_cpu_seconds();
    let start = Instant::now();
    for _ in 0..rounds {
        for p in &problems {
            evaluations += ws.optimise(p, &cfg, &mut rng).evaluations as u64;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let cpu = cpu0.and_then(|c0| thread_cpu_seconds().map(|c1| c1 - c0));
    let runs = (rounds * problems.len()) as f64;
    println!(
        "GA at defaults: {runs} runs, {:.0} evaluations/run; wall clock: {:.2} M evaluations/s, \
         {:.0} us per pair",
        evaluations as f64 / runs,
        evaluations as f64 / wall / 1e6,
        wall / runs * 1e6
    );
    if let Some(cpu) = cpu {
        println!(
            "GA at defaults, thread CPU time: {:.2} M evaluations/s, {:.0} us per pair",
            evaluations as f64 / cpu / 1e6,
            cpu / runs * 1e6
        );
    }
    // The allocating wrapper, for comparison.
    let start = Instant::now();
    for p in &problems {
        let _ = optimise(p, &cfg, &mut rng);
    }
    println!(
        "optimise() with fresh buffers: {:.0} us per pair (wall clock)",
        start.elapsed().as_secs_f64() / problems.len() as f64 * 1e6
    );
    let start = Instant::now();
    let ex = exhaustive(&problems[0], &cfg.calibration);
    println!(
        "exhaustive: {:.0} ms per pair, wall clock on {} rayon threads ({} evaluations, {} samples)",
        start.elapsed().as_secs_f64() * 1e3,
        rayon::current_num_threads(),
        ex.evaluations,
        problems[0].samples()
    );
}

/// Prints how often several GA settings reach the exhaustive optimum on the highway pairs (4 seeds
/// each). Slow (one exhaustive search per pair); used to choose the defaults.
#[test]
#[ignore = "settings sweep for choosing defaults; slow; run with --ignored --nocapture"]
fn ga_settings_sweep() {
    let pairs = highway_pairs();
    let dcfg = test_dissimilarity();
    let problems: Vec<PairProblem> = pairs
        .iter()
        .map(|(_, c, p)| PairProblem::new(c, p, &dcfg))
        .collect();
    let cal = GaConfig::default().calibration;
    let optimum: Vec<f32> = problems
        .iter()
        .map(|p| exhaustive(p, &cal).dissimilarity)
        .collect();
    for (population, generations, fitness_offset) in [
        (30u32, 40u32, 0.01f64),
        (40, 30, 0.01),
        (40, 40, 0.01),
        (40, 40, 0.001),
        (40, 40, 0.05),
        (60, 60, 0.01),
    ] {
        for refinement in [Refinement::None, Refinement::HillClimb] {
            let mut ratios = Vec::new();
            let mut evaluations = 0u64;
            for seed in 0..4u64 {
                let cfg = GaConfig {
                    population,
                    generations,
                    fitness_offset,
                    refinement,
                    seed,
                    ..GaConfig::default()
                };
                let mut rng = cfg.rng();
                for (p, best) in problems.iter().zip(&optimum) {
                    let s = optimise(p, &cfg, &mut rng);
                    ratios.push(s.dissimilarity / best);
                    evaluations += s.evaluations as u64;
                }
            }
            ratios.sort_by(f32::total_cmp);
            let n = ratios.len();
            println!(
                "{population}x{generations} C={fitness_offset} {refinement:?}: median {:.4} p75 {:.4} \
                 p90 {:.4} max {:.4}, within 5% {}/{n}, exact {}, evaluations/run {:.0}",
                ratios[n / 2],
                ratios[n * 3 / 4],
                ratios[n * 9 / 10],
                ratios[n - 1],
                ratios.iter().filter(|&&r| r <= 1.05).count(),
                ratios.iter().filter(|&&r| r <= 1.0).count(),
                evaluations as f64 / n as f64
            );
        }
    }
}

/// Prints the GA dissimilarity of same-vehicle pairs (nearest centroid in the previous frame) and of
/// different-vehicle pairs (every other object of the previous frame), at the defaults; used to choose
/// `matching::DEFAULT_MAX_DISSIMILARITY`.
#[test]
#[ignore = "distribution report for choosing the matching threshold; run with --ignored --nocapture"]
fn dissimilarity_distribution() {
    let cfg = GaConfig::default();
    let dcfg = DissimilarityConfig::default();
    let mut ws = GaWorkspace::new();
    let mut rng = cfg.rng();
    let (mut same, mut other) = (Vec::new(), Vec::new());
    for f in (471..=1700).step_by(23) {
        let (prev_frame, prev_gt) = load_frame(f - 1);
        let (cur_frame, cur_gt) = load_frame(f);
        let prev = objects(&prev_frame, &prev_gt);
        for cur in objects(&cur_frame, &cur_gt) {
            let Some(nearest) = (0..prev.len())
                .min_by(|&a, &b| dist(&prev[a], &cur).total_cmp(&dist(&prev[b], &cur)))
            else {
                continue;
            };
            for (i, p) in prev.iter().enumerate() {
                let problem = PairProblem::new(&cur, p, &dcfg);
                let d = ws.optimise(&problem, &cfg, &mut rng).dissimilarity;
                if i == nearest && dist(p, &cur) <= MAX_STEP_PX {
                    same.push(d);
                } else if i != nearest {
                    other.push(d);
                }
            }
        }
    }
    for (name, v) in [
        ("same vehicle", &mut same),
        ("different vehicles", &mut other),
    ] {
        v.sort_by(f32::total_cmp);
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        println!(
            "{name}: n {}, min {:.3} p5 {:.3} p25 {:.3} median {:.3} p75 {:.3} p95 {:.3} max {:.3}",
            v.len(),
            v[0],
            q(0.05),
            q(0.25),
            q(0.5),
            q(0.75),
            q(0.95),
            v[v.len() - 1]
        );
        for t in [0.15f32, 0.2, 0.25, 0.3] {
            println!(
                "  share <= {t}: {:.3}",
                v.iter().filter(|&&d| d <= t).count() as f64 / v.len() as f64
            );
        }
    }
}
