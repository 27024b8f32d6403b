//! Background bootstrapping (roadwatch's addition to step 6): the first background is the
//! per-value temporal median of the first frames, not the first frame.
//!
//! The paper copies the first frame into the background. A camera started in traffic (a busy road
//! is never empty, a restart after a reconnect, a queue at a light) then carries the first frame's
//! vehicles in its background: their pixels differ from every later frame, are foreground, update
//! at the slow rate on objects and stay as *ghosts* for minutes, each a phantom object and track.
//! A vehicle covers a given pixel for a small part of any few seconds of moving traffic, so the
//! median over samples taken across those seconds is the road.
//!
//! [`MedianBootstrap`] keeps up to `samples` frames (one every `stride` frames) as bytes, frame
//! after frame (`[sample][value]`). The median is found for [`LANES`] values at once by a binary
//! search on the bits of the answer (8 counting passes over the samples, branch-free, so that
//! the compiler vectorises it) instead of a selection per value: about 10x faster at 31 samples,
//! which matters because the bootstrap's medians were a fifth of a short clip's detection time.
//! The detector
//! starts from the first frame, as the paper does, replaces its background with the median of the
//! samples so far when their count reaches 7, 15, 31, ... and the last sample
//! ([`MedianBootstrap::reseeds_at`]), and runs the selective update as usual between those points:
//! the first frames are processed against the first frame, later ones against a median of more
//! and more samples, and from the last sample on against the median of all of them. Memory: `samples` bytes per
//! value while bootstrapping (31 x 230 KB = 7 MB at 320x240), freed at the end.
//!
//! With `background.bootstrap_mode = "replay"` the pipeline instead holds the bootstrap's frames,
//! takes the median of all of them once they are in, and detects each again against it before
//! the tracker sees any (`pipeline/detection.rs`): no frame is detected against the first frame
//! or a partial median, whose ghosts otherwise join the moving vehicles' blobs.

use crate::frame::{FrameError, RgbFrame, check_same_size};

/// Fewest samples whose median replaces the background before the bootstrap is complete
/// (roadwatch choice: a vehicle 10 px long moving 4 px a frame covers a pixel in 2 or 3
/// consecutive frames, so the median of 3 takes it in and leaves a ghost for some frames, that of
/// 7 does not. Measured on SBI HighwayI, reseeding at 1, 2, 4, 8, 16 and 31 samples: F 0.737; at 3,
/// 7, 15, 31: 0.738; at 7, 15, 31: 0.735; at 31 only: 0.713).
pub const MIN_EARLY_SAMPLES: usize = 7;

/// Tracks the samples of the bootstrap and computes their per-value median.
#[derive(Debug, Clone)]
pub struct MedianBootstrap {
    /// Samples kept at most.
    capacity: usize,
    /// Samples kept so far.
    count: usize,
    /// Frame size the samples have.
    size: (u32, u32),
    /// `[sample][value]`: one frame's bytes per sample, `capacity` samples.
    samples: Vec<u8>,
}

/// Most samples a bootstrap keeps (the config's limit is lower).
pub const MAX_SAMPLES: usize = 255;

/// Most bytes the bootstrap's samples (or the frames the replay holds) may take, whatever the
/// frame size (roadwatch choice: 64 MiB. Frames are kept at the processing scale, so a 1080p or 4K
/// input at the default scale keeps 480x270 frames, 389 KB each, and 45 of them are 17.5 MB; only
/// an explicit `input.scale = 1` on large frames reaches the limit: 10 frames of 1920x1080).
pub const MAX_BOOTSTRAP_BYTES: usize = 64 << 20;

/// How many of `frames` samples of frames of `size` fit in [`MAX_BOOTSTRAP_BYTES`] (at least 1).
pub fn samples_within_budget(frames: u32, size: (u32, u32)) -> u32 {
    let bytes = (size.0 as usize * size.1 as usize * 3).max(1);
    let fit = (MAX_BOOTSTRAP_BYTES / bytes).clamp(1, MAX_SAMPLES);
    frames.min(fit as u32).max(1)
}

impl MedianBootstrap {
    /// Room for `capacity` samples (1..=[`MAX_SAMPLES`], clamped) of frames of `size`.
    pub fn new(capacity: u32, size: (u32, u32)) -> Self {
        let capacity = (capacity as usize).clamp(1, MAX_SAMPLES);
        let values = size.0 as usize * size.1 as usize * 3;
        Self {
            capacity,
            count: 0,
            size,
            samples: vec![0; values * capacity],
        }
    }

    /// Samples kept so far.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Whether every sample has been taken.
    pub fn is_full(&self) -> bool {
        self.count == self.capacity
    }

    /// Samples kept at most.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Frame size of the samples.
    pub fn size(&self) -> (u32, u32) {
        self.size
    }

    /// The bytes of sample `k` (a frame's RGB values), if it has been taken.
    pub fn sample(&self, k: usize) -> Option<&[u8]> {
        let values = self.samples.len() / self.capacity;
        (k < self.count).then(|| &self.samples[k * values..(k + 1) * values])
    }

    /// Whether the background is replaced by the median once `count` samples are kept: at 7, 15,
    /// 31, ... (odd counts of at least [`MIN_EARLY_SAMPLES`]) and at the last sample.
    pub fn reseeds_at(&self, count: usize) -> bool {
        count == self.capacity || (count >= MIN_EARLY_SAMPLES && (count + 1).is_power_of_two())
    }

    /// Keeps `frame` as the next sample; does nothing once full.
    pub fn push(&mut self, frame: &RgbFrame) -> Result<(), FrameError> {
        check_same_size(self.size, frame.size())?;
        if self.is_full() {
            return Ok(());
        }
        let values = self.samples.len() / self.capacity;
        let k = self.count;
        self.samples[k * values..(k + 1) * values].copy_from_slice(frame.as_raw());
        self.count += 1;
        Ok(())
    }

    /// Writes the median of the samples so far into `out` (one `f32` per value, the background's
    /// layout): the middle sample for an odd count, the mean of the two middle ones for an even
    /// count. `out` must hold one value per sample value; nothing is written before the first
    /// sample.
    pub fn median_into(&self, out: &mut [f32]) -> Result<(), FrameError> {
        let n = self.count;
        if out.len() * self.capacity != self.samples.len() {
            return Err(FrameError::BadLength {
                width: self.size.0,
                height: self.size.1,
                channels: 3,
                len: out.len(),
            });
        }
        if n == 0 {
            return Ok(());
        }
        let values = out.len();
        let samples = &self.samples[..n * values];
        let mut upper = [0u8; LANES];
        let mut lower = [0u8; LANES];
        for (c, o) in out.chunks_mut(LANES).enumerate() {
            let start = c * LANES;
            kth_of_lanes(samples, values, start, n / 2, &mut upper);
            if n % 2 == 1 {
                for (o, &u) in o.iter_mut().zip(&upper) {
                    *o = f32::from(u);
                }
            } else {
                kth_of_lanes(samples, values, start, n / 2 - 1, &mut lower);
                for ((o, &u), &l) in o.iter_mut().zip(&upper).zip(&lower) {
                    *o = (f32::from(l) + f32::from(u)) * 0.5;
                }
            }
        }
        Ok(())
    }
}

/// Values whose median is searched at once (one AVX2 register of bytes).
pub const LANES: usize = 32;

crate::par::simd_kernel! {
    /// Writes into `out[i]` the `k`-th smallest (0-based) of the samples of value `start + i`, for
    /// the up to [`LANES`] values from `start` (`samples` is `[sample][value]` with `values`
    /// values per sample). The answer is the largest `v` with at most `k` samples below it; it is
    /// built bit by bit from the top, each bit kept when the count of samples below the candidate
    /// stays at most `k`. Lanes past the last value are left as they are.
    fn kth_of_lanes(samples: &[u8], values: usize, start: usize, k: usize, out: &mut [u8; LANES]) {
        let len = LANES.min(values - start);
        let mut r = [0u8; LANES];
        for bit in (0..8).rev() {
            let mut cand = [0u8; LANES];
            for (c, &r) in cand.iter_mut().zip(&r) {
                *c = r | (1 << bit);
            }
            let mut below = [0u8; LANES];
            for sample in samples.chunks_exact(values) {
                if let Some(row) = sample.get(start..start + LANES) {
                    // A whole block: fixed length, so the loop is one vector compare and add.
                    let row: &[u8; LANES] = row.try_into().unwrap_or(&[0; LANES]);
                    for ((b, &s), &c) in below.iter_mut().zip(row).zip(&cand) {
                        *b += u8::from(s < c);
                    }
                } else {
                    let row = &sample[start..start + len];
                    for ((b, &s), &c) in below.iter_mut().zip(row).zip(&cand) {
                        *b += u8::from(s < c);
                    }
                }
            }
            for ((r, &c), &b) in r.iter_mut().zip(&cand).zip(&below) {
                if usize::from(b) <= k {
                    *r = c;
                }
            }
        }
        out[..len].copy_from_slice(&r[..len]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frame(w: u32, h: u32, data: Vec<u8>) -> RgbFrame {
        RgbFrame::from_raw(w, h, data).unwrap()
    }

    /// The median by sorting, the definition.
    fn sorted_median(values: &[u8]) -> f32 {
        let mut v = values.to_vec();
        v.sort_unstable();
        let n = v.len();
        if n % 2 == 1 {
            f32::from(v[n / 2])
        } else {
            (f32::from(v[n / 2 - 1]) + f32::from(v[n / 2])) * 0.5
        }
    }

    #[test]
    fn a_vehicle_present_in_a_minority_of_the_samples_leaves_the_road() {
        // A 4x1 road of grey 100; a "vehicle" of 250 covers pixel 1 in 2 of 5 samples and pixel 2
        // in 1 of them.
        let mut b = MedianBootstrap::new(5, (4, 1));
        let road = vec![100u8; 12];
        let mut with_car = road.clone();
        with_car[3..9].fill(250);
        let mut half = road.clone();
        half[3..6].fill(250);
        for f in [&with_car, &road, &half, &road, &road] {
            b.push(&frame(4, 1, f.clone())).unwrap();
        }
        assert!(b.is_full());
        let mut out = vec![0f32; 12];
        b.median_into(&mut out).unwrap();
        assert_eq!(out, vec![100.0; 12]);
    }

    #[test]
    fn even_counts_average_the_two_middle_samples_and_a_full_bootstrap_ignores_more() {
        let mut b = MedianBootstrap::new(2, (1, 1));
        b.push(&frame(1, 1, vec![10, 20, 30])).unwrap();
        b.push(&frame(1, 1, vec![20, 40, 31])).unwrap();
        b.push(&frame(1, 1, vec![255, 255, 255])).unwrap();
        assert_eq!(b.count(), 2);
        let mut out = vec![0f32; 3];
        b.median_into(&mut out).unwrap();
        assert_eq!(out, vec![15.0, 30.0, 30.5]);
    }

    #[test]
    fn reseeds_at_odd_counts_from_seven_and_the_last_sample() {
        let b = MedianBootstrap::new(40, (1, 1));
        let at: Vec<usize> = (0..=40).filter(|&c| b.reseeds_at(c)).collect();
        assert_eq!(at, vec![7, 15, 31, 40]);
        let small = MedianBootstrap::new(5, (1, 1));
        let at: Vec<usize> = (0..=5).filter(|&c| small.reseeds_at(c)).collect();
        assert_eq!(at, vec![5]);
    }

    #[test]
    fn wrong_sizes_are_errors() {
        let mut b = MedianBootstrap::new(3, (2, 2));
        assert!(b.push(&frame(1, 1, vec![0; 3])).is_err());
        assert!(b.median_into(&mut [0.0; 3]).is_err());
    }

    proptest! {
        #[test]
        fn median_matches_sorting(
            capacity in 1u32..9,
            values in proptest::collection::vec(any::<u8>(), 3 * 13 * 9),
            taken in 1usize..9,
        ) {
            // 39 values: one whole block of `LANES` and a partial one.
            let (w, h) = (13u32, 1u32);
            let len = (w * h * 3) as usize;
            let mut b = MedianBootstrap::new(capacity, (w, h));
            let taken = taken.min(capacity as usize);
            for k in 0..taken {
                b.push(&frame(w, h, values[k * len..(k + 1) * len].to_vec())).unwrap();
            }
            let mut out = vec![0f32; len];
            b.median_into(&mut out).unwrap();
            for (i, &o) in out.iter().enumerate() {
                let column: Vec<u8> = (0..taken).map(|k| values[k * len + i]).collect();
                prop_assert_eq!(o, sorted_median(&column));
            }
        }
    }
}
