//! `roadwatch queue`: the job queue of recorded files in a PostgreSQL store
//! (`roadwatch_io::queue`): `add` enqueues files, `status` lists the jobs.

use crate::args::QueueCommand;
use crate::exit::{Exit, WithExit};
use anyhow::Result;

/// `roadwatch queue` entry point.
pub fn command(cmd: &QueueCommand) -> Result<Exit> {
    imp::command(cmd)
}

#[cfg(not(feature = "postgres"))]
mod imp {
    use super::*;
    pub fn command(_cmd: &QueueCommand) -> Result<Exit> {
        Err(anyhow::anyhow!(
            "this roadwatch was built without PostgreSQL support (queue); rebuild with --features postgres"
        ))
        .exit(Exit::Usage)
    }
}

#[cfg(feature = "postgres")]
mod imp {
    use super::*;
    use roadwatch_io::queue::Queue;
    use std::path::Path;

    fn open(db: &Path) -> Result<Queue> {
        let url = db
            .to_str()
            .filter(|_| crate::commands::store::is_postgres(db))
            .ok_or_else(|| {
                anyhow::anyhow!(
                    "--db must be a PostgreSQL URL (postgres://...): the queue lives there"
                )
            })
            .exit(Exit::Usage)?;
        Queue::open(url, 10_000).exit(Exit::Output)
    }

    /// A local path made absolute (workers may run elsewhere); anything else (a URL) as given.
    fn absolute(p: &str) -> String {
        std::fs::canonicalize(p)
            .ok()
            .and_then(|a| a.to_str().map(str::to_string))
            .unwrap_or_else(|| p.to_string())
    }

    pub fn command(cmd: &QueueCommand) -> Result<Exit> {
        match cmd {
            QueueCommand::Add { db, config, files } => {
                let config = match config {
                    Some(c) => {
                        // Checked now, so that a bad config fails here, not in every worker.
                        crate::config_file::load(Some(c))?;
                        Some(absolute(&c.to_string_lossy()))
                    }
                    None => None,
                };
                let inputs: Vec<String> = files.iter().map(|f| absolute(f)).collect();
                let ids = open(db)?
                    .add(&inputs, config.as_deref())
                    .exit(Exit::Output)?;
                for (id, input) in ids.iter().zip(&inputs) {
                    outln!("job {id}: {input}");
                }
                Ok(Exit::Success)
            }
            QueueCommand::Status { db } => {
                let jobs = open(db)?.jobs().exit(Exit::Output)?;
                outln!(
                    "{:>6}  {:<8}  {:>8}  {:>6}  {:<20}  input",
                    "job",
                    "status",
                    "attempts",
                    "run",
                    "worker"
                );
                for j in jobs {
                    outln!(
                        "{:>6}  {:<8}  {:>8}  {:>6}  {:<20}  {}",
                        j.id,
                        j.status,
                        j.attempts,
                        j.run_id.map_or("-".to_string(), |r| r.to_string()),
                        j.worker.as_deref().unwrap_or("-"),
                        j.input
                    );
                    if let Some(error) = &j.error {
                        outln!("{:>6}  error: {error}", "");
                    }
                }
                Ok(Exit::Success)
            }
        }
    }
}
