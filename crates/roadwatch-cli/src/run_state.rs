//! Whether the run a report or an evaluation reads finished its input: a run interrupted, failed
//! or killed holds only part of it, and every figure made from it says so (a warning on stderr,
//! `run_status` in JSON output).

use roadwatch_io::store::RunRow;
use std::path::Path;

/// How a run ended, as far as its outputs tell.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunState {
    /// `complete`, `incomplete` or `unknown` (an output folder without `summary.json`).
    pub status: &'static str,
    /// What the warning says, `None` for a complete run.
    pub warning: Option<String>,
}

impl RunState {
    /// The state of a stored run.
    pub fn of_row(db: &Path, run: &RunRow) -> Self {
        if run.status == roadwatch_io::sink::RunStatus::Complete {
            return RunState::complete();
        }
        let why = run.error.as_deref().map_or_else(
            || "interrupted or killed".to_string(),
            |e| format!("stopped by an error: {e}"),
        );
        RunState {
            status: "incomplete",
            warning: Some(format!(
                "run {} in {} is incomplete ({why}); its figures cover only the {} frames stored",
                run.id,
                db.display(),
                run.frames
            )),
        }
    }

    /// The state of the run whose output folder is `dir`, from its `summary.json`.
    pub fn of_folder(dir: &Path) -> Self {
        let path = dir.join("summary.json");
        let summary = std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
        let Some(summary) = summary else {
            return RunState {
                status: "unknown",
                warning: Some(format!(
                    "{} has no readable summary.json: the run may not have finished",
                    dir.display()
                )),
            };
        };
        if summary["status"] == "complete" {
            return RunState::complete();
        }
        let frames = summary["frames"].as_u64().unwrap_or(0);
        let why = summary["error"].as_str().map_or_else(
            || "interrupted".to_string(),
            |e| format!("stopped by an error: {e}"),
        );
        RunState {
            status: "incomplete",
            warning: Some(format!(
                "the run in {} is incomplete ({why}); its figures cover only the {frames} frames processed",
                dir.display()
            )),
        }
    }

    /// The state of the run that wrote `file` (a run's `tracks_mot.txt`, its `masks/` folder),
    /// when a `summary.json` beside it or one level up says; `None` for files of other origins.
    pub fn of_output(file: &Path) -> Option<Self> {
        file.ancestors()
            .skip(1)
            .take(2)
            .find(|dir| dir.join("summary.json").is_file())
            .map(RunState::of_folder)
    }

    fn complete() -> Self {
        RunState {
            status: "complete",
            warning: None,
        }
    }

    /// Prints the warning, if any, on stderr.
    pub fn warn(&self) {
        if let Some(w) = &self.warning {
            errln!("roadwatch: warning: {w}");
        }
    }
}
