//! YUV4MPEG2 round trip on generated files.

use std::io::Write;

use roadwatch_io::source::{DecodeError, FrameSource, SourceKind, open_source};

/// Limited-range BT.601 RGB -> Y'CbCr, the textbook formula (independent of the decoder's code).
fn to_yuv(rgb: [u8; 3]) -> [f64; 3] {
    let [r, g, b] = rgb.map(f64::from);
    let y = 0.299 * r + 0.587 * g + 0.114 * b;
    let cb = (b - y) / 1.772;
    let cr = (r - y) / 1.402;
    [
        16.0 + y * 219.0 / 255.0,
        128.0 + cb * 224.0 / 255.0,
        128.0 + cr * 224.0 / 255.0,
    ]
}

fn pattern(w: u32, h: u32, t: u32) -> Vec<[u8; 3]> {
    let mut v = Vec::new();
    for y in 0..h {
        for x in 0..w {
            // Smooth so that 4:2:0 subsampling loses little.
            v.push([
                (x * 4 + t * 7) as u8,
                (y * 5 + 20) as u8,
                (200 - x - y) as u8,
            ]);
        }
    }
    v
}

/// Writes a Y4M file: 4:4:4 when `c444`, else 4:2:0 with 2x2 averaged chroma.
fn write_y4m(path: &std::path::Path, w: u32, h: u32, frames: u32, c444: bool, cut_last: usize) {
    let mut out = Vec::new();
    let colour = if c444 { "C444" } else { "C420jpeg" };
    writeln!(
        out,
        "YUV4MPEG2 W{w} H{h} F30000:1001 It A1:1 {colour} XYSCSS=420JPEG"
    )
    .unwrap();
    for t in 0..frames {
        out.extend_from_slice(b"FRAME\n");
        let yuv: Vec<[f64; 3]> = pattern(w, h, t).into_iter().map(to_yuv).collect();
        let at = |x: u32, y: u32| yuv[(y * w + x) as usize];
        out.extend(yuv.iter().map(|p| p[0].round() as u8));
        for c in 1..3 {
            if c444 {
                out.extend(yuv.iter().map(|p| p[c].round() as u8));
            } else {
                for y in (0..h).step_by(2) {
                    for x in (0..w).step_by(2) {
                        let s =
                            at(x, y)[c] + at(x + 1, y)[c] + at(x, y + 1)[c] + at(x + 1, y + 1)[c];
                        out.push((s / 4.0).round() as u8);
                    }
                }
            }
        }
    }
    out.truncate(out.len() - cut_last);
    std::fs::write(path, out).unwrap();
}

fn max_and_mean_diff(a: &[u8], b: &[[u8; 3]]) -> (u8, f64) {
    let flat: Vec<u8> = b.iter().flatten().copied().collect();
    let max = a
        .iter()
        .zip(&flat)
        .map(|(x, y)| x.abs_diff(*y))
        .max()
        .unwrap();
    let mean = a
        .iter()
        .zip(&flat)
        .map(|(x, y)| f64::from(x.abs_diff(*y)))
        .sum::<f64>()
        / a.len() as f64;
    (max, mean)
}

#[test]
fn y4m_444_round_trip_is_nearly_exact() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("clip.y4m");
    write_y4m(&p, 24, 16, 3, true, 0);
    let mut src = open_source(&p.to_string_lossy()).unwrap();
    let info = src.info().clone();
    assert_eq!(info.kind, SourceKind::Y4m);
    assert_eq!(
        (info.width, info.height, info.frame_count),
        (24, 16, Some(3))
    );
    assert!((info.fps.unwrap() - 29.97).abs() < 0.01);
    for t in 0..3 {
        let f = src.next_frame().unwrap().unwrap();
        assert_eq!(f.meta.index, u64::from(t));
        assert!((f.meta.pts_seconds - f64::from(t) * 1001.0 / 30000.0).abs() < 1e-9);
        let (max, _) = max_and_mean_diff(f.image.as_raw(), &pattern(24, 16, t));
        // Rounding Y'CbCr to 8 bits and back costs at most a couple of levels.
        assert!(max <= 2, "frame {t}: max diff {max}");
    }
    assert!(src.next_frame().unwrap().is_none());
}

#[test]
fn y4m_420_round_trip_is_close() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("clip420.y4m");
    write_y4m(&p, 32, 20, 2, false, 0);
    let mut src = open_source(&p.to_string_lossy()).unwrap();
    for t in 0..2 {
        let f = src.next_frame().unwrap().unwrap();
        let (max, mean) = max_and_mean_diff(f.image.as_raw(), &pattern(32, 20, t));
        assert!(max <= 8 && mean < 2.0, "frame {t}: max {max}, mean {mean}");
    }
    assert!(src.next_frame().unwrap().is_none());
}

#[test]
fn truncated_last_frame_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cut.y4m");
    write_y4m(&p, 8, 8, 3, false, 10);
    let path = p.to_string_lossy().into_owned();
    let mut src = open_source(&path).unwrap();
    assert_eq!(src.info().frame_count, None);
    assert!(src.next_frame().unwrap().is_some());
    assert!(src.next_frame().unwrap().is_some());
    match src.next_frame() {
        Err(e @ DecodeError::Truncated { .. }) => assert!(e.to_string().contains(&path), "{e}"),
        other => panic!("expected Truncated, got {other:?}"),
    }
    assert!(src.next_frame().unwrap().is_none());
}

#[test]
fn unsupported_colour_space_and_bad_signature() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("deep.y4m");
    std::fs::write(&p, b"YUV4MPEG2 W8 H8 F30:1 C420p10\nFRAME\n").unwrap();
    assert!(matches!(
        open_source(&p.to_string_lossy()),
        Err(DecodeError::Unsupported { .. })
    ));
    std::fs::write(&p, b"RIFF nonsense\n").unwrap();
    assert!(matches!(
        open_source(&p.to_string_lossy()),
        Err(DecodeError::Unsupported { .. })
    ));
    std::fs::write(&p, b"YUV4MPEG2 W100000 H100000 F30:1\nFRAME\n").unwrap();
    assert!(matches!(
        open_source(&p.to_string_lossy()),
        Err(DecodeError::Unsupported { .. })
    ));
}

#[test]
fn mono_y4m_is_grey() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mono.y4m");
    let mut data = b"YUV4MPEG2 W2 H1 F25:1 Cmono\nFRAME\n".to_vec();
    data.extend([16u8, 235]);
    std::fs::write(&p, data).unwrap();
    let mut src = open_source(&p.to_string_lossy()).unwrap();
    let f = src.next_frame().unwrap().unwrap();
    assert_eq!(f.image.as_raw(), &[0, 0, 0, 255, 255, 255]);
}
