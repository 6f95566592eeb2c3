//! `brule analyze LOG... [--out DIR]`: offline re-estimate of each run log, cross-track and
//! goal error, per-run and per-planner statistics, tables, JSON, TUM files and plots.
use std::path::PathBuf;
use std::process::ExitCode;

use crate::analysis::AnalysisOptions;
use crate::analysis::pipeline::analyze_logs;
use crate::analysis::report::markdown;

/// Arguments of `brule analyze`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Run logs (MCAP files written by `brule run --log`).
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// Output directory for summary.md, runs.csv, planners.csv, analysis.json, tum/ and plots.
    #[arg(long, default_value = "analysis")]
    pub out: PathBuf,
    /// Spacing of the nominal-path samples, metres.
    #[arg(long, default_value_t = 1.0)]
    pub spacing_m: f64,
    /// Use the Rauch-Tung-Striebel smoothed re-estimate as the reference.
    #[arg(long)]
    pub smooth: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs the analysis; exits non-zero if any log failed (the others are still reported).
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if !(args.spacing_m.is_finite() && args.spacing_m > 0.0) {
        anyhow::bail!(
            "--spacing-m must be a positive number, got {}",
            args.spacing_m
        );
    }
    let options = AnalysisOptions {
        spacing_m: args.spacing_m,
        smooth: args.smooth,
    };
    let analysis = analyze_logs(&args.logs, &options, !args.quiet);
    for (path, e) in &analysis.failures {
        eprintln!("error: {}: {e}", path.display());
    }
    if analysis.runs.is_empty() {
        anyhow::bail!("no log could be analysed");
    }
    let files = analysis.write(&args.out)?;
    super::write_stdout(&format!(
        "{}\nwrote {} files to {}\n",
        markdown(&analysis.runs, &analysis.planners),
        files.files.len(),
        args.out.display()
    ))?;
    Ok(if analysis.failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
