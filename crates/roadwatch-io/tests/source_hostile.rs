//! Hostile inputs to the file sources (issue 13): each ends in an error naming the file and the
//! problem, within a bounded time, or is read as what its content really is.

use std::sync::mpsc;
use std::time::Duration;

use roadwatch_io::source::{DecodeError, FrameSource, SourceKind, Y4mSource, open_source};

/// Runs `f` on its own thread and fails the test if it takes longer than `secs` seconds.
fn within<T: Send + 'static>(secs: u64, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(secs))
        .unwrap_or_else(|_| panic!("no answer within {secs} s"))
}

/// Writes `bytes` to `name` in a new temporary folder; returns the folder and the path.
fn file(name: &str, bytes: &[u8]) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    let path = path.to_string_lossy().into_owned();
    (dir, path)
}

/// Opens `path` with `open_source` in a thread with a timeout; the error, or the kind opened.
fn open_within(path: &str) -> Result<SourceKind, DecodeError> {
    let path = path.to_owned();
    within(10, move || open_source(&path).map(|s| s.info().kind))
}

#[cfg(feature = "h264")]
#[test]
fn zero_size_box_inside_moov_is_an_error_not_a_hang() {
    // The 16 bytes that looped forever in the mp4 crate's Mp4Reader::read_header.
    let bytes = b"\x00\x00\x00\x10moov\x00\x00\x00\x00\x00\x00\x00\x00";
    let (_dir, path) = file("z.mp4", bytes);
    let err = open_within(&path).unwrap_err();
    assert!(matches!(err, DecodeError::Unsupported { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains(&path) && msg.contains("unknown sized box"),
        "{msg}"
    );
    let err = within(10, || {
        roadwatch_io::source::Mp4Source::from_bytes("z.mp4", bytes.to_vec()).map(|_| ())
    })
    .unwrap_err();
    assert!(err.to_string().starts_with("z.mp4: "), "{err}");
}

/// A `moov` holding `trak/mdia/minf/stbl/BOX` with `body` as the table box's content.
#[cfg(feature = "h264")]
fn moov_with(kind: &[u8; 4], body: &[u8]) -> Vec<u8> {
    let mut b = [&(8 + body.len() as u32).to_be_bytes()[..], kind, body].concat();
    for parent in [b"stbl", b"minf", b"mdia", b"trak", b"moov"] {
        b = [&(8 + b.len() as u32).to_be_bytes()[..], parent, &b].concat();
    }
    let ftyp = [&[0, 0, 0, 16][..], b"ftypisom", &[0, 0, 0, 0]].concat();
    [ftyp, b].concat()
}

#[cfg(feature = "h264")]
#[test]
fn absurd_table_counts_are_refused_naming_the_box() {
    let count = [0xff_u8; 4];
    for (kind, body) in [
        (b"stts", [&[0u8; 4][..], &count].concat()),
        (b"stsz", [&[0u8; 8][..], &count].concat()),
        (b"stco", [&[0u8; 4][..], &count].concat()),
        (b"co64", [&[0u8; 4][..], &count].concat()),
        (b"stsc", [&[0u8; 4][..], &count].concat()),
        (b"ctts", [&[0u8; 4][..], &count].concat()),
        (b"stss", [&[0u8; 4][..], &count].concat()),
        (b"stsd", [&[0u8; 4][..], &count].concat()),
    ] {
        let (_dir, path) = file("counts.mp4", &moov_with(kind, &body));
        let msg = open_within(&path).unwrap_err().to_string();
        let name = std::str::from_utf8(kind).unwrap();
        assert!(
            msg.contains(&path) && msg.contains(name) && msg.contains("4294967295 entries"),
            "{name}: {msg}"
        );
    }
}

#[cfg(feature = "h264")]
#[test]
fn every_truncation_of_a_small_header_ends_in_an_error() {
    let full = moov_with(b"stts", &[0u8; 8]);
    for cut in 0..full.len() {
        let (_dir, path) = file("cut.mp4", &full[..cut]);
        let err = open_within(&path).unwrap_err();
        assert!(err.to_string().contains(&path), "{cut}: {err}");
    }
}

/// A 4x2 4:2:0 Y4M with `frames` grey frames.
fn y4m(frames: usize) -> Vec<u8> {
    let mut b = b"YUV4MPEG2 W4 H2 F25:1 C420jpeg\n".to_vec();
    for _ in 0..frames {
        b.extend_from_slice(b"FRAME\n");
        b.extend_from_slice(&[128; 8 + 2 + 2]);
    }
    b
}

#[test]
fn a_y4m_named_mp4_is_read_as_y4m() {
    // Was: "truncated: no moov box; the file ends inside the ...".
    let (_dir, path) = file("really_y4m.mp4", &y4m(3));
    assert_eq!(open_within(&path).unwrap(), SourceKind::Y4m);
    let mut src = open_source(&path).unwrap();
    let mut n = 0;
    while src.next_frame().unwrap().is_some() {
        n += 1;
    }
    assert_eq!(n, 3);
}

#[cfg(feature = "h264")]
#[test]
fn an_mp4_named_y4m_is_read_as_mp4() {
    let (_dir, path) = file(
        "really_mp4.y4m",
        b"\x00\x00\x00\x10moov\x00\x00\x00\x00\x00\x00\x00\x00",
    );
    let msg = open_within(&path).unwrap_err().to_string();
    assert!(
        msg.contains("an MP4/MOV video although it is named .y4m")
            && msg.contains("unknown sized box"),
        "{msg}"
    );
}

#[test]
fn a_png_named_mp4_says_what_it_is() {
    let (_dir, path) = file("picture.mp4", b"\x89PNG\r\n\x1a\n\0\0\0\0garbage");
    let msg = open_within(&path).unwrap_err().to_string();
    assert!(
        msg.contains(&path) && msg.contains("a PNG image although it is named .mp4"),
        "{msg}"
    );
}

#[test]
fn y4m_header_words_starting_with_non_ascii_do_not_panic() {
    // Found by the y4m fuzz target: the lossy text of 0xff is U+FFFD (3 bytes), which the tag
    // split at byte 1 cut in the middle.
    let mut b = b"YUV4MPEG2 W4 H2 \xff\xfe C420\n".to_vec();
    b.extend_from_slice(&y4m(1)[31..]);
    let mut src = Y4mSource::from_bytes("odd.y4m", b).unwrap();
    assert!(src.next_frame().unwrap().is_some());
}

#[test]
fn a_y4m_declaring_a_huge_frame_in_a_short_file_is_truncated() {
    let b = b"YUV4MPEG2 W16384 H16384 C444\nFRAME\n0123456789".to_vec();
    let mut src = Y4mSource::from_bytes("huge.y4m", b).unwrap();
    let err = src.next_frame().unwrap_err();
    assert!(matches!(err, DecodeError::Truncated { .. }), "{err:?}");
    assert!(
        err.to_string()
            .contains("frame 0 has 10 of 805306368 bytes"),
        "{err}"
    );
}

#[cfg(feature = "h264")]
#[test]
fn a_64_bit_box_size_reaching_the_end_of_the_address_space_is_an_error() {
    // Found by the mp4 fuzz target (crash-8a4d80b1...): a large-size box of 2^64 - 1 bytes took
    // the box scan's position to u64::MAX, and `pos + 8` overflowed.
    let mut bytes = b"\x00\x00\x00\x0143333".to_vec();
    bytes.truncate(8);
    bytes.extend_from_slice(&[0xff; 68]);
    let err = within(10, move || {
        roadwatch_io::source::Mp4Source::from_bytes("big.mp4", bytes).map(|_| ())
    })
    .unwrap_err();
    assert!(err.to_string().starts_with("big.mp4: "), "{err}");
}

#[cfg(feature = "h264")]
#[test]
fn a_box_inside_a_sample_entry_larger_than_the_entry_is_refused_before_allocating() {
    // Found by the mp4 fuzz target (oom-eab6e3b0..., 2026-12-20, a 1,335-byte file): an `avcC`
    // box inside the `avc1` sample entry declaring 4,278,190,032 bytes made mp4parse reserve
    // 4.3 GB before reading it. Child boxes of sample entries are now checked against their entry.
    for (entry, fields, child) in [
        (b"avc1", 78, b"avcC"),
        (b"mp4v", 78, b"esds"),
        (b"mp4a", 28, b"esds"),
    ] {
        let huge = [&0xfeff_ffd0_u32.to_be_bytes()[..], child, &[0u8; 16]].concat();
        let body = [&vec![0u8; fields][..], &huge].concat();
        let sample_entry = [&(8 + body.len() as u32).to_be_bytes()[..], entry, &body].concat();
        let stsd = [&[0u8, 0, 0, 0, 0, 0, 0, 1][..], &sample_entry].concat();
        let (_dir, path) = file("entry.mp4", &moov_with(b"stsd", &stsd));
        let msg = open_within(&path).unwrap_err().to_string();
        let (entry, child) = (
            std::str::from_utf8(entry).unwrap(),
            std::str::from_utf8(child).unwrap(),
        );
        assert!(
            msg.contains(&path) && msg.contains(child) && msg.contains("declares 4278190032 bytes"),
            "{entry}/{child}: {msg}"
        );
    }
}

#[cfg(feature = "h264")]
#[test]
fn a_data_box_of_a_metadata_item_larger_than_the_item_is_refused_before_allocating() {
    // Found by the mp4 fuzz target (oom-307739bd..., 2026-12-20): a `data` box inside an `ilst`
    // item under `moov/udta/meta` declaring 4,294,770,709 bytes made mp4parse reserve 4.3 GB.
    let data = [&0xfffd_0015_u32.to_be_bytes()[..], b"data", &[0u8; 16]].concat();
    let item = [
        &(8 + data.len() as u32).to_be_bytes()[..],
        b"\xa9too",
        &data,
    ]
    .concat();
    let ilst = [&(8 + item.len() as u32).to_be_bytes()[..], b"ilst", &item].concat();
    let hdlr = [
        &[0u8, 0, 0, 33][..],
        b"hdlr",
        &[0u8; 8],
        b"mdir",
        &[0u8; 13],
    ]
    .concat();
    let meta_body = [&[0u8; 4][..], &hdlr, &ilst].concat();
    let meta = [
        &(8 + meta_body.len() as u32).to_be_bytes()[..],
        b"meta",
        &meta_body,
    ]
    .concat();
    let udta = [&(8 + meta.len() as u32).to_be_bytes()[..], b"udta", &meta].concat();
    let moov = [&(8 + udta.len() as u32).to_be_bytes()[..], b"moov", &udta].concat();
    let ftyp = [&[0, 0, 0, 16][..], b"ftypisom", &[0, 0, 0, 0]].concat();
    let (_dir, path) = file("meta.mp4", &[ftyp, moov].concat());
    let msg = open_within(&path).unwrap_err().to_string();
    assert!(
        msg.contains(&path) && msg.contains("data") && msg.contains("declares 4294770709 bytes"),
        "{msg}"
    );
}
