//! YUV4MPEG2 (`.y4m`) files: 8-bit `C420jpeg`, `C420paldv`, `C420mpeg2`, `C420`, `C422`, `C444` and
//! `Cmono`, converted to RGB with BT.601 (limited range unless the header says `XCOLORRANGE=FULL`).
//! The frame rate comes from the `F` parameter; pts = index / fps (30 fps when `F` is absent, the
//! same default as image folders).

use std::fs::File;
use std::io::{BufRead, BufReader, Cursor, Read};

use roadwatch::{FrameMeta, RgbFrame};

use super::yuv::{ChromaLayout, YuvPlanes, YuvRange, yuv_to_rgb};
use super::{DEFAULT_IMAGE_FPS, DecodeError, FrameSource, SourceFrame, SourceInfo, SourceKind};

/// Longest stream or frame header line accepted, in bytes.
const MAX_HEADER_BYTES: usize = 4096;

/// What the stream is read from: the file, or bytes in memory ([`Y4mSource::from_bytes`]).
trait Y4mReader: BufRead + Send {}
impl<T: BufRead + Send> Y4mReader for T {}

/// A YUV4MPEG2 file.
pub struct Y4mSource {
    info: SourceInfo,
    reader: Box<dyn Y4mReader>,
    layout: ChromaLayout,
    range: YuvRange,
    fps: f64,
    frame_bytes: usize,
    buf: Vec<u8>,
    line: Vec<u8>,
    index: u64,
    done: bool,
}

/// Reads one `\n`-terminated line of at most [`MAX_HEADER_BYTES`]; `Ok(None)` at a clean end of file.
fn read_line(
    r: &mut impl BufRead,
    line: &mut Vec<u8>,
    path: &str,
) -> Result<Option<()>, DecodeError> {
    line.clear();
    let n = r
        .by_ref()
        .take(MAX_HEADER_BYTES as u64)
        .read_until(b'\n', line)
        .map_err(|e| DecodeError::io(path, e))?;
    if n == 0 {
        return Ok(None);
    }
    if line.last() != Some(&b'\n') {
        return Err(if n >= MAX_HEADER_BYTES {
            DecodeError::unsupported(path, "header line longer than 4096 bytes")
        } else {
            DecodeError::truncated(path, "file ends inside a header line")
        });
    }
    line.pop();
    Ok(Some(()))
}

fn parse_ratio(s: &str) -> Option<f64> {
    let (n, d) = s.split_once(':')?;
    let (n, d): (f64, f64) = (n.parse().ok()?, d.parse().ok()?);
    (n > 0.0 && d > 0.0).then_some(n / d)
}

impl std::fmt::Debug for Y4mSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Y4mSource")
            .field("info", &self.info)
            .field("index", &self.index)
            .finish_non_exhaustive()
    }
}

impl Y4mSource {
    /// Opens the YUV4MPEG2 file at `path` and reads its stream header.
    ///
    /// # Errors
    /// [`DecodeError::NotFound`] / [`DecodeError::Unreadable`] for file errors,
    /// [`DecodeError::Unsupported`] for a missing `YUV4MPEG2` signature, a missing or out-of-range
    /// size, or a colour space other than the 8-bit ones listed in the module documentation.
    pub fn open(path: &str) -> Result<Self, DecodeError> {
        let file = File::open(path).map_err(|e| DecodeError::io(path, e))?;
        let file_len = file.metadata().map_err(|e| DecodeError::io(path, e))?.len();
        Self::from_reader(path, Box::new(BufReader::new(file)), file_len)
    }

    /// Reads a YUV4MPEG2 stream held in memory; `name` stands for its path in messages. The same
    /// checks and errors as [`Y4mSource::open`] (the fuzz targets' entry point).
    ///
    /// # Errors
    /// As [`Y4mSource::open`].
    pub fn from_bytes(name: &str, data: Vec<u8>) -> Result<Self, DecodeError> {
        let len = data.len() as u64;
        Self::from_reader(name, Box::new(Cursor::new(data)), len)
    }

    fn from_reader(
        path: &str,
        mut reader: Box<dyn Y4mReader>,
        file_len: u64,
    ) -> Result<Self, DecodeError> {
        let mut line = Vec::new();
        read_line(&mut reader, &mut line, path)?.ok_or_else(|| DecodeError::NoFrames {
            path: path.to_owned(),
        })?;
        let header_len = line.len() as u64 + 1;
        let text = String::from_utf8_lossy(&line).into_owned();
        let mut words = text.split(' ');
        if words.next() != Some("YUV4MPEG2") {
            return Err(DecodeError::unsupported(path, "no YUV4MPEG2 signature"));
        }
        let (mut width, mut height, mut fps) = (None, None, None);
        let mut layout = ChromaLayout::Yuv420;
        let mut range = YuvRange::Limited;
        for w in words.filter(|w| !w.is_empty()) {
            // The tag is the word's first character (not byte: the text may hold U+FFFD).
            let tag_len = w.chars().next().map_or(0, char::len_utf8);
            let (tag, val) = w.split_at(tag_len);
            match tag {
                "W" => width = val.parse::<u32>().ok(),
                "H" => height = val.parse::<u32>().ok(),
                "F" => fps = parse_ratio(val),
                "C" => {
                    layout = match val {
                        "420jpeg" | "420paldv" | "420mpeg2" | "420" => ChromaLayout::Yuv420,
                        "422" => ChromaLayout::Yuv422,
                        "444" => ChromaLayout::Yuv444,
                        "mono" => ChromaLayout::Mono,
                        other => {
                            return Err(DecodeError::unsupported(
                                path,
                                format!("Y4M colour space C{other} (8-bit 420/422/444/mono only)"),
                            ));
                        }
                    }
                }
                "X" if val.eq_ignore_ascii_case("COLORRANGE=FULL") => range = YuvRange::Full,
                _ => {}
            }
        }
        let (Some(width), Some(height)) = (width, height) else {
            return Err(DecodeError::unsupported(
                path,
                "Y4M header lacks a valid W or H",
            ));
        };
        roadwatch::frame::check_size(width, height)
            .map_err(|e| DecodeError::unsupported(path, format!("Y4M header: {e}")))?;
        let (cw, ch) = layout.chroma_size(width, height);
        let frame_bytes = width as usize * height as usize + 2 * cw * ch;
        // Exact when every frame header is a bare `FRAME` line.
        let per_frame = frame_bytes as u64 + 6;
        let body = file_len.saturating_sub(header_len);
        let frame_count = (body % per_frame == 0).then_some(body / per_frame);
        Ok(Self {
            info: SourceInfo {
                path: path.to_owned(),
                kind: SourceKind::Y4m,
                width,
                height,
                fps,
                frame_count,
            },
            reader,
            layout,
            range,
            fps: fps.unwrap_or(DEFAULT_IMAGE_FPS),
            frame_bytes,
            buf: Vec::new(),
            line,
            index: 0,
            done: false,
        })
    }

    fn read_frame(&mut self) -> Result<Option<SourceFrame>, DecodeError> {
        let path = &self.info.path;
        if read_line(&mut self.reader, &mut self.line, path)?.is_none() {
            return Ok(None);
        }
        if !self.line.starts_with(b"FRAME") {
            return Err(DecodeError::unsupported(
                path,
                format!("frame {}: expected a FRAME header", self.index),
            ));
        }
        // Read through `take` so that the buffer grows with the bytes actually there: a header that
        // declares a huge frame in a short file reserves no more than the file holds.
        self.buf.clear();
        let got = self
            .reader
            .by_ref()
            .take(self.frame_bytes as u64)
            .read_to_end(&mut self.buf)
            .map_err(|e| DecodeError::io(path, e))?;
        if got < self.frame_bytes {
            return Err(DecodeError::truncated(
                path,
                format!(
                    "frame {} has {got} of {} bytes",
                    self.index, self.frame_bytes
                ),
            ));
        }
        let (w, h) = (self.info.width, self.info.height);
        let luma = w as usize * h as usize;
        let (cw, ch) = self.layout.chroma_size(w, h);
        let (y, rest) = self.buf.split_at(luma);
        let (u, v) = rest.split_at(cw * ch);
        let planes = YuvPlanes {
            y,
            u,
            v,
            y_stride: w as usize,
            uv_stride: cw,
        };
        let mut image = RgbFrame::new(w, h);
        if !yuv_to_rgb(&planes, w, h, self.layout, self.range, image.as_raw_mut()) {
            return Err(DecodeError::unsupported(
                path,
                "internal plane size mismatch",
            ));
        }
        let index = self.index;
        self.index += 1;
        Ok(Some(SourceFrame {
            meta: FrameMeta {
                index,
                pts_seconds: index as f64 / self.fps,
            },
            image,
        }))
    }
}

impl FrameSource for Y4mSource {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn next_frame(&mut self) -> Result<Option<SourceFrame>, DecodeError> {
        if self.done {
            return Ok(None);
        }
        let r = self.read_frame();
        if !matches!(r, Ok(Some(_))) {
            self.done = true;
        }
        if matches!(r, Ok(None)) && self.index == 0 {
            return Err(DecodeError::NoFrames {
                path: self.info.path.clone(),
            });
        }
        r
    }
}
