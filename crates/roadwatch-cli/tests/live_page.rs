//! The live page in a real browser: headless Chromium loads `roadwatch run --http` while a
//! stream plays (a synthetic scene of 40 s written frame by frame, at 30 frames per second, into
//! a named pipe as Y4M), and the counts on the page change. Also takes a screenshot of the page (kept at
//! `$ROADWATCH_LIVE_SCREENSHOT` when set). Skips with a message when Chromium is missing; fails
//! then under `CI=true`.
#![cfg(unix)]

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_roadwatch"))
}

/// Chromium's program, if installed.
fn chromium() -> Option<PathBuf> {
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .find_map(|name| {
            std::env::var_os("PATH").and_then(|paths| {
                std::env::split_paths(&paths)
                    .map(|d| d.join(name))
                    .find(|p| p.is_file())
            })
        })
}

/// Runs headless Chromium on `url` with `extra` arguments; its stdout.
fn headless(chromium: &Path, profile: &Path, extra: &[&str], url: &str) -> String {
    let out = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-dev-shm-usage",
            "--virtual-time-budget=4000",
            "--timeout=20000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(url)
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .output()
        .expect("chromium runs");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The number in the element `id="ID"` of a dumped DOM.
fn number_in(dom: &str, id: &str) -> Option<u64> {
    let at = dom.find(&format!("id=\"{id}\""))?;
    let rest = &dom[at..];
    let text = &rest[rest.find('>')? + 1..];
    text[..text.find('<')?].trim().parse().ok()
}

fn api(base: &str, path: &str) -> serde_json::Value {
    let body = ureq::get(&format!("{base}{path}"))
        .call()
        .and_then(|mut r| r.body_mut().read_to_string())
        .unwrap_or_else(|e| panic!("GET {path}: {e}"));
    serde_json::from_str(&body).unwrap()
}

fn api_total(base: &str) -> u64 {
    api(base, "/api/v1/counts")["totals"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["count"].as_u64().unwrap())
        .sum()
}

/// The frames of a synthetic scene, in order.
fn scene_frames(scene: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(scene.join("input"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
}

/// The Y4M header for frames of `(width, height)` at 30 frames per second, 4:4:4.
fn y4m_header((width, height): (u32, u32)) -> String {
    format!("YUV4MPEG2 W{width} H{height} F30:1 Ip A1:1 C444\n")
}

/// One PNG frame as Y4M 4:4:4 planes (BT.601, limited range), and its size.
fn y4m_frame(png: &Path) -> (Vec<u8>, (u32, u32)) {
    let img = image::open(png).unwrap().to_rgb8();
    let n = (img.width() * img.height()) as usize;
    let mut out = vec![0u8; 3 * n];
    for (i, p) in img.pixels().enumerate() {
        let [r, g, b] = p.0.map(f64::from);
        out[i] = (16.0 + (65.481 * r + 128.553 * g + 24.966 * b) / 255.0).round() as u8;
        out[n + i] = (128.0 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255.0).round() as u8;
        out[2 * n + i] = (128.0 + (112.0 * r - 93.786 * g - 18.214 * b) / 255.0).round() as u8;
    }
    (out, img.dimensions())
}

/// Kills the run if the test fails half-way.
struct Run(Option<Child>);

impl Drop for Run {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

#[test]
fn the_counts_on_the_live_page_change_while_a_stream_plays() {
    let Some(chromium) = chromium() else {
        let msg = "live page test skipped: chromium is not installed (apt-get install chromium)";
        assert!(std::env::var("CI").as_deref() != Ok("true"), "{msg}");
        eprintln!("{msg}");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene");
    let made = bin()
        .args(["synth", "--frames", "1200"])
        .arg(&scene)
        .output()
        .unwrap();
    assert!(made.status.success(), "{made:?}");
    let frames = scene_frames(&scene);
    let fifo = dir.path().join("live.y4m");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );

    let mut child = bin()
        .arg("run")
        .arg(&fifo)
        .arg("-c")
        .arg(scene.join("roadwatch.toml"))
        .arg("-o")
        .arg(dir.path().join("out"))
        .args(["--http", "127.0.0.1:0", "--http-fps", "10", "-q"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let mut run = Run(Some(child));
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(rest) = line.strip_prefix("roadwatch: live page on ") {
                let _ = tx.send(rest.trim_end_matches('/').to_string());
            } else {
                eprintln!("run: {line}");
            }
        }
    });
    let base = rx
        .recv_timeout(Duration::from_secs(60))
        .expect("the run prints where the live page is");

    // The stream: frames at 30 per second until told to stop.
    let stop = Arc::new(AtomicBool::new(false));
    let stopping = stop.clone();
    let writer = std::thread::spawn(move || {
        let mut pipe = std::fs::OpenOptions::new().write(true).open(&fifo).unwrap();
        let t0 = Instant::now();
        for (i, png) in frames.iter().enumerate() {
            if stopping.load(Ordering::SeqCst) {
                break;
            }
            let (planes, size) = y4m_frame(png);
            if i == 0 {
                pipe.write_all(y4m_header(size).as_bytes()).unwrap();
            }
            let due = t0 + Duration::from_secs_f64(i as f64 / 30.0);
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
            let sent = pipe
                .write_all(b"FRAME\n")
                .and_then(|()| pipe.write_all(&planes));
            if sent.is_err() {
                break;
            }
        }
    });

    let deadline = Instant::now() + Duration::from_secs(90);
    while api(&base, "/api/v1/health")["frames"].as_u64().unwrap_or(0) < 30 {
        assert!(Instant::now() < deadline, "the run did not start");
        std::thread::sleep(Duration::from_millis(100));
    }
    let profile = dir.path().join("chromium-profile");
    let page = format!("{base}/?interval=1&stream=0");
    let first = headless(&chromium, &profile, &["--dump-dom"], &page);
    let first_total = number_in(&first, "total-count").unwrap_or_else(|| panic!("{first}"));
    let first_frames = number_in(&first, "health-frames").unwrap_or_else(|| panic!("{first}"));
    assert!(first_frames >= 30, "{first}");
    // Until the run has counted more vehicles than the first page showed.
    while api_total(&base) <= first_total {
        assert!(
            Instant::now() < deadline,
            "no new vehicle counted in 90 s (page showed {first_total})"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let second = headless(&chromium, &profile, &["--dump-dom"], &page);
    let second_total = number_in(&second, "total-count").unwrap_or_else(|| panic!("{second}"));
    let second_frames = number_in(&second, "health-frames").unwrap();
    assert!(
        second_total > first_total && second_frames > first_frames,
        "the page did not change: {first_total} vehicles at frame {first_frames}, then {second_total} at {second_frames}"
    );
    assert!(second.contains("<rect"), "the chart has no bar:\n{second}");

    // A screenshot with the live view.
    let shot = std::env::var_os("ROADWATCH_LIVE_SCREENSHOT")
        .map(PathBuf::from)
        .unwrap_or_else(|| dir.path().join("live.png"));
    headless(
        &chromium,
        &profile,
        &[
            &format!("--screenshot={}", shot.display()),
            "--window-size=1280,900",
        ],
        &format!("{base}/?interval=1"),
    );
    let png = image::open(&shot).expect("chromium wrote the screenshot");
    assert_eq!((png.width(), png.height()), (1280, 900));

    stop.store(true, Ordering::SeqCst);
    writer.join().unwrap();
    let status = run.0.take().unwrap().wait().unwrap();
    assert!(status.success(), "the run ended with {status}");
}
