//! The traffic-measure charts, drawn with plotters (each as PNG and SVG from one drawing
//! function): the speed histogram, V85 and mean speed over time, class shares, the headway
//! distribution and the occupancy heatmap. What each is drawn from is in `measures.rs`.

use super::chart::{draw_legend, encode_png, ensure_font, fmt_num, plot_err, s, series_colour};
use super::measures::{CalibrationKind, MeasuresData, SPEED_BIN_KMH, headway_bin_s, histogram};
use super::{MINUTES_AXIS_FROM_S, ReportError};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use roadwatch::measures::percentile;
use std::path::Path;

/// Width of a measures chart, pixels (the counts chart's width).
pub const MEASURE_CHART_WIDTH_PX: u32 = super::COUNTS_CHART_WIDTH_PX;
/// Height of a measures chart, pixels (roadwatch choice).
pub const MEASURE_CHART_HEIGHT_PX: u32 = 400;
/// Fill of histogram and class bars.
const BAR_COLOUR: RGBColor = RGBColor(0, 114, 178);
/// Mean and V85 markers on the speed histogram.
const MEAN_COLOUR: RGBColor = RGBColor(0, 158, 115);
const V85_COLOUR: RGBColor = RGBColor(213, 94, 0);
/// The occupancy heatmap runs from white (0%) to this colour (the top of its scale).
const HEAT_COLOUR: RGBColor = RGBColor(8, 48, 107);
/// Cells without a figure.
const NO_DATA_COLOUR: RGBColor = RGBColor(215, 215, 215);
/// Smallest top of the occupancy scale, percent (roadwatch choice: light traffic keeps pale
/// cells instead of one dark cell at a fraction of a percent).
const MIN_OCCUPANCY_SCALE_PCT: f64 = 10.0;
/// Most intervals the occupancy cells are labelled with their figure for.
const MAX_LABELLED_CELLS: usize = 24;

/// One of the measure charts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasureChart {
    /// Histogram of the speed at each crossing, km/h.
    SpeedHistogram,
    /// V85 and mean speed per interval, per line and direction.
    SpeedOverTime,
    /// Vehicles per length class.
    ClassShares,
    /// Histogram of time headways, seconds.
    Headways,
    /// Occupancy per lane and interval.
    Occupancy,
}

impl MeasureChart {
    /// Every chart, in the page's order.
    pub const ALL: [MeasureChart; 5] = [
        Self::SpeedHistogram,
        Self::SpeedOverTime,
        Self::ClassShares,
        Self::Headways,
        Self::Occupancy,
    ];

    /// File stem of the chart's PNG and SVG.
    pub fn file_stem(self) -> &'static str {
        match self {
            Self::SpeedHistogram => "speed_histogram",
            Self::SpeedOverTime => "speed_over_time",
            Self::ClassShares => "class_shares",
            Self::Headways => "headways",
            Self::Occupancy => "occupancy",
        }
    }
}

/// Why `chart` cannot be drawn for `m`, as a sentence for the page; `None` when it can.
pub(crate) fn unavailable(chart: MeasureChart, m: &MeasuresData) -> Option<String> {
    let no_cal = "The run has no <code>[calibration]</code>, so speeds and lengths were not \
                  measured (roadwatch never guesses them from pixels).";
    let lines_cal = "The run's calibration is two counting lines a known distance apart: it \
                     gives speeds but no lengths, so no length classes or occupancy.";
    match chart {
        MeasureChart::SpeedHistogram | MeasureChart::SpeedOverTime => {
            if m.calibration == CalibrationKind::None {
                Some(no_cal.into())
            } else if m.crossing_speeds().is_empty() {
                Some("No vehicle at a line had a measured speed.".into())
            } else if chart == MeasureChart::SpeedOverTime && m.speed_series().is_empty() {
                Some("No interval has a speed.".into())
            } else {
                None
            }
        }
        MeasureChart::ClassShares | MeasureChart::Occupancy => match m.calibration {
            CalibrationKind::None => Some(no_cal.into()),
            CalibrationKind::Lines => Some(lines_cal.into()),
            CalibrationKind::Points if !m.has_lengths() => {
                Some("No vehicle had a measured length.".into())
            }
            CalibrationKind::Points
                if chart == MeasureChart::Occupancy && m.occupancy_grid().rows.is_empty() =>
            {
                Some("No lane counted a vehicle.".into())
            }
            CalibrationKind::Points => None,
        },
        MeasureChart::Headways => m
            .headways()
            .is_empty()
            .then(|| "No lane saw two vehicles, so there is no headway.".into()),
    }
}

/// A drawn chart.
pub(crate) struct Drawn {
    pub svg: String,
    pub png: Vec<u8>,
}

/// Draws `chart` as PNG and SVG (`path` names the file in errors).
pub(crate) fn draw(
    chart: MeasureChart,
    m: &MeasuresData,
    path: &Path,
) -> Result<Drawn, ReportError> {
    ensure_font();
    let (w, h) = (MEASURE_CHART_WIDTH_PX, MEASURE_CHART_HEIGHT_PX);
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw_on(&root, chart, m).map_err(plot_err(path))?;
    }
    let png = encode_png(path, &buf, w, h)?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        draw_on(&root, chart, m).map_err(plot_err(path))?;
    }
    Ok(Drawn { svg, png })
}

fn draw_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: MeasureChart,
    m: &MeasuresData,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(s)?;
    match chart {
        MeasureChart::SpeedHistogram => speed_histogram(root, m)?,
        MeasureChart::SpeedOverTime => speed_over_time(root, m)?,
        MeasureChart::ClassShares => class_shares(root, m)?,
        MeasureChart::Headways => headways(root, m)?,
        MeasureChart::Occupancy => occupancy(root, m)?,
    }
    root.present().map_err(s)
}

/// Top of a count axis with headroom for a legend: `max + max/4`, at least `max + 1`.
fn count_top(max: u64) -> u32 {
    (max + (max / 4).max(1)).min(u32::MAX as u64) as u32
}

/// A histogram of `values` (bins of `width` from `start`) with vertical markers.
#[allow(clippy::too_many_arguments)]
fn draw_histogram<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    caption: String,
    x_desc: &str,
    y_desc: &str,
    start: f64,
    width: f64,
    counts: &[u64],
    markers: &[(String, f64, RGBColor)],
) -> Result<(), String> {
    let x_max = start + width * counts.len() as f64;
    let y_max = count_top(counts.iter().copied().max().unwrap_or(0));
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 18))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(54)
        .build_cartesian_2d(start..x_max, 0u32..y_max)
        .map_err(s)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels((counts.len() + 1).clamp(2, 16))
        .y_labels((y_max as usize + 1).min(11))
        .x_label_formatter(&|v| fmt_num(*v))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(RGBColor(236, 236, 236))
        .draw()
        .map_err(s)?;
    chart
        .draw_series(
            counts
                .iter()
                .enumerate()
                .filter(|(_, n)| **n > 0)
                .map(|(k, &n)| {
                    let x0 = start + k as f64 * width;
                    let mut bar = Rectangle::new(
                        [(x0, 0), (x0 + width, n.min(u32::MAX as u64) as u32)],
                        BAR_COLOUR.mix(0.8).filled(),
                    );
                    bar.set_margin(0, 0, 1, 1);
                    bar
                }),
        )
        .map_err(s)?;
    for (label, x, colour) in markers {
        let colour = *colour;
        chart
            .draw_series(DashedLineSeries::new(
                [(*x, 0), (*x, y_max)],
                6,
                4,
                colour.stroke_width(2),
            ))
            .map_err(s)?
            .label(label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
    }
    if !markers.is_empty() {
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

fn speed_histogram<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    m: &MeasuresData,
) -> Result<(), String> {
    let speeds = m.crossing_speeds();
    let Some((start, width, counts)) = histogram(&speeds, SPEED_BIN_KMH, 0.0) else {
        return Ok(());
    };
    let mean = speeds.iter().sum::<f64>() / speeds.len() as f64;
    let v85 = percentile(&speeds, 85.0).unwrap_or(mean);
    let caption = format!(
        "Speed at the line: {} crossings, {} km/h bins",
        speeds.len(),
        fmt_num(width)
    );
    draw_histogram(
        root,
        caption,
        "speed (km/h)",
        "vehicles",
        start,
        width,
        &counts,
        &[
            (format!("mean {mean:.1} km/h"), mean, MEAN_COLOUR),
            (format!("V85 {v85:.1} km/h"), v85, V85_COLOUR),
        ],
    )
}

fn headways<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    m: &MeasuresData,
) -> Result<(), String> {
    let h = m.headways();
    let max = h.iter().copied().fold(0.0f64, f64::max);
    let width = headway_bin_s(max);
    let Some((start, _, mut counts)) = histogram(&h, width, 0.0) else {
        return Ok(());
    };
    // Bins from 0 s.
    let pad = (start / width).round() as usize;
    counts.splice(0..0, std::iter::repeat_n(0, pad));
    let median = percentile(&h, 50.0).unwrap_or(0.0);
    let caption = format!(
        "Time headways: {} pairs of successive vehicles in a lane, {} s bins",
        h.len(),
        fmt_num(width)
    );
    draw_histogram(
        root,
        caption,
        "headway (s)",
        "headways",
        0.0,
        width,
        &counts,
        &[(format!("median {median:.2} s"), median, MEAN_COLOUR)],
    )
}

/// Time axis: whether it is in minutes and the seconds per unit, for a span of `span_s`.
fn time_axis(span_s: f64) -> (&'static str, f64) {
    if span_s >= MINUTES_AXIS_FROM_S {
        ("time (min)", 60.0)
    } else {
        ("time (s)", 1.0)
    }
}

fn speed_over_time<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    m: &MeasuresData,
) -> Result<(), String> {
    let series = m.speed_series();
    let all = series.iter().flat_map(|s| s.points.iter());
    let t_end = all
        .clone()
        .map(|p| p.0 + p.1)
        .fold(0.0f64, f64::max)
        .max(1.0);
    let lo = all
        .clone()
        .map(|p| p.2.min(p.3))
        .fold(f64::INFINITY, f64::min);
    let hi = all.map(|p| p.2.max(p.3)).fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        return Ok(());
    }
    let y0 = ((lo - 10.0) / 10.0).floor().max(0.0) * 10.0;
    let y1 = ((hi + 15.0) / 10.0).ceil() * 10.0;
    let (x_desc, unit) = time_axis(t_end);
    let iv = series
        .first()
        .and_then(|s| s.points.first())
        .map_or(0.0, |p| p.1);
    let caption = format!(
        "V85 and mean speed per {} s interval (plotted at the interval's middle)",
        fmt_num(iv)
    );
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 18))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(54)
        .build_cartesian_2d(0.0..t_end / unit, y0..y1)
        .map_err(s)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("speed (km/h)")
        .x_label_formatter(&|v| fmt_num(*v))
        .y_label_formatter(&|v| fmt_num(*v))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(RGBColor(236, 236, 236))
        .draw()
        .map_err(s)?;
    for (i, sr) in series.iter().enumerate() {
        let colour = series_colour(i);
        let mid = |p: &(f64, f64, f64, f64)| (p.0 + p.1 / 2.0) / unit;
        let v85: Vec<(f64, f64)> = sr.points.iter().map(|p| (mid(p), p.2)).collect();
        let mean: Vec<(f64, f64)> = sr.points.iter().map(|p| (mid(p), p.3)).collect();
        chart
            .draw_series(LineSeries::new(v85.clone(), colour.stroke_width(2)))
            .map_err(s)?
            .label(format!("{} V85", sr.label))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
        chart
            .draw_series(v85.iter().map(|&p| Circle::new(p, 4, colour.filled())))
            .map_err(s)?;
        chart
            .draw_series(DashedLineSeries::new(
                mean.clone(),
                6,
                4,
                colour.stroke_width(1),
            ))
            .map_err(s)?
            .label(format!("{} mean", sr.label))
            .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 5, colour.filled()));
        chart
            .draw_series(
                mean.iter()
                    .map(|&p| TriangleMarker::new(p, 5, colour.filled())),
            )
            .map_err(s)?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    Ok(())
}

fn class_shares<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    m: &MeasuresData,
) -> Result<(), String> {
    let classes = m.class_counts();
    let total: u64 = classes.iter().map(|c| c.1).sum();
    let k = classes.len().max(1) as u32;
    let y_max = count_top(classes.iter().map(|c| c.1).max().unwrap_or(0));
    let caption = format!("Length classes: {total} vehicles");
    let names: Vec<String> = classes.iter().map(|c| c.0.clone()).collect();
    let label = move |v: &SegmentValue<u32>| match v {
        SegmentValue::CenterOf(i) => names.get(*i as usize).cloned().unwrap_or_default(),
        _ => String::new(),
    };
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 18))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(54)
        .build_cartesian_2d((0u32..k - 1).into_segmented(), 0u32..y_max)
        .map_err(s)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_desc("length class")
        .y_desc("vehicles")
        .x_label_formatter(&label)
        .y_labels((y_max as usize + 1).min(11))
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(RGBColor(236, 236, 236))
        .draw()
        .map_err(s)?;
    chart
        .draw_series(classes.iter().enumerate().map(|(i, c)| {
            let i = i as u32;
            let n = c.1.min(u32::MAX as u64) as u32;
            let mut bar = Rectangle::new(
                [(SegmentValue::Exact(i), 0), (SegmentValue::Exact(i + 1), n)],
                BAR_COLOUR.mix(0.8).filled(),
            );
            bar.set_margin(0, 0, 24, 24);
            bar
        }))
        .map_err(s)?;
    let font = ("sans-serif", 15)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Bottom));
    chart
        .draw_series(classes.iter().enumerate().map(|(i, c)| {
            let pct = if total > 0 {
                100.0 * c.1 as f64 / total as f64
            } else {
                0.0
            };
            Text::new(
                format!("{} ({pct:.0}%)", c.1),
                (
                    SegmentValue::CenterOf(i as u32),
                    c.1.min(u32::MAX as u64) as u32,
                ),
                font.clone(),
            )
        }))
        .map_err(s)?;
    Ok(())
}

/// The heatmap colour of `t` in `[0, 1]`: white to [`HEAT_COLOUR`].
fn heat(t: f64) -> RGBColor {
    let t = t.clamp(0.0, 1.0);
    let mix = |c: u8| (255.0 + (c as f64 - 255.0) * t).round() as u8;
    RGBColor(mix(HEAT_COLOUR.0), mix(HEAT_COLOUR.1), mix(HEAT_COLOUR.2))
}

/// Top of the occupancy colour scale for a largest figure of `max` percent.
pub(crate) fn occupancy_scale(max: f64) -> f64 {
    ((max / 10.0).ceil() * 10.0).max(MIN_OCCUPANCY_SCALE_PCT)
}

fn occupancy<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    m: &MeasuresData,
) -> Result<(), String> {
    let g = m.occupancy_grid();
    if g.rows.is_empty() || g.starts.is_empty() {
        return Ok(());
    }
    let max = g
        .rows
        .iter()
        .flat_map(|r| r.1.iter().flatten())
        .copied()
        .fold(0.0f64, f64::max);
    let scale = occupancy_scale(max);
    let t_end = g.starts.last().copied().unwrap_or(0.0) + g.interval_s;
    let (x_desc, unit) = time_axis(t_end);
    let n_rows = g.rows.len() as u32;
    let names: Vec<String> = g.rows.iter().map(|r| r.0.clone()).collect();
    let label = move |v: &SegmentValue<u32>| match v {
        SegmentValue::CenterOf(i) => names.get(*i as usize).cloned().unwrap_or_default(),
        _ => String::new(),
    };
    let caption = format!(
        "Lane occupancy per {} s interval, % (white 0 to dark blue {}, grey: no figure)",
        fmt_num(g.interval_s),
        fmt_num(scale)
    );
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 18))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(150)
        .build_cartesian_2d(0.0..t_end / unit, (0u32..n_rows - 1).into_segmented())
        .map_err(s)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(x_desc)
        .x_label_formatter(&|v| fmt_num(*v))
        .y_label_formatter(&label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(s)?;
    let cells = g.rows.iter().enumerate().flat_map(|(r, row)| {
        let starts = &g.starts;
        row.1
            .iter()
            .enumerate()
            .map(move |(k, v)| (r, starts[k], *v))
    });
    chart
        .draw_series(cells.clone().map(|(r, t0, v)| {
            let colour = v.map_or(NO_DATA_COLOUR, |v| heat(v / scale));
            let r = r as u32;
            let mut cell = Rectangle::new(
                [
                    (t0 / unit, SegmentValue::Exact(r)),
                    ((t0 + g.interval_s) / unit, SegmentValue::Exact(r + 1)),
                ],
                colour.filled(),
            );
            cell.set_margin(1, 1, 1, 1);
            cell
        }))
        .map_err(s)?;
    if g.starts.len() <= MAX_LABELLED_CELLS {
        chart
            .draw_series(cells.filter_map(|(r, t0, v)| {
                let v = v?;
                let colour = if v / scale > 0.5 { WHITE } else { BLACK };
                let font = ("sans-serif", 14)
                    .into_font()
                    .color(&colour)
                    .pos(Pos::new(HPos::Center, VPos::Center));
                Some(Text::new(
                    format!("{v:.1}"),
                    (
                        (t0 + g.interval_s / 2.0) / unit,
                        SegmentValue::CenterOf(r as u32),
                    ),
                    font,
                ))
            }))
            .map_err(s)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heat_runs_from_white_and_the_scale_from_ten_percent() {
        assert_eq!(heat(0.0), WHITE);
        assert_eq!(heat(1.0), HEAT_COLOUR);
        assert_eq!(heat(2.0), HEAT_COLOUR);
        assert_eq!(occupancy_scale(3.2), 10.0);
        assert_eq!(occupancy_scale(36.5), 40.0);
        assert_eq!(count_top(0), 1);
        assert_eq!(count_top(8), 10);
    }
}
