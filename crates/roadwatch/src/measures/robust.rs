//! Robust line fits and percentiles for the measures.

/// Most points a Theil-Sen fit takes pairs of; longer series are evenly subsampled first so the
/// fit stays `O(n²)` in at most this many points.
const MAX_THEIL_SEN_POINTS: usize = 300;

fn median_of(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The median of `values` (`None` when empty).
pub(crate) fn median(values: &[f64]) -> Option<f64> {
    median_of(&mut values.to_vec())
}

/// Theil-Sen line through `(t, s)` points: `(slope, intercept)`, the median of the pairwise
/// slopes and the median of `s - slope * t` (Sen 1968). Robust to just under 29% of outliers,
/// e.g. boxes cut by a merge or by shadows. `None` with fewer than two distinct times.
pub fn theil_sen(points: &[(f64, f64)]) -> Option<(f64, f64)> {
    let step = points.len().div_ceil(MAX_THEIL_SEN_POINTS).max(1);
    let p: Vec<(f64, f64)> = points.iter().step_by(step).copied().collect();
    let mut slopes = Vec::with_capacity(p.len() * p.len() / 2);
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            let dt = p[j].0 - p[i].0;
            if dt.abs() > 1e-9 {
                slopes.push((p[j].1 - p[i].1) / dt);
            }
        }
    }
    let slope = median_of(&mut slopes)?;
    let mut rest: Vec<f64> = points.iter().map(|&(t, s)| s - slope * t).collect();
    let intercept = median_of(&mut rest)?;
    Some((slope, intercept))
}

/// Least-squares slope of `(t, s)` points; `None` with fewer than two distinct times.
pub(crate) fn ls_slope(points: &[(f64, f64)]) -> Option<f64> {
    let n = points.len() as f64;
    if points.len() < 2 {
        return None;
    }
    let mt = points.iter().map(|p| p.0).sum::<f64>() / n;
    let ms = points.iter().map(|p| p.1).sum::<f64>() / n;
    let stt: f64 = points.iter().map(|p| (p.0 - mt).powi(2)).sum();
    let sts: f64 = points.iter().map(|p| (p.0 - mt) * (p.1 - ms)).sum();
    (stt > 1e-12).then(|| sts / stt)
}

/// The `q`-th percentile (0..=100) of `values` by linear interpolation between order statistics
/// (Hyndman and Fan's type 7, the default of R and NumPy); `None` when empty.
pub fn percentile(values: &[f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let h = (v.len() - 1) as f64 * (q / 100.0).clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    Some(v[lo] + (h - lo as f64) * (v[hi] - v[lo]))
}
