use super::*;
use crate::dissimilarity::DissimilarityConfig;
use crate::dissimilarity::tests::object;

/// A textured object and a copy scaled by (sx, sy) and shifted by (dx, dy) relative to the
/// centroid, with the smaller object first. The copy's mask is the scaled ellipse grown by 30%,
/// so that under the true transform no pixel falls off it through rounding.
fn pair(sx: f32, sy: f32, dx: f32, dy: f32) -> (crate::DetectedObject, crate::DetectedObject) {
    let tex = |u: f32, v: f32| -> [u8; 3] {
        let r = 128.0 + 100.0 * (u * 0.45).sin() * (v * 0.3).cos();
        let g = 128.0 + 90.0 * (u * 0.2 + v * 0.35).sin();
        let b = 128.0 + 80.0 * (v * 0.5).sin();
        [r as u8, g as u8, b as u8]
    };
    // Small: an ellipse-ish blob 21x15 around (10, 7).
    let (w, h) = (21usize, 15usize);
    let mut small_rows = vec![vec![0u8; w]; h];
    for (y, row) in small_rows.iter_mut().enumerate() {
        for (x, m) in row.iter_mut().enumerate() {
            let (u, v) = (x as f32 - 10.0, y as f32 - 7.0);
            *m = ((u / 10.5).powi(2) + (v / 7.5).powi(2) <= 1.0) as u8;
        }
    }
    let rows: Vec<&[u8]> = small_rows.iter().map(|r| r.as_slice()).collect();
    let small = object(100, 100, &rows, |x, y| {
        tex(x as f32 - 110.0, y as f32 - 107.0)
    });
    let (cx, cy) = small.centroid;
    // Big: a 41x31 box whose mask is symmetric about (20, 15), so that is its centroid; the texture
    // is the small one mapped by u -> s * u + d relative to that centroid.
    let (bw, bh) = (41usize, 31usize);
    let mut big_rows = vec![vec![0u8; bw]; bh];
    for (y, row) in big_rows.iter_mut().enumerate() {
        for (x, m) in row.iter_mut().enumerate() {
            let u = (x as f32 - 20.0) / sx;
            let v = (y as f32 - 15.0) / sy;
            *m = ((u / 10.5).powi(2) + (v / 7.5).powi(2) <= 1.3 * 1.3) as u8;
        }
    }
    let rows: Vec<&[u8]> = big_rows.iter().map(|r| r.as_slice()).collect();
    // Colour of the big pixel = small texture at its preimage (relative to the small centroid).
    let big = object(300, 50, &rows, |x, y| {
        let u = (x as f32 - 320.0 - dx) / sx;
        let v = (y as f32 - 65.0 - dy) / sy;
        tex(u + cx - 110.0, v + cy - 107.0)
    });
    assert_eq!(big.centroid, (320.0, 65.0));
    (small, big)
}

/// The known pair of [`ga_finds_a_known_scale_and_shift`] (the big object the small one scaled
/// by 1.2 x 1.1 and shifted by (2, -1) px) and the dissimilarity of the chromosome nearest that
/// transform under `cfg`'s calibration.
fn known_problem(cfg: &GaConfig, dcfg: &DissimilarityConfig) -> (PairProblem, f32) {
    let (small, big) = pair(1.2, 1.1, 2.0, -1.0);
    let problem = PairProblem::new(&small, &big, dcfg);
    let truth = cfg.calibration.nearest(&Transform {
        kx: 1.2,
        ky: 1.1,
        dx: 2.0,
        dy: -1.0,
    });
    let truth_d = problem.evaluate(&truth.decode(&cfg.calibration));
    (problem, truth_d)
}

/// Of `seeds` GA runs with `cfg` (seeds `0..seeds`) on [`known_problem`], how many land on the
/// truth: within 5% of its dissimilarity, each coefficient within a code or a pixel of it.
fn known_transform_hits(cfg: &GaConfig, dcfg: &DissimilarityConfig, seeds: u64) -> u64 {
    let (problem, truth_d) = known_problem(cfg, dcfg);
    let mut hits = 0;
    for seed in 0..seeds {
        let cfg = GaConfig {
            seed,
            ..cfg.clone()
        };
        let s = optimise(&problem, &cfg, &mut cfg.rng());
        let t = s.transform;
        assert!(s.evaluations <= cfg.max_evaluations());
        assert_eq!(problem.evaluate(&t), s.dissimilarity);
        let near = (t.kx - 1.2).abs() <= 0.015
            && (t.ky - 1.1).abs() <= 0.015
            && (t.dx - 2.0).abs() <= 1.0
            && (t.dy + 1.0).abs() <= 1.0;
        if near && s.dissimilarity <= truth_d * 1.05 {
            hits += 1;
        }
    }
    hits
}

#[test]
fn ga_finds_a_known_scale_and_shift() {
    let cfg = GaConfig::default();
    let (problem, truth_d) = known_problem(&cfg, &DissimilarityConfig::default());
    assert!(problem.first_is_smaller());
    let id_d = problem.evaluate(&Transform::IDENTITY);
    assert!(truth_d < 0.5 * id_d, "truth {truth_d}, identity {id_d}");
    // A stochastic search, so a rate over many seeds (this test asserted 9 of seeds 0..10 until
    // 2026-12-21: those ten were lucky). Seeds 0..1000 (`ga_known_transform_rates`): the
    // defaults 70%, the paper's plain GA (no elitism, identity seed, hill climb or early stop)
    // 57%, an early stop after 8 stalled generations 58%, after 5 36%, none 79%; population 60
    // 85%; 128 samples 69%; seeds 1000..3000, the defaults 67%. The defaults must keep at least
    // 60% of the first 400 seeds.
    let hits = known_transform_hits(&cfg, &DissimilarityConfig::default(), 400);
    assert!(hits >= 240, "{hits} of 400 seeds found the transform");
}

#[test]
fn hill_climb_ends_in_a_local_minimum() {
    let (small, big) = pair(1.05, 1.2, 1.0, 1.0);
    let problem = PairProblem::new(&small, &big, &DissimilarityConfig::default());
    let cal = Calibration::default();
    for seed in 0..4 {
        let cfg = GaConfig {
            seed,
            generations: 3,
            ..GaConfig::default()
        };
        let s = optimise(&problem, &cfg, &mut cfg.rng());
        let c = s.chromosome;
        let codes = [c.dx_code(), c.dy_code(), c.kx_code(), c.ky_code()];
        for field in 0..4 {
            for delta in [-1i32, 1] {
                let mut n = codes.map(|x| x as i32);
                n[field] += delta;
                if n.iter().any(|&x| x < 0) || n[0] > 15 || n[1] > 15 || n[2] > 63 || n[3] > 63 {
                    continue;
                }
                let nc = Chromosome::encode(n[0] as u32, n[1] as u32, n[2] as u32, n[3] as u32);
                assert!(problem.evaluate(&nc.decode(&cal)) >= s.dissimilarity);
            }
        }
        // The paper's GA (no refinement) from the same seed is never better.
        let plain = GaConfig {
            refinement: Refinement::None,
            ..cfg.clone()
        };
        let p = optimise(&problem, &plain, &mut plain.rng());
        assert!(p.dissimilarity >= s.dissimilarity);
        assert!(p.evaluations <= s.evaluations);
    }
}

#[test]
fn ga_matches_exhaustive_on_a_synthetic_pair() {
    let (small, big) = pair(1.1, 1.25, -1.0, 3.0);
    let problem = PairProblem::new(
        &small,
        &big,
        &DissimilarityConfig {
            max_samples: 64,
            ..DissimilarityConfig::default()
        },
    );
    let cfg = GaConfig::default();
    let ex = exhaustive(&problem, &cfg.calibration);
    assert_eq!(ex.evaluations, CHROMOSOME_COUNT);
    assert_eq!(problem.evaluate(&ex.transform), ex.dissimilarity);
    let s = optimise(&problem, &cfg, &mut cfg.rng());
    assert!(s.dissimilarity >= ex.dissimilarity);
    assert!(
        s.dissimilarity <= ex.dissimilarity * 1.1 + 1e-3,
        "ga {} exhaustive {}",
        s.dissimilarity,
        ex.dissimilarity
    );
}

#[test]
fn same_seed_same_result_and_workspace_reuse_is_transparent() {
    let (small, big) = pair(1.15, 1.05, 0.0, 0.0);
    let problem = PairProblem::new(&small, &big, &DissimilarityConfig::default());
    let cfg = GaConfig {
        elitism: 0,
        initial_population: InitialPopulation::Random,
        ..GaConfig::default()
    };
    let a = optimise(&problem, &cfg, &mut cfg.rng());
    let b = optimise(&problem, &cfg, &mut cfg.rng());
    assert_eq!(a, b);
    let mut ws = GaWorkspace::new();
    let mut rng = cfg.rng();
    let c = ws.optimise(&problem, &cfg, &mut rng);
    assert_eq!(a, c);
    // A second call on the same workspace from the same rng state gives the same answer too.
    let d = ws.optimise(&problem, &cfg, &mut cfg.rng());
    assert_eq!(a, d);
    // A different seed explores differently (the count of evaluations is a sensitive witness).
    let other = GaConfig {
        seed: 99,
        ..cfg.clone()
    };
    let e = optimise(&problem, &other, &mut other.rng());
    assert!(e != a);
}

#[test]
fn memo_counts_only_new_chromosomes() {
    let (small, big) = pair(1.0, 1.0, 0.0, 0.0);
    let problem = PairProblem::new(&small, &big, &DissimilarityConfig::default());
    // No crossover and no mutation: after the first generation only clones appear.
    let cfg = GaConfig {
        crossover_probability: 0.0,
        mutation_probability: 0.0,
        refinement: Refinement::None,
        ..GaConfig::default()
    };
    let s = optimise(&problem, &cfg, &mut cfg.rng());
    assert!(s.evaluations <= cfg.population, "{}", s.evaluations);
    // Identity is seeded and is the exact optimum here.
    assert_eq!(s.dissimilarity, 0.0);
    assert_eq!(s.transform, Transform::IDENTITY);
}

#[test]
fn memo_returns_what_was_inserted() {
    let mut m = Memo::default();
    m.begin(10);
    for k in 0..20u32 {
        m.insert(Chromosome::from_bits(k * 4099), k as f32);
    }
    for k in 0..20u32 {
        assert_eq!(m.get(Chromosome::from_bits(k * 4099)), Some(k as f32));
    }
    assert_eq!(m.get(Chromosome::from_bits(1)), None);
    m.begin(10);
    assert_eq!(m.get(Chromosome::from_bits(4099)), None);
}

#[test]
fn elitism_keeps_the_best_non_increasing() {
    let (small, big) = pair(1.2, 1.2, 0.0, 0.0);
    let problem = PairProblem::new(&small, &big, &DissimilarityConfig::default());
    let mut last = f32::INFINITY;
    for generations in [0u32, 5, 10, 20] {
        let cfg = GaConfig {
            generations,
            ..GaConfig::default()
        };
        let s = optimise(&problem, &cfg, &mut cfg.rng());
        assert!(s.dissimilarity <= last);
        last = s.dissimilarity;
        assert!(s.evaluations <= cfg.max_evaluations());
    }
}

#[test]
fn validate_rejects_bad_values() {
    assert!(GaConfig::default().validate().is_ok());
    for bad in [
        GaConfig {
            population: 1,
            ..GaConfig::default()
        },
        GaConfig {
            elitism: DEFAULT_POPULATION,
            ..GaConfig::default()
        },
        GaConfig {
            mutation_probability: 1.5,
            ..GaConfig::default()
        },
        GaConfig {
            crossover_probability: f64::NAN,
            ..GaConfig::default()
        },
        GaConfig {
            fitness_offset: 0.0,
            ..GaConfig::default()
        },
        GaConfig {
            calibration: Calibration {
                scale_step: -1.0,
                ..Calibration::default()
            },
            ..GaConfig::default()
        },
    ] {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
}

#[test]
fn config_serde() {
    let cfg = GaConfig {
        initial_population: InitialPopulation::Random,
        refinement: Refinement::None,
        ..GaConfig::default()
    };
    let s = serde_json::to_string(&cfg).unwrap();
    assert!(s.contains("\"random\""), "{s}");
    assert!(s.contains("\"refinement\":\"none\""), "{s}");
    assert_eq!(serde_json::from_str::<GaConfig>(&s).unwrap(), cfg);
    let partial: GaConfig =
        serde_json::from_str("{\"population\": 8, \"calibration\": {\"shift_offset\": -4}}")
            .unwrap();
    assert_eq!(partial.population, 8);
    assert_eq!(partial.calibration.shift_offset, -4.0);
    assert_eq!(partial.calibration.scale_step, DEFAULT_SCALE_STEP);
    assert!(serde_json::from_str::<GaConfig>("{\"populaton\": 8}").is_err());
}

#[test]
fn budget_beyond_the_search_space_is_refused_naming_the_key() {
    let with = |population, generations| GaConfig {
        population,
        generations,
        ..GaConfig::default()
    };
    for (p, g) in [(100_000, 100_000), (10_000, 10_000), (1024, 1024)] {
        let err = with(p, g).validate().unwrap_err();
        assert!(err.to_string().contains("ga.population"), "{err}");
    }
    // Exactly the space: 1024 x 1024 chromosomes.
    assert!(with(1024, 1023).validate().is_ok());
    assert!(with(MAX_POPULATION, 0).validate().is_ok());
    assert!(with(2, MAX_GENERATIONS).validate().is_ok());
    let err = with(2, MAX_GENERATIONS + 1).validate().unwrap_err();
    assert!(err.to_string().contains("ga.generations"), "{err}");
}

/// The rates quoted in [`ga_finds_a_known_scale_and_shift`], over 1,000 seeds:
/// `cargo test --release -p roadwatch --lib ga_known_transform_rates -- --ignored --nocapture`.
#[test]
#[ignore]
fn ga_known_transform_rates() {
    let d = DissimilarityConfig::default();
    let n = 1000;
    let show = |name: &str, c: GaConfig, d: &DissimilarityConfig| {
        eprintln!("{name}: {} of {n} seeds", known_transform_hits(&c, d, n));
    };
    show("default", GaConfig::default(), &d);
    show(
        "stall8",
        GaConfig {
            stall_generations: 8,
            ..GaConfig::default()
        },
        &d,
    );
    show(
        "stall5",
        GaConfig {
            stall_generations: 5,
            ..GaConfig::default()
        },
        &d,
    );
    show(
        "stall0",
        GaConfig {
            stall_generations: 0,
            ..GaConfig::default()
        },
        &d,
    );
    show(
        "paper",
        GaConfig {
            stall_generations: 0,
            elitism: 0,
            refinement: Refinement::None,
            initial_population: InitialPopulation::Random,
            ..GaConfig::default()
        },
        &d,
    );
    show(
        "pop60",
        GaConfig {
            population: 60,
            ..GaConfig::default()
        },
        &d,
    );
    show(
        "samples128",
        GaConfig::default(),
        &DissimilarityConfig {
            max_samples: 128,
            ..d.clone()
        },
    );
}
