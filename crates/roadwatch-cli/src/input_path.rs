//! The input of `roadwatch run` as the user gave it, which may be a path that is not UTF-8.
//!
//! The frame sources take the input as text (it may be a URL or a device as well as a path), so
//! a local file or folder whose path is not UTF-8 is read through a UTF-8 alias: a symbolic link
//! in a private temporary folder, keeping the extension (which picks the decoder), removed when
//! the run ends. The run is stored under the path's lossy text (invalid bytes as U+FFFD).

use anyhow::{Context, Result};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// An input ready to open.
#[derive(Debug)]
pub struct Input {
    /// What the run is called by (the input itself when it is UTF-8).
    pub name: String,
    /// What the source opens: the input, or its alias.
    pub open_as: String,
    /// The alias's folder, removed on drop.
    alias_dir: Option<PathBuf>,
}

impl Input {
    /// The input `raw`; an alias is made when it is not UTF-8.
    pub fn new(raw: &OsStr) -> Result<Self> {
        if let Some(s) = raw.to_str() {
            return Ok(Input {
                name: s.to_string(),
                open_as: s.to_string(),
                alias_dir: None,
            });
        }
        let path = Path::new(raw);
        let name = path.to_string_lossy().into_owned();
        let target = std::path::absolute(path)
            .with_context(|| format!("cannot resolve the input path {name}"))?;
        let dir = std::env::temp_dir().join(format!("roadwatch-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {} for the input {name}", dir.display()))?;
        let ext = path
            .extension()
            .and_then(OsStr::to_str)
            .map(|e| format!(".{e}"))
            .unwrap_or_default();
        let alias = dir.join(format!("input{ext}"));
        let _ = std::fs::remove_file(&alias);
        link(&target, &alias)
            .with_context(|| format!("cannot make a UTF-8 alias of the input {name}"))?;
        let open_as = alias.to_string_lossy().into_owned();
        Ok(Input {
            name,
            open_as,
            alias_dir: Some(dir),
        })
    }
}

impl Drop for Input {
    fn drop(&mut self) {
        if let Some(dir) = &self.alias_dir {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

#[cfg(unix)]
fn link(target: &Path, alias: &Path) -> std::io::Result<()> {
    std::os::unix::fs::symlink(target, alias)
}

#[cfg(not(unix))]
fn link(_target: &Path, _alias: &Path) -> std::io::Result<()> {
    Err(std::io::Error::new(
        std::io::ErrorKind::Unsupported,
        "paths that are not UTF-8 are read on Unix only",
    ))
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use std::os::unix::ffi::OsStrExt;

    #[test]
    fn non_utf8_path_is_read_through_an_alias_keeping_the_extension() {
        let dir = tempfile::tempdir().unwrap();
        let raw = dir.path().join(OsStr::from_bytes(b"caf\xe9.y4m"));
        std::fs::write(&raw, b"YUV4MPEG2").unwrap();
        let input = Input::new(raw.as_os_str()).unwrap();
        assert!(input.name.ends_with("caf\u{fffd}.y4m"), "{}", input.name);
        assert!(input.open_as.ends_with("input.y4m"), "{}", input.open_as);
        assert_eq!(std::fs::read(&input.open_as).unwrap(), b"YUV4MPEG2");
        let alias_dir = input.alias_dir.clone().unwrap();
        drop(input);
        assert!(!alias_dir.exists());
    }

    #[test]
    fn utf8_input_is_used_as_is() {
        let input = Input::new(OsStr::new("rtsp://cam/stream")).unwrap();
        assert_eq!(
            (input.name.as_str(), input.open_as.as_str()),
            ("rtsp://cam/stream", "rtsp://cam/stream")
        );
    }
}
