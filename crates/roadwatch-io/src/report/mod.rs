//! The run report: counts over time per line and direction (PNG and SVG charts), all track paths
//! over the background (PNG), count tables per line, lane and direction, and one self-contained
//! `report.html` (PNG as base64 data URIs, SVG inline). With the run's traffic measures
//! ([`MeasuresData`]): a speed histogram, V85 and mean speed over time, class shares, a headway
//! distribution, an occupancy heatmap (PNG and SVG each) and the origin-destination matrix; a
//! chart the run cannot have (no calibration, no zones) is replaced by a sentence saying why.

mod chart;
mod html;
mod measures;
mod measures_charts;
mod measures_html;

pub use measures::{
    CalibrationKind, HEADWAY_BIN_STEPS_S, MAX_HEADWAY_BINS, MeasuresData, OccupancyGrid, OdMatrix,
    SPEED_BIN_KMH, SpeedSeries, UNCLASSIFIED, headway_bin_s, histogram,
};
pub use measures_charts::{MEASURE_CHART_HEIGHT_PX, MEASURE_CHART_WIDTH_PX, MeasureChart};

use roadwatch::count::CountingLine;
use roadwatch::frame::RgbFrame;
use roadwatch::records::Crossing;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Length of one counting interval in seconds (roadwatch choice: traffic counts are usually given
/// per minute or per quarter hour; one minute suits short clips).
pub const DEFAULT_REPORT_INTERVAL_S: f64 = 60.0;
/// Width of the counts-over-time chart in pixels (roadwatch choice: readable in a browser column).
pub const COUNTS_CHART_WIDTH_PX: u32 = 900;
/// Height of the counts-over-time chart in pixels.
pub const COUNTS_CHART_HEIGHT_PX: u32 = 450;
/// Below this duration the time axis is in seconds, above in minutes (roadwatch choice).
pub const MINUTES_AXIS_FROM_S: f64 = 180.0;

/// Everything a report is made from; fill it at the end of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct ReportData {
    /// Title of the report (e.g. the input's name).
    pub title: String,
    /// Background image the trajectories are drawn over (the final background model), if any.
    pub background: Option<RgbFrame>,
    /// Frame width in pixels (coordinates of lines and paths).
    pub width: u32,
    /// Frame height in pixels.
    pub height: u32,
    /// The counting lines, in the order the tables list them.
    pub lines: Vec<CountingLine>,
    /// Every counted crossing of the run.
    pub crossings: Vec<Crossing>,
    /// Centroid path of every track, `(track id, [(x, y), ...])` in frame pixels.
    pub track_paths: Vec<(u64, Vec<(f32, f32)>)>,
    /// Duration of the processed video in seconds.
    pub duration_s: f64,
    /// Length of one counting interval in seconds; see [`DEFAULT_REPORT_INTERVAL_S`].
    pub interval_s: f64,
    /// The run's traffic measures; `None` for a store without the measures tables.
    pub measures: Option<MeasuresData>,
}

impl ReportData {
    /// An empty report for `width x height` frames, with the default interval.
    pub fn new(title: impl Into<String>, width: u32, height: u32) -> Self {
        Self {
            title: title.into(),
            background: None,
            width,
            height,
            lines: Vec::new(),
            crossings: Vec::new(),
            track_paths: Vec::new(),
            duration_s: 0.0,
            interval_s: DEFAULT_REPORT_INTERVAL_S,
            measures: None,
        }
    }
}

/// The files [`write_report`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportFiles {
    /// The self-contained HTML report.
    pub html: PathBuf,
    /// Counts over time, PNG.
    pub counts_png: PathBuf,
    /// Counts over time, SVG.
    pub counts_svg: PathBuf,
    /// Track paths over the background, PNG.
    pub trajectories_png: PathBuf,
    /// The measure charts drawn, PNG and SVG of each ([`MeasureChart::file_stem`]), in page order.
    pub measure_charts: Vec<PathBuf>,
}

/// A report could not be made. File errors name the file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ReportError {
    /// A file or folder could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A PNG could not be encoded.
    #[error("{path}: PNG encoding failed: {source}")]
    Png {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: image::ImageError,
    },
    /// Drawing a chart failed.
    #[error("{path}: drawing failed: {message}")]
    Plot {
        /// The file being drawn.
        path: PathBuf,
        /// The plotting library's message.
        message: String,
    },
    /// The data cannot make a report.
    #[error("invalid report data: {0}")]
    Invalid(String),
}

/// Colour of the `index`-th series (charts, trajectories and table swatches): series are the
/// configured lines' two directions in order, then lines or directions found only in crossings.
pub fn series_colour(index: usize) -> [u8; 3] {
    let c = chart::series_colour(index);
    [c.0, c.1, c.2]
}

/// Colour of the paths of tracks that crossed no line, on `trajectories.png`.
pub const UNCOUNTED_COLOUR: [u8; 3] = [235, 235, 235];

/// One counted series: a line and one of its directions.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Series {
    pub line: String,
    pub direction: String,
    /// Vehicles per interval.
    pub per_interval: Vec<u64>,
}

impl Series {
    pub(crate) fn label(&self) -> String {
        format!("{} {}", self.line, self.direction)
    }

    pub(crate) fn total(&self) -> u64 {
        self.per_interval.iter().sum()
    }
}

/// Counts derived from the crossings.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Tally {
    /// Number of intervals.
    pub intervals: usize,
    /// One series per line and direction: the configured lines' two directions in order, then any
    /// line or direction found only in the crossings, in order of appearance.
    pub series: Vec<Series>,
    /// Per line (same order as the series' lines): lane count and `counts[lane][direction index]`
    /// with the direction index into `directions`.
    pub lanes: Vec<LaneTable>,
}

/// Counts of one line per lane and direction.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LaneTable {
    pub line: String,
    pub directions: Vec<String>,
    /// `counts[lane][direction]`.
    pub counts: Vec<Vec<u64>>,
}

impl Tally {
    pub(crate) fn new(data: &ReportData) -> Self {
        let last_pts = data
            .crossings
            .iter()
            .map(|c| c.pts_seconds)
            .fold(0.0f64, f64::max);
        let span = data.duration_s.max(last_pts).max(0.0);
        let intervals = ((span / data.interval_s).ceil() as usize).max(1);
        let mut series: Vec<Series> = Vec::new();
        let mut lanes: Vec<LaneTable> = Vec::new();
        for line in &data.lines {
            for d in &line.directions {
                series.push(Series {
                    line: line.name.clone(),
                    direction: d.clone(),
                    per_interval: vec![0; intervals],
                });
            }
            lanes.push(LaneTable {
                line: line.name.clone(),
                directions: line.directions.to_vec(),
                counts: vec![vec![0; 2]; line.lanes.len() + 1],
            });
        }
        for c in &data.crossings {
            let bin = ((c.pts_seconds.max(0.0) / data.interval_s) as usize).min(intervals - 1);
            let s = match series
                .iter()
                .position(|s| s.line == c.line && s.direction == c.direction)
            {
                Some(s) => s,
                None => {
                    series.push(Series {
                        line: c.line.clone(),
                        direction: c.direction.clone(),
                        per_interval: vec![0; intervals],
                    });
                    series.len() - 1
                }
            };
            series[s].per_interval[bin] += 1;
            let t = match lanes.iter().position(|t| t.line == c.line) {
                Some(t) => t,
                None => {
                    lanes.push(LaneTable {
                        line: c.line.clone(),
                        directions: Vec::new(),
                        counts: Vec::new(),
                    });
                    lanes.len() - 1
                }
            };
            let table = &mut lanes[t];
            let d = match table.directions.iter().position(|d| *d == c.direction) {
                Some(d) => d,
                None => {
                    table.directions.push(c.direction.clone());
                    for row in &mut table.counts {
                        row.push(0);
                    }
                    table.directions.len() - 1
                }
            };
            let lane = c.lane as usize;
            while table.counts.len() <= lane {
                table.counts.push(vec![0; table.directions.len()]);
            }
            table.counts[lane][d] += 1;
        }
        Self {
            intervals,
            series,
            lanes,
        }
    }
}

/// Checks the data before anything is written.
fn validate(data: &ReportData) -> Result<(), ReportError> {
    if !(data.interval_s.is_finite() && data.interval_s > 0.0) {
        return Err(ReportError::Invalid(format!(
            "interval_s must be > 0, got {}",
            data.interval_s
        )));
    }
    if !(data.duration_s.is_finite() && data.duration_s >= 0.0) {
        return Err(ReportError::Invalid(format!(
            "duration_s must be >= 0, got {}",
            data.duration_s
        )));
    }
    roadwatch::frame::check_size(data.width, data.height)
        .map_err(|e| ReportError::Invalid(e.to_string()))?;
    if let Some(bg) = &data.background {
        if bg.size() != (data.width, data.height) {
            return Err(ReportError::Invalid(format!(
                "background is {:?}, frames are {:?}",
                bg.size(),
                (data.width, data.height)
            )));
        }
    }
    let bins = data.duration_s.max(0.0) / data.interval_s;
    if bins > 1.0e6 {
        return Err(ReportError::Invalid(format!(
            "{bins:.0} intervals of {} s are too many",
            data.interval_s
        )));
    }
    Ok(())
}

/// Writes `counts_over_time.png`, `counts_over_time.svg`, `trajectories.png`, the measure
/// charts the data allows (`speed_histogram`, `speed_over_time`, `class_shares`, `headways`,
/// `occupancy`, each `.png` and `.svg`) and `report.html` into `out_dir` (created if needed).
pub fn write_report(data: &ReportData, out_dir: &Path) -> Result<ReportFiles, ReportError> {
    validate(data)?;
    std::fs::create_dir_all(out_dir).map_err(|source| ReportError::Io {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let mut files = ReportFiles {
        html: out_dir.join("report.html"),
        counts_png: out_dir.join("counts_over_time.png"),
        counts_svg: out_dir.join("counts_over_time.svg"),
        trajectories_png: out_dir.join("trajectories.png"),
        measure_charts: Vec::new(),
    };
    let tally = Tally::new(data);

    let counts_png = chart::counts_png(data, &tally, &files.counts_png)?;
    write_file(&files.counts_png, &counts_png)?;
    let counts_svg = chart::counts_svg(data, &tally, &files.counts_svg)?;
    write_file(&files.counts_svg, counts_svg.as_bytes())?;
    let trajectories = chart::trajectories_png(data, &tally, &files.trajectories_png)?;
    write_file(&files.trajectories_png, &trajectories)?;

    let mut drawn = Vec::new();
    if let Some(m) = &data.measures {
        for chart in MeasureChart::ALL {
            if measures_charts::unavailable(chart, m).is_some() {
                continue;
            }
            let png = out_dir.join(format!("{}.png", chart.file_stem()));
            let svg = out_dir.join(format!("{}.svg", chart.file_stem()));
            let d = measures_charts::draw(chart, m, &png)?;
            write_file(&png, &d.png)?;
            write_file(&svg, d.svg.as_bytes())?;
            files.measure_charts.extend([png, svg]);
            drawn.push((chart, d));
        }
    }
    let measures = measures_html::section(data.measures.as_ref(), &drawn);
    let page = html::page(
        data,
        &tally,
        &counts_svg,
        &trajectories,
        &counts_png,
        &measures,
    );
    write_file(&files.html, page.as_bytes())?;
    Ok(files)
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    std::fs::write(path, bytes).map_err(|source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn crossing(line: &str, lane: u32, direction: &str, pts: f64) -> Crossing {
        Crossing {
            track_id: 1,
            line: line.into(),
            lane,
            direction: direction.into(),
            frame: 0,
            pts_seconds: pts,
        }
    }

    #[test]
    fn tally_bins_crossings_per_interval_and_lane() {
        let mut d = ReportData::new("t", 10, 10);
        d.lines = vec![CountingLine {
            name: "A".into(),
            start: [0.0, 5.0],
            end: [10.0, 5.0],
            lanes: vec![0.5],
            directions: ["down".into(), "up".into()],
        }];
        d.duration_s = 25.0;
        d.interval_s = 10.0;
        d.crossings = vec![
            crossing("A", 0, "down", 1.0),
            crossing("A", 1, "down", 12.0),
            crossing("A", 1, "up", 24.9),
            crossing("A", 1, "up", 99.0),
            crossing("B", 0, "east", 3.0),
        ];
        let t = Tally::new(&d);
        // The crossing at 99 s stretches the span to 10 intervals.
        assert_eq!(t.intervals, 10);
        assert_eq!(t.series.len(), 3);
        assert_eq!(t.series[0].per_interval[..3], [1, 1, 0]);
        assert_eq!(t.series[1].per_interval[2], 1);
        assert_eq!(t.series[1].per_interval[9], 1);
        assert_eq!(t.series[2].label(), "B east");
        assert_eq!(t.lanes[0].counts, vec![vec![1, 0], vec![1, 2]]);
        assert_eq!(t.lanes[1].counts, vec![vec![1]]);
    }

    #[test]
    fn bad_intervals_are_rejected() {
        let mut d = ReportData::new("t", 10, 10);
        d.interval_s = 0.0;
        assert!(matches!(validate(&d), Err(ReportError::Invalid(_))));
        d.interval_s = 1.0;
        d.duration_s = f64::NAN;
        assert!(validate(&d).is_err());
        d.duration_s = 1.0;
        assert!(validate(&d).is_ok());
    }
}
