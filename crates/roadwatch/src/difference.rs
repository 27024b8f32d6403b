//! The differential image (paper, step 2): per pixel the length of the RGB difference vector between
//! the frame and the background, `sqrt(dR^2 + dG^2 + dB^2)`, rounded, 0..=441.

use crate::background::Background;
use crate::frame::{DiffImage, FrameError, RgbFrame, check_same_size};

/// Largest difference value: `sqrt(3) * 255 = 441.67`, clamped to 441 after rounding.
pub const MAX_DIFFERENCE: u16 = 441;

/// Writes `|frame - bg|` (rounded RGB vector length, at most [`MAX_DIFFERENCE`]) into `out`; all three
/// must have the same size.
pub fn difference(
    frame: &RgbFrame,
    bg: &Background,
    out: &mut DiffImage,
) -> Result<(), FrameError> {
    check_same_size(bg.size(), frame.size())?;
    check_same_size(bg.size(), out.size())?;
    for ((o, f), b) in out
        .as_raw_mut()
        .iter_mut()
        .zip(frame.as_raw().chunks_exact(3))
        .zip(bg.as_raw().chunks_exact(3))
    {
        let dr = f[0] as f32 - b[0];
        let dg = f[1] as f32 - b[1];
        let db = f[2] as f32 - b[2];
        let d = (dr * dr + dg * dg + db * db).sqrt() + 0.5;
        *o = (d as u16).min(MAX_DIFFERENCE);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vector_length_by_hand() {
        let bg = Background::from_frame(
            &RgbFrame::from_raw(
                2,
                2,
                vec![10, 10, 10, 0, 0, 0, 255, 255, 255, 100, 100, 100],
            )
            .unwrap(),
        );
        let f = RgbFrame::from_raw(
            2,
            2,
            vec![13, 14, 10, 255, 255, 255, 0, 0, 0, 101, 101, 100],
        )
        .unwrap();
        let mut out = DiffImage::new(2, 2);
        difference(&f, &bg, &mut out).unwrap();
        // (3,4,0) -> 5; full white vs black -> 441.67 clamped to 441; (1,1,0) -> 1.414 -> 1.
        assert_eq!(out.as_raw(), &[5, 441, 441, 1]);
        assert!(difference(&f, &bg, &mut DiffImage::new(1, 1)).is_err());
    }
}
