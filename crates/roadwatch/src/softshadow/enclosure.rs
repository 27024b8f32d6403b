//! The enclosure guard of the soft-shadow stage: a shadow is cast on the road beside a vehicle,
//! so its outline meets the lit road; a region of removed pixels that the foreground surrounds
//! is a part of a vehicle.
//!
//! The flat, road-coloured band of a grey vehicle (its glass, a bonnet, a cargo box) passes the
//! pixel test as a shadow does, and under compression its texture is noise against the
//! background's, so the texture guard cannot always tell (JPEG's block grid is in both images).
//! Where it lies can: the band sits between the vehicle's other parts, and every pixel just past
//! its outline is the vehicle; a shadow lies on the road, and past its outline (beyond its rim,
//! which the pixel test cannot take, [`RIM_PX`](super::RIM_PX)) is the lit road, which is not foreground. So
//! each connected component of the removed pixels (8-connected) looks at its ring, the pixels at
//! Chebyshev distance `enclosure_ring_px` from it (each pixel counted for the nearest region),
//! and a region whose ring is more than `max_enclosure` in the thresholded mask is put back.
//!
//! How far past the outline depends on the shadows: a sharp shadow's rim is a pixel or two, a
//! soft shadow's penumbra wider. So `enabled = "auto"` uses the ring just past the rim
//! (`measuring_ring_px`, 3 px) while it measures the scene, and the wider one
//! (`enclosure_ring_px`, 4 px) once the scene has shown long soft shadows (figures at
//! [`super::DEFAULT_ENCLOSURE_RING_PX`]).

use super::SoftShadowScratch;
use crate::components::Connectivity;
use crate::frame::{FrameError, Mask, check_same_size};

/// Not yet reached by the growth of the regions (in [`SoftShadowScratch`]'s distance buffer).
const FAR: u8 = u8::MAX;

/// Puts back into `mask` every component of `removed` whose ring (module documentation) is more
/// than `max_enclosure` in `mask`; 1 (or more) switches the guard off.
pub(crate) fn keep_enclosed_regions(
    mask: &mut Mask,
    removed: &mut Mask,
    ring_px: u32,
    max_enclosure: f32,
    s: &mut SoftShadowScratch,
) -> Result<(), FrameError> {
    check_same_size(mask.size(), removed.size())?;
    if max_enclosure >= 1.0 || removed.as_raw().iter().all(|&v| v == 0) {
        return Ok(());
    }
    let (w, h) = (mask.width() as usize, mask.height() as usize);
    let n = s.after.label_mask(removed, Connectivity::Eight) as usize;
    s.dist.resize(w * h, FAR);
    s.nearest.resize(w * h, 0);
    // The rectangle the regions grow in: their bounding box and the ring's reach.
    let reach = ring_px as usize;
    let runs = s.after.runs();
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for r in runs {
        x0 = x0.min(r.start as usize);
        x1 = x1.max(r.end as usize);
        y0 = y0.min(r.y as usize);
        y1 = y1.max(r.y as usize + 1);
    }
    let (x0, y0) = (x0.saturating_sub(reach), y0.saturating_sub(reach));
    let (x1, y1) = ((x1 + reach).min(w), (y1 + reach).min(h));
    for y in y0..y1 {
        s.dist[y * w + x0..y * w + x1].fill(FAR);
    }
    for (r, &l) in runs.iter().zip(s.after.labels()) {
        let i = r.y as usize * w;
        s.dist[i + r.start as usize..i + r.end as usize].fill(0);
        s.nearest[i + r.start as usize..i + r.end as usize].fill(l);
    }
    // Grown one pixel (8 neighbours) at a time: a pixel first reached at step d is at Chebyshev
    // distance d from the region that reached it.
    for d in 1..=ring_px as u8 {
        for y in y0..y1 {
            let (ya, yb) = (y.saturating_sub(1).max(y0), (y + 1).min(y1 - 1));
            for x in x0..x1 {
                if s.dist[y * w + x] != FAR {
                    continue;
                }
                let (xa, xb) = (x.saturating_sub(1).max(x0), (x + 1).min(x1 - 1));
                'find: for yy in ya..=yb {
                    for xx in xa..=xb {
                        let j = yy * w + xx;
                        if s.dist[j] == d - 1 {
                            s.dist[y * w + x] = d;
                            s.nearest[y * w + x] = s.nearest[j];
                            break 'find;
                        }
                    }
                }
            }
        }
    }
    // Per region: ring pixels, and those of them in the mask.
    s.ring.clear();
    s.ring.resize(n + 1, [0, 0]);
    let m = mask.as_raw();
    let ring = ring_px as u8;
    for y in y0..y1 {
        for x in x0..x1 {
            let i = y * w + x;
            if s.dist[i] == ring {
                let c = &mut s.ring[s.nearest[i] as usize];
                c[0] += 1;
                c[1] += u32::from(m[i] != 0);
            }
        }
    }
    let enclosed = |c: &[u32; 2]| c[0] > 0 && c[1] as f32 > max_enclosure * c[0] as f32;
    if !s.ring.iter().skip(1).any(enclosed) {
        return Ok(());
    }
    let (m, r) = (mask.as_raw_mut(), removed.as_raw_mut());
    for (run, &l) in s.after.runs().iter().zip(s.after.labels()) {
        if !enclosed(&s.ring[l as usize]) {
            continue;
        }
        let i = run.y as usize * w;
        m[i + run.start as usize..i + run.end as usize].fill(1);
        r[i + run.start as usize..i + run.end as usize].fill(0);
    }
    Ok(())
}
