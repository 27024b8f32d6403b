//! The JSON API: `/api/v1/counts`, `/api/v1/vehicles`, `/api/v1/health`. Each reads the live
//! state or, with `run=` or when serving a store, the store (opened read-only per request, on
//! tokio's blocking pool). Bad parameters give 400 with a message naming the parameter.

use super::AppState;
use crate::sink::interval_bucket;
use crate::sink::live::VehicleRow;
use crate::store::{RunRow, SqliteReader};
use axum::Json;
use axum::extract::State;
use axum::http::{StatusCode, Uri};
use axum::response::{IntoResponse, Response};
use roadwatch::count::CountingLine;
use roadwatch::records::Crossing;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::sync::Arc;

/// Interval of `/api/v1/counts` when none is asked for, seconds.
pub const DEFAULT_INTERVAL_S: f64 = 60.0;

/// An error answer: a status and a message, sent as `{"error": message}`.
#[derive(Debug)]
pub struct ApiError {
    status: StatusCode,
    message: String,
}

impl ApiError {
    pub(super) fn new(status: StatusCode, message: impl Into<String>) -> Self {
        ApiError {
            status,
            message: message.into(),
        }
    }

    fn bad(message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, message)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.status, Json(json!({ "error": self.message }))).into_response()
    }
}

type ApiResult = Result<Json<Value>, ApiError>;

/// The query parameters of one request, checked against the names a route accepts.
struct Params(Vec<(String, String)>);

impl Params {
    /// Parses the query; an unknown or repeated name is an error (`token` is always accepted).
    fn parse(uri: &Uri, accepted: &[&str]) -> Result<Params, ApiError> {
        let pairs = axum::extract::Query::<Vec<(String, String)>>::try_from_uri(uri)
            .map_err(|e| ApiError::bad(format!("bad query string: {e}")))?
            .0;
        for (i, (k, _)) in pairs.iter().enumerate() {
            if k != "token" && !accepted.contains(&k.as_str()) {
                return Err(ApiError::bad(format!(
                    "unknown parameter {k:?}; this route takes {}",
                    accepted.join(", ")
                )));
            }
            if pairs[..i].iter().any(|(p, _)| p == k) {
                return Err(ApiError::bad(format!("parameter {k:?} is given twice")));
            }
        }
        Ok(Params(pairs))
    }

    fn text(&self, name: &str) -> Option<&str> {
        self.0
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }

    /// A finite number of seconds, if given.
    fn seconds(&self, name: &str) -> Result<Option<f64>, ApiError> {
        self.text(name)
            .map(|v| match v.trim().parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                _ => Err(ApiError::bad(format!(
                    "{name}={v:?} is not a number of seconds"
                ))),
            })
            .transpose()
    }

    fn run(&self) -> Result<Option<i64>, ApiError> {
        self.text("run")
            .map(|v| {
                v.trim()
                    .parse::<i64>()
                    .map_err(|_| ApiError::bad(format!("run={v:?} is not a run id")))
            })
            .transpose()
    }
}

/// `/api/v1/counts`: the query, checked.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct CountsQuery {
    /// Crossings at or after this presentation time, seconds.
    pub from: Option<f64>,
    /// Crossings before this presentation time, seconds.
    pub to: Option<f64>,
    /// Interval length, seconds.
    pub interval: f64,
    /// Only this counting line.
    pub line: Option<String>,
}

impl CountsQuery {
    fn of(p: &Params) -> Result<CountsQuery, ApiError> {
        let q = CountsQuery {
            from: p.seconds("from")?,
            to: p.seconds("to")?,
            interval: p.seconds("interval")?.unwrap_or(DEFAULT_INTERVAL_S),
            line: p.text("line").map(String::from),
        };
        if q.interval <= 0.0 {
            return Err(ApiError::bad(format!(
                "interval={} must be above 0 seconds",
                q.interval
            )));
        }
        if let (Some(f), Some(t)) = (q.from, q.to) {
            if f >= t {
                return Err(ApiError::bad(format!("from={f} is not before to={t}")));
            }
        }
        Ok(q)
    }
}

/// Totals and interval counts of `crossings` under `q`, in the API's JSON.
pub(super) fn aggregate(
    lines: &[CountingLine],
    crossings: &[Crossing],
    q: &CountsQuery,
) -> Result<Value, ApiError> {
    if let Some(name) = &q.line {
        if !lines.iter().any(|l| &l.name == name) {
            let known: Vec<&str> = lines.iter().map(|l| l.name.as_str()).collect();
            return Err(ApiError::bad(format!(
                "line={name:?}: no such counting line (lines: {})",
                known.join(", ")
            )));
        }
    }
    let mut totals: BTreeMap<(&str, u32, &str), u64> = BTreeMap::new();
    let mut intervals: BTreeMap<(i64, &str, u32, &str), u64> = BTreeMap::new();
    let kept = crossings.iter().filter(|c| {
        q.line.as_ref().is_none_or(|l| &c.line == l)
            && q.from.is_none_or(|f| c.pts_seconds >= f)
            && q.to.is_none_or(|t| c.pts_seconds < t)
    });
    for c in kept {
        let key = (c.line.as_str(), c.lane, c.direction.as_str());
        *totals.entry(key).or_insert(0) += 1;
        let bucket = interval_bucket(c.pts_seconds, q.interval);
        *intervals.entry((bucket, key.0, key.1, key.2)).or_insert(0) += 1;
    }
    Ok(json!({
        "interval_s": q.interval,
        "from": q.from,
        "to": q.to,
        "line": q.line,
        "lines": lines.iter().map(|l| json!({"name": l.name, "directions": l.directions}))
            .collect::<Vec<_>>(),
        "totals": totals.iter().map(|((line, lane, direction), count)| json!({
            "line": line, "lane": lane, "direction": direction, "count": count,
        })).collect::<Vec<_>>(),
        "intervals": intervals.iter().map(|((bucket, line, lane, direction), count)| json!({
            "line": line, "lane": lane, "direction": direction,
            "interval_start_s": *bucket as f64 * q.interval, "count": count,
        })).collect::<Vec<_>>(),
    }))
}

/// Which source a request reads.
enum Source {
    Live(Arc<crate::sink::LiveState>),
    Store(std::path::PathBuf, Option<i64>),
}

fn source(s: &AppState, run: Option<i64>) -> Result<Source, ApiError> {
    match (&s.live, &s.store, run) {
        (_, Some(store), Some(_)) | (None, Some(store), None) => {
            Ok(Source::Store(store.clone(), run))
        }
        (Some(live), _, None) => Ok(Source::Live(live.clone())),
        (Some(_), None, Some(_)) => Err(ApiError::bad(
            "run= reads a store: this server shows only the live run (serve a store with roadwatch serve --db FILE)",
        )),
        (None, None, _) => Err(ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "nothing to serve",
        )),
    }
}

/// Runs `f` on the store (opened read-only) and the run asked for (default: the last one), on
/// the blocking pool.
async fn with_store<T: Send + 'static>(
    path: std::path::PathBuf,
    run: Option<i64>,
    f: impl FnOnce(&SqliteReader, &RunRow) -> Result<T, ApiError> + Send + 'static,
) -> Result<T, ApiError> {
    let unavailable = |e: &dyn std::fmt::Display| {
        ApiError::new(StatusCode::SERVICE_UNAVAILABLE, format!("store: {e}"))
    };
    tokio::task::spawn_blocking(move || {
        let reader = SqliteReader::open(&path).map_err(|e| unavailable(&e))?;
        let runs = reader.runs().map_err(|e| unavailable(&e))?;
        let row = match run {
            Some(id) => runs.into_iter().find(|r| r.id == id).ok_or_else(|| {
                ApiError::new(
                    StatusCode::NOT_FOUND,
                    format!("run={id}: no such run in {}", path.display()),
                )
            })?,
            None => runs.into_iter().last().ok_or_else(|| {
                ApiError::new(
                    StatusCode::NOT_FOUND,
                    format!("{} holds no run yet", path.display()),
                )
            })?,
        };
        f(&reader, &row)
    })
    .await
    .map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?
}

fn store_error(e: crate::store::ReadError) -> ApiError {
    ApiError::new(StatusCode::SERVICE_UNAVAILABLE, format!("store: {e}"))
}

/// `GET /api/v1/counts?from=&to=&interval=&line=&run=`.
pub(super) async fn counts(State(s): State<Arc<AppState>>, uri: Uri) -> ApiResult {
    let p = Params::parse(&uri, &["from", "to", "interval", "line", "run"])?;
    let q = CountsQuery::of(&p)?;
    let mut out = match source(&s, p.run()?)? {
        Source::Live(live) => {
            let mut v = aggregate(&live.lines(), &live.crossings(), &q)?;
            v["source"] = json!("live");
            v["run"] = Value::Null;
            v
        }
        Source::Store(path, run) => {
            with_store(path, run, move |r, row| {
                let lines = r.lines(row.id).map_err(store_error)?;
                let crossings = r.crossings(row.id).map_err(store_error)?;
                let mut v = aggregate(&lines, &crossings, &q)?;
                v["source"] = json!("store");
                v["run"] = json!(row.id);
                Ok(v)
            })
            .await?
        }
    };
    out["status"] = json!("ok");
    Ok(Json(out))
}

/// `GET /api/v1/vehicles?run=`.
pub(super) async fn vehicles(State(s): State<Arc<AppState>>, uri: Uri) -> ApiResult {
    let p = Params::parse(&uri, &["run"])?;
    Ok(Json(match source(&s, p.run()?)? {
        Source::Live(live) => json!({"source": "live", "run": null, "vehicles": live.vehicles()}),
        Source::Store(path, run) => {
            with_store(path, run, |r, row| {
                let rows = stored_vehicles(r, row.id).map_err(|e| {
                    ApiError::new(StatusCode::SERVICE_UNAVAILABLE, format!("store: {e}"))
                })?;
                Ok(json!({"source": "store", "run": row.id, "vehicles": rows}))
            })
            .await?
        }
    }))
}

/// The run's vehicles: the measured rows (written when the run ends), else the tracks that
/// crossed a line so far.
fn stored_vehicles(r: &SqliteReader, run_id: i64) -> rusqlite::Result<Vec<VehicleRow>> {
    let conn = r.connection();
    let measured = conn
        .prepare(
            "SELECT v.track_id, v.first_pts, v.last_pts, t.size_class, v.class, v.length_m,
                    v.mean_speed_kmh
             FROM vehicles v LEFT JOIN tracks t ON t.run_id = v.run_id AND t.id = v.track_id
             WHERE v.run_id = ?1 ORDER BY v.first_pts, v.track_id",
        )
        .and_then(|mut s| {
            s.query_map([run_id], |r| {
                Ok(VehicleRow {
                    track_id: r.get(0)?,
                    first_pts: r.get(1)?,
                    last_pts: r.get(2)?,
                    size_class: r.get(3)?,
                    class: r.get(4)?,
                    length_m: r.get(5)?,
                    mean_speed_kmh: r.get(6)?,
                })
            })?
            .collect::<rusqlite::Result<Vec<_>>>()
        });
    // A store written before the measure tables existed has no `vehicles` table.
    if let Ok(rows) = measured {
        if !rows.is_empty() {
            return Ok(rows);
        }
    }
    let mut s = conn.prepare(
        "SELECT t.id, t.first_pts, t.last_pts, t.size_class FROM tracks t
         WHERE t.run_id = ?1
           AND EXISTS (SELECT 1 FROM crossings c WHERE c.run_id = t.run_id AND c.track_id = t.id)
         ORDER BY t.first_pts, t.id",
    )?;
    s.query_map([run_id], |r| {
        Ok(VehicleRow {
            track_id: r.get(0)?,
            first_pts: r.get(1)?,
            last_pts: r.get(2)?,
            size_class: r.get(3)?,
            class: None,
            length_m: None,
            mean_speed_kmh: None,
        })
    })?
    .collect()
}

/// `GET /api/v1/health?run=`.
pub(super) async fn health(State(s): State<Arc<AppState>>, uri: Uri) -> ApiResult {
    let p = Params::parse(&uri, &["run"])?;
    Ok(Json(health_value(&s, p.run()?).await?))
}

/// The health JSON of the live run, or of a stored run.
pub(super) async fn health_value(s: &AppState, run: Option<i64>) -> Result<Value, ApiError> {
    Ok(match source(s, run)? {
        Source::Live(live) => {
            let mut v = serde_json::to_value(live.health())
                .map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?;
            v["source"] = json!("live");
            v["run"] = Value::Null;
            v
        }
        Source::Store(path, run) => {
            with_store(path, run, |r, row| {
                let last: Option<(u64, f64)> = r
                    .connection()
                    .query_row(
                        "SELECT frame_index, pts FROM frames WHERE run_id = ?1
                         ORDER BY frame_index DESC LIMIT 1",
                        [row.id],
                        |q| Ok((q.get(0)?, q.get(1)?)),
                    )
                    .ok();
                let frames = r.frame_count(row.id).map_err(store_error)?;
                Ok(json!({
                    "source": "store",
                    "run": row.id,
                    "status": row.status.as_str(),
                    "input": row.input,
                    "frames": frames,
                    "skipped_frames": row.skipped_frames,
                    "fps": 0.0,
                    "lag_seconds": 0.0,
                    "last_frame_index": last.map(|l| l.0),
                    "last_pts": last.map(|l| l.1),
                    "started_at": row.started_at,
                    "ended_at": row.ended_at,
                    "reconnects": 0,
                    "viewers": 0,
                    "totals": r.counts_total(row.id).map_err(store_error)?,
                }))
            })
            .await?
        }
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

    fn line(name: &str) -> CountingLine {
        CountingLine {
            name: name.into(),
            start: [0.0, 10.0],
            end: [100.0, 10.0],
            lanes: vec![],
            directions: ["down".into(), "up".into()],
        }
    }

    fn query(s: &str, accepted: &[&str]) -> Result<Params, ApiError> {
        Params::parse(&format!("/x?{s}").parse().unwrap(), accepted)
    }

    #[test]
    fn intervals_and_totals_respect_from_to_and_line() {
        let lines = [line("A"), line("B")];
        let c = [
            crossing("A", 0, "down", 0.5),
            crossing("A", 0, "down", 1.5),
            crossing("A", 1, "up", 1.9),
            crossing("B", 0, "down", 2.5),
            crossing("A", 0, "down", -0.5),
        ];
        let q = CountsQuery {
            from: Some(0.0),
            to: Some(2.0),
            interval: 1.0,
            line: Some("A".into()),
        };
        let v = aggregate(&lines, &c, &q).unwrap();
        let totals: Vec<u64> = v["totals"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["count"].as_u64().unwrap())
            .collect();
        assert_eq!(totals, vec![2, 1]);
        let starts: Vec<(f64, u64)> = v["intervals"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| {
                (
                    t["interval_start_s"].as_f64().unwrap(),
                    t["count"].as_u64().unwrap(),
                )
            })
            .collect();
        assert_eq!(starts, vec![(0.0, 1), (1.0, 1), (1.0, 1)]);
        let all = aggregate(
            &lines,
            &c,
            &CountsQuery {
                from: None,
                to: None,
                interval: 1.0,
                line: None,
            },
        )
        .unwrap();
        assert_eq!(all["intervals"][0]["interval_start_s"], json!(-1.0));
        let unknown = CountsQuery {
            line: Some("C".into()),
            ..q
        };
        let e = aggregate(&lines, &c, &unknown).unwrap_err();
        assert!(e.message.contains("lines: A, B"), "{}", e.message);
    }

    #[test]
    fn bad_parameters_are_named() {
        let accepted = ["from", "to", "interval", "line", "run"];
        let msg = |s: &str| {
            query(s, &accepted)
                .and_then(|p| CountsQuery::of(&p))
                .unwrap_err()
                .message
        };
        assert!(msg("interval=0").contains("interval=0"));
        assert!(msg("interval=abc").contains("\"abc\""));
        assert!(msg("from=5&to=5").contains("not before"));
        assert!(msg("from=inf").contains("from="));
        assert!(msg("frm=1").contains("unknown parameter \"frm\""));
        assert!(msg("line=A&line=B").contains("twice"));
        let ok = CountsQuery::of(&query("token=x&line=A", &accepted).unwrap()).unwrap();
        assert_eq!(
            (ok.interval, ok.line.as_deref()),
            (DEFAULT_INTERVAL_S, Some("A"))
        );
        assert!(query("run=x", &accepted).unwrap().run().is_err());
    }
}
