//! Configuration errors shared by every stage's `validate`; the whole-pipeline config lives in
//! `PipelineConfig`, in the pipeline module (above this one).

use thiserror::Error;

/// A configuration value is unusable.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// A value is outside its allowed range or inconsistent with another.
    #[error("invalid value for `{field}`: {message}")]
    Invalid {
        /// Dotted path of the field, e.g. `ga.population`.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
}

impl ConfigError {
    /// Shorthand for [`ConfigError::Invalid`].
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        ConfigError::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }
}

impl ConfigError {
    /// The same error with the section prefix `from.` of its field (and of any key its message
    /// names) replaced by `to.`: a stage's own name for its settings becomes the config file's.
    pub fn in_section(self, from: &str, to: &str) -> Self {
        let (from, to) = (format!("{from}."), format!("{to}."));
        match self {
            ConfigError::Invalid { field, message } => ConfigError::Invalid {
                field: match field.strip_prefix(&from) {
                    Some(rest) => format!("{to}{rest}"),
                    None => field,
                },
                message: message.replace(&from, &to),
            },
        }
    }
}

/// Fails with [`ConfigError::Invalid`] unless `lo <= value <= hi` (and `value` is not NaN).
pub fn check_range<T: PartialOrd + std::fmt::Display + Copy>(
    field: &str,
    value: T,
    lo: T,
    hi: T,
) -> Result<(), ConfigError> {
    if !(value >= lo && value <= hi) {
        return Err(ConfigError::invalid(
            field,
            format!("{value} is outside {lo}..={hi}"),
        ));
    }
    Ok(())
}
