//! The texture guard of the soft-shadow stage: a region the pixel test took is a shadow only if
//! the frame keeps the background's texture there.
//!
//! A shadow scales the light falling on the road, so the frame's luminance gradients inside it
//! are the background's, scaled by the shadow's factor (plus noise): `∇F ≈ k ∇B`. A flat vehicle
//! side (a truck's cargo box, a dark car's bonnet) hides the road: its gradients are its own, or
//! only noise, and unrelated to the background's. Pixel by pixel the noise drowns this, so the
//! guard decides per region: each connected component of the removed pixels (8-connected) sums,
//! over its pixels, `∇F · ∇B`, `|∇F|²` and `|∇B|²` (central differences of `R + G + B`), and
//! their normalised correlation `Σ ∇F·∇B / sqrt(Σ|∇F|² Σ|∇B|²)` pools the evidence of the whole
//! region: about 0 ± 1/sqrt(n) for a surface that hides the road, near 1 for a shadow on a road
//! with visible grain. A region whose correlation is at most `min_texture_correlation` is put back
//! into the mask.
//!
//! Where the background has no texture to compare with (the mean of `|∇B|²` over the region below
//! `min_background_gradient²`, a flat road or a smooth background under heavy compression) the
//! guard cannot tell and leaves the pixel test's decision.

use super::{SoftShadowConfig, SoftShadowScratch};
use crate::background::Background;
use crate::components::Connectivity;
use crate::frame::{FrameError, Mask, RgbFrame, check_same_size};

/// Per region: `Σ ∇F·∇B`, `Σ |∇F|²`, `Σ |∇B|²`, pixels.
pub(crate) type TextureSums = [f64; 4];

/// The normalised gradient correlation of a region's sums (0 when either side has no gradient).
pub(crate) fn correlation(t: &TextureSums) -> f64 {
    let d = (t[1] * t[2]).sqrt();
    if d > 0.0 { t[0] / d } else { 0.0 }
}

/// Whether a region with sums `t` is a shadow by texture: its background has too little texture
/// to tell (then the pixel test stands), or its correlation is above `min_texture_correlation`
/// (strictly: a region of the frame without any gradient hides the road).
pub(crate) fn is_shadow_texture(t: &TextureSums, cfg: &SoftShadowConfig) -> bool {
    let g = f64::from(cfg.min_background_gradient);
    if t[3] == 0.0 || t[2] / t[3] < g * g {
        return true;
    }
    correlation(t) > f64::from(cfg.min_texture_correlation)
}

/// Puts back into `mask` every component of `removed` whose texture is not the background's
/// (module documentation); `removed` keeps the others.
pub(crate) fn keep_untextured_regions(
    frame: &RgbFrame,
    bg: &Background,
    mask: &mut Mask,
    removed: &mut Mask,
    cfg: &SoftShadowConfig,
    s: &mut SoftShadowScratch,
) -> Result<(), FrameError> {
    check_same_size(frame.size(), bg.size())?;
    check_same_size(frame.size(), mask.size())?;
    check_same_size(frame.size(), removed.size())?;
    if cfg.min_texture_correlation <= -1.0 || removed.as_raw().iter().all(|&v| v == 0) {
        return Ok(());
    }
    let (w, h) = (frame.width() as usize, frame.height() as usize);
    let (f, b) = (frame.as_raw(), bg.as_raw());
    let lf = |i: usize| f32::from(f[3 * i]) + f32::from(f[3 * i + 1]) + f32::from(f[3 * i + 2]);
    let lb = |i: usize| b[3 * i] + b[3 * i + 1] + b[3 * i + 2];
    let n = s.after.label_mask(removed, Connectivity::Eight) as usize;
    s.texture.clear();
    s.texture.resize(n + 1, [0.0; 4]);
    for (run, &l) in s.after.runs().iter().zip(s.after.labels()) {
        let y = run.y as usize;
        let (up, down) = (y.saturating_sub(1) * w, (y + 1).min(h - 1) * w);
        let t = &mut s.texture[l as usize];
        for x in run.start as usize..run.end as usize {
            let (left, right) = (y * w + x.saturating_sub(1), y * w + (x + 1).min(w - 1));
            let (fx, bx) = (lf(right) - lf(left), lb(right) - lb(left));
            let (fy, by) = (lf(down + x) - lf(up + x), lb(down + x) - lb(up + x));
            t[0] += f64::from(fx * bx + fy * by);
            t[1] += f64::from(fx * fx + fy * fy);
            t[2] += f64::from(bx * bx + by * by);
            t[3] += 1.0;
        }
    }
    let (m, r) = (mask.as_raw_mut(), removed.as_raw_mut());
    for (run, &l) in s.after.runs().iter().zip(s.after.labels()) {
        if is_shadow_texture(&s.texture[l as usize], cfg) {
            continue;
        }
        let i = run.y as usize * w;
        for x in run.start as usize..run.end as usize {
            m[i + x] = 1;
            r[i + x] = 0;
        }
    }
    Ok(())
}
