//! `roadwatch serve --db FILE`: the page, JSON API and metrics of a store's runs; and the server
//! `roadwatch run --http ADDR` starts beside its run (see `roadwatch_io::serve`).

use crate::args::{HttpArgs, ServeArgs};
use crate::exit::Exit;
use anyhow::Result;
use roadwatch_io::sink::LiveState;
use std::sync::Arc;

/// The server of `run --http` and the live state it shows; dropping it stops the server.
pub struct LiveServer {
    /// What the run's live sink publishes into.
    pub live: Arc<LiveState>,
    #[cfg(feature = "http")]
    _server: roadwatch_io::serve::Server,
}

#[cfg(feature = "http")]
mod enabled {
    use super::*;
    use crate::exit::WithExit;
    use anyhow::Context;
    use roadwatch_io::serve::{ENV_TOKEN, ServeConfig, ServeError, ServeSources, Server};
    use std::net::SocketAddr;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::Duration;

    /// `--http ADDR` as an address; an error naming the option otherwise.
    fn address(flag: &str, addr: &str) -> Result<SocketAddr> {
        addr.trim()
            .parse::<SocketAddr>()
            .map_err(|_| {
                anyhow::anyhow!("{flag} {addr:?}: not an address and port like 127.0.0.1:8080")
            })
            .exit(Exit::Usage)
    }

    /// `--token`, else $ROADWATCH_TOKEN.
    fn token(given: &Option<String>) -> Option<String> {
        given
            .clone()
            .or_else(|| std::env::var(ENV_TOKEN).ok().filter(|t| !t.is_empty()))
    }

    /// Starts the server; token and address errors exit 2, a port that cannot be bound 4.
    fn start(flag: &str, config: &ServeConfig, sources: ServeSources) -> Result<Server> {
        let exit = |e: &ServeError| match e {
            ServeError::TokenRequired { .. } | ServeError::EmptyToken => Exit::Usage,
            _ => Exit::Output,
        };
        Server::start(config, sources)
            .map_err(|e| {
                let code = exit(&e);
                (anyhow::Error::new(e).context(flag.to_string()), code)
            })
            .or_else(|(e, code)| Err(e).exit(code))
    }

    /// The server of `run --http`, if asked for.
    pub fn start_for_run(args: &HttpArgs) -> Result<Option<LiveServer>> {
        let Some(addr) = &args.http else {
            return Ok(None);
        };
        let config = ServeConfig {
            addr: address("--http", addr)?,
            token: token(&args.token),
        };
        let live = Arc::new(LiveState::new(args.http_fps));
        let server = start(
            "--http",
            &config,
            ServeSources {
                live: Some(live.clone()),
                store: None,
            },
        )?;
        // Printed even with --quiet: it is where the page is (and which port 0 became).
        errln!("roadwatch: live page on http://{}/", server.local_addr());
        Ok(Some(LiveServer {
            live,
            _server: server,
        }))
    }

    /// `roadwatch serve`: serves until SIGINT, SIGTERM or SIGHUP.
    pub fn command(args: &ServeArgs) -> Result<Exit> {
        roadwatch_io::store::SqliteReader::open(&args.db)
            .with_context(|| "cannot serve this store (--db)")
            .exit(Exit::Input)?;
        let config = ServeConfig {
            addr: address("--http", &args.http)?,
            token: token(&args.token),
        };
        let server = start(
            "--http",
            &config,
            ServeSources {
                live: None,
                store: Some(args.db.clone()),
            },
        )?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
            .context("cannot install the signal handler")?;
        errln!(
            "roadwatch: serving {} on http://{}/ (Ctrl-C stops)",
            args.db.display(),
            server.local_addr()
        );
        while !stop.load(Ordering::SeqCst) && !server.is_finished() {
            std::thread::sleep(Duration::from_millis(200));
        }
        server
            .stop()
            .context("the HTTP server failed")
            .exit(Exit::Output)?;
        Ok(Exit::Success)
    }
}

#[cfg(feature = "http")]
pub use enabled::{command, start_for_run};

#[cfg(not(feature = "http"))]
fn no_http() -> anyhow::Error {
    use crate::exit::WithExit;
    Err::<(), _>(anyhow::anyhow!(
        "this roadwatch was built without the HTTP server (--http, serve); rebuild with --features http"
    ))
    .exit(Exit::Usage)
    .unwrap_err()
}

/// Without the `http` feature, `--http` is refused.
#[cfg(not(feature = "http"))]
pub fn start_for_run(args: &HttpArgs) -> Result<Option<LiveServer>> {
    match args.http {
        Some(_) => Err(no_http()),
        None => Ok(None),
    }
}

/// Without the `http` feature, `serve` is refused.
#[cfg(not(feature = "http"))]
pub fn command(_args: &ServeArgs) -> Result<Exit> {
    Err(no_http())
}
