//! The job queue's attempt cap: a job whose lease expires on every claim (its workers die or
//! hang on it) is failed after `max_attempts` claims instead of being taken forever, and the
//! queue then counts it as finished. Starts its own PostgreSQL server
//! (`roadwatch_testkit::pg_server`); without PostgreSQL it skips, under `CI=true` it fails.
#![cfg(feature = "postgres")]

use roadwatch_io::queue::{Queue, gave_up_message};
use roadwatch_testkit::pg_server;
use std::time::Duration;

/// A lease that expires at once, as if the worker died right after claiming.
const LEASE: Duration = Duration::from_millis(20);

fn expire() {
    std::thread::sleep(Duration::from_millis(120));
}

#[test]
fn a_job_whose_workers_all_die_is_failed_after_the_attempt_cap() {
    let Some(server) =
        pg_server::require("a_job_whose_workers_all_die_is_failed_after_the_attempt_cap")
    else {
        return;
    };
    let url = server.create_db("attempts");
    let mut queue = Queue::open(&url, 10_000).unwrap();
    let ids = queue
        .add(&["poison.mp4".to_string(), "fine.mp4".to_string()], None)
        .unwrap();
    assert_eq!(ids.len(), 2);

    // Three workers take the first job in turn and each dies (its lease expires).
    for (attempt, worker) in [(1, "w1"), (2, "w2"), (3, "w3")] {
        let job = queue.claim(worker, LEASE, 3).unwrap().expect("a job");
        assert_eq!(job.input, "poison.mp4");
        assert_eq!(job.fence.attempt, attempt);
        expire();
    }
    // The fourth look fails the first job and takes the second instead.
    let job = queue
        .claim("w4", Duration::from_secs(60), 3)
        .unwrap()
        .expect("the next job");
    assert_eq!(job.input, "fine.mp4");
    assert_eq!(job.fence.attempt, 1);

    let jobs = queue.jobs().unwrap();
    assert_eq!(jobs[0].status, "failed");
    assert_eq!(jobs[0].attempts, 3);
    assert_eq!(jobs[0].error.as_deref(), Some(gave_up_message(3).as_str()));
    assert_eq!(jobs[1].status, "running");
    // Only the held job is still pending: a worker with --until-done stops after it.
    assert_eq!(queue.pending().unwrap(), 1);
    // The failed job is never handed out again.
    assert!(queue.claim("w5", LEASE, 3).unwrap().is_none());
}

#[test]
fn a_job_under_the_cap_is_taken_over_as_before() {
    let Some(server) = pg_server::require("a_job_under_the_cap_is_taken_over_as_before") else {
        return;
    };
    let url = server.create_db("takeover");
    let mut queue = Queue::open(&url, 10_000).unwrap();
    queue.add(&["a.mp4".to_string()], None).unwrap();
    let first = queue.claim("w1", LEASE, 2).unwrap().expect("a job");
    expire();
    let second = queue.claim("w2", LEASE, 2).unwrap().expect("taken over");
    assert_eq!((first.fence.attempt, second.fence.attempt), (1, 2));
    expire();
    // A held lease is not taken, whatever the cap.
    let mut held = Queue::open(&url, 10_000).unwrap();
    let third = held.claim("w3", Duration::from_secs(60), 5).unwrap();
    assert!(
        third.is_some(),
        "the expired claim of w2 is under a cap of 5"
    );
    assert!(held.claim("w4", LEASE, 5).unwrap().is_none(), "w3 holds it");
}
