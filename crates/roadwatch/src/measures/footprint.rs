//! The ground footprint of a vehicle from its image box, for any heading.
//!
//! A flat vehicle is a rectangle on the ground: centre `c`, length `L` along its heading `d`
//! (a unit ground vector), width `W` along the normal `n`. Its box in the image is the bounding
//! box of its four projected corners, so each of the box's four edges (left, top, right, bottom)
//! passes through one corner. Once it is known which corner touches which edge, each edge is one
//! equation *linear* in `(c, L / 2, W / 2)`: with `r` the edge's row of the ground-to-image
//! homography less the edge's coordinate times its third row, `r · (corner, 1) = 0`. So the four
//! edges give a 4x4 linear system; [`footprint`] solves it for every assignment of corners to
//! edges and keeps the one whose rectangle, projected back, reproduces the box best. On a flat
//! footprint with an exact box this is the vehicle's rectangle, whichever way it drives: along
//! the road in view (length from the box's rows) or across it (from its columns), or between.

use crate::calibration::GroundCalibration;

/// A rectangle on the ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Footprint {
    /// Centre, ground metres.
    pub centre: [f64; 2],
    /// Length along the heading, metres.
    pub length: f64,
    /// Width across it, metres.
    pub width: f64,
    /// Largest distance between an edge of the box and the same edge of the rectangle's box,
    /// pixels.
    pub residual_px: f64,
}

/// Corner signs along the heading and its normal.
const CORNERS: [(f64, f64); 4] = [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)];

/// The rectangle with heading `dir` whose projected box best fits `edges` (`[left, top, right,
/// bottom]`, continuous image coordinates); `None` if no assignment of corners to edges gives a
/// rectangle in front of the camera.
pub(super) fn footprint(
    cal: &GroundCalibration,
    edges: [f64; 4],
    dir: [f64; 2],
) -> Option<Footprint> {
    let m = cal.to_image.matrix();
    let w_of = |g: [f64; 2]| m[2][0] * g[0] + m[2][1] * g[1] + m[2][2];
    // The side of the camera's plane the ground in view lies on.
    let front = w_of(cal.ground(cal.reference)?).signum();
    let n = [-dir[1], dir[0]];
    // Edge rows: left and right are image x (row 0), top and bottom image y (row 1).
    let rows: [[f64; 3]; 4] = std::array::from_fn(|e| {
        let axis = if e % 2 == 0 { 0 } else { 1 };
        std::array::from_fn(|j| m[axis][j] - edges[e] * m[2][j])
    });
    let mut best: Option<Footprint> = None;
    for code in 0..256usize {
        let pick: [usize; 4] = std::array::from_fn(|e| (code >> (2 * e)) & 3);
        // The left and right edges (and the top and bottom) touch different corners.
        if pick[0] == pick[2] || pick[1] == pick[3] {
            continue;
        }
        let mut a = [[0.0; 5]; 4];
        for e in 0..4 {
            let r = rows[e];
            let (sl, sw) = CORNERS[pick[e]];
            a[e] = [
                r[0],
                r[1],
                sl * (r[0] * dir[0] + r[1] * dir[1]),
                sw * (r[0] * n[0] + r[1] * n[1]),
                -r[2],
            ];
        }
        let Some([cx, cy, hl, hw]) = solve4(a) else {
            continue;
        };
        if hl.is_nan() || hw.is_nan() || hl <= 0.0 || hw <= 0.0 {
            continue;
        }
        let corners = CORNERS.map(|(sl, sw)| {
            [
                cx + sl * hl * dir[0] + sw * hw * n[0],
                cy + sl * hl * dir[1] + sw * hw * n[1],
            ]
        });
        if corners.iter().any(|g| w_of(*g) * front <= 0.0) {
            continue;
        }
        let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
        for g in &corners {
            let Some(p) = cal.image(*g) else {
                continue;
            };
            b = [
                b[0].min(p[0]),
                b[1].min(p[1]),
                b[2].max(p[0]),
                b[3].max(p[1]),
            ];
        }
        let residual_px = (0..4)
            .map(|e| (b[e] - edges[e]).abs())
            .fold(0.0f64, f64::max);
        if residual_px.is_finite() && best.is_none_or(|f| residual_px < f.residual_px) {
            best = Some(Footprint {
                centre: [cx, cy],
                length: 2.0 * hl,
                width: 2.0 * hw,
                residual_px,
            });
        }
    }
    best
}

/// Solves the 4x4 system of the augmented rows `a` by Gaussian elimination with partial
/// pivoting; `None` when it is (numerically) singular.
fn solve4(mut a: [[f64; 5]; 4]) -> Option<[f64; 4]> {
    let scale = a
        .iter()
        .flat_map(|r| r[..4].iter())
        .fold(0.0f64, |s, v| s.max(v.abs()));
    if scale.is_nan() || scale <= 0.0 {
        return None;
    }
    for col in 0..4 {
        let piv = (col..4).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() <= 1e-9 * scale {
            return None;
        }
        a.swap(col, piv);
        for row in 0..4 {
            if row != col {
                let pivot = a[col];
                let f = a[row][col] / pivot[col];
                for (k, v) in a[row].iter_mut().enumerate().skip(col) {
                    *v -= f * pivot[k];
                }
            }
        }
    }
    let x: [f64; 4] = std::array::from_fn(|i| a[i][4] / a[i][i]);
    x.iter().all(|v| v.is_finite()).then_some(x)
}
