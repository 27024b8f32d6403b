//! The annotated frame: size, panels, and the colours of boxes, trails, lines and mask at known
//! pixels.
#![cfg(feature = "render")]

use roadwatch::count::CountingLine;
use roadwatch::frame::{Mask, RgbFrame};
use roadwatch::object::BBox;
use roadwatch::records::{Crossing, FrameReport, ObjectRecord};
use roadwatch_io::render::{Annotator, LINE_COLOUR, Layout, MASK_COLOUR, track_colour};

const W: u32 = 64;
const H: u32 = 48;
const INPUT: [u8; 3] = [100, 100, 100];
const BACKGROUND: [u8; 3] = [50, 60, 70];

fn filled(rgb: [u8; 3]) -> RgbFrame {
    let mut f = RgbFrame::new(W, H);
    for px in f.as_raw_mut().chunks_exact_mut(3) {
        px.copy_from_slice(&rgb);
    }
    f
}

fn mask() -> Mask {
    let mut m = Mask::new(W, H);
    for y in 5..10 {
        for x in 30..40 {
            m.set(x, y, 1);
        }
    }
    m
}

fn line() -> CountingLine {
    CountingLine {
        name: "A".into(),
        start: [0.0, 40.0],
        end: [63.0, 40.0],
        lanes: vec![0.5],
        directions: ["down".into(), "up".into()],
    }
}

fn report(index: u64, bbox: BBox, crossings: Vec<Crossing>) -> FrameReport {
    let mut r = FrameReport::default();
    r.meta.index = index;
    r.objects.push(ObjectRecord {
        index: 0,
        track_id: 5,
        bbox,
        centroid: (
            bbox.x as f32 + (bbox.width / 2) as f32,
            bbox.y as f32 + (bbox.height / 2) as f32,
        ),
        area_px: bbox.width * bbox.height,
        mean_rgb: [0.0; 3],
    });
    r.crossings = crossings;
    r
}

fn bbox(x: u32) -> BBox {
    BBox {
        x,
        y: 16,
        width: 12,
        height: 10,
    }
}

#[test]
fn annotate_draws_boxes_lines_trails_and_panels() {
    let mut a = Annotator::new(vec![line()], 8);
    let (input, background, m) = (filled(INPUT), filled(BACKGROUND), mask());
    let mut out = RgbFrame::new(2, 2);
    for (i, x) in [4u32, 7, 10].into_iter().enumerate() {
        a.annotate_into(
            &input,
            &background,
            &m,
            &report(i as u64, bbox(x), vec![]),
            &mut out,
        )
        .expect("sizes agree");
    }
    assert_eq!(out.size(), (3 * W, H));
    let colour = track_colour(5);
    assert_ne!(colour, INPUT);
    // Box outline of the last report: x 10..22, y 16..26.
    assert_eq!(out.pixel(10, 21), colour, "left edge");
    assert_eq!(out.pixel(21, 21), colour, "right edge");
    assert_eq!(out.pixel(15, 25), colour, "bottom edge");
    // Trail through the centroids (10,21), (13,21), (16,21): the segment between the first two.
    assert_eq!(out.pixel(11, 21), colour, "trail");
    assert_eq!(out.pixel(16, 21), colour, "current centroid");
    // Counting line, two pixels thick, away from its label and lane tick.
    assert_eq!(out.pixel(50, 40), LINE_COLOUR);
    assert_eq!(out.pixel(50, 41), LINE_COLOUR);
    assert_eq!(out.pixel(50, 43), INPUT);
    // Lane boundary tick at half the line: x = 31.5, a few pixels above and below.
    assert_eq!(out.pixel(32, 44), LINE_COLOUR);
    // Untouched input.
    assert_eq!(out.pixel(50, 21), INPUT);
    // Background panel.
    assert_eq!(out.pixel(W + 40, 20), BACKGROUND);
    // Mask panel: foreground white, background black, the box drawn again.
    assert_eq!(out.pixel(2 * W + 35, 7), MASK_COLOUR);
    assert_eq!(out.pixel(2 * W + 50, 20), [0, 0, 0]);
    assert_eq!(out.pixel(2 * W + 10, 21), colour);
}

/// A camera that had moved by (3, -2): the input panel's box and line are drawn moved by it,
/// onto the vehicle and the road of the frame; the mask panel, in the background's coordinates,
/// keeps the box where the report has it.
#[test]
fn a_moved_camera_moves_the_overlays_of_the_input_panel_only() {
    let mut a = Annotator::new(vec![line()], 0);
    let (input, background, m) = (filled(INPUT), filled(BACKGROUND), mask());
    a.set_camera_shift((3, -2));
    let out = a
        .annotate(&input, &background, &m, &report(0, bbox(10), vec![]))
        .expect("sizes agree");
    let colour = track_colour(5);
    // Box x 10..22, y 16..26 moved to x 13..25, y 14..24.
    assert_eq!(out.pixel(13, 19), colour, "left edge moved");
    assert_eq!(
        out.pixel(10, 21),
        INPUT,
        "left edge not where the report has it"
    );
    assert_eq!(out.pixel(24, 19), colour, "right edge moved");
    assert_eq!(out.pixel(18, 23), colour, "bottom edge moved");
    // The line at y 40 drawn at y 38 and 39.
    assert_eq!(out.pixel(50, 38), LINE_COLOUR);
    assert_eq!(out.pixel(50, 41), INPUT);
    // The mask panel's box where the report has it.
    assert_eq!(out.pixel(2 * W + 10, 21), colour);
}

#[test]
fn count_labels_change_when_a_crossing_is_reported() {
    let (input, background, m) = (filled(INPUT), filled(BACKGROUND), mask());
    let crossing = Crossing {
        track_id: 5,
        line: "A".into(),
        lane: 1,
        direction: "up".into(),
        frame: 1,
        pts_seconds: 0.04,
    };
    let mut a = Annotator::new(vec![line()], 8);
    let mut b = Annotator::new(vec![line()], 8);
    let first = report(0, bbox(4), vec![]);
    a.annotate(&input, &background, &m, &first)
        .expect("sizes agree");
    b.annotate(&input, &background, &m, &first)
        .expect("sizes agree");
    let out_a = a
        .annotate(&input, &background, &m, &report(1, bbox(7), vec![]))
        .expect("sizes agree");
    let out_b = b
        .annotate(&input, &background, &m, &report(1, bbox(7), vec![crossing]))
        .expect("sizes agree");
    assert_eq!(a.counts(), &[[0, 0]]);
    assert_eq!(b.counts(), &[[0, 1]]);
    // The label sits just above the line (rows 26..40); only there may the frames differ.
    let mut differing_rows = std::collections::BTreeSet::new();
    for y in 0..H {
        for x in 0..3 * W {
            if out_a.pixel(x, y) != out_b.pixel(x, y) {
                differing_rows.insert(y);
            }
        }
    }
    assert!(!differing_rows.is_empty(), "count label did not change");
    assert!(
        differing_rows.iter().all(|&y| (24..40).contains(&y)),
        "rows {differing_rows:?}"
    );
}

#[test]
fn odd_sizes_are_padded_to_even_and_grid_layout_places_the_mask_below() {
    let f = RgbFrame::new(5, 3);
    let m = Mask::new(5, 3);
    let mut a = Annotator::new(vec![], 0);
    let out = a
        .annotate(&f, &f, &m, &FrameReport::default())
        .expect("sizes agree");
    assert_eq!(out.size(), (16, 4));

    let mut g = Annotator::new(vec![line()], 4).with_layout(Layout::Grid);
    let out = g
        .annotate(
            &filled(INPUT),
            &filled(BACKGROUND),
            &mask(),
            &report(0, bbox(4), vec![]),
        )
        .expect("sizes agree");
    assert_eq!(out.size(), (2 * W, 2 * H));
    assert_eq!(out.pixel(35, H + 7), MASK_COLOUR);
    assert_eq!(out.pixel(W + 40, 20), BACKGROUND);
}
