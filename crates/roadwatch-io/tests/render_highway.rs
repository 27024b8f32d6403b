//! The renderers on the real CDnet highway frames: annotated frames with the ground-truth mask, an
//! MP4 of them that decodes back, and a report. Needs `cdnet/highway` of the shared data
//! (`roadwatch_testkit::shared_data`): skipped when it is absent, failed under `CI=true`.
//!
//! Set `ROADWATCH_RENDER_OUT=/some/dir` to keep the outputs for viewing.
#![cfg(all(feature = "render", feature = "report"))]

use roadwatch::count::CountingLine;
use roadwatch::frame::{Mask, RgbFrame};
use roadwatch::object::BBox;
use roadwatch::records::{Crossing, FrameReport, ObjectRecord};
use roadwatch_io::render::{Annotator, FrameWriter, Mp4Writer, PngSequenceWriter};
use roadwatch_io::report::{ReportData, write_report};
use std::path::{Path, PathBuf};

const FIRST: u32 = 600;
const FRAMES: u32 = 90;
const LINE_Y: f32 = 150.0;

fn load_rgb(path: &Path) -> RgbFrame {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e} (is shared/data there?)", path.display()))
        .to_rgb8();
    let (w, h) = img.dimensions();
    RgbFrame::from_raw(w, h, img.into_raw()).expect("rgb size")
}

fn load_mask(path: &Path) -> Mask {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_luma8();
    let (w, h) = img.dimensions();
    Mask::from_raw(
        w,
        h,
        img.into_raw()
            .into_iter()
            .map(|v| u8::from(v == 255))
            .collect(),
    )
    .expect("mask size")
}

/// Bounding box and centroid of the mask's foreground in the left (`x < 160`) or right half.
fn blob(mask: &Mask, right: bool) -> Option<(BBox, (f32, f32), u32)> {
    let (mut x0, mut y0, mut x1, mut y1, mut n, mut sx, mut sy) =
        (u32::MAX, u32::MAX, 0, 0, 0u32, 0.0, 0.0);
    for y in 0..mask.height() {
        for x in 0..mask.width() {
            if mask.get(x, y) == 1 && (x >= 160) == right {
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
                n += 1;
                sx += x as f32;
                sy += y as f32;
            }
        }
    }
    (n >= 30).then(|| {
        let b = BBox {
            x: x0,
            y: y0,
            width: x1 - x0 + 1,
            height: y1 - y0 + 1,
        };
        (b, (sx / n as f32, sy / n as f32), n)
    })
}

fn out_dir(tmp: &Path) -> PathBuf {
    match std::env::var_os("ROADWATCH_RENDER_OUT") {
        Some(d) => PathBuf::from(d),
        None => tmp.to_path_buf(),
    }
}

#[test]
fn highway_annotated_video_and_report() {
    let Some(data) = roadwatch_testkit::shared_data::require(
        "highway_annotated_video_and_report",
        "cdnet/highway",
    ) else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = out_dir(tmp.path());
    let background = load_rgb(&data.join("input/in000001.jpg"));
    let line = CountingLine {
        name: "L1".into(),
        start: [20.0, LINE_Y],
        end: [300.0, LINE_Y],
        lanes: vec![0.5],
        directions: ["down".into(), "up".into()],
    };
    let mut annotator = Annotator::new(vec![line.clone()], 15);
    let (ow, oh) = annotator.output_size(320, 240);
    assert_eq!((ow, oh), (960, 240));
    let mut mp4 = Mp4Writer::create(out.join("highway_annotated.mp4"), ow, oh, 30.0).expect("mp4");
    let mut pngs = PngSequenceWriter::new(out.join("frames")).expect("png dir");
    let mut annotated = Vec::new();
    let mut paths: Vec<(u64, Vec<(f32, f32)>)> = vec![(1, vec![]), (2, vec![])];
    let mut crossings = Vec::new();
    let mut last_y = [f32::NAN; 2];
    for k in 0..FRAMES {
        let n = FIRST + k;
        let frame = load_rgb(&data.join(format!("input/in{n:06}.jpg")));
        let mask = load_mask(&data.join(format!("groundtruth/gt{n:06}.png")));
        let mut report = FrameReport::default();
        report.meta.index = n as u64 - 1;
        report.meta.pts_seconds = report.meta.index as f64 / 30.0;
        for (side, track_id) in [(false, 1u64), (true, 2u64)] {
            if let Some((bbox, centroid, area)) = blob(&mask, side) {
                let t = (track_id - 1) as usize;
                let prev = last_y[t];
                if prev.is_finite() && (prev - LINE_Y).signum() != (centroid.1 - LINE_Y).signum() {
                    let c = Crossing {
                        track_id,
                        line: "L1".into(),
                        lane: u32::from(side),
                        direction: if centroid.1 > prev { "down" } else { "up" }.into(),
                        frame: report.meta.index,
                        pts_seconds: report.meta.pts_seconds,
                    };
                    report.crossings.push(c.clone());
                    crossings.push(c);
                }
                last_y[t] = centroid.1;
                paths[t].1.push(centroid);
                report.objects.push(ObjectRecord {
                    index: report.objects.len() as u32,
                    track_id,
                    bbox,
                    centroid,
                    area_px: area,
                    mean_rgb: [0.0; 3],
                });
            }
        }
        let a = annotator
            .annotate(&frame, &background, &mask, &report)
            .expect("sizes agree");
        assert_eq!(a.size(), (960, 240));
        // The input panel is the input wherever nothing is drawn, e.g. the bottom-right corner.
        assert_eq!(a.pixel(318, 238), frame.pixel(318, 238));
        assert_eq!(a.pixel(320 + 300, 5), background.pixel(300, 5));
        mp4.write(&a).expect("encode");
        pngs.write(&a).expect("png");
        annotated.push(a);
    }
    mp4.finish().expect("finish mp4");
    pngs.finish().expect("finish pngs");
    let counted: u64 = annotator.counts().iter().flat_map(|c| c.iter()).sum();
    assert_eq!(counted, crossings.len() as u64);

    // Decode the MP4 back with the same length-prefixed -> Annex-B path a player uses.
    let file = std::fs::File::open(out.join("highway_annotated.mp4")).expect("open");
    let size = file.metadata().expect("meta").len();
    let mut reader =
        mp4::Mp4Reader::read_header(std::io::BufReader::new(file), size).expect("header");
    let (&tid, track) = reader.tracks().iter().next().expect("track");
    assert_eq!((track.width(), track.height()), (960, 240));
    let mut stream = Vec::new();
    for ps in [
        track.sequence_parameter_set().expect("sps"),
        track.picture_parameter_set().expect("pps"),
    ] {
        stream.extend_from_slice(&[0, 0, 0, 1]);
        stream.extend_from_slice(ps);
    }
    let count = reader.sample_count(tid).expect("count");
    assert_eq!(count, FRAMES);
    let mut decoder = openh264::decoder::Decoder::new().expect("decoder");
    let mut decoded = 0usize;
    let mut rgb = vec![0u8; 960 * 240 * 3];
    for id in 1..=count {
        let s = reader.read_sample(tid, id).expect("read").expect("sample");
        let mut i = 0;
        while i < s.bytes.len() {
            let n = u32::from_be_bytes([s.bytes[i], s.bytes[i + 1], s.bytes[i + 2], s.bytes[i + 3]])
                as usize;
            stream.extend_from_slice(&[0, 0, 0, 1]);
            stream.extend_from_slice(&s.bytes[i + 4..i + 4 + n]);
            i += 4 + n;
        }
        if let Some(yuv) = decoder.decode(&stream).expect("decode") {
            yuv.write_rgb8(&mut rgb);
            let want = annotated[decoded].as_raw();
            let err: u64 = rgb
                .iter()
                .zip(want)
                .map(|(&a, &b)| (a as i32 - b as i32).unsigned_abs() as u64)
                .sum();
            let mean = err as f64 / rgb.len() as f64;
            assert!(mean < 8.0, "frame {decoded}: mean abs error {mean}");
            decoded += 1;
        }
        stream.clear();
    }
    assert_eq!(decoded, FRAMES as usize);

    let mut data = ReportData::new("CDnet highway, frames 600-689", 320, 240);
    data.background = Some(background);
    data.lines = vec![line];
    data.crossings = crossings;
    data.track_paths = paths;
    // Times are from the start of the sequence, which the report covers from 0 s.
    data.duration_s = (FIRST - 1 + FRAMES) as f64 / 30.0;
    data.interval_s = 2.0;
    let files = write_report(&data, &out.join("report")).expect("report");
    assert!(image::open(&files.trajectories_png).is_ok());
}
