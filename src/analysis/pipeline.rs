//! Log files in, analysis out: read each log, re-estimate, analyse, aggregate, with a progress
//! bar. The library side of `brule analyze` and `brule trial`.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};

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
    let reference = reestimate(&data, options.smooth)?;
    let run = analyze_run(&data, reference, options)?;
    Ok((run, data.metadata.landmarks.clone()))
}

/// Analyses every log (a failing log is reported, the others go on), showing a progress bar
/// on stderr when `progress` is true.
pub fn analyze_logs(paths: &[PathBuf], options: &AnalysisOptions, progress: bool) -> Analysis {
    let bar = if progress {
        ProgressBar::new(paths.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    if let Ok(style) =
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {msg}")
    {
        bar.set_style(style);
    }
    let mut out = Analysis {
        runs: Vec::new(),
        planners: Vec::new(),
        failures: Vec::new(),
        landmarks: Vec::new(),
    };
    for path in paths {
        bar.set_message(path.display().to_string());
        match analyze_log(path, options) {
            Ok((run, landmarks)) => {
                if out.landmarks.is_empty() {
                    out.landmarks = landmarks;
                }
                out.runs.push(run);
            }
            Err(e) => out.failures.push((path.clone(), e)),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    out.planners = summarize(&out.runs, options.spacing_m);
    out
}

impl Analysis {
    /// Writes the report files into `out_dir`.
    pub fn write(&self, out_dir: &Path) -> Result<ReportFiles, AnalysisError> {
        write_report(out_dir, &self.runs, &self.planners, &self.landmarks)
    }
}
