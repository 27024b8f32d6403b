//! The square-window machinery shared by the smoothing of the differential image (`smooth`) and the
//! binary cleaning of the mask (`morphology`): the radius bound, the replicated border, the running
//! box sum and the scratch buffers both stages reuse.
//!
//! Every filter works on a square window of side `2 * radius_px + 1` and replicates the edge pixels
//! at the borders. Buffers are caller-provided; a [`FilterScratch`] keeps the intermediate rows so
//! the steady state allocates nothing.

/// Largest window radius accepted by every window filter (smoothing and cleaning), in pixels
/// (roadwatch choice: a 21x21 window is already far beyond what a 320x240 to 1920x1080 traffic
/// camera needs; it bounds stack buffers and keeps the integer Gaussian's sums within `u32`/`u64`).
pub const MAX_RADIUS_PX: u32 = 10;

/// Reusable intermediate buffers of the filters; grows to the largest frame seen and then stays.
#[derive(Debug, Clone, Default)]
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub struct FilterScratch {
    pub(crate) col: Vec<u32>,
    pub(crate) row: Vec<u32>,
    pub(crate) rows16: Vec<u16>,
    pub(crate) hist: Vec<u16>,
    pub(crate) mask: Vec<u8>,
}

impl FilterScratch {
    /// Empty scratch; buffers are sized on first use.
    pub fn new() -> Self {
        Self::default()
    }
}

pub(crate) fn resize<T: Copy + Default>(v: &mut Vec<T>, len: usize) {
    if v.len() != len {
        v.resize(len, T::default());
    }
}

#[inline]
pub(crate) fn clamp_idx(i: isize, n: usize) -> usize {
    i.clamp(0, n as isize - 1) as usize
}

/// Runs a box sum of side `2r+1` (replicated borders) over `src` and hands each output row's sums
/// to `emit(y, sums)`.
pub(crate) fn box_sums<T: Copy + Into<u32>>(
    src: &[T],
    w: usize,
    h: usize,
    r: usize,
    col: &mut Vec<u32>,
    row: &mut Vec<u32>,
    mut emit: impl FnMut(usize, &[u32]),
) {
    let pw = w + 2 * r;
    resize(col, pw);
    resize(row, w);
    let col = &mut col[..pw];
    let row = &mut row[..w];
    for y in 0..h {
        let inner = &mut col[r..r + w];
        if y == 0 {
            inner.fill(0);
            for k in -(r as isize)..=(r as isize) {
                let sy = clamp_idx(k, h);
                for (c, &s) in inner.iter_mut().zip(&src[sy * w..sy * w + w]) {
                    *c += s.into();
                }
            }
        } else {
            let add = clamp_idx(y as isize + r as isize, h);
            let sub = clamp_idx(y as isize - 1 - r as isize, h);
            if add != sub {
                let a = &src[add * w..add * w + w];
                let s = &src[sub * w..sub * w + w];
                for ((c, &a), &s) in inner.iter_mut().zip(a).zip(s) {
                    *c = *c + a.into() - s.into();
                }
            }
        }
        let first = col[r];
        let last = col[r + w - 1];
        col[..r].fill(first);
        col[r + w..].fill(last);
        if r == 0 {
            row.copy_from_slice(&col[..w]);
        } else if r == 1 {
            for (x, o) in row.iter_mut().enumerate() {
                *o = col[x] + col[x + 1] + col[x + 2];
            }
        } else {
            let mut s: u32 = col[..2 * r + 1].iter().sum();
            row[0] = s;
            for x in 1..w {
                s = s + col[x + 2 * r] - col[x - 1];
                row[x] = s;
            }
        }
        emit(y, row);
    }
}

#[cfg(test)]
pub(crate) mod tests {
    //! The reference window filter of the smoothing and cleaning tests.

    use crate::frame::DiffImage;

    /// The `(2r+1)^2` values of the window around `(x, y)`, borders replicated, row by row.
    pub(crate) fn window(img: &DiffImage, x: u32, y: u32, r: u32) -> Vec<u16> {
        let (w, h) = (img.width() as i64, img.height() as i64);
        let mut v = Vec::new();
        for dy in -(r as i64)..=r as i64 {
            for dx in -(r as i64)..=r as i64 {
                let sx = (x as i64 + dx).clamp(0, w - 1) as u32;
                let sy = (y as i64 + dy).clamp(0, h - 1) as u32;
                v.push(img.get(sx, sy));
            }
        }
        v
    }

    /// Applies `f` to every pixel's window (see [`window`]).
    pub(crate) fn naive(img: &DiffImage, r: u32, f: impl Fn(Vec<u16>) -> u16) -> DiffImage {
        let mut out = DiffImage::new(img.width(), img.height());
        for y in 0..img.height() {
            for x in 0..img.width() {
                out.set(x, y, f(window(img, x, y, r)));
            }
        }
        out
    }
}
