//! Joining shard outputs into one results file.
//!
//! In: directories holding `run.json` and `results*.csv` (the shards of one run, e.g. a Slurm
//! array writing into one directory, or several directories). Out: `OUT/run.json` and
//! `OUT/results.csv` with every row once, in a canonical order (environment, trial, planner
//! in the run's planner order), so that merged shards compare equal to an unsharded run.
//! Refuses inputs whose configurations differ, rows that disagree or repeat within a file
//! (the shared loader, [`super::rows`]), rows of units the run does not have, and an
//! incomplete run: every (environment, trial, planner) of `run.json` must have its row, and
//! the error names what is missing.

use std::path::{Path, PathBuf};

use super::rows::{RowKey, RowSet};
use super::run::{PlannerSpec, RUN_CONFIG_FILE, Row, RunConfig, RunError, write_atomically};

/// The outcome of a merge.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeSummary {
    /// Rows in the merged file.
    pub rows: usize,
    /// Identical rows seen more than once (same key and values) and kept once.
    pub duplicates: usize,
    /// The files read.
    pub files: Vec<PathBuf>,
}

fn load_config(dir: &Path) -> Result<RunConfig, RunError> {
    let path = dir.join(RUN_CONFIG_FILE);
    let text = std::fs::read_to_string(&path).map_err(|source| RunError::Io {
        path: path.clone(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| RunError::Csv {
        path,
        message: e.to_string(),
    })
}

/// The results files in `dir`, sorted by name.
pub fn result_files(dir: &Path) -> Result<Vec<PathBuf>, RunError> {
    let rd = std::fs::read_dir(dir).map_err(|source| RunError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files = Vec::new();
    for entry in rd {
        let entry = entry.map_err(|source| RunError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let name = entry.file_name().to_string_lossy().to_string();
        if name.starts_with("results") && name.ends_with(".csv") {
            files.push(entry.path());
        }
    }
    files.sort();
    Ok(files)
}

/// Sorts rows canonically: environment name, trial, then the planners' order in `config`.
pub fn sort_rows(rows: &mut [Row], config: &RunConfig) {
    let rank = |r: &Row| {
        PlannerSpec::from_columns(&r.planner, r.size)
            .and_then(|p| config.planners.iter().position(|q| *q == p))
            .unwrap_or(usize::MAX)
    };
    rows.sort_by(|a, b| {
        (a.env.as_str(), a.trial, rank(a)).cmp(&(b.env.as_str(), b.trial, rank(b)))
    });
}

/// Every row key the run described by `config` must produce.
pub fn expected_keys(config: &RunConfig) -> Vec<RowKey> {
    let mut keys = Vec::new();
    for env in &config.environments {
        for trial in 0..config.trials_per_env {
            for p in &config.planners {
                keys.push((env.clone(), trial, p.name().to_string(), p.size()));
            }
        }
    }
    keys
}

/// How many missing units to name in the error.
const MISSING_SHOWN: usize = 10;

fn describe(key: &RowKey) -> String {
    format!("{} trial {} {} {}", key.0, key.1, key.2, key.3)
}

/// Merges the results in `inputs` into `out`.
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<MergeSummary, RunError> {
    let mut config: Option<(PathBuf, RunConfig)> = None;
    let mut set = RowSet::new();
    let mut files = Vec::new();
    for dir in inputs {
        let c = load_config(dir)?;
        match &config {
            None => config = Some((dir.clone(), c)),
            Some((first, existing)) if *existing != c => {
                return Err(RunError::ConfigMismatch {
                    path: dir.join(RUN_CONFIG_FILE),
                    existing: format!("{} ({:?})", first.display(), existing),
                    new: format!("{c:?}"),
                });
            }
            Some(_) => {}
        }
        for file in result_files(dir)? {
            set.add_file(&file, false, true)?;
            files.push(file);
        }
    }
    let Some((config_dir, config)) = config else {
        return Err(RunError::NoEnvironments(vec![]));
    };
    if config.environments.is_empty() {
        return Err(RunError::Csv {
            path: config_dir.join(RUN_CONFIG_FILE),
            message: "lists no environments (written by an older brule?), so completeness cannot be checked; rerun the shards".into(),
        });
    }
    let expected = expected_keys(&config);
    let missing: Vec<&RowKey> = expected.iter().filter(|k| !set.contains(k)).collect();
    let duplicates = set.duplicates;
    let found = set.len();
    let mut rows: Vec<Row> = set.into_rows();
    let wanted: std::collections::BTreeSet<&RowKey> = expected.iter().collect();
    if let Some(extra) = rows.iter().find(|r| !wanted.contains(&r.key())) {
        return Err(RunError::Csv {
            path: config_dir,
            message: format!(
                "a row for {} is not a unit of this run (environments {:?}, {} trials, planners {:?})",
                describe(&extra.key()),
                config.environments,
                config.trials_per_env,
                config.planners
            ),
        });
    }
    if !missing.is_empty() {
        let shown: Vec<String> = missing
            .iter()
            .take(MISSING_SHOWN)
            .map(|k| describe(k))
            .collect();
        return Err(RunError::Incomplete {
            found,
            expected: expected.len(),
            missing: format!(
                "{}{}",
                shown.join(", "),
                if missing.len() > MISSING_SHOWN {
                    format!(" and {} more", missing.len() - MISSING_SHOWN)
                } else {
                    String::new()
                }
            ),
        });
    }
    sort_rows(&mut rows, &config);
    std::fs::create_dir_all(out).map_err(|source| RunError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let cfg_path = out.join(RUN_CONFIG_FILE);
    let text = serde_json::to_string_pretty(&config).map_err(|e| RunError::Csv {
        path: cfg_path.clone(),
        message: e.to_string(),
    })?;
    write_atomically(&cfg_path, (text + "\n").as_bytes())?;
    let path = out.join("results.csv");
    write_rows(&path, &rows)?;
    Ok(MergeSummary {
        rows: rows.len(),
        duplicates,
        files,
    })
}

/// Writes rows as a CSV with a header (atomically: a reader sees the old file or the whole
/// new one).
pub fn write_rows(path: &Path, rows: &[Row]) -> Result<(), RunError> {
    let err = |e: &dyn std::fmt::Display| RunError::Csv {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| err(&e))?;
    }
    let bytes = w.into_inner().map_err(|e| err(&e))?;
    write_atomically(path, &bytes)
}
