//! The header of an MP4/MOV file, parsed by Mozilla's `mp4parse` (Firefox's demuxer): the H.264
//! track is chosen and its sample tables (`stsz`, `stco`/`co64`, `stsc`, `stts`, `ctts`) are
//! expanded into one entry per sample, in decoding order.
//!
//! Before `mp4parse` sees the `moov` box, [`check_declared_counts`] walks its box tree and refuses
//! any table whose declared entry count cannot fit in its box, so that no count read from the file
//! reserves more memory than the file itself holds.

use mp4parse::{SampleEntry, TrackType, VideoCodecSpecific};

use super::nal::{self, AvcConfig};

/// Deepest box nesting walked by [`check_declared_counts`] (`moov/trak/mdia/minf/stbl/stsd` is 6).
const MAX_BOX_DEPTH: usize = 16;

/// One sample in decoding order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Sample {
    /// Byte offset in the file.
    pub offset: u64,
    /// Size in bytes.
    pub size: u32,
    /// Presentation time in track ticks (decode time + composition offset).
    pub pts: i64,
    /// Rank in presentation order: the frame's index.
    pub rank: u64,
}

/// The sample tables of a track.
#[derive(Debug, Default, Clone)]
pub(crate) struct SampleTables {
    /// `stsz`: a common size for every sample (0 when sizes are listed).
    pub uniform_size: u32,
    /// `stsz`: the number of samples.
    pub sample_count: u32,
    /// `stsz`: the listed sizes.
    pub sizes: Vec<u32>,
    /// `stco`/`co64`.
    pub chunk_offsets: Vec<u64>,
    /// `stsc`: `(first_chunk (1-based), samples_per_chunk)`.
    pub chunks: Vec<(u32, u32)>,
    /// `stts`: `(sample_count, sample_delta)`.
    pub deltas: Vec<(u32, u32)>,
    /// `ctts`: `(sample_count, composition offset)`.
    pub offsets: Vec<(u32, i64)>,
}

/// The H.264 track of a file, as the source needs it.
#[derive(Debug, Clone)]
pub(crate) struct H264Track {
    /// Coded size from the sample entry.
    pub width: u32,
    /// Coded size from the sample entry.
    pub height: u32,
    /// Ticks per second (`mdhd`).
    pub timescale: u64,
    /// The `avcC` configuration.
    pub avc: AvcConfig,
    /// The sample tables.
    pub tables: SampleTables,
}

/// Why a header is refused: `Err(NoH264)` lets the caller hand the file to ffmpeg.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum HeaderError {
    /// The file parses but has no H.264 video track.
    NoH264,
    /// The header is malformed; the text says how.
    Bad(String),
}

/// Big-endian `u32` at `pos`, if there.
fn be32(b: &[u8], pos: usize) -> Option<u64> {
    let s = b.get(pos..pos + 4)?;
    Some(u64::from(u32::from_be_bytes([s[0], s[1], s[2], s[3]])))
}

/// Checks every box in `data` (the content of one box, or a whole `moov` box at depth 0): sizes
/// within their parent, and for each table box an entry count that fits in the box.
///
/// # Errors
/// A message naming the box and the problem.
pub(crate) fn check_declared_counts(data: &[u8], depth: usize) -> Result<(), String> {
    check_boxes(data, depth, b"")
}

/// [`check_declared_counts`] over the boxes of a `parent` box's content.
fn check_boxes(data: &[u8], depth: usize, parent: &[u8]) -> Result<(), String> {
    if depth > MAX_BOX_DEPTH {
        return Err(format!("boxes nested deeper than {MAX_BOX_DEPTH} levels"));
    }
    let mut pos = 0usize;
    while pos + 8 <= data.len() {
        let size32 = be32(data, pos).unwrap_or(0);
        let kind = &data[pos + 4..pos + 8];
        let name = String::from_utf8_lossy(kind).into_owned();
        let (size, head) = match size32 {
            0 => ((data.len() - pos) as u64, 8),
            1 => {
                let Some(s) = data.get(pos + 8..pos + 16) else {
                    return Err(format!("the {name} box header is cut short"));
                };
                let mut b = [0u8; 8];
                b.copy_from_slice(s);
                (u64::from_be_bytes(b), 16)
            }
            s => (s, 8),
        };
        let remaining = (data.len() - pos) as u64;
        if size < head as u64 || size > remaining {
            return Err(format!(
                "the {name} box at byte {pos} declares {size} bytes, {remaining} remain in its parent"
            ));
        }
        let body = &data[pos + head..pos + size as usize];
        let children = |at: usize| match body.get(at..) {
            Some(rest) => check_boxes(rest, depth + 1, kind),
            None => Ok(()), // mp4parse reports the short box.
        };
        match kind {
            // Each item of a metadata list (`©nam`, `cprt`, ...) holds `data`, `mean` and
            // `name` boxes, which mp4parse reads whole.
            _ if parent == b"ilst" => children(0)?,
            b"moov" | b"trak" | b"mdia" | b"minf" | b"stbl" | b"edts" | b"mvex" | b"dinf"
            | b"udta" | b"ilst" | b"sinf" | b"schi" | b"moof" | b"traf" => children(0)?,
            // ISO `meta` is a full box (version and flags first); QuickTime's is a plain one.
            b"meta" => children(if be32(body, 0) == Some(0) { 4 } else { 0 })?,
            b"stsd" => {
                check_table(kind, body).map_err(|why| format!("the {name} box {why}"))?;
                children(8)?;
            }
            _ if depth > 0 && sample_entry_fields(kind, body).is_some() => {
                // A sample entry (inside `stsd`): its own fields, then boxes (`avcC`, `pasp`,
                // `esds`, `sinf`, ...) whose sizes mp4parse reserves before reading them.
                children(sample_entry_fields(kind, body).unwrap_or(0))?;
            }
            _ => check_table(kind, body).map_err(|why| format!("the {name} box {why}"))?,
        }
        pos += size as usize;
    }
    Ok(())
}

/// For a sample entry of `kind`: the bytes of its own fields before its child boxes (ISO/IEC
/// 14496-12: 78 for a visual entry; 28 for an audio entry of version 0, 44 of version 1 and 64
/// of version 2, as QuickTime writes them); `None` for other boxes.
fn sample_entry_fields(kind: &[u8], body: &[u8]) -> Option<usize> {
    const VISUAL: [&[u8; 4]; 12] = [
        b"avc1", b"avc3", b"avc2", b"avc4", b"hvc1", b"hev1", b"mp4v", b"encv", b"av01", b"vp08",
        b"vp09", b"s263",
    ];
    const AUDIO: [&[u8; 4]; 9] = [
        b"mp4a", b"enca", b"Opus", b"fLaC", b"ac-3", b"ec-3", b"alac", b"samr", b".mp3",
    ];
    if VISUAL.iter().any(|k| k.as_slice() == kind) {
        return Some(78);
    }
    if AUDIO.iter().any(|k| k.as_slice() == kind) {
        // The version is the u16 after the 6 reserved bytes and the data reference index.
        let version = body
            .get(8..10)
            .map_or(0, |v| u16::from_be_bytes([v[0], v[1]]));
        return Some(match version {
            1 => 44,
            2 => 64,
            _ => 28,
        });
    }
    None
}

/// For a table box: its declared count times its entry size fits in `body`.
fn check_table(kind: &[u8], body: &[u8]) -> Result<(), String> {
    // (offset of the count after the version/flags, bytes per entry)
    let (count_at, entry): (usize, u64) = match kind {
        b"stts" | b"ctts" | b"co64" => (4, 8),
        b"stsc" => (4, 12),
        b"stco" | b"stss" => (4, 4),
        b"stsd" | b"dref" => (4, 8),
        b"elst" => (4, if body.first() == Some(&1) { 20 } else { 12 }),
        b"stsz" => {
            if be32(body, 4) != Some(0) {
                return Ok(());
            }
            (8, 4)
        }
        b"pssh" => {
            if body.first().is_none_or(|&v| v == 0) {
                return Ok(());
            }
            (20, 16)
        }
        _ => return Ok(()),
    };
    let Some(count) = be32(body, count_at) else {
        return Ok(()); // mp4parse reports the short box.
    };
    let room = body.len().saturating_sub(count_at + 4) as u64;
    if count * entry > room {
        return Err(format!(
            "declares {count} entries of {entry} bytes but holds {room} bytes"
        ));
    }
    Ok(())
}

/// The message for an `mp4parse` error.
fn describe(e: mp4parse::Error) -> String {
    match e {
        mp4parse::Error::InvalidData(status) => {
            format!("malformed header: {}", <&str>::from(status))
        }
        mp4parse::Error::Unsupported(what) => format!("unsupported header: {what}"),
        mp4parse::Error::UnexpectedEOF => "a box of the header runs past its end".into(),
        mp4parse::Error::Io(e) => format!("reading the header: {e}"),
        mp4parse::Error::MoovMissing => "no moov box".into(),
        mp4parse::Error::OutOfMemory => "a table of the header does not fit in memory".into(),
    }
}

/// Parses `header` (the `ftyp` box, if any, then the `moov` box) and picks the first H.264 track.
pub(crate) fn parse_header(header: &[u8]) -> Result<H264Track, HeaderError> {
    let ctx = mp4parse::read_mp4(&mut std::io::Cursor::new(header))
        .map_err(|e| HeaderError::Bad(describe(e)))?;
    let mut saw_video = false;
    for track in ctx.tracks.iter() {
        if track.track_type != TrackType::Video {
            continue;
        }
        saw_video = true;
        let Some(SampleEntry::Video(entry)) =
            track.stsd.as_ref().and_then(|s| s.descriptions.first())
        else {
            continue;
        };
        let VideoCodecSpecific::AVCConfig(avcc) = &entry.codec_specific else {
            continue;
        };
        let avc = nal::parse_avcc(avcc).map_err(HeaderError::Bad)?;
        let timescale = track.timescale.map_or(0, |t| t.0);
        if timescale == 0 {
            return Err(HeaderError::Bad("track timescale is 0".into()));
        }
        let missing = |what: &str| HeaderError::Bad(format!("the H.264 track has no {what} box"));
        let stsz = track.stsz.as_ref().ok_or_else(|| missing("stsz"))?;
        let stco = track.stco.as_ref().ok_or_else(|| missing("stco/co64"))?;
        let stsc = track.stsc.as_ref().ok_or_else(|| missing("stsc"))?;
        let stts = track.stts.as_ref().ok_or_else(|| missing("stts"))?;
        let sample_count = if stsz.sample_size == 0 {
            stsz.sample_sizes.len() as u32
        } else {
            // mp4parse does not keep the count of a uniform-size table; stts gives it.
            stts.samples
                .iter()
                .fold(0u32, |n, e| n.saturating_add(e.sample_count))
        };
        let tables = SampleTables {
            uniform_size: stsz.sample_size,
            sample_count,
            sizes: stsz.sample_sizes.iter().copied().collect(),
            chunk_offsets: stco.offsets.iter().copied().collect(),
            chunks: stsc
                .samples
                .iter()
                .map(|e| (e.first_chunk, e.samples_per_chunk))
                .collect(),
            deltas: stts
                .samples
                .iter()
                .map(|e| (e.sample_count, e.sample_delta))
                .collect(),
            offsets: track
                .ctts
                .as_ref()
                .map(|c| {
                    c.samples
                        .iter()
                        .map(|e| {
                            let off = match e.time_offset {
                                mp4parse::TimeOffsetVersion::Version0(v) => i64::from(v as i32),
                                mp4parse::TimeOffsetVersion::Version1(v) => i64::from(v),
                            };
                            (e.sample_count, off)
                        })
                        .collect()
                })
                .unwrap_or_default(),
        };
        return Ok(H264Track {
            width: u32::from(entry.width),
            height: u32::from(entry.height),
            timescale,
            avc,
            tables,
        });
    }
    let _ = saw_video;
    Err(HeaderError::NoH264)
}

/// Builds the sample table (decoding order) from the track's tables. `file_len` caps what the
/// tables may claim: samples that together need more bytes than the file has are refused before
/// any per-sample memory is reserved.
pub(crate) fn sample_table(t: &SampleTables, file_len: u64) -> Result<Vec<Sample>, String> {
    let bad = |why: &str| format!("inconsistent sample tables: {why}");
    let count = t.sample_count as usize;
    if t.uniform_size > 0 && u64::from(t.sample_count) * u64::from(t.uniform_size) > file_len {
        return Err(bad(&format!(
            "stsz declares {} samples of {} bytes, more than the file's {file_len} bytes",
            t.sample_count, t.uniform_size
        )));
    }
    let size_of = |i: usize| -> Option<u32> {
        if t.uniform_size > 0 {
            Some(t.uniform_size)
        } else {
            t.sizes.get(i).copied()
        }
    };
    let mut samples = Vec::with_capacity(count.min(1 << 24));
    'chunks: for (k, &(first, per_chunk)) in t.chunks.iter().enumerate() {
        let first = first as usize;
        let last = t
            .chunks
            .get(k + 1)
            .map_or(t.chunk_offsets.len(), |n| (n.0 as usize).saturating_sub(1))
            .min(t.chunk_offsets.len());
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
            dts = dts.saturating_add(i64::from(delta));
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
            samples[i].pts = samples[i].pts.saturating_add(off);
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
        let s = sample_table(&t, 1000).unwrap();
        let offs: Vec<u64> = s.iter().map(|s| s.offset).collect();
        assert_eq!(offs, [100, 110, 200, 212, 300]);
        let pts: Vec<i64> = s.iter().map(|s| s.pts).collect();
        assert_eq!(pts, [10, 50, 20, 30, 50]);
        let ranks: Vec<u64> = s.iter().map(|s| s.rank).collect();
        assert_eq!(ranks, [0, 3, 1, 2, 4]);
    }

    #[test]
    fn inconsistent_tables_are_refused() {
        let t = SampleTables {
            sample_count: 3,
            uniform_size: 5,
            chunk_offsets: vec![0],
            chunks: vec![(1, 2)],
            deltas: vec![(3, 1)],
            ..Default::default()
        };
        assert!(sample_table(&t, 1000).is_err());
        let t = SampleTables {
            sample_count: 2,
            uniform_size: 5,
            chunk_offsets: vec![0],
            chunks: vec![(1, 2)],
            deltas: vec![(1, 1)],
            ..Default::default()
        };
        assert!(sample_table(&t, 1000).is_err());
    }

    #[test]
    fn uniform_sizes_beyond_the_file_are_refused_before_allocating() {
        let t = SampleTables {
            sample_count: u32::MAX,
            uniform_size: 1,
            chunk_offsets: vec![0],
            chunks: vec![(1, u32::MAX)],
            deltas: vec![(u32::MAX, 1)],
            ..Default::default()
        };
        let e = sample_table(&t, 4096).unwrap_err();
        assert!(e.contains("more than the file's 4096 bytes"), "{e}");
    }

    #[test]
    fn declared_counts_must_fit_their_box() {
        // moov > trak > stts declaring 2^32-1 entries in 8 bytes.
        let stts = [
            &[0, 0, 0, 20][..],
            b"stts",
            &[0, 0, 0, 0],
            &[0xff; 4],
            &[0; 4],
        ]
        .concat();
        let trak = [&(8 + stts.len() as u32).to_be_bytes()[..], b"trak", &stts].concat();
        let moov = [&(8 + trak.len() as u32).to_be_bytes()[..], b"moov", &trak].concat();
        let e = check_declared_counts(&moov, 0).unwrap_err();
        assert!(
            e.contains("stts") && e.contains("4294967295 entries"),
            "{e}"
        );
        // A child larger than its parent.
        let moov = [&[0, 0, 0, 16][..], b"moov", &[0, 0, 0, 99], b"trak"].concat();
        assert!(
            check_declared_counts(&moov, 0)
                .unwrap_err()
                .contains("trak")
        );
    }
}
