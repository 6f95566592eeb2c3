//! The experiments' one error type (running, merging, reading and reporting results).

use std::path::PathBuf;

/// Errors of the runner.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Reading or writing a file.
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A manifest or map did not load.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// The output directory holds results of a different configuration.
    #[error("{}: holds a run with a different configuration; use another --out (existing: {existing}, new: {new})", path.display())]
    ConfigMismatch {
        path: PathBuf,
        existing: String,
        new: String,
    },
    /// A CSV could not be parsed or written.
    #[error("{}: {message}", path.display())]
    Csv { path: PathBuf, message: String },
    /// Bad shard specification.
    #[error("bad shard `{0}`: expected I/N with 0 <= I < N")]
    BadShard(String),
    /// `merge` found fewer rows than the run has units.
    #[error("incomplete run: {found} of {expected} rows; missing {missing}")]
    Incomplete {
        found: usize,
        expected: usize,
        missing: String,
    },
    /// No environment matched.
    #[error("no environment selected (filter {0:?})")]
    NoEnvironments(Vec<String>),
}
