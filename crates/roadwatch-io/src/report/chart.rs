//! The report's pictures, drawn with plotters: counts over time (bitmap and SVG from one drawing
//! function) and the track paths over the background.

use super::{
    COUNTS_CHART_HEIGHT_PX, COUNTS_CHART_WIDTH_PX, MINUTES_AXIS_FROM_S, ReportData, ReportError,
    Tally,
};
use image::ImageEncoder;
use image::codecs::png::PngEncoder;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;

/// Series colours, in series order (lines' first direction, second direction, next line, ...).
const SERIES_COLOURS: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(230, 159, 0),
    RGBColor(140, 60, 200),
    RGBColor(120, 120, 0),
];
/// Colour of tracks that crossed no line.
const UNCOUNTED_COLOUR: RGBColor = RGBColor(
    super::UNCOUNTED_COLOUR[0],
    super::UNCOUNTED_COLOUR[1],
    super::UNCOUNTED_COLOUR[2],
);
/// Colour of the counting lines on the trajectories picture (as on the annotated video).
const LINE_COLOUR: RGBColor = RGBColor(255, 255, 0);
/// Brightness of the background under the trajectories, percent (roadwatch choice: dim enough for
/// the paths to stand out, bright enough to recognise the scene).
pub(crate) const BACKGROUND_DIM_PERCENT: u16 = 55;
/// Trajectories are drawn at least this wide, scaling small frames up by an integer factor.
const TRAJECTORIES_MIN_WIDTH_PX: u32 = 640;

/// Colour of series `i`.
pub(crate) fn series_colour(i: usize) -> RGBColor {
    SERIES_COLOURS[i % SERIES_COLOURS.len()]
}

/// CSS hex form of a colour.
pub(crate) fn css(c: RGBColor) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

pub(crate) fn ensure_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // A failure leaves text undrawn; the font is checked by the render tests.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, crate::FONT_TTF);
    });
}

pub(crate) fn plot_err(path: &Path) -> impl Fn(String) -> ReportError + '_ {
    move |message| ReportError::Plot {
        path: path.to_path_buf(),
        message,
    }
}

pub(crate) fn s<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

/// The legend of every chart of the report: a framed, mostly opaque box at `position`.
pub(crate) fn draw_legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    CT: plotters::coord::CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()
        .map_err(s)
}

/// Whether the time axis is in minutes, and the seconds per axis unit.
fn time_unit(data: &ReportData, tally: &Tally) -> (bool, f64) {
    let span = tally.intervals as f64 * data.interval_s;
    if span >= MINUTES_AXIS_FROM_S {
        (true, 60.0)
    } else {
        (false, 1.0)
    }
}

fn draw_counts<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &ReportData,
    tally: &Tally,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(s)?;
    let (minutes, unit) = time_unit(data, tally);
    let step = data.interval_s / unit;
    let x_max = tally.intervals as f64 * step;
    let y_top = tally
        .series
        .iter()
        .flat_map(|s| s.per_interval.iter().copied())
        .max()
        .unwrap_or(0)
        .max(1);
    // Integer y coordinates: whole vehicles, with one step of headroom for the legend.
    let y_max = (y_top + y_top.div_ceil(5)) as u32;
    let caption = format!(
        "{}: vehicles per {} s interval",
        data.title,
        fmt_num(data.interval_s)
    );
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 20))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(54)
        .build_cartesian_2d(0f64..x_max, 0u32..y_max)
        .map_err(s)?;
    chart
        .configure_mesh()
        .x_desc(if minutes {
            "interval start (min)"
        } else {
            "interval start (s)"
        })
        .y_desc("vehicles")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .y_labels((y_max as usize + 1).min(11))
        .light_line_style(RGBColor(236, 236, 236))
        .draw()
        .map_err(s)?;
    for (i, series) in tally.series.iter().enumerate() {
        let colour = series_colour(i);
        let points: Vec<(f64, u32)> = series
            .per_interval
            .iter()
            .enumerate()
            .map(|(k, &n)| (k as f64 * step, n.min(u32::MAX as u64) as u32))
            .collect();
        chart
            .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))
            .map_err(s)?
            .label(format!("{} (total {})", series.label(), series.total()))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
        chart
            .draw_series(points.iter().map(|&p| Circle::new(p, 3, colour.filled())))
            .map_err(s)?;
    }
    if !tally.series.is_empty() {
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    root.present().map_err(s)?;
    Ok(())
}

pub(crate) fn encode_png(
    path: &Path,
    rgb: &[u8],
    width: u32,
    height: u32,
) -> Result<Vec<u8>, ReportError> {
    let mut out = Vec::new();
    PngEncoder::new(&mut out)
        .write_image(rgb, width, height, image::ExtendedColorType::Rgb8)
        .map_err(|source| ReportError::Png {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(out)
}

/// The counts chart as PNG bytes.
pub(crate) fn counts_png(
    data: &ReportData,
    tally: &Tally,
    path: &Path,
) -> Result<Vec<u8>, ReportError> {
    ensure_font();
    let (w, h) = (COUNTS_CHART_WIDTH_PX, COUNTS_CHART_HEIGHT_PX);
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw_counts(&root, data, tally).map_err(plot_err(path))?;
    }
    encode_png(path, &buf, w, h)
}

/// The counts chart as an SVG document.
pub(crate) fn counts_svg(
    data: &ReportData,
    tally: &Tally,
    path: &Path,
) -> Result<String, ReportError> {
    ensure_font();
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (COUNTS_CHART_WIDTH_PX, COUNTS_CHART_HEIGHT_PX))
                .into_drawing_area();
        draw_counts(&root, data, tally).map_err(plot_err(path))?;
    }
    Ok(svg)
}

/// Index of the series each track is coloured by: the series of its first crossing.
fn track_series(data: &ReportData, tally: &Tally, track_id: u64) -> Option<usize> {
    let first = data
        .crossings
        .iter()
        .filter(|c| c.track_id == track_id)
        .min_by(|a, b| a.pts_seconds.total_cmp(&b.pts_seconds))?;
    tally
        .series
        .iter()
        .position(|s| s.line == first.line && s.direction == first.direction)
}

/// Integer scale factor of the trajectories picture.
pub(crate) fn trajectories_scale(width: u32) -> u32 {
    TRAJECTORIES_MIN_WIDTH_PX.div_ceil(width.max(1)).clamp(1, 4)
}

/// All track paths over the (dimmed, enlarged) background as PNG bytes.
pub(crate) fn trajectories_png(
    data: &ReportData,
    tally: &Tally,
    path: &Path,
) -> Result<Vec<u8>, ReportError> {
    ensure_font();
    let k = trajectories_scale(data.width);
    let (w, h) = (data.width * k, data.height * k);
    let mut buf = vec![40u8; w as usize * h as usize * 3];
    if let Some(bg) = &data.background {
        let src = bg.as_raw();
        for (y, row) in buf.chunks_exact_mut(w as usize * 3).enumerate() {
            let sy = y / k as usize;
            for (x, px) in row.chunks_exact_mut(3).enumerate() {
                let i = (sy * data.width as usize + x / k as usize) * 3;
                for c in 0..3 {
                    px[c] = (src[i + c] as u16 * BACKGROUND_DIM_PERCENT / 100) as u8;
                }
            }
        }
    }
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw_trajectories(&root, data, tally, k as f32).map_err(plot_err(path))?;
    }
    encode_png(path, &buf, w, h)
}

/// A track id and its centroid path.
type TrackPath = (u64, Vec<(f32, f32)>);

fn draw_trajectories<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    data: &ReportData,
    tally: &Tally,
    k: f32,
) -> Result<(), String> {
    let px = |p: &(f32, f32)| ((p.0 * k).round() as i32, (p.1 * k).round() as i32);
    // Uncounted tracks first, so counted ones stay on top.
    let mut order: Vec<(Option<usize>, &TrackPath)> = data
        .track_paths
        .iter()
        .map(|t| (track_series(data, tally, t.0), t))
        .collect();
    order.sort_by_key(|(s, t)| (s.is_some(), t.0));
    for (series, (_, points)) in order {
        let colour = series.map_or(UNCOUNTED_COLOUR, series_colour);
        let pts: Vec<(i32, i32)> = points.iter().map(px).collect();
        if let Some(&first) = pts.first() {
            root.draw(&Circle::new(first, 3, colour.filled()))
                .map_err(s)?;
        }
        if pts.len() > 1 {
            root.draw(&PathElement::new(pts, colour.stroke_width(2)))
                .map_err(s)?;
        }
    }
    let font = ("sans-serif", 14).into_font();
    for line in &data.lines {
        let a = px(&(line.start[0], line.start[1]));
        let b = px(&(line.end[0], line.end[1]));
        root.draw(&PathElement::new(vec![a, b], LINE_COLOUR.stroke_width(2)))
            .map_err(s)?;
        root.draw(&Text::new(
            line.name.clone(),
            (a.0.min(b.0) + 4, a.1.min(b.1) - 18),
            font.clone().color(&LINE_COLOUR),
        ))
        .map_err(s)?;
    }
    // Legend, top left.
    let mut entries: Vec<(String, RGBColor)> = tally
        .series
        .iter()
        .enumerate()
        .map(|(i, s)| (s.label(), series_colour(i)))
        .collect();
    entries.push(("not counted".to_string(), UNCOUNTED_COLOUR));
    let row = 18;
    let width = 24
        + entries
            .iter()
            .map(|e| e.0.chars().count() as i32 * 8)
            .max()
            .unwrap_or(0);
    root.draw(&Rectangle::new(
        [(4, 4), (8 + width, 8 + row * entries.len() as i32)],
        BLACK.mix(0.6).filled(),
    ))
    .map_err(s)?;
    for (i, (label, colour)) in entries.iter().enumerate() {
        let y = 8 + row * i as i32;
        root.draw(&Rectangle::new([(8, y + 3), (20, y + 13)], colour.filled()))
            .map_err(s)?;
        root.draw(&Text::new(
            label.clone(),
            (26, y),
            font.clone().color(&WHITE),
        ))
        .map_err(s)?;
    }
    root.present().map_err(s)?;
    Ok(())
}

/// A number without trailing zeros: `60`, `7.5`.
pub(crate) fn fmt_num(v: f64) -> String {
    let t = format!("{v:.3}");
    t.trim_end_matches('0').trim_end_matches('.').to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_and_scales() {
        assert_eq!(fmt_num(60.0), "60");
        assert_eq!(fmt_num(7.5), "7.5");
        assert_eq!(trajectories_scale(320), 2);
        assert_eq!(trajectories_scale(1920), 1);
        assert_eq!(trajectories_scale(64), 4);
        assert_eq!(css(RGBColor(0, 114, 178)), "#0072b2");
    }
}
