//! Loading typed YAML files (maps, calibrations, launch configs) with one error type that
//! always names the file and, where known, the field.
//!
//! Every config struct in this crate derives `Deserialize` with `#[serde(deny_unknown_fields)]`
//! and is validated once, right after loading, by the module that owns it; validation failures
//! are reported through [`ConfigError::Invalid`] so the user sees `file: field: what is wrong`.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

/// An error loading or validating a configuration file.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read at all.
    #[error("{}: cannot read file: {source}", file.display())]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid YAML for the expected schema (syntax error, unknown key, wrong type).
    #[error("{}: {message}", file.display())]
    Parse { file: PathBuf, message: String },
    /// The file parsed but a value is not acceptable.
    #[error("{}: field `{field}`: {message}", file.display())]
    Invalid {
        file: PathBuf,
        field: String,
        message: String,
    },
}

impl ConfigError {
    /// Shorthand for a validation error on `field` of `file`.
    pub fn invalid(file: &Path, field: impl Into<String>, message: impl Into<String>) -> Self {
        ConfigError::Invalid {
            file: file.to_path_buf(),
            field: field.into(),
            message: message.into(),
        }
    }
}

/// Reads and parses a YAML file into `T`. Unknown keys are rejected by `T`'s serde attributes.
pub fn load_yaml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    parse_yaml(&text, path)
}

/// Parses YAML text that came from `file` (used for the error message only).
pub fn parse_yaml<T: DeserializeOwned>(text: &str, file: &Path) -> Result<T, ConfigError> {
    serde_saphyr::from_str::<T>(text).map_err(|e| ConfigError::Parse {
        file: file.to_path_buf(),
        message: e.to_string(),
    })
}

/// Checks that `value` is finite, naming `field` of `file` otherwise.
pub fn require_finite(file: &Path, field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(ConfigError::invalid(
            file,
            field,
            format!("must be finite, got {value}"),
        ))
    }
}

/// Checks that `value` is finite and strictly positive.
pub fn require_positive(file: &Path, field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ConfigError::invalid(
            file,
            field,
            format!("must be a positive finite number, got {value}"),
        ))
    }
}

/// Checks that `value` is finite and not negative.
pub fn require_non_negative(file: &Path, field: &str, value: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ConfigError::invalid(
            file,
            field,
            format!("must be a non-negative finite number, got {value}"),
        ))
    }
}

/// Checks that `value` is a probability in [0, 1].
pub fn require_probability(file: &Path, field: &str, value: f64) -> Result<f64, ConfigError> {
    if (0.0..=1.0).contains(&value) {
        Ok(value)
    } else {
        Err(ConfigError::invalid(
            file,
            field,
            format!("must be a probability in [0, 1], got {value}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Small {
        speed_mps: f64,
    }

    #[test]
    fn unknown_key_is_named_with_the_file() {
        let err =
            parse_yaml::<Small>("speed_mps: 1.0\nspeeed: 2\n", Path::new("x.yaml")).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("x.yaml") && msg.contains("speeed"), "{msg}");
    }

    #[test]
    fn validation_names_file_and_field() {
        let err = require_positive(Path::new("c.yaml"), "limits.max_speed_mps", -1.0).unwrap_err();
        assert_eq!(
            err.to_string(),
            "c.yaml: field `limits.max_speed_mps`: must be a positive finite number, got -1"
        );
    }
}
