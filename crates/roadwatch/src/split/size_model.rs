//! The expected size of one vehicle at a place in the image, learned online from tracks seen
//! alone there: per cell of the image, the boxes of the last few distinct tracks that passed, and
//! which way they moved.

use super::Axis;
use std::collections::BTreeMap;

/// Width of a cell of the size model, processed pixels (roadwatch choice: about one lane at the
/// near end of a 320x240 traffic view, so lanes of different sizes keep apart).
pub const CELL_WIDTH_PX: u32 = 32;
/// Height of a cell of the size model, processed pixels (roadwatch choice: vehicle sizes change
/// little over 16 rows of a 240-row view).
pub const CELL_HEIGHT_PX: u32 = 16;
/// Tracks remembered per cell (roadwatch choice: a median over 15 vehicles shrugs off a few
/// merged pairs or lorries among them).
pub const SAMPLES_PER_CELL: usize = 15;
/// Least tracks seen around a place before its size is trusted (roadwatch choice).
pub const MIN_SAMPLES: usize = 5;
/// Quantile of the samples' sizes that is a long vehicle there (roadwatch choice: the upper
/// quartile, so that one lorry among the samples does not stop every cut; measured on the
/// synthetic distance and platoon scenes, 2026-12-21: the largest sample stopped every cut of
/// the platoons (23.0% / 27.1% off, as with no split), the upper quartile none (15.6% / 21.2%),
/// while either keeps a far car 1.8 times the median long whole in the distance scenes).
pub const LONG_QUANTILE: f32 = 0.75;

/// One track's box where it passed a cell.
#[derive(Debug, Clone, Copy)]
struct Sample {
    track: u64,
    width: u32,
    height: u32,
    /// Whether the track moved more down/up the image than across it.
    vertical: bool,
}

/// The last [`SAMPLES_PER_CELL`] distinct tracks of one cell, oldest first.
#[derive(Debug, Clone, Default)]
struct Cell {
    samples: Vec<Sample>,
}

/// What the model expects of one vehicle at a place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Expected {
    /// Median box width, pixels.
    pub width: f32,
    /// Median box height, pixels.
    pub height: f32,
    /// The axis vehicles travel along there (most tracks' larger motion).
    pub travel: Axis,
    /// Box width of a long vehicle there: the [`LONG_QUANTILE`] of the samples, pixels.
    pub long_width: f32,
    /// Box height of a long vehicle there: the [`LONG_QUANTILE`] of the samples, pixels.
    pub long_height: f32,
}

impl Expected {
    /// The expected extent along `axis`, pixels.
    pub fn along(&self, axis: Axis) -> f32 {
        match axis {
            Axis::Rows => self.height,
            Axis::Columns => self.width,
        }
    }

    /// The extent along `axis` of a long vehicle there ([`LONG_QUANTILE`]), pixels.
    pub fn long(&self, axis: Axis) -> f32 {
        match axis {
            Axis::Rows => self.long_height,
            Axis::Columns => self.long_width,
        }
    }
}

/// The learned vehicle sizes, by cell.
#[derive(Debug, Clone, Default)]
pub struct SizeModel {
    cells: BTreeMap<(u32, u32), Cell>,
    /// Scratch for medians.
    scratch: Vec<u32>,
    /// Scratch: the samples of one [`SizeModel::expected`].
    samples: Vec<Sample>,
}

impl SizeModel {
    /// An empty model: it expects nothing until tracks have been seen.
    pub fn new() -> Self {
        Self::default()
    }

    fn key(x: f32, y: f32) -> (u32, u32) {
        (
            (x.max(0.0) as u32) / CELL_WIDTH_PX,
            (y.max(0.0) as u32) / CELL_HEIGHT_PX,
        )
    }

    /// Track `track`, alone, had a box `width` x `height` centred at `(x, y)` and moved by
    /// `velocity` per frame: the cell's sample of that track is replaced, or added (the oldest
    /// track forgotten when the cell is full).
    pub fn observe(
        &mut self,
        track: u64,
        (x, y): (f32, f32),
        width: u32,
        height: u32,
        velocity: (f32, f32),
    ) {
        let cell = self.cells.entry(Self::key(x, y)).or_default();
        let s = Sample {
            track,
            width,
            height,
            vertical: Axis::of_motion(velocity) == Axis::Rows,
        };
        if let Some(old) = cell.samples.iter_mut().rev().find(|o| o.track == track) {
            *old = s;
            return;
        }
        if cell.samples.len() == SAMPLES_PER_CELL {
            cell.samples.remove(0);
        }
        cell.samples.push(s);
    }

    /// What one vehicle looks like at `(x, y)`: the medians over the cell's samples, or over the
    /// cell and its eight neighbours if the cell alone has fewer than [`MIN_SAMPLES`], or over
    /// every cell of those three rows of cells (vehicles of any lane at the same distance: under
    /// perspective the size follows the row) if those have fewer too; `None` if even they have
    /// fewer. Measured 2026-12-21 (the row fallback added): platoons down 15.6% -> 13.1% off, up
    /// 21.2% unchanged, every other generalisation condition, the scorecard and the encodings'
    /// counts unchanged.
    pub fn expected(&mut self, (x, y): (f32, f32)) -> Option<Expected> {
        let (cx, cy) = Self::key(x, y);
        let own = self.cells.get(&(cx, cy)).map_or(0, |c| c.samples.len());
        let mut samples = std::mem::take(&mut self.samples);
        samples.clear();
        if own >= MIN_SAMPLES {
            samples.extend(&self.cells[&(cx, cy)].samples);
        } else {
            for ky in cy.saturating_sub(1)..=cy + 1 {
                for kx in cx.saturating_sub(1)..=cx + 1 {
                    if let Some(c) = self.cells.get(&(kx, ky)) {
                        samples.extend(&c.samples);
                    }
                }
            }
        }
        if samples.len() < MIN_SAMPLES {
            // Too few around: vehicles at the same distance, the same rows of any lane.
            samples.clear();
            let rows = cy.saturating_sub(1)..=cy + 1;
            for c in self
                .cells
                .iter()
                .filter(|((_, ky), _)| rows.contains(ky))
                .map(|(_, c)| c)
            {
                samples.extend(&c.samples);
            }
        }
        let e = (samples.len() >= MIN_SAMPLES).then(|| self.summary(&samples));
        self.samples = samples;
        e
    }

    /// The medians and the upper quantiles of `samples`.
    fn summary(&mut self, samples: &[Sample]) -> Expected {
        let vertical = samples.iter().filter(|s| s.vertical).count() * 2 >= samples.len();
        let width = median(&mut self.scratch, samples.iter().map(|s| s.width));
        let height = median(&mut self.scratch, samples.iter().map(|s| s.height));
        Expected {
            width,
            height,
            travel: if vertical { Axis::Rows } else { Axis::Columns },
            long_width: quantile(
                &mut self.scratch,
                samples.iter().map(|s| s.width),
                LONG_QUANTILE,
            ),
            long_height: quantile(
                &mut self.scratch,
                samples.iter().map(|s| s.height),
                LONG_QUANTILE,
            ),
        }
    }
}

/// The value at quantile `q` of `values` (the lower of the two around it).
fn quantile(scratch: &mut Vec<u32>, values: impl Iterator<Item = u32>, q: f32) -> f32 {
    scratch.clear();
    scratch.extend(values);
    scratch.sort_unstable();
    let n = scratch.len();
    if n == 0 {
        return 0.0;
    }
    scratch[((q.clamp(0.0, 1.0) * (n - 1) as f32).floor() as usize).min(n - 1)] as f32
}

/// The median of `values` (the mean of the middle two for an even count).
fn median(scratch: &mut Vec<u32>, values: impl Iterator<Item = u32>) -> f32 {
    scratch.clear();
    scratch.extend(values);
    scratch.sort_unstable();
    let n = scratch.len();
    if n == 0 {
        return 0.0;
    }
    if n % 2 == 1 {
        scratch[n / 2] as f32
    } else {
        (scratch[n / 2 - 1] + scratch[n / 2]) as f32 / 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn learns_medians_per_place_one_sample_per_track() {
        let mut m = SizeModel::new();
        assert_eq!(m.expected((10.0, 10.0)), None);
        for t in 1..=4 {
            m.observe(t, (10.0, 10.0), 20, 30, (0.0, 2.0));
        }
        // The same track again only replaces its sample: still 4 of the 5 needed.
        m.observe(4, (12.0, 11.0), 20, 30, (0.0, 2.0));
        assert_eq!(m.expected((10.0, 10.0)), None);
        m.observe(5, (10.0, 10.0), 22, 90, (0.0, 2.0)); // one lorry
        let e = m.expected((10.0, 10.0)).unwrap();
        assert_eq!((e.width, e.height, e.travel), (20.0, 30.0, Axis::Rows));
        // Upper quartile of 30, 30, 30, 30, 90 and of 20, 20, 20, 20, 22.
        assert_eq!((e.long(Axis::Rows), e.long(Axis::Columns)), (30.0, 20.0));
        // A neighbouring cell borrows from its neighbours; a far one knows nothing.
        assert!(m.expected((40.0, 20.0)).is_some());
        assert_eq!(m.expected((200.0, 200.0)), None);
    }

    #[test]
    fn a_lane_no_vehicle_has_passed_alone_borrows_from_the_same_rows() {
        let mut m = SizeModel::new();
        // Five cars seen in a lane at the left, rows 64..80 (cell row 4).
        for t in 1..=5 {
            m.observe(t, (20.0, 70.0), 16, 24, (0.0, 2.0));
        }
        // Far across the image on the same rows (cell column 9): those cars' size.
        let e = m.expected((300.0, 72.0)).unwrap();
        assert_eq!((e.width, e.height), (16.0, 24.0));
        // One row of cells up or down still; two rows away, at another distance, nothing.
        assert!(m.expected((300.0, 50.0)).is_some());
        assert_eq!(m.expected((300.0, 100.0)), None);
    }

    #[test]
    fn the_travel_axis_follows_the_tracks() {
        let mut m = SizeModel::new();
        for t in 1..=5 {
            m.observe(t, (100.0, 50.0), 40, 12, (3.0, 0.5));
        }
        assert_eq!(m.expected((100.0, 50.0)).unwrap().travel, Axis::Columns);
    }
}
