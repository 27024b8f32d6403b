//! Frame buffers: interleaved RGB frames, single-channel planes (difference images, masks, label maps)
//! and per-frame metadata.
//!
//! All images are row-major with `width * height` pixels and no padding. Coordinates are `(x, y)` with
//! `x` to the right and `y` down, both `u32`.

use thiserror::Error;

/// Largest accepted frame side in pixels; a header claiming more is rejected before anything is allocated.
pub const MAX_FRAME_SIDE_PX: u32 = 16_384;

/// A frame buffer was built with the wrong size.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FrameError {
    /// The buffer length does not match `width * height * channels`.
    #[error(
        "buffer of {len} bytes does not hold a {width}x{height} image with {channels} channel(s)"
    )]
    BadLength {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Channels per pixel.
        channels: u32,
        /// Length of the buffer given.
        len: usize,
    },
    /// Width or height is zero or larger than [`MAX_FRAME_SIDE_PX`].
    #[error("frame size {width}x{height} is outside 1..={max} pixels per side", max = MAX_FRAME_SIDE_PX)]
    BadSize {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
    /// Two buffers that must have the same size do not.
    #[error("size mismatch: expected {expected:?}, got {got:?}")]
    SizeMismatch {
        /// The expected `(width, height)`.
        expected: (u32, u32),
        /// The `(width, height)` found.
        got: (u32, u32),
    },
}

/// Checks that a frame size is usable, before any allocation.
pub fn check_size(width: u32, height: u32) -> Result<(), FrameError> {
    if width == 0 || height == 0 || width > MAX_FRAME_SIDE_PX || height > MAX_FRAME_SIDE_PX {
        return Err(FrameError::BadSize { width, height });
    }
    Ok(())
}

/// Where a frame sits in its stream: its index (0-based, in decoding order of presentation) and its
/// presentation time in seconds from the stream's start.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameMeta {
    /// 0-based frame index.
    pub index: u64,
    /// Presentation time in seconds.
    pub pts_seconds: f64,
}

/// An 8-bit RGB frame, interleaved `R G B R G B ...`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbFrame {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

impl RgbFrame {
    /// A black frame.
    ///
    /// # Panics
    /// If the size fails [`check_size`] (a programming error; decoders check sizes from headers first).
    pub fn new(width: u32, height: u32) -> Self {
        check_size(width, height).expect("RgbFrame::new: invalid size");
        Self {
            width,
            height,
            data: vec![0; width as usize * height as usize * 3],
        }
    }

    /// Wraps an interleaved RGB buffer.
    pub fn from_raw(width: u32, height: u32, data: Vec<u8>) -> Result<Self, FrameError> {
        check_size(width, height)?;
        if data.len() != width as usize * height as usize * 3 {
            return Err(FrameError::BadLength {
                width,
                height,
                channels: 3,
                len: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Width in pixels.
    #[inline]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    #[inline]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// `(width, height)`.
    #[inline]
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The interleaved bytes.
    #[inline]
    pub fn as_raw(&self) -> &[u8] {
        &self.data
    }

    /// The interleaved bytes, mutable.
    #[inline]
    pub fn as_raw_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// Gives the buffer back.
    pub fn into_raw(self) -> Vec<u8> {
        self.data
    }

    /// The pixel at `(x, y)`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the frame.
    #[inline]
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        let i = (y as usize * self.width as usize + x as usize) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Sets the pixel at `(x, y)`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the frame.
    #[inline]
    pub fn put_pixel(&mut self, x: u32, y: u32, rgb: [u8; 3]) {
        let i = (y as usize * self.width as usize + x as usize) * 3;
        self.data[i..i + 3].copy_from_slice(&rgb);
    }
}

/// A single-channel image of `T`: difference images (`u16`), masks (`u8`, 0 or 1), label maps (`u32`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Plane<T> {
    width: u32,
    height: u32,
    data: Vec<T>,
}

/// Per-pixel length of the RGB difference vector, rounded, 0..=441.
pub type DiffImage = Plane<u16>;
/// A binary mask: 1 foreground, 0 background.
pub type Mask = Plane<u8>;
/// Connected-component labels: 0 background, 1.. component labels.
pub type LabelMap = Plane<u32>;

impl<T: Copy + Default> Plane<T> {
    /// A plane filled with `T::default()`.
    ///
    /// # Panics
    /// If the size fails [`check_size`].
    pub fn new(width: u32, height: u32) -> Self {
        check_size(width, height).expect("Plane::new: invalid size");
        Self {
            width,
            height,
            data: vec![T::default(); width as usize * height as usize],
        }
    }

    /// Wraps a row-major buffer.
    pub fn from_raw(width: u32, height: u32, data: Vec<T>) -> Result<Self, FrameError> {
        check_size(width, height)?;
        if data.len() != width as usize * height as usize {
            return Err(FrameError::BadLength {
                width,
                height,
                channels: 1,
                len: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Width in pixels.
    #[inline]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    #[inline]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// `(width, height)`.
    #[inline]
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The row-major values.
    #[inline]
    pub fn as_raw(&self) -> &[T] {
        &self.data
    }

    /// The row-major values, mutable.
    #[inline]
    pub fn as_raw_mut(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// Gives the buffer back.
    pub fn into_raw(self) -> Vec<T> {
        self.data
    }

    /// The value at `(x, y)`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the plane.
    #[inline]
    pub fn get(&self, x: u32, y: u32) -> T {
        self.data[y as usize * self.width as usize + x as usize]
    }

    /// Sets the value at `(x, y)`.
    ///
    /// # Panics
    /// If `(x, y)` is outside the plane.
    #[inline]
    pub fn set(&mut self, x: u32, y: u32, v: T) {
        self.data[y as usize * self.width as usize + x as usize] = v;
    }

    /// Sets every value to `v`.
    pub fn fill(&mut self, v: T) {
        self.data.fill(v);
    }

    /// Row `y` as a slice.
    #[inline]
    pub fn row(&self, y: u32) -> &[T] {
        let w = self.width as usize;
        &self.data[y as usize * w..(y as usize + 1) * w]
    }
}

/// Checks that two sizes are equal.
pub fn check_same_size(expected: (u32, u32), got: (u32, u32)) -> Result<(), FrameError> {
    if expected != got {
        return Err(FrameError::SizeMismatch { expected, got });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb_frame_checks_length_and_size() {
        assert!(RgbFrame::from_raw(2, 2, vec![0; 12]).is_ok());
        assert!(matches!(
            RgbFrame::from_raw(2, 2, vec![0; 11]),
            Err(FrameError::BadLength { .. })
        ));
        assert!(matches!(
            RgbFrame::from_raw(0, 2, vec![]),
            Err(FrameError::BadSize { .. })
        ));
        assert!(matches!(
            RgbFrame::from_raw(100_000, 100_000, vec![]),
            Err(FrameError::BadSize { .. })
        ));
    }

    #[test]
    fn pixels_round_trip() {
        let mut f = RgbFrame::new(3, 2);
        f.put_pixel(2, 1, [1, 2, 3]);
        assert_eq!(f.pixel(2, 1), [1, 2, 3]);
        assert_eq!(&f.as_raw()[15..18], &[1, 2, 3]);
        let mut p: Mask = Plane::new(3, 2);
        p.set(1, 1, 1);
        assert_eq!(p.get(1, 1), 1);
        assert_eq!(p.row(1), &[0, 1, 0]);
    }
}
