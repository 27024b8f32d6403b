//! The paper's 20-bit chromosome and its calibration (eq. 5).
//!
//! Bit layout of [`Chromosome`] (bit 0 = least significant):
//!
//! | bits    | field  | codes  |
//! |---------|--------|--------|
//! | 0..4    | `dx`   | 0..=15 |
//! | 4..8    | `dy`   | 0..=15 |
//! | 8..14   | `kx`   | 0..=63 |
//! | 14..20  | `ky`   | 0..=63 |
//!
//! A [`Calibration`] turns codes into the transform of eq. 4: `k = k_code * scale_step + scale_offset`,
//! `d = d_code + shift_offset`.

use crate::config::{ConfigError, check_range};
use crate::records::Transform;
use serde::{Deserialize, Serialize};

/// Number of bits in a chromosome (paper: 4 + 4 + 6 + 6).
pub(crate) const CHROMOSOME_BITS: u32 = 20;
/// Number of distinct chromosomes, `2^20`.
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub const CHROMOSOME_COUNT: u32 = 1 << CHROMOSOME_BITS;
/// Bits of each shift code (paper).
pub(crate) const SHIFT_BITS: u32 = 4;
/// Bits of each scale code (paper).
pub(crate) const SCALE_BITS: u32 = 6;
/// Largest shift code, 15.
pub(crate) const SHIFT_CODE_MAX: u32 = (1 << SHIFT_BITS) - 1;
/// Largest scale code, 63.
pub(crate) const SCALE_CODE_MAX: u32 = (1 << SCALE_BITS) - 1;

const DX_SHIFT: u32 = 0;
const DY_SHIFT: u32 = SHIFT_BITS;
const KX_SHIFT: u32 = 2 * SHIFT_BITS;
const KY_SHIFT: u32 = 2 * SHIFT_BITS + SCALE_BITS;

/// Default scale step `c1` (eq. 5): scale change per code.
///
/// roadwatch choice: 0.01 per code gives `k` in `[0.69, 1.32]` with [`DEFAULT_SCALE_OFFSET`], a 1%
/// resolution, and code 31 decodes to exactly 1.0. Between consecutive frames at 25-30 fps a vehicle's
/// image grows or shrinks by a few percent, and segmentation noise (a shadow joining, a bumper lost)
/// changes a side by up to roughly a quarter; this range covers both.
pub const DEFAULT_SCALE_STEP: f32 = 0.01;
/// Default scale offset `c2` (eq. 5): the scale of code 0. See [`DEFAULT_SCALE_STEP`].
pub const DEFAULT_SCALE_OFFSET: f32 = 0.69;
/// Default shift offset `c3` (eq. 5), pixels: the shift of code 0.
///
/// roadwatch choice: -8 gives `d` in `[-8, 7]` pixels with 0 at code 8. Coordinates are relative to the
/// centroids, so the vehicle's own motion is already removed; what remains is the offset of the
/// centroid within the object when its outline changes, a few pixels at 320x240.
pub const DEFAULT_SHIFT_OFFSET: f32 = -8.0;

/// The mapping from codes to transform coefficients (eq. 5): `k = code * scale_step + scale_offset`
/// (both axes), `d = code + shift_offset` (both axes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Calibration {
    /// `c1`: scale change per scale code (0 < c1 <= 1).
    pub scale_step: f32,
    /// `c2`: scale of code 0 (0 < c2 <= 10).
    pub scale_offset: f32,
    /// `c3`: shift of code 0, in pixels (-1000..=1000).
    pub shift_offset: f32,
}

impl Default for Calibration {
    fn default() -> Self {
        Self {
            scale_step: DEFAULT_SCALE_STEP,
            scale_offset: DEFAULT_SCALE_OFFSET,
            shift_offset: DEFAULT_SHIFT_OFFSET,
        }
    }
}

impl Calibration {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("ga.calibration.scale_step", self.scale_step, 1e-6, 1.0)?;
        check_range("ga.calibration.scale_offset", self.scale_offset, 1e-6, 10.0)?;
        check_range(
            "ga.calibration.shift_offset",
            self.shift_offset,
            -1000.0,
            1000.0,
        )?;
        Ok(())
    }

    /// The scale of a scale code. Computed in `f64` so that codes meant to give 1.0 give exactly 1.0.
    #[inline]
    pub fn scale(&self, code: u32) -> f32 {
        (code as f64 * self.scale_step as f64 + self.scale_offset as f64) as f32
    }

    /// The shift in pixels of a shift code.
    #[inline]
    pub fn shift(&self, code: u32) -> f32 {
        code as f32 + self.shift_offset
    }

    /// The chromosome whose decoded transform is nearest to `t`, field by field (codes clamped to
    /// their ranges).
    pub fn nearest(&self, t: &Transform) -> Chromosome {
        let shift_code = |d: f32| {
            (d - self.shift_offset)
                .round()
                .clamp(0.0, SHIFT_CODE_MAX as f32)
        };
        let scale_code = |k: f32| {
            ((k - self.scale_offset) / self.scale_step)
                .round()
                .clamp(0.0, SCALE_CODE_MAX as f32)
        };
        // NaN clamps to NaN and casts to 0: still a valid code.
        Chromosome::encode(
            shift_code(t.dx) as u32,
            shift_code(t.dy) as u32,
            scale_code(t.kx) as u32,
            scale_code(t.ky) as u32,
        )
    }
}

/// A 20-bit chromosome (paper): shift codes `dx`, `dy` (4 bits each) and scale codes `kx`, `ky`
/// (6 bits each); see the module documentation for the bit layout. Bits above 20 are always 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub struct Chromosome(u32);

impl Chromosome {
    /// Builds a chromosome from its four codes. Each code is truncated to its bit width
    /// (`dx`, `dy`: 4 bits; `kx`, `ky`: 6 bits).
    #[inline]
    pub fn encode(dx_code: u32, dy_code: u32, kx_code: u32, ky_code: u32) -> Self {
        Chromosome(
            (dx_code & SHIFT_CODE_MAX) << DX_SHIFT
                | (dy_code & SHIFT_CODE_MAX) << DY_SHIFT
                | (kx_code & SCALE_CODE_MAX) << KX_SHIFT
                | (ky_code & SCALE_CODE_MAX) << KY_SHIFT,
        )
    }

    /// A chromosome from its raw bits; bits above bit 19 are dropped.
    #[inline]
    pub fn from_bits(bits: u32) -> Self {
        Chromosome(bits & (CHROMOSOME_COUNT - 1))
    }

    /// The raw 20 bits.
    #[inline]
    pub fn bits(self) -> u32 {
        self.0
    }

    /// Horizontal shift code, 0..=15.
    #[inline]
    pub fn dx_code(self) -> u32 {
        (self.0 >> DX_SHIFT) & SHIFT_CODE_MAX
    }

    /// Vertical shift code, 0..=15.
    #[inline]
    pub fn dy_code(self) -> u32 {
        (self.0 >> DY_SHIFT) & SHIFT_CODE_MAX
    }

    /// Horizontal scale code, 0..=63.
    #[inline]
    pub fn kx_code(self) -> u32 {
        (self.0 >> KX_SHIFT) & SCALE_CODE_MAX
    }

    /// Vertical scale code, 0..=63.
    #[inline]
    pub fn ky_code(self) -> u32 {
        (self.0 >> KY_SHIFT) & SCALE_CODE_MAX
    }

    /// The transform this chromosome stands for under `cal` (eq. 5).
    #[inline]
    pub fn decode(self, cal: &Calibration) -> Transform {
        Transform {
            kx: cal.scale(self.kx_code()),
            ky: cal.scale(self.ky_code()),
            dx: cal.shift(self.dx_code()),
            dy: cal.shift(self.dy_code()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn encode_decode_round_trip(dx in 0u32..16, dy in 0u32..16, kx in 0u32..64, ky in 0u32..64) {
            let c = Chromosome::encode(dx, dy, kx, ky);
            prop_assert_eq!(c.dx_code(), dx);
            prop_assert_eq!(c.dy_code(), dy);
            prop_assert_eq!(c.kx_code(), kx);
            prop_assert_eq!(c.ky_code(), ky);
            prop_assert!(c.bits() < CHROMOSOME_COUNT);
            prop_assert_eq!(Chromosome::from_bits(c.bits()), c);
            let cal = Calibration::default();
            let t = c.decode(&cal);
            prop_assert!((t.dx - (dx as f32 - 8.0)).abs() < 1e-6);
            prop_assert!((t.dy - (dy as f32 - 8.0)).abs() < 1e-6);
            prop_assert!((t.kx - (0.69 + 0.01 * kx as f32)).abs() < 1e-5);
            prop_assert!((t.ky - (0.69 + 0.01 * ky as f32)).abs() < 1e-5);
            prop_assert_eq!(cal.nearest(&t), c);
        }

        #[test]
        fn bits_round_trip(bits in 0u32..CHROMOSOME_COUNT) {
            let c = Chromosome::from_bits(bits);
            prop_assert_eq!(Chromosome::encode(c.dx_code(), c.dy_code(), c.kx_code(), c.ky_code()), c);
        }
    }

    #[test]
    fn layout_matches_the_documentation() {
        assert_eq!(Chromosome::encode(0xF, 0, 0, 0).bits(), 0x0000F);
        assert_eq!(Chromosome::encode(0, 0xF, 0, 0).bits(), 0x000F0);
        assert_eq!(Chromosome::encode(0, 0, 63, 0).bits(), 0x03F00);
        assert_eq!(Chromosome::encode(0, 0, 0, 63).bits(), 0xFC000);
        // Out-of-range codes are truncated, not spilled into the neighbour field.
        assert_eq!(Chromosome::encode(16, 0, 64, 0).bits(), 0);
        assert_eq!(Chromosome::from_bits(u32::MAX).bits(), CHROMOSOME_COUNT - 1);
    }

    #[test]
    fn default_calibration_contains_the_identity_exactly() {
        let cal = Calibration::default();
        let id = Chromosome::encode(8, 8, 31, 31);
        assert_eq!(id.decode(&cal), Transform::IDENTITY);
        assert_eq!(cal.nearest(&Transform::IDENTITY), id);
        let lo = Chromosome::encode(0, 0, 0, 0).decode(&cal);
        let hi = Chromosome::encode(15, 15, 63, 63).decode(&cal);
        assert_eq!((lo.dx, lo.kx), (-8.0, 0.69));
        assert_eq!(hi.dx, 7.0);
        assert!((hi.kx - 1.32).abs() < 1e-6);
        // Out-of-range transforms clamp to the nearest code.
        let far = Transform {
            kx: 5.0,
            ky: 0.0,
            dx: 100.0,
            dy: -100.0,
        };
        assert_eq!(cal.nearest(&far), Chromosome::encode(15, 0, 63, 0));
    }

    #[test]
    fn validate_rejects_bad_values() {
        assert!(Calibration::default().validate().is_ok());
        let bad = Calibration {
            scale_step: 0.0,
            ..Calibration::default()
        };
        assert!(bad.validate().is_err());
        let nan = Calibration {
            shift_offset: f32::NAN,
            ..Calibration::default()
        };
        assert!(nan.validate().is_err());
    }
}
