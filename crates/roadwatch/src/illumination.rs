//! Illumination-change (shadow) suppression by texture: a foreground pixel whose neighbourhood in
//! the frame is a darker (or brighter) copy of the background's is a change of light, not an
//! object.
//!
//! A cast shadow, or the shadow of a swaying tree moving over the road and verge, scales the light
//! falling on the surface: `F ~ alpha * B` with `alpha` smooth in space, so the frame keeps the
//! background's local structure (asphalt grain, grass, kerbs). A vehicle replaces that structure
//! with its own (body, windows, edges). The test is the normalised cross-correlation (NCC) of the
//! frame's and the background's luminance in a `(2r+1) x (2r+1)` window:
//!
//! `ncc = cov(F, B) / (sd(F) sd(B))`, and a pixel is an illumination change when
//! `ncc >= min_correlation`, `sd(B) >= min_texture` (there is background structure to compare
//! with, well above the sensor and compression noise: over flat asphalt the NCC is noise and says
//! nothing) and the window's brightness ratio `alpha = mean(F) / mean(B)` is within
//! `min_brightness_ratio..=max_brightness_ratio`.
//!
//! Where it applies ([`IlluminationScope`]): by default only to the pixels the hysteresis added
//! (smoothed difference below the threshold): weak differences are where a moving shadow's fringe
//! and a dark-grey vehicle's weakly contrasting body are both found, and where colour tests cannot
//! tell them apart. Deep cast shadows (10-25% of the road's brightness, as on CDnet highway) have
//! lost their texture under the noise floor (`alpha * sd(B)` below a grey level); no local test can
//! separate them from a flat dark vehicle, so the default leaves strong differences alone.
//!
//! Measured on CDnet highway (1231 scored frames): the NCC of the labelled hard-shadow pixels and
//! of the vehicle pixels have the same distribution (about 57% at or below 0.1 for both), and the
//! labelled shadows stay foreground (99.98% of them, with or without this stage). What this stage
//! removes are the moving tree shadows and shadow fringes the hysteresis grew into (false positives
//! -24%, see [`DEFAULT_ILLUMINATION_ENABLED`]). Removing pixels from the mask that the background
//! update uses is not free: the running average then absorbs them at the fast rate, so any shadow
//! pixel wrongly removed from a vehicle leaves a ghost ([`IlluminationScope::All`]: F 0.632).
//!
//! Speed: `suppress_illumination_changes` is the plain reference (one `texture_match` per
//! tested pixel); `suppress_illumination_changes_with`, which the detector uses, gives the same
//! masks to the bit. It fills luminance planes (zero-bordered) only for the 8-pixel tiles the
//! windows need, then sums the windows of 8 consecutive pixels at once, one SIMD lane per pixel,
//! each lane adding its samples in `texture_match`'s order (row by row, left to right; the border
//! adds exact zeros), and evaluates the statistics and the decision lane by lane with the same
//! operations.

use crate::background::Background;
use crate::config::{ConfigError, check_range};
use crate::frame::{DiffImage, FrameError, Mask, RgbFrame, check_same_size};
use crate::par::simd_kernel;
use serde::{Deserialize, Serialize};

/// Which foreground pixels the texture test examines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IlluminationScope {
    /// Only the pixels whose smoothed difference is below the threshold (added by the
    /// hysteresis); cheap, as they are few.
    #[default]
    Growth,
    /// Every foreground pixel (costs a window per foreground pixel).
    All,
}

/// Largest supported half-size of the correlation window, pixels.
pub const MAX_WINDOW_RADIUS_PX: u32 = 7;
/// Mask bytes checked together for foreground.
const CHUNK_PX: usize = 32;

/// Default: suppression on (roadwatch choice, measured on CDnet highway with the other defaults:
/// F 0.9387 -> 0.9514, false positive rate 0.0078 -> 0.0059 (-24%), recall 0.9936 -> 0.9921; the
/// synthetic scenes, whose roads have texture but no shadows, keep their exact counts and zero
/// identity switches on the separated seeds 1-10. It costs about a fifth of the detection time
/// on highway: `roadwatch eval cdnet --threads 1` detects at ~5,500-5,700 fps without it and
/// ~4,450 with it, on an idle 2-core machine).
pub const DEFAULT_ILLUMINATION_ENABLED: bool = true;
/// Default scope of the test (roadwatch choice: the hysteresis growth, see the module doc. Measured
/// on CDnet highway: [`IlluminationScope::All`] lowers F to 0.632, as vehicle pixels removed from
/// the mask are then absorbed by the background at the fast rate and leave ghosts).
pub const DEFAULT_ILLUMINATION_SCOPE: IlluminationScope = IlluminationScope::Growth;
/// Default half-size of the correlation window, pixels (roadwatch choice: 7x7, 49 samples, small
/// enough for the shadow ratio to be about constant over the window, large enough for the NCC of
/// unrelated textures to stay mostly below 0.43 (its spread is about `1/sqrt(49) = 0.14`).
/// Measured on CDnet highway with the other defaults: F 0.9477 with 5x5 at its own bound 0.6,
/// 0.9514 with 7x7 at 0.43).
pub const DEFAULT_WINDOW_RADIUS_PX: u32 = 3;
/// Default lowest NCC of an illumination change, -1..=1 (roadwatch choice: a shadowed copy of the
/// background correlates at 0.8-1.0 up to noise; three standard deviations of the NCC of
/// unrelated 49-sample textures lie at `3/sqrt(49) = 0.43`. Measured on CDnet highway with the
/// other defaults: F 0.9519 at 0.4, 0.9514 at 0.43; with a 5x5 window, 0.9523 at 0.3 (but
/// identity switches on a synthetic scene), 0.9500 at 0.4, 0.9489 at 0.5. The default stays at
/// the statistical bound rather than the best F).
pub const DEFAULT_MIN_CORRELATION: f32 = 0.43;
/// Default lowest standard deviation of the background's luminance in the window, grey levels
/// (roadwatch choice: about three times the sensor and JPEG noise of a settled background
/// (~1-1.5 grey levels), so that a correlation is a correlation of structure, not of noise).
pub const DEFAULT_MIN_TEXTURE: f32 = 4.0;
/// Default lowest brightness ratio `mean(F) / mean(B)` of an illumination change, > 0 (roadwatch
/// choice: a shadow keeping less than a quarter of the light has lost the background's texture
/// under the noise anyway: `0.25 * sd(B)` is about a grey level on asphalt).
pub const DEFAULT_MIN_BRIGHTNESS_RATIO: f32 = 0.25;
/// Default highest brightness ratio, `min_brightness_ratio..` (roadwatch choice: the reciprocal of
/// the lowest, `1 / 0.25`: a shadow moving off a surface brightens it by the same factor as it
/// darkened it).
pub const DEFAULT_MAX_BRIGHTNESS_RATIO: f32 = 4.0;

/// Configuration of the illumination-change (shadow) suppression.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IlluminationConfig {
    /// Whether illumination changes are removed from the mask.
    pub enabled: bool,
    /// Which foreground pixels are tested.
    pub scope: IlluminationScope,
    /// Half-size `r` of the `(2r+1) x (2r+1)` correlation window, 1..=[`MAX_WINDOW_RADIUS_PX`]
    /// pixels.
    pub window_radius_px: u32,
    /// Lowest normalised cross-correlation of frame and background, -1..=1.
    pub min_correlation: f32,
    /// Lowest standard deviation of the background luminance in the window, 0..=255 grey levels.
    pub min_texture: f32,
    /// Lowest brightness ratio `mean(F) / mean(B)` in the window, 0..=1.
    pub min_brightness_ratio: f32,
    /// Highest brightness ratio, `min_brightness_ratio..=16`.
    pub max_brightness_ratio: f32,
}

impl Default for IlluminationConfig {
    fn default() -> Self {
        Self {
            enabled: DEFAULT_ILLUMINATION_ENABLED,
            scope: DEFAULT_ILLUMINATION_SCOPE,
            window_radius_px: DEFAULT_WINDOW_RADIUS_PX,
            min_correlation: DEFAULT_MIN_CORRELATION,
            min_texture: DEFAULT_MIN_TEXTURE,
            min_brightness_ratio: DEFAULT_MIN_BRIGHTNESS_RATIO,
            max_brightness_ratio: DEFAULT_MAX_BRIGHTNESS_RATIO,
        }
    }
}

impl IlluminationConfig {
    /// Checks the ranges and that the brightness bounds are ordered.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "shadow.window_radius_px",
            self.window_radius_px,
            1,
            MAX_WINDOW_RADIUS_PX,
        )?;
        check_range("shadow.min_correlation", self.min_correlation, -1.0, 1.0)?;
        check_range("shadow.min_texture", self.min_texture, 0.0, 255.0)?;
        check_range(
            "shadow.min_brightness_ratio",
            self.min_brightness_ratio,
            0.0,
            1.0,
        )?;
        check_range(
            "shadow.max_brightness_ratio",
            self.max_brightness_ratio,
            self.min_brightness_ratio,
            16.0,
        )
    }
}

/// Window statistics of frame and background luminance (mean of R, G, B) around one pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TextureMatch {
    /// Normalised cross-correlation of frame and background luminance, -1..=1 (0 when either
    /// is flat).
    pub correlation: f32,
    /// Standard deviation of the background luminance, grey levels.
    pub background_sd: f32,
    /// `mean(F) / mean(B)` (0 when the background is black).
    pub brightness_ratio: f32,
}

/// The [`TextureMatch`] of the window of half-size `radius` around `(x, y)` (clipped at the image
/// border). `frame` and `bg` must have the same size and `(x, y)` must be inside; not checked here
/// (see [`suppress_illumination_changes`]).
#[inline]
pub(crate) fn texture_match(
    frame: &[u8],
    bg: &[f32],
    width: usize,
    height: usize,
    x: usize,
    y: usize,
    radius: usize,
) -> TextureMatch {
    let (x0, x1) = (x.saturating_sub(radius), (x + radius + 1).min(width));
    let (y0, y1) = (y.saturating_sub(radius), (y + radius + 1).min(height));
    let (mut sf, mut sb, mut sff, mut sbb, mut sfb) = (0f32, 0f32, 0f32, 0f32, 0f32);
    for yy in y0..y1 {
        let (a, b) = (3 * (yy * width + x0), 3 * (yy * width + x1));
        let (Some(fr), Some(br)) = (frame.get(a..b), bg.get(a..b)) else {
            continue;
        };
        for (f, b) in fr.chunks_exact(3).zip(br.chunks_exact(3)) {
            // Luminance as the channel sum (three times the mean); scaled back below.
            let lf = f[0] as f32 + f[1] as f32 + f[2] as f32;
            let lb = b[0] + b[1] + b[2];
            sf += lf;
            sb += lb;
            sff += lf * lf;
            sbb += lb * lb;
            sfb += lf * lb;
        }
    }
    let n = ((x1 - x0) * (y1 - y0)) as f32;
    finish([sf, sb, sff, sbb, sfb], n)
}

/// The [`TextureMatch`] of the window sums `[sum F, sum B, sum F^2, sum B^2, sum FB]` (of the
/// channel sums) over `n` samples.
#[inline]
fn finish(sums: [f32; 5], n: f32) -> TextureMatch {
    let [sf, sb, sff, sbb, sfb] = sums;
    let (mf, mb) = (sf / n, sb / n);
    let vf = (sff / n - mf * mf).max(0.0);
    let vb = (sbb / n - mb * mb).max(0.0);
    let cov = sfb / n - mf * mb;
    let den = (vf * vb).sqrt();
    TextureMatch {
        correlation: if den > 1e-3 { cov / den } else { 0.0 },
        background_sd: vb.sqrt() / 3.0,
        brightness_ratio: if mb > 0.0 { mf / mb } else { 0.0 },
    }
}

/// Whether a [`TextureMatch`] is an illumination change under `cfg`.
#[inline]
pub(crate) fn is_illumination_change(m: &TextureMatch, cfg: &IlluminationConfig) -> bool {
    m.background_sd >= cfg.min_texture
        && m.correlation >= cfg.min_correlation
        && m.brightness_ratio >= cfg.min_brightness_ratio
        && m.brightness_ratio <= cfg.max_brightness_ratio
}

/// Clears the foreground pixels of `mask` that are illumination changes (see the module doc); does
/// nothing unless `cfg.enabled`. With [`IlluminationScope::Growth`] only pixels whose `smoothed`
/// difference is below `threshold` are tested. `frame`, `bg`, `smoothed` and `mask` must have the
/// same size.
///
/// Each tested pixel gets its own [`texture_match`]: the plain reference of
/// [`suppress_illumination_changes_with`], which gives the same mask faster (and is what the
/// detector uses).
pub(crate) fn suppress_illumination_changes(
    frame: &RgbFrame,
    bg: &Background,
    smoothed: &DiffImage,
    threshold: f32,
    mask: &mut Mask,
    cfg: &IlluminationConfig,
) -> Result<(), FrameError> {
    check_sizes(frame, bg, smoothed, mask)?;
    if !cfg.enabled {
        return Ok(());
    }
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let r = cfg.window_radius_px as usize;
    let limit = test_limit(threshold, cfg.scope);
    let (f, b, s) = (frame.as_raw(), bg.as_raw(), smoothed.as_raw());
    let m = mask.as_raw_mut();
    for (c, (chunk, sc)) in m.chunks_mut(CHUNK_PX).zip(s.chunks(CHUNK_PX)).enumerate() {
        // Skip chunks without a pixel to test (background, or only strong differences) a chunk
        // at a time (the fold vectorises).
        let any = chunk
            .iter()
            .zip(sc)
            .fold(false, |a, (&m, &s)| a | (m != 0 && (s as u32) < limit));
        if !any {
            continue;
        }
        for (j, (mv, &sv)) in chunk.iter_mut().zip(sc).enumerate() {
            if *mv == 0 || sv as u32 >= limit {
                continue;
            }
            let k = c * CHUNK_PX + j;
            let t = texture_match(f, b, w, h, k % w, k / w, r);
            if is_illumination_change(&t, cfg) {
                *mv = 0;
            }
        }
    }
    Ok(())
}

/// The frame, smoothed difference and mask have the background's size.
fn check_sizes(
    frame: &RgbFrame,
    bg: &Background,
    smoothed: &DiffImage,
    mask: &Mask,
) -> Result<(), FrameError> {
    check_same_size(bg.size(), frame.size())?;
    check_same_size(bg.size(), mask.size())?;
    check_same_size(bg.size(), smoothed.size())
}

/// Pixels with `smoothed < limit` are tested (`>=` the threshold is a core pixel).
fn test_limit(threshold: f32, scope: IlluminationScope) -> u32 {
    match scope {
        IlluminationScope::All => u32::MAX,
        IlluminationScope::Growth if threshold.is_nan() => 0,
        IlluminationScope::Growth => threshold.ceil().clamp(0.0, 65_536.0) as u32,
    }
}

/// Pixels of the consecutive block whose windows are summed together (one SIMD lane each).
const LANES: usize = 8;
/// Pixels per tile of the luminance planes (the unit they are filled in).
const TILE_PX: usize = 8;
/// Zero columns left of the image in the planes (at least [`MAX_WINDOW_RADIUS_PX`]).
const PAD_LEFT: usize = 8;
/// Zero columns right of the image: the last block's lanes may start at the last column and reach
/// `LANES - 1 + MAX_WINDOW_RADIUS_PX` beyond it.
const PAD_RIGHT: usize = 16;
/// Zero rows above and below the image.
const PAD_ROWS: usize = MAX_WINDOW_RADIUS_PX as usize;

/// Buffers of [`suppress_illumination_changes_with`], sized once per resolution: per-pixel
/// luminance planes (channel sums of the frame and of the background) with a zero border, filled a
/// tile at a time where a tested pixel's window needs them, and per row a bit per tile filled this
/// frame.
#[derive(Debug, Clone, Default)]
pub(crate) struct IlluminationScratch {
    /// Image size the planes are made for.
    size: (usize, usize),
    /// Row length of the planes, `width + PAD_LEFT + PAD_RIGHT`.
    stride: usize,
    /// The two planes, `[F, B]`.
    planes: [Vec<f32>; 2],
    /// 64-bit words of tile bits per row, `ceil(ceil(width / TILE_PX) / 64)`.
    words: usize,
    /// Per row, the tiles filled for this frame (`words` words a row).
    filled: Vec<u64>,
    /// The tiles the current row's windows need (`words` words).
    need: Vec<u64>,
    /// One bit per pixel of the current row: whether it is tested.
    bits: Vec<u32>,
    /// First pixels of the current row's blocks.
    blocks: Vec<usize>,
}

impl IlluminationScratch {
    /// Empty buffers (sized on first use).
    pub fn new() -> Self {
        Self::default()
    }

    /// Sizes the buffers for `width x height` (zeroing them if the size changed) and starts a new
    /// frame: no tile is filled.
    fn start(&mut self, width: usize, height: usize) {
        if self.size != (width, height) || self.planes[0].is_empty() {
            self.size = (width, height);
            self.stride = width + PAD_LEFT + PAD_RIGHT;
            let len = self.stride * (height + 2 * PAD_ROWS);
            for p in &mut self.planes {
                p.clear();
                p.resize(len, 0.0);
            }
            self.words = width.div_ceil(TILE_PX).div_ceil(64);
            self.need.clear();
            self.need.resize(self.words, 0);
            self.bits.clear();
            self.bits.resize(width.div_ceil(32), 0);
        }
        self.filled.clear();
        self.filled.resize(height * self.words, 0);
    }

    /// Marks the tiles covering columns `x0..=x1` as needed.
    #[inline]
    fn mark(&mut self, x0: usize, x1: usize) {
        for t in x0 / TILE_PX..=x1 / TILE_PX {
            if let Some(w) = self.need.get_mut(t / 64) {
                *w |= 1 << (t % 64);
            }
        }
    }

    /// Fills the needed tiles of rows `y0..y1` that are not filled yet, a run of consecutive tiles
    /// at a time, and clears the needed set.
    fn ensure(&mut self, f: &[u8], b: &[f32], (y0, y1): (usize, usize)) {
        let w = self.size.0;
        for y in y0..y1 {
            for k in 0..self.words {
                let (Some(&need), Some(filled)) =
                    (self.need.get(k), self.filled.get_mut(y * self.words + k))
                else {
                    continue;
                };
                let mut missing = need & !*filled;
                *filled |= missing;
                while missing != 0 {
                    // The lowest run of set bits.
                    let lo = missing.trailing_zeros() as usize;
                    let len = (!(missing >> lo)).trailing_zeros() as usize;
                    missing &= !(u64::MAX >> (64 - len) << lo);
                    let xa = (k * 64 + lo) * TILE_PX;
                    let xe = ((k * 64 + lo + len) * TILE_PX).min(w);
                    if xa >= xe {
                        continue;
                    }
                    let (a, e) = (y * w + xa, y * w + xe);
                    let o = (y + PAD_ROWS) * self.stride + xa + PAD_LEFT;
                    let n = xe - xa;
                    let [pf, pb] = &mut self.planes;
                    if let (Some(fr), Some(br), Some(pf), Some(pb)) = (
                        f.get(3 * a..3 * e),
                        b.get(3 * a..3 * e),
                        pf.get_mut(o..o + n),
                        pb.get_mut(o..o + n),
                    ) {
                        fill_span(fr, br, pf, pb);
                    }
                }
            }
        }
        self.need.fill(0);
    }
}

simd_kernel! {
    /// The luminance planes of a run of pixels: `out[.][i]` from the pixel `f[3i..3i+3]`,
    /// `b[3i..3i+3]`, with the arithmetic of [`texture_match`] (so that the window sums are the
    /// same to the bit). Loops of run-time length, which the loop vectoriser handles (stride-3
    /// loads included); fixed short tiles get fully unrolled to scalar code instead.
    fn fill_span(f: &[u8], b: &[f32], pf: &mut [f32], pb: &mut [f32]) {
        for (o, c) in pf.iter_mut().zip(f.chunks_exact(3)) {
            *o = c[0] as f32 + c[1] as f32 + c[2] as f32;
        }
        for (o, c) in pb.iter_mut().zip(b.chunks_exact(3)) {
            *o = c[0] + c[1] + c[2];
        }
    }
}

/// Adds one window row of `LANES` lanes (`lf`, `lb`: a lane's sample each) to the lane sums
/// `[sf, sb, sff, sbb, sfb]`.
#[inline(always)]
fn accumulate(sums: &mut [[f32; LANES]; 5], lf: &[f32], lb: &[f32]) {
    let [sf, sb, sff, sbb, sfb] = sums;
    for l in 0..LANES {
        let (f, b) = (lf[l], lb[l]);
        sf[l] += f;
        sb[l] += b;
        sff[l] += f * f;
        sbb[l] += b * b;
        sfb[l] += f * b;
    }
}

simd_kernel! {
    /// The five luminance sums `[sum F, sum B, sum F^2, sum B^2, sum FB]` (of [`texture_match`]) of
    /// the windows of the `LANES` consecutive pixels whose windows start at plane index `base`
    /// (the top-left corner of the first pixel's window), each lane summed in the order of
    /// [`texture_match`]: row by row, left to right (the zero border adds exact zeros).
    fn luminance_window_sums(
        planes: &[Vec<f32>; 2],
        stride: usize,
        base: usize,
        side: usize,
    ) -> [[f32; LANES]; 5] {
        let mut sums = [[0f32; LANES]; 5];
        let [pf, pb] = planes;
        let span = side + LANES - 1;
        for dy in 0..side {
            let o = base + dy * stride;
            let (Some(rf), Some(rb)) = (pf.get(o..o + span), pb.get(o..o + span)) else {
                continue;
            };
            for (lf, lb) in rf.windows(LANES).zip(rb.windows(LANES)) {
                accumulate(&mut sums, lf, lb);
            }
        }
        sums
    }
}

simd_kernel! {
    /// [`luminance_window_sums`] of two blocks at once (independent chains that hide the add
    /// latency).
    fn luminance_window_sums_pair(
        planes: &[Vec<f32>; 2],
        stride: usize,
        (base_a, base_b): (usize, usize),
        side: usize,
    ) -> [[[f32; LANES]; 5]; 2] {
        let [mut sa, mut sb] = [[[0f32; LANES]; 5]; 2];
        let [pf, pb] = planes;
        let span = side + LANES - 1;
        for dy in 0..side {
            let (oa, ob) = (base_a + dy * stride, base_b + dy * stride);
            let (Some(af), Some(ab), Some(bf), Some(bb)) = (
                pf.get(oa..oa + span),
                pb.get(oa..oa + span),
                pf.get(ob..ob + span),
                pb.get(ob..ob + span),
            ) else {
                continue;
            };
            let a = af.windows(LANES).zip(ab.windows(LANES));
            for ((lf, lb), (mf, mb)) in a.zip(bf.windows(LANES).zip(bb.windows(LANES))) {
                accumulate(&mut sa, lf, lb);
                accumulate(&mut sb, mf, mb);
            }
        }
        [sa, sb]
    }
}

simd_kernel! {
    /// [`finish`] and [`is_illumination_change`] lane by lane for window sums of `n` samples (the
    /// same operations, vectorised).
    fn lane_changes(
        sums: &[[f32; LANES]; 5],
        n: &[f32; LANES],
        cfg: &IlluminationConfig,
    ) -> [bool; LANES] {
        let [sf, sb, sff, sbb, sfb] = sums;
        let mut out = [false; LANES];
        for l in 0..LANES {
            let t = finish([sf[l], sb[l], sff[l], sbb[l], sfb[l]], n[l]);
            out[l] = is_illumination_change(&t, cfg);
        }
        out
    }
}

simd_kernel! {
    /// Sets `bits` (one per pixel, 32 a word) to whether the row's pixels are tested (foreground
    /// with `smoothed < limit`); whether any is.
    fn tested_bits(mrow: &[u8], srow: &[u16], limit: u32, bits: &mut [u32]) -> bool {
        let mut any = 0u32;
        let (mc, sc) = (mrow.chunks_exact(32), srow.chunks_exact(32));
        let (mt, st) = (mc.remainder(), sc.remainder());
        for ((word, m), s) in bits.iter_mut().zip(mc).zip(sc) {
            // Background chunks (most) are skipped without reading `smoothed`.
            if m.iter().fold(0u8, |a, &v| a | v) == 0 {
                *word = 0;
                continue;
            }
            // Flags a byte each (vectorised), packed 8 at a time by a multiplication that gathers
            // the low bit of each byte into the top byte.
            let mut flags = [0u8; 32];
            for ((f, &m), &s) in flags.iter_mut().zip(m).zip(s) {
                *f = (m != 0 && (s as u32) < limit) as u8;
            }
            let mut v = 0u32;
            for (k, q) in flags.chunks_exact(8).enumerate() {
                let x = q.first_chunk::<8>().map_or(0, |q| u64::from_le_bytes(*q));
                v |= ((x.wrapping_mul(0x0102_0408_1020_4080) >> 56) as u32) << (8 * k);
            }
            *word = v;
            any |= v;
        }
        if let Some(word) = bits.get_mut(mrow.len() / 32) {
            let mut v = 0u32;
            for (i, (&m, &s)) in mt.iter().zip(st).enumerate() {
                v |= ((m != 0 && (s as u32) < limit) as u32) << i;
            }
            *word = v;
            any |= v;
        }
        any != 0
    }
}

/// [`suppress_illumination_changes`] with reusable buffers: the same mask, faster. The luminance of
/// the windows' pixels is computed once per frame into planes, and the windows of `LANES`
/// consecutive pixels are summed together, one SIMD lane per pixel, in the same order as
/// [`texture_match`] (so every sum, hence every decision, is the same to the bit).
pub(crate) fn suppress_illumination_changes_with(
    frame: &RgbFrame,
    bg: &Background,
    smoothed: &DiffImage,
    threshold: f32,
    mask: &mut Mask,
    cfg: &IlluminationConfig,
    scratch: &mut IlluminationScratch,
) -> Result<(), FrameError> {
    check_sizes(frame, bg, smoothed, mask)?;
    if !cfg.enabled {
        return Ok(());
    }
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let r = cfg.window_radius_px as usize;
    if w == 0 || h == 0 || r > MAX_WINDOW_RADIUS_PX as usize {
        // Nothing to do, or a window wider than the planes' border (an unvalidated config): the
        // per-pixel reference.
        return suppress_illumination_changes(frame, bg, smoothed, threshold, mask, cfg);
    }
    let side = 2 * r + 1;
    let limit = test_limit(threshold, cfg.scope);
    let (f, b, s) = (frame.as_raw(), bg.as_raw(), smoothed.as_raw());
    scratch.start(w, h);
    let m = mask.as_raw_mut();
    let mut bits = std::mem::take(&mut scratch.bits);
    let mut blocks = std::mem::take(&mut scratch.blocks);
    for (y, (mrow, srow)) in m.chunks_exact_mut(w).zip(s.chunks_exact(w)).enumerate() {
        if !tested_bits(mrow, srow, limit, &mut bits) {
            continue;
        }
        let tested = |x: usize| bits[x / 32] >> (x % 32) & 1 != 0;
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        let ny = y1 - y0;
        // The row's blocks: each starts at the next pixel to test and covers `LANES` pixels.
        blocks.clear();
        let mut x = 0;
        while x < w {
            let word = bits[x / 32] & (u32::MAX << (x % 32));
            if word == 0 {
                x = (x / 32 + 1) * 32;
                continue;
            }
            let p = x / 32 * 32 + word.trailing_zeros() as usize;
            let last = (p + LANES).min(w);
            blocks.push(p);
            scratch.mark(p.saturating_sub(r), (last - 1 + r).min(w - 1));
            x = last;
        }
        scratch.ensure(f, b, (y0, y1));
        let (planes, stride) = (&scratch.planes, scratch.stride);
        // Plane index of the top-left corner of the window of `(p, y)`.
        let base = |p: usize| (y + PAD_ROWS - r) * stride + p + PAD_LEFT - r;
        for pair in blocks.chunks(2) {
            let sums = match *pair {
                [a, b] => luminance_window_sums_pair(planes, stride, (base(a), base(b)), side),
                [a] => {
                    let s = luminance_window_sums(planes, stride, base(a), side);
                    [s, s]
                }
                _ => continue,
            };
            for (&p, sums) in pair.iter().zip(&sums) {
                let last = (p + LANES).min(w);
                let mut n = [1f32; LANES];
                for (l, n) in n.iter_mut().enumerate().take(last - p) {
                    let q = p + l;
                    *n = (((q + r + 1).min(w) - q.saturating_sub(r)) * ny) as f32;
                }
                let change = lane_changes(sums, &n, cfg);
                for (q, &c) in (p..last).zip(&change) {
                    if c && tested(q) {
                        mrow[q] = 0;
                    }
                }
            }
        }
    }
    scratch.bits = bits;
    scratch.blocks = blocks;
    Ok(())
}

#[cfg(test)]
mod tests;
