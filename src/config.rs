//! Loading typed YAML files (maps, calibrations, launch configs) with one error type that
//! always names the file and, where known, the field.
//!
//! Every config struct in this crate derives `Deserialize` with `#[serde(deny_unknown_fields)]`
//! and is validated once, right after loading, by the module that owns it; validation failures
//! are reported through [`ConfigError::Invalid`] so the user sees `file: field: what is wrong`.

use std::ops::RangeInclusive;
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

/// Largest config-like file (map, launch config, calibration, manifest) read, bytes. A map of
/// the paper's largest environment is under 100 kB; anything past this cap is refused before
/// it is parsed (so `/dev/zero` or a mistaken multi-gigabyte file is an error, not a hang).
pub const MAX_CONFIG_FILE_BYTES: u64 = 16 * 1024 * 1024;

/// Largest magnitude any number of a config or map file may have, whatever its key. Keys with
/// a physical meaning have tighter ranges (see the `*_RANGE` constants); this ceiling is what
/// every checker applies at least, so no key can take 1e308 (whose square is infinite) even if
/// its own range is forgotten.
pub const MAX_MAGNITUDE: f64 = 1e9;

/// Coordinates in a map frame, m: a kilometre-scale building sits well inside, and squared
/// distances stay exact enough for the geometry.
pub const COORDINATE_RANGE_M: RangeInclusive<f64> = -1e6..=1e6;
/// Angles (headings, yaws, facings), rad: wrapped by the code, but bounded so that a typo
/// like 1e300 is caught.
pub const ANGLE_RANGE_RAD: RangeInclusive<f64> = -100.0..=100.0;
/// Rates (camera frames, physics steps, control ticks), Hz: at most 10 kHz.
pub const RATE_RANGE_HZ: RangeInclusive<f64> = 0.0..=1e4;
/// Durations (timeouts, run lengths, fault windows), s: at most one day.
pub const DURATION_RANGE_S: RangeInclusive<f64> = 0.0..=86_400.0;
/// Distances and ranges (sensor range, radii, tolerances, sizes), m: at most 1000 km.
pub const DISTANCE_RANGE_M: RangeInclusive<f64> = 0.0..=1e6;
/// Speeds, m/s or rad/s, and accelerations, m/s^2 or rad/s^2: at most 1000.
pub const SPEED_RANGE: RangeInclusive<f64> = 0.0..=1e3;
/// Standard deviations and noise densities (any unit): at most 1000.
pub const NOISE_RANGE: RangeInclusive<f64> = 0.0..=1e3;
/// Gains (1/s) and dimensionless factors: at most 1000.
pub const GAIN_RANGE: RangeInclusive<f64> = 0.0..=1e3;

/// Reads a config-like text file, refusing files larger than [`MAX_CONFIG_FILE_BYTES`] (read
/// through a cap, so an endless file such as `/dev/zero` stops at the cap) and non-UTF-8 text.
/// Every loader of maps, launch configs and calibrations reads through this.
pub fn read_config_text(path: &Path) -> Result<String, ConfigError> {
    read_text_capped(path, MAX_CONFIG_FILE_BYTES)
}

/// [`read_config_text`] with a chosen cap, bytes.
pub fn read_text_capped(path: &Path, max_bytes: u64) -> Result<String, ConfigError> {
    use std::io::Read as _;
    let io = |source| ConfigError::Io {
        file: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > max_bytes {
        return Err(ConfigError::Parse {
            file: path.to_path_buf(),
            message: format!("larger than the {max_bytes}-byte limit of a config file"),
        });
    }
    String::from_utf8(bytes).map_err(|e| ConfigError::Parse {
        file: path.to_path_buf(),
        message: format!("not UTF-8 text: {e}"),
    })
}

/// Reads and parses a YAML file into `T`. Unknown keys are rejected by `T`'s serde attributes.
pub fn load_yaml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = read_config_text(path)?;
    parse_yaml(&text, path)
}

/// Parses YAML text that came from `file` (used for the error message only).
pub fn parse_yaml<T: DeserializeOwned>(text: &str, file: &Path) -> Result<T, ConfigError> {
    serde_saphyr::from_str::<T>(text).map_err(|e| ConfigError::Parse {
        file: file.to_path_buf(),
        message: e.to_string(),
    })
}

/// The one numeric check every other checker is built on: `value` must be finite, within
/// `range` (inclusive) and no larger in magnitude than [`MAX_MAGNITUDE`]; otherwise the error
/// names `field` of `file` and the range.
pub fn check_range(
    file: &Path,
    field: &str,
    value: f64,
    range: RangeInclusive<f64>,
) -> Result<f64, ConfigError> {
    let (lo, hi) = (
        range.start().max(-MAX_MAGNITUDE),
        range.end().min(MAX_MAGNITUDE),
    );
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        Err(ConfigError::invalid(
            file,
            field,
            format!("must be a finite number in [{lo}, {hi}], got {value}"),
        ))
    }
}

/// [`check_range`] excluding the lower end: a rate, a timeout or a size that must be more than
/// `range.start()` (usually 0).
pub fn check_range_above(
    file: &Path,
    field: &str,
    value: f64,
    range: RangeInclusive<f64>,
) -> Result<f64, ConfigError> {
    let lo = *range.start();
    let hi = range.end().min(MAX_MAGNITUDE);
    if value.is_finite() && value > lo && value <= hi {
        Ok(value)
    } else {
        Err(ConfigError::invalid(
            file,
            field,
            format!("must be a finite number in ({lo}, {hi}], got {value}"),
        ))
    }
}

/// An integer key in `range` (inclusive), named otherwise.
pub fn check_count(
    file: &Path,
    field: &str,
    value: usize,
    range: RangeInclusive<usize>,
) -> Result<usize, ConfigError> {
    if range.contains(&value) {
        Ok(value)
    } else {
        Err(ConfigError::invalid(
            file,
            field,
            format!(
                "must be in {}..={}, got {value}",
                range.start(),
                range.end()
            ),
        ))
    }
}

/// Checks that `value` is finite (and within [`MAX_MAGNITUDE`]), naming `field` of `file`
/// otherwise.
pub fn require_finite(file: &Path, field: &str, value: f64) -> Result<f64, ConfigError> {
    check_range(file, field, value, -MAX_MAGNITUDE..=MAX_MAGNITUDE)
}

/// Checks that `value` is finite and strictly positive (and within [`MAX_MAGNITUDE`]).
pub fn require_positive(file: &Path, field: &str, value: f64) -> Result<f64, ConfigError> {
    check_range_above(file, field, value, 0.0..=MAX_MAGNITUDE)
}

/// Checks that `value` is finite and not negative (and within [`MAX_MAGNITUDE`]).
pub fn require_non_negative(file: &Path, field: &str, value: f64) -> Result<f64, ConfigError> {
    check_range(file, field, value, 0.0..=MAX_MAGNITUDE)
}

/// Checks that `value` is a probability in [0, 1].
pub fn require_probability(file: &Path, field: &str, value: f64) -> Result<f64, ConfigError> {
    check_range(file, field, value, 0.0..=1.0).map_err(|_| {
        ConfigError::invalid(
            file,
            field,
            format!("must be a probability in [0, 1], got {value}"),
        )
    })
}

/// A number given on the command line as seconds, checked and converted once: finite, more
/// than 0 and at most [`DURATION_RANGE_S`]'s end (a day), so `Duration::from_secs_f64` never
/// sees a value it panics on. `flag` names the option in the error.
pub fn seconds_arg(flag: &str, value: f64) -> Result<std::time::Duration, String> {
    let max = *DURATION_RANGE_S.end();
    if value.is_finite() && value > 0.0 && value <= max {
        std::time::Duration::try_from_secs_f64(value).map_err(|e| format!("{flag}: {e}"))
    } else {
        Err(format!(
            "{flag} must be a number of seconds in (0, {max}], got {value}"
        ))
    }
}

/// A distance given on the command line, m: finite, more than 0, at most
/// [`DISTANCE_RANGE_M`]'s end. `flag` names the option in the error.
pub fn distance_arg(flag: &str, value: f64) -> Result<f64, String> {
    let max = *DISTANCE_RANGE_M.end();
    if value.is_finite() && value > 0.0 && value <= max {
        Ok(value)
    } else {
        Err(format!(
            "{flag} must be a distance in (0, {max}] m, got {value}"
        ))
    }
}

/// Test support: every numeric key of a config, set in turn to values at the edges (NaN,
/// infinities, 1e308, negatives), so a test can check that each one is refused by name.
#[cfg(test)]
pub(crate) mod edge_values {
    use serde_json::Value;

    /// One step of a key path.
    #[derive(Clone, Debug)]
    pub enum Seg {
        /// A mapping key.
        Key(String),
        /// A list index.
        Index(usize),
    }

    /// The key as errors spell it: `cameras[0].mount.x_m`.
    pub fn key_name(path: &[Seg]) -> String {
        let mut s = String::new();
        for seg in path {
            match seg {
                Seg::Key(k) if s.is_empty() => s.push_str(k),
                Seg::Key(k) => {
                    s.push('.');
                    s.push_str(k);
                }
                Seg::Index(i) => s.push_str(&format!("[{i}]")),
            }
        }
        s
    }

    /// Every numeric leaf of `v`: its path and whether it is a float (else an integer).
    pub fn numeric_leaves(v: &Value) -> Vec<(Vec<Seg>, bool)> {
        fn walk(v: &Value, path: &mut Vec<Seg>, out: &mut Vec<(Vec<Seg>, bool)>) {
            match v {
                Value::Number(n) => out.push((path.clone(), n.is_f64())),
                Value::Array(items) => {
                    for (i, item) in items.iter().enumerate() {
                        path.push(Seg::Index(i));
                        walk(item, path, out);
                        path.pop();
                    }
                }
                Value::Object(map) => {
                    for (k, item) in map {
                        path.push(Seg::Key(k.clone()));
                        walk(item, path, out);
                        path.pop();
                    }
                }
                _ => {}
            }
        }
        let mut out = Vec::new();
        walk(v, &mut Vec::new(), &mut out);
        out
    }

    /// `v` as YAML (JSON is YAML's flow style) with the leaf at `path` replaced by the YAML
    /// scalar `literal` (`.nan`, `-.inf`, `1e308`).
    pub fn with_leaf(v: &Value, path: &[Seg], literal: &str) -> String {
        const MARK: &str = "__brule_edge_value__";
        let mut v = v.clone();
        let mut at = &mut v;
        for seg in path {
            at = match seg {
                Seg::Key(k) => &mut at[k.as_str()],
                Seg::Index(i) => &mut at[*i],
            };
        }
        *at = Value::String(MARK.into());
        serde_json::to_string(&v)
            .unwrap_or_default()
            .replace(&format!("\"{MARK}\""), literal)
    }

    /// The values a float key must refuse, whatever its range.
    pub const BAD_FLOATS: [&str; 5] = [".nan", ".inf", "-.inf", "1e308", "-1e308"];
    /// The values an integer key must refuse.
    pub const BAD_INTEGERS: [&str; 3] = ["1e308", "-1", "1.5"];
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
    fn validation_names_file_field_and_range() {
        let err = require_positive(Path::new("c.yaml"), "limits.max_speed_mps", -1.0).unwrap_err();
        assert_eq!(
            err.to_string(),
            "c.yaml: field `limits.max_speed_mps`: must be a finite number in (0, 1000000000], got -1"
        );
        let f = Path::new("c.yaml");
        assert_eq!(check_range(f, "k", 2.0, 1.0..=3.0).unwrap(), 2.0);
        assert_eq!(check_range(f, "k", 1.0, 1.0..=3.0).unwrap(), 1.0);
        assert!(check_range_above(f, "k", 1.0, 1.0..=3.0).is_err());
        assert_eq!(check_range_above(f, "k", 3.0, 1.0..=3.0).unwrap(), 3.0);
        for bad in [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e308,
            -1e308,
            3.5,
            0.5,
        ] {
            let e = check_range(f, "a.b", bad, 1.0..=3.0)
                .unwrap_err()
                .to_string();
            assert!(e.contains("`a.b`") && e.contains("[1, 3]"), "{bad}: {e}");
        }
        // The ceiling applies to every checker, whatever range it is given.
        assert!(require_finite(f, "k", 2e9).is_err());
        assert!(require_non_negative(f, "k", 1e308).is_err());
        assert!(check_range(f, "k", 1e10, f64::MIN..=f64::MAX).is_err());
        assert!(require_probability(f, "k", f64::NAN).is_err());
    }

    #[test]
    fn command_line_seconds_and_distances_are_checked_once() {
        assert_eq!(
            seconds_arg("--timeout-s", 1.5).unwrap(),
            std::time::Duration::from_millis(1500)
        );
        for bad in [1e20, f64::INFINITY, f64::NAN, 0.0, -1.0, 86_401.0] {
            let e = seconds_arg("--timeout-s", bad).unwrap_err();
            assert!(e.contains("--timeout-s"), "{bad}: {e}");
        }
        assert_eq!(distance_arg("--r", 2.0).unwrap(), 2.0);
        for bad in [1e20, f64::NAN, 0.0, -1.0] {
            assert!(distance_arg("--r", bad).unwrap_err().contains("--r"));
        }
    }

    #[test]
    fn an_endless_or_oversized_file_is_refused_at_the_cap() {
        let e = read_config_text(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/dev/zero") && e.contains("limit"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.yaml");
        std::fs::write(&p, vec![b'#'; 101]).unwrap();
        assert!(read_text_capped(&p, 101).is_ok());
        let e = read_text_capped(&p, 100).unwrap_err().to_string();
        assert!(e.contains("big.yaml") && e.contains("100-byte"), "{e}");
        std::fs::write(&p, [0xff, 0xfe]).unwrap();
        assert!(
            read_config_text(&p)
                .unwrap_err()
                .to_string()
                .contains("UTF-8")
        );
    }
}
