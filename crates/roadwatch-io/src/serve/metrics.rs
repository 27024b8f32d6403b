//! `/metrics`: Prometheus text exposition (version 0.0.4) of the live run, or of the last run of
//! the store: `roadwatch_frames_total`, `roadwatch_fps`, `roadwatch_lag_seconds`,
//! `roadwatch_reconnects_total` and `roadwatch_count_total{line,lane,direction}`.

use super::AppState;
use super::api::{ApiError, health_value};
use axum::extract::State;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use serde_json::Value;
use std::fmt::Write as _;
use std::sync::Arc;

/// Content type of the text exposition format.
pub const CONTENT_TYPE: &str = "text/plain; version=0.0.4; charset=utf-8";

/// `GET /metrics`.
pub(super) async fn metrics(State(s): State<Arc<AppState>>) -> Result<Response, ApiError> {
    let health = health_value(&s, None).await?;
    let totals: Vec<(String, u32, String, u64)> = match &s.live {
        Some(live) => live
            .totals()
            .into_iter()
            .map(|((l, lane, d), n)| (l, lane, d, n))
            .collect(),
        None => health["totals"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|t| {
                        (
                            t["line"].as_str().unwrap_or_default().to_string(),
                            t["lane"].as_u64().unwrap_or(0) as u32,
                            t["direction"].as_str().unwrap_or_default().to_string(),
                            t["count"].as_u64().unwrap_or(0),
                        )
                    })
                    .collect()
            })
            .unwrap_or_default(),
    };
    Ok((
        [(header::CONTENT_TYPE, CONTENT_TYPE)],
        exposition(&health, &totals),
    )
        .into_response())
}

/// The exposition text of a health JSON and the totals per line, lane and direction.
pub(super) fn exposition(health: &Value, totals: &[(String, u32, String, u64)]) -> String {
    let number = |k: &str| health[k].as_f64().unwrap_or(0.0);
    let mut out = String::new();
    let mut metric = |name: &str, kind: &str, help: &str, value: f64| {
        let _ = writeln!(
            out,
            "# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {value}"
        );
    };
    metric(
        "roadwatch_frames_total",
        "counter",
        "Frames processed.",
        number("frames"),
    );
    metric(
        "roadwatch_fps",
        "gauge",
        "Frames processed per second over the last two seconds.",
        number("fps"),
    );
    metric(
        "roadwatch_lag_seconds",
        "gauge",
        "How far processing is behind the stream's own clock, seconds.",
        number("lag_seconds"),
    );
    metric(
        "roadwatch_reconnects_total",
        "counter",
        "Reconnections of the live source.",
        number("reconnects"),
    );
    out.push_str(
        "# HELP roadwatch_count_total Vehicles counted per line, lane and direction.\n\
         # TYPE roadwatch_count_total counter\n",
    );
    for (line, lane, direction, n) in totals {
        let _ = writeln!(
            out,
            "roadwatch_count_total{{line=\"{}\",lane=\"{lane}\",direction=\"{}\"}} {n}",
            label(line),
            label(direction)
        );
    }
    out
}

/// A label value with `\`, `"` and newlines escaped, as the format wants.
fn label(v: &str) -> String {
    v.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn every_metric_has_its_type_and_labels_are_escaped() {
        let h = json!({"frames": 12, "fps": 24.5, "lag_seconds": 0.25, "reconnects": 3});
        let text = exposition(&h, &[("say \"hi\"\\".into(), 1, "north".into(), 7)]);
        assert!(
            text.contains("# TYPE roadwatch_frames_total counter\nroadwatch_frames_total 12\n")
        );
        assert!(text.contains("roadwatch_fps 24.5\n"));
        assert!(text.contains("roadwatch_lag_seconds 0.25\n"));
        assert!(text.contains("roadwatch_reconnects_total 3\n"));
        assert!(text.contains(
            "roadwatch_count_total{line=\"say \\\"hi\\\"\\\\\",lane=\"1\",direction=\"north\"} 7\n"
        ));
    }
}
