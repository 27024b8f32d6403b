//! Camera-shake registration (roadwatch's addition, issue 9 point 3): each frame is aligned to the
//! background by a whole-pixel global shift before detection, so that a camera on a mast that
//! shakes by a pixel or two does not turn every edge of the road into foreground.
//!
//! The shift is the one of `-r..=r` in x and y (`r` = `background.register_px`) with the least
//! sum of absolute grey differences between the frame and the background at a sparse set of
//! *anchor* pixels: in each [`CELL_PX`] x [`CELL_PX`] cell of the background, the pixel with the
//! strongest grey gradient (re-chosen every [`ANCHOR_REFRESH_FRAMES`] frames). About 1,200
//! anchors at 320x240: first the last frame's shift and its 8 neighbours on all of them (~11,000
//! differences); if that shift's sum is below [`ACCEPT_RATIO`] of each neighbour's, the camera
//! has not moved on and that is the shift (a steady camera: every frame of CDnet highway, 57 of
//! 485 of SBI HighwayI). Otherwise every shift on a quarter of the anchors, then the best and its
//! neighbours on all, ~35,000 differences for `r` = 4. A camera shaking by 2 px around its rest position is
//! up to 4 px from the position of the frame the background started from, hence `r` = 4. The frame is moved only when
//! the best shift's sum is below [`ACCEPT_RATIO`] of the zero shift's, so a steady camera keeps
//! its frames as they are.
//!
//! A camera that drifts (a mast that bends in the sun and the wind: one real 640x360 view slides
//! ~100 px in 24 s) soon leaves that window: the window is centred on the camera's *rest*
//! position ([`Registration::rest`]), the median of the shifts of the last [`REST_FRAMES`]
//! frames in each axis (zero before the first frame). The search then follows the camera as far as it
//! slides, up to about `(r - 1) / (REST_FRAMES / 2)` px a frame (0.4 px for `r` = 4), and the
//! anchors used are those whose pixel stays inside the frame over the window. A steady camera's
//! rest stays zero; a shaking one's is where it shakes around. A camera knocked further than the
//! window in one frame leaves the window without a clear minimum (its least coarse sum above
//! [`JUMP_RATIO`] of their median): the same search then runs over [`JUMP_PX`] around the rest,
//! and a shift found beyond the window is the camera's new rest at once.
//!
//! The aligned frame is what the detector, the tracker and the counting lines see: all are then
//! in the background's coordinates, which are the road's (those of the first frames, which the
//! counting lines are drawn on). Where the shift brings in no pixel of the frame (a strip as wide
//! as the shift along the borders the camera turned away from), the aligned frame is the
//! background itself (rounded): nothing there differs from the background, so nothing there is
//! foreground, and the model there is kept until the camera sees it again.

use crate::background::{Background, to_u8};
use crate::frame::{Mask, RgbFrame};

/// Side of the cells in which one anchor is chosen, pixels. Roadwatch choice: ~1,200 anchors at
/// 320x240, enough for a clear minimum with vehicles covering a quarter of them.
pub const CELL_PX: u32 = 8;
/// Frames between two choices of the anchors. Roadwatch choice: the background changes slowly.
pub const ANCHOR_REFRESH_FRAMES: u64 = 64;
/// The best shift is used only if its sum of differences is below this share of the zero
/// shift's. Roadwatch choice: a shaken frame's zero shift is far worse (measured on the synthetic
/// jitter scenes: ratio ~0.3-0.6); a steady camera's best is the zero shift or within noise of it.
pub const ACCEPT_RATIO: f32 = 0.8;
/// The coarse search uses every `COARSE_STEP`-th anchor. Roadwatch choice: ~300 anchors still
/// give a clear minimum; the fine search around it uses all.
pub const COARSE_STEP: usize = 4;
/// Smallest gradient (sum of the absolute grey differences to the right and below, grey levels of
/// `R + G + B`) for a pixel to be an anchor. Roadwatch choice: flat road says nothing of a shift.
pub const MIN_ANCHOR_GRADIENT: f32 = 24.0;
/// Frames whose shifts' median is the camera's rest, the centre of the search window. Roadwatch
/// choice: half of it is the lag behind a sliding camera, 0.8 px at the 0.11 px a frame of the
/// synthetic drift scenes, while a shake of a few frames does not move the rest.
pub const REST_FRAMES: usize = 15;
/// Radius of the search around the rest when the window holds no clear minimum (the camera was
/// knocked or turned further than the window in one frame), pixels. Roadwatch choice: a jump of
/// a twentieth of a 320 px frame; the search costs ~300,000 differences, on such frames only.
pub const JUMP_PX: i32 = 16;
/// The window holds no clear minimum when its least coarse sum is above this share of the
/// median of its coarse sums. Roadwatch choice: at the right shift the high-gradient anchors
/// match and the sum is a fraction of a wrong shift's (0.3-0.6 on the synthetic jitter scenes,
/// against the rest); when every shift of the window is wrong they are alike, the least of 81
/// about 0.9 of their median.
pub const JUMP_RATIO: f32 = 0.75;

/// Where the camera is ([`Registration::camera`]); the default is at zero, as before the first
/// frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CameraState {
    /// The shift found for the last frame registered, where the next search starts.
    previous: (i32, i32),
    /// The camera's rest position: the centre of the search window, where a frame is left
    /// when no shift is clearly better (module documentation); the median of `recent`.
    rest: (i32, i32),
    /// The shifts of the last [`REST_FRAMES`] frames, a ring whose oldest is at `next`.
    recent: [(i32, i32); REST_FRAMES],
    next: usize,
}

impl CameraState {
    /// Takes the shift of a frame: the last shift, and the rest, the median of the last
    /// [`REST_FRAMES`] in each axis.
    fn follow(&mut self, shift: (i32, i32)) {
        self.previous = shift;
        self.recent[self.next] = shift;
        self.next = (self.next + 1) % REST_FRAMES;
        let median = |axis: fn((i32, i32)) -> i32| {
            let mut v = self.recent.map(axis);
            v.sort_unstable();
            v[(REST_FRAMES - 1) / 2]
        };
        self.rest = (median(|d| d.0), median(|d| d.1));
    }

    /// A jump beyond the window: the camera rests at `shift` from now on.
    fn jump_to(&mut self, shift: (i32, i32)) {
        self.recent = [shift; REST_FRAMES];
        self.follow(shift);
    }
}

/// The registration state: the anchors and the aligned frame's buffer.
#[derive(Debug, Clone, Default)]
pub struct Registration {
    /// Anchor pixels `(x, y)`, at least `r` from every border.
    anchors: Vec<(u32, u32)>,
    /// Frames registered since the anchors were chosen.
    age: u64,
    /// Radius the anchors were chosen for, and the frame size.
    chosen_for: Option<(u32, (u32, u32))>,
    /// The aligned frame.
    aligned: Option<RgbFrame>,
    /// The last shift applied.
    shift: (i32, i32),
    /// Where the camera is: the last shift and the rest.
    camera: CameraState,
    /// The anchors whose pixel is inside the frame for every shift of this frame's window
    /// (all of them while the rest is zero).
    active: Vec<(u32, u32)>,
    /// Frames that needed the wide search.
    wide_searches: u64,
    /// Frames whose wide search ended at its edge and searched the jump radius.
    jumps: u64,
    /// Scratch of [`Registration::estimate`]: the background's grey at each anchor this frame,
    /// the shifts tried and their sums, and those sums sorted (for their median).
    anchor_grey: Vec<f32>,
    shifts: Vec<(i32, i32)>,
    sums: Vec<f32>,
    sorted: Vec<f32>,
}

/// The median of `v` (the upper one of an even count), 0 for none, sorted in `scratch`.
fn median(v: &[f32], scratch: &mut Vec<f32>) -> f32 {
    scratch.clear();
    scratch.extend_from_slice(v);
    scratch.sort_unstable_by(f32::total_cmp);
    scratch.get(scratch.len() / 2).copied().unwrap_or(0.0)
}

/// The `anchors` inside a `w` x `h` frame for every shift within `r + 1` of `rest`.
fn active_for(
    anchors: &[(u32, u32)],
    (w, h): (u32, u32),
    r: i32,
    (rx, ry): (i32, i32),
) -> impl Iterator<Item = (u32, u32)> + '_ {
    let (w, h) = (w as i32, h as i32);
    let m = r + 1;
    anchors.iter().copied().filter(move |&(x, y)| {
        let (x, y) = (x as i32 + rx, y as i32 + ry);
        x - m >= 0 && x + m < w && y - m >= 0 && y + m < h
    })
}

/// The shifts of the square of side `2q + 1` around `c`, row by row (`dy`, then `dx`).
fn square(c: (i32, i32), q: i32) -> impl Iterator<Item = (i32, i32)> {
    (-q..=q).flat_map(move |dy| (-q..=q).map(move |dx| (c.0 + dx, c.1 + dy)))
}

#[inline]
fn grey_bg(data: &[f32], width: u32, x: u32, y: u32) -> f32 {
    let i = (y as usize * width as usize + x as usize) * 3;
    data[i] + data[i + 1] + data[i + 2]
}

#[cfg(test)]
#[inline]
fn grey_frame(data: &[u8], width: u32, x: u32, y: u32) -> f32 {
    let i = (y as usize * width as usize + x as usize) * 3;
    (data[i] as u32 + data[i + 1] as u32 + data[i + 2] as u32) as f32
}

impl Registration {
    /// The shift `(dx, dy)` applied to the last frame: its content had moved right by `dx` and
    /// down by `dy` against the background.
    pub fn last_shift(&self) -> (i32, i32) {
        self.shift
    }

    fn choose_anchors(&mut self, bg: &Background, r: u32) {
        let (w, h) = bg.size();
        let data = bg.as_raw();
        self.anchors.clear();
        let m = r + 1;
        if w <= 2 * m + 1 || h <= 2 * m + 1 {
            return;
        }
        let mut y0 = m;
        while y0 + 1 < h - m {
            let y1 = (y0 + CELL_PX).min(h - m - 1);
            let mut x0 = m;
            while x0 + 1 < w - m {
                let x1 = (x0 + CELL_PX).min(w - m - 1);
                let mut best = (MIN_ANCHOR_GRADIENT, None);
                for y in y0..y1 {
                    for x in x0..x1 {
                        let c = grey_bg(data, w, x, y);
                        let g = (grey_bg(data, w, x + 1, y) - c).abs()
                            + (grey_bg(data, w, x, y + 1) - c).abs();
                        if g > best.0 {
                            best = (g, Some((x, y)));
                        }
                    }
                }
                if let Some(p) = best.1 {
                    self.anchors.push(p);
                }
                x0 += CELL_PX;
            }
            y0 += CELL_PX;
        }
    }

    /// Sum of absolute grey differences between `frame` shifted by `(dx, dy)` and `bg` at every
    /// `step`-th of the active anchors: the plain definition, which [`Registration::sads`]
    /// computes for many shifts at once with the same bits.
    #[cfg(test)]
    fn sad(&self, frame: &RgbFrame, bg: &Background, d: (i32, i32), step: usize) -> f32 {
        Self::sad_on(&self.active, frame, bg, d, step)
    }

    /// [`Registration::sad`] on the anchors `active`.
    #[cfg(test)]
    fn sad_on(
        active: &[(u32, u32)],
        frame: &RgbFrame,
        bg: &Background,
        (dx, dy): (i32, i32),
        step: usize,
    ) -> f32 {
        let w = frame.width();
        let (f, b) = (frame.as_raw(), bg.as_raw());
        // The frame's content moved by (dx, dy): frame(x + dx, y + dy) = bg(x, y).
        active
            .iter()
            .step_by(step)
            .map(|&(x, y)| {
                let fx = (x as i32 + dx) as u32;
                let fy = (y as i32 + dy) as u32;
                (grey_frame(f, w, fx, fy) - grey_bg(b, w, x, y)).abs()
            })
            .sum()
    }

    /// `Registration::sad` of each shift of the square of side `2q + 1` around `centre` into
    /// `self.sums`, row by row (`dy` then `dx`, as `self.shifts` lists them), bit for bit: each
    /// sum adds the same terms in the same order (anchor after anchor), but the anchors are the
    /// outer loop, so that the shifts' sums are independent chains, the background's grey at an
    /// anchor is taken once (from `self.anchor_grey`, filled by [`Registration::estimate`]) and
    /// each row of the square is one contiguous run of the frame's pixels. The shifts must keep
    /// the active anchors inside the frame (within `r + 1` of the rest, see
    /// `Registration::activate`).
    fn sads(&mut self, frame: &RgbFrame, step: usize, centre: (i32, i32), q: i32) {
        let w = frame.width() as usize;
        let f = frame.as_raw();
        let n = (2 * q + 1) as usize;
        self.shifts.clear();
        self.shifts.extend(square(centre, q));
        self.sums.clear();
        self.sums.resize(n * n, 0.0);
        for (&(x, y), &gb) in self.active.iter().zip(&self.anchor_grey).step_by(step) {
            let x0 = (x as i32 + centre.0 - q) as usize;
            let y0 = y as i32 + centre.1 - q;
            for (j, sums) in self.sums.chunks_exact_mut(n).enumerate() {
                let start = 3 * ((y0 + j as i32) as usize * w + x0);
                let run = &f[start..start + 3 * n];
                for (s, p) in sums.iter_mut().zip(run.chunks_exact(3)) {
                    let gf = (p[0] as u32 + p[1] as u32 + p[2] as u32) as f32;
                    *s += (gf - gb).abs();
                }
            }
        }
    }

    /// The first of `self.shifts` within `r` of the rest with the least of `self.sums` (a later
    /// one must be strictly smaller), and its sum.
    fn best_of(&self, r: i32) -> ((i32, i32), f32) {
        self.shifts
            .iter()
            .zip(&self.sums)
            .filter(|(d, _)| self.in_window(**d, r))
            .fold(
                ((0, 0), f32::INFINITY),
                |a, (&d, &s)| {
                    if s < a.1 { (d, s) } else { a }
                },
            )
    }

    /// Whether shift `d` is within `r` of the rest in both axes.
    fn in_window(&self, d: (i32, i32), r: i32) -> bool {
        let rest = self.camera.rest;
        (d.0 - rest.0).abs() <= r && (d.1 - rest.1).abs() <= r
    }

    /// Lists the anchors whose pixel stays inside a `w` x `h` frame for every shift within
    /// `r + 1` of the rest (every anchor while the rest is zero: they are chosen `r + 1` from
    /// the borders).
    fn activate(&mut self, size: (u32, u32), r: i32, bg: &Background) {
        self.active.clear();
        self.active
            .extend(active_for(&self.anchors, size, r, self.camera.rest));
        let (w, b) = (bg.width(), bg.as_raw());
        self.anchor_grey.clear();
        self.anchor_grey
            .extend(self.active.iter().map(|&(x, y)| grey_bg(b, w, x, y)));
    }

    /// The shift of `frame` against `bg` within `r` of the rest (see the module
    /// documentation): the last frame's shift if it is clearly the least of its neighbourhood,
    /// else every shift on every [`COARSE_STEP`]-th anchor, then the best one and its 8
    /// neighbours on all (the same shift as `Registration::estimate_reference` (tests), the
    /// plain definition).
    fn estimate(&mut self, frame: &RgbFrame, bg: &Background, r: i32) -> (i32, i32) {
        self.activate(frame.size(), r, bg);
        // The last frame's shift first: where its sum is below ACCEPT_RATIO of each of its
        // neighbours' on every anchor, the camera has not moved on and the wide search is
        // skipped. (At the rest the acceptance below keeps it, as it keeps a wide search's
        // rest.)
        let (c, rest) = (self.camera.previous, self.camera.rest);
        if self.in_window(c, r) {
            self.sads(frame, 1, c, 1);
            let centre = self.sums[4]; // the middle of the 3 x 3 square, `c` itself
            let strict = self
                .shifts
                .iter()
                .zip(&self.sums)
                .all(|(d, &s)| *d == c || !self.in_window(*d, r) || centre < ACCEPT_RATIO * s);
            if strict {
                return if centre < ACCEPT_RATIO * self.rest_sum(frame) {
                    c
                } else {
                    rest
                };
            }
        }
        self.wide_searches += 1;
        let (mut coarse, clear) = self.coarse(frame, r);
        let mut radius = r;
        if r < JUMP_PX && !clear {
            // No clear minimum in the window: the camera may have jumped beyond it. The same
            // search over the jump radius, on the anchors inside the frame for it.
            self.jumps += 1;
            self.activate(frame.size(), JUMP_PX, bg);
            (coarse, _) = self.coarse(frame, JUMP_PX);
            radius = JUMP_PX;
        }
        // The best one's neighbours, then the rest (on all anchors too), which is one of them
        // when the best is next to it.
        self.sads(frame, 1, coarse, 1);
        let (best, sad) = self.best_of(radius);
        if sad < ACCEPT_RATIO * self.rest_sum(frame) {
            best
        } else {
            rest
        }
    }

    /// Every shift within `r` of the rest on every [`COARSE_STEP`]-th active anchor: the best
    /// one, and whether it is a clear minimum (its sum at most [`JUMP_RATIO`] of their median).
    fn coarse(&mut self, frame: &RgbFrame, r: i32) -> ((i32, i32), bool) {
        self.sads(frame, COARSE_STEP, self.camera.rest, r);
        let (coarse, least) = self.best_of(r);
        (
            coarse,
            least <= JUMP_RATIO * median(&self.sums, &mut self.sorted),
        )
    }

    /// The rest's sum on every active anchor: from the last [`Registration::sads`] if it was
    /// one of its shifts (on every anchor), else summed now.
    fn rest_sum(&mut self, frame: &RgbFrame) -> f32 {
        let rest = self.camera.rest;
        match self.shifts.iter().position(|&d| d == rest) {
            Some(i) => self.sums[i],
            None => {
                self.sads(frame, 1, rest, 0);
                self.sums[0]
            }
        }
    }

    /// [`Registration::estimate`] by its plain definition with the window around `rest` (the
    /// rest before the frame), the reference of the tests.
    #[cfg(test)]
    fn estimate_reference(
        &self,
        frame: &RgbFrame,
        bg: &Background,
        r: i32,
        rest: (i32, i32),
    ) -> (i32, i32) {
        let search = |r: i32| {
            let active: Vec<_> = active_for(&self.anchors, frame.size(), r, rest).collect();
            let in_window = |d: (i32, i32)| (d.0 - rest.0).abs() <= r && (d.1 - rest.1).abs() <= r;
            let best_of = |shifts: &mut dyn Iterator<Item = (i32, i32)>, step: usize| {
                shifts
                    .map(|d| (d, Self::sad_on(&active, frame, bg, d, step)))
                    .fold(
                        ((0, 0), f32::INFINITY),
                        |a, b| if b.1 < a.1 { b } else { a },
                    )
            };
            let coarse_sums: Vec<f32> = square(rest, r)
                .map(|d| Self::sad_on(&active, frame, bg, d, COARSE_STEP))
                .collect();
            let (coarse, least) = best_of(&mut square(rest, r), COARSE_STEP);
            let clear = least <= JUMP_RATIO * median(&coarse_sums, &mut Vec::new());
            let (best, sad) = best_of(&mut square(coarse, 1).filter(|&d| in_window(d)), 1);
            let accepted = sad < ACCEPT_RATIO * Self::sad_on(&active, frame, bg, rest, 1);
            (best, accepted, clear)
        };
        let (mut best, mut accepted, clear) = search(r);
        if r < JUMP_PX && !clear {
            (best, accepted, _) = search(JUMP_PX);
        }
        if accepted { best } else { rest }
    }

    /// `frame` aligned to `bg` by the best shift within `r` pixels of the camera's rest (`r` =
    /// 0, no background yet or one of another size: `frame` itself); where the shift brings in
    /// no pixel of the frame, the background.
    pub fn align<'a>(
        &'a mut self,
        frame: &'a RgbFrame,
        bg: Option<&Background>,
        r: u32,
    ) -> &'a RgbFrame {
        self.shift = (0, 0);
        let Some(bg) = bg.filter(|b| r > 0 && b.size() == frame.size()) else {
            return frame;
        };
        let key = Some((r, frame.size()));
        if self
            .chosen_for
            .is_some_and(|(_, size)| size != frame.size())
        {
            // A new background of another size: the camera starts again at its rest, zero.
            self.camera = CameraState::default();
        }
        if self.chosen_for != key || self.age >= ANCHOR_REFRESH_FRAMES {
            self.choose_anchors(bg, r);
            self.chosen_for = key;
            self.age = 0;
        }
        self.age += 1;
        let (dx, dy) = self.estimate(frame, bg, r as i32);
        if self.in_window((dx, dy), r as i32) {
            self.camera.follow((dx, dy));
        } else {
            self.camera.jump_to((dx, dy));
        }
        if (dx, dy) == (0, 0) {
            return frame;
        }
        self.shift = (dx, dy);
        let (w, h) = frame.size();
        if self.aligned.as_ref().is_none_or(|a| a.size() != (w, h)) {
            self.aligned = Some(RgbFrame::new(w, h));
        }
        let out = self.aligned.get_or_insert_with(|| RgbFrame::new(w, h));
        shift_into(frame, bg, out, dx, dy);
        out
    }

    /// The camera's rest position: the centre of the search window, the median of the last
    /// [`REST_FRAMES`] shifts in each axis (module documentation).
    pub fn rest(&self) -> (i32, i32) {
        self.camera.rest
    }

    /// Where the camera is: the last shift, the rest and the shifts it is the median of, to be
    /// put back with [`Registration::set_camera`] (the bootstrap's replay registers frames that
    /// are aligned already, which says nothing of the camera).
    pub fn camera(&self) -> CameraState {
        self.camera
    }

    /// Puts back a [`CameraState`] ([`CameraState::default`]: at zero, as before the first frame).
    pub fn set_camera(&mut self, camera: CameraState) {
        self.camera = camera;
    }
}

/// A mask in the background's coordinates (of a frame aligned by `shift`) in the frame's own:
/// `out(x + dx, y + dy) = mask(x, y)`, 0 where the frame shows what the aligned frame does not.
pub fn to_frame_coordinates(mask: &Mask, (dx, dy): (i32, i32)) -> Mask {
    let (w, h) = mask.size();
    let mut out = Mask::new(w, h);
    let (wi, hi) = (w as i32, h as i32);
    let src = mask.as_raw();
    let dst = out.as_raw_mut();
    for y in 0..hi {
        let sy = y - dy;
        if !(0..hi).contains(&sy) {
            continue;
        }
        let (x0, x1) = (dx.clamp(0, wi), (wi + dx).clamp(0, wi));
        if x1 > x0 {
            let d = (y * wi) as usize;
            let s = (sy * wi + x0 - dx) as usize;
            dst[d + x0 as usize..d + x1 as usize].copy_from_slice(&src[s..s + (x1 - x0) as usize]);
        }
    }
    out
}

/// `out(x, y) = frame(x + dx, y + dy)` where that is inside the frame, else the background
/// (rounded as [`Background::to_rgb`]).
fn shift_into(frame: &RgbFrame, bg: &Background, out: &mut RgbFrame, dx: i32, dy: i32) {
    let (w, h) = (frame.width() as i32, frame.height() as i32);
    let src = frame.as_raw();
    let b = bg.as_raw();
    let dst = out.as_raw_mut();
    let row_len = w as usize * 3;
    let from_bg = |d: &mut [u8], b: &[f32]| {
        for (o, &v) in d.iter_mut().zip(b) {
            *o = to_u8(v);
        }
    };
    for y in 0..h {
        let row = y as usize * row_len..(y as usize + 1) * row_len;
        let (d, brow) = (&mut dst[row.clone()], &b[row]);
        let sy = y + dy;
        if !(0..h).contains(&sy) {
            from_bg(d, brow);
            continue;
        }
        let s = &src[sy as usize * row_len..(sy as usize + 1) * row_len];
        // Middle part: a straight copy; the ends are the background's.
        let x0 = (-dx).clamp(0, w) as usize;
        let x1 = (w - dx).clamp(0, w) as usize;
        if x1 > x0 {
            let sx0 = (x0 as i32 + dx) as usize;
            d[x0 * 3..x1 * 3].copy_from_slice(&s[sx0 * 3..(sx0 + x1 - x0) * 3]);
        }
        let x1 = x1.max(x0);
        from_bg(&mut d[..x0 * 3], &brow[..x0 * 3]);
        from_bg(&mut d[x1 * 3..], &brow[x1 * 3..]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A textured frame: a pseudo-random pattern with strong edges.
    fn textured(w: u32, h: u32, dx: i32, dy: i32) -> RgbFrame {
        let mut f = RgbFrame::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let (sx, sy) = (x as i32 - dx, y as i32 - dy);
                let v = ((sx.wrapping_mul(73) ^ sy.wrapping_mul(151)).wrapping_mul(2_654_435) >> 8)
                    & 0xff;
                f.put_pixel(x, y, [v as u8, (v / 2) as u8, 255 - v as u8]);
            }
        }
        f
    }

    #[test]
    fn finds_and_undoes_a_shift() {
        let bg = Background::from_frame(&textured(64, 48, 0, 0));
        let mut reg = Registration::default();
        for (dx, dy) in [(2, -1), (-2, 2), (1, 0), (0, 0)] {
            let shaken = textured(64, 48, dx, dy);
            let aligned = reg.align(&shaken, Some(&bg), 2).clone();
            assert_eq!(reg.last_shift(), (dx, dy));
            // Away from the repeated edges the aligned frame is the background.
            for y in 3..45 {
                for x in 3..61 {
                    assert_eq!(aligned.pixel(x, y), bg.to_rgb().pixel(x, y), "({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn off_or_without_background_is_the_frame() {
        let f = textured(32, 24, 1, 1);
        let bg = Background::from_frame(&textured(32, 24, 0, 0));
        let mut reg = Registration::default();
        assert!(std::ptr::eq(reg.align(&f, Some(&bg), 0), &f));
        assert!(std::ptr::eq(reg.align(&f, None, 2), &f));
        let flat = Background::from_frame(&RgbFrame::new(32, 24));
        // A flat background has no anchors: no shift.
        assert!(std::ptr::eq(reg.align(&f, Some(&flat), 2), &f));
    }

    /// A frame of noise over a textured road, content moved by `(dx, dy)`, from an LCG.
    fn noisy(w: u32, h: u32, dx: i32, dy: i32, seed: u32) -> RgbFrame {
        let base = textured(w, h, dx, dy);
        let mut f = base.clone();
        let mut s = seed;
        for v in f.as_raw_mut() {
            s = s.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            *v = v.saturating_add((s >> 16) as u8 % 9);
        }
        f
    }

    /// The shifts' sums computed together, and the shift chosen from them, against the plain
    /// definitions, bit for bit: frames shaken by every shift of the search and beyond, a
    /// background with fractional values (after running-average updates), radii 1 to 4, anchors
    /// chosen afresh and kept.
    #[test]
    fn the_sums_of_many_shifts_equal_the_plain_sums() {
        let (w, h) = (96, 64);
        let mut bg = Background::from_frame(&noisy(w, h, 0, 0, 1));
        let cfg = crate::background::BackgroundConfig::default();
        for k in 0..3 {
            bg.update(&noisy(w, h, 0, 0, 2 + k), &crate::Mask::new(w, h), &cfg)
                .unwrap();
        }
        assert!(bg.as_raw().iter().any(|v| v.fract() != 0.0));
        let mut chosen = 0;
        for r in 1..=4i32 {
            let mut reg = Registration::default();
            for (k, (dx, dy)) in [(0, 0), (1, -1), (-2, 2), (3, 1), (-4, -3), (5, 0), (2, -5)]
                .into_iter()
                .enumerate()
            {
                let f = noisy(w, h, dx, dy, 10 + k as u32);
                let rest = reg.rest();
                reg.align(&f, Some(&bg), r as u32);
                let want = reg.estimate_reference(&f, &bg, r, rest);
                assert_eq!(reg.last_shift(), want, "r {r}, shake ({dx}, {dy})");
                chosen += usize::from(want != (0, 0));
                for step in [1, COARSE_STEP] {
                    reg.sads(&f, step, rest, r + 1);
                    for (&d, &s) in reg.shifts.iter().zip(&reg.sums) {
                        assert_eq!(s.to_bits(), reg.sad(&f, &bg, d, step).to_bits(), "{d:?}");
                    }
                }
            }
        }
        assert!(chosen >= 10, "shakes found: {chosen}");
    }

    /// A camera that shakes, then rests at one shift for a while, then at another: each frame's
    /// shift is the plain definition's, and the frames at rest skip the wide search.
    #[test]
    fn a_camera_at_rest_skips_the_wide_search_with_the_same_shifts() {
        let (w, h) = (96, 64);
        let bg = Background::from_frame(&noisy(w, h, 0, 0, 1));
        let mut reg = Registration::default();
        let mut shakes = vec![(0, 0); 6];
        shakes.extend([(2, -1); 6]);
        shakes.extend([(-3, 2), (1, 1), (4, -4)]);
        shakes.extend([(-1, 0); 6]);
        for (k, &(dx, dy)) in shakes.iter().enumerate() {
            let f = noisy(w, h, dx, dy, 10 + k as u32);
            let rest = reg.rest();
            reg.align(&f, Some(&bg), 4);
            assert_eq!(
                reg.last_shift(),
                reg.estimate_reference(&f, &bg, 4, rest),
                "frame {k}"
            );
            assert_eq!(reg.last_shift(), (dx, dy), "frame {k}");
        }
        // Each of the 5 changes of shift and nothing else (the first frame is at the start's
        // shift, zero).
        assert_eq!(reg.wide_searches, 5, "of {} frames", shakes.len());
    }

    #[test]
    fn what_the_shift_brings_in_from_outside_is_the_background() {
        let mut f = RgbFrame::new(3, 2);
        for (x, v) in [(0, 1), (1, 2), (2, 3)] {
            f.put_pixel(x, 0, [v, v, v]);
            f.put_pixel(x, 1, [v + 10, v + 10, v + 10]);
        }
        let mut road = RgbFrame::new(3, 2);
        road.as_raw_mut().fill(90);
        let bg = Background::from_frame(&road);
        let mut out = RgbFrame::new(3, 2);
        shift_into(&f, &bg, &mut out, 1, 0);
        assert_eq!(
            out.as_raw(),
            &[
                2, 2, 2, 3, 3, 3, 90, 90, 90, 12, 12, 12, 13, 13, 13, 90, 90, 90
            ]
        );
        shift_into(&f, &bg, &mut out, -2, 1);
        assert_eq!(
            out.as_raw(),
            &[
                90, 90, 90, 90, 90, 90, 11, 11, 11, 90, 90, 90, 90, 90, 90, 90, 90, 90
            ]
        );
        shift_into(&f, &bg, &mut out, 5, 0);
        assert!(out.as_raw().iter().all(|&v| v == 90));
    }

    /// A camera knocked by (11, -7) px in one frame, beyond the window of radius 4, stays there:
    /// the window's best is at its edge, the jump radius finds the shift in that frame, the rest
    /// moves there at once, and the frames after it take the quick path again.
    #[test]
    fn finds_a_camera_knocked_beyond_the_window() {
        let (w, h) = (128, 96);
        let bg = Background::from_frame(&noisy(w, h, 0, 0, 1));
        let mut reg = Registration::default();
        for k in 0..12 {
            let d = if k < 4 { (0, 0) } else { (11, -7) };
            let f = noisy(w, h, d.0, d.1, 10 + k as u32);
            let rest = reg.rest();
            reg.align(&f, Some(&bg), 4);
            assert_eq!(reg.last_shift(), d, "frame {k}");
            assert_eq!(
                reg.last_shift(),
                reg.estimate_reference(&f, &bg, 4, rest),
                "frame {k}"
            );
        }
        assert_eq!(reg.rest(), (11, -7));
        assert_eq!((reg.jumps, reg.wide_searches), (1, 1));
    }

    /// A camera that slides 30 px to the right and 12 px down, a pixel every few frames, over a
    /// road wider than the window: every frame's shift is found (the window follows the camera),
    /// and the aligned frame is the road wherever the frame shows it.
    #[test]
    fn follows_a_camera_that_slides_beyond_the_radius() {
        let (w, h) = (96, 64);
        let bg = Background::from_frame(&noisy(w, h, 0, 0, 1));
        let road = bg.to_rgb();
        let mut reg = Registration::default();
        for k in 0..=90 {
            let (dx, dy) = (k / 3, (k / 3) * 2 / 5);
            let f = noisy(w, h, dx, dy, 10 + k as u32);
            let aligned = reg.align(&f, Some(&bg), 4).clone();
            assert_eq!(reg.last_shift(), (dx, dy), "frame {k}");
            for y in 0..h {
                for x in 0..w {
                    let inside = (x as i32 + dx) < w as i32 && (y as i32 + dy) < h as i32;
                    if !inside {
                        assert_eq!(
                            aligned.pixel(x, y),
                            road.pixel(x, y),
                            "frame {k} ({x}, {y})"
                        );
                    }
                }
            }
        }
        assert!(reg.rest().0 > 20, "rest {:?}", reg.rest());
    }
}
