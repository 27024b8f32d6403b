//! MP4/MOV files with an H.264 (`avc1`) track, decoded natively: the `mp4` crate parses the header
//! (`moov`), roadwatch builds the sample table and reads each sample, converts its length-prefixed
//! NAL units to Annex-B (SPS/PPS from the `avcC` box in front of the first sample) and decodes it with
//! openh264 (bundled, no system library, no external program).
//!
//! Frames come out of the decoder in presentation order (openh264 reorders B-frames and is flushed at
//! the end, so no frame is lost). Each frame gets the smallest presentation time (decode time + `ctts`
//! offset) among the samples fed to the decoder and not yet output; its index is that sample's rank in
//! presentation order, and `pts_seconds = (pts - first pts) / timescale` (the usual edit list that
//! hides the B-frame delay amounts to this shift). Fragmented MP4 (`moof`) is not read here.

use std::collections::{BTreeSet, VecDeque};
use std::fs::File;
use std::io::{Cursor, Read, Seek, SeekFrom};

use ::mp4::Mp4Reader;
use openh264::OpenH264API;
use openh264::decoder::{DecodedYUV, Decoder, DecoderConfig, Flush};
use openh264::formats::YUVSource;
use roadwatch::{FrameMeta, RgbFrame};

use super::{DecodeError, FrameSource, SourceFrame, SourceInfo, SourceKind};

/// Largest `moov` box read into memory, in bytes (roadwatch choice: a one-hour 60 fps track needs a few
/// MB of sample tables; anything far larger is a corrupt header).
const MAX_MOOV_BYTES: u64 = 256 << 20;

/// Largest sample read, in bytes (roadwatch choice: an H.264 level 6.2 frame of 16384x16384 at a
/// very low compression stays below this; a larger size is a corrupt table).
const MAX_SAMPLE_BYTES: u32 = 64 << 20;

const START_CODE: [u8; 4] = [0, 0, 0, 1];

/// The `why` of the [`DecodeError::Unsupported`] for a file without an H.264 track, which
/// `open_source` hands to ffmpeg instead.
pub(crate) const NO_H264_TRACK: &str = "no H.264 (avc1) video track";

/// One sample in decoding order.
#[derive(Debug, Clone, Copy)]
struct Sample {
    offset: u64,
    size: u32,
    /// Presentation time in track ticks (decode time + composition offset).
    pts: i64,
    /// Rank in presentation order: the frame's index.
    rank: u64,
}

/// An H.264 track of an MP4/MOV file.
pub struct Mp4Source {
    info: SourceInfo,
    file: File,
    file_len: u64,
    samples: Vec<Sample>,
    timescale: f64,
    first_pts: i64,
    length_size: usize,
    parameter_sets: Vec<u8>,
    decoder: Decoder,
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
fn top_level_boxes(file: &mut File, file_len: u64, path: &str) -> Result<Vec<TopBox>, DecodeError> {
    let mut boxes = Vec::new();
    let mut pos = 0u64;
    while pos + 8 <= file_len {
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

fn read_range(file: &mut File, start: u64, len: u64, path: &str) -> Result<Vec<u8>, DecodeError> {
    file.seek(SeekFrom::Start(start))
        .map_err(|e| DecodeError::io(path, e))?;
    let mut buf = vec![0u8; len as usize];
    file.read_exact(&mut buf)
        .map_err(|e| DecodeError::io(path, e))?;
    Ok(buf)
}

/// The sample tables of a track (`stsz`, `stco`/`co64`, `stsc`, `stts`, `ctts`), copied out of the
/// `mp4` crate's boxes.
#[derive(Debug, Default, Clone)]
struct SampleTables {
    /// `stsz`: a common size for every sample (0 when sizes are listed).
    uniform_size: u32,
    sample_count: u32,
    sizes: Vec<u32>,
    chunk_offsets: Vec<u64>,
    /// `stsc`: `(first_chunk (1-based), samples_per_chunk)`.
    chunks: Vec<(u32, u32)>,
    /// `stts`: `(sample_count, sample_delta)`.
    deltas: Vec<(u32, u32)>,
    /// `ctts`: `(sample_count, composition offset)`.
    offsets: Vec<(u32, i32)>,
}

/// Builds the sample table (decoding order) from the track's tables.
fn sample_table(t: &SampleTables, path: &str) -> Result<Vec<Sample>, DecodeError> {
    let bad =
        |why: &str| DecodeError::unsupported(path, format!("inconsistent sample tables: {why}"));
    let count = t.sample_count as usize;
    let size_of = |i: usize| -> Option<u32> {
        if t.uniform_size > 0 {
            Some(t.uniform_size)
        } else {
            t.sizes.get(i).copied()
        }
    };
    let mut samples = Vec::with_capacity(count.min(t.sizes.len().max(1)).min(1 << 24));
    'chunks: for (k, &(first, per_chunk)) in t.chunks.iter().enumerate() {
        let first = first as usize;
        let last = t
            .chunks
            .get(k + 1)
            .map_or(t.chunk_offsets.len(), |n| (n.0 as usize).saturating_sub(1));
        if first == 0 {
            return Err(bad("stsc chunk index 0"));
        }
        for chunk in first..=last {
            let Some(&base) = t.chunk_offsets.get(chunk - 1) else {
                break;
            };
            let mut offset = base;
            for _ in 0..per_chunk {
                if samples.len() == count {
                    break 'chunks;
                }
                let size = size_of(samples.len()).ok_or_else(|| bad("stsz too short"))?;
                samples.push(Sample {
                    offset,
                    size,
                    pts: 0,
                    rank: 0,
                });
                offset = offset.saturating_add(u64::from(size));
            }
        }
    }
    if samples.len() != count {
        return Err(bad(&format!(
            "stsz lists {count} samples, stsc/stco place {}",
            samples.len()
        )));
    }
    // Decode times from stts, composition offsets from ctts.
    let mut dts: i64 = 0;
    let mut i = 0;
    'stts: for &(n, delta) in &t.deltas {
        for _ in 0..n {
            if i == count {
                break 'stts;
            }
            samples[i].pts = dts;
            dts += i64::from(delta);
            i += 1;
        }
    }
    if i != count {
        return Err(bad(&format!("stts covers {i} of {count} samples")));
    }
    let mut i = 0;
    'ctts: for &(n, off) in &t.offsets {
        for _ in 0..n {
            if i == count {
                break 'ctts;
            }
            samples[i].pts += i64::from(off);
            i += 1;
        }
    }
    let mut order: Vec<usize> = (0..count).collect();
    order.sort_by_key(|&i| (samples[i].pts, i));
    for (rank, &i) in order.iter().enumerate() {
        samples[i].rank = rank as u64;
    }
    Ok(samples)
}

/// Converts a sample's length-prefixed NAL units (`length_size` bytes, big-endian) to Annex-B in
/// `out`, after `prefix` (the SPS/PPS in Annex-B for the first sample).
fn length_prefixed_to_annexb(
    buf: &[u8],
    length_size: usize,
    prefix: &[u8],
    out: &mut Vec<u8>,
) -> Result<(), String> {
    out.clear();
    out.extend_from_slice(prefix);
    let mut pos = 0;
    while pos < buf.len() {
        let Some(len_bytes) = buf.get(pos..pos + length_size) else {
            return Err(format!(
                "NAL length prefix cut at byte {pos} of {}",
                buf.len()
            ));
        };
        let len = len_bytes
            .iter()
            .fold(0usize, |acc, &b| (acc << 8) | usize::from(b));
        pos += length_size;
        let Some(nal) = buf.get(pos..pos + len) else {
            return Err(format!(
                "NAL unit of {len} bytes at byte {pos} overruns the {}-byte sample",
                buf.len()
            ));
        };
        out.extend_from_slice(&START_CODE);
        out.extend_from_slice(nal);
        pos += len;
    }
    Ok(())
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
        let mut file = File::open(path).map_err(|e| DecodeError::io(path, e))?;
        let file_len = file.metadata().map_err(|e| DecodeError::io(path, e))?.len();
        let boxes = top_level_boxes(&mut file, file_len, path)?;
        let moov = boxes.iter().find(|b| &b.kind == b"moov");
        let Some(moov) = moov else {
            let cut = boxes.last().is_some_and(|b| b.start + b.size > file_len);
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
        if moov.start + moov.size > file_len {
            return Err(DecodeError::truncated(
                path,
                format!(
                    "moov box needs {} bytes, file has {file_len}",
                    moov.start + moov.size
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
        let mut header = match boxes
            .iter()
            .find(|b| &b.kind == b"ftyp" && b.size <= 4096 && b.start + b.size <= file_len)
        {
            Some(f) => read_range(&mut file, f.start, f.size, path)?,
            // QuickTime files may lack ftyp; the mp4 crate wants one.
            None => [&16u32.to_be_bytes()[..], b"ftypqt  ", &[0, 0, 0, 0]].concat(),
        };
        header.extend(read_range(&mut file, moov.start, moov.size, path)?);
        let header_len = header.len() as u64;
        let reader = Mp4Reader::read_header(Cursor::new(header), header_len)
            .map_err(|e| DecodeError::unsupported(path, format!("bad MP4 header: {e}")))?;
        let trak = reader
            .moov
            .traks
            .iter()
            .find(|t| t.mdia.minf.stbl.stsd.avc1.is_some())
            .ok_or_else(|| DecodeError::unsupported(path, NO_H264_TRACK))?;
        let stbl = &trak.mdia.minf.stbl;
        let Some(avc1) = stbl.stsd.avc1.as_ref() else {
            return Err(DecodeError::unsupported(path, NO_H264_TRACK));
        };
        let (width, height) = (u32::from(avc1.width), u32::from(avc1.height));
        roadwatch::frame::check_size(width, height)
            .map_err(|e| DecodeError::unsupported(path, format!("H.264 track: {e}")))?;
        let timescale = trak.mdia.mdhd.timescale;
        if timescale == 0 {
            return Err(DecodeError::unsupported(path, "track timescale is 0"));
        }
        let avcc = &avc1.avcc;
        let length_size = usize::from(avcc.length_size_minus_one & 3) + 1;
        let mut parameter_sets = Vec::new();
        for nal in avcc
            .sequence_parameter_sets
            .iter()
            .chain(&avcc.picture_parameter_sets)
        {
            parameter_sets.extend_from_slice(&START_CODE);
            parameter_sets.extend_from_slice(&nal.bytes);
        }
        let tables = SampleTables {
            uniform_size: stbl.stsz.sample_size,
            sample_count: stbl.stsz.sample_count,
            sizes: stbl.stsz.sample_sizes.clone(),
            chunk_offsets: match (&stbl.stco, &stbl.co64) {
                (Some(stco), _) => stco.entries.iter().map(|&o| u64::from(o)).collect(),
                (None, Some(co64)) => co64.entries.clone(),
                (None, None) => {
                    return Err(DecodeError::unsupported(
                        path,
                        "no chunk offsets (stco/co64)",
                    ));
                }
            },
            chunks: stbl
                .stsc
                .entries
                .iter()
                .map(|e| (e.first_chunk, e.samples_per_chunk))
                .collect(),
            deltas: stbl
                .stts
                .entries
                .iter()
                .map(|e| (e.sample_count, e.sample_delta))
                .collect(),
            offsets: stbl
                .ctts
                .as_ref()
                .map(|c| {
                    c.entries
                        .iter()
                        .map(|e| (e.sample_count, e.sample_offset))
                        .collect()
                })
                .unwrap_or_default(),
        };
        let samples = sample_table(&tables, path)?;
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
            .map(|e| f64::from(timescale) / f64::from(e.1));
        let config = DecoderConfig::new().flush_after_decode(Flush::NoFlush);
        let decoder =
            Decoder::with_api_config(OpenH264API::from_source(), config).map_err(|e| {
                DecodeError::unsupported(path, format!("cannot start the H.264 decoder: {e}"))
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
            timescale: f64::from(timescale),
            first_pts,
            samples,
            length_size,
            parameter_sets,
            decoder,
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
        yuv: &DecodedYUV<'_>,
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
        // openh264's own BT.601 limited-range conversion (SIMD for widths divisible by 8): about 4x
        // faster than the scalar `yuv_to_rgb`. It asserts two invariants that hold here: openh264
        // decodes to I420 only, and the target holds exactly `width * height * 3` bytes (the size
        // was checked against the stream's above).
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
        let frames = self
            .decoder
            .flush_remaining()
            .map_err(|e| DecodeError::CorruptFrame {
                path: self.info.path.clone(),
                index: self.in_flight.first().map_or(0, |&(_, r)| r),
                why: format!("flushing the decoder: {e}"),
            })?;
        for yuv in &frames {
            let f = Self::emit(
                &self.info,
                &mut self.in_flight,
                self.first_pts,
                self.timescale,
                yuv,
            )?;
            self.ready.push_back(f);
        }
        Ok(())
    }

    /// Feeds the next sample; may queue a frame.
    fn feed(&mut self) -> Result<(), DecodeError> {
        let s = self.samples[self.next_sample];
        let first = self.next_sample == 0;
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
        let prefix: &[u8] = if first { &self.parameter_sets } else { &[] };
        if let Err(why) =
            length_prefixed_to_annexb(&self.sample_buf, self.length_size, prefix, &mut self.annexb)
        {
            return Err(self.corrupt(s.rank, why));
        }
        self.in_flight.insert((s.pts, s.rank));
        match self.decoder.decode(&self.annexb) {
            Ok(Some(yuv)) => {
                let f = Self::emit(
                    &self.info,
                    &mut self.in_flight,
                    self.first_pts,
                    self.timescale,
                    &yuv,
                )?;
                self.ready.push_back(f);
                Ok(())
            }
            Ok(None) => Ok(()),
            Err(e) => {
                self.in_flight.remove(&(s.pts, s.rank));
                Err(self.corrupt(s.rank, format!("H.264 decoder: {e}")))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_table_places_samples_in_chunks_and_ranks_by_pts() {
        // 5 samples in chunks of 2, 2, 1; sizes 10..14; I P B B P pattern with ctts offsets.
        let t = SampleTables {
            uniform_size: 0,
            sample_count: 5,
            sizes: vec![10, 11, 12, 13, 14],
            chunk_offsets: vec![100, 200, 300],
            chunks: vec![(1, 2), (3, 1)],
            deltas: vec![(5, 10)],
            offsets: vec![(1, 10), (1, 40), (2, 0), (1, 10)],
        };
        let s = sample_table(&t, "x.mp4").unwrap();
        let offs: Vec<u64> = s.iter().map(|s| s.offset).collect();
        assert_eq!(offs, [100, 110, 200, 212, 300]);
        let pts: Vec<i64> = s.iter().map(|s| s.pts).collect();
        assert_eq!(pts, [10, 50, 20, 30, 50]);
        let ranks: Vec<u64> = s.iter().map(|s| s.rank).collect();
        assert_eq!(ranks, [0, 3, 1, 2, 4]);
    }

    #[test]
    fn inconsistent_tables_are_unsupported() {
        let t = SampleTables {
            sample_count: 3,
            uniform_size: 5,
            chunk_offsets: vec![0],
            chunks: vec![(1, 2)],
            deltas: vec![(3, 1)],
            ..Default::default()
        };
        assert!(matches!(
            sample_table(&t, "x"),
            Err(DecodeError::Unsupported { .. })
        ));
        let t = SampleTables {
            sample_count: 2,
            uniform_size: 5,
            chunk_offsets: vec![0],
            chunks: vec![(1, 2)],
            deltas: vec![(1, 1)],
            ..Default::default()
        };
        assert!(matches!(
            sample_table(&t, "x"),
            Err(DecodeError::Unsupported { .. })
        ));
    }

    #[test]
    fn annexb_conversion_checks_lengths() {
        let src_buf = [0, 0, 0, 2, 0x65, 0xaa, 0, 0, 0, 1, 0x41];
        let mut out = Vec::new();
        assert!(length_prefixed_to_annexb(&src_buf, 4, &[], &mut out).is_ok());
        assert_eq!(out, [0, 0, 0, 1, 0x65, 0xaa, 0, 0, 0, 1, 0x41]);
        assert!(length_prefixed_to_annexb(&[0, 0, 0, 9, 1], 4, &[], &mut out).is_err());
        assert!(length_prefixed_to_annexb(&[0, 0], 4, &[], &mut out).is_err());
        assert!(length_prefixed_to_annexb(&[1, 7], 1, &[9], &mut out).is_ok());
        assert_eq!(out, [9, 0, 0, 0, 1, 7]);
    }
}
