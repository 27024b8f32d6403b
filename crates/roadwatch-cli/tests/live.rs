//! Live runs that survive (issue 11): `roadwatch run http://...` against an MJPEG-over-HTTP stream
//! that this test serves itself on 127.0.0.1 with ffmpeg, and `roadwatch run rtsp://...` against
//! an RTSP server (GStreamer's, `tests/live/rtsp_server.py`) on 127.0.0.1; each is killed, stalled
//! and restarted mid-run.
//!
//! Why the counts must be equal to the file run's: the stream is a folder of JPEG frames served in
//! order by `ffmpeg -re -start_number S -i DIR/in%06d.jpg -c copy -f mpjpeg -flush_packets 1
//! -listen 1` (one frame per multipart part, each written whole). When the server is killed (or
//! stopped: the stream stalls), roadwatch says after which frame it lost the stream
//! (`stream lost after frame K`); the test starts the server again at frame K, so every frame
//! reaches the pipeline exactly once and in order. The tracker and the counter work in frames
//! (their time limits are frame counts) and the pipeline is not reset across a gap, so the live
//! run sees the same frame sequence as the file run and must count the same vehicles on the same
//! lines. The file run reads the same JPEG bytes (copied into an MJPEG Matroska file) through the
//! same ffmpeg decoder, so the pixels are the same too. The RTSP server sends the JPEG bytes of a
//! Matroska clip of frames `K..` as RTP/JPEG over the RTSP connection (roadwatch's default
//! `live.rtsp_transport = "tcp"`), paced by the clip's times.
//!
//! Needs ffmpeg, and for RTSP the system Python with GStreamer's RTSP server (`python3-gi`,
//! `gir1.2-gst-rtsp-server-1.0`, `gstreamer1.0-plugins-good`): skipped with a message when
//! missing, a failure under `CI=true` (CI installs them). Uses the CDnet highway frames of `../shared/data` when present, else a synthetic
//! scene from `roadwatch synth` encoded to JPEG by ffmpeg.

use std::io::{BufRead, BufReader};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

/// A child process killed when dropped (a failing test leaves no server behind).
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Frames served (15 s at 30 fps).
const FRAMES: u64 = 450;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_roadwatch"))
}

fn have_ffmpeg() -> bool {
    let ok = Command::new("ffmpeg")
        .arg("-version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    present(ok, "ffmpeg", "ffmpeg")
}

/// Whether `what` is there; if not, a skip message, or a failure under `CI=true`.
fn present(ok: bool, what: &str, packages: &str) -> bool {
    if !ok {
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("live tests: {what} is missing, and CI=true: CI installs {packages}");
        }
        eprintln!("skipped live test: {what} is not installed (apt-get install {packages})");
    }
    ok
}

/// The system Python (the one Debian's `python3-gi` belongs to).
fn system_python() -> &'static str {
    if Path::new("/usr/bin/python3").is_file() {
        "/usr/bin/python3"
    } else {
        "python3"
    }
}

fn have_rtsp_server() -> bool {
    let ok = Command::new(system_python())
        .args([
            "-c",
            "import gi; gi.require_version('GstRtspServer', '1.0'); \
             from gi.repository import Gst, GstRtspServer; Gst.init(None); \
             assert Gst.ElementFactory.find('rtpjpegpay') and Gst.ElementFactory.find('matroskademux')",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    present(
        ok,
        "GStreamer's RTSP server for the system python3",
        "python3-gi gir1.2-gst-rtsp-server-1.0 gstreamer1.0-plugins-good",
    )
}

/// The frames (`DIR/in%06d.jpg` from 1) and the config to count them with.
fn frames(tmp: &Path) -> (PathBuf, PathBuf) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let highway = roadwatch_testkit::shared_data::root().join("cdnet/highway/input");
    if highway.join("in000001.jpg").is_file() {
        return (highway, root.join("configs/highway.toml"));
    }
    // A CI without the data fails in `require`; elsewhere, a synthetic scene.
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        roadwatch_testkit::shared_data::require("live", "cdnet/highway/input");
    }
    let scene = tmp.join("scene");
    let out = bin()
        .args(["synth", "--frames", &FRAMES.to_string(), "--out"])
        .arg(&scene)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let jpg = tmp.join("jpg");
    std::fs::create_dir_all(&jpg).unwrap();
    ffmpeg(&[
        "-i",
        &scene.join("input/in%06d.png").to_string_lossy(),
        "-c:v",
        "mjpeg",
        "-q:v",
        "3",
        "-start_number",
        "1",
        &jpg.join("in%06d.jpg").to_string_lossy(),
    ]);
    (jpg, scene.join("roadwatch.toml"))
}

fn ffmpeg(args: &[&str]) {
    let out = Command::new("ffmpeg")
        .args(["-nostdin", "-hide_banner", "-loglevel", "error", "-y"])
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "ffmpeg {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Whether something listens on 127.0.0.1:`port`, from /proc/net/tcp (a test connection would
/// take the server's one client).
fn listening(port: u16) -> bool {
    let needle = format!(":{port:04X} 00000000:0000 0A");
    std::fs::read_to_string("/proc/net/tcp").is_ok_and(|t| t.contains(&needle))
}

/// A kind of stream the live run reads.
#[derive(Clone, Copy, PartialEq)]
enum Protocol {
    /// MJPEG over HTTP, served by ffmpeg; frames timed by arrival.
    Http,
    /// RTP/JPEG over RTSP, served by GStreamer; frames timed by the stream.
    Rtsp,
}

impl Protocol {
    fn url(self, port: u16) -> String {
        match self {
            Protocol::Http => format!("http://127.0.0.1:{port}/"),
            Protocol::Rtsp => format!("rtsp://127.0.0.1:{port}/cam"),
        }
    }

    /// Serves frames `from..FRAMES` (0-based) of `dir` at 30 fps; returns once it listens.
    fn serve(self, dir: &Path, from: u64, port: u16, tmp: &Path) -> Guard {
        let child = match self {
            Protocol::Http => return serve_http(dir, from, port),
            Protocol::Rtsp => {
                let clip = tmp.join(format!("from{from}.mkv"));
                mjpeg_clip(dir, from, &clip);
                let script =
                    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/live/rtsp_server.py");
                Command::new(system_python())
                    .arg(script)
                    .arg(&clip)
                    .arg(port.to_string())
                    .stdin(Stdio::null())
                    .stdout(Stdio::null())
                    .spawn()
                    .unwrap()
            }
        };
        wait_listening(port);
        Guard(child)
    }
}

/// Copies the JPEG bytes of frames `from..FRAMES` (0-based) of `dir` into an MJPEG Matroska
/// clip at 30 fps.
fn mjpeg_clip(dir: &Path, from: u64, clip: &Path) {
    ffmpeg(&[
        "-framerate",
        "30",
        "-start_number",
        &(from + 1).to_string(),
        "-i",
        &dir.join("in%06d.jpg").to_string_lossy(),
        "-frames:v",
        &(FRAMES - from).to_string(),
        "-c",
        "copy",
        &clip.to_string_lossy(),
    ]);
}

fn wait_listening(port: u16) {
    let t0 = Instant::now();
    while !listening(port) {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "the server does not listen"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Serves frames `from..FRAMES` (0-based) of `dir` at 30 fps as MJPEG over HTTP.
fn serve_http(dir: &Path, from: u64, port: u16) -> Guard {
    let child = Command::new("ffmpeg")
        .args(["-nostdin", "-hide_banner", "-loglevel", "error", "-re"])
        .args([
            "-framerate",
            "30",
            "-start_number",
            &(from + 1).to_string(),
            "-i",
        ])
        .arg(dir.join("in%06d.jpg"))
        .args(["-frames:v", &(FRAMES - from).to_string()])
        .args([
            "-c",
            "copy",
            "-f",
            "mpjpeg",
            "-flush_packets",
            "1",
            "-listen",
            "1",
        ])
        .arg(format!("http://127.0.0.1:{port}/"))
        .stdin(Stdio::null())
        .spawn()
        .unwrap();
    wait_listening(port);
    Guard(child)
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([format!("-{sig}"), child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{sig}");
}

/// Waits for a stderr line containing `needle`; returns the number after it.
fn wait_for(lines: &Receiver<String>, needle: &str, log: &mut Vec<String>) -> u64 {
    let deadline = Instant::now() + Duration::from_secs(40);
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let line = lines
            .recv_timeout(left)
            .unwrap_or_else(|_| panic!("no '{needle}' on roadwatch's stderr:\n{}", log.join("\n")));
        log.push(line.clone());
        if let Some(i) = line.find(needle) {
            let rest = &line[i + needle.len()..];
            let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
            return digits.parse().unwrap_or_else(|_| panic!("{line}"));
        }
    }
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_stream_killed_stalled_and_restarted_counts_as_the_file() {
    if have_ffmpeg() {
        killed_stalled_and_restarted(Protocol::Http);
    }
}

#[test]
fn an_rtsp_stream_killed_stalled_and_restarted_counts_as_the_file() {
    if have_ffmpeg() && have_rtsp_server() {
        killed_stalled_and_restarted(Protocol::Rtsp);
    }
}

/// The file run and the live run of the same frames: the server is killed, then stalled and
/// killed, then serves to the end; every frame reaches the pipeline once, so the counts are equal.
fn killed_stalled_and_restarted(protocol: Protocol) {
    let tmp = tempfile::tempdir().unwrap();
    let (dir, config) = frames(tmp.path());
    // The file run: the same JPEG bytes, decoded by the same ffmpeg.
    let clip = tmp.path().join("clip.mkv");
    mjpeg_clip(&dir, 0, &clip);
    let file_out = tmp.path().join("file");
    let out = bin()
        .arg("run")
        .arg(&clip)
        .arg("-c")
        .arg(&config)
        .arg("-o")
        .arg(&file_out)
        .arg("-q")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // The live run, reconnecting fast.
    let live_config = tmp.path().join("live.toml");
    let mut text = std::fs::read_to_string(&config).unwrap();
    text.push_str("\n[live]\nstall_timeout_s = 2\nbackoff_initial_s = 0.25\nbackoff_max_s = 1\n");
    std::fs::write(&live_config, text).unwrap();
    let port = free_port();
    let mut server = protocol.serve(&dir, 0, port, tmp.path());
    let live_out = tmp.path().join("live");
    let mut run = Guard(
        bin()
            .arg("run")
            .arg(protocol.url(port))
            .arg("-c")
            .arg(&live_config)
            .arg("-o")
            .arg(&live_out)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let stderr = run.0.stderr.take().unwrap();
    let (tx, lines) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let mut log = Vec::new();

    // 1. Killed: the connection ends.
    std::thread::sleep(Duration::from_secs(3));
    server.0.kill().unwrap();
    server.0.wait().unwrap();
    let k1 = wait_for(&lines, "stream lost after frame ", &mut log);
    assert!(k1 > 0 && k1 < FRAMES, "{k1}");
    std::thread::sleep(Duration::from_millis(1500));
    let mut server = protocol.serve(&dir, k1, port, tmp.path());
    assert_eq!(wait_for(&lines, "stream back at frame ", &mut log), k1);

    // 2. Stopped: the stream stalls until live.stall_timeout_s; then the server is gone.
    std::thread::sleep(Duration::from_secs(3));
    signal(&server.0, "STOP");
    let k2 = wait_for(&lines, "stream lost after frame ", &mut log);
    assert!(k2 > k1 && k2 < FRAMES, "{k1} {k2}");
    server.0.kill().unwrap();
    server.0.wait().unwrap();
    let server = protocol.serve(&dir, k2, port, tmp.path());
    assert_eq!(wait_for(&lines, "stream back at frame ", &mut log), k2);

    // 3. The stream is served to its end, then the run is stopped as a service manager would.
    assert_eq!(
        wait_for(&lines, "stream lost after frame ", &mut log),
        FRAMES
    );
    drop(server);
    signal(&run.0, "INT");
    let status = run.0.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{}", log.join("\n"));

    let (file, live) = (summary(&file_out), summary(&live_out));
    assert_eq!(live["frames"], FRAMES);
    assert_eq!(file["frames"], FRAMES);
    assert_eq!(live["status"], "incomplete");
    assert!(file["crossings"].as_u64().unwrap() > 0, "{file}");
    assert_eq!(live["counts"], file["counts"], "live {live}\nfile {file}");
    assert_eq!(live["crossings"], file["crossings"]);
    assert_eq!(live["live"]["gaps"], 3, "{live}");
    assert_eq!(live["live"]["reconnects"], 2, "{live}");

    let conn = rusqlite::Connection::open(live_out.join("roadwatch.db")).unwrap();
    let mut stmt = conn
        .prepare("SELECT start_frame, end_utc IS NOT NULL, reason, attempts FROM gaps ORDER BY start_frame")
        .unwrap();
    let gaps: Vec<(u64, bool, String, u32)> = stmt
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(gaps.len(), 3, "{gaps:?}");
    assert_eq!((gaps[0].0, gaps[0].1), (k1, true), "{gaps:?}");
    assert_eq!(gaps[0].2, "the stream ended");
    assert!(gaps[0].3 >= 1, "{gaps:?}");
    assert_eq!((gaps[1].0, gaps[1].1), (k2, true), "{gaps:?}");
    assert!(gaps[1].2.contains("stall_timeout_s"), "{gaps:?}");
    // Open when the run was stopped.
    assert_eq!((gaps[2].0, gaps[2].1), (FRAMES, false), "{gaps:?}");
    let (status, frames): (String, u64) = conn
        .query_row("SELECT status, frames FROM runs", [], |r| {
            Ok((r.get(0)?, r.get(1)?))
        })
        .unwrap();
    assert_eq!((status.as_str(), frames), ("incomplete", FRAMES));
    // Crossings and pts: times go on across the gaps (the stream's own within a connection).
    let pts: Vec<f64> = conn
        .prepare("SELECT pts FROM frames ORDER BY frame_index")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert!(pts.windows(2).all(|w| w[1] > w[0]), "pts must increase");
    // An MJPEG stream has no times: frames are timed by their arrival, paced at 30 fps by `-re`;
    // RTSP frames carry the stream's times, 1/30 s apart.
    let rate = (k1 - 1) as f64 / (pts[k1 as usize - 1] - pts[0]);
    assert!((rate - 30.0).abs() < 3.0, "{rate} fps");
    let jump = pts[k1 as usize] - pts[k1 as usize - 1];
    assert!(jump > 1.0, "the first gap (1.5 s down) is {jump} s in pts");
}

#[test]
fn an_unreachable_stream_fails_at_once_with_an_input_error() {
    if !have_ffmpeg() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let port = free_port();
    let out = bin()
        .arg("run")
        .arg(format!("http://127.0.0.1:{port}/"))
        .arg("-o")
        .arg(tmp.path().join("out"))
        .arg("-q")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains(&format!("127.0.0.1:{port}")) && err.contains("refused"),
        "{err}"
    );
}
