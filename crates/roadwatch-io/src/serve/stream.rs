//! `/stream.mjpeg`: the annotated live view as `multipart/x-mixed-replace` JPEG parts.
//!
//! Each viewer is sent the newest frame whenever a new one was published; a viewer slower than
//! the frames simply misses those published while it was still receiving (the pipeline never
//! waits for it). While at least one viewer is connected, the live sink encodes frames.

use super::AppState;
use super::api::ApiError;
use crate::sink::LiveState;
use axum::body::{Body, Bytes};
use axum::extract::State;
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use std::convert::Infallible;
use std::sync::Arc;
use std::time::Duration;

/// The multipart boundary.
pub const BOUNDARY: &str = "roadwatchframe";

/// Counts a viewer for as long as its stream lives.
struct Viewer(Arc<LiveState>);

impl Viewer {
    fn new(live: Arc<LiveState>) -> Self {
        live.viewer(true);
        Viewer(live)
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        self.0.viewer(false);
    }
}

/// One part of the multipart body: headers and the JPEG.
fn part(jpeg: &[u8]) -> Bytes {
    let mut out = format!(
        "--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {}\r\n\r\n",
        jpeg.len()
    )
    .into_bytes();
    out.extend_from_slice(jpeg);
    out.extend_from_slice(b"\r\n");
    Bytes::from(out)
}

/// `GET /stream.mjpeg`.
pub(super) async fn stream(State(s): State<Arc<AppState>>) -> Response {
    let Some(live) = s.live.clone() else {
        return ApiError::new(
            StatusCode::NOT_FOUND,
            "no live run here: the live view exists while `roadwatch run --http` runs",
        )
        .into_response();
    };
    // Look for a new frame twice per frame period.
    let poll = Duration::from_secs_f64(0.5 / live.max_fps()).max(Duration::from_millis(10));
    let viewer = Viewer::new(live);
    let frames = futures_util::stream::unfold((viewer, 0u64), move |(viewer, last)| async move {
        loop {
            if let Some(f) = viewer.0.frame() {
                if f.seq != last {
                    return Some((Ok::<_, Infallible>(part(&f.jpeg)), (viewer, f.seq)));
                }
            }
            tokio::time::sleep(poll).await;
        }
    });
    (
        [
            (
                header::CONTENT_TYPE,
                format!("multipart/x-mixed-replace; boundary={BOUNDARY}"),
            ),
            (header::CACHE_CONTROL, "no-cache, no-store".to_string()),
        ],
        Body::from_stream(frames),
    )
        .into_response()
}
