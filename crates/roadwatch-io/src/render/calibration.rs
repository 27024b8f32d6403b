//! The calibration overlay of `roadwatch calibrate`: the ground grid (squares of a given size in
//! metres) and the calibration points drawn over a frame, so a user can see whether the
//! homography lines up with the road.

use super::RenderError;
use super::draw::Canvas;
use super::png::write_png;
use roadwatch::RgbFrame;
use roadwatch::calibration::{CalibrationPoint, GroundCalibration};
use std::path::Path;

/// Colour of the grid lines.
pub const GRID_COLOUR: [u8; 3] = [40, 230, 255];
/// Colour of every fifth grid line (and the `X = 0`, `Y = 0` axes).
pub const GRID_MAJOR_COLOUR: [u8; 3] = [255, 220, 40];
/// Colour of a calibration point as given.
pub const POINT_COLOUR: [u8; 3] = [255, 40, 40];
/// Colour of a calibration point's ground position mapped back into the image.
pub const REPROJECTED_COLOUR: [u8; 3] = [40, 255, 60];
/// Largest number of grid lines drawn per axis.
const MAX_GRID_LINES: usize = 400;
/// Samples along each grid line (lines are straight in the image, but may cross the horizon).
const SAMPLES: usize = 200;

/// `frame` with the grid of `grid_m` squares over the points' ground extent (plus that extent on
/// each side across, a quarter of it along) and the points: red where given, green where their ground positions map
/// back to.
pub fn draw_calibration(
    frame: &RgbFrame,
    cal: &GroundCalibration,
    points: &[CalibrationPoint],
    grid_m: f64,
) -> RgbFrame {
    let mut out = frame.clone();
    let (w, h) = (out.width(), out.height());
    let mut canvas = Canvas::new(out.as_raw_mut(), w, (0, 0), (w, h));
    let xs = points.iter().map(|p| p.ground[0]);
    let ys = points.iter().map(|p| p.ground[1]);
    let (x0, x1) = (
        xs.clone().fold(f64::MAX, f64::min),
        xs.fold(f64::MIN, f64::max),
    );
    let (y0, y1) = (
        ys.clone().fold(f64::MAX, f64::min),
        ys.fold(f64::MIN, f64::max),
    );
    let (mx, my) = (x1 - x0, (y1 - y0) / 4.0);
    let step = grid_m.max(1e-3);
    let first = |lo: f64| (lo / step).floor() as i64;
    let last = |hi: f64| (hi / step).ceil() as i64;
    let (gx0, gx1) = (first(x0 - mx), last(x1 + mx));
    let (gy0, gy1) = (first(y0 - my), last(y1 + my));
    let polyline = |canvas: &mut Canvas, a: [f64; 2], b: [f64; 2], rgb: [u8; 3]| {
        let mut prev: Option<(f32, f32)> = None;
        for k in 0..=SAMPLES {
            let t = k as f64 / SAMPLES as f64;
            let g = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            let p = cal
                .image(g)
                .filter(|p| cal.ground(*p).is_some())
                .map(|p| (p[0] as f32, p[1] as f32));
            if let (Some(q), Some(p)) = (prev, p) {
                canvas.line(q, p, rgb, false);
            }
            prev = p;
        }
    };
    let colour = |i: i64| {
        if i == 0 || i % 5 == 0 {
            GRID_MAJOR_COLOUR
        } else {
            GRID_COLOUR
        }
    };
    for i in (gx0..=gx1).take(MAX_GRID_LINES) {
        let x = i as f64 * step;
        polyline(
            &mut canvas,
            [x, gy0 as f64 * step],
            [x, gy1 as f64 * step],
            colour(i),
        );
    }
    for j in (gy0..=gy1).take(MAX_GRID_LINES) {
        let y = j as f64 * step;
        polyline(
            &mut canvas,
            [gx0 as f64 * step, y],
            [gx1 as f64 * step, y],
            colour(j),
        );
    }
    for p in points {
        if let Some(q) = cal.image(p.ground) {
            canvas.dot(
                q[0].round() as i32,
                q[1].round() as i32,
                1,
                REPROJECTED_COLOUR,
            );
        }
        let (x, y) = (p.image[0].round() as i32, p.image[1].round() as i32);
        for d in -4..=4 {
            canvas.put(x + d, y, POINT_COLOUR);
            canvas.put(x, y + d, POINT_COLOUR);
        }
    }
    out
}

/// Draws the overlay ([`draw_calibration`]) and writes it as a PNG file.
pub fn write_calibration_png(
    path: &Path,
    frame: &RgbFrame,
    cal: &GroundCalibration,
    points: &[CalibrationPoint],
    grid_m: f64,
) -> Result<(), RenderError> {
    write_png(path, &draw_calibration(frame, cal, points, grid_m))
}
