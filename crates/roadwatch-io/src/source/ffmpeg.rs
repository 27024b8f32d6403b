//! Any other input through the `ffmpeg` program: AVI, MKV, WebM, HEVC/AV1 MP4, RTSP/HTTP streams,
//! V4L2 cameras (`/dev/video*`).
//!
//! `ffprobe` gives the size and rate of the first video stream; `ffmpeg` decodes it to raw `rgb24`
//! over a pipe (`-vsync passthrough`, so frames are neither duplicated nor dropped). Timestamps come
//! from the decoder's own output: ffmpeg's `showinfo` filter logs each decoded frame's presentation
//! time on stderr as the frame goes to the pipe, and the frame's pts is that time less the first
//! frame's. Where a frame has none, or where it would not come after the previous frame's, it is the
//! previous frame's plus 1 / fps (30 fps when the stream has no rate), so times always increase.
//! (Packets of AVI files carry no pts at all: listing the packets' times and sorting them, as
//! roadwatch once did, put frame 561 of such a file 19 s before frame 560.) The program names can be overridden with the environment variables
//! [`ENV_FFMPEG`] and [`ENV_FFPROBE`].

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use roadwatch::{FrameMeta, RgbFrame};

use super::{
    DEFAULT_IMAGE_FPS, DecodeError, FrameSource, SourceFrame, SourceInfo, SourceKind,
    is_stream_input,
};

/// Environment variable naming the `ffmpeg` program (default `ffmpeg`, looked up on `PATH`).
pub const ENV_FFMPEG: &str = "ROADWATCH_FFMPEG";
/// Environment variable naming the `ffprobe` program (default `ffprobe`, looked up on `PATH`).
pub const ENV_FFPROBE: &str = "ROADWATCH_FFPROBE";

/// How to install ffmpeg, shown in [`DecodeError::FfmpegMissing`].
const INSTALL_HINT: &str = "install ffmpeg (it includes ffprobe): `apt-get install ffmpeg` (Debian/Ubuntu), \
`dnf install ffmpeg` (Fedora), `brew install ffmpeg` (macOS), `winget install ffmpeg` (Windows), or set \
ROADWATCH_FFMPEG / ROADWATCH_FFPROBE to the programs' paths; MP4/H.264, Y4M and image folders need no ffmpeg";

/// Most error output kept from a child, in bytes.
const MAX_STDERR_BYTES: usize = 8192;

/// The `ffmpeg` and `ffprobe` programs to run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FfmpegPrograms {
    /// Name or path of `ffmpeg`.
    pub ffmpeg: String,
    /// Name or path of `ffprobe`.
    pub ffprobe: String,
}

impl Default for FfmpegPrograms {
    fn default() -> Self {
        Self {
            ffmpeg: "ffmpeg".into(),
            ffprobe: "ffprobe".into(),
        }
    }
}

impl FfmpegPrograms {
    /// The defaults, overridden by [`ENV_FFMPEG`] / [`ENV_FFPROBE`] when set and non-empty.
    pub fn from_env() -> Self {
        let get = |k: &str, d: &str| {
            std::env::var(k)
                .ok()
                .filter(|v| !v.is_empty())
                .unwrap_or_else(|| d.into())
        };
        Self {
            ffmpeg: get(ENV_FFMPEG, "ffmpeg"),
            ffprobe: get(ENV_FFPROBE, "ffprobe"),
        }
    }

    /// True when both programs can be found.
    pub fn available(&self) -> bool {
        find_program(&self.ffmpeg).is_some() && find_program(&self.ffprobe).is_some()
    }
}

/// Resolves a program name like the shell: a name with a `/` is a path, others are looked up on `PATH`.
fn find_program(name: &str) -> Option<PathBuf> {
    let p = Path::new(name);
    if name.contains(std::path::MAIN_SEPARATOR) || name.contains('/') {
        return p.is_file().then(|| p.to_path_buf());
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|d| d.join(name))
        .find(|c| c.is_file())
}

fn run_ffprobe(ffprobe: &Path, input: &str, args: &[&str]) -> Result<String, DecodeError> {
    let out = Command::new(ffprobe)
        .args(["-v", "error", "-select_streams", "v:0"])
        .args(args)
        .arg(input)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| DecodeError::Ffmpeg {
            path: input.into(),
            program: ffprobe.display().to_string(),
            why: e.to_string(),
        })?;
    if !out.status.success() {
        let mut err = String::from_utf8_lossy(&out.stderr).into_owned();
        err.truncate(MAX_STDERR_BYTES);
        return Err(DecodeError::Ffmpeg {
            path: input.into(),
            program: "ffprobe".into(),
            why: format!("{}: {}", out.status, err.trim()),
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}

fn parse_rate(s: &str) -> Option<f64> {
    let (n, d) = s.split_once('/').unwrap_or((s, "1"));
    let (n, d): (f64, f64) = (n.trim().parse().ok()?, d.trim().parse().ok()?);
    let r = n / d;
    (r.is_finite() && r > 0.0).then_some(r)
}

/// Any input decoded by the `ffmpeg` program; the child is killed when the source is dropped.
#[derive(Debug)]
pub struct FfmpegSource {
    info: SourceInfo,
    /// Shared with [`FfmpegKiller`], which ends a stalled stream from another thread.
    child: Arc<Mutex<Child>>,
    stdout: ChildStdout,
    stderr: Option<JoinHandle<String>>,
    /// Each decoded frame's presentation time in seconds, as ffmpeg logs it (`None`: no pts).
    frame_times: Receiver<Option<f64>>,
    /// False once a frame's time did not come within [`LOG_WAIT`]: frame periods from then on.
    log_usable: bool,
    clock: FrameClock,
    index: u64,
    done: bool,
}

impl FfmpegSource {
    /// Opens `input` with the programs named by the environment ([`FfmpegPrograms::from_env`]).
    pub fn open(input: &str) -> Result<Self, DecodeError> {
        Self::open_with(input, &FfmpegPrograms::from_env())
    }

    /// Opens `input` with the given programs.
    ///
    /// # Errors
    /// [`DecodeError::NotFound`] for a missing local file, [`DecodeError::FfmpegMissing`] when a
    /// program cannot be found, [`DecodeError::Ffmpeg`] when `ffprobe` fails (unknown format, no video
    /// stream...), [`DecodeError::Unsupported`] for a size outside `1..=MAX_FRAME_SIDE_PX`.
    pub fn open_with(input: &str, programs: &FfmpegPrograms) -> Result<Self, DecodeError> {
        if !is_stream_input(input) {
            std::fs::metadata(input).map_err(|e| DecodeError::io(input, e))?;
        }
        let missing = |program: &str| DecodeError::FfmpegMissing {
            path: input.into(),
            program: program.into(),
            hint: INSTALL_HINT.into(),
        };
        let ffmpeg = find_program(&programs.ffmpeg).ok_or_else(|| missing(&programs.ffmpeg))?;
        let ffprobe = find_program(&programs.ffprobe).ok_or_else(|| missing(&programs.ffprobe))?;
        let json = run_ffprobe(
            &ffprobe,
            input,
            &[
                "-show_entries",
                "stream=width,height,r_frame_rate,nb_frames",
                "-of",
                "json",
            ],
        )?;
        let v: serde_json::Value =
            serde_json::from_str(&json).map_err(|e| DecodeError::Ffmpeg {
                path: input.into(),
                program: "ffprobe".into(),
                why: format!("unreadable output: {e}"),
            })?;
        let Some(stream) = v.get("streams").and_then(|s| s.get(0)) else {
            return Err(DecodeError::unsupported(input, "no video stream"));
        };
        let dim = |k: &str| {
            stream
                .get(k)
                .and_then(serde_json::Value::as_u64)
                .and_then(|d| u32::try_from(d).ok())
        };
        let (Some(width), Some(height)) = (dim("width"), dim("height")) else {
            return Err(DecodeError::unsupported(
                input,
                "the video stream has no size",
            ));
        };
        roadwatch::frame::check_size(width, height)
            .map_err(|e| DecodeError::unsupported(input, e.to_string()))?;
        let fps = stream
            .get("r_frame_rate")
            .and_then(|r| r.as_str())
            .and_then(parse_rate);
        let frame_count = stream
            .get("nb_frames")
            .and_then(|n| n.as_str())
            .and_then(|n| n.parse::<u64>().ok())
            .filter(|&n| n > 0);
        let info = SourceInfo {
            path: input.into(),
            kind: SourceKind::Ffmpeg,
            width,
            height,
            fps,
            frame_count,
        };
        Self::spawn(&ffmpeg, info, &[], &[], None)
    }

    /// Opens a stream (URL, device) without `ffprobe`, which would take the connection of a
    /// server that serves one client: the size and rate come from ffmpeg's own description of
    /// its output, waited for up to `wait`. Output is flushed frame by frame (`-flush_packets 1`).
    /// `input_options` go before `-i` (for example `-rtsp_transport tcp`). Used by
    /// [`LiveSource`](super::LiveSource) for every (re)connection.
    ///
    /// # Errors
    /// As [`FfmpegSource::open_with`]; [`DecodeError::Ffmpeg`] with ffmpeg's error lines when it
    /// ends (or `wait` passes) before describing its output.
    pub fn open_stream(
        input: &str,
        programs: &FfmpegPrograms,
        input_options: &[&str],
        wait: std::time::Duration,
    ) -> Result<Self, DecodeError> {
        let ffmpeg = find_program(&programs.ffmpeg).ok_or_else(|| DecodeError::FfmpegMissing {
            path: input.into(),
            program: programs.ffmpeg.clone(),
            hint: INSTALL_HINT.into(),
        })?;
        let info = SourceInfo {
            path: input.into(),
            kind: SourceKind::Ffmpeg,
            width: 0,
            height: 0,
            fps: None,
            frame_count: None,
        };
        let (header_tx, header) = channel();
        let mut source = Self::spawn(
            &ffmpeg,
            info,
            input_options,
            &["-flush_packets", "1"],
            Some(header_tx),
        )?;
        match header.recv_timeout(wait) {
            Ok((width, height, fps)) => {
                roadwatch::frame::check_size(width, height)
                    .map_err(|e| DecodeError::unsupported(input, e.to_string()))?;
                source.info.width = width;
                source.info.height = height;
                source.info.fps = fps;
                source.clock = FrameClock::new(fps.unwrap_or(DEFAULT_IMAGE_FPS));
                Ok(source)
            }
            Err(e) => {
                let timed_out = matches!(e, std::sync::mpsc::RecvTimeoutError::Timeout);
                source.killer().kill();
                source.done = true;
                let err = source.finish().err();
                let why = match err {
                    _ if timed_out => format!("no video after {:.1} s", wait.as_secs_f64()),
                    Some(DecodeError::Ffmpeg { why, .. }) => why,
                    _ => "ended before any video".into(),
                };
                Err(DecodeError::Ffmpeg {
                    path: input.into(),
                    program: "ffmpeg".into(),
                    why,
                })
            }
        }
    }

    /// Starts ffmpeg on `info.path`, decoding to rgb24 on stdout (`input_options`: options for
    /// the input, before `-i`; `extra`: more output options; `header`: where the log reader sends
    /// the output's size and rate).
    fn spawn(
        ffmpeg: &Path,
        info: SourceInfo,
        input_options: &[&str],
        extra: &[&str],
        header: Option<Sender<OutputHeader>>,
    ) -> Result<Self, DecodeError> {
        let input = info.path.clone();
        let input = input.as_str();
        let missing = |program: &str| DecodeError::FfmpegMissing {
            path: input.into(),
            program: program.into(),
            hint: INSTALL_HINT.into(),
        };
        let mut child = Command::new(ffmpeg)
            .args([
                "-nostdin",
                "-hide_banner",
                "-nostats",
                "-loglevel",
                "level+info",
            ])
            .args(input_options)
            .args(["-i", input])
            .args([
                "-map",
                "0:v:0",
                "-vsync",
                "passthrough",
                "-vf",
                "showinfo=checksum=0",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
            ])
            .args(extra)
            .arg("-")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::NotFound {
                    missing(&ffmpeg.display().to_string())
                } else {
                    DecodeError::Ffmpeg {
                        path: input.into(),
                        program: "ffmpeg".into(),
                        why: e.to_string(),
                    }
                }
            })?;
        let (Some(stdout), Some(err)) = (child.stdout.take(), child.stderr.take()) else {
            let _ = child.kill();
            let _ = child.wait();
            return Err(DecodeError::Ffmpeg {
                path: input.into(),
                program: "ffmpeg".into(),
                why: "no pipes".into(),
            });
        };
        let (times, frame_times) = channel();
        let stderr = std::thread::spawn(move || read_log(err, &times, header.as_ref()));
        let fps = info.fps;
        Ok(Self {
            info,
            child: Arc::new(Mutex::new(child)),
            stdout,
            stderr: Some(stderr),
            frame_times,
            log_usable: true,
            clock: FrameClock::new(fps.unwrap_or(DEFAULT_IMAGE_FPS)),
            index: 0,
            done: false,
        })
    }

    /// A handle that kills this ffmpeg from another thread (a stalled stream's read then ends).
    pub fn killer(&self) -> FfmpegKiller {
        FfmpegKiller(self.child.clone())
    }

    /// Waits for ffmpeg at the end of its output; an error if it failed.
    fn finish(&mut self) -> Result<(), DecodeError> {
        let status = self
            .child
            .lock()
            .map_err(|_| DecodeError::unsupported(&self.info.path, "ffmpeg handle poisoned"))?
            .wait()
            .map_err(|e| DecodeError::io(&self.info.path, e))?;
        let err = self
            .stderr
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        if !status.success() {
            return Err(DecodeError::Ffmpeg {
                path: self.info.path.clone(),
                program: "ffmpeg".into(),
                why: format!("{status}: {err}"),
            });
        }
        if self.index == 0 {
            return Err(DecodeError::NoFrames {
                path: self.info.path.clone(),
            });
        }
        Ok(())
    }
}

impl FfmpegSource {
    /// The pts of the frame just read: its logged time less the first frame's, or the previous
    /// pts plus one frame period where it has none or would not increase (module documentation).
    fn next_pts(&mut self) -> f64 {
        // ffmpeg logs a frame before writing it, so its time is normally waiting already; the
        // bound only keeps an ffmpeg that logs no frames (another log format) from blocking.
        let logged = if self.log_usable {
            match self.frame_times.recv_timeout(LOG_WAIT) {
                Ok(t) => t,
                Err(_) => {
                    self.log_usable = false;
                    None
                }
            }
        } else {
            None
        };
        self.clock.next(logged)
    }
}

/// Turns the logged frame times into increasing pts from 0 (module documentation).
#[derive(Debug, Clone, Copy)]
struct FrameClock {
    /// Seconds per frame, for frames without a usable time.
    period: f64,
    /// The first frame's logged time (or 0), and the last pts handed out.
    first: Option<f64>,
    last: Option<f64>,
}

impl FrameClock {
    fn new(fps: f64) -> Self {
        Self {
            period: 1.0 / fps,
            first: None,
            last: None,
        }
    }

    /// The next frame's pts, given its logged time.
    fn next(&mut self, logged: Option<f64>) -> f64 {
        let first = *self.first.get_or_insert(logged.unwrap_or(0.0));
        let pts = match (logged.map(|t| t - first), self.last) {
            (Some(t), Some(last)) if t > last => t,
            (Some(t), None) => t,
            (_, Some(last)) => last + self.period,
            (None, None) => 0.0,
        };
        self.last = Some(pts);
        pts
    }
}

/// The size and rate of ffmpeg's output stream, as its log describes it.
type OutputHeader = (u32, u32, Option<f64>);

/// Kills an [`FfmpegSource`]'s ffmpeg from another thread ([`FfmpegSource::killer`]).
#[derive(Debug, Clone)]
pub struct FfmpegKiller(Arc<Mutex<Child>>);

impl FfmpegKiller {
    /// Kills the process (nothing if it is already gone, or being waited for at its end).
    pub fn kill(&self) {
        if let Ok(mut child) = self.0.try_lock() {
            let _ = child.kill();
        }
    }
}

/// How long a frame's logged time is waited for after its pixels arrived.
const LOG_WAIT: std::time::Duration = std::time::Duration::from_secs(5);

/// Reads ffmpeg's log: sends the time of each frame that `showinfo` reports (in order), and returns
/// the error lines (at most [`MAX_STDERR_BYTES`]) for messages.
fn read_log(
    err: impl Read,
    times: &Sender<Option<f64>>,
    header: Option<&Sender<OutputHeader>>,
) -> String {
    use std::io::BufRead;
    let mut errors = String::new();
    let mut time_base = None;
    let mut in_output = false;
    for line in std::io::BufReader::new(err).split(b'\n') {
        let Ok(line) = line else { break };
        let line = String::from_utf8_lossy(&line);
        if let Some(header) = header {
            in_output |= line.contains("Output #0");
            if let Some(h) = in_output.then(|| output_stream_line(&line)).flatten() {
                let _ = header.send(h);
                in_output = false;
            }
        }
        match showinfo_line(&line) {
            Some(Showinfo::TimeBase(tb)) => time_base = tb,
            Some(Showinfo::Frame(pts)) => {
                let time = pts
                    .zip(time_base)
                    .map(|(p, (num, den))| p as f64 * num / den);
                // The receiver is gone once the source is dropped; the log is still drained.
                let _ = times.send(time);
            }
            None => {
                if let Some(message) = error_line(&line)
                    && errors.len() < MAX_STDERR_BYTES
                {
                    errors.push_str(message);
                    errors.push('\n');
                    errors.truncate(MAX_STDERR_BYTES);
                }
            }
        }
    }
    errors.trim().to_owned()
}

/// The size and rate of `Stream #0:0: Video: rawvideo (...), rgb24(...), 320x240 [...], ..., 30 fps`,
/// the output stream's line of ffmpeg's log; `None` for any other line.
fn output_stream_line(line: &str) -> Option<OutputHeader> {
    let rest = &line[line.find("Stream #0:0")?..];
    rest.find("Video:")?;
    let tokens: Vec<&str> = rest.split([' ', ',']).filter(|t| !t.is_empty()).collect();
    let (width, height) = tokens.iter().find_map(|t| {
        let (w, h) = t.split_once('x')?;
        let (w, h): (u32, u32) = (w.parse().ok()?, h.parse().ok()?);
        (w > 0 && h > 0).then_some((w, h))
    })?;
    let fps = tokens
        .windows(2)
        .find(|w| w[1] == "fps")
        .and_then(|w| parse_rate(w[0]));
    Some((width, height, fps))
}

/// What a line of the `showinfo` filter says.
#[derive(Debug, PartialEq)]
enum Showinfo {
    /// `config in time_base: NUM/DEN`: the unit of the frames' pts (`None` if unusable).
    TimeBase(Option<(f64, f64)>),
    /// `n: 12 pts: 15 ...`: a frame and its pts in time-base units (`None` for `NOPTS`).
    Frame(Option<i64>),
}

/// Parses a `showinfo` line (the integer pts, not the rounded `pts_time`, which keeps only six
/// digits: 10 s steps after a month); `None` for any other line.
fn showinfo_line(line: &str) -> Option<Showinfo> {
    if !line.contains("Parsed_showinfo") {
        return None;
    }
    if let Some(i) = line.find("config in time_base:") {
        let rest = line[i + "config in time_base:".len()..].trim_start();
        let rate = rest.split([',', ' ']).next().unwrap_or("");
        let tb = rate.split_once('/').and_then(|(n, d)| {
            let (n, d): (f64, f64) = (n.parse().ok()?, d.parse().ok()?);
            (n > 0.0 && d > 0.0).then_some((n, d))
        });
        return Some(Showinfo::TimeBase(tb));
    }
    let frame = line.find("] n:").or_else(|| line.find(" n:"))?;
    let rest = &line[frame..];
    let pts = rest[rest.find(" pts:")? + " pts:".len()..].trim_start();
    let value = pts.split_whitespace().next().unwrap_or("");
    Some(Showinfo::Frame(value.parse::<i64>().ok()))
}

/// The message of an error line of a `-loglevel level+...` log (`[error] ...`, `[fatal] ...`,
/// `[panic] ...`, possibly after a `[component @ 0x..]` prefix).
fn error_line(line: &str) -> Option<&str> {
    ["[error] ", "[fatal] ", "[panic] "]
        .iter()
        .find_map(|tag| line.find(tag).map(|i| line[i + tag.len()..].trim_end()))
}

impl FrameSource for FfmpegSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn next_frame(&mut self) -> Result<Option<SourceFrame>, DecodeError> {
        if self.done {
            return Ok(None);
        }
        let mut image = RgbFrame::new(self.info.width, self.info.height);
        let buf = image.as_raw_mut();
        let mut got = 0;
        while got < buf.len() {
            match self.stdout.read(&mut buf[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    self.done = true;
                    return Err(DecodeError::io(&self.info.path, e));
                }
            }
        }
        if got < buf.len() {
            self.done = true;
            let total = buf.len();
            self.finish()?;
            if got > 0 {
                return Err(DecodeError::truncated(
                    &self.info.path,
                    format!(
                        "ffmpeg output ends inside frame {} ({got} of {total} bytes)",
                        self.index
                    ),
                ));
            }
            return Ok(None);
        }
        let index = self.index;
        self.index += 1;
        let pts_seconds = self.next_pts();
        Ok(Some(SourceFrame {
            meta: FrameMeta { index, pts_seconds },
            image,
        }))
    }
}

impl Drop for FfmpegSource {
    fn drop(&mut self) {
        // Ends a live stream or an unfinished file; errors mean the child is already gone.
        if let Ok(mut child) = self.child.lock() {
            let _ = child.kill();
            let _ = child.wait();
        }
        if let Some(h) = self.stderr.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn showinfo_lines_give_time_bases_and_frame_pts() {
        let frame = "[Parsed_showinfo_0 @ 0x55] [info] n: 279 pts:    282 pts_time:4.69998 pos:   487554 fmt:yuv420p";
        assert_eq!(showinfo_line(frame), Some(Showinfo::Frame(Some(282))));
        let none =
            "[Parsed_showinfo_0 @ 0x55] [info] n:   3 pts:NOPTS pts_time:NOPTS pos: 1 fmt:yuv420p";
        assert_eq!(showinfo_line(none), Some(Showinfo::Frame(None)));
        let config = "[Parsed_showinfo_0 @ 0x55] [info] config in time_base: 3579125/214748359, frame_rate: 214748359/3579125";
        assert_eq!(
            showinfo_line(config),
            Some(Showinfo::TimeBase(Some((3579125.0, 214748359.0))))
        );
        let out = "[Parsed_showinfo_0 @ 0x55] [info] config out time_base: 0/0, frame_rate: 0/0";
        assert_eq!(showinfo_line(out), None);
        let colour = "[Parsed_showinfo_0 @ 0x55] [info] color_range:unknown color_space:unknown";
        assert_eq!(showinfo_line(colour), None);
        assert_eq!(showinfo_line("[info] Stream mapping:"), None);
    }

    #[test]
    fn the_log_becomes_frame_times_in_seconds_and_error_messages() {
        let log = "[Parsed_showinfo_0 @ 0x5] [info] config in time_base: 1/90000, frame_rate: 25/1\n\
                   [Parsed_showinfo_0 @ 0x5] [info] n:   0 pts:  90000 pts_time:1 pos: 1\n\
                   [h264 @ 0x6] [error] concealing 12 errors\n\
                   [Parsed_showinfo_0 @ 0x5] [info] n:   1 pts:NOPTS pts_time:NOPTS pos: 2\n\
                   [Parsed_showinfo_0 @ 0x5] [info] n:   2 pts:  97200 pts_time:1.08 pos: 3\n";
        let (tx, rx) = channel();
        let errors = read_log(log.as_bytes(), &tx, None);
        drop(tx);
        let times: Vec<Option<f64>> = rx.iter().collect();
        assert_eq!(times, vec![Some(1.0), None, Some(1.08)]);
        assert_eq!(errors, "concealing 12 errors");
    }

    #[test]
    fn the_output_stream_line_gives_size_and_rate() {
        let line = "[info]   Stream #0:0: Video: rawvideo (RGB[24] / 0x18424752), rgb24(pc, gbr/unknown/unknown, progressive), 320x240 [SAR 1:1 DAR 4:3], q=2-31, 55296 kb/s, 30 fps, 30 tbn";
        assert_eq!(output_stream_line(line), Some((320, 240, Some(30.0))));
        let no_rate =
            "[info]   Stream #0:0: Video: rawvideo (RGB[24] / 0x18424752), rgb24, 640x480, q=2-31";
        assert_eq!(output_stream_line(no_rate), Some((640, 480, None)));
        assert_eq!(
            output_stream_line("[info]   Stream #0:0 -> #0:0 (mjpeg -> rawvideo)"),
            None
        );
        let (tx, _rx) = channel();
        let (htx, hrx) = channel();
        let log = format!(
            "[info]   Stream #0:0: Video: mjpeg, 99x99\n[info] Output #0, rawvideo, to 'pipe:':\n{line}\n"
        );
        read_log(log.as_bytes(), &tx, Some(&htx));
        drop(htx);
        assert_eq!(hrx.iter().collect::<Vec<_>>(), vec![(320, 240, Some(30.0))]);
    }

    #[test]
    fn only_error_lines_are_kept_for_messages() {
        assert_eq!(
            error_line("[mpeg4 @ 0x1] [error] ac-tex damaged at 3 4"),
            Some("ac-tex damaged at 3 4")
        );
        assert_eq!(error_line("[fatal] no such file"), Some("no such file"));
        assert_eq!(error_line("[warning] -vsync is deprecated"), None);
        assert_eq!(error_line("[info] Output #0, rawvideo"), None);
    }

    #[test]
    fn frame_times_start_at_zero_and_always_increase() {
        let mut clock = FrameClock::new(10.0);
        let logged = [
            Some(5.0),
            Some(5.1),
            None,
            Some(5.3),
            Some(5.25),
            Some(5.0),
            Some(9.0),
        ];
        let pts: Vec<f64> = logged.iter().map(|&t| clock.next(t)).collect();
        let want = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 4.0];
        for (i, (p, w)) in pts.iter().zip(want).enumerate() {
            assert!((p - w).abs() < 1e-9, "frame {i}: {p} not {w} ({pts:?})");
        }
        let mut none = FrameClock::new(25.0);
        let pts: Vec<f64> = (0..3).map(|_| none.next(None)).collect();
        assert_eq!(pts, vec![0.0, 0.04, 0.08]);
    }

    #[test]
    fn rates_parse() {
        assert_eq!(parse_rate("30/1"), Some(30.0));
        assert!((parse_rate("30000/1001").unwrap_or(0.0) - 29.97).abs() < 0.01);
        assert_eq!(parse_rate("0/0"), None);
        assert_eq!(parse_rate("25"), Some(25.0));
    }

    #[test]
    fn missing_program_is_reported_with_a_hint() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("clip.avi");
        std::fs::write(&input, b"not really").unwrap();
        let programs = FfmpegPrograms {
            ffmpeg: "/nonexistent/ffmpeg".into(),
            ffprobe: "ffprobe".into(),
        };
        let input = input.to_string_lossy().into_owned();
        match FfmpegSource::open_with(&input, &programs) {
            Err(e @ DecodeError::FfmpegMissing { .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains(&input) && msg.contains("apt-get install ffmpeg"),
                    "{msg}"
                );
            }
            other => panic!("expected FfmpegMissing, got {other:?}"),
        }
    }
}
