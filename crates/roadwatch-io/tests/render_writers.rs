//! The frame writers: a PNG sequence reads back exactly; an MP4 decodes back (mp4 reader +
//! OpenH264 decoder) to the same number of frames, the same size and close pixels.
#![cfg(feature = "render")]

use openh264::decoder::Decoder;
use openh264::formats::YUVSource;
use roadwatch::frame::RgbFrame;
use roadwatch_io::render::{FrameWriter, Mp4Writer, PngSequenceWriter, RenderError};
use std::io::BufReader;

/// A smooth gradient with a square moving 3 px per frame.
fn synthetic(width: u32, height: u32, i: u32) -> RgbFrame {
    let mut f = RgbFrame::new(width, height);
    for y in 0..height {
        for x in 0..width {
            let mut rgb = [
                (40 + x * 150 / width) as u8,
                (60 + y * 120 / height) as u8,
                (90 + (x + y) * 60 / (width + height)) as u8,
            ];
            let sx = 10 + 3 * i;
            if (sx..sx + 24).contains(&x) && (30..54).contains(&y) {
                rgb = [220, 40, 30];
            }
            f.put_pixel(x, y, rgb);
        }
    }
    f
}

fn mean_abs_diff(a: &[u8], b: &[u8]) -> f64 {
    assert_eq!(a.len(), b.len());
    let sum: u64 = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| (x as i32 - y as i32).unsigned_abs() as u64)
        .sum();
    sum as f64 / a.len() as f64
}

#[test]
fn png_sequence_reads_back_exactly() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut w = PngSequenceWriter::new(dir.path().join("frames")).expect("create dir");
    let frames: Vec<RgbFrame> = (0..3).map(|i| synthetic(40, 70, i)).collect();
    for f in &frames {
        w.write(f).expect("write png");
    }
    w.finish().expect("finish");
    assert!(matches!(
        w.write(&frames[0]),
        Err(RenderError::Finished { .. })
    ));
    for (i, f) in frames.iter().enumerate() {
        let path = dir
            .path()
            .join("frames")
            .join(format!("frame{:06}.png", i + 1));
        let img = image::open(&path).expect("valid png").to_rgb8();
        assert_eq!(img.dimensions(), (40, 70));
        assert_eq!(img.as_raw(), f.as_raw(), "frame {}", i + 1);
    }
    assert!(!dir.path().join("frames").join("frame000004.png").exists());
}

/// Length-prefixed (4-byte) NAL units to Annex-B.
fn to_annexb(sample: &[u8], out: &mut Vec<u8>) {
    let mut i = 0;
    while i + 4 <= sample.len() {
        let n =
            u32::from_be_bytes([sample[i], sample[i + 1], sample[i + 2], sample[i + 3]]) as usize;
        i += 4;
        out.extend_from_slice(&[0, 0, 0, 1]);
        out.extend_from_slice(&sample[i..i + n]);
        i += n;
    }
    assert_eq!(
        i,
        sample.len(),
        "sample is not a sequence of length-prefixed NAL units"
    );
}

fn decode_mp4(path: &std::path::Path) -> (u32, u32, f64, Vec<Vec<u8>>) {
    let file = std::fs::File::open(path).expect("open mp4");
    let size = file.metadata().expect("metadata").len();
    let mut reader = mp4::Mp4Reader::read_header(BufReader::new(file), size).expect("mp4 header");
    let (track_id, track) = reader
        .tracks()
        .iter()
        .find(|(_, t)| t.media_type().ok() == Some(mp4::MediaType::H264))
        .map(|(&id, t)| (id, t))
        .expect("an H.264 track");
    let (tw, th) = (track.width() as u32, track.height() as u32);
    let fps = track.frame_rate();
    let mut annexb = Vec::new();
    annexb.extend_from_slice(&[0, 0, 0, 1]);
    annexb.extend_from_slice(track.sequence_parameter_set().expect("sps"));
    annexb.extend_from_slice(&[0, 0, 0, 1]);
    annexb.extend_from_slice(track.picture_parameter_set().expect("pps"));
    let count = reader.sample_count(track_id).expect("sample count");
    let mut decoder = Decoder::new().expect("decoder");
    let mut frames = Vec::new();
    let keep = |yuv: &openh264::decoder::DecodedYUV<'_>, frames: &mut Vec<Vec<u8>>| {
        let (w, h) = yuv.dimensions();
        assert_eq!((w as u32, h as u32), (tw, th), "decoded size");
        let mut rgb = vec![0u8; w * h * 3];
        yuv.write_rgb8(&mut rgb);
        frames.push(rgb);
    };
    for id in 1..=count {
        let sample = reader
            .read_sample(track_id, id)
            .expect("read sample")
            .expect("sample exists");
        to_annexb(&sample.bytes, &mut annexb);
        if let Some(yuv) = decoder.decode(&annexb).expect("decode") {
            keep(&yuv, &mut frames);
        }
        annexb.clear();
    }
    for yuv in decoder.flush_remaining().expect("flush") {
        keep(&yuv, &mut frames);
    }
    (tw, th, fps, frames)
}

#[test]
fn mp4_decodes_back_to_the_same_frames() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("out.mp4");
    // 120 rows is not a multiple of 16: the SPS must crop.
    let (w, h, n) = (160u32, 120u32, 30u32);
    let frames: Vec<RgbFrame> = (0..n).map(|i| synthetic(w, h, i)).collect();
    let mut writer = Mp4Writer::create(&path, w, h, 25.0).expect("create mp4");
    for f in &frames {
        writer.write(f).expect("encode");
    }
    writer.finish().expect("finish");
    assert!(matches!(
        writer.write(&frames[0]),
        Err(RenderError::Finished { .. })
    ));

    let (tw, th, fps, decoded) = decode_mp4(&path);
    assert_eq!((tw, th), (w, h));
    assert!((fps - 25.0).abs() < 0.01, "fps {fps}");
    assert_eq!(decoded.len(), n as usize);
    for (i, d) in decoded.iter().enumerate() {
        let own = mean_abs_diff(d, frames[i].as_raw());
        assert!(own < 6.0, "frame {i}: mean abs error {own}");
        // Each decoded frame is nearer its own input than its neighbours' (order, no drops).
        for j in [i.wrapping_sub(2), i + 2] {
            if let Some(other) = frames.get(j) {
                assert!(own < mean_abs_diff(d, other.as_raw()), "frame {i} vs {j}");
            }
        }
    }
}

#[test]
fn mp4_errors_name_the_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("sized.mp4");
    let mut writer = Mp4Writer::create(&path, 32, 32, 30.0).expect("create mp4");
    let err = writer
        .write(&RgbFrame::new(16, 16))
        .expect_err("wrong size");
    assert!(matches!(err, RenderError::FrameSize { .. }));
    assert!(err.to_string().contains("sized.mp4"), "{err}");
    let err = Mp4Writer::create(dir.path().join("no/such/dir/x.mp4"), 32, 32, 30.0)
        .expect_err("missing folder");
    assert!(err.to_string().contains("x.mp4"), "{err}");
}
