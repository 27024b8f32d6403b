//! `report.html`: one self-contained page (inline CSS and SVG, PNG as base64 data URIs).

use super::chart::{css, fmt_num, series_colour};
use super::{ReportData, Tally};
use base64::Engine as _;
use std::fmt::Write as _;

const STYLE: &str = "body{font-family:DejaVu Sans,Verdana,sans-serif;max-width:960px;margin:2em auto;\
padding:0 1em;color:#222;line-height:1.4}h1{font-size:1.6em;margin-bottom:.2em}\
h2{font-size:1.25em;margin-top:1.6em;border-bottom:1px solid #ccc}h3{font-size:1.05em}\
table{border-collapse:collapse;margin:.6em 0}th,td{border:1px solid #bbb;padding:.25em .7em}\
th{background:#f0f0f0;text-align:left}td.n{text-align:right;font-variant-numeric:tabular-nums}\
tr.total td{font-weight:bold;background:#fafafa}.sw{display:inline-block;width:.9em;height:.9em;\
margin-right:.4em;vertical-align:-.1em}figure{margin:1em 0}figure svg,figure img{max-width:100%;\
height:auto;border:1px solid #ddd}.summary td{border:none;padding:.1em .8em .1em 0}\
footer{margin-top:3em;color:#777;font-size:.85em}p.none{color:#555;font-style:italic}";

/// Escapes text for HTML element content and attribute values.
pub(crate) fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

fn data_uri_png(png: &[u8]) -> String {
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png)
    )
}

/// Largest number of intervals listed in the per-interval table (longer runs keep only the chart).
const MAX_TABLE_INTERVALS: usize = 500;

/// The whole page.
pub(crate) fn page(
    data: &ReportData,
    tally: &Tally,
    counts_svg: &str,
    trajectories_png: &[u8],
    counts_png: &[u8],
    measures: &str,
) -> String {
    let mut h = String::with_capacity(trajectories_png.len() * 2 + counts_svg.len() + 16_384);
    let title = escape(&data.title);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>{title} - roadwatch report</title>\n<style>{STYLE}</style>\n</head>\n<body>\n\
         <h1>{title}</h1>\n"
    );
    let total: u64 = tally.series.iter().map(|s| s.total()).sum();
    let _ = write!(
        h,
        "<table class=\"summary\">\n\
         <tr><td>Duration</td><td>{} s ({} min)</td></tr>\n\
         <tr><td>Frame size</td><td>{} &times; {} px</td></tr>\n\
         <tr><td>Tracks</td><td id=\"tracks\">{}</td></tr>\n\
         <tr><td>Counting lines</td><td>{}</td></tr>\n\
         <tr><td>Vehicles counted</td><td id=\"total\"><b>{}</b></td></tr>\n\
         <tr><td>Interval</td><td>{} s</td></tr>\n</table>\n",
        fmt_num(data.duration_s),
        fmt_num(data.duration_s / 60.0),
        data.width,
        data.height,
        data.track_paths.len(),
        data.lines.len(),
        total,
        fmt_num(data.interval_s),
    );

    // Totals per line and direction.
    h.push_str(
        "<h2>Totals per line and direction</h2>\n<table id=\"totals\">\n\
                <tr><th>Line</th><th>Direction</th><th>Vehicles</th></tr>\n",
    );
    for (i, s) in tally.series.iter().enumerate() {
        let _ = writeln!(
            h,
            "<tr><td><span class=\"sw\" style=\"background:{}\"></span>{}</td><td>{}</td>\
             <td class=\"n\">{}</td></tr>",
            css(series_colour(i)),
            escape(&s.line),
            escape(&s.direction),
            s.total()
        );
    }
    let _ = writeln!(
        h,
        "<tr class=\"total\"><td colspan=\"2\">All lines</td><td class=\"n\">{total}</td></tr>\n</table>"
    );

    // Per lane.
    h.push_str("<h2>Counts per lane</h2>\n");
    if tally.lanes.is_empty() {
        h.push_str("<p>No counting lines.</p>\n");
    }
    for t in &tally.lanes {
        let _ = writeln!(
            h,
            "<h3>Line {}</h3>\n<table class=\"lanes\">",
            escape(&t.line)
        );
        h.push_str("<tr><th>Lane</th>");
        for d in &t.directions {
            let _ = write!(h, "<th>{}</th>", escape(d));
        }
        h.push_str("<th>Total</th></tr>\n");
        let mut col_totals = vec![0u64; t.directions.len()];
        for (lane, row) in t.counts.iter().enumerate() {
            let _ = write!(h, "<tr><td>{lane}</td>");
            for (c, n) in row.iter().enumerate() {
                col_totals[c] += n;
                let _ = write!(h, "<td class=\"n\">{n}</td>");
            }
            let _ = writeln!(h, "<td class=\"n\">{}</td></tr>", row.iter().sum::<u64>());
        }
        h.push_str("<tr class=\"total\"><td>All lanes</td>");
        for n in &col_totals {
            let _ = write!(h, "<td class=\"n\">{n}</td>");
        }
        let _ = writeln!(
            h,
            "<td class=\"n\">{}</td></tr>\n</table>",
            col_totals.iter().sum::<u64>()
        );
    }

    // Over time.
    h.push_str("<h2>Counts over time</h2>\n<figure>\n");
    let svg = counts_svg
        .find("<svg")
        .map_or(counts_svg, |i| &counts_svg[i..]);
    h.push_str(svg);
    let _ = write!(
        h,
        "\n<figcaption>Vehicles per {} s interval, one series per line and direction \
         (<a download=\"counts_over_time.png\" href=\"{}\">PNG</a>).</figcaption>\n</figure>\n",
        fmt_num(data.interval_s),
        data_uri_png(counts_png)
    );
    if tally.intervals <= MAX_TABLE_INTERVALS && !tally.series.is_empty() {
        h.push_str("<table id=\"intervals\">\n<tr><th>Interval start (s)</th>");
        for s in &tally.series {
            let _ = write!(h, "<th>{}</th>", escape(&s.label()));
        }
        h.push_str("</tr>\n");
        for k in 0..tally.intervals {
            let _ = write!(h, "<tr><td>{}</td>", fmt_num(k as f64 * data.interval_s));
            for s in &tally.series {
                let _ = write!(h, "<td class=\"n\">{}</td>", s.per_interval[k]);
            }
            h.push_str("</tr>\n");
        }
        h.push_str("</table>\n");
    }

    h.push_str(measures);

    // Trajectories.
    let _ = write!(
        h,
        "<h2>Trajectories</h2>\n<figure>\n<img alt=\"track paths over the background\" src=\"{}\">\n\
         <figcaption>Centroid path of every track over the background; coloured by the line and \
         direction of the track's first crossing, grey when it crossed no line; a dot marks where \
         it started.</figcaption>\n</figure>\n",
        data_uri_png(trajectories_png)
    );
    h.push_str("<footer>Generated by roadwatch.</footer>\n</body>\n</html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        assert_eq!(escape("a<b>&\"'"), "a&lt;b&gt;&amp;&quot;&#39;");
    }
}
