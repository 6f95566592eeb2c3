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

/// Largest standard deviation of an angle (a key ending in `_rad`), rad: half a turn. A
/// Gaussian heading wider than that wraps onto itself and says no more than "any heading"
/// (the uniform heading's own deviation is pi/sqrt(3) = 1.8 rad), so a larger value is a
/// typo or a unit mistake (degrees), not a belief.
pub const MAX_ANGLE_STD_RAD: f64 = std::f64::consts::PI;

/// Largest standard deviation of anything else (lengths, speeds, pixels, factors, and noise
/// densities per sqrt(m) or sqrt(s)): [`NOISE_RANGE`]'s end, 1000 of the key's unit. A
/// kilometre of position doubt is already "anywhere in the building"; the cap keeps squares
/// and sums of variances far from overflow.
pub const MAX_STD: f64 = *NOISE_RANGE.end();

/// Whether a standard deviation of 0 means something ([`check_std_dev`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ZeroStd {
    /// Refused: the deviation is a prior or a measurement noise whose variance the filter
    /// divides by (a zero makes the innovation covariance singular, a zero prior claims
    /// certainty no robot has).
    Refused,
    /// Allowed: the deviation is noise added to something that may be exact (the simulated
    /// base's actuation, a drift density along a direction that does not drift, a term
    /// added to a positive floor); 0 means "none".
    MeansNoiseless,
}

/// The upper bound [`check_std_dev`] applies to `key`: [`MAX_ANGLE_STD_RAD`] for a key whose
/// unit suffix is `_rad` (the crate names every key with its unit), [`MAX_STD`] otherwise.
pub fn std_dev_bound(key: &str) -> f64 {
    if key.ends_with("_rad") {
        MAX_ANGLE_STD_RAD
    } else {
        MAX_STD
    }
}

/// The one rule for every standard deviation and noise density of a config (launch config,
/// robot model, simulated physics, estimator, measurement noise, map): finite, at most
/// [`std_dev_bound`] of `field`, and more than 0 unless `zero` says a zero means noiseless.
/// One rule so that a prior, a sensor noise and a simulated world's noise cannot disagree
/// about what a deviation may be.
pub fn check_std_dev(
    file: &Path,
    field: &str,
    value: f64,
    zero: ZeroStd,
) -> Result<f64, ConfigError> {
    let hi = std_dev_bound(field);
    let ok = value.is_finite()
        && value <= hi
        && match zero {
            ZeroStd::Refused => value > 0.0,
            ZeroStd::MeansNoiseless => value >= 0.0,
        };
    if ok {
        Ok(value)
    } else {
        let (open, why) = match zero {
            ZeroStd::Refused => ("(", ""),
            ZeroStd::MeansNoiseless => ("[", " (0: none)"),
        };
        Err(ConfigError::invalid(
            file,
            field,
            format!(
                "a standard deviation must be a finite number in {open}0, {hi}]{why}, got {value:?}"
            ),
        ))
    }
}

/// The one rule for every list of ids or names that must not repeat (camera names, present,
/// masked and faced tag ids, landmark ids, rig cameras): the second occurrence is named by
/// `key(index)` with the index of the first. A repeated id is always a mistake (a tag listed
/// twice in `present_ids` is not "more present") and a repeated camera name makes two
/// cameras' logs and topics indistinguishable.
pub fn check_unique_ids<T, I>(
    file: &Path,
    items: I,
    key: impl Fn(usize) -> String,
) -> Result<(), ConfigError>
where
    T: Eq + std::hash::Hash + std::fmt::Display,
    I: IntoIterator<Item = T>,
{
    let mut seen = std::collections::HashMap::new();
    for (i, item) in items.into_iter().enumerate() {
        if let Some(first) = seen.get(&item) {
            return Err(ConfigError::invalid(
                file,
                key(i),
                format!("`{item}` is listed twice (also {})", key(*first)),
            ));
        }
        seen.insert(item, i);
    }
    Ok(())
}

/// The one rule for ids that must name a landmark of a map: each of `ids` not `known` is
/// named by `key(index)` of `file`, with the map file it is missing from.
pub fn check_known_ids(
    file: &Path,
    ids: &[u32],
    key: impl Fn(usize) -> String,
    map_file: &Path,
    known: impl Fn(u32) -> bool,
) -> Result<(), ConfigError> {
    match ids.iter().position(|id| !known(*id)) {
        Some(i) => Err(ConfigError::invalid(
            file,
            key(i),
            format!("tag {} is not a landmark of {}", ids[i], map_file.display()),
        )),
        None => Ok(()),
    }
}

/// Most worker threads a command may start per core of the machine
/// ([`max_worker_threads`]).
pub const WORKER_THREADS_PER_CORE: usize = 4;

/// Most worker threads a command may start whatever the machine (a 64-core host).
pub const MAX_WORKER_THREADS: usize = 256;

/// The cap on `--threads`: [`WORKER_THREADS_PER_CORE`] per core this process may use
/// (`std::thread::available_parallelism`, which honours CPU affinity and cgroup quotas), at
/// most [`MAX_WORKER_THREADS`]. The work is CPU-bound: past a few threads per core every
/// thread only adds memory and scheduler load (a request for 10,000 threads once drove a
/// 2-core machine's load to 290 before the OS refused), while a small factor still lets
/// runs that wait on I/O or on a real-time clock overlap.
pub fn max_worker_threads() -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    cores
        .saturating_mul(WORKER_THREADS_PER_CORE)
        .min(MAX_WORKER_THREADS)
}

/// A command-line value out of its range: the flag, what it must be, and what was given.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{flag} must be {requirement}, got {got}")]
pub struct FlagError {
    /// The option, `--threads`.
    pub flag: String,
    /// The rule it breaks, `in 1..=8 (...)`.
    pub requirement: String,
    /// The value given, as written back.
    pub got: String,
}

impl FlagError {
    /// `flag` must be `requirement`; `got` was given.
    pub fn new(flag: &str, requirement: impl Into<String>, got: impl std::fmt::Display) -> Self {
        Self {
            flag: flag.to_string(),
            requirement: requirement.into(),
            got: got.to_string(),
        }
    }
}

/// A `--threads` value checked once: `None` is the default, one per core; otherwise in
/// `1..=`[`max_worker_threads`]. `flag` names the option in the error.
pub fn worker_threads_arg(flag: &str, value: Option<usize>) -> Result<usize, FlagError> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let max = max_worker_threads();
    match value {
        None => Ok(cores.min(max)),
        Some(n) if (1..=max).contains(&n) => Ok(n),
        Some(n) => Err(FlagError::new(
            flag,
            format!(
                "in 1..={max} ({WORKER_THREADS_PER_CORE} per core of this machine's {cores}, at \
                 most {MAX_WORKER_THREADS})"
            ),
            n,
        )),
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
pub fn seconds_arg(flag: &str, value: f64) -> Result<std::time::Duration, FlagError> {
    let max = *DURATION_RANGE_S.end();
    let rule = format!("a number of seconds in (0, {max}]");
    if value.is_finite() && value > 0.0 && value <= max {
        std::time::Duration::try_from_secs_f64(value)
            .map_err(|e| FlagError::new(flag, format!("{rule} ({e})"), format!("{value:?}")))
    } else {
        Err(FlagError::new(flag, rule, format!("{value:?}")))
    }
}

/// A distance given on the command line, m: finite, more than 0, at most
/// [`DISTANCE_RANGE_M`]'s end. `flag` names the option in the error.
pub fn distance_arg(flag: &str, value: f64) -> Result<f64, FlagError> {
    let max = *DISTANCE_RANGE_M.end();
    if value.is_finite() && value > 0.0 && value <= max {
        Ok(value)
    } else {
        Err(FlagError::new(
            flag,
            format!("a distance in (0, {max}] m"),
            format!("{value:?}"),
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
            let e = seconds_arg("--timeout-s", bad).unwrap_err().to_string();
            assert!(e.contains("--timeout-s"), "{bad}: {e}");
        }
        assert_eq!(distance_arg("--r", 2.0).unwrap(), 2.0);
        for bad in [1e20, f64::NAN, 0.0, -1.0] {
            assert!(
                distance_arg("--r", bad)
                    .unwrap_err()
                    .to_string()
                    .contains("--r")
            );
        }
    }

    #[test]
    fn one_rule_for_every_standard_deviation() {
        let f = Path::new("s.yaml");
        for zero in [ZeroStd::Refused, ZeroStd::MeansNoiseless] {
            for (key, bad) in [
                ("a.heading_std_rad", -1.0),
                ("a.heading_std_rad", 3.2),
                ("a.position_std_m", 1000.5),
                ("a.position_std_m", f64::NAN),
                ("a.position_std_m", f64::INFINITY),
                ("a.noise_m_per_sqrt_m", -1e-9),
            ] {
                let e = check_std_dev(f, key, bad, zero).unwrap_err().to_string();
                assert!(
                    e.contains("s.yaml") && e.contains(&format!("`{key}`")),
                    "{key} {bad}: {e}"
                );
            }
            assert_eq!(check_std_dev(f, "a_rad", 3.0, zero).unwrap(), 3.0);
            assert_eq!(check_std_dev(f, "a_m", 1000.0, zero).unwrap(), 1000.0);
        }
        let e = check_std_dev(f, "a.std_rad", 0.0, ZeroStd::Refused)
            .unwrap_err()
            .to_string();
        assert!(e.contains("(0, 3.14"), "{e}");
        assert_eq!(
            check_std_dev(f, "a", 0.0, ZeroStd::MeansNoiseless).unwrap(),
            0.0
        );
    }

    #[test]
    fn one_rule_for_every_id_list() {
        let f = Path::new("i.yaml");
        let key = |i: usize| format!("ids[{i}]");
        assert!(check_unique_ids(f, [1, 2, 3], key).is_ok());
        let e = check_unique_ids(f, [1, 2, 1], key).unwrap_err().to_string();
        assert!(
            e.contains("i.yaml") && e.contains("`ids[2]`") && e.contains("also ids[0]"),
            "{e}"
        );
        let e = check_unique_ids(f, ["a", "b", "b"], |i| format!("cameras[{i}].name"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`cameras[2].name`") && e.contains("`b`"), "{e}");
        let map = Path::new("maps/m.yaml");
        assert!(check_known_ids(f, &[1, 2], key, map, |id| id < 3).is_ok());
        let e = check_known_ids(f, &[1, 7], key, map, |id| id < 3)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("i.yaml") && e.contains("`ids[1]`") && e.contains("maps/m.yaml"),
            "{e}"
        );
    }

    #[test]
    fn worker_threads_are_capped_by_the_machine() {
        let max = max_worker_threads();
        assert!((WORKER_THREADS_PER_CORE..=MAX_WORKER_THREADS).contains(&max));
        assert_eq!(worker_threads_arg("--threads", Some(1)), Ok(1));
        assert_eq!(worker_threads_arg("--threads", Some(max)), Ok(max));
        assert!(worker_threads_arg("--threads", None).is_ok_and(|n| (1..=max).contains(&n)));
        for bad in [0, max + 1, 10_000, usize::MAX] {
            let e = worker_threads_arg("--threads", Some(bad))
                .unwrap_err()
                .to_string();
            assert!(e.contains("--threads") && e.contains("per core"), "{e}");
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
