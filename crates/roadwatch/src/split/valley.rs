//! Where to cut a foreground profile: at the valleys nearest the wanted positions. A valley is
//! a real narrowing (an empty row, or the notch the cleaning leaves where two vehicles touch),
//! so a long vehicle, whose profile has none, is never cut.

/// Cuts of `profile` near each of `targets` (increasing offsets): per target, the offset of the
/// least count within `window` of it (nearest the target among equals), accepted only if that
/// count is at most `max_ratio` times the smaller of the peaks on its two sides (up to the
/// neighbouring cuts or the ends). `None` unless every target has such a valley.
pub(crate) fn valley_cuts(
    profile: &[u32],
    targets: &[f32],
    window: f32,
    max_ratio: f32,
) -> Option<Vec<u32>> {
    let n = profile.len();
    if n < 3 || targets.is_empty() {
        return None;
    }
    let mut cuts: Vec<u32> = Vec::with_capacity(targets.len());
    for &t in targets {
        let lo = ((t - window).floor().max(1.0)) as usize;
        let hi = ((t + window).ceil() as usize).min(n - 1);
        let lo = lo.max(cuts.last().map_or(1, |&c| c as usize + 1));
        if lo > hi {
            return None;
        }
        let best = (lo..=hi).min_by(|&a, &b| {
            profile[a]
                .cmp(&profile[b])
                .then((a as f32 - t).abs().total_cmp(&(b as f32 - t).abs()))
        })?;
        cuts.push(best as u32);
    }
    // Each cut must be a valley between the peaks of its two parts.
    for (i, &c) in cuts.iter().enumerate() {
        let c = c as usize;
        let from = if i == 0 { 0 } else { cuts[i - 1] as usize + 1 };
        let to = cuts.get(i + 1).map_or(n, |&d| d as usize);
        let left = profile[from..c].iter().copied().max().unwrap_or(0);
        let right = profile[c + 1..to].iter().copied().max().unwrap_or(0);
        let peak = left.min(right);
        if peak == 0 || profile[c] as f32 > max_ratio * peak as f32 {
            return None;
        }
    }
    Some(cuts)
}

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
    fn a_gap_or_notch_is_cut_and_a_flat_profile_is_not() {
        // Two vehicles touching at row 10 with the cleaning's notch: 20 wide, 14 at the joint.
        let mut p = vec![20u32; 21];
        p[9] = 17;
        p[10] = 14;
        p[11] = 17;
        assert_eq!(valley_cuts(&p, &[9.0], 4.0, 0.8), Some(vec![10]));
        // A lorry: flat, no valley anywhere near the middle.
        let flat = vec![20u32; 21];
        assert_eq!(valley_cuts(&flat, &[10.0], 4.0, 0.8), None);
        // A narrowing too shallow for the ratio is no valley.
        assert_eq!(valley_cuts(&p, &[9.0], 4.0, 0.6), None);
        // Out of the window: not found.
        assert_eq!(valley_cuts(&p, &[3.0], 2.0, 0.8), None);
    }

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

    #[test]
    fn empty_rows_cut_and_several_targets_keep_their_order() {
        let mut p = vec![10u32; 30];
        p[10] = 0;
        p[20] = 0;
        assert_eq!(valley_cuts(&p, &[9.0, 21.0], 3.0, 0.5), Some(vec![10, 20]));
        // One of two valleys missing: no cut at all.
        p[20] = 10;
        assert_eq!(valley_cuts(&p, &[9.0, 21.0], 3.0, 0.5), None);
    }
}
