//! Perspective road geometry: scale linear in `y`, a world coordinate `z` along the road in which
//! vehicles move at constant speed, and a lateral lane coordinate `u`.

/// Scale at the top row relative to the bottom row. Roadwatch choice: the road and the vehicles at
/// the top of the frame are half their size at the bottom.
pub const SCALE_TOP: f64 = 0.5;
/// Lane width at scale 1 in pixels (at 320x240; multiplied by the size factor). Roadwatch choice:
/// four lanes fill 80 % of the bottom row.
pub const LANE_WIDTH_PX: f64 = 64.0;
/// Narrowest lane at scale 1 in pixels: a 24 px vehicle plus 8 px gaps to the next lane even at the
/// top (scale 0.5). Roadwatch choice.
pub const MIN_LANE_WIDTH_PX: f64 = 44.0;
/// Widest part of the frame the road may take at the bottom row. Roadwatch choice: verges remain.
pub const ROAD_FRACTION: f64 = 0.85;
/// How far outside the frame (pixels at the frame's scale, times the size factor) a vehicle's
/// centre starts and ends, so that it enters and leaves the frame fully. Roadwatch choice: half the
/// longest vehicle at the bottom scale plus room.
pub const ENTRY_MARGIN_PX: f64 = 40.0;

/// Size factor relative to 320x240 (vehicle and lane sizes, speeds scale with it).
pub fn size_factor(width: u32, height: u32) -> f64 {
    (width as f64 / 320.0).min(height as f64 / 240.0)
}

/// Most lanes that fit a frame with lanes at least [`MIN_LANE_WIDTH_PX`] wide.
pub fn max_lanes(width: u32, height: u32) -> u32 {
    let k = size_factor(width, height);
    (ROAD_FRACTION * width as f64 / (MIN_LANE_WIDTH_PX * k)).floor() as u32
}

/// The road as seen by the camera.
#[derive(Debug, Clone)]
pub(crate) struct Geometry {
    pub width: u32,
    pub height: u32,
    /// Size factor, see [`size_factor`].
    pub k: f64,
    /// Number of lanes.
    pub lanes: u32,
    /// Lanes `0..n_down` carry traffic down the image.
    pub n_down: u32,
    /// Lane width at scale 1, pixels (size factor included).
    pub lane_w: f64,
    /// Road centre column.
    pub cx: f64,
    /// `ds/dy`.
    pub b: f64,
    /// Entry/exit margin outside the frame, pixels.
    pub margin: f64,
    /// Scale of the top row ([`SCALE_TOP`] unless a condition asks for more perspective).
    pub scale_top: f64,
}

impl Geometry {
    #[cfg(test)]
    pub fn new(width: u32, height: u32, lanes: u32) -> Self {
        Self::with_scale_top(width, height, lanes, SCALE_TOP)
    }

    /// Like [`Geometry::new`] with the scale of the top row `scale_top` (0 < `scale_top` <= 1).
    pub fn with_scale_top(width: u32, height: u32, lanes: u32, scale_top: f64) -> Self {
        let k = size_factor(width, height);
        let lanes_f = lanes.max(1) as f64;
        let lane_w = (LANE_WIDTH_PX * k).min(ROAD_FRACTION * width as f64 / lanes_f);
        Self {
            width,
            height,
            k,
            lanes,
            n_down: lanes.div_ceil(2),
            lane_w,
            cx: width as f64 / 2.0,
            b: (1.0 - scale_top) / (height.max(2) - 1) as f64,
            margin: ENTRY_MARGIN_PX * k,
            scale_top,
        }
    }

    /// Perspective scale at row `y` (`scale_top` at the top row, 1 at the bottom row, linear).
    #[inline]
    pub fn scale(&self, y: f64) -> f64 {
        self.scale_top + self.b * y
    }

    /// World position along the road (pixels at scale 1, increasing down the image) of row `y`:
    /// `dz = dy / s(y)`, zero at the top row.
    pub fn z_of_y(&self, y: f64) -> f64 {
        (self.scale(y) / self.scale_top).ln() / self.b
    }

    /// Inverse of [`Geometry::z_of_y`].
    pub fn y_of_z(&self, z: f64) -> f64 {
        (self.scale_top * (self.b * z).exp() - self.scale_top) / self.b
    }

    /// Column of lateral position `u` (0 = left road edge, `lanes` = right road edge) at row `y`.
    #[inline]
    pub fn x_of(&self, u: f64, y: f64) -> f64 {
        self.cx + (u - self.lanes as f64 / 2.0) * self.lane_w * self.scale(y)
    }

    /// Lateral position of column `x` at row `y`, inverse of [`Geometry::x_of`].
    #[inline]
    pub fn u_of(&self, x: f64, y: f64) -> f64 {
        (x - self.cx) / (self.lane_w * self.scale(y)) + self.lanes as f64 / 2.0
    }

    /// Lateral position of the centre of lane `lane`.
    pub fn lane_centre(&self, lane: u32) -> f64 {
        lane as f64 + 0.5
    }

    /// Whether lane `lane` carries traffic down the image.
    pub fn is_down(&self, lane: u32) -> bool {
        lane < self.n_down
    }

    /// World positions where a vehicle's centre starts (`z_top`, above the frame) and ends
    /// (`z_bottom`, below it) for down traffic; up traffic runs the other way.
    pub fn z_extent(&self) -> (f64, f64) {
        (
            self.z_of_y(-self.margin),
            self.z_of_y(self.height as f64 - 1.0 + self.margin),
        )
    }
}

/// A pixel rectangle `x0..x1`, `y0..y1` (exclusive ends), possibly outside the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Rect {
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl Rect {
    /// The part inside a `width` x `height` frame, if any.
    pub fn clip(&self, width: u32, height: u32) -> Option<Rect> {
        let r = Rect {
            x0: self.x0.max(0),
            y0: self.y0.max(0),
            x1: self.x1.min(width as i32),
            y1: self.y1.min(height as i32),
        };
        (r.x1 > r.x0 && r.y1 > r.y0).then_some(r)
    }

    pub fn area(&self) -> i64 {
        (self.x1 - self.x0).max(0) as i64 * (self.y1 - self.y0).max(0) as i64
    }

    pub fn intersects(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }

    pub fn contains(&self, x: i32, y: i32) -> bool {
        x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1
    }
}

/// The cast shadow of a vehicle silhouette `r` ([`crate::Condition::CastShadow`]): the same rows,
/// [`crate::config::SHADOW_WIDTH_FRACTION`] of its width wide, right of it.
pub(crate) fn shadow_rect(r: &Rect) -> Rect {
    let w = ((r.x1 - r.x0) as f64 * crate::config::SHADOW_WIDTH_FRACTION).round() as i32;
    Rect {
        x0: r.x1,
        y0: r.y0,
        x1: r.x1 + w.max(1),
        y1: r.y1,
    }
}

/// Background pixels between two rectangles along the axis where they are farther apart
/// (Chebyshev gap): `>= 1` means no 8-connected contact, `0` touching, negative overlapping.
pub(crate) fn gap(a: &Rect, b: &Rect) -> i32 {
    let gx = (b.x0 - a.x1).max(a.x0 - b.x1);
    let gy = (b.y0 - a.y1).max(a.y0 - b.y1);
    gx.max(gy)
}

/// Smooth step `3t^2 - 2t^3` on `t` clamped to `0..=1`.
pub(crate) fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_is_linear_and_z_inverts() {
        let g = Geometry::new(320, 240, 4);
        assert!((g.scale(0.0) - 0.5).abs() < 1e-12);
        assert!((g.scale(239.0) - 1.0).abs() < 1e-12);
        for y in [-40.0, 0.0, 17.5, 120.0, 239.0, 279.0] {
            assert!((g.y_of_z(g.z_of_y(y)) - y).abs() < 1e-9, "y = {y}");
        }
        // Constant world speed: one world pixel is s(y) image pixels.
        let dz = g.z_of_y(201.0) - g.z_of_y(200.0);
        assert!((dz - 1.0 / g.scale(200.5)).abs() < 1e-4);
        assert_eq!(g.lane_w, 64.0);
        assert_eq!(g.n_down, 2);
        assert!((g.x_of(0.0, 239.0) - 32.0).abs() < 1e-9);
        assert!((g.x_of(4.0, 0.0) - 224.0).abs() < 1e-9);
        assert!((g.u_of(g.x_of(2.7, 50.0), 50.0) - 2.7).abs() < 1e-12);
        assert_eq!(max_lanes(320, 240), 6);
    }

    #[test]
    fn gaps_of_literal_rects() {
        let a = Rect {
            x0: 0,
            y0: 0,
            x1: 4,
            y1: 4,
        };
        let right = Rect {
            x0: 6,
            y0: 1,
            x1: 8,
            y1: 3,
        };
        assert_eq!(gap(&a, &right), 2);
        assert_eq!(gap(&right, &a), 2);
        let below_far = Rect {
            x0: 10,
            y0: 12,
            x1: 12,
            y1: 14,
        };
        assert_eq!(gap(&a, &below_far), 8);
        let touching = Rect {
            x0: 4,
            y0: 0,
            x1: 5,
            y1: 1,
        };
        assert_eq!(gap(&a, &touching), 0);
        let corner = Rect {
            x0: 4,
            y0: 4,
            x1: 6,
            y1: 6,
        };
        assert_eq!(gap(&a, &corner), 0);
        let overlap = Rect {
            x0: 2,
            y0: 2,
            x1: 6,
            y1: 6,
        };
        assert!(gap(&a, &overlap) < 0);
        assert_eq!(
            Rect {
                x0: -3,
                y0: 5,
                x1: 2,
                y1: 9
            }
            .clip(4, 6),
            Some(Rect {
                x0: 0,
                y0: 5,
                x1: 2,
                y1: 6
            })
        );
        assert_eq!(
            Rect {
                x0: -3,
                y0: 5,
                x1: 0,
                y1: 9
            }
            .clip(4, 6),
            None
        );
    }

    #[test]
    fn smoothstep_ends() {
        assert_eq!(smoothstep(-1.0), 0.0);
        assert_eq!(smoothstep(0.5), 0.5);
        assert_eq!(smoothstep(2.0), 1.0);
    }
}
