//! The live page's HTTP API against a real server on 127.0.0.1 (an ephemeral port) and a real
//! HTTP client: counts equal the store's, the token rules, 400s for bad parameters, the
//! Prometheus text, and the MJPEG stream of the annotated frames.
#![cfg(all(feature = "http", feature = "render"))]

use roadwatch::count::ReferencePoint;
use roadwatch::pipeline::{Pipeline, PipelineConfig};
use roadwatch_io::serve::{ServeConfig, ServeError, ServeSources, Server};
use roadwatch_io::sink::{
    FrameView, LiveSink, LiveState, MultiSink, RunEnd, RunInfo, RunStatus, Sink, SqliteWriter,
};
use roadwatch_io::store::SqliteReader;
use roadwatch_testkit::{Scene, SceneConfig};
use serde_json::Value;
use std::io::Read;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(60)))
        .build()
        .into()
}

/// `(status, body)` of a GET, with an optional bearer token.
fn get(url: &str, bearer: Option<&str>) -> (u16, String) {
    let mut req = agent().get(url);
    if let Some(t) = bearer {
        req = req.header("Authorization", &format!("Bearer {t}"));
    }
    let mut r = req.call().unwrap_or_else(|e| panic!("GET {url}: {e}"));
    let status = r.status().as_u16();
    (status, r.body_mut().read_to_string().unwrap())
}

fn json(url: &str) -> Value {
    let (status, body) = get(url, None);
    assert_eq!(status, 200, "{url}: {body}");
    serde_json::from_str(&body).unwrap()
}

fn server(live: Option<Arc<LiveState>>, store: Option<&Path>, token: Option<&str>) -> Server {
    Server::start(
        &ServeConfig {
            addr: "127.0.0.1:0".parse().unwrap(),
            token: token.map(String::from),
        },
        ServeSources {
            live,
            store: store.map(Path::to_path_buf),
        },
    )
    .unwrap()
}

/// Runs a synthetic scene through the pipeline into the store at `db` and the live state.
fn run_scene(db: &Path, live: &Arc<LiveState>, frames: u32) {
    let scene = Scene::new(SceneConfig {
        frames,
        ..SceneConfig::default()
    })
    .unwrap();
    let mut config = PipelineConfig::default();
    config.counting.lines = scene.counting_lines();
    config.counting.reference_point = ReferencePoint::Centroid;
    let mut pipeline = Pipeline::new(config.clone()).unwrap();
    let mut sinks = MultiSink::new();
    sinks.push(Box::new(LiveSink::new(live.clone())));
    sinks.push(Box::new(SqliteWriter::create(db).unwrap()));
    let (width, height) = (scene.config().width, scene.config().height);
    sinks
        .begin(&RunInfo {
            input: "synthetic".into(),
            config_json: serde_json::to_string(&config).unwrap(),
            version: "test".into(),
            started_at: "2026-01-01T00:00:00Z".into(),
            width,
            height,
            fps: Some(scene.config().fps as f64),
            lines: config.counting.lines.clone(),
        })
        .unwrap();
    for i in 0..scene.frames() {
        let image = scene.render(i);
        let mut report = pipeline.process(scene.frame_meta(i), &image).unwrap();
        if report.held {
            continue; // reported with the bootstrap's last frame
        }
        for r in std::mem::take(&mut report.replayed) {
            sinks.frame(&FrameView::of(&r)).unwrap();
        }
        let background = pipeline.background_rgb();
        let view = FrameView {
            report: &report,
            image: Some(&image),
            mask: pipeline.mask(),
            background: background.as_ref(),
            scale: pipeline.scale(),
            camera_shift: pipeline.camera_shift(),
        };
        sinks.frame(&view).unwrap();
    }
    for r in pipeline
        .replay_held()
        .into_iter()
        .flat_map(|r| r.into_frames())
    {
        sinks.frame(&FrameView::of(&r)).unwrap();
    }
    let remaining = pipeline.finish();
    sinks
        .finish(&RunEnd {
            status: RunStatus::Complete,
            ended_at: "2026-01-01T00:01:00Z".into(),
            frames: u64::from(scene.frames()),
            skipped_frames: 0,
            remaining_tracks: remaining,
            error: None,
        })
        .unwrap();
}

/// `(line, lane, direction, interval_start_s, count)` rows of an API answer.
fn rows(v: &Value, key: &str) -> Vec<(String, u64, String, f64, u64)> {
    v[key]
        .as_array()
        .unwrap_or_else(|| panic!("no {key} in {v}"))
        .iter()
        .map(|r| {
            (
                r["line"].as_str().unwrap().to_string(),
                r["lane"].as_u64().unwrap(),
                r["direction"].as_str().unwrap().to_string(),
                r["interval_start_s"].as_f64().unwrap_or(0.0),
                r["count"].as_u64().unwrap(),
            )
        })
        .collect()
}

#[test]
fn counts_health_vehicles_and_metrics_match_the_store() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("roadwatch.db");
    let live = Arc::new(LiveState::new(10.0));
    let both = server(Some(live.clone()), Some(&db), None);
    let base = format!("http://{}", both.local_addr());
    // A viewer of the stream, so that annotated frames are encoded during the run.
    let stream = agent().get(&format!("{base}/stream.mjpeg")).call().unwrap();
    assert_eq!(
        stream.headers()["content-type"],
        "multipart/x-mixed-replace; boundary=roadwatchframe"
    );
    let mut stream_body = stream.into_body().into_reader();
    run_scene(&db, &live, 240);

    let reader = SqliteReader::open(&db).unwrap();
    let stored = reader.counts_per_interval(1, 2.0).unwrap();
    assert!(
        stored.len() >= 3,
        "the scene should count vehicles: {stored:?}"
    );
    let expected: Vec<_> = stored
        .iter()
        .map(|c| {
            (
                c.line.clone(),
                u64::from(c.lane),
                c.direction.clone(),
                c.interval_start_s,
                c.count,
            )
        })
        .collect();
    let live_counts = json(&format!("{base}/api/v1/counts?interval=2"));
    assert_eq!(live_counts["source"], "live");
    assert_eq!(rows(&live_counts, "intervals"), expected);
    let store_counts = json(&format!("{base}/api/v1/counts?interval=2&run=1"));
    assert_eq!(store_counts["source"], "store");
    assert_eq!(rows(&store_counts, "intervals"), expected);
    let totals: Vec<_> = reader
        .counts_total(1)
        .unwrap()
        .into_iter()
        .map(|t| (t.line, u64::from(t.lane), t.direction, 0.0, t.count))
        .collect();
    assert_eq!(rows(&live_counts, "totals"), totals);

    // A window and one line: only the crossings in [from, to).
    let line = &stored[0].line;
    let window = json(&format!(
        "{base}/api/v1/counts?interval=2&from=2&to=6&line={line}"
    ));
    let in_window: Vec<_> = expected
        .iter()
        .filter(|r| &r.0 == line && r.3 >= 2.0 && r.3 < 6.0)
        .cloned()
        .collect();
    assert_eq!(rows(&window, "intervals"), in_window);

    let health = json(&format!("{base}/api/v1/health"));
    assert_eq!(
        (health["status"].as_str(), health["frames"].as_u64()),
        (Some("complete"), Some(240))
    );
    assert_eq!(health["last_frame_index"], 239);
    let stored_health = json(&format!("{base}/api/v1/health?run=1"));
    assert_eq!(stored_health["frames"], 240);

    let vehicles = json(&format!("{base}/api/v1/vehicles?run=1"));
    let crossed: std::collections::BTreeSet<u64> = reader
        .crossings(1)
        .unwrap()
        .iter()
        .map(|c| c.track_id)
        .collect();
    let listed: std::collections::BTreeSet<u64> = vehicles["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["track_id"].as_u64().unwrap())
        .collect();
    assert_eq!(listed, crossed);
    let live_vehicles = json(&format!("{base}/api/v1/vehicles"));
    assert_eq!(
        live_vehicles["vehicles"].as_array().unwrap().len(),
        crossed.len()
    );

    // /metrics: every sample line parses, every metric is typed, the counts add up.
    let (status, text) = get(&format!("{base}/metrics"), None);
    assert_eq!(status, 200);
    let mut typed = std::collections::BTreeSet::new();
    let mut counted = 0u64;
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("# TYPE ") {
            let mut w = rest.split(' ');
            typed.insert(w.next().unwrap().to_string());
            assert!(matches!(w.next(), Some("counter" | "gauge")), "{line}");
            continue;
        }
        if line.starts_with('#') {
            continue;
        }
        let (name_labels, value) = line.rsplit_once(' ').unwrap();
        let value: f64 = value.parse().unwrap_or_else(|_| panic!("{line}"));
        let name = name_labels.split('{').next().unwrap();
        assert!(typed.contains(name), "{name} has no TYPE line");
        if name == "roadwatch_count_total" {
            assert!(name_labels.contains("line=\"") && name_labels.ends_with("\"}"));
            counted += value as u64;
        }
        if name == "roadwatch_frames_total" {
            assert_eq!(value, 240.0);
        }
    }
    for m in [
        "roadwatch_frames_total",
        "roadwatch_fps",
        "roadwatch_lag_seconds",
        "roadwatch_reconnects_total",
        "roadwatch_count_total",
    ] {
        assert!(typed.contains(m), "{m} missing from\n{text}");
    }
    assert_eq!(counted, totals.iter().map(|t| t.4).sum::<u64>());

    // The stream delivered JPEG parts of the annotated view.
    let mut head = vec![0u8; 4096];
    stream_body.read_exact(&mut head).unwrap();
    let text = String::from_utf8_lossy(&head);
    assert!(
        text.starts_with("--roadwatchframe\r\nContent-Type: image/jpeg\r\nContent-Length: "),
        "{text:.80}"
    );
    let start = text.find("\r\n\r\n").unwrap() + 4;
    assert_eq!(
        &head[start..start + 2],
        &[0xFF, 0xD8],
        "a JPEG starts with SOI"
    );
    assert!(live.frame().is_some_and(|f| f.seq >= 2));
    drop(stream_body);
    both.stop().unwrap();
}

#[test]
fn a_token_is_required_off_loopback_and_checked_on_every_route() {
    let refused = Server::start(
        &ServeConfig {
            addr: "0.0.0.0:0".parse().unwrap(),
            token: None,
        },
        ServeSources {
            live: Some(Arc::new(LiveState::new(5.0))),
            store: None,
        },
    );
    assert!(matches!(refused, Err(ServeError::TokenRequired { .. })));

    let s = server(Some(Arc::new(LiveState::new(5.0))), None, Some("s3cret"));
    let base = format!("http://{}", s.local_addr());
    for route in [
        "/",
        "/api/v1/counts",
        "/api/v1/vehicles",
        "/api/v1/health",
        "/metrics",
        "/stream.mjpeg",
        "/nowhere",
    ] {
        let (status, body) = get(&format!("{base}{route}"), None);
        assert_eq!(status, 401, "{route} without a token: {body}");
        assert!(body.contains("token"), "{body}");
        let (status, _) = get(&format!("{base}{route}"), Some("wrong"));
        assert_eq!(status, 401, "{route} with a wrong token");
        let (status, _) = get(&format!("{base}{route}?token=s3cre"), None);
        assert_eq!(status, 401, "{route} with a prefix of the token");
    }
    for route in ["/", "/api/v1/counts", "/api/v1/health", "/metrics"] {
        assert_eq!(
            get(&format!("{base}{route}"), Some("s3cret")).0,
            200,
            "{route}"
        );
        assert_eq!(
            get(&format!("{base}{route}?token=s3cret"), None).0,
            200,
            "{route}"
        );
    }
}

#[test]
fn bad_parameters_get_400_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("roadwatch.db");
    let live = Arc::new(LiveState::new(5.0));
    run_scene(&db, &live, 60);
    let s = server(Some(live), None, None);
    let base = format!("http://{}", s.local_addr());
    for (query, says) in [
        ("/api/v1/counts?interval=0", "interval=0"),
        ("/api/v1/counts?interval=-5", "interval=-5"),
        ("/api/v1/counts?interval=soon", "\\\"soon\\\""),
        ("/api/v1/counts?from=10&to=5", "not before"),
        ("/api/v1/counts?from=NaN", "from="),
        ("/api/v1/counts?line=nosuchline", "no such counting line"),
        ("/api/v1/counts?lines=main", "unknown parameter"),
        ("/api/v1/counts?interval=1&interval=2", "twice"),
        ("/api/v1/counts?run=1", "run= reads a store"),
        ("/api/v1/vehicles?from=1", "unknown parameter"),
        ("/api/v1/health?run=x", "not a run id"),
    ] {
        let (status, body) = get(&format!("{base}{query}"), None);
        assert_eq!(status, 400, "{query}: {body}");
        let v: Value = serde_json::from_str(&body).unwrap();
        let message = v["error"].to_string();
        assert!(message.contains(says), "{query}: {message}");
    }
    let store = server(None, Some(&db), None);
    let base = format!("http://{}", store.local_addr());
    let (status, body) = get(&format!("{base}/api/v1/counts?run=9"), None);
    assert_eq!(status, 404, "{body}");
    assert!(body.contains("run=9"), "{body}");
    let (status, body) = get(&format!("{base}/stream.mjpeg"), None);
    assert_eq!(status, 404, "{body}");
}
