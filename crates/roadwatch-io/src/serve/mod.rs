//! The live page, JSON API and Prometheus metrics (feature `http`): `roadwatch run --http` serves
//! a run while it goes (from a [`LiveState`]), `roadwatch serve --db FILE` serves the runs of a
//! store (read-only, through [`SqliteReader`](crate::store::SqliteReader)).
//!
//! The server is axum on a small tokio runtime of its own thread ([`Server::start`]), so the
//! pipeline stays synchronous. Routes:
//!
//! | route | what |
//! |---|---|
//! | `/` | the page: live view, running counts per line, lane and direction, interval chart |
//! | `/stream.mjpeg` | the annotated view, `multipart/x-mixed-replace` JPEG frames (live runs only) |
//! | `/api/v1/counts?from=&to=&interval=&line=&run=` | totals and interval counts |
//! | `/api/v1/vehicles?run=` | per-vehicle rows (speed, length, class when measured) |
//! | `/api/v1/health?run=` | status, frames, fps, lag, last frame time, reconnects |
//! | `/metrics` | Prometheus text exposition |
//!
//! A server bound to a loopback address (127.0.0.0/8, `::1`) needs no token; bound anywhere else
//! it refuses to start without one ([`ServeError::TokenRequired`]). With a token, every route
//! wants it as `Authorization: Bearer TOKEN` or `?token=TOKEN` (401 otherwise).

mod api;
mod metrics;
mod page;
mod stream;

use crate::sink::LiveState;
use axum::Router;
use axum::extract::{Request, State};
use axum::http::{StatusCode, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use thiserror::Error;

/// Address `roadwatch serve` listens on unless told otherwise.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8080";

/// Environment variable holding the token when `--token` is not given.
pub const ENV_TOKEN: &str = "ROADWATCH_TOKEN";

/// Where the server listens and what it asks of clients.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// Address and port (port 0: any free port; see [`Server::local_addr`]).
    pub addr: SocketAddr,
    /// Token every request must carry; required unless `addr` is a loopback address.
    pub token: Option<String>,
}

impl ServeConfig {
    /// Checks the token rules: a non-loopback address needs a token, and a token is not empty.
    pub fn check(&self) -> Result<(), ServeError> {
        match &self.token {
            Some(t) if t.trim().is_empty() => Err(ServeError::EmptyToken),
            None if !self.addr.ip().is_loopback() => {
                Err(ServeError::TokenRequired { addr: self.addr })
            }
            _ => Ok(()),
        }
    }
}

/// What the server shows: a live run, a store, or both (a request naming `run=` reads the store).
#[derive(Debug, Clone, Default)]
pub struct ServeSources {
    /// The run going on in this process.
    pub live: Option<Arc<LiveState>>,
    /// A store file, read-only.
    pub store: Option<PathBuf>,
}

/// The server could not start.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ServeError {
    /// A non-loopback address without a token.
    #[error(
        "{addr} is not a loopback address: serving it needs a token (--token TOKEN or {ENV_TOKEN}), which every request must then carry"
    )]
    TokenRequired {
        /// The address asked for.
        addr: SocketAddr,
    },
    /// The token is empty.
    #[error("the token (--token or {ENV_TOKEN}) is empty")]
    EmptyToken,
    /// Neither a live run nor a store to show.
    #[error("nothing to serve: neither a live run nor a store")]
    NoSource,
    /// The address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The server's thread or runtime could not be started.
    #[error("cannot start the HTTP server: {0}")]
    Start(#[source] std::io::Error),
}

/// Shared by every handler.
#[derive(Debug)]
struct AppState {
    live: Option<Arc<LiveState>>,
    store: Option<PathBuf>,
    token: Option<String>,
}

/// A running server; dropping it (or [`Server::stop`]) stops it.
#[derive(Debug)]
pub struct Server {
    addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<std::io::Result<()>>>,
}

impl Server {
    /// Checks the config, binds the address (so that a busy port fails here) and serves on a
    /// thread of its own.
    pub fn start(config: &ServeConfig, sources: ServeSources) -> Result<Server, ServeError> {
        config.check()?;
        if sources.live.is_none() && sources.store.is_none() {
            return Err(ServeError::NoSource);
        }
        let bind = |source| ServeError::Bind {
            addr: config.addr,
            source,
        };
        let listener = std::net::TcpListener::bind(config.addr).map_err(bind)?;
        listener.set_nonblocking(true).map_err(bind)?;
        let addr = listener.local_addr().map_err(bind)?;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()
            .map_err(ServeError::Start)?;
        let app = router(Arc::new(AppState {
            live: sources.live,
            store: sources.store,
            token: config.token.clone(),
        }));
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let thread = std::thread::Builder::new()
            .name("roadwatch-http".into())
            .spawn(move || {
                runtime.block_on(async move {
                    let listener = tokio::net::TcpListener::from_std(listener)?;
                    let serve = std::future::IntoFuture::into_future(axum::serve(listener, app));
                    // Stopping drops the server and, with the runtime, every open connection
                    // (an MJPEG viewer never ends its request by itself).
                    match futures_util::future::select(Box::pin(serve), stopped).await {
                        futures_util::future::Either::Left((served, _)) => served,
                        futures_util::future::Either::Right(_) => Ok(()),
                    }
                })
            })
            .map_err(ServeError::Start)?;
        Ok(Server {
            addr,
            stop: Some(stop),
            thread: Some(thread),
        })
    }

    /// The address the server listens on (with the port chosen when port 0 was asked for).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops the server and waits for its thread.
    pub fn stop(mut self) -> std::io::Result<()> {
        self.shutdown()
    }

    /// Whether the server's thread has ended (it fails only if accepting connections does).
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }

    fn shutdown(&mut self) -> std::io::Result<()> {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(std::io::Error::other("the HTTP server thread panicked")),
            None => Ok(()),
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.shutdown();
    }
}

fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route("/", get(page::page))
        .route("/stream.mjpeg", get(stream::stream))
        .route("/api/v1/counts", get(api::counts))
        .route("/api/v1/vehicles", get(api::vehicles))
        .route("/api/v1/health", get(api::health))
        .route("/metrics", get(metrics::metrics))
        .fallback(not_found)
        .layer(axum::middleware::from_fn_with_state(state.clone(), auth))
        .with_state(state)
}

async fn not_found(uri: axum::http::Uri) -> Response {
    api::ApiError::new(
        StatusCode::NOT_FOUND,
        format!(
            "no route {}: the routes are /, /stream.mjpeg, /api/v1/counts, /api/v1/vehicles, /api/v1/health, /metrics",
            uri.path()
        ),
    )
    .into_response()
}

/// Lets a request through when no token is set, or when it carries the token.
async fn auth(State(s): State<Arc<AppState>>, req: Request, next: Next) -> Response {
    let Some(token) = s.token.as_deref() else {
        return next.run(req).await;
    };
    if authorized(&req, token) {
        return next.run(req).await;
    }
    let mut response = api::ApiError::new(
        StatusCode::UNAUTHORIZED,
        "this server needs a token: send `Authorization: Bearer TOKEN` or add ?token=TOKEN",
    )
    .into_response();
    response.headers_mut().insert(
        header::WWW_AUTHENTICATE,
        header::HeaderValue::from_static("Bearer"),
    );
    response
}

/// Whether the request carries `token` as a bearer token or as `?token=`.
fn authorized(req: &Request, token: &str) -> bool {
    let bearer = req
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .is_some_and(|t| same(t.trim(), token));
    bearer
        || axum::extract::Query::<Vec<(String, String)>>::try_from_uri(req.uri())
            .is_ok_and(|q| q.0.iter().any(|(k, v)| k == "token" && same(v, token)))
}

/// Compares two tokens in time independent of where they differ.
fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(addr: &str, token: Option<&str>) -> ServeConfig {
        ServeConfig {
            addr: addr.parse().unwrap(),
            token: token.map(String::from),
        }
    }

    #[test]
    fn only_loopback_goes_without_a_token() {
        assert!(config("127.0.0.1:0", None).check().is_ok());
        assert!(config("[::1]:0", None).check().is_ok());
        assert!(matches!(
            config("0.0.0.0:8080", None).check(),
            Err(ServeError::TokenRequired { .. })
        ));
        assert!(matches!(
            config("0.0.0.0:8080", Some(" ")).check(),
            Err(ServeError::EmptyToken)
        ));
        assert!(config("0.0.0.0:8080", Some("s3cret")).check().is_ok());
    }

    #[test]
    fn tokens_compare_whole() {
        assert!(same("abc", "abc"));
        assert!(!same("abc", "abd"));
        assert!(!same("abc", "abcd"));
        assert!(!same("", "a"));
    }
}
