//! Reading the text files the user names (configs, truth files, predictions) with a size cap, so
//! that `-c /dev/zero` or a multi-gigabyte file by mistake is an error naming the file instead of
//! reading until memory runs out.

use anyhow::{Context, Result, bail};
use std::io::Read;
use std::path::Path;

/// Largest config file read, bytes (roadwatch choice: the default config is 3 KiB and 256
/// counting lines take about 20 KiB; 1 MiB leaves room for comments and is parsed in milliseconds).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Largest truth or prediction file read (`eval counts`, `eval mot`), bytes (roadwatch choice: a
/// MOTChallenge file of 2 million boxes is about 64 MiB; the longest public sequences have fewer).
pub const MAX_TRUTH_BYTES: u64 = 64 << 20;

/// `what` (a config file, a truth file, ...) at `path` as UTF-8 text, at most `cap` bytes; an error
/// naming the file when it cannot be read, is larger or is not text.
pub fn read_text(path: &Path, cap: u64, what: &str) -> Result<String> {
    let file = std::fs::File::open(path)
        .with_context(|| format!("cannot read {what} {}", path.display()))?;
    let mut bytes = Vec::new();
    file.take(cap + 1)
        .read_to_end(&mut bytes)
        .with_context(|| format!("cannot read {what} {}", path.display()))?;
    if bytes.len() as u64 > cap {
        bail!(
            "{what} {} is larger than {}, the most roadwatch reads",
            path.display(),
            human(cap)
        );
    }
    String::from_utf8(bytes)
        .map_err(|e| anyhow::anyhow!("{what} {} is not UTF-8 text: {e}", path.display()))
}

/// `cap` in MiB or KiB.
fn human(cap: u64) -> String {
    if cap >= 1 << 20 {
        format!("{} MiB", cap >> 20)
    } else {
        format!("{} KiB", cap >> 10)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endless_file_is_refused_at_the_cap() {
        let err = read_text(Path::new("/dev/zero"), 1024, "config file").unwrap_err();
        let msg = format!("{err:#}");
        assert!(
            msg.contains("/dev/zero") && msg.contains("larger than 1 KiB"),
            "{msg}"
        );
    }

    #[test]
    fn file_at_the_cap_is_read() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.toml");
        std::fs::write(&p, "x".repeat(1024)).unwrap();
        assert_eq!(read_text(&p, 1024, "config file").unwrap().len(), 1024);
        assert!(read_text(&p, 1023, "config file").is_err());
    }
}
