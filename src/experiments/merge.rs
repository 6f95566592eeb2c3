//! Joining shard outputs into one results file.
//!
//! In: directories holding `run.json` and `results*.csv` (the shards of one run, e.g. a Slurm
//! array writing into one directory, or several directories). Out: `OUT/run.json` and
//! `OUT/results.csv` with every row once, in a canonical order (environment, trial, planner
//! in the run's planner order), so that merged shards compare equal to an unsharded run.
//! Refuses inputs whose configurations differ, and rows that disagree.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::run::{PlannerSpec, RUN_CONFIG_FILE, Row, RunConfig, RunError, read_rows};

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

/// Two rows agree if every column but the wall time is equal (NaN equal to NaN).
fn same_result(a: &Row, b: &Row) -> bool {
    let f = |x: f64, y: f64| x == y || (x.is_nan() && y.is_nan());
    a.key() == b.key()
        && a.status == b.status
        && f(a.expected_size, b.expected_size)
        && f(a.regret, b.regret)
        && a.eval_samples == b.eval_samples
        && a.plan == b.plan
}

/// Merges the results in `inputs` into `out`.
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<MergeSummary, RunError> {
    let mut config: Option<(PathBuf, RunConfig)> = None;
    let mut by_key: BTreeMap<(String, usize, String, usize), Row> = BTreeMap::new();
    let mut duplicates = 0;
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
            for row in read_rows(&file, false)? {
                match by_key.get(&row.key()) {
                    Some(prev) if same_result(prev, &row) => duplicates += 1,
                    Some(_) => {
                        return Err(RunError::Csv {
                            path: file.clone(),
                            message: format!(
                                "row {:?} disagrees with an earlier row for the same trial and planner",
                                row.key()
                            ),
                        });
                    }
                    None => {
                        by_key.insert(row.key(), row);
                    }
                }
            }
            files.push(file);
        }
    }
    let Some((_, config)) = config else {
        return Err(RunError::NoEnvironments(vec![]));
    };
    let mut rows: Vec<Row> = by_key.into_values().collect();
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
    std::fs::write(&cfg_path, text + "\n").map_err(|source| RunError::Io {
        path: cfg_path,
        source,
    })?;
    let path = out.join("results.csv");
    write_rows(&path, &rows)?;
    Ok(MergeSummary {
        rows: rows.len(),
        duplicates,
        files,
    })
}

/// Writes rows as a CSV with a header.
pub fn write_rows(path: &Path, rows: &[Row]) -> Result<(), RunError> {
    let err = |e: &dyn std::fmt::Display| RunError::Csv {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let mut w = csv::Writer::from_path(path).map_err(|e| err(&e))?;
    for r in rows {
        w.serialize(r).map_err(|e| err(&e))?;
    }
    w.flush().map_err(|e| err(&e))
}
