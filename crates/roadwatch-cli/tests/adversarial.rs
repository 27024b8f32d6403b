//! The adversarial suite (issue 13): the real binary on hostile configs, truth files, paths and
//! signals. Each case asserts the exit code, a part of the message and, where there is one, the
//! state of the database; each runs under a timeout, so a hang fails instead of stalling CI.

#[path = "adversarial/harness.rs"]
mod harness;

#[path = "adversarial/configs.rs"]
mod configs;

#[path = "adversarial/truth.rs"]
mod truth;

#[path = "adversarial/paths.rs"]
mod paths;

#[path = "adversarial/signals.rs"]
mod signals;

#[path = "adversarial/pipes.rs"]
mod pipes;
