//! The job queue of recorded files (`roadwatch queue add`, `roadwatch worker --queue`): a table
//! `jobs` in the PostgreSQL store, claimed with `SELECT ... FOR UPDATE SKIP LOCKED` under a
//! lease that the worker renews while it works.
//!
//! | column | meaning |
//! | --- | --- |
//! | `id` | job id, in order of enqueueing |
//! | `input` | the file to process, as the workers see it |
//! | `config` | path of the config file (TOML), `NULL` for the defaults |
//! | `status` | `queued`, `running`, `done` (its run is complete), `failed` (its run failed on the input, or the job's lease expired on every one of `--max-attempts` claims: `error` says why) |
//! | `lease_until` | while `running`: the worker holds the job until then; after it, another may take it |
//! | `worker` | who holds or last held the job |
//! | `attempts` | claims so far; a claim is fenced by `(id, worker, attempts)` |
//! | `run_id` | the run of the last claim (`runs.id`) |
//! | `error` | why the job failed |
//!
//! A job whose worker died (its lease expired) is claimed again by another worker; that claim
//! marks the dead worker's run (still `incomplete`) as superseded in `runs.error`. A run is
//! completed only in the transaction that completes its job, and only while its worker still
//! holds the job (the fence): so each job ends with exactly one complete run, even if a worker
//! thought dead comes back.

/// A claim of one job: what a worker writes under (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobFence {
    /// The job's id.
    pub job_id: i64,
    /// The worker that claimed it.
    pub worker: String,
    /// The claim's number (`jobs.attempts` after the claim).
    pub attempt: i32,
}

/// Claims of one job a worker makes by default before the job is failed (`worker --max-attempts`).
pub const DEFAULT_MAX_ATTEMPTS: i32 = 3;

/// The error of a job (and of its last run) whose lease expired `attempts` times: every worker
/// that took it died or hung.
pub fn gave_up_message(attempts: i32) -> String {
    format!(
        "gave up after {attempts} attempts: the lease of every worker that took this job expired \
         (its input may crash or hang the worker)"
    )
}

/// The message of a run whose job was taken over by another worker.
pub fn superseded_message(fence: Option<&JobFence>) -> String {
    match fence {
        Some(f) => format!(
            "superseded: job {} was taken over by another worker after the lease of {} \
             (attempt {}) expired",
            f.job_id, f.worker, f.attempt
        ),
        None => "superseded".to_string(),
    }
}

#[cfg(feature = "postgres")]
mod pg;
#[cfg(feature = "postgres")]
pub use pg::*;
