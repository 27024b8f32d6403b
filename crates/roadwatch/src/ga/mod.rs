//! The genetic algorithm that finds, per object pair, the transform of eq. 4 minimising the
//! dissimilarity of eq. 3 (paper, step 4), plus an exhaustive solver to compare it with.
//!
//! The search space is the paper's 20-bit [`Chromosome`] decoded through a [`Calibration`] (eq. 5).
//! The GA ([`optimise`], or [`GaWorkspace::optimise`] to reuse buffers):
//! 1. an initial population of [`GaConfig::population`] chromosomes, uniformly random; with
//!    [`InitialPopulation::RandomWithIdentity`] (the default, a roadwatch addition) the first one is the
//!    chromosome nearest the identity transform, because after centroid alignment the same vehicle in
//!    consecutive frames is usually close to it;
//! 2. fitness `1 / (D + C)` with `D` the dissimilarity and `C` = [`GaConfig::fitness_offset`];
//! 3. for [`GaConfig::generations`] generations: the [`GaConfig::elitism`] best chromosomes are copied
//!    unchanged (0 = the paper's plain generational GA), the rest of the new population comes from pairs
//!    of parents chosen by roulette wheel, recombined by one-point crossover with probability
//!    [`GaConfig::crossover_probability`] (copied otherwise), then mutated bit by bit with probability
//!    [`GaConfig::mutation_probability`];
//! 4. the best chromosome evaluated in any generation is the result; with
//!    [`Refinement::HillClimb`] (the default, a roadwatch addition) it is first polished by steepest
//!    descent over its neighbours one code away in each field. Binary codes have "Hamming cliffs"
//!    (shift code 7 = `0111` and 8 = `1000` are one pixel apart but four bit flips apart), so the GA
//!    often stops one code from the optimum; a few dozen extra evaluations close that gap.
//!
//! [`Refinement::None`], [`InitialPopulation::Random`] and `elitism = 0` give the paper's plain GA.
//!
//! Evaluations are memoised per call: a chromosome seen before in the same call (an elite, a clone
//! from selection without crossover or mutation) costs no new evaluation. [`Solution::evaluations`]
//! counts the evaluations actually made.

mod chromosome;
mod exhaustive;
mod operators;

pub use chromosome::{
    CHROMOSOME_COUNT, Calibration, Chromosome, DEFAULT_SCALE_OFFSET, DEFAULT_SCALE_STEP,
    DEFAULT_SHIFT_OFFSET,
};
pub(crate) use chromosome::{SCALE_CODE_MAX, SHIFT_CODE_MAX};
pub use exhaustive::exhaustive;
pub(crate) use operators::{crossover, mutate, random_cut, roulette};

use crate::config::{ConfigError, check_range};
use crate::dissimilarity::PairProblem;
use crate::records::Transform;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Default population size.
///
/// roadwatch choice: with [`DEFAULT_GENERATIONS`], elitism 1 and hill climbing this bounds a pair at
/// 1,856 evaluations (0.18% of the 2^20 chromosomes; about 780 are made in practice thanks to the
/// memo). On 30 real highway pairs x 4 seeds it reached the exhaustive optimum exactly in 62% of the
/// runs and within 5% in 78% (median ratio 1.0, 75th percentile 1.03); 30 x 40 did slightly worse,
/// 60 x 60 better at twice the cost (tests/ga_highway.rs, `ga_settings_sweep`).
pub const DEFAULT_POPULATION: u32 = 40;
/// Default early stop: generations without improvement of the best before the search ends.
///
/// roadwatch addition (0 = the paper's fixed generation count): on real pairs the best is usually
/// found within the first 10-20 generations, and the remaining ones only re-evaluate near copies
/// of it. Stopping after 12 generations without improvement halves the pipeline's GA time on
/// highway; on the 30 highway pairs of tests/ga_highway.rs the median GA/exhaustive ratio stays
/// 1.000, and the known-transform unit test lands on the truth in 70% of 1,000 seeds (79% without
/// the early stop, 58% after 8 stalled generations, 36% after 5, where the highway median also
/// rises to 1.008).
pub const DEFAULT_STALL_GENERATIONS: u32 = 12;

/// Default number of generations after the initial one (the stop criterion).
///
/// roadwatch choice: "a few dozen" as in the paper; see [`DEFAULT_POPULATION`].
pub const DEFAULT_GENERATIONS: u32 = 40;
/// Default probability that a pair of parents is recombined by one-point crossover (paper: 0.6).
pub const DEFAULT_CROSSOVER_PROBABILITY: f64 = 0.6;
/// Default probability that each bit of a child flips (paper: 0.03 per bit).
pub const DEFAULT_MUTATION_PROBABILITY: f64 = 0.03;
/// Default offset `C` of the fitness `1 / (D + C)`, same unit as the dissimilarity (0..=1).
///
/// roadwatch choice: the paper adds a constant so that `D = 0` has a finite fitness; 0.01 keeps the
/// fitness ratio between a good match (D ~ 0.05) and a transform that leaves the target (D ~ 1) near
/// 17, a strong but not degenerate roulette-wheel pressure.
pub const DEFAULT_FITNESS_OFFSET: f64 = 0.01;
/// Default number of best chromosomes copied unchanged into the next generation.
///
/// roadwatch choice: the paper's GA has no elitism (set 0 for the paper-exact algorithm); keeping the
/// best one makes the best dissimilarity non-increasing over generations and costs no evaluation
/// thanks to the memo.
pub const DEFAULT_ELITISM: u32 = 1;
/// Default seed of the GA's random numbers (roadwatch choice: any fixed value; runs are reproducible).
pub const DEFAULT_SEED: u64 = 0x5EED_0006;
/// Largest accepted population (roadwatch choice: 250 times the default).
pub const MAX_POPULATION: u32 = 10_000;
/// Largest accepted number of generations (roadwatch choice: 250 times the default).
pub const MAX_GENERATIONS: u32 = 10_000;
/// Largest accepted `population x (generations + 1)`, the chromosomes one search makes: the
/// number of distinct chromosomes ([`CHROMOSOME_COUNT`], 2^20), beyond which an exhaustive search
/// is cheaper (roadwatch choice: 655 times the default budget; it bounds one pair's search to
/// about a second, where `population = generations = 100000` would never end).
pub const MAX_GA_BUDGET: u64 = CHROMOSOME_COUNT as u64;

/// How the first generation is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InitialPopulation {
    /// Uniformly random chromosomes (paper).
    Random,
    /// Uniformly random chromosomes, the first replaced by the one nearest the identity transform
    /// (roadwatch default).
    #[default]
    RandomWithIdentity,
}

/// What is done with the GA's best chromosome before it is returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Refinement {
    /// Return it as is (paper).
    None,
    /// Steepest descent over the 8 chromosomes one code away (each of `dx`, `dy`, `kx`, `ky` by ±1),
    /// at most [`MAX_HILL_CLIMB_STEPS`] moves (roadwatch default).
    #[default]
    HillClimb,
}

/// Largest number of moves of [`Refinement::HillClimb`] (roadwatch choice: far more than the few
/// moves seen in practice, a bound on the cost of a pathological landscape).
pub const MAX_HILL_CLIMB_STEPS: u32 = 32;

/// Settings of the genetic algorithm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaConfig {
    /// Chromosomes per generation (2..=10000; with the generations, see [`MAX_GA_BUDGET`]).
    pub population: u32,
    /// Generations after the initial one (0..=10000); the only stop criterion besides
    /// [`stall_generations`](Self::stall_generations).
    pub generations: u32,
    /// Probability that two selected parents are recombined (0..=1).
    pub crossover_probability: f64,
    /// Probability that each bit of a child flips (0..=1).
    pub mutation_probability: f64,
    /// `C` in the fitness `1 / (D + C)` (greater than 0, at most 10).
    pub fitness_offset: f64,
    /// Code-to-transform mapping (eq. 5).
    pub calibration: Calibration,
    /// Best chromosomes copied unchanged into each new generation (0 = paper; below `population`).
    pub elitism: u32,
    /// How the first generation is made.
    pub initial_population: InitialPopulation,
    /// What is done with the best chromosome at the end.
    pub refinement: Refinement,
    /// Stop early once the best dissimilarity has not improved for this many generations
    /// (0 = never: the paper's fixed number of generations).
    pub stall_generations: u32,
    /// Seed for [`GaConfig::rng`].
    pub seed: u64,
}

impl Default for GaConfig {
    fn default() -> Self {
        Self {
            population: DEFAULT_POPULATION,
            generations: DEFAULT_GENERATIONS,
            crossover_probability: DEFAULT_CROSSOVER_PROBABILITY,
            mutation_probability: DEFAULT_MUTATION_PROBABILITY,
            fitness_offset: DEFAULT_FITNESS_OFFSET,
            stall_generations: DEFAULT_STALL_GENERATIONS,
            calibration: Calibration::default(),
            elitism: DEFAULT_ELITISM,
            initial_population: InitialPopulation::default(),
            refinement: Refinement::default(),
            seed: DEFAULT_SEED,
        }
    }
}

impl GaConfig {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("ga.population", self.population, 2, MAX_POPULATION)?;
        check_range("ga.generations", self.generations, 0, MAX_GENERATIONS)?;
        let budget = u64::from(self.population) * (u64::from(self.generations) + 1);
        if budget > MAX_GA_BUDGET {
            return Err(ConfigError::invalid(
                "ga.population",
                format!(
                    "population x (generations + 1) = {} x {} = {budget} chromosomes per search; \
                     at most {MAX_GA_BUDGET} (the number of distinct chromosomes) are allowed",
                    self.population,
                    u64::from(self.generations) + 1
                ),
            ));
        }
        check_range(
            "ga.crossover_probability",
            self.crossover_probability,
            0.0,
            1.0,
        )?;
        check_range(
            "ga.mutation_probability",
            self.mutation_probability,
            0.0,
            1.0,
        )?;
        check_range("ga.fitness_offset", self.fitness_offset, 1e-9, 10.0)?;
        if self.elitism >= self.population {
            return Err(ConfigError::invalid(
                "ga.elitism",
                format!(
                    "{} must be below the population ({})",
                    self.elitism, self.population
                ),
            ));
        }
        self.calibration.validate()
    }

    /// A random number generator seeded from [`seed`](Self::seed).
    pub fn rng(&self) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(self.seed)
    }

    /// Upper bound on the objective evaluations of one [`optimise`] call.
    pub fn max_evaluations(&self) -> u32 {
        let pop = self.population.max(2) as u64;
        let elite = (self.elitism as u64).min(pop - 1);
        let mut total = pop + self.generations as u64 * (pop - elite);
        if self.refinement == Refinement::HillClimb {
            total += 8 * MAX_HILL_CLIMB_STEPS as u64;
        }
        total.min(CHROMOSOME_COUNT as u64) as u32
    }
}

/// The best transform found for one pair.
#[derive(Debug, Clone, Copy, PartialEq)]
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub struct Solution {
    /// The best chromosome.
    pub chromosome: Chromosome,
    /// Its transform (eq. 4), mapping the smaller object onto the bigger one.
    pub transform: Transform,
    /// Its dissimilarity (eq. 3), 0..=1.
    pub dissimilarity: f32,
    /// Objective evaluations made (repeated chromosomes are not re-evaluated).
    pub evaluations: u32,
}

/// Runs the genetic algorithm on one pair with fresh buffers; see [`GaWorkspace::optimise`] to reuse them.
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub fn optimise(problem: &PairProblem, cfg: &GaConfig, rng: &mut ChaCha8Rng) -> Solution {
    GaWorkspace::new().optimise(problem, cfg, rng)
}

/// Buffers of the genetic algorithm, kept between calls so that steady-state optimisation allocates
/// nothing: populations, scores, the roulette wheel and the memo of evaluated chromosomes.
#[derive(Debug, Clone, Default)]
#[doc(hidden)] // Public for benches/tests only, not part of the API.
pub struct GaWorkspace {
    population: Vec<Chromosome>,
    next: Vec<Chromosome>,
    scores: Vec<f32>,
    cumulative: Vec<f64>,
    order: Vec<u32>,
    memo: Memo,
    /// Chromosomes to evaluate together, their transforms and their dissimilarities.
    batch: Vec<Chromosome>,
    transforms: Vec<Transform>,
    values: Vec<f32>,
}

impl GaWorkspace {
    /// Empty buffers; they grow on the first call.
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs the genetic algorithm (module documentation) on `problem`, drawing from `rng`.
    ///
    /// The same `cfg` and `rng` state give the same result. `cfg` should have passed
    /// [`GaConfig::validate`]; out-of-range values are clamped (population at least 2, elitism below
    /// the population), and probabilities outside 0..=1 act as 0 or 1.
    pub fn optimise(
        &mut self,
        problem: &PairProblem,
        cfg: &GaConfig,
        rng: &mut ChaCha8Rng,
    ) -> Solution {
        let pop = cfg.population.max(2) as usize;
        let elite = (cfg.elitism as usize).min(pop - 1);
        let cal = &cfg.calibration;
        let offset = cfg.fitness_offset;
        self.memo.begin(cfg.max_evaluations() as usize);
        let mut evaluations = 0u32;

        self.population.clear();
        if cfg.initial_population == InitialPopulation::RandomWithIdentity {
            self.population.push(cal.nearest(&Transform::IDENTITY));
        }
        while self.population.len() < pop {
            self.population
                .push(Chromosome::from_bits(rng.random_range(0..CHROMOSOME_COUNT)));
        }

        let mut best = (f32::INFINITY, Chromosome::default());
        self.score_population(problem, cal, &mut evaluations, &mut best);

        let mut stalled = 0u32;
        for _ in 0..cfg.generations {
            if cfg.stall_generations > 0 && stalled >= cfg.stall_generations {
                break;
            }
            let before = best.0;
            // Roulette wheel over fitness 1 / (D + C).
            self.cumulative.clear();
            let mut total = 0.0f64;
            for &d in &self.scores {
                total += 1.0 / (d as f64 + offset);
                self.cumulative.push(total);
            }

            // Elites: the `elite` best of this generation, ties to the earlier one.
            self.next.clear();
            if elite > 0 {
                self.order.clear();
                self.order.extend(0..pop as u32);
                let scores = &self.scores;
                let by_score = |a: &u32, b: &u32| {
                    scores[*a as usize]
                        .total_cmp(&scores[*b as usize])
                        .then(a.cmp(b))
                };
                // A total order (ties by index): selecting then sorting the first `elite` gives
                // exactly the first `elite` of a full sort.
                self.order.select_nth_unstable_by(elite - 1, by_score);
                self.order[..elite].sort_unstable_by(by_score);
                self.next.extend(
                    self.order[..elite]
                        .iter()
                        .map(|&i| self.population[i as usize]),
                );
            }

            while self.next.len() < pop {
                let a = self.population[roulette(&self.cumulative, rng)];
                let b = self.population[roulette(&self.cumulative, rng)];
                let (a, b) = if rng.random::<f64>() < cfg.crossover_probability {
                    crossover(a, b, random_cut(rng))
                } else {
                    (a, b)
                };
                self.next.push(mutate(a, cfg.mutation_probability, rng));
                if self.next.len() < pop {
                    self.next.push(mutate(b, cfg.mutation_probability, rng));
                }
            }
            std::mem::swap(&mut self.population, &mut self.next);
            self.score_population(problem, cal, &mut evaluations, &mut best);
            stalled = if best.0 < before { 0 } else { stalled + 1 };
        }

        if cfg.refinement == Refinement::HillClimb {
            best = self.hill_climb(problem, cal, best, &mut evaluations);
        }

        Solution {
            chromosome: best.1,
            transform: best.1.decode(cal),
            dissimilarity: best.0,
            evaluations,
        }
    }

    /// Steepest descent from `start` over the neighbours one code away; ties keep the current
    /// chromosome, and among equally good neighbours the first in the order dx-, dx+, dy-, dy+, kx-,
    /// kx+, ky-, ky+ wins.
    fn hill_climb(
        &mut self,
        problem: &PairProblem,
        cal: &Calibration,
        start: (f32, Chromosome),
        evaluations: &mut u32,
    ) -> (f32, Chromosome) {
        let mut best = start;
        for _ in 0..MAX_HILL_CLIMB_STEPS {
            let c = best.1;
            let codes = [c.dx_code(), c.dy_code(), c.kx_code(), c.ky_code()];
            let maxima = [
                SHIFT_CODE_MAX,
                SHIFT_CODE_MAX,
                SCALE_CODE_MAX,
                SCALE_CODE_MAX,
            ];
            // The neighbours in order; those not in the memo are evaluated together first.
            let mut neighbours = [Chromosome::default(); 8];
            let mut count = 0;
            for field in 0..4 {
                for up in [false, true] {
                    let code = codes[field];
                    if (!up && code == 0) || (up && code == maxima[field]) {
                        continue;
                    }
                    let mut n = codes;
                    n[field] = if up { code + 1 } else { code - 1 };
                    neighbours[count] = Chromosome::encode(n[0], n[1], n[2], n[3]);
                    count += 1;
                }
            }
            self.batch.clear();
            for &nc in &neighbours[..count] {
                if self.memo.get(nc).is_none() {
                    self.memo.insert(nc, f32::NAN);
                    self.batch.push(nc);
                }
            }
            self.evaluate_batch(problem, cal, evaluations);
            let mut step = best;
            for &nc in &neighbours[..count] {
                let d = self.memo.get(nc).unwrap_or(f32::NAN);
                if d < step.0 {
                    step = (d, nc);
                }
            }
            if step.1 == best.1 {
                break;
            }
            best = step;
        }
        best
    }

    /// Scores the current population through the memo and updates the best seen.
    ///
    /// The chromosomes not in the memo are evaluated first, together
    /// ([`PairProblem::evaluate_many`], bit-identical to one at a time), each once; then the
    /// population is scored in order, so the result is the same as scoring one by one.
    fn score_population(
        &mut self,
        problem: &PairProblem,
        cal: &Calibration,
        evaluations: &mut u32,
        best: &mut (f32, Chromosome),
    ) {
        self.batch.clear();
        for i in 0..self.population.len() {
            let c = self.population[i];
            if self.memo.get(c).is_none() {
                // A placeholder, so that a repeat in this generation is queued once.
                self.memo.insert(c, f32::NAN);
                self.batch.push(c);
            }
        }
        self.evaluate_batch(problem, cal, evaluations);
        self.scores.clear();
        for i in 0..self.population.len() {
            let c = self.population[i];
            let d = self.memo.get(c).unwrap_or(f32::NAN);
            if d < best.0 || (d == best.0 && c < best.1) {
                *best = (d, c);
            }
            self.scores.push(d);
        }
    }

    /// Evaluates the chromosomes of `batch` (distinct, not in the memo), stores them in the memo
    /// and counts them.
    fn evaluate_batch(&mut self, problem: &PairProblem, cal: &Calibration, evaluations: &mut u32) {
        self.transforms.clear();
        self.transforms
            .extend(self.batch.iter().map(|c| c.decode(cal)));
        self.values.clear();
        self.values.resize(self.batch.len(), 0.0);
        problem.evaluate_many(&self.transforms, &mut self.values);
        for (&c, &d) in self.batch.iter().zip(&self.values) {
            self.memo.insert(c, d);
        }
        *evaluations += self.batch.len() as u32;
    }
}

/// One slot of the memo: valid when `stamp` equals the memo's current stamp.
#[derive(Debug, Clone, Copy, Default)]
struct Slot {
    stamp: u32,
    key: u32,
    value: f32,
}

/// Open-addressing hash map from chromosome to dissimilarity, cleared in O(1) per call by bumping a
/// stamp. Sized to at least twice the most entries a call can insert, so it never fills.
#[derive(Debug, Clone, Default)]
struct Memo {
    slots: Vec<Slot>,
    stamp: u32,
    shift: u32,
}

impl Memo {
    /// Starts a new call that will insert at most `max_entries` keys.
    fn begin(&mut self, max_entries: usize) {
        let want = (max_entries.max(1) * 2).next_power_of_two().max(64);
        if self.slots.len() < want {
            self.slots = vec![Slot::default(); want];
            self.stamp = 0;
        }
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.slots.fill(Slot::default());
            self.stamp = 1;
        }
        self.shift = 32 - self.slots.len().trailing_zeros();
    }

    #[inline]
    fn home(&self, key: u32) -> usize {
        (key.wrapping_mul(0x9E37_79B1) >> self.shift) as usize
    }

    #[inline]
    fn get(&self, c: Chromosome) -> Option<f32> {
        let mask = self.slots.len() - 1;
        let mut i = self.home(c.bits());
        loop {
            let s = self.slots[i];
            if s.stamp != self.stamp {
                return None;
            }
            if s.key == c.bits() {
                return Some(s.value);
            }
            i = (i + 1) & mask;
        }
    }

    #[inline]
    fn insert(&mut self, c: Chromosome, value: f32) {
        let mask = self.slots.len() - 1;
        let mut i = self.home(c.bits());
        while self.slots[i].stamp == self.stamp && self.slots[i].key != c.bits() {
            i = (i + 1) & mask;
        }
        self.slots[i] = Slot {
            stamp: self.stamp,
            key: c.bits(),
            value,
        };
    }
}

#[cfg(test)]
mod tests;
