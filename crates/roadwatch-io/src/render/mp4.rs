//! Annotated frames as an H.264 MP4 file, encoded in-process with OpenH264 (no external program).
//!
//! OpenH264 emits Annex-B access units (`00 00 00 01` start codes). MP4 (`avc1`) wants each sample
//! as length-prefixed NAL units and the parameter sets in the `avcC` box, so the SPS and PPS of
//! the first access unit go into `avcC` and every sample is re-written with 4-byte lengths.

use super::{FrameWriter, RenderError};
use ::mp4::{AvcConfig, Bytes, FourCC, MediaConfig, Mp4Config, Mp4Sample, TrackConfig, TrackType};
use openh264::OpenH264API;
use openh264::Timestamp;
use openh264::encoder::{
    BitRate, Encoder, EncoderConfig, FrameRate, IntraFramePeriod, RateControlMode,
};
use openh264::formats::{RgbSliceU8, YUVBuffer};
use roadwatch::frame::{MAX_FRAME_SIDE_PX, RgbFrame};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Target bit rate per pixel per frame (roadwatch choice: 0.15 bit/px gives about 1 Mbit/s for the
/// 960x240 annotated highway video at 30 fps, where thin lines and text stay sharp).
pub const DEFAULT_MP4_BITS_PER_PIXEL: f64 = 0.15;
/// Seconds between key frames (roadwatch choice: players can seek to within two seconds).
pub const DEFAULT_MP4_KEYFRAME_INTERVAL_S: f64 = 2.0;
/// Track time units per frame: the track timescale is `fps * 1000`, so 29.97 fps is exact.
const TICKS_PER_FRAME: u32 = 1000;

/// A sample held back until the next one arrives, so that a frame the encoder skipped lengthens
/// the previous sample instead of shortening the video.
struct Pending {
    bytes: Vec<u8>,
    is_sync: bool,
    start: u64,
    frames: u32,
}

/// Writes frames to an MP4 file with one H.264 (Constrained Baseline) video track.
pub struct Mp4Writer {
    path: PathBuf,
    width: u32,
    height: u32,
    encoder: Encoder,
    yuv: YUVBuffer,
    out: Option<::mp4::Mp4Writer<BufWriter<File>>>,
    track_added: bool,
    annexb: Vec<u8>,
    pending: Option<Pending>,
    frames_in: u64,
    fps: f64,
    finished: bool,
}

impl std::fmt::Debug for Mp4Writer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mp4Writer")
            .field("path", &self.path)
            .field("width", &self.width)
            .field("height", &self.height)
            .field("fps", &self.fps)
            .field("frames_in", &self.frames_in)
            .finish_non_exhaustive()
    }
}

impl Mp4Writer {
    /// Creates `path` for a `width x height` video at `fps` frames per second, with the default
    /// bit rate ([`DEFAULT_MP4_BITS_PER_PIXEL`]).
    pub fn create(
        path: impl AsRef<Path>,
        width: u32,
        height: u32,
        fps: f64,
    ) -> Result<Self, RenderError> {
        let bps = DEFAULT_MP4_BITS_PER_PIXEL * width as f64 * height as f64 * fps;
        Self::create_with_bitrate(
            path,
            width,
            height,
            fps,
            bps.round().min(u32::MAX as f64) as u32,
        )
    }

    /// As [`Mp4Writer::create`], with a target bit rate in bits per second.
    pub fn create_with_bitrate(
        path: impl AsRef<Path>,
        width: u32,
        height: u32,
        fps: f64,
        bits_per_second: u32,
    ) -> Result<Self, RenderError> {
        let path = path.as_ref().to_path_buf();
        if width == 0
            || height == 0
            || width % 2 == 1
            || height % 2 == 1
            || width > MAX_FRAME_SIDE_PX
            || height > MAX_FRAME_SIDE_PX
        {
            return Err(RenderError::BadVideoSize {
                path,
                width,
                height,
            });
        }
        if !(fps.is_finite() && fps > 0.0 && fps * 1000.0 <= u32::MAX as f64) {
            return Err(RenderError::BadFrameRate { path, fps });
        }
        let keyframe_every = (fps * DEFAULT_MP4_KEYFRAME_INTERVAL_S).round().max(1.0) as u32;
        let config = EncoderConfig::new()
            .bitrate(BitRate::from_bps(bits_per_second.max(10_000)))
            .max_frame_rate(FrameRate::from_hz(fps as f32))
            // Buffer-based rate control keeps every frame (no skipping) near the target rate; the
            // bitrate mode without frame skipping makes OpenH264 print a warning on stderr.
            .rate_control_mode(RateControlMode::Bufferbased)
            .skip_frames(false)
            .intra_frame_period(IntraFramePeriod::from_num_frames(keyframe_every))
            .num_threads(1);
        let encoder =
            Encoder::with_api_config(OpenH264API::from_source(), config).map_err(|e| {
                RenderError::Encode {
                    path: path.clone(),
                    message: e.to_string(),
                }
            })?;
        let file = File::create(&path).map_err(|source| RenderError::Io {
            path: path.clone(),
            source,
        })?;
        let brand = |s: &[u8; 4]| FourCC { value: *s };
        let mp4_config = Mp4Config {
            major_brand: brand(b"isom"),
            minor_version: 512,
            compatible_brands: vec![
                brand(b"isom"),
                brand(b"iso2"),
                brand(b"avc1"),
                brand(b"mp41"),
            ],
            timescale: 1000,
        };
        let out =
            ::mp4::Mp4Writer::write_start(BufWriter::new(file), &mp4_config).map_err(|source| {
                RenderError::Mp4 {
                    path: path.clone(),
                    source,
                }
            })?;
        Ok(Self {
            path,
            width,
            height,
            encoder,
            yuv: YUVBuffer::new(width as usize, height as usize),
            out: Some(out),
            track_added: false,
            annexb: Vec::new(),
            pending: None,
            frames_in: 0,
            fps,
            finished: false,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Frames given to [`FrameWriter::write`] so far.
    pub fn frames_written(&self) -> u64 {
        self.frames_in
    }

    fn mp4_error(&self, source: ::mp4::Error) -> RenderError {
        RenderError::Mp4 {
            path: self.path.clone(),
            source,
        }
    }

    /// Writes the held-back sample, if any.
    fn flush_pending(&mut self) -> Result<(), RenderError> {
        let Some(p) = self.pending.take() else {
            return Ok(());
        };
        let sample = Mp4Sample {
            start_time: p.start * TICKS_PER_FRAME as u64,
            duration: p.frames * TICKS_PER_FRAME,
            rendering_offset: 0,
            is_sync: p.is_sync,
            bytes: Bytes::from(p.bytes),
        };
        let result = match self.out.as_mut() {
            Some(out) => out.write_sample(1, &sample),
            None => return Ok(()),
        };
        result.map_err(|e| self.mp4_error(e))
    }
}

/// Splits an Annex-B byte stream into NAL units (without start codes).
pub(crate) fn annexb_nals(stream: &[u8]) -> Vec<&[u8]> {
    let mut starts = Vec::new();
    let mut i = 0;
    while i + 3 <= stream.len() {
        if stream[i] == 0 && stream[i + 1] == 0 && stream[i + 2] == 1 {
            starts.push((i, i + 3));
            i += 3;
        } else {
            i += 1;
        }
    }
    let mut nals = Vec::with_capacity(starts.len());
    for (k, &(_, body)) in starts.iter().enumerate() {
        let mut end = starts.get(k + 1).map_or(stream.len(), |&(s, _)| s);
        // A 4-byte start code leaves one zero before the next 3-byte pattern; trailing zeros
        // belong to no NAL unit.
        while end > body && stream[end - 1] == 0 {
            end -= 1;
        }
        if end > body {
            nals.push(&stream[body..end]);
        }
    }
    nals
}

impl FrameWriter for Mp4Writer {
    fn write(&mut self, frame: &RgbFrame) -> Result<(), RenderError> {
        if self.finished {
            return Err(RenderError::Finished {
                path: self.path.clone(),
            });
        }
        if frame.size() != (self.width, self.height) {
            return Err(RenderError::FrameSize {
                path: self.path.clone(),
                expected: (self.width, self.height),
                got: frame.size(),
            });
        }
        self.yuv.read_rgb8(RgbSliceU8::new(
            frame.as_raw(),
            (self.width as usize, self.height as usize),
        ));
        let ts = Timestamp::from_millis((self.frames_in as f64 * 1000.0 / self.fps) as u64);
        self.annexb.clear();
        match self.encoder.encode_at(&self.yuv, ts) {
            Ok(bitstream) => bitstream.write_vec(&mut self.annexb),
            Err(e) => {
                return Err(RenderError::Encode {
                    path: self.path.clone(),
                    message: e.to_string(),
                });
            }
        }
        let index = self.frames_in;
        self.frames_in += 1;

        let mut sps: Option<Vec<u8>> = None;
        let mut pps: Option<Vec<u8>> = None;
        let mut sample = Vec::with_capacity(self.annexb.len() + 16);
        let mut is_sync = false;
        for nal in annexb_nals(&self.annexb) {
            match nal[0] & 0x1f {
                7 => sps = Some(nal.to_vec()),
                8 => pps = Some(nal.to_vec()),
                9 => {}
                t => {
                    is_sync |= t == 5;
                    sample.extend_from_slice(&(nal.len() as u32).to_be_bytes());
                    sample.extend_from_slice(nal);
                }
            }
        }
        if !self.track_added {
            let (Some(sps), Some(pps)) = (sps, pps) else {
                return Err(RenderError::Encode {
                    path: self.path.clone(),
                    message: "first access unit has no SPS/PPS".into(),
                });
            };
            if sps.len() < 4 {
                return Err(RenderError::Encode {
                    path: self.path.clone(),
                    message: "SPS too short".into(),
                });
            }
            let track = TrackConfig {
                track_type: TrackType::Video,
                timescale: (self.fps * TICKS_PER_FRAME as f64).round() as u32,
                language: "und".into(),
                media_conf: MediaConfig::AvcConfig(AvcConfig {
                    width: self.width as u16,
                    height: self.height as u16,
                    seq_param_set: sps,
                    pic_param_set: pps,
                }),
            };
            let result = match self.out.as_mut() {
                Some(out) => out.add_track(&track),
                None => Ok(()),
            };
            result.map_err(|e| self.mp4_error(e))?;
            self.track_added = true;
        }
        if sample.is_empty() {
            // Skipped by the encoder: the previous picture stays on screen one frame longer.
            if let Some(p) = self.pending.as_mut() {
                p.frames += 1;
            }
            return Ok(());
        }
        self.flush_pending()?;
        self.pending = Some(Pending {
            bytes: sample,
            is_sync,
            start: index,
            frames: 1,
        });
        Ok(())
    }

    fn finish(&mut self) -> Result<(), RenderError> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        self.flush_pending()?;
        let Some(mut out) = self.out.take() else {
            return Ok(());
        };
        out.write_end().map_err(|e| self.mp4_error(e))?;
        let mut file = out.into_writer();
        std::io::Write::flush(&mut file).map_err(|source| RenderError::Io {
            path: self.path.clone(),
            source,
        })
    }
}

impl Drop for Mp4Writer {
    /// Closes the file if [`FrameWriter::finish`] was not called; errors are lost then, so call
    /// `finish` to see them.
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn annexb_split_handles_3_and_4_byte_start_codes() {
        let s = [
            0, 0, 0, 1, 0x67, 1, 2, 0, 0, 1, 0x68, 3, 0, 0, 0, 1, 0x65, 4, 5, 0,
        ];
        let nals = annexb_nals(&s);
        assert_eq!(
            nals,
            vec![&[0x67, 1, 2][..], &[0x68, 3][..], &[0x65, 4, 5][..]]
        );
    }

    #[test]
    fn odd_sizes_and_bad_rates_are_rejected() {
        let dir = tempfile::tempdir().expect("temp dir");
        let p = dir.path().join("x.mp4");
        assert!(matches!(
            Mp4Writer::create(&p, 11, 10, 25.0),
            Err(RenderError::BadVideoSize { .. })
        ));
        assert!(matches!(
            Mp4Writer::create(&p, 10, 10, 0.0),
            Err(RenderError::BadFrameRate { .. })
        ));
    }
}
