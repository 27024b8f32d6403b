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
