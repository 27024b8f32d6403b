//! The report page's "Traffic measures" section: the measure charts (inline SVG, a PNG link),
//! or for each chart that cannot be drawn the sentence saying why, the speed and length
//! distributions, and the origin-destination matrix as a shaded table.

use super::html::escape;
use super::measures::{MeasuresData, OdMatrix};
use super::measures_charts::{Drawn, MeasureChart, unavailable};
use base64::Engine as _;
use roadwatch::measures::percentile;
use std::fmt::Write as _;

/// What each chart shows, for its caption.
fn caption(chart: MeasureChart) -> &'static str {
    match chart {
        MeasureChart::SpeedHistogram => {
            "Speed of each vehicle at each line it crossed: its spot speed (a least-squares fit \
             of its ground track within the spot window around the crossing), else its mean \
             speed."
        }
        MeasureChart::SpeedOverTime => {
            "85th-percentile (solid) and mean (dashed) speed per interval, over all lanes of a \
             line and direction."
        }
        MeasureChart::ClassShares => {
            "Vehicles per length class (the config's <code>[measures] length_classes</code>; \
             by default the FHWA four-bin scheme)."
        }
        MeasureChart::Headways => {
            "Time between successive vehicles' reference points crossing the same line, lane \
             and direction."
        }
        MeasureChart::Occupancy => {
            "Share of each interval a lane's detection zone (<code>zone_length_m</code> around \
             the line) was covered by a vehicle, as a loop detector measures it."
        }
    }
}

fn title(chart: MeasureChart) -> &'static str {
    match chart {
        MeasureChart::SpeedHistogram => "Speed distribution",
        MeasureChart::SpeedOverTime => "V85 and mean speed over time",
        MeasureChart::ClassShares => "Length classes",
        MeasureChart::Headways => "Headway distribution",
        MeasureChart::Occupancy => "Occupancy per lane",
    }
}

/// `median, p10, p90` of `v` as text with `unit`.
fn distribution(v: &[f64], unit: &str) -> String {
    let q = |p| percentile(v, p).unwrap_or(f64::NAN);
    format!(
        "{} values: median {:.1} {unit}, 10th percentile {:.1}, 90th percentile {:.1}, \
         range {:.1} to {:.1}",
        v.len(),
        q(50.0),
        q(10.0),
        q(90.0),
        q(0.0),
        q(100.0)
    )
}

/// The section. `charts` holds the drawn charts (those [`unavailable`] does not refuse).
pub(crate) fn section(m: Option<&MeasuresData>, charts: &[(MeasureChart, Drawn)]) -> String {
    let mut h = String::from("<h2>Traffic measures</h2>\n");
    let Some(m) = m else {
        h.push_str(
            "<p>This store has no measures tables (it was written before roadwatch measured \
             traffic).</p>\n",
        );
        return h;
    };
    let _ = writeln!(
        h,
        "<p id=\"measured\">{} vehicles measured (tracks that crossed a line).</p>",
        m.vehicles.len()
    );
    for chart in MeasureChart::ALL {
        let _ = writeln!(h, "<h3>{}</h3>", title(chart));
        if let Some(why) = unavailable(chart, m) {
            let _ = writeln!(
                h,
                "<p class=\"none\" id=\"no-{}\">{why}</p>",
                chart.file_stem()
            );
            continue;
        }
        let Some((_, drawn)) = charts.iter().find(|(c, _)| *c == chart) else {
            continue;
        };
        let svg = drawn
            .svg
            .find("<svg")
            .map_or(drawn.svg.as_str(), |i| &drawn.svg[i..]);
        let _ = write!(
            h,
            "<figure id=\"{stem}\">\n{svg}\n<figcaption>{} (<a download=\"{stem}.png\" \
             href=\"data:image/png;base64,{}\">PNG</a>)</figcaption>\n</figure>\n",
            caption(chart),
            base64::engine::general_purpose::STANDARD.encode(&drawn.png),
            stem = chart.file_stem(),
        );
        match chart {
            MeasureChart::SpeedHistogram => {
                let _ = writeln!(
                    h,
                    "<p>Speeds at the lines: {}.</p>",
                    distribution(&m.crossing_speeds(), "km/h")
                );
            }
            MeasureChart::ClassShares => {
                let lengths: Vec<f64> = m.vehicles.iter().filter_map(|v| v.length_m).collect();
                let _ = writeln!(
                    h,
                    "<p>Vehicle lengths: {}.</p>",
                    distribution(&lengths, "m")
                );
            }
            _ => {}
        }
    }
    h.push_str("<h3>Origin-destination matrix</h3>\n");
    match m.od_matrix() {
        None => h.push_str(
            "<p class=\"none\" id=\"no-od\">No zones configured (<code>[[zones]]</code> in the \
             config), so there are no origin-destination movements.</p>\n",
        ),
        Some(od) if od.origins.is_empty() => h.push_str(
            "<p class=\"none\" id=\"no-od\">No vehicle went from one zone to another.</p>\n",
        ),
        Some(od) => od_table(&mut h, &od),
    }
    h
}

/// The matrix as a table, each cell shaded by its share of the largest cell.
fn od_table(h: &mut String, od: &OdMatrix) {
    let max = od
        .counts
        .iter()
        .flatten()
        .copied()
        .max()
        .unwrap_or(0)
        .max(1);
    h.push_str("<table id=\"od\">\n<tr><th>from \\ to</th>");
    for d in &od.destinations {
        let _ = write!(h, "<th>{}</th>", escape(d));
    }
    h.push_str("<th>Total</th></tr>\n");
    let mut col = vec![0u64; od.destinations.len()];
    for (o, row) in od.origins.iter().zip(&od.counts) {
        let _ = write!(h, "<tr><th>{}</th>", escape(o));
        for (k, &n) in row.iter().enumerate() {
            col[k] += n;
            // White to the heatmap's dark blue; white text on the darker half.
            let t = n as f64 / max as f64;
            let c = |v: f64| (255.0 + (v - 255.0) * t).round() as u8;
            let fg = if t > 0.5 { "#fff" } else { "#222" };
            let _ = write!(
                h,
                "<td class=\"n\" style=\"background:#{:02x}{:02x}{:02x};color:{fg}\">{n}</td>",
                c(8.0),
                c(48.0),
                c(107.0)
            );
        }
        let _ = writeln!(h, "<td class=\"n\">{}</td></tr>", row.iter().sum::<u64>());
    }
    h.push_str("<tr class=\"total\"><td>Total</td>");
    for n in &col {
        let _ = write!(h, "<td class=\"n\">{n}</td>");
    }
    let _ = writeln!(
        h,
        "<td class=\"n\">{}</td></tr>\n</table>",
        col.iter().sum::<u64>()
    );
    let classes: Vec<String> = od
        .classes
        .iter()
        .map(|(c, n)| format!("{} {n}", escape(c)))
        .collect();
    let _ = writeln!(
        h,
        "<p>Vehicles per origin (rows) and destination (columns) over the whole run; per \
         class: {}.</p>",
        classes.join(", ")
    );
}
