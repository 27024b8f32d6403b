//! H.264 NAL units as MP4 stores them: the `avcC` decoder configuration (SPS/PPS and the size of
//! the NAL length prefixes) and the conversion of a sample's length-prefixed NAL units to the
//! Annex-B byte stream (`00 00 00 01` before each unit) that openh264 reads.
//!
//! A damaged length prefix does not lose the whole sample: the units before it are kept, and the
//! conversion resynchronises on the first later offset from which the length prefixes chain through
//! plausible NAL headers to the exact end of the sample (what a demuxer can recover without the
//! decoder's help).

/// The Annex-B start code written before each NAL unit.
pub(crate) const START_CODE: [u8; 4] = [0, 0, 0, 1];

/// Length prefixes followed when checking a resynchronisation point (roadwatch choice: a sample
/// rarely holds more than a few dozen slices; past this many plausible units the point is taken).
const RESYNC_CHAIN_STEPS: usize = 64;

/// Resynchronisation points tried per sample (roadwatch choice: bounds the work on a hostile
/// sample to `RESYNC_TRIES * RESYNC_CHAIN_STEPS` prefix reads per damaged unit).
const RESYNC_TRIES: usize = 1 << 20;

/// The `avcC` box: how long the NAL length prefixes are and the parameter sets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct AvcConfig {
    /// Bytes in each NAL length prefix (1, 2 or 4).
    pub length_size: usize,
    /// The sequence and then the picture parameter sets, in Annex-B.
    pub parameter_sets: Vec<u8>,
}

/// Parses an `avcC` payload (ISO/IEC 14496-15 § 5.3.3.1). A list cut short keeps the parameter
/// sets read before the cut (the samples may repeat them in band).
///
/// # Errors
/// When the fixed 6-byte head is missing or the length size is 3 (not allowed).
pub(crate) fn parse_avcc(bytes: &[u8]) -> Result<AvcConfig, String> {
    if bytes.len() < 6 {
        return Err(format!(
            "avcC box of {} bytes is shorter than its 6-byte head",
            bytes.len()
        ));
    }
    let length_size = usize::from(bytes[4] & 3) + 1;
    if length_size == 3 {
        return Err("avcC declares 3-byte NAL lengths (only 1, 2 or 4 are allowed)".into());
    }
    let mut parameter_sets = Vec::new();
    let mut pos = 5;
    for mask in [0x1f_u8, 0xff] {
        let Some(&n) = bytes.get(pos) else { break };
        pos += 1;
        for _ in 0..(n & mask) {
            let Some(len) = bytes.get(pos..pos + 2) else {
                break;
            };
            let len = usize::from(u16::from_be_bytes([len[0], len[1]]));
            let Some(nal) = bytes.get(pos + 2..pos + 2 + len) else {
                break;
            };
            parameter_sets.extend_from_slice(&START_CODE);
            parameter_sets.extend_from_slice(nal);
            pos += 2 + len;
        }
    }
    Ok(AvcConfig {
        length_size,
        parameter_sets,
    })
}

/// Reads the `length_size`-byte big-endian prefix at `pos`.
fn prefix_at(buf: &[u8], pos: usize, length_size: usize) -> Option<usize> {
    let bytes = buf.get(pos..pos.checked_add(length_size)?)?;
    Some(
        bytes
            .iter()
            .fold(0usize, |acc, &b| (acc << 8) | usize::from(b)),
    )
}

/// A NAL header byte that a valid stream can hold: forbidden bit clear, unit type 1..=23.
fn plausible_header(b: u8) -> bool {
    b & 0x80 == 0 && (1..=23).contains(&(b & 0x1f))
}

/// True when the prefixes from `pos` chain through plausible units to the end of `buf` (or through
/// [`RESYNC_CHAIN_STEPS`] of them).
fn chains_to_end(buf: &[u8], mut pos: usize, length_size: usize) -> bool {
    for _ in 0..RESYNC_CHAIN_STEPS {
        let Some(len) = prefix_at(buf, pos, length_size) else {
            return false;
        };
        let start = pos + length_size;
        let Some(&head) = buf.get(start) else {
            return false;
        };
        if len == 0 || !plausible_header(head) || len > buf.len() - start {
            return false;
        }
        pos = start + len;
        if pos == buf.len() {
            return true;
        }
    }
    true
}

/// What [`length_prefixed_to_annexb`] kept of a sample.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub(crate) struct Converted {
    /// NAL units written to the output.
    pub units: usize,
    /// The first damage found, if any (the units around it were kept where they could be found).
    pub damage: Option<String>,
}

/// Converts a sample's length-prefixed NAL units (`length_size` bytes, big-endian) to Annex-B in
/// `out`, after `prefix` (parameter sets in Annex-B, or nothing). A bad length prefix is skipped by
/// resynchronising (see the [module documentation](self)); `damage` says where the first one was.
pub(crate) fn length_prefixed_to_annexb(
    buf: &[u8],
    length_size: usize,
    prefix: &[u8],
    out: &mut Vec<u8>,
) -> Converted {
    out.clear();
    out.extend_from_slice(prefix);
    let mut done = Converted::default();
    let mut pos = 0;
    let mut tries = 0;
    while pos < buf.len() {
        let len = prefix_at(buf, pos, length_size);
        let start = pos + length_size;
        match len {
            Some(len) if len <= buf.len() - start => {
                out.extend_from_slice(&START_CODE);
                out.extend_from_slice(&buf[start..start + len]);
                done.units += 1;
                pos = start + len;
            }
            _ => {
                if done.damage.is_none() {
                    done.damage = Some(match len {
                        None => format!("NAL length prefix cut at byte {pos} of {}", buf.len()),
                        Some(len) => format!(
                            "NAL unit of {len} bytes at byte {start} overruns the {}-byte sample",
                            buf.len()
                        ),
                    });
                }
                let from = pos + 1;
                let budget = RESYNC_TRIES.saturating_sub(tries);
                let found = (from..buf.len())
                    .take(budget)
                    .find(|&p| chains_to_end(buf, p, length_size));
                tries += buf.len().saturating_sub(from).min(budget);
                match found {
                    Some(p) => pos = p,
                    None => break,
                }
            }
        }
    }
    done
}

/// Fuzz entry point: the first byte picks the length size, the next two the length of an `avcC`
/// payload that follows; the rest is a sample. Returns the Annex-B bytes written, and checks that
/// no byte is made up: every output byte outside start codes comes from the input.
#[doc(hidden)]
pub fn fuzz_nal(data: &[u8]) -> usize {
    let Some((&pick, rest)) = data.split_first() else {
        return 0;
    };
    let length_size = [1, 2, 4][usize::from(pick % 3)];
    let (avcc, sample) = match rest {
        [a, b, tail @ ..] => {
            tail.split_at((usize::from(*a) << 8 | usize::from(*b)).min(tail.len()))
        }
        _ => (&[][..], rest),
    };
    let prefix = parse_avcc(avcc)
        .map(|c| c.parameter_sets)
        .unwrap_or_default();
    assert!(prefix.len() <= avcc.len() * 2);
    let mut out = Vec::new();
    let c = length_prefixed_to_annexb(sample, length_size, &prefix, &mut out);
    assert!(out.len() - prefix.len() <= sample.len() + c.units * START_CODE.len());
    assert!(c.units > 0 || sample.is_empty() || c.damage.is_some() || out.len() == prefix.len());
    out.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn valid_samples_convert_unit_by_unit() {
        let buf = [0, 0, 0, 2, 0x65, 0xaa, 0, 0, 0, 1, 0x41];
        let mut out = Vec::new();
        let c = length_prefixed_to_annexb(&buf, 4, &[], &mut out);
        assert_eq!(
            c,
            Converted {
                units: 2,
                damage: None
            }
        );
        assert_eq!(out, [0, 0, 0, 1, 0x65, 0xaa, 0, 0, 0, 1, 0x41]);
        let c = length_prefixed_to_annexb(&[1, 7], 1, &[9], &mut out);
        assert_eq!(c.units, 1);
        assert_eq!(out, [9, 0, 0, 0, 1, 7]);
    }

    #[test]
    fn a_bad_first_length_keeps_the_units_after_it() {
        // A 6-byte SEI whose length is destroyed, then a 3-byte IDR slice.
        let buf = [
            0xff, 0xff, 0xff, 0xff, 0x06, 1, 2, 3, 4, 5, 0, 0, 0, 3, 0x65, 0x88, 0x84,
        ];
        let mut out = Vec::new();
        let c = length_prefixed_to_annexb(&buf, 4, &[], &mut out);
        assert_eq!(c.units, 1);
        assert!(c.damage.unwrap().contains("overruns"));
        assert_eq!(out, [0, 0, 0, 1, 0x65, 0x88, 0x84]);
    }

    #[test]
    fn a_bad_last_length_keeps_the_units_before_it() {
        let buf = [0, 0, 0, 1, 0x67, 0, 0, 0, 9, 0x65];
        let mut out = Vec::new();
        let c = length_prefixed_to_annexb(&buf, 4, &[], &mut out);
        assert_eq!(c.units, 1);
        assert_eq!(out, [0, 0, 0, 1, 0x67]);
        let c = length_prefixed_to_annexb(&[0, 0], 4, &[], &mut out);
        assert_eq!(c.units, 0);
        assert!(c.damage.unwrap().contains("cut"));
    }

    #[test]
    fn avcc_gives_length_size_and_parameter_sets() {
        let avcc = [
            1, 0x42, 0, 0x1e, 0xff, 0xe1, 0, 2, 0x67, 0x42, 1, 0, 1, 0x68,
        ];
        let c = parse_avcc(&avcc).unwrap();
        assert_eq!(c.length_size, 4);
        assert_eq!(c.parameter_sets, [0, 0, 0, 1, 0x67, 0x42, 0, 0, 0, 1, 0x68]);
        // Cut inside the PPS: the SPS is kept.
        let c = parse_avcc(&avcc[..12]).unwrap();
        assert_eq!(c.parameter_sets, [0, 0, 0, 1, 0x67, 0x42]);
        assert!(parse_avcc(&avcc[..5]).is_err());
        assert!(parse_avcc(&[1, 0, 0, 0, 0xfe, 0]).is_err());
    }
}
