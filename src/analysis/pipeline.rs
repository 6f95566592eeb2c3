//! Log files in, analysis out: read each log, re-estimate, analyse, aggregate. The library side
//! of `brule analyze` and `brule trial`; progress goes to a callback ([`AnalysisProgress`]), and
//! the command line draws the bar (evo's split of library and thin CLI).

use std::path::{Path, PathBuf};

use super::reestimate::reestimate;
use super::report::{ReportFiles, write_report};
use super::{AnalysisError, AnalysisOptions, PlannerSummary, RunAnalysis, analyze_run, summarize};
use crate::runlog::{LandmarkInfo, read_run_log};

/// Everything an analysis of several logs produced.
#[derive(Debug)]
pub struct Analysis {
    /// One per log that could be analysed, in the order given.
    pub runs: Vec<RunAnalysis>,
    /// Per planner.
    pub planners: Vec<PlannerSummary>,
    /// Logs that could not be analysed, with the reason.
    pub failures: Vec<(PathBuf, AnalysisError)>,
    /// The map's landmarks (from the first log), for plots.
    pub landmarks: Vec<LandmarkInfo>,
    /// The condition of the runs (from [`AnalysisOptions::condition`]), for titles.
    pub condition: Option<String>,
}

/// Where an analysis of several logs is, for a progress display.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AnalysisProgress<'a> {
    /// About to analyse log `index` (0-based) of `total`.
    Started {
        /// The log.
        path: &'a Path,
        /// Its position.
        index: usize,
        /// How many logs there are.
        total: usize,
    },
    /// Log `index` is done (analysed or failed).
    Finished {
        /// The log.
        path: &'a Path,
        /// Its position.
        index: usize,
        /// How many logs there are.
        total: usize,
        /// Whether it could be analysed.
        ok: bool,
    },
}

/// Reads, re-estimates and analyses one log.
pub fn analyze_log(
    path: &Path,
    options: &AnalysisOptions,
) -> Result<(RunAnalysis, Vec<LandmarkInfo>), AnalysisError> {
    let data = read_run_log(path)?;
    if let Some(reason) = &data.truncated {
        tracing::warn!(
            "{}: log is incomplete ({reason}); analysing the {} complete chunks",
            path.display(),
            data.chunks
        );
    }
    for d in &data.damaged {
        tracing::warn!(
            "{}: damaged log: {d}; analysing every intact chunk around it",
            path.display()
        );
    }
    let reference = reestimate(&data, options.smooth)?;
    let run = analyze_run(&data, reference, options)?;
    Ok((run, data.metadata.landmarks.clone()))
}

/// Analyses every log (a failing log is reported, the others go on), telling `progress` before
/// and after each one.
pub fn analyze_logs(
    paths: &[PathBuf],
    options: &AnalysisOptions,
    progress: &mut dyn FnMut(AnalysisProgress<'_>),
) -> Analysis {
    let mut out = Analysis {
        runs: Vec::new(),
        planners: Vec::new(),
        failures: Vec::new(),
        landmarks: Vec::new(),
        condition: options.condition.clone(),
    };
    let total = paths.len();
    for (index, path) in paths.iter().enumerate() {
        progress(AnalysisProgress::Started { path, index, total });
        let ok = match analyze_log(path, options) {
            Ok((run, landmarks)) => {
                if out.landmarks.is_empty() {
                    out.landmarks = landmarks;
                }
                out.runs.push(run);
                true
            }
            Err(e) => {
                out.failures.push((path.clone(), e));
                false
            }
        };
        progress(AnalysisProgress::Finished {
            path,
            index,
            total,
            ok,
        });
    }
    out.planners = summarize(&out.runs, options.spacing_m);
    out
}

/// A progress callback that ignores everything.
pub fn no_progress(_: AnalysisProgress<'_>) {}

impl Analysis {
    /// Writes the report files into `out_dir`.
    pub fn write(&self, out_dir: &Path) -> Result<ReportFiles, AnalysisError> {
        write_report(
            out_dir,
            &self.runs,
            &self.planners,
            &self.landmarks,
            self.condition.as_deref(),
        )
    }
}
