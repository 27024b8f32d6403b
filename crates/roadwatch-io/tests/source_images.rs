//! Image-folder sources: natural order, CDnet layout, corrupt frames, size changes, empty folders.

use std::path::Path;

use image::{Rgb, RgbImage};
use roadwatch_io::source::{
    DecodeError, FrameSource, ImageSequence, SourceKind, SourceOptions, open_source,
    open_source_with,
};
use roadwatch_testkit::shared_data;

fn solid(w: u32, h: u32, v: u8) -> RgbImage {
    RgbImage::from_pixel(w, h, Rgb([v, 255 - v, v / 2]))
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

#[test]
fn frames_come_in_natural_order_with_pts_from_fps() {
    let dir = tempfile::tempdir().unwrap();
    // Written out of order; values tell the expected position.
    for (name, v) in [
        ("in10.png", 3u8),
        ("in2.png", 1),
        ("in1.png", 0),
        ("in3.bmp", 2),
        ("notes.txt", 99),
    ] {
        let p = dir.path().join(name);
        if name.ends_with(".txt") {
            std::fs::write(p, b"ignored").unwrap();
        } else {
            solid(4, 3, v * 10).save(p).unwrap();
        }
    }
    let mut src = open_source_with(&s(dir.path()), &SourceOptions { image_fps: 25.0 }).unwrap();
    let info = src.info().clone();
    assert_eq!(info.kind, SourceKind::ImageSequence);
    assert_eq!(
        (info.width, info.height, info.frame_count, info.fps),
        (4, 3, Some(4), Some(25.0))
    );
    for i in 0..4u64 {
        let f = src.next_frame().unwrap().unwrap();
        assert_eq!(f.meta.index, i);
        assert!((f.meta.pts_seconds - i as f64 / 25.0).abs() < 1e-12);
        assert_eq!(
            f.image.pixel(1, 1),
            [i as u8 * 10, 255 - i as u8 * 10, i as u8 * 5]
        );
    }
    assert!(src.next_frame().unwrap().is_none());
    assert!(src.next_frame().unwrap().is_none());
}

#[test]
fn default_fps_is_30() {
    let dir = tempfile::tempdir().unwrap();
    solid(2, 2, 0).save(dir.path().join("a1.png")).unwrap();
    solid(2, 2, 0).save(dir.path().join("a2.png")).unwrap();
    let mut src = ImageSequence::open(&s(dir.path()), None).unwrap();
    assert_eq!(src.info().fps, Some(30.0));
    src.next_frame().unwrap();
    let f = src.next_frame().unwrap().unwrap();
    assert!((f.meta.pts_seconds - 1.0 / 30.0).abs() < 1e-12);
}

#[test]
fn cdnet_layout_reads_the_input_folder() {
    let Some(root) = shared_data::require("cdnet_layout_reads_the_input_folder", "cdnet/highway")
    else {
        return;
    };
    assert!(
        root.join("input").is_dir(),
        "test data missing: {}",
        root.display()
    );
    let mut src = open_source(&s(&root)).unwrap();
    assert_eq!(src.info().frame_count, Some(1700));
    assert_eq!((src.info().width, src.info().height), (320, 240));
    let f0 = src.next_frame().unwrap().unwrap();
    let want = image::open(root.join("input/in000001.jpg"))
        .unwrap()
        .into_rgb8();
    assert_eq!(f0.image.as_raw(), want.as_raw());
    let f1 = src.next_frame().unwrap().unwrap();
    let want = image::open(root.join("input/in000002.jpg"))
        .unwrap()
        .into_rgb8();
    assert_eq!(f1.image.as_raw(), want.as_raw());
}

#[test]
fn corrupt_jpeg_in_the_middle_is_recoverable() {
    let dir = tempfile::tempdir().unwrap();
    for i in 1..=5u8 {
        let p = dir.path().join(format!("in{i:06}.jpg"));
        if i == 3 {
            std::fs::write(&p, b"\xff\xd8\xff\xe0 this is not a JPEG").unwrap();
        } else {
            solid(16, 8, i * 40).save(&p).unwrap();
        }
    }
    let mut src = open_source(&s(dir.path())).unwrap();
    let mut got = Vec::new();
    let mut errors = Vec::new();
    loop {
        match src.next_frame() {
            Ok(Some(f)) => got.push(f.meta.index),
            Ok(None) => break,
            Err(e) => {
                assert!(e.is_recoverable(), "{e}");
                assert!(e.to_string().contains("in000003.jpg"), "{e}");
                assert!(
                    matches!(e, DecodeError::CorruptFrame { index: 2, .. }),
                    "{e:?}"
                );
                errors.push(e);
            }
        }
    }
    assert_eq!(got, [0, 1, 3, 4]);
    assert_eq!(errors.len(), 1);
}

#[test]
fn size_change_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    solid(8, 6, 0).save(dir.path().join("f1.png")).unwrap();
    solid(8, 6, 0).save(dir.path().join("f2.png")).unwrap();
    solid(6, 8, 0).save(dir.path().join("f3.png")).unwrap();
    let path = s(dir.path());
    let mut src = open_source(&path).unwrap();
    assert!(src.next_frame().unwrap().is_some());
    assert!(src.next_frame().unwrap().is_some());
    match src.next_frame() {
        Err(
            e @ DecodeError::SizeChanged {
                index: 2,
                from: (8, 6),
                to: (6, 8),
                ..
            },
        ) => {
            assert!(!e.is_recoverable());
            assert!(e.to_string().contains(&path));
        }
        other => panic!("expected SizeChanged, got {other:?}"),
    }
    assert!(src.next_frame().unwrap().is_none());
}

#[test]
fn empty_folder_has_no_frames() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("readme.txt"), b"no images").unwrap();
    let path = s(dir.path());
    match open_source(&path) {
        Err(e @ DecodeError::NoFrames { .. }) => assert!(e.to_string().contains(&path)),
        other => panic!(
            "expected NoFrames, got {:?}",
            other.map(|s| s.info().clone())
        ),
    }
}

#[test]
fn missing_input_names_it() {
    for input in [
        "/nonexistent/roadwatch/frames",
        "/nonexistent/roadwatch/clip.mp4",
        "/nonexistent/a.y4m",
        "/nonexistent/a.avi",
    ] {
        match open_source(input) {
            Err(e @ DecodeError::NotFound { .. }) => assert!(e.to_string().contains(input)),
            other => panic!(
                "{input}: expected NotFound, got {:?}",
                other.map(|s| s.info().clone())
            ),
        }
    }
}
