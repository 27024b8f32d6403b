//! The genetic operators of the paper: roulette-wheel selection, one-point crossover and bit-flip
//! mutation over 20-bit chromosomes.

use super::chromosome::{CHROMOSOME_BITS, CHROMOSOME_COUNT, Chromosome};
use rand::Rng;

/// One-point crossover at `cut` (1..=19): the first child takes bits `0..cut` from `a` and the rest from
/// `b`, the second child the other way round. Every bit position keeps the parents' pair of bits.
/// A `cut` of 0 or 20 and above returns the parents unchanged.
#[inline]
pub(crate) fn crossover(a: Chromosome, b: Chromosome, cut: u32) -> (Chromosome, Chromosome) {
    if cut == 0 || cut >= CHROMOSOME_BITS {
        return (a, b);
    }
    let low = (1u32 << cut) - 1;
    let high = (CHROMOSOME_COUNT - 1) & !low;
    (
        Chromosome::from_bits((a.bits() & low) | (b.bits() & high)),
        Chromosome::from_bits((b.bits() & low) | (a.bits() & high)),
    )
}

/// A random crossover point, uniform in 1..=19 (so both parents contribute at least one bit).
#[inline]
pub(crate) fn random_cut<R: Rng + ?Sized>(rng: &mut R) -> u32 {
    rng.random_range(1..CHROMOSOME_BITS)
}

/// Bit-flip mutation: each of the 20 bits flips independently with probability `p`.
///
/// Bit `b` (from 0) flips when the `b`-th of 20 draws of `rng.random::<f64>()` is below `p`. The
/// comparison is made on the draw's integer: `random::<f64>()` is `(next_u64() >> 11) * 2^-53`
/// (exact), below `p` exactly when `next_u64() >> 11 < ceil(p * 2^53)` (`p * 2^53` is exact too);
/// a NaN or negative `p` gives the threshold 0 (never), `p >= 1` one above every draw (always).
/// Same draws, same flips, without the conversions (unit test against the float comparison).
#[inline]
pub(crate) fn mutate<R: Rng + ?Sized>(c: Chromosome, p: f64, rng: &mut R) -> Chromosome {
    let threshold = flip_threshold(p);
    let mut flips = 0u32;
    for bit in 0..CHROMOSOME_BITS {
        flips |= u32::from(rng.next_u64() >> 11 < threshold) << bit;
    }
    Chromosome::from_bits(c.bits() ^ flips)
}

/// `ceil(p * 2^53)` as an integer (saturating; 0 for NaN): see [`mutate`].
#[inline]
fn flip_threshold(p: f64) -> u64 {
    (p * (1u64 << 53) as f64).ceil() as u64
}

/// Roulette-wheel selection: given the running sums of the fitnesses (`cumulative[i]` = sum of the
/// first `i + 1` fitnesses, non-decreasing, last entry > 0), picks index `i` with probability
/// `fitness[i] / total`. Returns 0 for an empty or all-zero wheel.
#[inline]
pub(crate) fn roulette<R: Rng + ?Sized>(cumulative: &[f64], rng: &mut R) -> usize {
    let Some(&total) = cumulative.last() else {
        return 0;
    };
    if total.is_nan() || total <= 0.0 {
        return 0;
    }
    let r = rng.random::<f64>() * total;
    cumulative
        .partition_point(|&c| c <= r)
        .min(cumulative.len() - 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    proptest! {
        #[test]
        fn crossover_keeps_every_bit_pair(a in 0u32..CHROMOSOME_COUNT, b in 0u32..CHROMOSOME_COUNT, cut in 1u32..20) {
            let (a, b) = (Chromosome::from_bits(a), Chromosome::from_bits(b));
            let (c, d) = crossover(a, b, cut);
            // Per position the children hold the parents' two bits, in some order.
            prop_assert_eq!(c.bits() ^ d.bits(), a.bits() ^ b.bits());
            prop_assert_eq!(c.bits() & d.bits(), a.bits() & b.bits());
            // The first child is a's prefix and b's suffix.
            let low = (1u32 << cut) - 1;
            prop_assert_eq!(c.bits() & low, a.bits() & low);
            prop_assert_eq!(c.bits() >> cut, b.bits() >> cut);
            prop_assert_eq!(d.bits() & low, b.bits() & low);
            prop_assert_eq!(d.bits() >> cut, a.bits() >> cut);
        }
    }

    #[test]
    fn crossover_on_a_literal_pair() {
        let a = Chromosome::from_bits(0b0000_0000_0000_0000_0000);
        let b = Chromosome::from_bits(0b1111_1111_1111_1111_1111);
        let (c, d) = crossover(a, b, 4);
        assert_eq!(c.bits(), 0b1111_1111_1111_1111_0000);
        assert_eq!(d.bits(), 0b0000_0000_0000_0000_1111);
        assert_eq!(crossover(a, b, 0), (a, b));
        assert_eq!(crossover(a, b, 20), (a, b));
    }

    #[test]
    fn random_cut_covers_1_to_19() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut seen = [false; 20];
        for _ in 0..2000 {
            seen[random_cut(&mut rng) as usize] = true;
        }
        assert!(!seen[0]);
        assert!(seen[1..].iter().all(|&s| s));
    }

    /// The float comparison `mutate` stands for.
    fn mutate_by_floats(c: Chromosome, p: f64, rng: &mut ChaCha8Rng) -> Chromosome {
        let mut flips = 0u32;
        for bit in 0..CHROMOSOME_BITS {
            if rng.random::<f64>() < p {
                flips |= 1 << bit;
            }
        }
        Chromosome::from_bits(c.bits() ^ flips)
    }

    #[test]
    fn integer_mutation_flips_what_the_float_comparison_flips() {
        let tiny = 1.0 / (1u64 << 53) as f64;
        let probabilities = [
            0.0,
            -0.0,
            tiny,
            0.5 * tiny,
            1.5 * tiny,
            0.03,
            0.3,
            0.5,
            1.0 - tiny,
            1.0,
            2.0,
            -0.1,
            f64::NAN,
            f64::INFINITY,
        ];
        for (k, &p) in probabilities.iter().enumerate() {
            let mut a = ChaCha8Rng::seed_from_u64(k as u64);
            let mut b = a.clone();
            for i in 0..2000u32 {
                let c = Chromosome::from_bits(i.wrapping_mul(2_654_435_761));
                assert_eq!(
                    mutate(c, p, &mut a),
                    mutate_by_floats(c, p, &mut b),
                    "p = {p}"
                );
            }
            assert_eq!(a.random::<u64>(), b.random::<u64>(), "same stream position");
        }
        // On the boundary: p = v * 2^-53 flips the draws below v, not v itself.
        for v in [0u64, 1, 12_345, (1 << 53) - 1] {
            assert_eq!(flip_threshold(v as f64 * tiny), v);
            assert_eq!(flip_threshold((v as f64 + 0.5) * tiny), v + 1);
        }
    }

    #[test]
    fn mutation_rate_is_per_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let trials = 50_000u32;
        let mut per_bit = [0u32; 20];
        for i in 0..trials {
            let c = Chromosome::from_bits(i.wrapping_mul(2_654_435_761));
            let m = mutate(c, 0.03, &mut rng);
            let flipped = c.bits() ^ m.bits();
            assert!(flipped < CHROMOSOME_COUNT);
            for (bit, n) in per_bit.iter_mut().enumerate() {
                *n += (flipped >> bit) & 1;
            }
        }
        let total: u32 = per_bit.iter().sum();
        let expected = 0.03 * trials as f64 * 20.0; // 30_000, sd about 170
        assert!(
            (total as f64 - expected).abs() < 0.03 * expected,
            "{total} flips, expected about {expected}"
        );
        // Each bit alone: expected 1500, sd about 38.
        for (bit, &n) in per_bit.iter().enumerate() {
            assert!((n as f64 - 1500.0).abs() < 200.0, "bit {bit}: {n}");
        }
        // Probability 0 never flips, 1 always flips every bit.
        let c = Chromosome::from_bits(0x5A5A5);
        assert_eq!(mutate(c, 0.0, &mut rng), c);
        assert_eq!(
            mutate(c, 1.0, &mut rng).bits(),
            c.bits() ^ (CHROMOSOME_COUNT - 1)
        );
    }

    #[test]
    fn roulette_follows_the_fitness() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        // Fitnesses 1, 0, 3: index 1 never, index 2 three times as often as index 0.
        let cumulative = [1.0, 1.0, 4.0];
        let mut counts = [0u32; 3];
        for _ in 0..40_000 {
            counts[roulette(&cumulative, &mut rng)] += 1;
        }
        assert_eq!(counts[1], 0);
        let ratio = counts[2] as f64 / counts[0] as f64;
        assert!((ratio - 3.0).abs() < 0.15, "{counts:?}");
        assert_eq!(roulette(&[], &mut rng), 0);
        assert_eq!(roulette(&[0.0, 0.0], &mut rng), 0);
    }
}
