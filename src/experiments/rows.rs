//! The one loader of result rows, used by resume, `merge` and `report`: every row is read
//! with its file and line, and a row whose (environment, trial, planner, size) was already
//! read is refused with both places named (conflicting values always; identical copies
//! unless they come from different files and the caller merges overlapping inputs).

use std::collections::BTreeMap;
use std::fs::OpenOptions;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::error::RunError;

/// One CSV row: one planner on one trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Environment name.
    pub env: String,
    /// Its family.
    pub family: String,
    /// Trial index within the environment.
    pub trial: usize,
    /// Planner name.
    pub planner: String,
    /// K, N (1: optimistic, 0: privileged).
    pub size: usize,
    /// "ok", or why there is no plan ("timeout", "unreachable", ...).
    pub status: String,
    /// The timeout stopped the search; the plan is the best goal arrival found by then
    /// (privileged: any of its searches).
    #[serde(default)]
    pub timed_out: bool,
    /// Wall time of the planner call, seconds (privileged: mean per configuration).
    pub plan_time_s: f64,
    /// Mean over the configurations of the plan's size (1 - mass) at the goal: the
    /// unbiased Monte Carlo evaluation the planners are compared by.
    pub expected_size: f64,
    /// Standard error of `expected_size` (sample standard deviation over the configurations
    /// / sqrt(n)).
    #[serde(default = "nan")]
    pub expected_size_se: f64,
    /// The plan's exact expected size, by enumerating every presence pattern of the LEPD
    /// members near the plan (`planning::evaluate_plan_unbiased`) when there are at most
    /// [`EXACT_PATTERN_LIMIT`]; NaN otherwise and for the privileged row.
    #[serde(default = "nan")]
    pub exact_size: f64,
    /// The planner's own figure for its plan (`Plan::final_size`; bounded BRULE's is biased
    /// low); NaN for the privileged row.
    #[serde(default = "nan")]
    pub planner_size: f64,
    /// Mean over the configurations of (plan mass - privileged mass).
    pub regret: f64,
    /// Configurations evaluated (those where the privileged BRM found a plan).
    pub eval_samples: usize,
    /// The plan: `S`, roadmap node ids, `G`, separated by spaces.
    pub plan: String,
    /// Start, map frame, m.
    pub start_x_m: f64,
    /// Start, map frame, m.
    pub start_y_m: f64,
    /// Goal, map frame, m.
    pub goal_x_m: f64,
    /// Goal, map frame, m.
    pub goal_y_m: f64,
}

impl Row {
    /// The identity of a row: (environment, trial, planner, size).
    pub fn key(&self) -> (String, usize, String, usize) {
        (
            self.env.clone(),
            self.trial,
            self.planner.clone(),
            self.size,
        )
    }
}

fn nan() -> f64 {
    f64::NAN
}

/// The identity of a row: (environment, trial, planner, size).
pub type RowKey = (String, usize, String, usize);

/// Two rows agree if every column but the wall time is equal (NaN equal to NaN).
pub fn same_result(a: &Row, b: &Row) -> bool {
    let f = |x: f64, y: f64| x == y || (x.is_nan() && y.is_nan());
    a.key() == b.key()
        && a.status == b.status
        && a.timed_out == b.timed_out
        && f(a.expected_size, b.expected_size)
        && f(a.expected_size_se, b.expected_size_se)
        && f(a.exact_size, b.exact_size)
        && f(a.planner_size, b.planner_size)
        && f(a.regret, b.regret)
        && a.eval_samples == b.eval_samples
        && a.plan == b.plan
}

/// Rows of one file with their line numbers (1-based, the header is line 1). A missing file
/// has none. A torn last line (a kill during a write) is ignored, and cut off the file first
/// when `repair` is set.
fn read_file(path: &Path, repair: bool) -> Result<Vec<(Row, u64)>, RunError> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => {
            return Err(RunError::Io {
                path: path.to_path_buf(),
                source,
            });
        }
    };
    let complete = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    if repair && complete < bytes.len() {
        let io = |source| RunError::Io {
            path: path.to_path_buf(),
            source,
        };
        let f = OpenOptions::new().write(true).open(path).map_err(io)?;
        f.set_len(complete as u64).map_err(io)?;
    }
    let csv_err = |line: u64, message: String| RunError::Csv {
        path: path.to_path_buf(),
        message: format!("line {line}: {message}"),
    };
    let mut reader = csv::Reader::from_reader(bytes.get(..complete).unwrap_or(&[]));
    let headers = reader
        .headers()
        .map_err(|e| csv_err(1, e.to_string()))?
        .clone();
    let mut out = Vec::new();
    let mut record = csv::StringRecord::new();
    loop {
        let line = reader.position().line();
        match reader.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {
                let line = record.position().map_or(line, |p| p.line());
                let row: Row = record
                    .deserialize(Some(&headers))
                    .map_err(|e| csv_err(line, e.to_string()))?;
                out.push((row, line));
            }
            Err(e) => return Err(csv_err(line, e.to_string())),
        }
    }
    Ok(out)
}

/// Rows read so far, by key, with where each came from.
#[derive(Debug, Default)]
pub struct RowSet {
    rows: BTreeMap<RowKey, (Row, PathBuf, u64)>,
    /// Identical copies from other files that were kept once.
    pub duplicates: usize,
}

impl RowSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the rows of `path` (see the module docs). `identical_across_files`: accept an
    /// identical copy of a row read from another file (merge of overlapping inputs).
    pub fn add_file(
        &mut self,
        path: &Path,
        repair: bool,
        identical_across_files: bool,
    ) -> Result<(), RunError> {
        for (row, line) in read_file(path, repair)? {
            let key = row.key();
            if let Some((prev, prev_path, prev_line)) = self.rows.get(&key) {
                let same = same_result(prev, &row);
                if same && identical_across_files && prev_path != path {
                    self.duplicates += 1;
                    continue;
                }
                return Err(RunError::Csv {
                    path: path.to_path_buf(),
                    message: format!(
                        "line {line}: the row for environment {:?}, trial {}, planner {} size {} {} the row at {}:{prev_line}",
                        key.0,
                        key.1,
                        key.2,
                        key.3,
                        if same { "repeats" } else { "conflicts with" },
                        prev_path.display()
                    ),
                });
            }
            self.rows.insert(key, (row, path.to_path_buf(), line));
        }
        Ok(())
    }

    /// Whether a row with this key was read.
    pub fn contains(&self, key: &RowKey) -> bool {
        self.rows.contains_key(key)
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The rows, in key order.
    pub fn into_rows(self) -> Vec<Row> {
        self.rows.into_values().map(|(r, _, _)| r).collect()
    }
}

/// The rows of one results file, refusing repeated keys (see [`RowSet::add_file`]).
pub fn read_rows(path: &Path, repair: bool) -> Result<Vec<Row>, RunError> {
    let mut set = RowSet::new();
    set.add_file(path, repair, false)?;
    let mut rows: Vec<(Row, u64)> = set
        .rows
        .into_values()
        .map(|(r, _, line)| (r, line))
        .collect();
    rows.sort_by_key(|(_, line)| *line);
    Ok(rows.into_iter().map(|(r, _)| r).collect())
}

/// The rows of several files (report), refusing any key read twice.
pub fn read_all(files: &[PathBuf]) -> Result<Vec<Row>, RunError> {
    let mut set = RowSet::new();
    for f in files {
        set.add_file(f, false, false)?;
    }
    Ok(set.into_rows())
}
