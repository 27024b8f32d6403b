//! Matching current objects to the previous level's objects from their dissimilarities (paper, step 5).
//!
//! The input is a [`CostMatrix`]: rows are the current objects, columns the previous level's objects,
//! entries the dissimilarity of the pair under its best transform, or `f32::INFINITY` for a pair that
//! was not scored (e.g. an implausible displacement). A pair can only be matched when its cost is
//! finite and at most [`MatchingConfig::max_dissimilarity`].
//!
//! - [`MatchingMethod::Greedy`] (the paper): drop the pairs past the threshold, take the cheapest
//!   remaining pair, remove its row and column, repeat. Ties go to the lowest row, then the lowest
//!   column.
//! - [`MatchingMethod::Hungarian`] (for comparison): an optimal assignment over the allowed pairs that
//!   first matches as many pairs as possible and, among those, minimises the total cost (Kuhn-Munkres
//!   with potentials on the rectangular matrix, disallowed pairs priced above any allowed total).
//!
//! After either method, [`Matcher::recover_by_position`] (roadwatch addition) pairs what is left
//! by position alone, within [`MatchingConfig::recovery_radius_px`]. [`min_cost_assignment`] is
//! the same Kuhn-Munkres solver on a plain `f64` matrix, for the MOT evaluation.

use crate::config::{ConfigError, check_range};
use serde::{Deserialize, Serialize};

/// A dense `rows x cols` matrix of pair costs, row-major; `f32::INFINITY` (or NaN) = not scored.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CostMatrix {
    rows: usize,
    cols: usize,
    data: Vec<f32>,
}

impl CostMatrix {
    /// A `rows x cols` matrix with every pair unscored (`f32::INFINITY`).
    pub fn new(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: vec![f32::INFINITY; rows * cols],
        }
    }

    /// A matrix with entry `(r, c) = f(r, c)`.
    pub fn from_fn(rows: usize, cols: usize, mut f: impl FnMut(usize, usize) -> f32) -> Self {
        let mut m = Self::new(rows, cols);
        for r in 0..rows {
            for c in 0..cols {
                m.data[r * cols + c] = f(r, c);
            }
        }
        m
    }

    /// Resizes to `rows x cols` and marks every pair unscored, reusing the buffer.
    pub fn reset(&mut self, rows: usize, cols: usize) {
        self.rows = rows;
        self.cols = cols;
        self.data.clear();
        self.data.resize(rows * cols, f32::INFINITY);
    }

    /// Number of rows (current objects).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns (previous-level objects).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The cost of pair `(row, col)`.
    ///
    /// # Panics
    /// If `row >= rows()` or `col >= cols()`.
    #[inline]
    pub fn get(&self, row: usize, col: usize) -> f32 {
        assert!(col < self.cols, "CostMatrix::get: column out of range");
        self.data[row * self.cols + col]
    }

    /// Sets the cost of pair `(row, col)`.
    ///
    /// # Panics
    /// If `row >= rows()` or `col >= cols()`.
    #[inline]
    pub fn set(&mut self, row: usize, col: usize, cost: f32) {
        assert!(col < self.cols, "CostMatrix::set: column out of range");
        self.data[row * self.cols + col] = cost;
    }

    /// Row `row` as a slice.
    ///
    /// # Panics
    /// If `row >= rows()`.
    #[inline]
    pub fn row(&self, row: usize) -> &[f32] {
        &self.data[row * self.cols..(row + 1) * self.cols]
    }
}

/// How pairs are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum MatchingMethod {
    /// Cheapest pair first, repeatedly (paper, step 5).
    #[default]
    Greedy,
    /// Optimal assignment: most pairs, then least total cost.
    Hungarian,
}

/// Default matching method (paper: greedy).
pub const DEFAULT_MATCHING_METHOD: MatchingMethod = MatchingMethod::Greedy;

/// Default largest dissimilarity (eq. 3, 0..=1) of a pair that may be matched.
///
/// roadwatch choice: the paper drops pairs past a threshold without giving its value. On the CDnet
/// highway ground truth at the GA defaults (tests/ga_highway.rs, `dissimilarity_distribution`), 179
/// same-vehicle pairs of consecutive frames scored median 0.095, 95th percentile 0.153, max 0.24
/// (98.9% at or below 0.2), while 546 pairs of different vehicles scored median 0.236 (28% at or
/// below 0.2). Greedy matching takes the best pairs first, so the threshold only has to reject
/// what is left over: 0.2.
pub const DEFAULT_MAX_DISSIMILARITY: f32 = 0.2;

/// Default weight of the motion term in the pairing cost.
///
/// roadwatch addition (0 = the paper: dissimilarity alone). The cost of a pair that passed the
/// dissimilarity threshold is `dissimilarity + position_weight * distance / max_displacement_px`,
/// where distance is from the track's constant-velocity prediction to the object's centroid. Among
/// look-alike vehicles (same colour, adjacent lanes) and among an object's own recent
/// observations, the one that moved as predicted wins; 0.1 keeps appearance the main criterion
/// (a full gate of distance weighs as much as half the dissimilarity threshold).
pub const DEFAULT_POSITION_WEIGHT: f32 = 0.1;

/// Default radius of the recovery pass, pixels.
///
/// roadwatch addition (0 = off, the paper): an object left unmatched after the dissimilarity
/// pairing is given to an unmatched track whose predicted centroid lies within this radius (the
/// nearest first). The dissimilarity of partly visible vehicles (entering or leaving the image) and
/// of tiny far-away ones can pass the threshold now and then although the motion is unambiguous;
/// without this pass each such frame would start a new track.
pub const DEFAULT_RECOVERY_RADIUS_PX: f32 = 6.0;

/// Settings of the matching step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatchingConfig {
    /// How pairs are chosen.
    pub method: MatchingMethod,
    /// Largest dissimilarity of a pair that may be matched (0..=1, inclusive).
    pub max_dissimilarity: f32,
    /// Weight of the distance to the predicted position in the pairing cost (0 = paper).
    pub position_weight: f32,
    /// Radius of the position-only recovery pass for objects left unmatched, pixels (0 = off).
    pub recovery_radius_px: f32,
}

impl Default for MatchingConfig {
    fn default() -> Self {
        Self {
            method: DEFAULT_MATCHING_METHOD,
            max_dissimilarity: DEFAULT_MAX_DISSIMILARITY,
            position_weight: DEFAULT_POSITION_WEIGHT,
            recovery_radius_px: DEFAULT_RECOVERY_RADIUS_PX,
        }
    }
}

impl MatchingConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range(
            "matching.max_dissimilarity",
            self.max_dissimilarity,
            0.0,
            1.0,
        )?;
        check_range("matching.position_weight", self.position_weight, 0.0, 10.0)?;
        check_range(
            "matching.recovery_radius_px",
            self.recovery_radius_px,
            0.0,
            1000.0,
        )
    }
}

/// Whether a cost may be matched under `max`.
#[inline]
fn allowed(cost: f32, max: f32) -> bool {
    cost.is_finite() && cost <= max
}

/// Matches rows to columns; returns `(row, col)` pairs sorted by row, each row and column at most once,
/// every pair finite and at most `cfg.max_dissimilarity`.
pub fn assign(costs: &CostMatrix, cfg: &MatchingConfig) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    Matcher::new().assign_into(costs, cfg, &mut out);
    out
}

/// Buffers for [`assign`] and [`Matcher::recover_by_position`], kept between frames so that
/// matching allocates nothing in steady state.
#[derive(Debug, Clone, Default)]
pub struct Matcher {
    candidates: Vec<(f32, u32, u32)>,
    row_used: Vec<bool>,
    col_used: Vec<bool>,
    /// `(distance, candidate index)` of the recovery pass.
    near: Vec<(f32, usize)>,
    hungarian: Hungarian,
}

impl Matcher {
    /// Empty buffers.
    pub fn new() -> Self {
        Self::default()
    }

    /// Like [`assign`], writing the pairs into `out` (cleared first).
    pub fn assign_into(
        &mut self,
        costs: &CostMatrix,
        cfg: &MatchingConfig,
        out: &mut Vec<(usize, usize)>,
    ) {
        out.clear();
        match cfg.method {
            MatchingMethod::Greedy => self.greedy(costs, cfg.max_dissimilarity, out),
            MatchingMethod::Hungarian => {
                self.hungarian.solve(costs, cfg.max_dissimilarity, out);
            }
        }
        out.sort_unstable();
    }

    /// The position-only recovery pass (roadwatch addition; see
    /// [`DEFAULT_RECOVERY_RADIUS_PX`]): after the dissimilarity matching left `pairs` on a
    /// `rows x cols` problem, each candidate pair `candidates[k]` whose distance `distances[k]`
    /// (object centroid to the track's predicted centroid, pixels) is at most `radius` is
    /// appended to `pairs` when its row and column are both still free, the nearest first (ties
    /// by the lower candidate index). A `radius` of 0 (or less, or NaN) turns the pass off.
    ///
    /// `pairs` keeps the matching's pairs first, in their order; the recovered ones follow, so it
    /// is no longer sorted by row when anything was recovered.
    ///
    /// # Panics
    /// If `distances` is shorter than `candidates`, or a pair is outside `rows x cols`.
    pub fn recover_by_position(
        &mut self,
        rows: usize,
        cols: usize,
        candidates: &[(usize, usize)],
        distances: &[f32],
        radius: f32,
        pairs: &mut Vec<(usize, usize)>,
    ) {
        if radius.is_nan() || radius <= 0.0 {
            return;
        }
        let Self {
            row_used,
            col_used,
            near,
            ..
        } = self;
        row_used.clear();
        row_used.resize(rows, false);
        col_used.clear();
        col_used.resize(cols, false);
        for &(r, c) in pairs.iter() {
            row_used[r] = true;
            col_used[c] = true;
        }
        near.clear();
        near.extend(
            (0..candidates.len())
                .filter(|&k| distances[k] <= radius)
                .map(|k| (distances[k], k)),
        );
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(_, k) in near.iter() {
            let (r, c) = candidates[k];
            if !row_used[r] && !col_used[c] {
                row_used[r] = true;
                col_used[c] = true;
                pairs.push((r, c));
            }
        }
    }

    fn greedy(&mut self, costs: &CostMatrix, max: f32, out: &mut Vec<(usize, usize)>) {
        self.candidates.clear();
        for r in 0..costs.rows() {
            for (c, &v) in costs.row(r).iter().enumerate() {
                if allowed(v, max) {
                    self.candidates.push((v, r as u32, c as u32));
                }
            }
        }
        self.candidates
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        self.row_used.clear();
        self.row_used.resize(costs.rows(), false);
        self.col_used.clear();
        self.col_used.resize(costs.cols(), false);
        let limit = costs.rows().min(costs.cols());
        for &(_, r, c) in &self.candidates {
            let (r, c) = (r as usize, c as usize);
            if self.row_used[r] || self.col_used[c] {
                continue;
            }
            self.row_used[r] = true;
            self.col_used[c] = true;
            out.push((r, c));
            if out.len() == limit {
                break;
            }
        }
    }
}

/// Minimum-cost assignment on a `rows x cols` matrix (row-major `cost`), rectangular allowed:
/// exactly `min(rows, cols)` pairs are made. Returns for each row its column, if any.
/// Non-finite costs are treated as larger than every finite one.
///
/// Shortest augmenting paths with potentials (Kuhn-Munkres / Jonker-Volgenant form),
/// `O(min^2 * max)`: the crate's one solver, the one [`MatchingMethod::Hungarian`] uses, here on
/// plain `f64` costs without a threshold (the MOT evaluation, `eval::mot`, uses it).
///
/// # Panics
/// When `cost.len() != rows * cols` (a caller bug).
pub fn min_cost_assignment(cost: &[f64], rows: usize, cols: usize) -> Vec<Option<usize>> {
    assert_eq!(cost.len(), rows * cols, "cost matrix must be rows x cols");
    if rows == 0 || cols == 0 {
        return vec![None; rows];
    }
    // Replace non-finite entries by a value above any finite assignment's total.
    let finite_max = cost
        .iter()
        .filter(|c| c.is_finite())
        .fold(0.0_f64, |m, c| m.max(c.abs()));
    let big = (finite_max + 1.0) * (rows.min(cols) as f64 + 1.0);
    let sanitized: Vec<f64>;
    let cost = if cost.iter().all(|c| c.is_finite()) {
        cost
    } else {
        sanitized = cost
            .iter()
            .map(|&c| if c.is_finite() { c } else { big })
            .collect();
        &sanitized
    };
    if rows <= cols {
        Hungarian::default().solve_dense(cost, rows, cols, false)
    } else {
        // Solve the transpose (columns as rows), then invert the answer.
        let by_col = Hungarian::default().solve_dense(cost, cols, rows, true);
        let mut by_row = vec![None; rows];
        for (c, r) in by_col.into_iter().enumerate() {
            if let Some(r) = r {
                by_row[r] = Some(c);
            }
        }
        by_row
    }
}

/// Kuhn-Munkres with row/column potentials (the O(n^2 m) shortest-augmenting-path form), on the matrix
/// transposed if needed so that rows <= columns.
#[derive(Debug, Clone, Default)]
struct Hungarian {
    /// Working costs, `n x m` with `n <= m`, row-major, f64.
    a: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    /// `p[j]` = 1-based row assigned to column `j` (1-based), 0 = none.
    p: Vec<usize>,
    way: Vec<usize>,
    minv: Vec<f64>,
    used: Vec<bool>,
}

impl Hungarian {
    /// Kuhn-Munkres on the finite `n x m` matrix in `self.a` (row-major, `n <= m`): afterwards
    /// `self.p[j]` is the 1-based row assigned to 1-based column `j` (0 = none), `min(n, m) = n`
    /// columns assigned at minimum total cost. The one solver of the crate: matching and the
    /// MOT evaluation ([`min_cost_assignment`]) both use it.
    fn run(&mut self, n: usize, m: usize) {
        self.u.clear();
        self.u.resize(n + 1, 0.0);
        self.v.clear();
        self.v.resize(m + 1, 0.0);
        self.p.clear();
        self.p.resize(m + 1, 0);
        self.way.clear();
        self.way.resize(m + 1, 0);
        for i in 1..=n {
            self.p[0] = i;
            let mut j0 = 0usize;
            self.minv.clear();
            self.minv.resize(m + 1, f64::INFINITY);
            self.used.clear();
            self.used.resize(m + 1, false);
            loop {
                self.used[j0] = true;
                let i0 = self.p[j0];
                let mut delta = f64::INFINITY;
                let mut j1 = 0usize;
                for j in 1..=m {
                    if self.used[j] {
                        continue;
                    }
                    let cur = self.a[(i0 - 1) * m + (j - 1)] - self.u[i0] - self.v[j];
                    if cur < self.minv[j] {
                        self.minv[j] = cur;
                        self.way[j] = j0;
                    }
                    if self.minv[j] < delta {
                        delta = self.minv[j];
                        j1 = j;
                    }
                }
                if j1 == 0 {
                    // Only reachable with NaN costs, which callers remove; stop rather than loop.
                    break;
                }
                for j in 0..=m {
                    if self.used[j] {
                        self.u[self.p[j]] += delta;
                        self.v[j] -= delta;
                    } else {
                        self.minv[j] -= delta;
                    }
                }
                j0 = j1;
                if self.p[j0] == 0 {
                    break;
                }
            }
            loop {
                let j1 = self.way[j0];
                self.p[j0] = self.p[j1];
                j0 = j1;
                if j0 == 0 {
                    break;
                }
            }
        }
    }

    /// Kuhn-Munkres on the finite `f64` matrix `cost` for `n <= m`: `n` rows, `m` columns; for
    /// each row its column. With `transposed`, `cost` is the `m x n` matrix whose transpose is
    /// solved (entry `(i, j)` read at `j * n + i`).
    fn solve_dense(
        &mut self,
        cost: &[f64],
        n: usize,
        m: usize,
        transposed: bool,
    ) -> Vec<Option<usize>> {
        self.a.clear();
        self.a.reserve(n * m);
        for i in 0..n {
            for j in 0..m {
                self.a.push(if transposed {
                    cost[j * n + i]
                } else {
                    cost[i * m + j]
                });
            }
        }
        self.run(n, m);
        let mut ans = vec![None; n];
        for j in 1..=m {
            if self.p[j] != 0 {
                ans[self.p[j] - 1] = Some(j - 1);
            }
        }
        ans
    }

    fn solve(&mut self, costs: &CostMatrix, max: f32, out: &mut Vec<(usize, usize)>) {
        let transpose = costs.rows() > costs.cols();
        let (n, m) = if transpose {
            (costs.cols(), costs.rows())
        } else {
            (costs.rows(), costs.cols())
        };
        if n == 0 {
            return;
        }
        let entry = |i: usize, j: usize| {
            if transpose {
                costs.get(j, i)
            } else {
                costs.get(i, j)
            }
        };
        // Shift allowed costs to >= 0 and price disallowed pairs above any total of allowed ones, so
        // that the optimum first maximises the number of allowed pairs, then minimises their cost.
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..n {
            for j in 0..m {
                let c = entry(i, j);
                if allowed(c, max) {
                    lo = lo.min(c as f64);
                    hi = hi.max(c as f64);
                }
            }
        }
        if lo > hi {
            return; // nothing allowed
        }
        let forbidden = (hi - lo + 1.0) * (n as f64 + 1.0);
        self.a.clear();
        for i in 0..n {
            for j in 0..m {
                let c = entry(i, j);
                self.a.push(if allowed(c, max) {
                    c as f64 - lo
                } else {
                    forbidden
                });
            }
        }

        self.run(n, m);

        for j in 1..=m {
            let i = self.p[j];
            if i == 0 {
                continue;
            }
            let (r, c) = if transpose {
                (j - 1, i - 1)
            } else {
                (i - 1, j - 1)
            };
            if allowed(costs.get(r, c), max) {
                out.push((r, c));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const INF: f32 = f32::INFINITY;

    fn matrix(rows: &[&[f32]]) -> CostMatrix {
        CostMatrix::from_fn(rows.len(), rows.first().map_or(0, |r| r.len()), |r, c| {
            rows[r][c]
        })
    }

    fn greedy(max: f32) -> MatchingConfig {
        MatchingConfig {
            method: MatchingMethod::Greedy,
            max_dissimilarity: max,
            ..MatchingConfig::default()
        }
    }

    fn hungarian(max: f32) -> MatchingConfig {
        MatchingConfig {
            method: MatchingMethod::Hungarian,
            max_dissimilarity: max,
            ..MatchingConfig::default()
        }
    }

    #[test]
    fn greedy_takes_the_cheapest_pair_first() {
        // Greedy takes (0,0)=0.1, then row 1 can only take (1,1)=0.9 which is past 0.5: one pair.
        // The optimal assignment (0,1)+(1,0) = 0.2 + 0.3 matches both.
        let m = matrix(&[&[0.1, 0.2], &[0.3, 0.9]]);
        assert_eq!(assign(&m, &greedy(0.5)), vec![(0, 0)]);
        assert_eq!(assign(&m, &greedy(1.0)), vec![(0, 0), (1, 1)]);
        assert_eq!(assign(&m, &hungarian(0.5)), vec![(0, 1), (1, 0)]);
    }

    #[test]
    fn greedy_breaks_ties_by_row_then_column() {
        let m = matrix(&[&[0.5, 0.5, 0.5], &[0.5, 0.5, 0.5]]);
        assert_eq!(assign(&m, &greedy(1.0)), vec![(0, 0), (1, 1)]);
        // Same cost in rows 1 and 0 of column 1: row 0 wins it; row 1 then takes its next best.
        let m = matrix(&[&[0.9, 0.2, 0.9], &[0.9, 0.2, 0.3]]);
        assert_eq!(assign(&m, &greedy(1.0)), vec![(0, 1), (1, 2)]);
        // Column tie within a row: lowest column.
        let m = matrix(&[&[0.4, 0.4]]);
        assert_eq!(assign(&m, &greedy(1.0)), vec![(0, 0)]);
    }

    #[test]
    fn greedy_on_a_rectangular_table_with_unscored_pairs() {
        // 3 current x 2 previous; row 2 was never scored.
        let m = matrix(&[&[0.30, 0.05], &[0.10, 0.07], &[INF, INF]]);
        assert_eq!(assign(&m, &greedy(0.25)), vec![(0, 1), (1, 0)]);
        // NaN counts as unscored too; the threshold is inclusive.
        let m = matrix(&[&[f32::NAN, 0.25], &[0.2500001, INF]]);
        assert_eq!(assign(&m, &greedy(0.25)), vec![(0, 1)]);
        assert_eq!(assign(&m, &hungarian(0.25)), vec![(0, 1)]);
    }

    #[test]
    fn empty_matrices() {
        for cfg in [greedy(1.0), hungarian(1.0)] {
            assert!(assign(&CostMatrix::new(0, 0), &cfg).is_empty());
            assert!(assign(&CostMatrix::new(3, 0), &cfg).is_empty());
            assert!(assign(&CostMatrix::new(0, 3), &cfg).is_empty());
            assert!(assign(&CostMatrix::new(2, 2), &cfg).is_empty());
        }
    }

    #[test]
    fn reset_reuses_and_clears() {
        let mut m = CostMatrix::new(2, 3);
        m.set(1, 2, 0.5);
        assert_eq!(m.get(1, 2), 0.5);
        assert_eq!(m.row(1), &[INF, INF, 0.5]);
        m.reset(3, 1);
        assert_eq!((m.rows(), m.cols()), (3, 1));
        assert!((0..3).all(|r| m.get(r, 0) == INF));
    }

    #[test]
    fn matcher_reuse_gives_the_same_answers() {
        let mut matcher = Matcher::new();
        let mut out = vec![(9, 9)];
        let a = matrix(&[&[0.1, 0.2], &[0.3, 0.9]]);
        let b = matrix(&[&[0.3], &[0.1], &[0.2]]);
        for cfg in [greedy(0.5), hungarian(0.5)] {
            matcher.assign_into(&a, &cfg, &mut out);
            assert_eq!(out, assign(&a, &cfg));
            matcher.assign_into(&b, &cfg, &mut out);
            assert_eq!(out, vec![(1, 0)]);
        }
    }

    #[test]
    fn recovery_pairs_the_nearest_free_candidates_within_the_radius() {
        let mut matcher = Matcher::new();
        // 3 rows x 3 columns; (0, 0) was matched by dissimilarity.
        let candidates = [(0, 0), (0, 1), (1, 0), (1, 1), (1, 2), (2, 1), (2, 2)];
        let distances = [0.5, 1.0, 2.0, 4.0, 3.0, 3.0, 9.0];
        let mut pairs = vec![(0, 0)];
        matcher.recover_by_position(3, 3, &candidates, &distances, 6.0, &mut pairs);
        // Row 0 and column 0 are taken; nearest first: (1, 2) and (2, 1) at 3.0 (candidate 4
        // before 5), then (1, 1) finds row 1 taken; (2, 2) is past the radius.
        assert_eq!(pairs, vec![(0, 0), (1, 2), (2, 1)]);
        // The radius is inclusive; 0 turns the pass off.
        let mut pairs = vec![];
        matcher.recover_by_position(3, 3, &candidates, &distances, 0.5, &mut pairs);
        assert_eq!(pairs, vec![(0, 0)]);
        let mut pairs = vec![];
        matcher.recover_by_position(3, 3, &candidates, &distances, 0.0, &mut pairs);
        assert!(pairs.is_empty());
        // Equal distances: the lower candidate index first.
        let mut pairs = vec![];
        matcher.recover_by_position(1, 2, &[(0, 1), (0, 0)], &[2.0, 2.0], 6.0, &mut pairs);
        assert_eq!(pairs, vec![(0, 1)]);
    }

    #[test]
    fn min_cost_assignment_on_rectangles_and_unscored_pairs() {
        let cost = [1.0, 2.0, 3.0, 2.0, 4.0, 6.0];
        // 2 x 3: row 0 -> 1, row 1 -> 0 (2 + 2 < 1 + 4).
        assert_eq!(min_cost_assignment(&cost, 2, 3), vec![Some(1), Some(0)]);
        // 3 x 2 (the transpose): one row is left without a column.
        let t = [1.0, 2.0, 2.0, 4.0, 3.0, 6.0];
        assert_eq!(min_cost_assignment(&t, 3, 2), vec![Some(1), Some(0), None]);
        // Non-finite costs lose to every finite one.
        let inf = [f64::INFINITY, 5.0, 1.0, f64::NAN];
        assert_eq!(min_cost_assignment(&inf, 2, 2), vec![Some(1), Some(0)]);
        assert_eq!(min_cost_assignment(&[], 2, 0), vec![None, None]);
    }

    #[test]
    fn validate_and_serde() {
        assert!(MatchingConfig::default().validate().is_ok());
        assert!(greedy(-0.1).validate().is_err());
        assert!(greedy(f32::NAN).validate().is_err());
        let s = serde_json::to_string(&hungarian(0.3)).unwrap();
        assert!(s.contains("\"hungarian\""), "{s}");
        assert_eq!(
            serde_json::from_str::<MatchingConfig>(&s).unwrap(),
            hungarian(0.3)
        );
        assert!(serde_json::from_str::<MatchingConfig>("{\"max\": 1}").is_err());
    }

    /// The best (count, total cost) over all partial matchings of allowed pairs, by enumeration.
    fn brute_force(m: &CostMatrix, max: f32) -> (usize, f64) {
        fn go(
            m: &CostMatrix,
            max: f32,
            row: usize,
            used: &mut Vec<bool>,
            count: usize,
            cost: f64,
            best: &mut (usize, f64),
        ) {
            if row == m.rows() {
                if count > best.0 || (count == best.0 && cost < best.1) {
                    *best = (count, cost);
                }
                return;
            }
            go(m, max, row + 1, used, count, cost, best);
            for c in 0..m.cols() {
                let v = m.get(row, c);
                if !used[c] && allowed(v, max) {
                    used[c] = true;
                    go(m, max, row + 1, used, count + 1, cost + v as f64, best);
                    used[c] = false;
                }
            }
        }
        let mut best = (0, 0.0);
        go(m, max, 0, &mut vec![false; m.cols()], 0, 0.0, &mut best);
        best
    }

    fn check_valid(m: &CostMatrix, max: f32, pairs: &[(usize, usize)]) -> (usize, f64) {
        let mut rows = vec![false; m.rows()];
        let mut cols = vec![false; m.cols()];
        let mut total = 0.0;
        for w in pairs.windows(2) {
            assert!(w[0].0 < w[1].0, "not sorted by row: {pairs:?}");
        }
        for &(r, c) in pairs {
            assert!(!rows[r] && !cols[c], "reused row or column: {pairs:?}");
            rows[r] = true;
            cols[c] = true;
            assert!(allowed(m.get(r, c), max), "pair past threshold: {pairs:?}");
            total += m.get(r, c) as f64;
        }
        (pairs.len(), total)
    }

    /// Random small matrices: costs on a coarse grid of 0.05 steps in 0..=1 (to create ties), about
    /// one in five unscored.
    fn small_matrix() -> impl Strategy<Value = CostMatrix> {
        (0usize..=5, 0usize..=5).prop_flat_map(|(r, c)| {
            proptest::collection::vec(
                prop_oneof![1 => Just(INF), 4 => (0u32..=20).prop_map(|x| x as f32 * 0.05)],
                r * c,
            )
            .prop_map(move |v| CostMatrix::from_fn(r, c, |i, j| v[i * c + j]))
        })
    }

    proptest! {
        #[test]
        fn hungarian_equals_brute_force(m in small_matrix(), max_step in 0u32..=20) {
            let max = max_step as f32 * 0.05;
            let pairs = assign(&m, &hungarian(max));
            let (count, total) = check_valid(&m, max, &pairs);
            let (best_count, best_total) = brute_force(&m, max);
            prop_assert_eq!(count, best_count);
            prop_assert!((total - best_total).abs() < 1e-5, "{} vs {}", total, best_total);
        }

        #[test]
        fn greedy_never_matches_past_the_threshold(m in small_matrix(), max_step in 0u32..=20) {
            let max = max_step as f32 * 0.05;
            let pairs = assign(&m, &greedy(max));
            check_valid(&m, max, &pairs);
            // Greedy is maximal: no allowed pair is left with both its row and column free.
            let rows: Vec<usize> = pairs.iter().map(|p| p.0).collect();
            let cols: Vec<usize> = pairs.iter().map(|p| p.1).collect();
            for r in 0..m.rows() {
                for c in 0..m.cols() {
                    if allowed(m.get(r, c), max) {
                        prop_assert!(rows.contains(&r) || cols.contains(&c));
                    }
                }
            }
        }
    }
}
