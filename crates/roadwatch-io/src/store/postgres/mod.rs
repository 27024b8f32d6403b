//! The PostgreSQL store (`--db postgres://user@host/db`, feature `postgres`): the tables and
//! views of the SQLite store in a PostgreSQL database, for many workers writing one database.
//!
//! - [`schema`]: the DDL ([`PG_SCHEMA_SQL`], [`PG_MEASURES_SQL`]), the type mapping, the keys.
//! - [`writer`]: [`PgWriter`], the [`Sink`](crate::sink::Sink) that appends runs, retrying a
//!   dropped connection without losing or duplicating rows.
//! - [`PgReader`]: the read-back the tests and the queue use ([`PgReader::run_rows`] gives the
//!   same text as [`SqliteReader::run_rows`](crate::store::SqliteReader::run_rows), so that one
//!   run written to both stores can be compared row for row).
//!
//! - [`copy_run_to_sqlite`]: a run copied into an SQLite store of the same schema, for whatever
//!   reads SQLite (`roadwatch report`, `serve --db`).
//! - `tls`: TLS with libpq's `sslmode` (`disable`, `prefer` (default), `require`,
//!   `verify-ca`, `verify-full`) and `sslrootcert`. A Unix socket
//!   (`postgresql:///roadwatch?host=/run/postgresql`) is never encrypted.
//!
//! The URL's password, if any, is never printed.

mod export;
pub mod schema;
mod tls;
pub mod writer;
mod zones;

pub use export::copy_run_to_sqlite;
pub use schema::{PG_EXTRA_SQL, PG_LIVE_SQL, PG_MEASURES_SQL, PG_ONLY, PG_SCHEMA_SQL};
pub use writer::{DEFAULT_RECONNECT_TIMEOUT_MS, PgConfig, PgWriter};

use self::tls::PgTarget;
use crate::sink::{RunStatus, SinkError};
use crate::store::RunRow;
use std::time::{Duration, Instant};

/// Whether `db` names a PostgreSQL database (`postgres://` or `postgresql://`) rather than an
/// SQLite file.
pub fn is_postgres_url(db: &str) -> bool {
    let lower = db.get(..13).unwrap_or(db).to_ascii_lowercase();
    lower.starts_with("postgres://") || lower.starts_with("postgresql://")
}

/// `url` with its password (in the authority or a `password=` parameter) replaced by `***`.
pub fn redact(url: &str) -> String {
    let mut out = url.to_string();
    if let Some(scheme) = out.find("://") {
        let rest = scheme + 3;
        let end = out[rest..].find(['/', '?']).map_or(out.len(), |i| rest + i);
        if let Some(at) = out[rest..end].rfind('@') {
            if let Some(colon) = out[rest..rest + at].find(':') {
                out.replace_range(rest + colon + 1..rest + at, "***");
            }
        }
    }
    if let Some(p) = out.find("password=") {
        let start = p + "password=".len();
        let end = out[start..].find('&').map_or(out.len(), |i| start + i);
        out.replace_range(start..end, "***");
    }
    out
}

/// `u64` as a `BIGINT` (values above `i64::MAX` cannot occur in a run: saturated).
pub(crate) fn big(v: u64) -> i64 {
    i64::try_from(v).unwrap_or(i64::MAX)
}

/// Whether an error means the connection (not the statement) failed: the transaction is worth
/// sending again on a new connection. Also serialisation failures and deadlocks, which the
/// server asks to retry.
pub fn is_transient(e: &postgres::Error) -> bool {
    if e.is_closed() {
        return true;
    }
    if let Some(db) = e.as_db_error() {
        let code = db.code().code();
        return code.starts_with("08")
            || matches!(code, "57P01" | "57P02" | "57P03" | "40001" | "40P01");
    }
    // No server error: the socket failed, the connect failed or timed out.
    std::error::Error::source(e).is_some_and(|s| s.is::<std::io::Error>())
        || e.to_string().contains("connection")
}

/// A connection to the store, opened again when it drops.
pub(crate) struct PgConn {
    target: PgTarget,
    /// The URL as messages show it (no password).
    pub(crate) shown: String,
    client: Option<postgres::Client>,
    retry_for: Duration,
    /// Connections made again after one was lost.
    pub(crate) reconnects: u64,
    /// Tests: every transaction is committed, then sent again in full (as after a `COMMIT`
    /// whose reply was lost), to check that each write is idempotent.
    #[cfg(test)]
    pub(crate) resend_every_transaction: bool,
}

impl PgConn {
    /// Parses `url` and connects (retrying a connection refused for `retry_ms`).
    pub(crate) fn new(url: &str, retry_ms: u32) -> Result<Self, SinkError> {
        let shown = redact(url);
        let mut target = PgTarget::parse(url).map_err(|e| e.into_sink_error(&shown))?;
        let config = &mut target.config;
        if config.get_application_name().is_none() {
            config.application_name("roadwatch");
        }
        if config.get_connect_timeout().is_none() {
            config.connect_timeout(Duration::from_secs(10));
        }
        let mut conn = PgConn {
            target,
            shown,
            client: None,
            retry_for: Duration::from_millis(u64::from(retry_ms)),
            reconnects: 0,
            #[cfg(test)]
            resend_every_transaction: false,
        };
        conn.transact(|_| Ok(()))?;
        conn.reconnects = 0;
        Ok(conn)
    }

    fn error(&self, source: postgres::Error) -> SinkError {
        SinkError::Postgres {
            url: self.shown.clone(),
            source,
        }
    }

    /// Creates or checks the schema (see [`schema`]).
    pub(crate) fn ensure_schema(&mut self) -> Result<(), SinkError> {
        match self.transact_client(schema::ensure_schema)? {
            Ok(()) => Ok(()),
            Err(message) => Err(SinkError::Schema {
                path: self.shown.clone().into(),
                message,
            }),
        }
    }

    /// Runs `op` in one transaction and commits it; if the connection fails on the way, opens a
    /// new one and runs `op` again (so `op` must be idempotent), for up to the retry time.
    pub(crate) fn transact<T>(
        &mut self,
        mut op: impl FnMut(&mut postgres::Transaction<'_>) -> Result<T, postgres::Error>,
    ) -> Result<T, SinkError> {
        #[cfg(test)]
        let sends = if self.resend_every_transaction { 2 } else { 1 };
        #[cfg(not(test))]
        let sends = 1;
        self.transact_client(|client| {
            let mut tx = client.transaction()?;
            let mut value = op(&mut tx)?;
            tx.commit()?;
            for _ in 1..sends {
                let mut tx = client.transaction()?;
                value = op(&mut tx)?;
                tx.commit()?;
            }
            Ok(value)
        })
    }

    /// Runs `op` on the client, on a new connection if the connection fails (see
    /// [`PgConn::transact`]).
    pub(crate) fn transact_client<T>(
        &mut self,
        mut op: impl FnMut(&mut postgres::Client) -> Result<T, postgres::Error>,
    ) -> Result<T, SinkError> {
        let deadline = Instant::now() + self.retry_for;
        let mut pause = Duration::from_millis(50);
        loop {
            let result = match self.client.as_mut() {
                Some(client) => op(client),
                None => match self.target.connect() {
                    Ok(client) => op(self.client.insert(client)),
                    Err(e) => Err(e),
                },
            };
            match result {
                Ok(v) => return Ok(v),
                Err(e) => {
                    let lost = self.client.as_ref().is_none_or(|c| c.is_closed());
                    if !(is_transient(&e) || lost) || Instant::now() >= deadline {
                        self.client = self.client.take().filter(|c| !c.is_closed());
                        return Err(self.error(e));
                    }
                    if lost || self.client.is_some() {
                        self.reconnects += 1;
                    }
                    self.client = None;
                    std::thread::sleep(pause);
                    pause = (pause * 2).min(Duration::from_secs(2));
                }
            }
        }
    }
}

/// Reads runs back from a PostgreSQL store.
pub struct PgReader {
    client: postgres::Client,
    shown: String,
}

impl std::fmt::Debug for PgReader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PgReader").field("db", &self.shown).finish()
    }
}

impl PgReader {
    /// Connects to the store at `url`.
    pub fn open(url: &str) -> Result<Self, SinkError> {
        let shown = redact(url);
        let err = |source| SinkError::Postgres {
            url: shown.clone(),
            source,
        };
        let client = PgTarget::parse(url)
            .map_err(|e| e.into_sink_error(&shown))?
            .connect()
            .map_err(err)?;
        Ok(PgReader { client, shown })
    }

    /// The underlying client, for ad-hoc queries.
    pub fn client(&mut self) -> &mut postgres::Client {
        &mut self.client
    }

    fn error(&self, source: postgres::Error) -> SinkError {
        SinkError::Postgres {
            url: self.shown.clone(),
            source,
        }
    }

    /// Every run, by id.
    pub fn runs(&mut self) -> Result<Vec<RunRow>, SinkError> {
        let rows = self
            .client
            .query(
                "SELECT id, input, config_json, version, started_at, ended_at, status, frames,
                        skipped_frames, width, height, fps, error FROM runs ORDER BY id",
                &[],
            )
            .map_err(|e| self.error(e))?;
        let n = |v: i64| u64::try_from(v).unwrap_or(0);
        Ok(rows
            .iter()
            .map(|r| RunRow {
                id: r.get(0),
                input: r.get(1),
                config_json: r.get(2),
                version: r.get(3),
                started_at: r.get(4),
                ended_at: r.get(5),
                status: RunStatus::parse(r.get(6)).unwrap_or(RunStatus::Incomplete),
                frames: n(r.get(7)),
                skipped_frames: n(r.get(8)),
                width: u32::try_from(r.get::<_, i64>(9)).unwrap_or(0),
                height: u32::try_from(r.get::<_, i64>(10)).unwrap_or(0),
                fps: r.get(11),
                error: r.get(12),
            })
            .collect())
    }

    /// Every row a run has in the per-frame tables, one line of text each, exactly as
    /// [`SqliteReader::run_rows`](crate::store::SqliteReader::run_rows) writes them (each cell
    /// as SQLite's value: `BIGINT` and `BOOLEAN` as `Integer`, `DOUBLE PRECISION` as `Real`,
    /// `TEXT` as `Text`), so that the two stores' rows of one run compare equal.
    pub fn run_rows(&mut self, run_id: i64) -> Result<Vec<String>, SinkError> {
        let mut out = Vec::new();
        for (table, order) in crate::store::reader::RUN_ROW_TABLES {
            out.extend(self.rows(table, order, run_id)?);
        }
        Ok(out)
    }

    /// Every row a run has in the tables of its gaps, traffic measures and zones, exactly as
    /// [`SqliteReader::measure_rows`](crate::store::SqliteReader::measure_rows) writes them.
    pub fn measure_rows(&mut self, run_id: i64) -> Result<Vec<String>, SinkError> {
        let mut out = Vec::new();
        for table in crate::store::reader::MEASURE_ROW_TABLES {
            let mut rows = self.rows(table, "run_id", run_id)?;
            rows.sort();
            out.extend(rows);
        }
        Ok(out)
    }

    /// The rows of run `run_id` in `table` (any table with a `run_id` first column, e.g. the
    /// measure tables), ordered by `order`, as [`PgReader::run_rows`] writes them.
    pub fn rows(
        &mut self,
        table: &str,
        order: &str,
        run_id: i64,
    ) -> Result<Vec<String>, SinkError> {
        use postgres::types::Type;
        use rusqlite::types::ValueRef;
        let mut out = Vec::new();
        {
            let rows = self
                .client
                .query(
                    &format!("SELECT * FROM {table} WHERE run_id = $1 ORDER BY {order}"),
                    &[&run_id],
                )
                .map_err(|e| self.error(e))?;
            for row in rows {
                let mut cells = Vec::new();
                for (i, col) in row.columns().iter().enumerate().skip(1) {
                    let t = col.type_();
                    let cell = if *t == Type::INT8 {
                        row.get::<_, Option<i64>>(i)
                            .map(|v| format!("{:?}", ValueRef::Integer(v)))
                    } else if *t == Type::BOOL {
                        row.get::<_, Option<bool>>(i)
                            .map(|v| format!("{:?}", ValueRef::Integer(i64::from(v))))
                    } else if *t == Type::FLOAT8 {
                        row.get::<_, Option<f64>>(i)
                            .map(|v| format!("{:?}", ValueRef::Real(v)))
                    } else {
                        row.get::<_, Option<String>>(i)
                            .map(|v| format!("{:?}", ValueRef::Text(v.as_bytes())))
                    };
                    cells.push(cell.unwrap_or_else(|| format!("{:?}", ValueRef::Null)));
                }
                out.push(format!("{table}: {}", cells.join(",")));
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod url_tests {
    use super::*;

    #[test]
    fn urls_are_recognised_and_passwords_hidden() {
        assert!(is_postgres_url("postgres://u@h/db"));
        assert!(is_postgres_url("PostgreSQL://u@h/db"));
        assert!(!is_postgres_url("out/roadwatch.db"));
        assert!(!is_postgres_url("postgres"));
        assert_eq!(
            redact("postgres://u:secret@h:5432/db"),
            "postgres://u:***@h:5432/db"
        );
        assert_eq!(redact("postgres://u@h/db"), "postgres://u@h/db");
        assert_eq!(
            redact("postgresql:///db?user=u&password=secret&host=/tmp"),
            "postgresql:///db?user=u&password=***&host=/tmp"
        );
    }
}
