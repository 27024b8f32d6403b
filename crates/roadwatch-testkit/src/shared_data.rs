//! Where the tests find the real data they need: `../shared/data` beside the repository (CDnet
//! highway frames, the MP4s and the AVI made from them, SBI, the webcam clips; its `README.md`
//! names the public source of each), or the folder named by [`ENV_ROOT`].
//!
//! A test asks for the file or folder it needs with [`require`]: on a fresh clone without the data
//! it is skipped with a message naming the missing path and where to get it; under `CI=true` (CI
//! always has the data) the absence fails the test instead.
//!
//! ```no_run
//! let Some(highway) = roadwatch_testkit::shared_data::require("my_test", "cdnet/highway") else {
//!     return;
//! };
//! assert!(highway.join("input/in000001.jpg").is_file());
//! ```

use std::io::Write;
use std::path::{Path, PathBuf};

/// Environment variable that overrides the data folder (tests only: e.g.
/// `ROADWATCH_SHARED_DATA=/nonexistent cargo test` runs the suite as on a clone without the data).
pub const ENV_ROOT: &str = "ROADWATCH_SHARED_DATA";

/// The data folder: [`ENV_ROOT`] when set, otherwise `../shared/data` relative to the repository
/// root. The folder need not exist.
pub fn root() -> PathBuf {
    if let Some(dir) = std::env::var_os(ENV_ROOT) {
        return PathBuf::from(dir);
    }
    // This crate sits in `REPO/crates/roadwatch-testkit`; the data in `REPO/../shared/data`.
    let beside = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../..");
    std::fs::canonicalize(&beside)
        .unwrap_or(beside)
        .join("shared/data")
}

/// `relative` (a path inside the data folder, e.g. `cdnet/highway` or `video/highway_high.mp4`)
/// when it exists. When it does not, prints `skipped TEST: PATH is absent (...)` and returns
/// `None`, so that the test can return early; under `CI=true` it panics instead, because CI
/// always has the data.
///
/// The message is written to the process's stderr directly (not through the test harness's
/// capture), so that a skip shows in a plain `cargo test` run.
pub fn require(test: &str, relative: &str) -> Option<PathBuf> {
    let path = root().join(relative);
    if path.exists() {
        return Some(path);
    }
    let source = source_of(relative);
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!(
            "{test}: {} is absent, and CI=true: CI must have the shared data ({source}; \
             {ENV_ROOT} overrides its folder)",
            path.display()
        );
    }
    let _ = writeln!(
        std::io::stderr().lock(),
        "skipped {test}: {} is absent ({source}; set {ENV_ROOT} to the data folder if it is \
         elsewhere)",
        path.display()
    );
    None
}

/// Where the data under `relative` comes from (`../shared/data/README.md` has the details).
fn source_of(relative: &str) -> &'static str {
    let r = relative.trim_start_matches("./");
    if r.starts_with("cdnet") {
        "the `highway` sequence of CDnet 2014, baseline category, from changedetection.net, \
         see shared/data/README.md"
    } else if r.starts_with("video/highway_bgslibrary") || r.starts_with("counts") {
        "BGSLibrary's sample `dataset/video03.avi` (github.com/andrewssobral/bgslibrary) and \
         its hand counts, see shared/data/README.md"
    } else if r.starts_with("video/webcam") {
        "Autostrade webcam clips as published with github.com/federicoparroni/IACV_background_subtractor, \
         see shared/data/README.md"
    } else if r.starts_with("video") {
        "H.264 MP4s encoded from the CDnet 2014 highway frames with libx264, see \
         shared/data/README.md"
    } else if r.starts_with("sbi") {
        "`HighwayI` of SBI 2015 with the masks published beside FgSegNet \
         (github.com/lim-anggun/FgSegNet), see shared/data/README.md"
    } else {
        "CDnet 2014 highway, SBI 2015, BGSLibrary and webcam clips, see shared/data/README.md"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absent_data_names_its_source() {
        assert!(source_of("cdnet/highway").contains("changedetection.net"));
        assert!(source_of("video/highway_high.mp4").contains("libx264"));
        assert!(source_of("video/highway_bgslibrary.avi").contains("bgslibrary"));
        assert!(source_of("sbi/HighwayI").contains("SBI 2015"));
        assert!(source_of("video/webcam_foreste.mp4").contains("IACV"));
    }
}
