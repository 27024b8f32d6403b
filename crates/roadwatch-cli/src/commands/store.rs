//! Opening the store `--db` names, by its scheme: `postgres://` / `postgresql://` is the
//! PostgreSQL store (feature `postgres`), anything else an SQLite file.

use crate::exit::{Exit, WithExit};
use anyhow::Result;
use roadwatch::measures::MeasureContext;
use roadwatch::zones::ZoneContext;
use roadwatch_io::queue::JobFence;
use roadwatch_io::sink::{Sink, SqliteWriter};
use roadwatch_io::store::Retention;
use std::path::{Path, PathBuf};

/// Whether `db` names a PostgreSQL database.
pub fn is_postgres(db: &Path) -> bool {
    db.to_str().is_some_and(|s| {
        let lower = s.get(..13).unwrap_or(s).to_ascii_lowercase();
        lower.starts_with("postgres://") || lower.starts_with("postgresql://")
    })
}

/// `db` as the summary shows it: a PostgreSQL URL without its password.
pub fn shown(db: &Path) -> PathBuf {
    #[cfg(feature = "postgres")]
    if let (true, Some(url)) = (is_postgres(db), db.to_str()) {
        return PathBuf::from(roadwatch_io::store::postgres::redact(url));
    }
    db.to_path_buf()
}

/// The store sink for `db`, storing the run's measures and its zones' visits and movements too,
/// and keeping the per-frame rows for `retention`; `job` ties the run to a claimed job of the
/// queue (PostgreSQL only).
pub fn open_store(
    db: &Path,
    measures: MeasureContext,
    zones: Option<ZoneContext>,
    retention: Retention,
    job: Option<&JobFence>,
) -> Result<Box<dyn Sink>> {
    if is_postgres(db) {
        return open_postgres(db, measures, zones, retention, job);
    }
    if job.is_some() {
        return Err(anyhow::anyhow!(
            "the job queue needs a PostgreSQL store (--db postgres://...)"
        ))
        .exit(Exit::Usage);
    }
    Ok(Box::new(
        SqliteWriter::create(db)
            .exit(Exit::Output)?
            .with_measures(measures)
            .with_zones(zones)
            .with_retention(retention),
    ))
}

#[cfg(feature = "postgres")]
fn open_postgres(
    db: &Path,
    measures: MeasureContext,
    zones: Option<ZoneContext>,
    retention: Retention,
    job: Option<&JobFence>,
) -> Result<Box<dyn Sink>> {
    use roadwatch_io::store::postgres::PgWriter;
    let url = db.to_str().unwrap_or_default();
    let mut store = PgWriter::create(url)
        .exit(Exit::Output)?
        .with_measures(measures)
        .with_zones(zones)
        .with_retention(retention);
    if let Some(job) = job {
        store = store.with_job(job.clone());
    }
    Ok(Box::new(store))
}

#[cfg(not(feature = "postgres"))]
fn open_postgres(
    _db: &Path,
    _measures: MeasureContext,
    _zones: Option<ZoneContext>,
    _retention: Retention,
    _job: Option<&JobFence>,
) -> Result<Box<dyn Sink>> {
    Err(anyhow::anyhow!(
        "this roadwatch was built without PostgreSQL support (--db postgres://...); rebuild with --features postgres"
    ))
    .exit(Exit::Usage)
}
