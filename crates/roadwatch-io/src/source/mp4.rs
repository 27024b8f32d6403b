//! MP4/MOV files with an H.264 (`avc1`) track, decoded natively: Mozilla's `mp4parse` parses the
//! header (`moov`, see [`super::mp4_tables`]), roadwatch builds the sample table and reads each
//! sample, converts its length-prefixed NAL units to Annex-B ([`super::nal`]; SPS/PPS from the
//! `avcC` box in front of the first sample the decoder accepts) and decodes it with openh264
//! (bundled, no system library, no external program).
//!
//! Damage is survived where a decoder can survive it: a sample with a bad NAL length keeps its
//! valid units; openh264 runs with error concealment ([`super::h264_decoder`]), so a damaged sample
//! still gives a picture (counted by [`FrameSource::concealed_frames`]) and the pictures after it are
//! kept; a sample the decoder refuses is reported as a corrupt frame and decoding goes on with the
//! next sample (the parameter sets are sent again in front of it).
//!
//! Frames come out of the decoder in presentation order (openh264 reorders B-frames and is flushed at
//! the end, so no frame is lost). Each frame gets the smallest presentation time (decode time + `ctts`
//! offset) among the samples fed to the decoder and not yet output; its index is that sample's rank in
//! presentation order, and `pts_seconds = (pts - first pts) / timescale` (the usual edit list that
//! hides the B-frame delay amounts to this shift). Fragmented MP4 (`moof`) is not read here.

use std::collections::{BTreeSet, VecDeque};
use std::fs::File;
use std::io::{Cursor, Read, Seek, SeekFrom};

use roadwatch::{FrameMeta, RgbFrame};

use super::h264_decoder::{Concealment, Decoded, H264Decoder};
use super::i420_rgb::Planes;
use super::mp4_tables::{self, HeaderError, Sample};
use super::nal;
use super::{DecodeError, FrameSource, SourceFrame, SourceInfo, SourceKind};

/// Largest `moov` box read into memory, in bytes (roadwatch choice: a one-hour 60 fps track needs a few
/// MB of sample tables; anything far larger is a corrupt header).
const MAX_MOOV_BYTES: u64 = 256 << 20;

/// Largest sample read, in bytes (roadwatch choice: an H.264 level 6.2 frame of 16384x16384 at a
/// very low compression stays below this; a larger size is a corrupt table).
const MAX_SAMPLE_BYTES: u32 = 64 << 20;

/// The `why` of the [`DecodeError::Unsupported`] for a file without an H.264 track, which
/// `open_source` hands to ffmpeg instead.
pub(crate) const NO_H264_TRACK: &str = "no H.264 (avc1) video track";

/// What the samples are read from: the file, or bytes in memory ([`Mp4Source::from_bytes`]).
trait SampleReader: Read + Seek + Send {}
impl<T: Read + Seek + Send> SampleReader for T {}

/// An H.264 track of an MP4/MOV file.
pub struct Mp4Source {
    info: SourceInfo,
    file: Box<dyn SampleReader>,
    file_len: u64,
    samples: Vec<Sample>,
    timescale: f64,
    first_pts: i64,
    length_size: usize,
    parameter_sets: Vec<u8>,
    /// Whether the decoder has accepted a sample since the parameter sets were last sent.
    parameter_sets_sent: bool,
    decoder: H264Decoder,
    /// Pictures the decoder reported concealing.
    concealed: u64,
    next_sample: usize,
    /// `(pts, rank)` of samples fed to the decoder whose picture has not come out yet.
    in_flight: BTreeSet<(i64, u64)>,
    ready: VecDeque<SourceFrame>,
    pending_error: Option<DecodeError>,
    done: bool,
    sample_buf: Vec<u8>,
    annexb: Vec<u8>,
}

impl std::fmt::Debug for Mp4Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mp4Source")
            .field("info", &self.info)
            .field("samples", &self.samples.len())
            .field("next_sample", &self.next_sample)
            .finish_non_exhaustive()
    }
}

/// A top-level box: type, start offset, total size (may extend past the end of a truncated file).
struct TopBox {
    kind: [u8; 4],
    start: u64,
    size: u64,
}

/// Lists the top-level boxes up to the end of the file (or the first box that runs past it).
fn top_level_boxes(
    file: &mut dyn SampleReader,
    file_len: u64,
    path: &str,
) -> Result<Vec<TopBox>, DecodeError> {
    let mut boxes = Vec::new();
    let mut pos = 0u64;
    // `checked_add`: a 64-bit box size can take `pos` to u64::MAX (found by the mp4 fuzz target).
    while pos.checked_add(8).is_some_and(|end| end <= file_len) {
        file.seek(SeekFrom::Start(pos))
            .map_err(|e| DecodeError::io(path, e))?;
        let mut h = [0u8; 16];
        let avail = (file_len - pos).min(16) as usize;
        file.read_exact(&mut h[..avail])
            .map_err(|e| DecodeError::io(path, e))?;
        let size32 = u32::from_be_bytes([h[0], h[1], h[2], h[3]]);
        let kind = [h[4], h[5], h[6], h[7]];
        let size = match size32 {
            0 => file_len - pos,
            1 if avail >= 16 => {
                u64::from_be_bytes([h[8], h[9], h[10], h[11], h[12], h[13], h[14], h[15]])
            }
            1 => {
                return Err(DecodeError::truncated(
                    path,
                    "file ends inside a box header",
                ));
            }
            s => u64::from(s),
        };
        if size < 8 {
            return Err(DecodeError::unsupported(
                path,
                format!("not an MP4 file: box at byte {pos} has size {size}"),
            ));
        }
        if boxes.is_empty() && !kind.iter().all(|c| c.is_ascii_graphic() || *c == b' ') {
            return Err(DecodeError::unsupported(
                path,
                "not an MP4/MOV file (no box structure)",
            ));
        }
        boxes.push(TopBox {
            kind,
            start: pos,
            size,
        });
        pos = pos.saturating_add(size);
    }
    Ok(boxes)
}

fn read_range(
    file: &mut dyn SampleReader,
    start: u64,
    len: u64,
    path: &str,
) -> Result<Vec<u8>, DecodeError> {
    file.seek(SeekFrom::Start(start))
        .map_err(|e| DecodeError::io(path, e))?;
    let mut buf = vec![0u8; len as usize];
    file.read_exact(&mut buf)
        .map_err(|e| DecodeError::io(path, e))?;
    Ok(buf)
}

impl Mp4Source {
    /// Opens the first H.264 track of the MP4/MOV file at `path`.
    ///
    /// # Errors
    /// [`DecodeError::NotFound`] / [`DecodeError::Unreadable`] for file errors,
    /// [`DecodeError::Truncated`] if the file ends before its `moov` box does,
    /// [`DecodeError::Unsupported`] if it is not an MP4, has no H.264 track, is fragmented, or its
    /// size is outside `1..=MAX_FRAME_SIDE_PX`.
    pub fn open(path: &str) -> Result<Self, DecodeError> {
        let file = File::open(path).map_err(|e| DecodeError::io(path, e))?;
        let file_len = file.metadata().map_err(|e| DecodeError::io(path, e))?.len();
        Self::from_reader(path, Box::new(file), file_len)
    }

    /// Reads an MP4 file held in memory; `name` stands for its path in messages. The same checks
    /// and errors as [`Mp4Source::open`] (the fuzz targets' entry point).
    ///
    /// # Errors
    /// As [`Mp4Source::open`].
    pub fn from_bytes(name: &str, data: Vec<u8>) -> Result<Self, DecodeError> {
        let len = data.len() as u64;
        Self::from_reader(name, Box::new(Cursor::new(data)), len)
    }

    fn from_reader(
        path: &str,
        mut file: Box<dyn SampleReader>,
        file_len: u64,
    ) -> Result<Self, DecodeError> {
        let boxes = top_level_boxes(&mut *file, file_len, path)?;
        let moov = boxes.iter().find(|b| &b.kind == b"moov");
        let Some(moov) = moov else {
            let cut = boxes
                .last()
                .is_some_and(|b| b.start.saturating_add(b.size) > file_len);
            return Err(if cut {
                DecodeError::truncated(
                    path,
                    format!(
                        "no moov box; the file ends inside the {} box at byte {file_len}",
                        String::from_utf8_lossy(&boxes[boxes.len() - 1].kind)
                    ),
                )
            } else {
                DecodeError::unsupported(path, "no moov box")
            });
        };
        if moov.start.saturating_add(moov.size) > file_len {
            return Err(DecodeError::truncated(
                path,
                format!(
                    "moov box needs {} bytes, file has {file_len}",
                    moov.start.saturating_add(moov.size)
                ),
            ));
        }
        if moov.size > MAX_MOOV_BYTES {
            return Err(DecodeError::unsupported(
                path,
                format!("moov box of {} bytes is too large", moov.size),
            ));
        }
        if boxes.iter().any(|b| &b.kind == b"moof") {
            return Err(DecodeError::unsupported(
                path,
                "fragmented MP4 (moof) is not read natively",
            ));
        }
        let header = read_range(&mut *file, moov.start, moov.size, path)?;
        mp4_tables::check_declared_counts(&header, 0)
            .map_err(|why| DecodeError::unsupported(path, format!("bad MP4 header: {why}")))?;
        let track = mp4_tables::parse_header(&header).map_err(|e| match e {
            HeaderError::NoH264 => DecodeError::unsupported(path, NO_H264_TRACK),
            HeaderError::Bad(why) => {
                DecodeError::unsupported(path, format!("bad MP4 header: {why}"))
            }
        })?;
        let (width, height) = (track.width, track.height);
        roadwatch::frame::check_size(width, height)
            .map_err(|e| DecodeError::unsupported(path, format!("H.264 track: {e}")))?;
        let timescale = track.timescale;
        let tables = &track.tables;
        let samples = mp4_tables::sample_table(tables, file_len)
            .map_err(|why| DecodeError::unsupported(path, why))?;
        if samples.is_empty() {
            return Err(DecodeError::NoFrames {
                path: path.to_owned(),
            });
        }
        let first_pts = samples.iter().map(|s| s.pts).min().unwrap_or(0);
        let fps = tables
            .deltas
            .iter()
            .max_by_key(|e| e.0)
            .filter(|e| e.1 > 0)
            .map(|e| timescale as f64 / f64::from(e.1));
        let decoder = H264Decoder::new(Concealment::SliceCopy).map_err(|why| {
            DecodeError::unsupported(path, format!("cannot start the H.264 decoder: {why}"))
        })?;
        Ok(Self {
            info: SourceInfo {
                path: path.to_owned(),
                kind: SourceKind::Mp4H264,
                width,
                height,
                fps,
                frame_count: Some(samples.len() as u64),
            },
            file,
            file_len,
            timescale: timescale as f64,
            first_pts,
            samples,
            length_size: track.avc.length_size,
            parameter_sets: track.avc.parameter_sets,
            parameter_sets_sent: false,
            decoder,
            concealed: 0,
            next_sample: 0,
            in_flight: BTreeSet::new(),
            ready: VecDeque::new(),
            pending_error: None,
            done: false,
            sample_buf: Vec::new(),
            annexb: Vec::new(),
        })
    }

    fn corrupt(&self, index: u64, why: impl Into<String>) -> DecodeError {
        DecodeError::CorruptFrame {
            path: self.info.path.clone(),
            index,
            why: why.into(),
        }
    }

    /// Turns a decoded picture into the next frame in presentation order.
    fn emit(
        info: &SourceInfo,
        in_flight: &mut BTreeSet<(i64, u64)>,
        first_pts: i64,
        timescale: f64,
        yuv: &Planes<'_>,
    ) -> Result<SourceFrame, DecodeError> {
        let (pts, index) = in_flight.pop_first().unwrap_or((first_pts, 0));
        let (w, h) = yuv.dimensions();
        let size = (w as u32, h as u32);
        if size != (info.width, info.height) {
            return Err(DecodeError::SizeChanged {
                path: info.path.clone(),
                index,
                from: (info.width, info.height),
                to: size,
            });
        }
        let mut image = RgbFrame::new(info.width, info.height);
        // openh264's own BT.601 limited-range conversion, bit for bit (SIMD for widths divisible
        // by 8): about 4x faster than the scalar `yuv_to_rgb`. The target holds exactly
        // `width * height * 3` bytes (the size was checked against the stream's above).
        yuv.write_rgb8(image.as_raw_mut());
        Ok(SourceFrame {
            meta: FrameMeta {
                index,
                pts_seconds: (pts - first_pts) as f64 / timescale,
            },
            image,
        })
    }

    /// Drains the decoder's delayed pictures into `ready`.
    fn flush(&mut self) -> Result<(), DecodeError> {
        // openh264 holds at most a few pictures for reordering; the bound keeps a decoder that
        // keeps answering from looping.
        for _ in 0..=self.samples.len() {
            let mut frames = Vec::new();
            let (info, in_flight) = (&self.info, &mut self.in_flight);
            let (first_pts, timescale) = (self.first_pts, self.timescale);
            let got = self.decoder.flush(&mut |p| {
                frames.push(Self::emit(info, in_flight, first_pts, timescale, p));
            });
            let got = got.map_err(|e| DecodeError::CorruptFrame {
                path: self.info.path.clone(),
                index: self.in_flight.first().map_or(0, |&(_, r)| r),
                why: format!("flushing the decoder: {e}"),
            })?;
            self.queue(got, frames)?;
            if got.pictures == 0 {
                break;
            }
        }
        Ok(())
    }

    /// Queues the frames of a decoder call and counts its concealment.
    fn queue(
        &mut self,
        got: Decoded,
        frames: Vec<Result<SourceFrame, DecodeError>>,
    ) -> Result<(), DecodeError> {
        if got.concealed {
            self.concealed += 1;
        }
        for f in frames {
            self.ready.push_back(f?);
        }
        Ok(())
    }

    /// Feeds the next sample; may queue a frame.
    fn feed(&mut self) -> Result<(), DecodeError> {
        let s = self.samples[self.next_sample];
        self.next_sample += 1;
        let end = s.offset.saturating_add(u64::from(s.size));
        if end > self.file_len || s.size > MAX_SAMPLE_BYTES {
            let why = if s.size > MAX_SAMPLE_BYTES {
                format!("sample {} claims {} bytes", self.next_sample, s.size)
            } else {
                format!(
                    "sample {} of {} needs bytes {}..{end} but the file has {} bytes",
                    self.next_sample,
                    self.samples.len(),
                    s.offset,
                    self.file_len
                )
            };
            self.stop_with(DecodeError::truncated(&self.info.path, why));
            return Ok(());
        }
        self.sample_buf.resize(s.size as usize, 0);
        let read = self
            .file
            .seek(SeekFrom::Start(s.offset))
            .and_then(|_| self.file.read_exact(&mut self.sample_buf));
        if let Err(e) = read {
            let err = if e.kind() == std::io::ErrorKind::UnexpectedEof {
                DecodeError::truncated(
                    &self.info.path,
                    format!("file ends inside sample {}", self.next_sample),
                )
            } else {
                DecodeError::io(&self.info.path, e)
            };
            self.stop_with(err);
            return Ok(());
        }
        let prefix: &[u8] = if self.parameter_sets_sent {
            &[]
        } else {
            &self.parameter_sets
        };
        let converted = nal::length_prefixed_to_annexb(
            &self.sample_buf,
            self.length_size,
            prefix,
            &mut self.annexb,
        );
        if converted.units == 0 {
            let why = converted
                .damage
                .unwrap_or_else(|| "the sample holds no NAL unit".into());
            return Err(self.corrupt(s.rank, why));
        }
        self.in_flight.insert((s.pts, s.rank));
        let mut frames = Vec::new();
        let (info, in_flight) = (&self.info, &mut self.in_flight);
        let (first_pts, timescale) = (self.first_pts, self.timescale);
        let decoded = self.decoder.decode(&self.annexb, &mut |p| {
            frames.push(Self::emit(info, in_flight, first_pts, timescale, p));
        });
        // Parameter sets go in front of every sample until the decoder accepts one.
        self.parameter_sets_sent = decoded.is_ok();
        match decoded {
            Ok(got) => self.queue(got, frames),
            Err(e) => {
                self.in_flight.remove(&(s.pts, s.rank));
                let mut why = format!("the H.264 decoder refused it ({e})");
                if let Some(damage) = converted.damage {
                    why.push_str(&format!("; {damage}"));
                }
                Err(self.corrupt(s.rank, why))
            }
        }
    }

    /// Ends the stream: flushes what was decoded, then reports `err`.
    fn stop_with(&mut self, err: DecodeError) {
        if let Err(e) = self.flush() {
            self.pending_error = Some(e);
        } else {
            self.pending_error = Some(err);
        }
        self.next_sample = self.samples.len();
        self.done = true;
    }
}

impl FrameSource for Mp4Source {
    fn info(&self) -> &SourceInfo {
        &self.info
    }

    fn concealed_frames(&self) -> u64 {
        self.concealed
    }

    fn next_frame(&mut self) -> Result<Option<SourceFrame>, DecodeError> {
        loop {
            if let Some(f) = self.ready.pop_front() {
                return Ok(Some(f));
            }
            if let Some(e) = self.pending_error.take() {
                return Err(e);
            }
            if self.done {
                return Ok(None);
            }
            if self.next_sample >= self.samples.len() {
                self.done = true;
                self.flush()?;
                continue;
            }
            match self.feed() {
                Ok(()) => {}
                Err(e) if e.is_recoverable() => return Err(e),
                Err(e) => {
                    self.done = true;
                    return Err(e);
                }
            }
        }
    }
}
