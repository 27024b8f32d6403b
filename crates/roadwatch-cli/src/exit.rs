//! Exit codes, one per kind of failure, so scripts can tell them apart.

use std::process::ExitCode;

/// What the process reports to its caller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// Everything worked.
    Success = 0,
    /// An unexpected failure.
    Failure = 1,
    /// Bad command line or config file.
    Usage = 2,
    /// The input could not be read or decoded.
    Input = 3,
    /// An output could not be written.
    Output = 4,
    /// The run finished, but some frames were corrupt and skipped.
    SkippedFrames = 5,
    /// The run was interrupted (Ctrl-C); what was processed is stored and marked incomplete.
    Interrupted = 130,
}

impl From<Exit> for ExitCode {
    fn from(e: Exit) -> Self {
        ExitCode::from(e as u8)
    }
}

/// An error tagged with the exit code it should produce.
#[derive(Debug, thiserror::Error)]
#[error("{inner:#}")]
pub struct Tagged {
    pub exit: Exit,
    /// The error itself (not an error `source`: its chain is printed by this error's Display).
    pub inner: anyhow::Error,
}

/// Extension to tag a result with an exit code.
pub trait WithExit<T> {
    fn exit(self, exit: Exit) -> anyhow::Result<T>;
}

impl<T, E: Into<anyhow::Error>> WithExit<T> for Result<T, E> {
    fn exit(self, exit: Exit) -> anyhow::Result<T> {
        self.map_err(|e| {
            anyhow::Error::new(Tagged {
                exit,
                inner: e.into(),
            })
        })
    }
}

/// The exit code for an error: the tag if there is one, otherwise [`Exit::Failure`].
pub fn code_of(err: &anyhow::Error) -> Exit {
    if is_broken_pipe(err) {
        return Exit::Success;
    }
    err.chain()
        .find_map(|e| e.downcast_ref::<Tagged>())
        .map(|t| t.exit)
        .unwrap_or(Exit::Failure)
}

/// A closed stdout (`roadwatch ... | head`) is not an error.
pub fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
