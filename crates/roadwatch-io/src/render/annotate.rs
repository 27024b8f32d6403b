//! The annotated frame of the paper's Fig. 4: the input with every vehicle's box, track id and
//! recent trail and the counting lines with their running counts, beside the current background and
//! the foreground mask.

use super::RenderError;
use super::draw::{Canvas, GlyphCache};
use ab_glyph::FontRef;
use roadwatch::count::CountingLine;
use roadwatch::frame::{Mask, RgbFrame, check_same_size};
use roadwatch::records::FrameReport;
use std::collections::{HashMap, VecDeque};
use std::fmt::Write as _;

/// Colour of the counting lines and their labels (yellow; roadwatch choice: not in the track palette).
pub const LINE_COLOUR: [u8; 3] = [255, 255, 0];
/// Colour of foreground pixels in the mask panel (white; background pixels are black).
pub const MASK_COLOUR: [u8; 3] = [255, 255, 255];
/// Colour of the frame number and panel names.
pub const TEXT_COLOUR: [u8; 3] = [255, 255, 255];
/// Smallest text size in pixels; text is `height / 20` pixels tall above that (roadwatch choice:
/// 12 px at 320x240 keeps labels readable without hiding the vehicles).
pub const MIN_FONT_PX: f32 = 10.0;
/// Frames a trail is kept for a track that is not in the current report, so that a track missed for
/// a few frames keeps its trail (roadwatch choice: one second at 25 fps).
const TRAIL_KEEP_FRAMES: u64 = 25;

/// Track colours: saturated, distinct from [`LINE_COLOUR`], [`MASK_COLOUR`] and black.
const PALETTE: [[u8; 3]; 12] = [
    [230, 25, 75],
    [60, 180, 75],
    [0, 130, 200],
    [245, 130, 48],
    [145, 30, 180],
    [70, 240, 240],
    [240, 50, 230],
    [210, 245, 60],
    [0, 128, 128],
    [170, 110, 40],
    [128, 0, 0],
    [255, 160, 190],
];

/// The colour a track is drawn in (box, id and trail): a fixed palette indexed by `id`.
pub fn track_colour(track_id: u64) -> [u8; 3] {
    PALETTE[(track_id % PALETTE.len() as u64) as usize]
}

/// How the panels are arranged in the output frame. Output sides are rounded up to even numbers
/// (H.264 4:2:0), the padding is black.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Layout {
    /// `input | background | mask` in one row: `3W x H`.
    #[default]
    SideBySide,
    /// `input | background` over `mask | counts`: `2W x 2H`; the fourth panel lists the counts.
    Grid,
}

impl Layout {
    /// Output `(width, height)` for `W x H` input frames.
    pub fn output_size(self, width: u32, height: u32) -> (u32, u32) {
        let (w, h) = match self {
            Layout::SideBySide => (width * 3, height),
            Layout::Grid => (width * 2, height * 2),
        };
        (w + (w & 1), h + (h & 1))
    }

    /// Top-left corners of the input, background, mask and (grid only) counts panels.
    fn origins(self, width: u32, height: u32) -> [(u32, u32); 4] {
        match self {
            Layout::SideBySide => [(0, 0), (width, 0), (2 * width, 0), (3 * width, 0)],
            Layout::Grid => [(0, 0), (width, 0), (0, height), (width, height)],
        }
    }
}

struct Trail {
    points: VecDeque<(f32, f32)>,
    last_seen: u64,
}

/// Composes annotated frames and keeps what they need across frames: the running counts per line
/// and direction (from each report's crossings) and each track's recent centroids.
pub struct Annotator {
    lines: Vec<CountingLine>,
    counts: Vec<[u64; 2]>,
    trail_len: usize,
    trails: HashMap<u64, Trail>,
    frames_seen: u64,
    layout: Layout,
    glyphs: Option<GlyphCache>,
    text: String,
    /// Where the input frame's content had moved against the background ([`Self::set_camera_shift`]).
    shift: (i32, i32),
}

impl Annotator {
    /// An annotator drawing `lines` and the last `trail_len` centroids of every track, in the
    /// [`Layout::SideBySide`] layout.
    pub fn new(lines: Vec<CountingLine>, trail_len: usize) -> Self {
        let counts = vec![[0; 2]; lines.len()];
        Self {
            lines,
            counts,
            trail_len,
            trails: HashMap::new(),
            frames_seen: 0,
            layout: Layout::SideBySide,
            glyphs: None,
            text: String::new(),
            shift: (0, 0),
        }
    }

    /// How far the content of the next input frames had moved against the background, input
    /// pixels ([`FrameView::camera_shift`](crate::sink::FrameView::camera_shift)): the boxes,
    /// trails, ids and counting lines of the input panel, which are in the background's
    /// coordinates, are drawn moved by it, so that they lie on the vehicles and the road of the
    /// frame; the mask and background panels are in the background's coordinates and stay.
    pub fn set_camera_shift(&mut self, shift: (i32, i32)) {
        self.shift = shift;
    }

    /// The same annotator with another layout.
    pub fn with_layout(mut self, layout: Layout) -> Self {
        self.layout = layout;
        self
    }

    /// The layout in use.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// Running counts so far, one `[directions[0], directions[1]]` pair per line, in line order.
    pub fn counts(&self) -> &[[u64; 2]] {
        &self.counts
    }

    /// Output `(width, height)` for input frames of `width x height`.
    pub fn output_size(&self, width: u32, height: u32) -> (u32, u32) {
        self.layout.output_size(width, height)
    }

    /// Composes one annotated frame (see [`Annotator::annotate_into`]); allocates the output.
    pub fn annotate(
        &mut self,
        frame: &RgbFrame,
        background: &RgbFrame,
        mask: &Mask,
        report: &FrameReport,
    ) -> Result<RgbFrame, RenderError> {
        let (w, h) = self.output_size(frame.width(), frame.height());
        let mut out = RgbFrame::new(w, h);
        self.annotate_into(frame, background, mask, report, &mut out)?;
        Ok(out)
    }

    /// Composes one annotated frame into `out` (re-made only if its size is wrong), and updates the
    /// running counts and trails from `report`. Call it once per frame, in order.
    ///
    /// Fails if `background` or `mask` differ in size from `frame`.
    pub fn annotate_into(
        &mut self,
        frame: &RgbFrame,
        background: &RgbFrame,
        mask: &Mask,
        report: &FrameReport,
        out: &mut RgbFrame,
    ) -> Result<(), RenderError> {
        let (w, h) = frame.size();
        check_same_size((w, h), background.size())?;
        check_same_size((w, h), mask.size())?;
        let out_size = self.output_size(w, h);
        if out.size() != out_size {
            *out = RgbFrame::new(out_size.0, out_size.1);
        } else {
            out.as_raw_mut().fill(0);
        }
        self.update(report);

        let px = (h as f32 / 20.0).round().max(MIN_FONT_PX);
        if self.glyphs.as_ref().is_none_or(|g| g.px() != px) {
            // The embedded font is checked by a unit test; a failure here is a broken build.
            let font = FontRef::try_from_slice(crate::FONT_TTF)
                .expect("embedded DejaVuSans.ttf is a valid font");
            self.glyphs = Some(GlyphCache::new(font, px));
        }
        let Self {
            lines,
            counts,
            trails,
            glyphs,
            text,
            layout,
            shift,
            ..
        } = self;
        let Some(glyphs) = glyphs.as_mut() else {
            return Ok(());
        };
        let origins = layout.origins(w, h);
        let stride = out_size.0;
        let buf = out.as_raw_mut();

        blit_rgb(buf, stride, origins[0], frame);
        blit_rgb(buf, stride, origins[1], background);
        blit_mask(buf, stride, origins[2], mask);

        // Input panel: trails, boxes, ids and counting lines, in the background's coordinates,
        // moved onto the frame; then the frame number.
        let mut c = Canvas::new(buf, stride, origins[0], (w, h)).moved(*shift);
        for obj in &report.objects {
            let colour = track_colour(obj.track_id);
            if let Some(trail) = trails.get(&obj.track_id) {
                let mut prev: Option<(f32, f32)> = None;
                for &p in &trail.points {
                    if let Some(q) = prev {
                        c.line(q, p, colour, false);
                    }
                    prev = Some(p);
                }
                if let Some(p) = trail.points.back() {
                    c.dot(p.0.round() as i32, p.1.round() as i32, 1, colour);
                }
            }
        }
        for obj in &report.objects {
            let b = obj.bbox;
            c.rect_outline(
                b.x as i32,
                b.y as i32,
                b.width as i32,
                b.height as i32,
                track_colour(obj.track_id),
            );
        }
        for obj in &report.objects {
            let b = obj.bbox;
            text.clear();
            let _ = write!(text, "{}", obj.track_id);
            let lh = glyphs.line_height();
            let y = if b.y as i32 > lh {
                b.y as i32 - lh - 1
            } else {
                b.y as i32 + 1
            };
            glyphs.draw(
                &mut c,
                b.x as i32,
                y,
                text,
                track_colour(obj.track_id),
                true,
            );
        }
        for line in lines.iter() {
            draw_counting_line(&mut c, line);
        }
        for (line, n) in lines.iter().zip(counts.iter()) {
            text.clear();
            let _ = write!(
                text,
                "{}: {} {}  {} {}",
                line.name, line.directions[0], n[0], line.directions[1], n[1]
            );
            let lh = glyphs.line_height();
            let top = line.start[1].min(line.end[1]).round() as i32;
            let bottom = line.start[1].max(line.end[1]).round() as i32;
            let y = if top - lh - 2 >= 0 {
                top - lh - 2
            } else {
                bottom + 3
            };
            let tw = glyphs.measure(text);
            let x = (line.start[0].min(line.end[0]).round() as i32)
                .min(c.width() - tw - 1)
                .max(1);
            glyphs.draw(&mut c, x, y, text, LINE_COLOUR, true);
        }
        let mut c = Canvas::new(buf, stride, origins[0], (w, h));
        text.clear();
        let _ = write!(
            text,
            "frame {}  {:.2} s",
            report.meta.index, report.meta.pts_seconds
        );
        glyphs.draw(&mut c, 2, 1, text, TEXT_COLOUR, true);

        // Mask panel: the same boxes over the foreground.
        let mut c = Canvas::new(buf, stride, origins[2], (w, h));
        for obj in &report.objects {
            let b = obj.bbox;
            c.rect_outline(
                b.x as i32,
                b.y as i32,
                b.width as i32,
                b.height as i32,
                track_colour(obj.track_id),
            );
        }
        let lh = glyphs.line_height();
        glyphs.draw(&mut c, 2, h as i32 - lh - 1, "mask", TEXT_COLOUR, true);
        let mut c = Canvas::new(buf, stride, origins[1], (w, h));
        glyphs.draw(
            &mut c,
            2,
            h as i32 - lh - 1,
            "background",
            TEXT_COLOUR,
            true,
        );

        if *layout == Layout::Grid {
            let mut c = Canvas::new(buf, stride, origins[3], (w, h));
            let mut y = 2;
            glyphs.draw(&mut c, 2, y, "counts", TEXT_COLOUR, false);
            for (line, n) in lines.iter().zip(counts.iter()) {
                y += lh + 2;
                text.clear();
                let _ = write!(
                    text,
                    "{}: {} {}, {} {}",
                    line.name, line.directions[0], n[0], line.directions[1], n[1]
                );
                glyphs.draw(&mut c, 2, y, text, LINE_COLOUR, false);
            }
        }
        Ok(())
    }

    /// Adds the report's crossings to the counts and its centroids to the trails.
    fn update(&mut self, report: &FrameReport) {
        for crossing in &report.crossings {
            if let Some(i) = self.lines.iter().position(|l| l.name == crossing.line) {
                let dirs = &self.lines[i].directions;
                if crossing.direction == dirs[0] {
                    self.counts[i][0] += 1;
                } else if crossing.direction == dirs[1] {
                    self.counts[i][1] += 1;
                }
            }
        }
        self.frames_seen += 1;
        let now = self.frames_seen;
        if self.trail_len > 0 {
            for obj in &report.objects {
                let trail = self.trails.entry(obj.track_id).or_insert_with(|| Trail {
                    points: VecDeque::with_capacity(self.trail_len + 1),
                    last_seen: now,
                });
                trail.points.push_back(obj.centroid);
                while trail.points.len() > self.trail_len {
                    trail.points.pop_front();
                }
                trail.last_seen = now;
            }
        }
        self.trails
            .retain(|_, t| t.last_seen + TRAIL_KEEP_FRAMES >= now);
    }
}

/// Draws a counting line two pixels thick, with a short tick at each lane boundary.
fn draw_counting_line(c: &mut Canvas<'_>, line: &CountingLine) {
    let a = (line.start[0], line.start[1]);
    let b = (line.end[0], line.end[1]);
    c.line(a, b, LINE_COLOUR, true);
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len = (dx * dx + dy * dy).sqrt();
    if len <= 0.0 {
        return;
    }
    let (nx, ny) = (-dy / len * 5.0, dx / len * 5.0);
    for &f in &line.lanes {
        let p = (a.0 + dx * f, a.1 + dy * f);
        c.line(
            (p.0 - nx, p.1 - ny),
            (p.0 + nx, p.1 + ny),
            LINE_COLOUR,
            false,
        );
    }
}

/// Copies `src` into `dst` (`stride` pixels per row) at `origin`.
fn blit_rgb(dst: &mut [u8], stride: u32, origin: (u32, u32), src: &RgbFrame) {
    let w = src.width() as usize * 3;
    for (y, row) in src.as_raw().chunks_exact(w).enumerate() {
        let start = ((origin.1 as usize + y) * stride as usize + origin.0 as usize) * 3;
        dst[start..start + w].copy_from_slice(row);
    }
}

/// Paints `mask` into `dst` at `origin`: [`MASK_COLOUR`] where it is non-zero, black elsewhere.
fn blit_mask(dst: &mut [u8], stride: u32, origin: (u32, u32), mask: &Mask) {
    let w = mask.width() as usize;
    for (y, row) in mask.as_raw().chunks_exact(w).enumerate() {
        let start = ((origin.1 as usize + y) * stride as usize + origin.0 as usize) * 3;
        for (px, &m) in dst[start..start + w * 3].chunks_exact_mut(3).zip(row) {
            px.copy_from_slice(if m != 0 { &MASK_COLOUR } else { &[0, 0, 0] });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use roadwatch::object::BBox;
    use roadwatch::records::{Crossing, ObjectRecord};

    fn object(track_id: u64, bbox: BBox) -> ObjectRecord {
        ObjectRecord {
            index: 0,
            track_id,
            bbox,
            centroid: (
                bbox.x as f32 + bbox.width as f32 / 2.0,
                bbox.y as f32 + bbox.height as f32 / 2.0,
            ),
            area_px: bbox.width * bbox.height,
            mean_rgb: [0.0; 3],
        }
    }

    fn line() -> CountingLine {
        CountingLine {
            name: "L".into(),
            start: [0.0, 30.0],
            end: [63.0, 30.0],
            lanes: vec![0.5],
            directions: ["down".into(), "up".into()],
        }
    }

    #[test]
    fn output_sizes_are_even() {
        assert_eq!(Layout::SideBySide.output_size(320, 240), (960, 240));
        assert_eq!(Layout::SideBySide.output_size(5, 3), (16, 4));
        assert_eq!(Layout::Grid.output_size(5, 3), (10, 6));
    }

    #[test]
    fn counts_follow_crossings_and_ignore_unknown_lines() {
        let mut a = Annotator::new(vec![line()], 4);
        let f = RgbFrame::new(64, 48);
        let m = Mask::new(64, 48);
        let cross = |dir: &str, line: &str| Crossing {
            track_id: 1,
            line: line.into(),
            lane: 0,
            direction: dir.into(),
            frame: 0,
            pts_seconds: 0.0,
        };
        let r = FrameReport {
            crossings: vec![
                cross("down", "L"),
                cross("up", "L"),
                cross("up", "L"),
                cross("up", "X"),
            ],
            ..Default::default()
        };
        a.annotate(&f, &f, &m, &r).expect("sizes agree");
        assert_eq!(a.counts(), &[[1, 2]]);
    }

    #[test]
    fn trails_keep_the_last_centroids() {
        let mut a = Annotator::new(vec![], 2);
        let f = RgbFrame::new(64, 48);
        let m = Mask::new(64, 48);
        for x in 0..4 {
            let r = FrameReport {
                objects: vec![object(
                    3,
                    BBox {
                        x: 10 + x * 5,
                        y: 20,
                        width: 4,
                        height: 4,
                    },
                )],
                ..Default::default()
            };
            a.annotate(&f, &f, &m, &r).expect("sizes agree");
        }
        let t: Vec<_> = a.trails[&3].points.iter().copied().collect();
        assert_eq!(t, vec![(22.0, 22.0), (27.0, 22.0)]);
    }

    #[test]
    fn size_mismatch_is_an_error() {
        let mut a = Annotator::new(vec![], 2);
        let f = RgbFrame::new(8, 8);
        let b = RgbFrame::new(8, 6);
        let m = Mask::new(8, 8);
        assert!(a.annotate(&f, &b, &m, &FrameReport::default()).is_err());
    }
}
