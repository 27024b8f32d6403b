//! The TOML config file: one section per stage, mapped onto `PipelineConfig`.

use crate::exit::{Exit, WithExit};
use anyhow::{Context, Result};
use roadwatch::pipeline::PipelineConfig;
use std::path::Path;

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
    let config: PipelineConfig =
        toml::from_str(text).map_err(|e| anyhow::anyhow!("{}", e.to_string().trim_end()))?;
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
