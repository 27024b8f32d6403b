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
    /// The run was interrupted (Ctrl-C, SIGINT, SIGTERM or SIGHUP); what was processed is stored
    /// and marked incomplete.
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

/// The error's message: its context and causes joined by `: `, each printed once. Libraries often
/// put their cause in their own message as well (`file is not a database: file is not a database`);
/// a cause already said is left out.
pub fn message(err: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    collect(err, &mut parts);
    let mut out = String::new();
    for part in parts {
        let part = part.trim();
        if part.is_empty() || out.contains(part) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(part);
    }
    out
}

/// Each error of the chain on its own (a [`Tagged`] error contributes its inner chain).
fn collect(err: &anyhow::Error, parts: &mut Vec<String>) {
    for e in err.chain() {
        if let Some(t) = e.downcast_ref::<Tagged>() {
            collect(&t.inner, parts);
            // The tagged error has no source: its chain is the inner one, already collected.
            return;
        }
        parts.push(e.to_string());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context as _;

    #[derive(Debug, thiserror::Error)]
    #[error("store x.db: file is not a database")]
    struct Outer(#[source] Inner);

    #[derive(Debug, thiserror::Error)]
    #[error("file is not a database")]
    struct Inner;

    #[test]
    fn each_cause_is_printed_once() {
        let err: anyhow::Result<()> = Err(Outer(Inner)).exit(Exit::Input);
        let err = err.context("report").unwrap_err();
        assert_eq!(message(&err), "report: store x.db: file is not a database");
        assert_eq!(code_of(&err), Exit::Input);
    }

    #[test]
    fn distinct_causes_are_all_printed() {
        let err = anyhow::anyhow!("no such file").context("cannot read config file c.toml");
        assert_eq!(
            message(&err),
            "cannot read config file c.toml: no such file"
        );
    }
}
