//! The TOML config file: one section per stage, mapped onto `PipelineConfig`; the `[live]` and
//! `[store]` sections (a stream's reconnection, the store's retention) belong to the run's edges
//! and are read apart ([`load_run_sections`]).

use crate::exit::{Exit, WithExit};
use anyhow::{Context, Result};
use roadwatch::pipeline::PipelineConfig;
use roadwatch_io::source::LiveConfig;
use roadwatch_io::store::Retention;
use serde::Deserialize;
use std::path::Path;

/// The sections of a config file that are not the pipeline's.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSections {
    /// `[live]`: reconnection of a stream input.
    pub live: LiveConfig,
    /// `[store]`: retention of per-frame rows.
    pub store: Retention,
}

/// Sections read by [`load_run_sections`] instead of the pipeline.
const RUN_SECTIONS: [&str; 2] = ["live", "store"];

/// Splits config text into the pipeline's lines and the [`RUN_SECTIONS`]' lines, each with the
/// other's lines blanked (so that errors keep their line numbers). A section runs from its
/// `[name]` header to the next header.
fn split_sections(text: &str) -> (String, String) {
    let (mut pipeline, mut run) = (String::new(), String::new());
    let mut in_run = false;
    for line in text.split_inclusive('\n') {
        if let Some(name) = header_name(line) {
            in_run = RUN_SECTIONS.contains(&name);
        }
        let blank = if line.ends_with('\n') { "\n" } else { "" };
        let (keep, drop) = if in_run {
            (&mut run, &mut pipeline)
        } else {
            (&mut pipeline, &mut run)
        };
        keep.push_str(line);
        drop.push_str(blank);
    }
    (pipeline, run)
}

/// The table name of a `[name]` or `[[name]]` header line (its first part for `[a.b]`).
fn header_name(line: &str) -> Option<&str> {
    let t = line.trim();
    let t = t.split_once('#').map_or(t, |(h, _)| h.trim_end());
    let inner = t.strip_prefix('[')?.strip_suffix(']')?;
    let inner = inner.trim_start_matches('[').trim_end_matches(']').trim();
    let ok = !inner.is_empty()
        && inner
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | ' ' | '"'));
    ok.then(|| {
        inner
            .split('.')
            .next()
            .unwrap_or(inner)
            .trim()
            .trim_matches('"')
    })
}

/// Reads the `[live]` and `[store]` sections of a config file; `None` gives the defaults.
pub fn load_run_sections(path: Option<&Path>) -> Result<RunSections> {
    let Some(path) = path else {
        return Ok(RunSections::default());
    };
    let text = crate::files::read_text(path, crate::files::MAX_CONFIG_BYTES, "config file")
        .exit(Exit::Usage)?;
    parse_run_sections(&text)
        .with_context(|| format!("config file {}", path.display()))
        .exit(Exit::Usage)
}

/// Parses and validates the `[live]` and `[store]` sections of config text.
pub fn parse_run_sections(text: &str) -> Result<RunSections> {
    let (_, run) = split_sections(text);
    let sections: RunSections =
        toml::from_str(&run).map_err(|e| anyhow::anyhow!("{}", e.to_string().trim_end()))?;
    sections.live.validate()?;
    sections.store.validate()?;
    Ok(sections)
}

/// Reads and validates a config file; `None` gives the defaults.
pub fn load(path: Option<&Path>) -> Result<PipelineConfig> {
    let Some(path) = path else {
        return Ok(PipelineConfig::default());
    };
    let text = crate::files::read_text(path, crate::files::MAX_CONFIG_BYTES, "config file")
        .exit(Exit::Usage)?;
    let config = parse(&text)
        .with_context(|| format!("config file {}", path.display()))
        .exit(Exit::Usage)?;
    Ok(config)
}

/// Parses and validates config text.
pub fn parse(text: &str) -> Result<PipelineConfig> {
    let (text, _) = split_sections(text);
    let config: PipelineConfig =
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}", e.to_string().trim_end()))?;
    config.validate()?;
    Ok(config)
}

/// The config as TOML text.
pub fn to_toml(config: &PipelineConfig) -> Result<String> {
    Ok(toml::to_string_pretty(config)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_toml() {
        let d = PipelineConfig::default();
        let text = to_toml(&d).unwrap();
        assert_eq!(parse(&text).unwrap(), d);
    }

    #[test]
    fn live_and_store_sections_are_read_apart_from_the_pipeline() {
        let text = "[ga]\npopulation = 12\n\n[live]\nstall_timeout_s = 2.5\nmax_gap_s = 60\n\n\
                    [store] # retention\nretention_frames = 500\n\n[tracking]\nmax_missed_frames = 3\n";
        let config = parse(text).unwrap();
        assert_eq!(config.ga.population, 12);
        assert_eq!(config.tracking.max_missed_frames, 3);
        let run = parse_run_sections(text).unwrap();
        assert_eq!(run.live.stall_timeout_s, 2.5);
        assert_eq!(run.live.max_gap_s, Some(60.0));
        assert_eq!(run.store.retention_frames, Some(500));
        assert_eq!(
            parse_run_sections("[ga]\npopulation = 3\n").unwrap(),
            RunSections::default()
        );
        // Errors keep the key's name and its line in the file.
        let err = format!(
            "{:#}",
            parse_run_sections("[ga]\n\n[live]\nstall = 3\n").unwrap_err()
        );
        assert!(err.contains("stall") && err.contains("line 4"), "{err}");
        let err = format!(
            "{:#}",
            parse_run_sections("[store]\nretention_s = -1\n").unwrap_err()
        );
        assert!(err.contains("store.retention_s"), "{err}");
        let err = format!(
            "{:#}",
            parse("[live]\nx = 1\n[ga]\npopulaton = 3\n").unwrap_err()
        );
        assert!(err.contains("populaton") && err.contains("line 4"), "{err}");
    }

    #[test]
    fn unknown_key_is_an_error_naming_it() {
        let err = parse("[ga]\npopulaton = 3\n").unwrap_err();
        assert!(format!("{err:#}").contains("populaton"), "{err:#}");
    }

    #[test]
    fn out_of_range_value_is_an_error_naming_the_field() {
        let err = parse("[ga]\nmutation_probability = 1.5\n").unwrap_err();
        assert!(
            format!("{err:#}").contains("mutation_probability"),
            "{err:#}"
        );
    }
}
