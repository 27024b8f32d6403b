//! Raster primitives on an interleaved RGB buffer, clipped to a rectangle, and text from cached
//! glyph bitmaps.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
use std::collections::HashMap;

/// A rectangular window `x0..x0+width`, `y0..y0+height` of an RGB buffer `stride` pixels wide.
/// Coordinates given to the drawing methods are relative to the window (moved by the canvas's
/// offset, [`Canvas::moved`]) and clipped to it.
pub(crate) struct Canvas<'a> {
    buf: &'a mut [u8],
    stride: usize,
    x0: usize,
    y0: usize,
    width: i32,
    height: i32,
    offset: (i32, i32),
}

impl<'a> Canvas<'a> {
    /// A window on `buf` (`stride` pixels per row). The window must lie inside the buffer.
    pub(crate) fn new(
        buf: &'a mut [u8],
        stride: u32,
        (x0, y0): (u32, u32),
        (width, height): (u32, u32),
    ) -> Self {
        let rows = buf.len() / (stride as usize * 3).max(1);
        let width = width.min(stride.saturating_sub(x0));
        let height = height.min((rows as u32).saturating_sub(y0));
        Self {
            buf,
            stride: stride as usize,
            x0: x0 as usize,
            y0: y0 as usize,
            width: width as i32,
            height: height as i32,
            offset: (0, 0),
        }
    }

    /// The same window, every point drawn moved by `offset` (still clipped to the window).
    pub(crate) fn moved(mut self, offset: (i32, i32)) -> Self {
        self.offset = offset;
        self
    }

    #[inline]
    fn index(&self, x: i32, y: i32) -> Option<usize> {
        let (x, y) = (x + self.offset.0, y + self.offset.1);
        if x < 0 || y < 0 || x >= self.width || y >= self.height {
            return None;
        }
        Some(((self.y0 + y as usize) * self.stride + self.x0 + x as usize) * 3)
    }

    /// Sets one pixel.
    #[inline]
    pub(crate) fn put(&mut self, x: i32, y: i32, rgb: [u8; 3]) {
        if let Some(i) = self.index(x, y) {
            self.buf[i..i + 3].copy_from_slice(&rgb);
        }
    }

    /// Blends `rgb` over one pixel with opacity `alpha` (0..=255).
    #[inline]
    pub(crate) fn blend(&mut self, x: i32, y: i32, rgb: [u8; 3], alpha: u8) {
        if let Some(i) = self.index(x, y) {
            let a = alpha as u32;
            for (dst, src) in self.buf[i..i + 3].iter_mut().zip(rgb) {
                *dst = ((src as u32 * a + *dst as u32 * (255 - a) + 127) / 255) as u8;
            }
        }
    }

    /// Blends a filled rectangle.
    pub(crate) fn fill_rect_blend(
        &mut self,
        x: i32,
        y: i32,
        w: i32,
        h: i32,
        rgb: [u8; 3],
        alpha: u8,
    ) {
        let (xa, xb) = (x.max(0), (x + w).min(self.width));
        let (ya, yb) = (y.max(0), (y + h).min(self.height));
        for yy in ya..yb {
            for xx in xa..xb {
                self.blend(xx, yy, rgb, alpha);
            }
        }
    }

    /// The outline of the rectangle `x..x+w`, `y..y+h`, one pixel wide, on its inner border.
    pub(crate) fn rect_outline(&mut self, x: i32, y: i32, w: i32, h: i32, rgb: [u8; 3]) {
        if w <= 0 || h <= 0 {
            return;
        }
        let (x1, y1) = (x + w - 1, y + h - 1);
        for xx in x..=x1 {
            self.put(xx, y, rgb);
            self.put(xx, y1, rgb);
        }
        for yy in y..=y1 {
            self.put(x, yy, rgb);
            self.put(x1, yy, rgb);
        }
    }

    /// A straight line (Bresenham) from `a` to `b`; `thick` doubles it on the side below (for
    /// mostly horizontal lines) or to the right (mostly vertical).
    pub(crate) fn line(&mut self, a: (f32, f32), b: (f32, f32), rgb: [u8; 3], thick: bool) {
        let (mut x0, mut y0) = (a.0.round() as i32, a.1.round() as i32);
        let (x1, y1) = (b.0.round() as i32, b.1.round() as i32);
        let dx = (x1 - x0).abs();
        let dy = -(y1 - y0).abs();
        let sx = if x0 < x1 { 1 } else { -1 };
        let sy = if y0 < y1 { 1 } else { -1 };
        let (ox, oy) = if dx >= -dy { (0, 1) } else { (1, 0) };
        let mut err = dx + dy;
        // A line longer than any frame is cut: ends far outside the window are not walked.
        let mut steps = 0;
        loop {
            self.put(x0, y0, rgb);
            if thick {
                self.put(x0 + ox, y0 + oy, rgb);
            }
            if (x0 == x1 && y0 == y1) || steps > 70_000 {
                break;
            }
            steps += 1;
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x0 += sx;
            }
            if e2 <= dx {
                err += dx;
                y0 += sy;
            }
        }
    }

    /// A filled square of side `2 * r + 1` centred on `(x, y)`.
    pub(crate) fn dot(&mut self, x: i32, y: i32, r: i32, rgb: [u8; 3]) {
        for yy in y - r..=y + r {
            for xx in x - r..=x + r {
                self.put(xx, yy, rgb);
            }
        }
    }

    /// Window width in pixels.
    pub(crate) fn width(&self) -> i32 {
        self.width
    }
}

/// One rasterised glyph: coverage `0..=255`, `width * height`, placed at `(left, top)` from the pen
/// position on the baseline.
struct GlyphBitmap {
    left: i32,
    top: i32,
    width: i32,
    height: i32,
    coverage: Vec<u8>,
    advance: f32,
}

/// Text at one pixel size, each glyph rasterised once.
pub(crate) struct GlyphCache {
    font: FontRef<'static>,
    scale: PxScale,
    ascent: f32,
    line_height: i32,
    glyphs: HashMap<char, GlyphBitmap>,
}

impl GlyphCache {
    /// A cache for `font` at `px` pixels per em.
    pub(crate) fn new(font: FontRef<'static>, px: f32) -> Self {
        let scale = PxScale::from(px);
        let scaled = font.as_scaled(scale);
        let ascent = scaled.ascent();
        let line_height = (scaled.ascent() - scaled.descent()).ceil() as i32;
        Self {
            font,
            scale,
            ascent,
            line_height,
            glyphs: HashMap::new(),
        }
    }

    /// The pixel size this cache renders at.
    pub(crate) fn px(&self) -> f32 {
        self.scale.y
    }

    /// Height of a line of text in pixels.
    pub(crate) fn line_height(&self) -> i32 {
        self.line_height
    }

    fn glyph(&mut self, c: char) -> &GlyphBitmap {
        let (font, scale) = (&self.font, self.scale);
        self.glyphs.entry(c).or_insert_with(|| {
            let scaled = font.as_scaled(scale);
            let id = font.glyph_id(c);
            let advance = scaled.h_advance(id);
            let glyph = id.with_scale_and_position(scale, ab_glyph::point(0.0, 0.0));
            match font.outline_glyph(glyph) {
                Some(outlined) => {
                    let b = outlined.px_bounds();
                    let (w, h) = (b.width().ceil() as i32, b.height().ceil() as i32);
                    let mut coverage = vec![0u8; (w.max(0) * h.max(0)) as usize];
                    outlined.draw(|x, y, c| {
                        let (x, y) = (x as i32, y as i32);
                        if x < w && y < h {
                            coverage[(y * w + x) as usize] =
                                (c.clamp(0.0, 1.0) * 255.0).round() as u8;
                        }
                    });
                    GlyphBitmap {
                        left: b.min.x.floor() as i32,
                        top: b.min.y.floor() as i32,
                        width: w,
                        height: h,
                        coverage,
                        advance,
                    }
                }
                None => GlyphBitmap {
                    left: 0,
                    top: 0,
                    width: 0,
                    height: 0,
                    coverage: Vec::new(),
                    advance,
                },
            }
        })
    }

    /// Width of `text` in pixels.
    pub(crate) fn measure(&mut self, text: &str) -> i32 {
        let mut pen = 0.0f32;
        for c in text.chars() {
            pen += self.glyph(c).advance;
        }
        pen.ceil() as i32
    }

    /// Draws `text` with its top-left corner at `(x, y)`, over a half-transparent dark box when
    /// `backing` is set. Returns the width drawn.
    pub(crate) fn draw(
        &mut self,
        canvas: &mut Canvas<'_>,
        x: i32,
        y: i32,
        text: &str,
        rgb: [u8; 3],
        backing: bool,
    ) -> i32 {
        let width = self.measure(text);
        if backing {
            canvas.fill_rect_blend(x - 1, y, width + 2, self.line_height, [0, 0, 0], 150);
        }
        let baseline = y + self.ascent.round() as i32;
        let mut pen = x as f32;
        for c in text.chars() {
            let g = self.glyph(c);
            let gx = pen.round() as i32 + g.left;
            let gy = baseline + g.top;
            for row in 0..g.height {
                for col in 0..g.width {
                    let a = g.coverage[(row * g.width + col) as usize];
                    if a > 0 {
                        canvas.blend(gx + col, gy + row, rgb, a);
                    }
                }
            }
            pen += g.advance;
        }
        width
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canvas_clips_to_its_window() {
        let mut buf = vec![0u8; 4 * 2 * 3];
        let mut c = Canvas::new(&mut buf, 4, (1, 0), (2, 2));
        c.put(-1, 0, [9, 9, 9]);
        c.put(2, 0, [9, 9, 9]);
        c.put(0, 0, [1, 2, 3]);
        c.put(1, 1, [4, 5, 6]);
        assert_eq!(
            buf,
            vec![
                0, 0, 0, 1, 2, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 4, 5, 6, 0, 0, 0
            ]
        );
    }

    #[test]
    fn rect_outline_and_line() {
        let mut buf = vec![0u8; 5 * 5 * 3];
        let mut c = Canvas::new(&mut buf, 5, (0, 0), (5, 5));
        c.rect_outline(1, 1, 3, 3, [1, 1, 1]);
        let at = |b: &[u8], x: usize, y: usize| b[(y * 5 + x) * 3];
        assert_eq!(at(&buf, 1, 1), 1);
        assert_eq!(at(&buf, 3, 3), 1);
        assert_eq!(at(&buf, 2, 2), 0);
        assert_eq!(at(&buf, 0, 0), 0);
        let mut c = Canvas::new(&mut buf, 5, (0, 0), (5, 5));
        c.line((0.0, 4.0), (4.0, 0.0), [2, 2, 2], false);
        for i in 0..5 {
            assert_eq!(at(&buf, i, 4 - i), 2);
        }
    }

    #[test]
    fn text_is_drawn_and_cached() {
        let font = FontRef::try_from_slice(crate::FONT_TTF).expect("embedded font parses");
        let mut cache = GlyphCache::new(font, 12.0);
        let mut buf = vec![0u8; 40 * 16 * 3];
        let mut c = Canvas::new(&mut buf, 40, (0, 0), (40, 16));
        let w = cache.draw(&mut c, 0, 0, "11", [255, 255, 255], false);
        assert!(w > 6 && w < 20, "width {w}");
        assert_eq!(cache.glyphs.len(), 1);
        assert!(buf.iter().any(|&v| v > 200));
    }
}
