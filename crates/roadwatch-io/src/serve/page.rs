//! `/`: the live page, one self-contained HTML file (inline CSS and vanilla JavaScript, nothing
//! fetched from elsewhere). It polls `/api/v1/health` and `/api/v1/counts` every second, draws
//! the counts table and the interval chart (inline SVG), and shows `/stream.mjpeg` when the
//! server has a live run. Page parameters: `?interval=SECONDS` (chart intervals, default 60),
//! `?token=TOKEN` (passed on to every request), `?stream=0` (no live view).

use axum::http::header;
use axum::response::{IntoResponse, Response};

/// The page.
pub const PAGE_HTML: &str = include_str!("page.html");

/// `GET /`.
pub(super) async fn page() -> Response {
    (
        [
            (header::CONTENT_TYPE, "text/html; charset=utf-8"),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        PAGE_HTML,
    )
        .into_response()
}

#[cfg(test)]
mod tests {
    use super::PAGE_HTML;

    #[test]
    fn the_page_loads_nothing_from_elsewhere() {
        for bad in [
            "src=\"http",
            "href=\"http",
            "<link",
            "<script src",
            "@import",
            "url(http",
        ] {
            assert!(!PAGE_HTML.contains(bad), "the page names {bad}");
        }
        for id in [
            "id=\"total-count\"",
            "id=\"counts\"",
            "id=\"chart\"",
            "id=\"stream\"",
        ] {
            assert!(PAGE_HTML.contains(id), "the page lacks {id}");
        }
    }
}
