//! Bad config files: each refused with exit 2, a message naming the file and the key, before any
//! output is written (no database).

use crate::harness::{run, scene};
use std::path::Path;

/// Runs the scene with config `text`; asserts exit 2, each of `needles` in the message and no
/// database.
fn refused(text: &[u8], needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, text).unwrap();
    refused_path(&cfg, needles, dir.path());
}

fn refused_path(cfg: &Path, needles: &[&str], dir: &Path) {
    let out_dir = dir.join("out");
    let input = scene().join("input");
    let args = [
        "run".as_ref(),
        input.as_os_str(),
        "-c".as_ref(),
        cfg.as_os_str(),
        "-o".as_ref(),
        out_dir.as_os_str(),
        "-q".as_ref(),
        "--max-frames".as_ref(),
        "3".as_ref(),
    ];
    let out = run(&args, 30);
    for needle in needles {
        out.expect(2, needle);
    }
    assert!(
        !out_dir.join("roadwatch.db").exists(),
        "a database was written"
    );
}

macro_rules! bad_config {
    ($($name:ident: $text:expr => $needle:expr;)*) => {$(
        #[test]
        fn $name() {
            refused($text.as_ref(), &[$needle, "bad.toml"]);
        }
    )*};
}

const LINE: &str = "[[counting.lines]]\nname = \"a\"\nstart = [0, 100]\nend = [300, 100]\n";

bad_config! {
    unknown_key: "[ga]\npopulaton = 3\n" => "populaton";
    unknown_section: "[gaa]\npopulation = 3\n" => "gaa";
    syntax_error: "[ga\npopulation = 3\n" => "TOML parse error";
    wrong_type: "[ga]\npopulation = \"forty\"\n" => "population";
    negative_count: "[ga]\npopulation = -4\n" => "population";
    ga_budget_of_the_issue: "[ga]\npopulation = 100000\ngenerations = 100000\n" => "ga.population";
    ga_population_too_large: "[ga]\npopulation = 10001\ngenerations = 0\n" => "ga.population";
    ga_product_too_large: "[ga]\npopulation = 2000\ngenerations = 1000\n" => "ga.population";
    ga_generations_too_many: "[ga]\npopulation = 2\ngenerations = 20000\n" => "ga.generations";
    ga_mutation_above_one: "[ga]\nmutation_probability = 1.5\n" => "ga.mutation_probability";
    ga_elitism_not_below_population: "[ga]\npopulation = 4\nelitism = 4\n" => "ga.elitism";
    tracking_key_named_as_in_the_file: "[tracking]\nvelocity_smoothing = 2\n" => "`tracking.velocity_smoothing`";
    tracking_size_classes: "[tracking]\nsize_small_max_area_px = 9000\nsize_medium_max_area_px = 100\n" => "tracking.size_small_max_area_px";
    hysteresis_low_above_fixed: "[threshold]\nfixed_value = 30\nhysteresis_low = 35\n" => "threshold.hysteresis_low";
    counting_hysteresis_nan: "[counting]\nhysteresis_px = nan\n" => "counting.hysteresis_px";
    point_with_three_coordinates: "[[counting.lines]]\nname = \"a\"\nstart = [0, 100, 5]\nend = [300, 100]\n" => "found 3 values";
    point_with_one_coordinate: "[[counting.lines]]\nname = \"a\"\nstart = [0, 100]\nend = [300]\n" => "found 1 values";
    three_directions: format!("{LINE}directions = [\"in\", \"out\", \"up\"]\n") => "2 direction names";
    same_direction_twice: format!("{LINE}directions = [\"in\", \"in\"]\n") => "counting.lines[0].directions";
    lanes_not_increasing: format!("{LINE}lanes = [0.6, 0.3]\n") => "counting.lines[0].lanes[1]";
    too_many_lanes: format!("{LINE}lanes = [{}]\n", (1..=64).map(|i| format!("{}", i as f32 / 65.0)).collect::<Vec<_>>().join(", ")) => "counting.lines[0].lanes";
    zero_length_line: "[[counting.lines]]\nname = \"a\"\nstart = [5, 5]\nend = [5, 5]\n" => "counting.lines[0]";
    duplicate_line_names: format!("{LINE}{LINE}") => "counting.lines[1].name";
    lines_over_the_limit: (0..257).map(|i| format!("[[counting.lines]]\nname = \"l{i}\"\nstart = [0, 100]\nend = [300, 100]\n")).collect::<String>() => "at most 256";
    not_utf8: b"[ga]\npopulation = \xff\n".as_slice() => "not UTF-8";
}

#[test]
fn line_outside_the_frame_names_the_key() {
    let text = "[[counting.lines]]\nname = \"a\"\nstart = [0, 100]\nend = [900, 100]\n";
    refused(
        text.as_bytes(),
        &["`counting.lines[0].end`", "outside the 320x240 frame"],
    );
}

#[test]
fn ten_thousand_lines_are_refused_quickly() {
    let text: String = (0..10_000)
        .map(|i| {
            format!("[[counting.lines]]\nname = \"l{i}\"\nstart = [0, 100]\nend = [300, 100]\n")
        })
        .collect();
    let t0 = std::time::Instant::now();
    refused(text.as_bytes(), &["at most 256", "bad.toml"]);
    assert!(t0.elapsed().as_secs_f64() < 10.0, "{:?}", t0.elapsed());
}

#[test]
fn ten_megabytes_of_lines_are_refused_by_size() {
    let one = "[[counting.lines]]\nname = \"lxxxxxx\"\nstart = [0, 100]\nend = [300, 100]\n";
    let text = one.repeat(10_000_000 / one.len());
    refused(text.as_bytes(), &["bad.toml is larger than 1 MiB"]);
}

#[test]
fn dev_zero_is_refused_by_size() {
    let dir = tempfile::tempdir().unwrap();
    refused_path(
        Path::new("/dev/zero"),
        &["/dev/zero is larger than 1 MiB"],
        dir.path(),
    );
}

#[test]
fn missing_config_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    refused_path(&cfg, &["cannot read config file", "bad.toml"], dir.path());
}

#[test]
fn folder_as_config_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    std::fs::create_dir(&cfg).unwrap();
    refused_path(&cfg, &["cannot read config file", "bad.toml"], dir.path());
}

#[test]
fn bad_options_name_the_option() {
    let input = scene().join("input");
    let input = input.to_str().unwrap();
    for (args, needle) in [
        (vec!["run", input, "--fps", "0"], "--fps"),
        (vec!["run", input, "--fps", "nan"], "--fps"),
        (vec!["run", input, "--fps=-5"], "--fps"),
        (vec!["run", input, "--threads", "0"], "--threads"),
        (vec!["run", input, "--threads", "10000"], "--threads"),
        (vec!["report", "x.db", "--interval", "0"], "--interval"),
        (vec!["eval", "mot", "a", "b", "--iou", "nan"], "--iou"),
    ] {
        let out = run(&args, 30);
        out.expect(2, needle);
        assert!(!out.stderr.contains("source.image_fps"), "{out:#?}");
    }
}
