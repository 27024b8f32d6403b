//! Per-vehicle measures: ground track, crossing times, spot and mean speeds, length and class.

use super::footprint;
use super::robust::{ls_slope, median, theil_sen};
use super::{MeasureContext, MeasuresConfig};
use crate::calibration::{Calibration, GroundCalibration};
use crate::count::CountingLine;
use crate::object::BBox;
use crate::records::Crossing;
use serde::{Deserialize, Serialize};

/// Coarsest ground resolution of a position a mean-speed fit takes, metres per image row
/// (roadwatch choice): far away a row spans metres, and a box one pixel too large (the
/// detector's blobs reach about a pixel beyond the vehicle) moves the reference point by that
/// much, which compresses a track measured far from the camera. When fewer than
/// [`MIN_FIT_POINTS`] positions are this fine, all are taken.
pub const MAX_FIT_M_PER_PX: f64 = 0.4;
/// Fewest usable positions a mean-speed fit takes.
const MIN_FIT_POINTS: usize = 4;
/// Fewest positions a spot-speed fit takes (the nearest ones in time when its window has fewer).
const MIN_SPOT_POINTS: usize = 4;
/// Shortest span of a mean-speed fit, seconds.
const MIN_FIT_SPAN_S: f64 = 0.2;

/// One observation of a track: its box at a presentation time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    /// Presentation time, seconds.
    pub pts_seconds: f64,
    /// The object's box, input pixels.
    pub bbox: BBox,
}

impl TrackPoint {
    /// The reference point: the middle of the box's bottom edge, `(x + (w - 1) / 2, y + h -
    /// 0.5)` in pixel-centre coordinates (pixel `(c, r)` covers `c ± 0.5`, `r ± 0.5`), so the
    /// edge of the bottom row rather than its centre: where the vehicle meets the road.
    pub fn reference(&self) -> [f64; 2] {
        let b = &self.bbox;
        [
            b.x as f64 + (b.width.max(1) - 1) as f64 * 0.5,
            b.y as f64 + b.height as f64 - 0.5,
        ]
    }

    /// The middle of the box's top edge, same coordinates.
    fn top(&self) -> [f64; 2] {
        let b = &self.bbox;
        [
            b.x as f64 + (b.width.max(1) - 1) as f64 * 0.5,
            b.y as f64 - 0.5,
        ]
    }
}

/// A position of the reference point on the ground.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundPoint {
    /// Presentation time, seconds.
    pub pts_seconds: f64,
    /// Ground `X`, metres.
    pub x_m: f64,
    /// Ground `Y`, metres.
    pub y_m: f64,
}

/// A vehicle at one counting line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpotSpeed {
    /// Line name.
    pub line: String,
    /// Lane, 0-based from the line's start.
    pub lane: u32,
    /// Direction name.
    pub direction: String,
    /// When the reference point passed the line, seconds, interpolated between frames.
    pub time_s: f64,
    /// Speed at the line, m/s (a point calibration only).
    pub speed_mps: Option<f64>,
    /// When the vehicle entered and left the lane's detection zone at this line, seconds (a point
    /// calibration and a length only).
    pub zone_s: Option<(f64, f64)>,
}

/// Everything measured of one vehicle (one track).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleMeasure {
    /// Track id.
    pub track_id: u64,
    /// First and last presentation time observed, seconds.
    pub first_pts: f64,
    /// Last presentation time observed, seconds.
    pub last_pts: f64,
    /// The reference point on the ground, frame by frame (a point calibration only; boxes cut by
    /// the frame's border are left out).
    pub ground_track: Vec<GroundPoint>,
    /// Speed from a Theil-Sen fit of distance against time over the whole track, m/s.
    pub mean_speed_mps: Option<f64>,
    /// Length on the ground along the direction of motion, metres.
    pub length_m: Option<f64>,
    /// Length class ([`MeasuresConfig::length_classes`]).
    pub class: Option<String>,
    /// One entry per counted crossing, in time order.
    pub spots: Vec<SpotSpeed>,
}

impl VehicleMeasure {
    /// The speed the intervals use at a crossing: the spot speed, else the mean speed, m/s.
    pub fn speed_at(&self, spot: &SpotSpeed) -> Option<f64> {
        spot.speed_mps.or(self.mean_speed_mps)
    }
}

/// Whether the box is cut by the frame's border at its bottom or sides (its reference point is
/// then not where the vehicle meets the road).
fn bottom_cut(b: &BBox, (w, h): (u32, u32)) -> bool {
    b.x == 0 || b.x + b.width >= w || b.y + b.height >= h
}

/// Measures one track from its boxes (in time order) and its counted `crossings`.
pub fn measure_vehicle(
    ctx: &MeasureContext,
    track_id: u64,
    points: &[TrackPoint],
    crossings: &[Crossing],
) -> VehicleMeasure {
    let mut m = VehicleMeasure {
        track_id,
        first_pts: points.first().map_or(0.0, |p| p.pts_seconds),
        last_pts: points.last().map_or(0.0, |p| p.pts_seconds),
        ground_track: Vec::new(),
        mean_speed_mps: None,
        length_m: None,
        class: None,
        spots: Vec::new(),
    };
    let ground = ctx.calibration.as_ref().and_then(Calibration::ground);
    let usable: Vec<&TrackPoint> = points
        .iter()
        .filter(|p| !bottom_cut(&p.bbox, ctx.frame_size))
        .collect();
    let mut fit = None;
    let mut fine: Vec<GroundPoint> = Vec::new();
    let mut extent = None;
    if let Some(cal) = ground {
        let mapped: Vec<(&TrackPoint, GroundPoint)> = usable
            .iter()
            .filter_map(|p| {
                let g = cal.ground(p.reference())?;
                let point = GroundPoint {
                    pts_seconds: p.pts_seconds,
                    x_m: g[0],
                    y_m: g[1],
                };
                Some((*p, point))
            })
            .collect();
        m.ground_track = mapped.iter().map(|(_, g)| *g).collect();
        // The fit takes the positions known to better than MAX_FIT_M_PER_PX.
        fine = mapped
            .iter()
            .filter(|(p, _)| resolution(cal, p.reference()).is_some_and(|r| r <= MAX_FIT_M_PER_PX))
            .map(|(_, g)| *g)
            .collect();
        fit = motion(if fine.len() >= MIN_FIT_POINTS {
            &fine
        } else {
            &m.ground_track
        });
        if let Some(f) = &fit {
            m.mean_speed_mps = Some(f.speed);
            let measured = length(cal, &usable, &m.ground_track, f.dir, ctx.frame_size);
            m.length_m = measured.map(|(l, _)| l);
            extent = measured.map(|(_, e)| e);
            m.class = m
                .length_m
                .and_then(|l| ctx.config.class_of(l))
                .map(str::to_string);
        }
    }
    for c in crossings {
        let Some(line) = ctx.lines.iter().find(|l| l.name == c.line) else {
            continue;
        };
        let time_s = crossing_time(line, points, c.pts_seconds, ground);
        let speed_mps = match (&fit, ground) {
            (Some(f), Some(_)) => spot_speed(&fine, f.dir, time_s, &ctx.config)
                .or_else(|| spot_speed(&m.ground_track, f.dir, time_s, &ctx.config)),
            _ => None,
        };
        let zone_s = match (extent, speed_mps.or(m.mean_speed_mps)) {
            (Some((behind, ahead)), Some(v)) if v > 0.0 => {
                let z = ctx.config.zone_length_m / 2.0;
                let (o_min, o_max) = (behind.min(0.0), ahead.max(0.0));
                Some((time_s + (-z - o_max) / v, time_s + (z - o_min) / v))
            }
            _ => None,
        };
        m.spots.push(SpotSpeed {
            line: c.line.clone(),
            lane: c.lane,
            direction: c.direction.clone(),
            time_s,
            speed_mps,
            zone_s,
        });
    }
    m.spots.sort_by(|a, b| a.time_s.total_cmp(&b.time_s));
    if let Some(Calibration::Lines {
        from,
        to,
        distance_m,
    }) = &ctx.calibration
    {
        let at = |name: &str| m.spots.iter().find(|s| s.line == name).map(|s| s.time_s);
        if let (Some(a), Some(b)) = (at(from), at(to)) {
            let dt = (b - a).abs();
            if dt > 1e-6 {
                m.mean_speed_mps = Some(distance_m / dt);
            }
        }
    }
    m
}

/// Ground distance in metres between image point `p` and the point one row below it.
fn resolution(cal: &GroundCalibration, p: [f64; 2]) -> Option<f64> {
    let a = cal.ground(p)?;
    let b = cal.ground([p[0], p[1] + 1.0])?;
    Some(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
}

/// The direction of motion on the ground (unit vector) and the speed along it.
struct Motion {
    dir: [f64; 2],
    speed: f64,
}

/// Theil-Sen fits of `x` and `y` against time give the direction; the distance along it against
/// time, fitted again by Theil-Sen, gives the speed.
fn motion(track: &[GroundPoint]) -> Option<Motion> {
    if track.len() < MIN_FIT_POINTS {
        return None;
    }
    let span = track.last()?.pts_seconds - track.first()?.pts_seconds;
    if span < MIN_FIT_SPAN_S {
        return None;
    }
    let xs: Vec<(f64, f64)> = track.iter().map(|g| (g.pts_seconds, g.x_m)).collect();
    let ys: Vec<(f64, f64)> = track.iter().map(|g| (g.pts_seconds, g.y_m)).collect();
    let (vx, _) = theil_sen(&xs)?;
    let (vy, _) = theil_sen(&ys)?;
    let norm = (vx * vx + vy * vy).sqrt();
    if norm.is_nan() || norm <= 1e-6 {
        return None;
    }
    let dir = [vx / norm, vy / norm];
    let s: Vec<(f64, f64)> = track
        .iter()
        .map(|g| (g.pts_seconds, g.x_m * dir[0] + g.y_m * dir[1]))
        .collect();
    let (speed, _) = theil_sen(&s)?;
    (speed > 0.0).then_some(Motion { dir, speed })
}

/// Coarsest resolution of a box's top a length fit takes, metres of the vehicle per image row
/// (ground metres per row at the top over the top's growth factor `k`; roadwatch choice: far
/// away a row spans metres and the top's position is noise; on CDnet highway 1 m keeps each
/// car's 20 to 60 nearest frames).
pub const MAX_TOP_M_PER_PX: f64 = 1.0;
/// Smallest growth `k - 1` of the box's top the length is corrected for (roadwatch choice: a
/// flat footprint fits a slope of about 0.015 from the detector's pixel of noise, which would
/// shorten it by most of a metre at 40 m; CDnet highway's cars fit 0.2 to 0.75). Below it the
/// box is taken as flat.
pub const MIN_GROWTH: f64 = 0.05;
/// Fewest frames the height-corrected length fit takes.
const MIN_LENGTH_POINTS: usize = 6;
/// Shortest range of distances from the camera, metres, over which the top's growth is fitted;
/// over less the slope is noise and the box is taken as flat (roadwatch choice).
const MIN_LENGTH_SPAN_M: f64 = 5.0;
/// Half width of the window of the ground track a frame's heading is fitted over, seconds
/// (roadwatch choice: a few metres of travel at urban speeds, short enough to follow a turn).
const HEADING_WINDOW_S: f64 = 0.4;
/// Largest distance, pixels, between a box's edge and the same edge of the box of the footprint
/// fitted to it for the frame to be measured (roadwatch choice: a pixel of detector noise on
/// each side, and the corners rounded to pixels).
const MAX_FOOTPRINT_RESIDUAL_PX: f64 = 2.0;
/// Smallest cosine between a frame's heading and the camera's viewing direction on the ground
/// for the frame to enter the height fit (roadwatch choice: within 45 degrees the box's top is
/// the vehicle's far end; across the view it is its far side, and the length comes from the
/// box's columns, which the height does not stretch along the heading).
const MIN_RADIAL_COS: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// The heading at time `t`: least-squares velocity of the ground track over
/// [`HEADING_WINDOW_S`] around it (at least four positions), else `fallback`.
fn heading(track: &[GroundPoint], t: f64, fallback: [f64; 2]) -> [f64; 2] {
    let near: Vec<&GroundPoint> = track
        .iter()
        .filter(|g| (g.pts_seconds - t).abs() <= HEADING_WINDOW_S)
        .collect();
    if near.len() < 4 {
        return fallback;
    }
    let xs: Vec<(f64, f64)> = near.iter().map(|g| (g.pts_seconds, g.x_m)).collect();
    let ys: Vec<(f64, f64)> = near.iter().map(|g| (g.pts_seconds, g.y_m)).collect();
    match (ls_slope(&xs), ls_slope(&ys)) {
        (Some(vx), Some(vy)) => {
            let norm = (vx * vx + vy * vy).sqrt();
            if norm.is_finite() && norm > 1e-6 {
                [vx / norm, vy / norm]
            } else {
                fallback
            }
        }
        _ => fallback,
    }
}

/// One frame's footprint, as [`length`] uses it.
#[derive(Debug, Clone, Copy)]
struct FrameLength {
    /// Signed distance of the reference point from the camera's trace along the heading
    /// (positive driving away); `NaN` for a heading across the view.
    d: f64,
    /// Length of the footprint fitted to the box, metres.
    len: f64,
    /// The footprint's extent along the heading from the reference point, metres.
    span: (f64, f64),
    /// Ground metres per row at the box's top.
    top_res: f64,
    /// Box height, pixels.
    height: u32,
}

/// The length along the direction of travel and the extent of the body along it from the
/// reference point, `(behind, ahead)` in metres (`behind <= 0 <= ahead` for a vehicle whose
/// reference point is on its body).
///
/// **Footprint.** Each frame's box is fitted with the rectangle on the ground whose projected
/// box it is ([`footprint`](super::footprint)), turned along the vehicle's heading in that frame
/// (the ground track's direction over [`HEADING_WINDOW_S`] around it, so a turning vehicle is
/// measured along its path; fitted again along the track of the first fit's centres, which,
/// unlike the reference point, stay on the body): for any heading, the box's rows and columns
/// both measure it. A flat footprint (a synthetic scene) gives its length in every frame, except
/// for a vehicle driving diagonally (about 45 degrees in the image's metric: its box is nearly
/// square on the ground), whose box gives its length plus its width and not each: such frames'
/// lengths scatter, and only the median over the frames tames them.
///
/// **Height.** The box's top is not on the ground: it is the top of the vehicle's far end (the
/// roof's rear edge for a vehicle driving towards the camera, the front's top driving away), at
/// a height `h` that is not known. Mapped through the ground homography, that top lands where
/// the camera's ray through it meets the road, beyond the vehicle by a factor `k = H / (H - h)`
/// (camera height `H`) of its distance from the camera's foot `F`: `top - F = k (far end - F)`.
/// For a vehicle driving along the view, with `d` the reference point's distance from `F`
/// along the heading, the footprint fitted as if flat is `len = (k - 1) |d| + k l` long, `l`
/// the true length. A Theil-Sen line of `len` against `|d|` over the frames gives `k - 1` (its
/// slope, never below 0: a top below the camera is never nearer than the vehicle) and `k l`
/// (its intercept): the height is measured from how fast the box grows as the vehicle nears,
/// not assumed. Only frames whose heading is within 45 degrees of the view ([`MIN_RADIAL_COS`])
/// enter this fit: across the view the top is the far side and does not lengthen the footprint.
///
/// `F` is taken as the point where the ground trace of the camera's principal plane (the ground
/// line the homography maps to the image's line at infinity) crosses the track: it lies
/// `H tan(tilt)` behind the true foot, which moves the length by `(1 - 1/k) H tan(tilt)`, a
/// tenth of a metre for a camera that looks along the road (CDnet highway: about 7 degrees
/// below the horizon); more for a steep camera looking down at tall vehicles.
///
/// A growth below [`MIN_GROWTH`] is taken as a flat box. Frames are used where the whole box
/// is in view and the fitted footprint reproduces it within [`MAX_FOOTPRINT_RESIDUAL_PX`]: a
/// first fit over the half whose top is finest on the ground gives `k`, a second over those
/// whose top row spans at most [`MAX_TOP_M_PER_PX`] of the vehicle (`k` times that of ground)
/// gives the length, and the body keeps its near end (the one on the road). With fewer than
/// [`MIN_LENGTH_POINTS`] frames, or spread over less than [`MIN_LENGTH_SPAN_M`] of distance,
/// the box is taken as flat (`k = 1`): the median footprint over the frames where the box is at
/// least three quarters of its tallest.
fn length(
    cal: &GroundCalibration,
    usable: &[&TrackPoint],
    track: &[GroundPoint],
    dir: [f64; 2],
    (w, h): (u32, u32),
) -> Option<(f64, (f64, f64))> {
    // Distance along a heading from the camera's trace to a ground point: the trace is where
    // the third row of the ground-to-image homography vanishes.
    let m = cal.to_image.matrix()[2];
    let m_norm = (m[0] * m[0] + m[1] * m[1]).sqrt();
    let whole: Vec<&&TrackPoint> = usable
        .iter()
        .filter(|p| p.bbox.y > 0 && p.bbox.x > 0 && p.bbox.x + p.bbox.width < w)
        .filter(|p| p.bbox.y + p.bbox.height < h)
        .collect();
    let fit = |p: &TrackPoint, hd: [f64; 2]| -> Option<footprint::Footprint> {
        let b = &p.bbox;
        let edges = [
            b.x as f64 - 0.5,
            b.y as f64 - 0.5,
            (b.x + b.width) as f64 - 0.5,
            (b.y + b.height) as f64 - 0.5,
        ];
        footprint::footprint(cal, edges, hd).filter(|f| f.residual_px <= MAX_FOOTPRINT_RESIDUAL_PX)
    };
    // The reference point slides over the body as perspective changes (its track runs a few
    // degrees off the heading for a vehicle driving obliquely): the footprints fitted along the
    // reference track's heading give the centres, whose track gives the heading the length is
    // measured along.
    let first: Vec<([f64; 2], GroundPoint)> = whole
        .iter()
        .filter_map(|p| {
            let hd = heading(track, p.pts_seconds, dir);
            let f = fit(p, hd)?;
            let centre = GroundPoint {
                pts_seconds: p.pts_seconds,
                x_m: f.centre[0],
                y_m: f.centre[1],
            };
            Some((hd, centre))
        })
        .collect();
    let centres: Vec<GroundPoint> = first.iter().map(|(_, c)| *c).collect();
    let frames: Vec<FrameLength> = whole
        .iter()
        .filter_map(|p| {
            let b = &p.bbox;
            let a = cal.ground(p.reference())?;
            let hd0 = first
                .iter()
                .find(|(_, c)| c.pts_seconds == p.pts_seconds)
                .map_or(dir, |(hd, _)| *hd);
            let hd = heading(&centres, p.pts_seconds, hd0);
            let f = fit(p, hd)?;
            let mid = (f.centre[0] - a[0]) * hd[0] + (f.centre[1] - a[1]) * hd[1];
            let den = m[0] * hd[0] + m[1] * hd[1];
            let d = if den.abs() >= MIN_RADIAL_COS * m_norm && m_norm > 0.0 {
                (m[0] * a[0] + m[1] * a[1] + m[2]) / den
            } else {
                f64::NAN
            };
            Some(FrameLength {
                d,
                len: f.length,
                span: (mid - f.length / 2.0, mid + f.length / 2.0),
                top_res: resolution(cal, p.top())?,
                height: b.height,
            })
        })
        .filter(|f| f.len.is_finite() && f.top_res.is_finite())
        .collect();
    let mut along: Vec<FrameLength> = frames.iter().copied().filter(|f| f.d.is_finite()).collect();
    along.sort_by(|a, b| a.top_res.total_cmp(&b.top_res));
    let fit_points = |fs: &[FrameLength]| -> Vec<(f64, f64, f64)> {
        fs.iter().map(|f| (f.d.abs(), f.len, f.top_res)).collect()
    };
    // A row at the top is `r` metres of ground but `r / k` of the vehicle: a first fit over the
    // finer half of the frames gives `k`, the second takes the frames whose top is known to
    // better than MAX_TOP_M_PER_PX on the vehicle.
    let half = along
        .len()
        .div_ceil(2)
        .max(MIN_LENGTH_POINTS.min(along.len()));
    if let Some((k0, l0)) = height_fit(&fit_points(&along[..half])) {
        let fine: Vec<FrameLength> = along
            .iter()
            .copied()
            .filter(|f| f.top_res <= MAX_TOP_M_PER_PX * k0)
            .collect();
        let (k, l) = height_fit(&fit_points(&fine)).unwrap_or((k0, l0));
        let used = if fine.len() >= MIN_LENGTH_POINTS {
            &fine[..]
        } else {
            &along[..half]
        };
        if k - 1.0 >= MIN_GROWTH && l > 0.0 {
            // The near end is on the road: the rear driving away, the front driving towards.
            let away = used.iter().filter(|f| f.d > 0.0).count() * 2 >= used.len();
            let span = if away {
                let rear = median(&used.iter().map(|f| f.span.0).collect::<Vec<_>>())?;
                (rear, rear + l)
            } else {
                let front = median(&used.iter().map(|f| f.span.1).collect::<Vec<_>>())?;
                (front - l, front)
            };
            return Some((l, span));
        }
    }
    // Far away a vehicle is a few rows tall and a row is metres long (and a box a pixel too
    // large is metres too long): only the frames where the box is at least three quarters as
    // tall as it gets are measured.
    let tallest = frames.iter().map(|f| f.height).max()?;
    let near: Vec<&FrameLength> = frames
        .iter()
        .filter(|f| 4 * f.height >= 3 * tallest)
        .collect();
    let l = median(&near.iter().map(|f| f.len).collect::<Vec<_>>())?;
    let mid = median(
        &near
            .iter()
            .map(|f| (f.span.0 + f.span.1) / 2.0)
            .collect::<Vec<_>>(),
    )?;
    Some((l, (mid - l / 2.0, mid + l / 2.0)))
}

/// The Theil-Sen fit of fitted length against distance from the camera over `frames`
/// (`(|d|, len, _)`): `(k, l)`, the top's growth factor and the length; `None` with fewer than
/// [`MIN_LENGTH_POINTS`] frames or a range of distances under [`MIN_LENGTH_SPAN_M`].
fn height_fit(frames: &[(f64, f64, f64)]) -> Option<(f64, f64)> {
    let lo = frames.iter().map(|f| f.0).fold(f64::INFINITY, f64::min);
    let hi = frames.iter().map(|f| f.0).fold(f64::NEG_INFINITY, f64::max);
    if frames.len() < MIN_LENGTH_POINTS || hi - lo < MIN_LENGTH_SPAN_M {
        return None;
    }
    let pts: Vec<(f64, f64)> = frames.iter().map(|f| (f.0, f.1)).collect();
    let (slope, _) = theil_sen(&pts)?;
    let k = 1.0 + slope.max(0.0);
    let l: Vec<f64> = pts.iter().map(|(d, e)| (e - (k - 1.0) * d) / k).collect();
    Some((k, median(&l)?))
}

/// When the reference point passed `line`: the sign change of its signed distance from the line
/// (on the ground with a point calibration, else in the image) nearest to the counted frame's
/// time `pts`, interpolated linearly between the two frames; `pts` if there is none.
fn crossing_time(
    line: &CountingLine,
    points: &[TrackPoint],
    pts: f64,
    ground: Option<&GroundCalibration>,
) -> f64 {
    let img = |p: &[f32; 2]| [p[0] as f64, p[1] as f64];
    let on_ground =
        ground.and_then(|c| Some((c, c.ground(img(&line.start))?, c.ground(img(&line.end))?)));
    let (a, b) = on_ground.map_or((img(&line.start), img(&line.end)), |(_, a, b)| (a, b));
    let to_plane = |p: [f64; 2]| match on_ground {
        Some((cal, _, _)) => cal.ground(p),
        None => Some(p),
    };
    let side = |p: [f64; 2]| (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]);
    let mut best: Option<(f64, f64)> = None;
    let mut prev: Option<(f64, f64)> = None;
    for p in points {
        let Some(q) = to_plane(p.reference()) else {
            prev = None;
            continue;
        };
        let s = side(q);
        if let Some((t0, s0)) = prev
            && s0 != 0.0
            && (s0 < 0.0) != (s < 0.0)
        {
            let t = t0 + (p.pts_seconds - t0) * s0 / (s0 - s);
            if best.is_none_or(|(_, d)| (t - pts).abs() < d) {
                best = Some((t, (t - pts).abs()));
            }
        }
        prev = Some((p.pts_seconds, s));
    }
    best.map_or(pts, |(t, _)| t)
}

/// Least-squares slope of distance along `dir` against time over the positions within the spot
/// window around `time_s` (the nearest [`MIN_SPOT_POINTS`] when the window holds fewer).
fn spot_speed(
    track: &[GroundPoint],
    dir: [f64; 2],
    time_s: f64,
    cfg: &MeasuresConfig,
) -> Option<f64> {
    let mut near: Vec<&GroundPoint> = track
        .iter()
        .filter(|g| (g.pts_seconds - time_s).abs() <= cfg.spot_window_s)
        .collect();
    if near.len() < MIN_SPOT_POINTS {
        let mut all: Vec<&GroundPoint> = track.iter().collect();
        all.sort_by(|a, b| {
            (a.pts_seconds - time_s)
                .abs()
                .total_cmp(&(b.pts_seconds - time_s).abs())
        });
        near = all.into_iter().take(MIN_SPOT_POINTS).collect();
    }
    if near.len() < MIN_SPOT_POINTS {
        return None;
    }
    let s: Vec<(f64, f64)> = near
        .iter()
        .map(|g| (g.pts_seconds, g.x_m * dir[0] + g.y_m * dir[1]))
        .collect();
    ls_slope(&s).filter(|v| *v > 0.0)
}
