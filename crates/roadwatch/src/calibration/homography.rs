//! The plane-to-plane homography from point correspondences: the normalised direct linear
//! transform (Hartley and Zisserman, *Multiple View Geometry*, 2nd ed., algorithm 4.2), least
//! squares beyond four points, with the checks that reject a degenerate or ill-conditioned set.

use super::CalibrationError;

/// Largest accepted condition number of the normalised DLT system: the ratio of its largest
/// singular value to its second smallest (the smallest is the solution's, zero for exact data).
/// Above this the solution is not determined by the points (roadwatch choice: well-spread points
/// give 10..1000; a near-degenerate set goes past 1e6).
pub const MAX_CONDITION: f64 = 1e6;

/// Smallest accepted area of a triangle of three of four points, as a fraction of the squared
/// mean distance of the points from their centroid (roadwatch choice): below it the three are
/// taken as collinear.
pub const MIN_TRIANGLE_FRACTION: f64 = 1e-3;

/// A 3x3 homography mapping image pixels to ground metres (row-major, `h[2][2]` scaled to 1 when
/// it is not zero).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homography {
    m: [[f64; 3]; 3],
}

impl Homography {
    /// The homography of the row-major matrix `m`.
    pub fn from_matrix(m: [[f64; 3]; 3]) -> Self {
        Self { m }
    }

    /// The row-major matrix.
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        self.m
    }

    /// Maps `p`; `None` when it maps to infinity (on or beyond the horizon).
    pub fn apply(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let m = &self.m;
        let w = m[2][0] * p[0] + m[2][1] * p[1] + m[2][2];
        if w.abs() < 1e-12 {
            return None;
        }
        let x = (m[0][0] * p[0] + m[0][1] * p[1] + m[0][2]) / w;
        let y = (m[1][0] * p[0] + m[1][1] * p[1] + m[1][2]) / w;
        (x.is_finite() && y.is_finite()).then_some([x, y])
    }

    /// Whether `p` maps in front of the camera (same sign of `w` as `reference`, a point known to
    /// be on the ground, e.g. a calibration point).
    pub fn same_side(&self, p: [f64; 2], reference: [f64; 2]) -> bool {
        let w = |q: [f64; 2]| self.m[2][0] * q[0] + self.m[2][1] * q[1] + self.m[2][2];
        w(p) * w(reference) > 0.0
    }

    /// The inverse mapping; `None` if the matrix is singular.
    pub fn inverse(&self) -> Option<Homography> {
        let m = &self.m;
        let c = |r0: usize, c0: usize, r1: usize, c1: usize| {
            m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
        };
        let adj = [
            [c(1, 1, 2, 2), -c(0, 1, 2, 2), c(0, 1, 1, 2)],
            [-c(1, 0, 2, 2), c(0, 0, 2, 2), -c(0, 0, 1, 2)],
            [c(1, 0, 2, 1), -c(0, 0, 2, 1), c(0, 0, 1, 1)],
        ];
        let det = m[0][0] * adj[0][0] + m[0][1] * adj[1][0] + m[0][2] * adj[2][0];
        if !det.is_finite() || det.abs() < 1e-300 {
            return None;
        }
        let mut inv = adj.map(|row| row.map(|v| v / det));
        let s = inv[2][2];
        if s.abs() > 1e-12 {
            inv = inv.map(|row| row.map(|v| v / s));
        }
        Some(Homography { m: inv })
    }
}

/// The similarity that moves the points' centroid to the origin and makes their mean distance
/// from it `sqrt(2)` (Hartley normalisation), as `(scale, cx, cy)`: `p' = scale * (p - c)`.
fn normaliser(points: &[[f64; 2]]) -> (f64, f64, f64) {
    let n = points.len() as f64;
    let cx = points.iter().map(|p| p[0]).sum::<f64>() / n;
    let cy = points.iter().map(|p| p[1]).sum::<f64>() / n;
    let mean = points
        .iter()
        .map(|p| ((p[0] - cx).powi(2) + (p[1] - cy).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    let scale = if mean > 0.0 {
        std::f64::consts::SQRT_2 / mean
    } else {
        1.0
    };
    (scale, cx, cy)
}

fn normalised(points: &[[f64; 2]], (s, cx, cy): (f64, f64, f64)) -> Vec<[f64; 2]> {
    points
        .iter()
        .map(|p| [s * (p[0] - cx), s * (p[1] - cy)])
        .collect()
}

/// Which of the `which` set ("image" or "ground") has two equal points or, with four points, three
/// collinear ones.
pub(super) fn check_spread(
    points: &[[f64; 2]],
    which: &'static str,
) -> Result<(), CalibrationError> {
    for i in 0..points.len() {
        for j in i + 1..points.len() {
            if points[i] == points[j] {
                return Err(CalibrationError::Repeated { which, i, j });
            }
        }
    }
    if points.len() == 4 {
        let (s, _, _) = normaliser(points);
        // In normalised units the mean distance is sqrt(2), its square 2.
        let min_area = MIN_TRIANGLE_FRACTION * 2.0 / (s * s);
        for skip in 0..4 {
            let t: Vec<[f64; 2]> = (0..4).filter(|&k| k != skip).map(|k| points[k]).collect();
            let area = 0.5
                * ((t[1][0] - t[0][0]) * (t[2][1] - t[0][1])
                    - (t[2][0] - t[0][0]) * (t[1][1] - t[0][1]))
                    .abs();
            if area < min_area {
                let idx: Vec<usize> = (0..4).filter(|&k| k != skip).collect();
                return Err(CalibrationError::Collinear {
                    which,
                    points: [idx[0], idx[1], idx[2]],
                });
            }
        }
    }
    Ok(())
}

/// Eigen-decomposition of a symmetric 9x9 matrix by cyclic Jacobi rotations: `(values, vectors)`
/// with `vectors[k]` the unit eigenvector of `values[k]`.
fn symmetric_eigen(mut a: [[f64; 9]; 9]) -> ([f64; 9], [[f64; 9]; 9]) {
    let mut v = [[0.0f64; 9]; 9];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..9)
            .flat_map(|i| (0..9).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        let diag: f64 = (0..9).map(|i| a[i][i] * a[i][i]).sum();
        if off <= 1e-30 * diag.max(1e-300) {
            break;
        }
        for p in 0..9 {
            for q in p + 1..9 {
                if a[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let (akp, akq) = (row[p], row[q]);
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                let (row_p, row_q) = (a[p], a[q]);
                for k in 0..9 {
                    a[p][k] = c * row_p[k] - s * row_q[k];
                    a[q][k] = s * row_p[k] + c * row_q[k];
                }
                for row in v.iter_mut() {
                    let (vp, vq) = (row[p], row[q]);
                    row[p] = c * vp - s * vq;
                    row[q] = s * vp + c * vq;
                }
            }
        }
    }
    let values = std::array::from_fn(|i| a[i][i]);
    let vectors = std::array::from_fn(|k| std::array::from_fn(|i| v[i][k]));
    (values, vectors)
}

/// The normalised DLT: the homography `H` with `ground ~ H * image`, minimising the algebraic
/// error over all points (the eigenvector of the smallest eigenvalue of `AᵀA`, i.e. the right
/// singular vector of `A`), and the condition number of the normalised system.
pub(super) fn dlt(
    image: &[[f64; 2]],
    ground: &[[f64; 2]],
) -> Result<(Homography, f64), CalibrationError> {
    let ni = normaliser(image);
    let ng = normaliser(ground);
    let a_pts = normalised(image, ni);
    let b_pts = normalised(ground, ng);
    let mut ata = [[0.0f64; 9]; 9];
    for (p, q) in a_pts.iter().zip(&b_pts) {
        let (x, y, u, v) = (p[0], p[1], q[0], q[1]);
        let rows = [
            [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u],
            [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v],
        ];
        for r in &rows {
            for i in 0..9 {
                for j in 0..9 {
                    ata[i][j] += r[i] * r[j];
                }
            }
        }
    }
    let (values, vectors) = symmetric_eigen(ata);
    let mut order: Vec<usize> = (0..9).collect();
    order.sort_by(|&i, &j| values[i].total_cmp(&values[j]));
    let largest = values[order[8]].max(0.0).sqrt();
    let second = values[order[1]].max(0.0).sqrt();
    let condition = if second > 0.0 {
        largest / second
    } else {
        f64::INFINITY
    };
    if condition.is_nan() || condition > MAX_CONDITION {
        return Err(CalibrationError::IllConditioned { condition });
    }
    let h = vectors[order[0]];
    let hn = [[h[0], h[1], h[2]], [h[3], h[4], h[5]], [h[6], h[7], h[8]]];
    // Undo the normalisations: H = Tg^-1 * Hn * Ti.
    let (si, cx, cy) = ni;
    let ti = [[si, 0.0, -si * cx], [0.0, si, -si * cy], [0.0, 0.0, 1.0]];
    let (sg, gx, gy) = ng;
    let tg_inv = [[1.0 / sg, 0.0, gx], [0.0, 1.0 / sg, gy], [0.0, 0.0, 1.0]];
    let m = mul(&tg_inv, &mul(&hn, &ti));
    let s = m[2][2];
    let m = if s.abs() > 1e-12 {
        m.map(|row| row.map(|v| v / s))
    } else {
        m
    };
    Ok((Homography { m }, condition))
}

fn mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}
