use openh264::decoder::Decoder;
use openh264::encoder::Encoder;
use openh264::formats::{RgbSliceU8, YUVBuffer, YUVSource};

use super::*;

/// `n` frames of a `w x h` scene (a gradient with a square moving right), encoded by openh264:
/// one Annex-B access unit per frame, parameter sets and an IDR in front, P-frames after.
fn encoded(w: usize, h: usize, n: usize) -> Vec<Vec<u8>> {
    let mut encoder = Encoder::new().unwrap();
    (0..n)
        .map(|i| {
            let mut rgb = vec![0u8; w * h * 3];
            for (p, px) in rgb.chunks_exact_mut(3).enumerate() {
                let (x, y) = (p % w, p / w);
                let inside = (x + w - (i * 3) % w) % w < w / 3 && y > h / 4 && y < h / 2;
                px[0] = (x * 255 / w) as u8;
                px[1] = if inside { 230 } else { (y * 255 / h) as u8 };
                px[2] = ((x + y) * 7 % 256) as u8;
            }
            let yuv = YUVBuffer::from_rgb_source(RgbSliceU8::new(&rgb, (w, h)));
            encoder.encode(&yuv).unwrap().to_vec()
        })
        .collect()
}

/// The RGB of every picture the wrapper gives, in output order (a damaged picture may come out
/// with the next access unit), and the calls that reported concealment.
fn decode_all(units: &[Vec<u8>], concealment: Concealment) -> (Vec<Vec<u8>>, u64) {
    let mut dec = H264Decoder::new(concealment).unwrap();
    let (mut pictures, mut concealed) = (Vec::new(), 0);
    for au in units {
        let mut convert = |p: &Planes<'_>| {
            let (w, h) = p.dimensions();
            let mut rgb = vec![0; w * h * 3];
            p.write_rgb8(&mut rgb);
            pictures.push(rgb);
        };
        let Ok(got) = dec.decode(au, &mut convert) else {
            continue;
        };
        concealed += u64::from(got.concealed);
    }
    (pictures, concealed)
}

#[test]
fn clean_streams_convert_exactly_as_openh264_does() {
    // 64: groups of 16 only; 40: groups of 16 and a last 8; 30 and 18: openh264's scalar path.
    for (w, h) in [(64, 48), (40, 32), (30, 20), (18, 16)] {
        let units = encoded(w, h, 5);
        let mut reference = Decoder::new().unwrap();
        let (ours, concealed) = decode_all(&units, Concealment::SliceCopy);
        assert_eq!((ours.len(), concealed), (5, 0), "{w}x{h}");
        for (i, au) in units.iter().enumerate() {
            let yuv = reference.decode(au).unwrap().unwrap();
            let mut want = vec![0; yuv.rgb8_len()];
            yuv.write_rgb8(&mut want);
            assert_eq!(ours[i], want, "{w}x{h} frame {i}");
        }
    }
}

#[test]
fn concealment_keeps_the_pictures_after_a_damaged_one() {
    let mut units = encoded(64, 48, 12);
    // Damage frame 4 (a P-frame): its slice data ends halfway, then garbage.
    let au = &mut units[4];
    let mid = au.len() / 2;
    au.truncate(mid);
    au.extend_from_slice(&[0xff; 8]);
    let (off, off_concealed) = decode_all(&units, Concealment::Off);
    let (on, on_concealed) = decode_all(&units, Concealment::SliceCopy);
    // Without concealment openh264 waits for an IDR that never comes.
    assert_eq!((off.len(), off_concealed), (4, 0));
    // With it, every frame gives a picture; the damaged one and those predicted from it are
    // reported concealed.
    assert_eq!((on.len(), on_concealed), (12, 8));
    // The frames before the damage are the same either way.
    assert_eq!(on[..4], off[..4]);
    let (mv, _) = decode_all(&units, Concealment::SliceMvCopy);
    assert_eq!(mv.len(), 12);
}

#[test]
fn garbage_and_empty_input_give_no_picture_and_no_panic() {
    let mut dec = H264Decoder::new(Concealment::SliceCopy).unwrap();
    let mut seen = None;
    assert_eq!(
        dec.decode(&[], &mut |p| seen = Some(p.dimensions()))
            .map(|d| d.pictures)
            .unwrap_or(0),
        0
    );
    let noise: Vec<u8> = (0..5000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    let mut stream = vec![0, 0, 0, 1];
    stream.extend_from_slice(&noise);
    for _ in 0..3 {
        let _ = dec.decode(&stream, &mut |p| seen = Some(p.dimensions()));
    }
    assert_eq!(
        dec.flush(&mut |p| seen = Some(p.dimensions()))
            .map(|d| d.pictures)
            .unwrap_or(0),
        0
    );
    assert_eq!(seen, None);
    // It still decodes a clean stream afterwards.
    for au in encoded(32, 16, 2) {
        let _ = dec.decode(&au, &mut |p| seen = Some(p.dimensions()));
    }
    assert_eq!(seen, Some((32, 16)));
}

#[test]
fn plane_layouts_are_checked() {
    let i420 = videoFormatI420 as c_int;
    let ok = PlaneLayout::new(320, 240, 352, 176, i420).unwrap();
    assert_eq!(
        (ok.width, ok.height, ok.y_stride, ok.uv_stride),
        (320, 240, 352, 176)
    );
    assert_eq!(ok.y_len, 352 * 239 + 320);
    assert_eq!(ok.uv_len, 176 * 119 + 160);
    // Odd sides round the chroma planes up.
    let odd = PlaneLayout::new(7, 5, 7, 4, i420).unwrap();
    assert_eq!((odd.y_len, odd.uv_len), (7 * 4 + 7, 4 * 2 + 4));
    for (w, h, ys, uvs, f) in [
        (0, 240, 352, 176, i420),
        (320, 0, 352, 176, i420),
        (-320, 240, 352, 176, i420),
        (320, 240, 319, 176, i420),
        (320, 240, 352, 159, i420),
        (320, 240, -352, 176, i420),
        (320, 240, 352, 176, i420 + 1),
        (16_385, 16, 16_400, 8_200, i420),
        (16, 16, c_int::MAX, 8, i420),
    ] {
        assert_eq!(
            PlaneLayout::new(w, h, ys, uvs, f),
            None,
            "{w}x{h} {ys}/{uvs} {f}"
        );
    }
}

#[test]
fn failure_states_read_as_words() {
    assert_eq!(
        DecodeFailure(4 | 32).to_string(),
        "bitstream error, data error concealed, openh264 status 36"
    );
    assert_eq!(state_words(0x4000), "out of memory, openh264 status 16384");
    assert_eq!(state_words(1), "openh264 status 1");
}
