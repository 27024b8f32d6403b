//! The SQLite store: roadwatch's default output.
//!
//! One file holds any number of runs. The store writes in WAL mode (`journal_mode=WAL`,
//! `synchronous=NORMAL`) and groups frames into transactions of
//! [`SqliteConfig::batch_frames`] frames, so a run killed at any moment (even by `SIGKILL`)
//! leaves a valid database holding every frame up to its last committed batch. The `runs` row is
//! written with status `incomplete` in [`Sink::begin`](crate::sink::Sink::begin) and committed
//! at once; [`Sink::finish`](crate::sink::Sink::finish) sets the final status. The database can
//! be read while a run is writing it (WAL readers do not block the writer).
//!
//! Several writers (processes or connections) may append runs to one file at once: each batch is
//! kept in memory and written in one short `BEGIN IMMEDIATE` transaction, a writer waits up to
//! [`SqliteConfig::busy_timeout_ms`] ([`DEFAULT_BUSY_TIMEOUT_MS`], 30 s) for another's lock, and
//! the steps SQLite's busy handler does not cover (switching to WAL, creating the schema while
//! another process does) are retried for as long.
//!
//! A file is checked before anything is written to it: it must be empty or carry
//! [`APPLICATION_ID`] and a known [`SCHEMA_VERSION`] (see [`schema`] for the rules, including the
//! adoption of stores written before the id existed). Anything else is refused untouched.
//!
//! - [`schema`]: the DDL ([`SCHEMA_SQL`]), its version ([`SCHEMA_VERSION`]), the file's id
//!   ([`APPLICATION_ID`]), which files are written, and example queries.
//! - [`writer`]: [`SqliteWriter`], the [`Sink`](crate::sink::Sink) that appends runs.
//! - [`reader`]: [`SqliteReader`], opened read-only, with its own error type [`ReadError`];
//!   its measures queries (vehicles, spot speeds, intervals, OD movements) are in
//!   `measures_reader.rs`.

mod measures;
mod measures_reader;
#[cfg(feature = "postgres")]
pub mod postgres;
pub mod reader;
pub mod schema;
pub mod writer;
mod zones;

pub use measures_reader::{OdMovement, SpotSpeedRow, StoredInterval, VehicleRow};
pub use reader::{IntervalCount, ReadError, RunRow, SqliteReader, TotalCount, TrackPoint};
pub use schema::{APPLICATION_ID, LIVE_SQL, MEASURES_SQL, SCHEMA_SQL, SCHEMA_VERSION};
pub use writer::{
    DEFAULT_BATCH_FRAMES, DEFAULT_BUSY_TIMEOUT_MS, DEFAULT_LIVE_RETENTION_S, MAX_BATCH_FRAMES,
    Retention, SqliteConfig, SqliteWriter,
};

#[cfg(test)]
mod tests;
