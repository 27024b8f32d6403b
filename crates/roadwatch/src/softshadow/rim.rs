//! The rim of a removed soft shadow stays at the background's slow rate.
//!
//! The pixel test cannot take a shadow's rim: there the 3x3 ratio window straddles the shadow and
//! the lit road (or the vehicle), so it is not flat, and the smoothing of the difference spreads
//! the foreground a pixel or two past the shadow's edge. Those pixels stay in the thresholded mask,
//! a thin band that the cleaning then removes, so without this step the background update takes
//! them at the fast rate off objects: every vehicle of a lane darkens the background along the
//! edge of its shadow, and after a few vehicles the lit road there differs from the background
//! (a stripe of foreground joining the lane's vehicles into one blob). Here every pixel of the
//! thresholded mask within [`RIM_PX`] of a removed one is held at the rate on objects, as the
//! removed pixels themselves are.

use super::SoftShadowScratch;
use crate::frame::{FrameError, Mask, check_same_size};
use crate::morphology::dilate;

/// Reach of a shadow's rim beyond its removed pixels, pixels (roadwatch choice: the 3x3 ratio
/// window's one pixel inside the shadow plus the one or two the smoothing spreads outside it).
pub const RIM_PX: u32 = 2;

/// Adds to `slow` every pixel of `kept` (the thresholded mask after the removal) within
/// [`RIM_PX`] of a pixel of `removed`; all three of one size.
pub(crate) fn hold_shadow_rims(
    kept: &Mask,
    removed: &Mask,
    slow: &mut Mask,
    s: &mut SoftShadowScratch,
) -> Result<(), FrameError> {
    check_same_size(kept.size(), removed.size())?;
    check_same_size(kept.size(), slow.size())?;
    if removed.as_raw().iter().all(|&v| v == 0) {
        return Ok(());
    }
    let (w, h) = kept.size();
    if s.rim.as_ref().is_none_or(|r| r.size() != (w, h)) {
        s.rim = Some(Mask::new(w, h));
    }
    let Some(rim) = s.rim.as_mut() else {
        unreachable!("just set")
    };
    dilate(removed, rim, RIM_PX)?;
    for ((u, &k), &r) in slow
        .as_raw_mut()
        .iter_mut()
        .zip(kept.as_raw())
        .zip(rim.as_raw())
    {
        *u |= k & r;
    }
    Ok(())
}
