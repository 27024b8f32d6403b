//! Polygon geometry of a zone: containment, area, simplicity and where a segment meets the
//! boundary. Points are image pixels in pixel-centre coordinates (as the counting lines').

use serde::{Deserialize, Serialize};

/// A closed polygon given by its vertices in order (the last joins the first).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Polygon {
    points: Vec<[f64; 2]>,
}

impl Polygon {
    /// The polygon through `points` (unchecked: see [`Polygon::is_simple`]).
    pub fn new(points: Vec<[f64; 2]>) -> Self {
        Self { points }
    }

    /// The vertices.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    fn edges(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
        let n = self.points.len();
        (0..n).map(move |i| (self.points[i], self.points[(i + 1) % n]))
    }

    /// Whether `p` lies inside, by the crossing-number (even-odd) rule over half-open edges: of
    /// two polygons sharing an edge, a point on it belongs to exactly one.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let mut inside = false;
        for (a, b) in self.edges() {
            if (a[1] > p[1]) != (b[1] > p[1]) {
                let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                if p[0] < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// The enclosed area (absolute shoelace sum), square pixels.
    pub fn area(&self) -> f64 {
        let s: f64 = self
            .edges()
            .map(|(a, b)| a[0] * b[1] - b[0] * a[1])
            .sum::<f64>();
        s.abs() / 2.0
    }

    /// Whether the polygon is simple: at least three vertices, no edge of zero length, no two
    /// edges meeting except adjacent ones at their shared vertex, and a non-zero area.
    pub fn is_simple(&self) -> bool {
        let n = self.points.len();
        if n < 3 || self.area() <= 0.0 {
            return false;
        }
        let edges: Vec<([f64; 2], [f64; 2])> = self.edges().collect();
        if edges.iter().any(|(a, b)| a == b) {
            return false;
        }
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = edges[i];
                let (c, d) = edges[j];
                if j == i + 1 || (i == 0 && j == n - 1) {
                    // Adjacent: they share one vertex; they must not fold back over each other.
                    let (shared, p, q) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                    if orient(p, shared, q) == 0.0 && dot(sub(p, shared), sub(q, shared)) > 0.0 {
                        return false;
                    }
                } else if segments_meet(a, b, c, d) {
                    return false;
                }
            }
        }
        true
    }

    /// The smallest and largest `t` in `[0, 1]` at which the segment `a + t (b - a)` meets the
    /// boundary, `None` if it does not (or runs along an edge only).
    pub fn boundary_crossings(&self, a: [f64; 2], b: [f64; 2]) -> Option<(f64, f64)> {
        let r = sub(b, a);
        let mut best: Option<(f64, f64)> = None;
        for (c, d) in self.edges() {
            let s = sub(d, c);
            let denom = cross(r, s);
            if denom == 0.0 {
                continue;
            }
            let q = sub(c, a);
            let t = cross(q, s) / denom;
            let u = cross(q, r) / denom;
            if (0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u) {
                best = Some(best.map_or((t, t), |(lo, hi): (f64, f64)| (lo.min(t), hi.max(t))));
            }
        }
        best
    }
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Twice the signed area of the triangle `a, b, c`.
fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    cross(sub(b, a), sub(c, a))
}

/// Whether `p`, collinear with `a` and `b`, lies on the segment between them.
fn on_segment(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> bool {
    p[0] >= a[0].min(b[0])
        && p[0] <= a[0].max(b[0])
        && p[1] >= a[1].min(b[1])
        && p[1] <= a[1].max(b[1])
}

/// Whether the closed segments `ab` and `cd` have a point in common.
fn segments_meet(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on_segment(c, d, a))
        || (d2 == 0.0 && on_segment(c, d, b))
        || (d3 == 0.0 && on_segment(a, b, c))
        || (d4 == 0.0 && on_segment(a, b, d))
}
