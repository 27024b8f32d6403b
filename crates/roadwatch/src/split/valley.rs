//! Where to cut the foreground profile of vehicles that arrive merged: at their joints, a real
//! narrowing (an empty row, or the notch the cleaning leaves where two vehicles touch), a step
//! in width, or both edges moving sideways the same way (two vehicles of one width, one beside
//! the other by a few pixels in their lane), so a long vehicle, whose profile has none of them,
//! is never cut.

/// Least relative change of the mean width across a joint of two vehicles that arrive merged
/// (roadwatch choice, measured on the synthetic platoons: vehicles of one lane differ in width by
/// 15-40%, while one vehicle's width changes along it by less than 10% over a quarter of its
/// length).
pub(crate) const MIN_STEP: f32 = 0.12;
/// Least change of the mean width across a joint, pixels (roadwatch choice: widths are whole
/// pixels, so each side's mean is good to a pixel, and a one-vehicle blob widens by that much
/// within a few rows where perspective enlarges it).
pub(crate) const MIN_STEP_PX: f32 = 2.0;
/// Most widening of a blob from one row to the next inside its body, pixels (roadwatch choice:
/// perspective and whole-pixel edges widen one vehicle by a pixel a row at most; more is the
/// rounded taper the cleaning leaves at a blob's ends, which is no joint).
pub(crate) const MAX_BODY_RISE_PX: u32 = 1;
/// Fewest rows over which [`widening`] measures a blob's perspective (roadwatch choice: over
/// fewer, whole-pixel widths measure a slope of less than a quarter pixel a row as none).
const SLOPE_SPAN_MIN: usize = 4;
/// Least relative depth of a valley at a joint (roadwatch choice. Measured 2026-12-21, sixteenth
/// session: a fifth missed a platoon's 19% notch between two cars; 0.15 counts one platoon car
/// more, up 109 -> 110 of 118, and changes nothing in any other generalisation condition, the
/// scorecard or the goldens).
pub(crate) const MIN_DIP: f32 = 0.15;

/// The cues of a joint before offset `c` of `profile`, over windows of `w` on each side, as
/// `(dip, step)`: the relative depth of row `c` under the smaller of the peaks on its two sides,
/// and the relative change of the mean widths on its two sides beyond the widening `slope`
/// (pixels a row) of the blob's own perspective, each window kept `w / 2` away from `c` (so a
/// notch, the same on both sides, is no step), or, if larger, the sideways move of the blob
/// between those windows relative to the same width: the lesser move of its two edges where both
/// moved the same way (`edges`, interleaved per row, beyond each edge's own `lean` in pixels a
/// row; none if `edges` is empty); a change under [`MIN_STEP_PX`] is none. Measured 2026-12-21
/// (sixteenth session), the sideways move added: platoons 9.0% / 9.3% -> 5.7% / 7.6% off,
/// every other generalisation condition and the scorecard unchanged; the move of the row's
/// middle instead of both edges' (5.7% / 8.5%) cut `webcam_foreste`'s car transporter and
/// counted one vehicle more (event F1 0.800 -> 0.667).
fn joint_cues(
    profile: &[u32],
    edges: &[f32],
    c: usize,
    w: usize,
    (slope, lean): (f32, [f32; 2]),
) -> (f32, f32) {
    let g = w / 2;
    let mean = |s: &[u32]| s.iter().sum::<u32>() as f32 / s.len().max(1) as f32;
    let left = c.saturating_sub(w + g)..c.saturating_sub(g);
    let right = (c + g).min(profile.len())..(c + g + w).min(profile.len());
    let (a, b) = (mean(&profile[left.clone()]), mean(&profile[right.clone()]));
    // The window centres are 2g + w rows apart.
    let span = (2 * g + w) as f32;
    let jump = (b - a - slope * span).abs();
    // Both edges moved the same way: two vehicles of one lane are rarely side by side to a
    // pixel, a lorry's cab is on its body's middle line (its edges step apart, a width step).
    let side = |e: usize| {
        let m = |r: std::ops::Range<usize>| {
            let n = r.len().max(1) as f32;
            r.map(|k| edges.get(2 * k + e).copied().unwrap_or(0.0))
                .sum::<f32>()
                / n
        };
        m(right.clone()) - m(left.clone()) - lean[e] * span
    };
    let shift = if edges.len() == 2 * profile.len() && !left.is_empty() && !right.is_empty() {
        let (l, r) = (side(0), side(1));
        if l.signum() == r.signum() {
            l.abs().min(r.abs())
        } else {
            0.0
        }
    } else {
        0.0
    };
    let relative = |d: f32| {
        if d < MIN_STEP_PX {
            0.0
        } else {
            d / a.max(b).max(1.0)
        }
    };
    let step = relative(jump).max(relative(shift));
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

/// Rows at the start of a profile (`rows` from that end) that are still its end's taper: each
/// next row more than [`MAX_BODY_RISE_PX`] wider.
fn taper<'a>(mut rows: impl Iterator<Item = &'a u32>) -> usize {
    let Some(mut last) = rows.next().copied() else {
        return 0;
    };
    let mut n = 0;
    for &r in rows {
        if r <= last + MAX_BODY_RISE_PX {
            break;
        }
        n += 1;
        last = r;
    }
    n
}

/// The widening of a blob's body along its profile, pixels a row: the median over its rows of
/// the change in width `k` rows on (a joint between two vehicles changes only the few of those
/// pairs that straddle it; perspective changes them all).
fn widening(body: &[u32], k: usize) -> f32 {
    if body.len() <= k {
        return 0.0;
    }
    let mut d: Vec<i64> = body
        .windows(k + 1)
        .map(|p| p[k] as i64 - p[0] as i64)
        .collect();
    d.sort_unstable();
    d[d.len() / 2] as f32 / k as f32
}

/// The lean of a blob's middle line along its profile (a lane that slants across the image),
/// pixels a row: the median over its rows of the change `k` rows on.
fn leaning(body: &[f32], k: usize) -> f32 {
    if body.len() <= k {
        return 0.0;
    }
    let mut d: Vec<f32> = body.windows(k + 1).map(|p| p[k] - p[0]).collect();
    d.sort_unstable_by(f32::total_cmp);
    d[d.len() / 2] / k as f32
}

/// Cuts of a `profile` of vehicles that arrive merged, one vehicle `expected` long: from the
/// start, each next cut is the deepest valley, else the strongest step ([`joint_cues`]), between half and 1.6 vehicles
/// on, as long as more than `min_rest` vehicles remain; it stops at the first stretch with no
/// joint. Empty if there is none at all.
pub(crate) fn joint_cuts(profile: &[u32], edges: &[f32], expected: f32, min_rest: f32) -> Vec<u32> {
    let n = profile.len();
    let w = ((0.25 * expected).round() as usize).max(2);
    let g = w / 2;
    // The blob's body, between the tapers of its two ends, where a step's windows must lie.
    let (front, rear) = (taper(profile.iter()), taper(profile.iter().rev()));
    let step_range = (front + w + g)..=n.saturating_sub(rear + w + g);
    let body = front.min(n)..n.saturating_sub(rear).max(front.min(n));
    let slope = widening(&profile[body.clone()], w.max(SLOPE_SPAN_MIN));
    let lean = [0, 1].map(|e| {
        let side: Vec<f32> = edges.iter().skip(e).step_by(2).copied().collect();
        side.get(body.clone())
            .map_or(0.0, |b| leaning(b, w.max(SLOPE_SPAN_MIN)))
    });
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
        let Some(c) = strongest(lo, hi, MIN_DIP, |c| {
            joint_cues(profile, edges, c, w, (slope, lean)).0
        })
        .or_else(|| {
            strongest(lo, hi, MIN_STEP, |c| {
                if step_range.contains(&c) {
                    joint_cues(profile, edges, c, w, (slope, lean)).1
                } else {
                    0.0
                }
            })
        }) else {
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
        assert_eq!(joint_cuts(&p, &[], 22.0, 1.5), vec![20, 44]);
        let mut lorry = vec![6u32, 8];
        lorry.extend(std::iter::repeat_n(18, 46));
        lorry.extend([14, 10]);
        assert!(joint_cuts(&lorry, &[], 24.0, 1.5).is_empty());
    }

    #[test]
    fn a_lorry_widening_with_perspective_and_tapered_ends_is_not_cut_and_a_platoon_on_it_is() {
        // A rigid lorry of pinhole seed 9, 8 px cars expected there: the rounded front (1, 7,
        // 9) and the widening from 11 to 15 px are neither a joint.
        let lorry = [
            1u32, 7, 9, 11, 11, 11, 12, 12, 13, 13, 14, 14, 15, 15, 14, 12, 10,
        ];
        assert!(joint_cuts(&lorry, &[], 8.0, 1.5).is_empty());
        let lorry = [
            16u32, 18, 20, 21, 21, 22, 22, 22, 23, 22, 22, 23, 23, 23, 24, 24, 24, 24, 24, 24, 25,
            25, 26, 26, 26, 27, 26, 26, 27, 27, 27, 28, 28, 28, 28, 28, 28, 29, 29, 29, 30, 30, 30,
            30, 30, 30, 29, 28, 25,
        ];
        assert!(joint_cuts(&lorry, &[], 23.5, 1.5).is_empty());
        // The same widening with a car 4 px narrower than the one behind it: cut at the joint
        // (row 14), to a row.
        let mut platoon: Vec<u32> = (0..14).map(|r| 10 + r / 3).collect();
        platoon.extend((14..30).map(|r| 18 + r / 3));
        let cuts = joint_cuts(&platoon, &[], 14.0, 1.5);
        assert!(matches!(cuts[..], [c] if c.abs_diff(14) <= 1), "{cuts:?}");
    }

    /// The widths and interleaved edges of rows spanning `left[k]..=right[k]`.
    fn rows(spans: &[(u32, u32)]) -> (Vec<u32>, Vec<f32>) {
        let widths = spans.iter().map(|&(a, b)| b - a + 1).collect();
        let edges = spans
            .iter()
            .flat_map(|&(a, b)| [a as f32, b as f32])
            .collect();
        (widths, edges)
    }

    #[test]
    fn two_cars_of_one_width_side_by_side_by_three_pixels_are_cut_and_a_leaning_lorry_is_not() {
        // Two cars 12 px wide and 16 rows long, the second 3 px to the right: no valley, no
        // step in width, both edges move.
        let spans: Vec<(u32, u32)> = (0..32)
            .map(|r| if r < 16 { (10, 21) } else { (13, 24) })
            .collect();
        let (widths, edges) = rows(&spans);
        assert!(joint_cuts(&widths, &[], 14.0, 1.5).is_empty());
        let cuts = joint_cuts(&widths, &edges, 14.0, 1.5);
        assert!(matches!(cuts[..], [c] if c.abs_diff(16) <= 1), "{cuts:?}");
        // A lorry on a lane slanting across the image: both edges a pixel on every third row.
        let spans: Vec<(u32, u32)> = (0..32).map(|r| (10 + r / 3, 21 + r / 3)).collect();
        let (widths, edges) = rows(&spans);
        assert!(joint_cuts(&widths, &edges, 14.0, 1.5).is_empty());
        // A cab on its trailer's middle line, 2 px narrower on each side: its edges move apart,
        // a step in width (as before), not a shift.
        let spans: Vec<(u32, u32)> = (0..32)
            .map(|r| if r < 10 { (12, 19) } else { (10, 21) })
            .collect();
        let (widths, edges) = rows(&spans);
        assert_eq!(
            joint_cuts(&widths, &edges, 14.0, 1.5),
            joint_cuts(&widths, &[], 14.0, 1.5)
        );
    }
}
