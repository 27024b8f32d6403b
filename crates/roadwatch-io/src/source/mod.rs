//! Frame sources: a folder of images, an MP4 with H.264 (decoded natively), a YUV4MPEG2 file, and
//! anything else through the `ffmpeg` program.
//!
//! Every source implements [`FrameSource`]: [`FrameSource::next_frame`] gives one [`SourceFrame`] per
//! call and `Ok(None)` at the end of the stream. [`open_source`] picks the source from the input:
//!
//! | input | source |
//! |---|---|
//! | a directory | [`ImageSequence`] (also the CDnet layout `DIR/input/in000001.jpg`) |
//! | a file starting with `YUV4MPEG2`, else `*.y4m` | [`Y4mSource`] |
//! | an ISO media file (`ftyp`, `moov`, `mdat`, ... box first), else `*.mp4`, `*.m4v`, `*.mov`, with an H.264 (`avc1`) track | `Mp4Source` (feature `h264`; without it, an error saying so) |
//! | anything else (PNG, JPEG, AVI, Matroska, ...), URLs (`rtsp://`, `http://`, ...), `/dev/video*` | [`FfmpegSource`] |
//!
//! The first bytes of a file decide its container where they are recognised, the extension
//! otherwise; when the two disagree, an error says what the file really is.
//!
//! Errors are [`DecodeError`]s that name the file or URL. A [`DecodeError::CorruptFrame`] is
//! recoverable ([`DecodeError::is_recoverable`]): the frame is lost, and the next call continues with
//! the next frame. After any other error the source is finished and further calls return `Ok(None)`.

mod ffmpeg;
#[cfg(feature = "h264")]
mod h264_decoder;
#[cfg(feature = "h264")]
mod i420_rgb;
mod images;
mod live;
#[cfg(feature = "h264")]
mod mp4;
#[cfg(feature = "h264")]
mod mp4_tables;
#[cfg(feature = "h264")]
mod nal;
mod y4m;
mod yuv;

use std::path::Path;

use roadwatch::config::ConfigError;
use roadwatch::{FrameMeta, RgbFrame};
use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use self::ffmpeg::{ENV_FFMPEG, ENV_FFPROBE, FfmpegKiller, FfmpegPrograms, FfmpegSource};
pub use self::images::{ImageSequence, natural_cmp};
pub use self::live::{
    LiveConfig, LiveEvent, LiveMonitor, LiveNotify, LiveSource, LiveTimestamps, RtspTransport,
    StreamGap,
};
#[cfg(feature = "h264")]
pub use self::mp4::Mp4Source;
#[cfg(feature = "h264")]
#[doc(hidden)]
pub use self::nal::fuzz_nal;
pub use self::y4m::Y4mSource;

/// One decoded frame and where it sits in its stream.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceFrame {
    /// Index (0-based, presentation order) and presentation time in seconds from the stream's start.
    pub meta: FrameMeta,
    /// The decoded pixels.
    pub image: RgbFrame,
}

/// Which kind of source produces the frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceKind {
    /// A folder of JPEG/PNG/BMP images.
    ImageSequence,
    /// An MP4/MOV file with an H.264 track, decoded natively (openh264).
    Mp4H264,
    /// A YUV4MPEG2 file.
    Y4m,
    /// Any input read through the `ffmpeg` program.
    Ffmpeg,
}

/// What is known about a source when it is opened.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceInfo {
    /// The file, folder or URL as given.
    pub path: String,
    /// Which source reads it.
    pub kind: SourceKind,
    /// Frame width in pixels.
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// Nominal frame rate in frames per second, when known.
    pub fps: Option<f64>,
    /// Number of frames, when known in advance.
    pub frame_count: Option<u64>,
}

/// A source of frames, read one at a time. Sources are `Send` so that decoding can run on its own
/// thread.
pub trait FrameSource: Send {
    /// What was learned when the source was opened.
    fn info(&self) -> &SourceInfo;

    /// The next frame in presentation order, or `Ok(None)` at the end of the stream.
    ///
    /// After an error for which [`DecodeError::is_recoverable`] is true, the next call continues with
    /// the next frame; after any other error the source is finished and returns `Ok(None)`.
    fn next_frame(&mut self) -> Result<Option<SourceFrame>, DecodeError>;

    /// Frames given so far that the decoder repaired by error concealment (damaged data replaced
    /// from neighbouring pictures): decoded, but not exactly the recorded pictures. 0 for sources
    /// that do not conceal.
    fn concealed_frames(&self) -> u64 {
        0
    }
}

impl<S: FrameSource + ?Sized> FrameSource for Box<S> {
    fn info(&self) -> &SourceInfo {
        (**self).info()
    }

    fn next_frame(&mut self) -> Result<Option<SourceFrame>, DecodeError> {
        (**self).next_frame()
    }

    fn concealed_frames(&self) -> u64 {
        (**self).concealed_frames()
    }
}

/// Decoding failed. Every variant names the file or URL (`path`).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The input does not exist.
    #[error("{path}: no such file or directory")]
    NotFound {
        /// The input as given.
        path: String,
    },
    /// Reading failed at the operating-system level.
    #[error("{path}: cannot read: {source}")]
    Unreadable {
        /// The input as given.
        path: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The input is valid but uses something this source cannot decode, or is not what it claims.
    #[error("{path}: unsupported input: {why}")]
    Unsupported {
        /// The input as given.
        path: String,
        /// What is not supported.
        why: String,
    },
    /// The input ends in the middle of a frame or of its structure.
    #[error("{path}: truncated: {why}")]
    Truncated {
        /// The input as given.
        path: String,
        /// Where it ends.
        why: String,
    },
    /// One frame could not be decoded; the next call continues with the next frame.
    #[error("{path}: frame {index} is corrupt: {why}")]
    CorruptFrame {
        /// The input as given.
        path: String,
        /// The lost frame's 0-based index.
        index: u64,
        /// What went wrong.
        why: String,
    },
    /// A frame's size differs from the stream's first frame.
    #[error("{path}: frame {index} is {}x{} but the stream is {}x{}", to.0, to.1, from.0, from.1)]
    SizeChanged {
        /// The input as given.
        path: String,
        /// The 0-based index of the first frame with the new size.
        index: u64,
        /// The stream's size `(width, height)`.
        from: (u32, u32),
        /// The new size `(width, height)`.
        to: (u32, u32),
    },
    /// The input holds no frame at all.
    #[error("{path}: no frames found")]
    NoFrames {
        /// The input as given.
        path: String,
    },
    /// The input needs the `ffmpeg` program, which is not installed.
    #[error("{path}: decoding this input needs `{program}`, which was not found; {hint}")]
    FfmpegMissing {
        /// The input as given.
        path: String,
        /// The program that was looked for.
        program: String,
        /// How to install it.
        hint: String,
    },
    /// The `ffmpeg` or `ffprobe` program failed.
    #[error("{path}: {program} failed: {why}")]
    Ffmpeg {
        /// The input as given.
        path: String,
        /// The program that failed.
        program: String,
        /// Its exit status and error output.
        why: String,
    },
}

impl DecodeError {
    /// True when only one frame is lost and the source can go on ([`DecodeError::CorruptFrame`]).
    pub fn is_recoverable(&self) -> bool {
        matches!(self, DecodeError::CorruptFrame { .. })
    }

    /// The file or URL the error is about.
    pub fn path(&self) -> &str {
        match self {
            DecodeError::NotFound { path }
            | DecodeError::Unreadable { path, .. }
            | DecodeError::Unsupported { path, .. }
            | DecodeError::Truncated { path, .. }
            | DecodeError::CorruptFrame { path, .. }
            | DecodeError::SizeChanged { path, .. }
            | DecodeError::NoFrames { path }
            | DecodeError::FfmpegMissing { path, .. }
            | DecodeError::Ffmpeg { path, .. } => path,
        }
    }

    /// An I/O error on `path`, mapped to [`DecodeError::NotFound`] when the file does not exist.
    pub(crate) fn io(path: &str, source: std::io::Error) -> Self {
        if source.kind() == std::io::ErrorKind::NotFound {
            DecodeError::NotFound {
                path: path.to_owned(),
            }
        } else {
            DecodeError::Unreadable {
                path: path.to_owned(),
                source,
            }
        }
    }

    pub(crate) fn unsupported(path: &str, why: impl Into<String>) -> Self {
        DecodeError::Unsupported {
            path: path.to_owned(),
            why: why.into(),
        }
    }

    pub(crate) fn truncated(path: &str, why: impl Into<String>) -> Self {
        DecodeError::Truncated {
            path: path.to_owned(),
            why: why.into(),
        }
    }
}

/// Default frame rate of an image folder in frames per second (roadwatch choice: CDnet sequences and
/// most traffic cameras run at 30 fps; image files carry no timing).
pub const DEFAULT_IMAGE_FPS: f64 = 30.0;

/// Why an MP4 input is refused by a build without the `h264` feature.
#[cfg(not(feature = "h264"))]
pub const NO_H264_SUPPORT: &str =
    "this roadwatch was built without H.264 support; rebuild with --features h264";

/// Options for [`open_source_with`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SourceOptions {
    /// Frame rate of an image folder in frames per second; pts = index / fps. Ignored by the other
    /// sources, which take timing from the stream.
    pub image_fps: f64,
}

impl Default for SourceOptions {
    fn default() -> Self {
        Self {
            image_fps: DEFAULT_IMAGE_FPS,
        }
    }
}

impl SourceOptions {
    /// Checks that the frame rate is positive and finite (at most 10,000 fps).
    pub fn validate(&self) -> Result<(), ConfigError> {
        roadwatch::config::check_range("source.image_fps", self.image_fps, 1e-6, 10_000.0)
    }
}

/// Opens `input` with default [`SourceOptions`]; see the [module documentation](self) for the choice.
pub fn open_source(input: &str) -> Result<Box<dyn FrameSource>, DecodeError> {
    open_source_with(input, &SourceOptions::default())
}

/// True for inputs that are not local files: URLs (`scheme://...`) and capture devices (`/dev/...`).
pub fn is_stream_input(input: &str) -> bool {
    let is_url = input.split_once("://").is_some_and(|(scheme, _)| {
        !scheme.is_empty()
            && scheme
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '+' || c == '-' || c == '.')
    });
    is_url || input.starts_with("/dev/")
}

/// Opens `input`, choosing the source as in the [module documentation](self).
///
/// # Errors
/// [`DecodeError::NotFound`] naming `input` when a local input does not exist;
/// [`DecodeError::Unsupported`] if `options` are invalid; otherwise whatever the chosen source's
/// `open` returns.
pub fn open_source_with(
    input: &str,
    options: &SourceOptions,
) -> Result<Box<dyn FrameSource>, DecodeError> {
    options
        .validate()
        .map_err(|e| DecodeError::unsupported(input, e.to_string()))?;
    if is_stream_input(input) {
        return Ok(Box::new(FfmpegSource::open(input)?));
    }
    let path = Path::new(input);
    let meta = std::fs::metadata(path).map_err(|e| DecodeError::io(input, e))?;
    if meta.is_dir() {
        return Ok(Box::new(ImageSequence::open(
            input,
            Some(options.image_fps),
        )?));
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let named = match ext.as_str() {
        "y4m" => Some(Container::Y4m),
        "mp4" | "m4v" | "mov" => Some(Container::Mp4),
        _ => None,
    };
    // Only a regular file can be read twice: a named pipe or a device is opened by its name
    // alone (sniffing would eat the first bytes of the stream).
    let sniffed = if meta.is_file() {
        sniff_file(input)?
    } else {
        None
    };
    // The content decides where it is recognised; the name decides otherwise.
    let chosen = sniffed.or(named);
    let opened = match chosen {
        Some(Container::Y4m) => Y4mSource::open(input).map(|s| Box::new(s) as Box<dyn FrameSource>),
        Some(Container::Mp4) => open_mp4(input),
        Some(_) | None => FfmpegSource::open(input).map(|s| Box::new(s) as Box<dyn FrameSource>),
    };
    match (sniffed, named) {
        (Some(is), Some(says)) if is != says => opened.map_err(|e| mismatch(e, is, &ext)),
        _ => opened,
    }
}

/// What the first bytes of a file say it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Container {
    /// `YUV4MPEG2`.
    Y4m,
    /// ISO base media (MP4, MOV, 3GP): a known box type in bytes 4..8.
    Mp4,
    /// A PNG image.
    Png,
    /// A JPEG image.
    Jpeg,
    /// RIFF AVI.
    Avi,
    /// Matroska or WebM (EBML).
    Matroska,
}

impl Container {
    fn describe(self) -> &'static str {
        match self {
            Container::Y4m => "a YUV4MPEG2 (Y4M) video",
            Container::Mp4 => "an MP4/MOV video",
            Container::Png => "a PNG image",
            Container::Jpeg => "a JPEG image",
            Container::Avi => "an AVI video",
            Container::Matroska => "a Matroska/WebM video",
        }
    }
}

/// Recognises a container from the first bytes of a file; `None` when none matches.
fn sniff(head: &[u8]) -> Option<Container> {
    const BOXES: [&[u8; 4]; 11] = [
        b"ftyp", b"moov", b"mdat", b"free", b"skip", b"wide", b"pnot", b"uuid", b"styp", b"sidx",
        b"moof",
    ];
    if head.starts_with(b"YUV4MPEG2") {
        Some(Container::Y4m)
    } else if head
        .get(4..8)
        .is_some_and(|k| BOXES.iter().any(|b| &b[..] == k))
    {
        Some(Container::Mp4)
    } else if head.starts_with(b"\x89PNG\r\n\x1a\n") {
        Some(Container::Png)
    } else if head.starts_with(&[0xff, 0xd8, 0xff]) {
        Some(Container::Jpeg)
    } else if head.starts_with(b"RIFF") && head.get(8..12) == Some(b"AVI ") {
        Some(Container::Avi)
    } else if head.starts_with(&[0x1a, 0x45, 0xdf, 0xa3]) {
        Some(Container::Matroska)
    } else {
        None
    }
}

/// [`sniff`] on the first 16 bytes of the file at `input`.
fn sniff_file(input: &str) -> Result<Option<Container>, DecodeError> {
    use std::io::Read;
    let mut head = Vec::with_capacity(16);
    std::fs::File::open(input)
        .and_then(|f| f.take(16).read_to_end(&mut head))
        .map_err(|e| DecodeError::io(input, e))?;
    Ok(sniff(&head))
}

/// Says what a misnamed file really is in the error of the source its content chose.
fn mismatch(e: DecodeError, is: Container, ext: &str) -> DecodeError {
    let note = format!("the file is {} although it is named .{ext}", is.describe());
    match e {
        DecodeError::Unsupported { path, why } => DecodeError::Unsupported {
            path,
            why: format!("{note}; {why}"),
        },
        DecodeError::Truncated { path, why } => DecodeError::Truncated {
            path,
            why: format!("{note}; {why}"),
        },
        DecodeError::Ffmpeg { path, program, why } => DecodeError::Ffmpeg {
            path,
            program,
            why: format!("{note}; {why}"),
        },
        DecodeError::FfmpegMissing {
            path,
            program,
            hint,
        } => DecodeError::FfmpegMissing {
            path,
            program,
            hint: format!("{note}; {hint}"),
        },
        other => other,
    }
}

/// The native MP4 source, or ffmpeg for a file without an H.264 track.
#[cfg(feature = "h264")]
fn open_mp4(input: &str) -> Result<Box<dyn FrameSource>, DecodeError> {
    match Mp4Source::open(input) {
        Ok(s) => Ok(Box::new(s)),
        // No H.264 track (HEVC, AV1, MPEG-4 part 2...): let ffmpeg try.
        Err(DecodeError::Unsupported { why, .. }) if why == self::mp4::NO_H264_TRACK => {
            Ok(Box::new(FfmpegSource::open(input)?))
        }
        Err(e) => Err(e),
    }
}

/// Without the `h264` feature, MP4 inputs are refused.
#[cfg(not(feature = "h264"))]
fn open_mp4(input: &str) -> Result<Box<dyn FrameSource>, DecodeError> {
    Err(DecodeError::unsupported(input, NO_H264_SUPPORT))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_inputs_are_recognised() {
        assert!(is_stream_input("rtsp://cam.local/stream1"));
        assert!(is_stream_input("http://example.com/a.mp4"));
        assert!(is_stream_input("/dev/video0"));
        assert!(!is_stream_input("/data/highway.mp4"));
        assert!(!is_stream_input("frames/in000001.jpg"));
        assert!(!is_stream_input("weird:/name"));
    }

    #[test]
    fn missing_input_is_not_found_naming_it() {
        let err = open_source("/nonexistent/roadwatch/clip.mp4").err();
        match err {
            Some(DecodeError::NotFound { path }) => {
                assert_eq!(path, "/nonexistent/roadwatch/clip.mp4")
            }
            other => panic!("expected NotFound, got {other:?}"),
        }
    }

    #[test]
    fn only_corrupt_frames_are_recoverable() {
        let c = DecodeError::CorruptFrame {
            path: "a".into(),
            index: 3,
            why: "x".into(),
        };
        assert!(c.is_recoverable());
        assert!(c.to_string().contains('a') && c.to_string().contains('3'));
        assert!(!DecodeError::truncated("a", "x").is_recoverable());
        assert!(!DecodeError::NoFrames { path: "a".into() }.is_recoverable());
    }

    #[test]
    fn containers_are_sniffed_from_their_first_bytes() {
        assert_eq!(sniff(b"YUV4MPEG2 W2 H2\n"), Some(Container::Y4m));
        assert_eq!(sniff(b"\0\0\0\x20ftypisom"), Some(Container::Mp4));
        assert_eq!(sniff(b"\0\0\0\x10moov\0\0\0\0"), Some(Container::Mp4));
        assert_eq!(sniff(b"\x89PNG\r\n\x1a\n...."), Some(Container::Png));
        assert_eq!(sniff(&[0xff, 0xd8, 0xff, 0xe0]), Some(Container::Jpeg));
        assert_eq!(sniff(b"RIFF\0\0\0\0AVI LIST"), Some(Container::Avi));
        assert_eq!(
            sniff(&[0x1a, 0x45, 0xdf, 0xa3, 0x9f]),
            Some(Container::Matroska)
        );
        assert_eq!(sniff(b"RIFF\0\0\0\0WAVEfmt "), None);
        assert_eq!(sniff(b"hello"), None);
        assert_eq!(sniff(b""), None);
    }

    #[test]
    fn options_validate() {
        assert!(SourceOptions::default().validate().is_ok());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let o = SourceOptions { image_fps: bad };
            assert!(o.validate().is_err(), "{bad}");
        }
    }
}
