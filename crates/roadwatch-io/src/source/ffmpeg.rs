//! Any other input through the `ffmpeg` program: AVI, MKV, WebM, HEVC/AV1 MP4, RTSP/HTTP streams,
//! V4L2 cameras (`/dev/video*`).
//!
//! `ffprobe` gives the size and rate of the first video stream; `ffmpeg` decodes it to raw `rgb24`
//! over a pipe (`-vsync passthrough`, so frames are neither duplicated nor dropped). Timestamps: for
//! files, `ffprobe` lists the packet presentation times once at open (demuxing only, no decoding);
//! sorted, they are the frames' times in presentation order, shifted so the first frame is at 0. For
//! live inputs (URLs, devices) and where the listing runs short, pts = index / fps (30 fps when the
//! stream has no rate). The program names can be overridden with the environment variables
//! [`ENV_FFMPEG`] and [`ENV_FFPROBE`].

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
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
    child: Child,
    stdout: ChildStdout,
    stderr: Option<JoinHandle<String>>,
    /// Packet presentation times in seconds, sorted, from the first (files only).
    pts: Vec<f64>,
    fps: f64,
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
        let live = is_stream_input(input) && !input.starts_with("file://");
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
        let mut pts = Vec::new();
        if !live {
            let list = run_ffprobe(
                &ffprobe,
                input,
                &["-show_entries", "packet=pts_time", "-of", "csv=p=0"],
            )?;
            pts = list
                .lines()
                .filter_map(|l| l.trim().trim_end_matches(',').parse::<f64>().ok())
                .collect();
            pts.sort_by(f64::total_cmp);
        }
        let mut child = Command::new(&ffmpeg)
            .args(["-nostdin", "-v", "error", "-i", input])
            .args([
                "-map",
                "0:v:0",
                "-vsync",
                "passthrough",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
                "-",
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                if e.kind() == std::io::ErrorKind::NotFound {
                    missing(&programs.ffmpeg)
                } else {
                    DecodeError::Ffmpeg {
                        path: input.into(),
                        program: "ffmpeg".into(),
                        why: e.to_string(),
                    }
                }
            })?;
        let (Some(stdout), Some(mut err)) = (child.stdout.take(), child.stderr.take()) else {
            let _ = child.kill();
            let _ = child.wait();
            return Err(DecodeError::Ffmpeg {
                path: input.into(),
                program: "ffmpeg".into(),
                why: "no pipes".into(),
            });
        };
        let stderr = std::thread::spawn(move || {
            let mut all = Vec::new();
            let mut chunk = [0u8; 4096];
            while let Ok(n) = err.read(&mut chunk) {
                if n == 0 {
                    break;
                }
                if all.len() < MAX_STDERR_BYTES {
                    all.extend_from_slice(&chunk[..n.min(MAX_STDERR_BYTES - all.len())]);
                }
            }
            String::from_utf8_lossy(&all).trim().to_owned()
        });
        Ok(Self {
            info: SourceInfo {
                path: input.into(),
                kind: SourceKind::Ffmpeg,
                width,
                height,
                fps,
                frame_count,
            },
            child,
            stdout,
            stderr: Some(stderr),
            pts,
            fps: fps.unwrap_or(DEFAULT_IMAGE_FPS),
            index: 0,
            done: false,
        })
    }

    /// Waits for ffmpeg at the end of its output; an error if it failed.
    fn finish(&mut self) -> Result<(), DecodeError> {
        let status = self
            .child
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
        let pts_seconds = match (self.pts.get(index as usize), self.pts.first()) {
            (Some(p), Some(first)) => p - first,
            _ => index as f64 / self.fps,
        };
        Ok(Some(SourceFrame {
            meta: FrameMeta { index, pts_seconds },
            image,
        }))
    }
}

impl Drop for FfmpegSource {
    fn drop(&mut self) {
        // Ends a live stream or an unfinished file; errors mean the child is already gone.
        let _ = self.child.kill();
        let _ = self.child.wait();
        if let Some(h) = self.stderr.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
