//! Rendering: the static road picture (made once), vehicles, the global gain and sensor noise.

use crate::geometry::{Geometry, Rect};
use crate::plan::{Direction, ROAD_RGB, Vehicle, VehicleKind, mix};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Seed stream of the road texture.
const TEXTURE_STREAM: u64 = 0x7e87_0000_0000_0002;
/// Seed stream of the swaying texture.
const SWAY_STREAM: u64 = 0x5a4a_0000_0000_0004;
/// Rows of the swaying regions, as fractions of the frame height. Roadwatch choice: beside the
/// counting line and most of the road below it.
const SWAY_ROWS: [f64; 2] = [0.25, 0.95];
/// Clearance between a swaying region and the road edge, in lanes. Roadwatch choice.
const SWAY_CLEARANCE_LANES: f64 = 0.05;
/// Tree-like colour of the swaying texture and the amplitudes of its coarse and fine noise.
const TREE_RGB: [f32; 3] = [55.0, 85.0, 40.0];
const TREE_COARSE: f32 = 45.0;
const TREE_FINE: f32 = 30.0;

/// Seed stream of the per-frame sensor noise.
const NOISE_STREAM: u64 = 0x0015_e000_0000_0003;
/// Entries in the table of standard normal samples the noise is drawn from (12-bit indices).
const NOISE_TABLE_LEN: usize = 4096;

/// Lane marking colour.
const MARKING_RGB: [f32; 3] = [222.0, 222.0, 215.0];
/// Hard shoulder colour.
const SHOULDER_RGB: [f32; 3] = [122.0, 120.0, 116.0];
/// Grass verge colour.
const GRASS_RGB: [f32; 3] = [72.0, 108.0, 52.0];
/// Half width of a lane marking at scale 1, pixels.
const MARKING_HALF_WIDTH_PX: f64 = 1.4;
/// Dashed markings: period and dash length along the road, world pixels at scale 1.
const DASH_PERIOD_PX: f64 = 64.0;
const DASH_LENGTH_PX: f64 = 26.0;
/// Width of the hard shoulder beyond the road edge, in lanes.
const SHOULDER_LANES: f64 = 0.18;

/// Value noise: a coarse grid of random values in `-1..1`, bilinearly interpolated.
struct ValueNoise {
    cell: f64,
    cols: usize,
    values: Vec<f32>,
}

impl ValueNoise {
    fn new(rng: &mut ChaCha8Rng, width: u32, height: u32, cell: f64) -> Self {
        let cols = (width as f64 / cell).ceil() as usize + 2;
        let rows = (height as f64 / cell).ceil() as usize + 2;
        let values = (0..cols * rows)
            .map(|_| rng.random_range(-1.0f32..1.0))
            .collect();
        Self { cell, cols, values }
    }

    fn at(&self, x: u32, y: u32) -> f32 {
        let fx = x as f64 / self.cell;
        let fy = y as f64 / self.cell;
        let (ix, iy) = (fx as usize, fy as usize);
        let (tx, ty) = ((fx - ix as f64) as f32, (fy - iy as f64) as f32);
        let v = |c: usize, r: usize| self.values[r * self.cols + c];
        let top = v(ix, iy) * (1.0 - tx) + v(ix + 1, iy) * tx;
        let bottom = v(ix, iy + 1) * (1.0 - tx) + v(ix + 1, iy + 1) * tx;
        top * (1.0 - ty) + bottom * ty
    }
}

/// The empty road, interleaved RGB, before gain and noise.
pub(crate) fn road_background(g: &Geometry, seed: u64) -> Vec<u8> {
    let mut rng = ChaCha8Rng::seed_from_u64(mix(seed ^ TEXTURE_STREAM));
    let blotch = ValueNoise::new(&mut rng, g.width, g.height, 14.0 * g.k);
    let patches = ValueNoise::new(&mut rng, g.width, g.height, 40.0 * g.k);
    let lanes = g.lanes as f64;
    let mut out = vec![0u8; g.width as usize * g.height as usize * 3];
    for y in 0..g.height {
        let yf = y as f64 + 0.5;
        let px_per_lane = g.lane_w * g.scale(yf);
        let z = g.z_of_y(yf);
        let dash_on = z.rem_euclid(DASH_PERIOD_PX) < DASH_LENGTH_PX;
        let mark_half = MARKING_HALF_WIDTH_PX * g.k * g.scale(yf) / px_per_lane;
        for x in 0..g.width {
            let u = g.u_of(x as f64 + 0.5, yf);
            let grain: f32 = rng.random_range(-6.0f32..6.0);
            let tint: [f32; 3] = [
                rng.random_range(-1.5f32..1.5),
                rng.random_range(-1.5f32..1.5),
                rng.random_range(-1.5f32..1.5),
            ];
            let b = blotch.at(x, y);
            let p = patches.at(x, y);
            let mut rgb = if (0.0..=lanes).contains(&u) {
                let near = |c: f64| (u - c).abs() <= mark_half;
                let marking = near(0.08)
                    || near(lanes - 0.08)
                    || near(g.n_down as f64 - 0.06)
                    || near(g.n_down as f64 + 0.06)
                    || (dash_on
                        && (1..g.lanes)
                            .filter(|&l| l != g.n_down)
                            .any(|l| near(l as f64)));
                if marking {
                    MARKING_RGB.map(|c| c + 0.4 * grain)
                } else {
                    ROAD_RGB.map(|c| c + grain + 5.0 * b + 3.0 * p)
                }
            } else if u > -SHOULDER_LANES && u < lanes + SHOULDER_LANES {
                SHOULDER_RGB.map(|c| c + grain + 4.0 * b)
            } else {
                let shade = 14.0 * b + 10.0 * p;
                [
                    GRASS_RGB[0] + grain + shade,
                    GRASS_RGB[1] + 1.3 * grain + 1.2 * shade,
                    GRASS_RGB[2] + grain + 0.6 * shade,
                ]
            };
            for (c, t) in rgb.iter_mut().zip(tint) {
                *c += t;
            }
            let i = (y as usize * g.width as usize + x as usize) * 3;
            for c in 0..3 {
                out[i + c] = rgb[c].round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    out
}

/// Tree-like textured regions on both verges that sway sideways ([`crate::Condition::Sway`]).
#[derive(Debug, Clone)]
pub(crate) struct Sway {
    /// Per frame row, the column ranges `x0..x1` of the region (empty if none).
    rows: Vec<[(u32, u32); 2]>,
    /// Texture, RGB as `f32`, `tex_w` wide: column `x + pad` is frame column `x` at rest.
    texture: Vec<f32>,
    tex_w: usize,
    pad: usize,
}

impl Sway {
    /// The regions of `g`'s verges and their texture for `seed`.
    pub fn new(g: &Geometry, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(mix(seed ^ SWAY_STREAM));
        let pad = crate::config::SWAY_AMPLITUDE_PX.ceil() as usize + 2;
        let tex_w = g.width as usize + 2 * pad;
        let coarse = ValueNoise::new(&mut rng, tex_w as u32, g.height, 6.0 * g.k);
        let fine = ValueNoise::new(&mut rng, tex_w as u32, g.height, 2.0 * g.k);
        let mut texture = Vec::with_capacity(tex_w * g.height as usize * 3);
        for y in 0..g.height {
            for x in 0..tex_w as u32 {
                let v = TREE_COARSE * coarse.at(x, y) + TREE_FINE * fine.at(x, y);
                texture.extend([
                    TREE_RGB[0] + v,
                    TREE_RGB[1] + 1.2 * v,
                    TREE_RGB[2] + 0.8 * v,
                ]);
            }
        }
        let lanes = g.lanes as f64;
        let edge = SHOULDER_LANES + SWAY_CLEARANCE_LANES;
        let rows = (0..g.height)
            .map(|y| {
                let yf = y as f64 + 0.5;
                let f = yf / g.height as f64;
                if !(SWAY_ROWS[0]..=SWAY_ROWS[1]).contains(&f) {
                    return [(0, 0); 2];
                }
                let left = g.x_of(-edge, yf).floor().clamp(0.0, g.width as f64) as u32;
                let right = g.x_of(lanes + edge, yf).ceil().clamp(0.0, g.width as f64) as u32;
                [(0, left), (right, g.width)]
            })
            .collect();
        Self {
            rows,
            texture,
            tex_w,
            pad,
        }
    }

    /// Draws the regions of frame `index` into an RGB buffer of the scene's size: the texture
    /// shifted sideways by `A sin(2 pi index / P + y / 20)` (bilinear in x).
    pub fn draw(&self, buf: &mut [u8], width: u32, index: u32) {
        let amp = crate::config::SWAY_AMPLITUDE_PX;
        let period = crate::config::SWAY_PERIOD_FRAMES;
        for (y, ranges) in self.rows.iter().enumerate() {
            let phase = std::f32::consts::TAU * index as f32 / period + y as f32 / 20.0;
            let shift = amp * phase.sin();
            let tex_row = &self.texture[y * self.tex_w * 3..(y + 1) * self.tex_w * 3];
            for &(x0, x1) in ranges {
                for x in x0..x1 {
                    let xs = x as f32 + self.pad as f32 + shift;
                    let i0 = (xs.floor() as usize).min(self.tex_w - 2);
                    let t = xs - i0 as f32;
                    let o = (y * width as usize + x as usize) * 3;
                    for c in 0..3 {
                        let a = tex_row[i0 * 3 + c];
                        let b = tex_row[(i0 + 1) * 3 + c];
                        buf[o + c] = (a + (b - a) * t).round().clamp(0.0, 255.0) as u8;
                    }
                }
            }
        }
    }
}

/// Copies `src` into `dst` (both RGB, `width` x `height`) shifted by `(dx, dy)`: the content moves
/// right by `dx` and down by `dy`, the uncovered border repeats the edge.
pub(crate) fn copy_shifted(dst: &mut [u8], src: &[u8], width: u32, height: u32, dx: i32, dy: i32) {
    let (w, h) = (width as i32, height as i32);
    for y in 0..h {
        let sy = (y - dy).clamp(0, h - 1);
        for x in 0..w {
            let sx = (x - dx).clamp(0, w - 1);
            let d = ((y * w + x) * 3) as usize;
            let s = ((sy * w + sx) * 3) as usize;
            dst[d..d + 3].copy_from_slice(&src[s..s + 3]);
        }
    }
}

/// Darkens the road under a cast shadow `rect` (clipped here) to [`crate::config::SHADOW_GAIN`].
pub(crate) fn draw_shadow(buf: &mut [u8], width: u32, height: u32, rect: &Rect) {
    let Some(c) = rect.clip(width, height) else {
        return;
    };
    for y in c.y0..c.y1 {
        let row = &mut buf[(y as usize * width as usize + c.x0 as usize) * 3
            ..(y as usize * width as usize + c.x1 as usize) * 3];
        for v in row {
            *v = (*v as f32 * crate::config::SHADOW_GAIN).round() as u8;
        }
    }
}

/// Passes an RGB buffer through a JPEG encoder and decoder at `quality` (left as it is if the
/// codec fails, which it does not on valid sizes).
pub(crate) fn jpeg_round_trip(buf: &mut [u8], width: u32, height: u32, quality: u8) {
    let mut bytes = Vec::new();
    let encoder = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality);
    if image::ImageEncoder::write_image(encoder, buf, width, height, image::ExtendedColorType::Rgb8)
        .is_err()
    {
        return;
    }
    if let Ok(img) = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg) {
        let rgb = img.to_rgb8();
        if rgb.as_raw().len() == buf.len() {
            buf.copy_from_slice(rgb.as_raw());
        }
    }
}

/// A table of [`NOISE_TABLE_LEN`] standard normal samples scaled by `sigma` (Box-Muller from a
/// fixed seed).
pub(crate) fn noise_table(sigma: f32) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(0x0005_ca1e);
    let mut t = Vec::with_capacity(NOISE_TABLE_LEN);
    while t.len() < NOISE_TABLE_LEN {
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random();
        let r = (-2.0 * u1.ln()).sqrt();
        let a = std::f64::consts::TAU * u2;
        t.push((r * a.cos()) as f32 * sigma);
        t.push((r * a.sin()) as f32 * sigma);
    }
    t.truncate(NOISE_TABLE_LEN);
    t
}

fn shade(c: [u8; 3], f: f32, add: f32) -> [u8; 3] {
    c.map(|v| (v as f32 * f + add).round().clamp(0.0, 255.0) as u8)
}

/// Precomputed shades of one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Livery {
    body: [u8; 3],
    edge: [u8; 3],
    bonnet: [u8; 3],
    glass: [u8; 3],
    roof: [u8; 3],
    cargo: [u8; 3],
    cargo_edge: [u8; 3],
    kind: VehicleKind,
    down: bool,
}

impl Livery {
    pub fn of(v: &Vehicle) -> Self {
        Self {
            body: v.colour,
            edge: shade(v.colour, 0.72, 0.0),
            bonnet: shade(v.colour, 0.9, 0.0),
            glass: shade(v.colour, 0.25, 18.0),
            roof: shade(v.colour, 1.1, 6.0),
            cargo: v.colour2,
            cargo_edge: shade(v.colour2, 0.75, 0.0),
            kind: v.kind,
            down: v.dir == Direction::Down,
        }
    }

    /// Colour at `along` (0 = front, 1 = back) and `across` (0..1) fractions of the silhouette.
    fn colour(&self, along: f32, across: f32, border: bool) -> [u8; 3] {
        let inner = |m: f32| across > m && across < 1.0 - m;
        match self.kind {
            VehicleKind::Lorry => {
                if along < 0.26 {
                    if border {
                        self.edge
                    } else if (0.05..0.17).contains(&along) && inner(0.12) {
                        self.glass
                    } else {
                        self.body
                    }
                } else if along < 0.29 {
                    self.edge
                } else if border || (0.6..0.63).contains(&along) {
                    self.cargo_edge
                } else {
                    self.cargo
                }
            }
            VehicleKind::Car | VehicleKind::Van => {
                let roof_end = if self.kind == VehicleKind::Car {
                    0.72
                } else {
                    0.9
                };
                if border {
                    self.edge
                } else if along < 0.12 {
                    self.bonnet
                } else if (0.18..0.36).contains(&along) && inner(0.14) {
                    self.glass
                } else if (0.36..roof_end).contains(&along) && inner(0.12) {
                    self.roof
                } else if (roof_end..roof_end + 0.12).contains(&along) && inner(0.18) {
                    self.glass
                } else {
                    self.body
                }
            }
        }
    }
}

/// Draws one vehicle silhouette `rect` (clipped to the frame here) into an RGB buffer.
pub(crate) fn draw_vehicle(buf: &mut [u8], width: u32, height: u32, rect: &Rect, livery: &Livery) {
    let Some(c) = rect.clip(width, height) else {
        return;
    };
    let h = (rect.y1 - rect.y0) as f32;
    let w = (rect.x1 - rect.x0) as f32;
    for y in c.y0..c.y1 {
        let from_top = (y - rect.y0) as f32 + 0.5;
        let along = if livery.down {
            1.0 - from_top / h
        } else {
            from_top / h
        };
        let end_row = y == rect.y0 || y == rect.y1 - 1;
        let row = &mut buf[(y as usize * width as usize + c.x0 as usize) * 3
            ..(y as usize * width as usize + c.x1 as usize) * 3];
        for (px, x) in row.chunks_exact_mut(3).zip(c.x0..c.x1) {
            let across = ((x - rect.x0) as f32 + 0.5) / w;
            let border = end_row || x == rect.x0 || x == rect.x1 - 1;
            px.copy_from_slice(&livery.colour(along, across, border));
        }
    }
}

/// Applies the global gain and per-frame seeded noise in place: `v' = clamp(round(v * gain + n))`.
pub(crate) fn expose(buf: &mut [u8], gain: f32, table: &[f32], seed: u64, index: u32) {
    let mut rng = ChaCha8Rng::seed_from_u64(mix(mix(seed ^ NOISE_STREAM) ^ index as u64));
    // `v * gain + 0.5`, so that truncating after adding the noise rounds to nearest; the cast
    // saturates at 0 and 255.
    let mut lut = [0f32; 256];
    for (v, l) in lut.iter_mut().enumerate() {
        *l = v as f32 * gain + 0.5;
    }
    let table: &[f32; NOISE_TABLE_LEN] = match table.try_into() {
        Ok(t) => t,
        Err(_) => return,
    };
    let mask = NOISE_TABLE_LEN - 1;
    for chunk in buf.chunks_mut(5) {
        let mut r = rng.next_u64();
        for v in chunk {
            *v = (lut[*v as usize] + table[r as usize & mask]) as u8;
            r >>= 12;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_table_has_the_asked_spread() {
        let t = noise_table(2.5);
        let mean = t.iter().sum::<f32>() / t.len() as f32;
        let var = t.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / t.len() as f32;
        assert!(mean.abs() < 0.15, "{mean}");
        assert!((var.sqrt() - 2.5).abs() < 0.15, "{}", var.sqrt());
    }

    #[test]
    fn expose_without_noise_is_the_gain() {
        let mut buf = vec![100u8, 200, 0, 10, 255, 1, 2];
        expose(&mut buf, 1.1, &noise_table(0.0), 1, 0);
        assert_eq!(buf, vec![110, 220, 0, 11, 255, 1, 2]);
    }

    #[test]
    fn vehicle_stays_inside_its_rect() {
        let v = crate::plan::tests_support::vehicle();
        let l = Livery::of(&v);
        let mut buf = vec![7u8; 6 * 5 * 3];
        let r = Rect {
            x0: -1,
            y0: 1,
            x1: 3,
            y1: 4,
        };
        draw_vehicle(&mut buf, 6, 5, &r, &l);
        for y in 0..5 {
            for x in 0..6 {
                let i = (y * 6 + x) * 3;
                let inside = x < 3 && (1..4).contains(&y);
                assert_eq!(buf[i..i + 3] == [7, 7, 7], !inside, "({x}, {y})");
            }
        }
    }
}
