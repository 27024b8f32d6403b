//! Where to cut the foreground profile of vehicles that arrive merged: at their joints, a real
//! narrowing (an empty row, or the notch the cleaning leaves where two vehicles touch) or a step
//! in width, so a long vehicle, whose profile has neither, is never cut.

/// Least relative change of the mean width across a joint of two vehicles that arrive merged
/// (roadwatch choice, measured on the synthetic platoons: vehicles of one lane differ in width by
/// 15-40%, while one vehicle's width changes along it by less than 10% over a quarter of its
/// length).
pub(crate) const MIN_STEP: f32 = 0.12;
/// Least relative depth of a valley at a joint (roadwatch choice: a notch of a fifth).
pub(crate) const MIN_DIP: f32 = 0.2;

/// The cues of a joint before offset `c` of `profile`, over windows of `w` on each side, as
/// `(dip, step)`: the relative depth of row `c` under the smaller of the peaks on its two sides,
/// and the relative change of the mean widths on its two sides, each window kept `w / 2` away
/// from `c` (so a notch, the same on both sides, is no step).
fn joint_cues(profile: &[u32], c: usize, w: usize) -> (f32, f32) {
    let g = w / 2;
    let mean = |s: &[u32]| s.iter().sum::<u32>() as f32 / s.len().max(1) as f32;
    let left = &profile[c.saturating_sub(w + g)..c.saturating_sub(g)];
    let right = &profile[(c + g).min(profile.len())..(c + g + w).min(profile.len())];
    let (a, b) = (mean(left), mean(right));
    let step = (a - b).abs() / a.max(b).max(1.0);
    let near_left = profile[c.saturating_sub(w)..c]
        .iter()
        .max()
        .copied()
        .unwrap_or(0);
    let near_right = profile[c + 1..(c + 1 + w).min(profile.len())]
        .iter()
        .max()
        .copied()
        .unwrap_or(0);
    let peak = near_left.min(near_right);
    let dip = if peak == 0 {
        0.0
    } else {
        (1.0 - profile[c] as f32 / peak as f32).max(0.0)
    };
    (dip, step)
}

/// The offset in `lo..=hi` with the strongest cue at least `min` (`cue` of each), the middle of
/// the first run of equals (a notch a few rows long); `None` if no cue is that strong.
fn strongest(lo: usize, hi: usize, min: f32, cue: impl Fn(usize) -> f32) -> Option<usize> {
    let values: Vec<f32> = (lo..=hi).map(cue).collect();
    let top = values.iter().copied().fold(0.0f32, f32::max);
    if top < min {
        return None;
    }
    let first = values.iter().position(|&v| v >= top)?;
    let run = values[first..].iter().take_while(|&&v| v >= top).count();
    Some(lo + first + run / 2)
}

/// Cuts of a `profile` of vehicles that arrive merged, one vehicle `expected` long: from the
/// start, each next cut is the deepest valley, else the strongest step ([`joint_cues`]), between half and 1.6 vehicles
/// on, as long as more than `min_rest` vehicles remain; it stops at the first stretch with no
/// joint. Empty if there is none at all.
pub(crate) fn joint_cuts(profile: &[u32], expected: f32, min_rest: f32) -> Vec<u32> {
    let n = profile.len();
    let w = ((0.25 * expected).round() as usize).max(2);
    let mut cuts = Vec::new();
    let mut start = 0usize;
    while (n - start) as f32 >= min_rest * expected {
        let lo = (start + (0.5 * expected).ceil() as usize)
            .max(w)
            .max(start + w);
        let hi = (start + (1.6 * expected).floor() as usize)
            .min(n.saturating_sub((0.5 * expected).ceil() as usize))
            .min(n - w);
        if lo > hi {
            break;
        }
        // A valley where there is one (it is exact), else the strongest step.
        let Some(c) = strongest(lo, hi, MIN_DIP, |c| joint_cues(profile, c, w).0)
            .or_else(|| strongest(lo, hi, MIN_STEP, |c| joint_cues(profile, c, w).1))
        else {
            break;
        };
        cuts.push(c as u32);
        start = c;
    }
    cuts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joints_of_a_platoon_are_found_by_their_steps_and_a_flat_lorry_has_none() {
        // Widths 10 (20 rows), 14 (24 rows), 18 (28 rows), rounded ends.
        let mut p = vec![6u32, 8];
        p.extend(std::iter::repeat_n(10, 18));
        p.extend(std::iter::repeat_n(14, 24));
        p.extend(std::iter::repeat_n(18, 26));
        p.extend([14, 10]);
        assert_eq!(joint_cuts(&p, 22.0, 1.5), vec![20, 44]);
        let mut lorry = vec![6u32, 8];
        lorry.extend(std::iter::repeat_n(18, 46));
        lorry.extend([14, 10]);
        assert!(joint_cuts(&lorry, 24.0, 1.5).is_empty());
    }
}
