//! `brule analyze LOG... [--out DIR]`: offline re-estimate of each run log, cross-track and
//! goal error, per-run and per-planner statistics, tables, JSON, TUM files and plots.
use std::path::PathBuf;
use std::process::ExitCode;

use crate::analysis::AnalysisOptions;
use crate::analysis::pipeline::{AnalysisProgress, analyze_logs};
use crate::analysis::report::markdown;

/// Smallest `--spacing-m`: 1 mm (finer than any path follower's accuracy).
pub const MIN_SPACING_M: f64 = 1e-3;
/// Largest `--spacing-m`: 10 km.
pub const MAX_SPACING_M: f64 = 1e4;

/// Arguments of `brule analyze`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Run logs written by `brule run --log`: the path given to `--log` (`run.mcap` or `run`),
    /// the rosbag2 bag directory it made, or an MCAP file.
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
    /// RPE pose pairs this many frames apart (evo's `--delta`, unit frames).
    #[arg(long, default_value_t = 1)]
    pub rpe_delta: usize,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs the analysis; exits non-zero if any log failed (the others are still reported).
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if !(args.spacing_m.is_finite() && (MIN_SPACING_M..=MAX_SPACING_M).contains(&args.spacing_m)) {
        anyhow::bail!(
            "--spacing-m must be in [{MIN_SPACING_M}, {MAX_SPACING_M}] m, got {} (the nominal path is resampled at this spacing; \
             the number of samples per log is also bounded, see `analysis::MAX_NOMINAL_SAMPLES`)",
            args.spacing_m
        );
    }
    let options = AnalysisOptions {
        spacing_m: args.spacing_m,
        smooth: args.smooth,
        rpe_delta_frames: args.rpe_delta,
        condition: None,
    };
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(args.logs.len() as u64)
    };
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} {msg}",
    ) {
        bar.set_style(style);
    }
    let analysis = analyze_logs(&args.logs, &options, &mut |p| match p {
        AnalysisProgress::Started { path, .. } => bar.set_message(path.display().to_string()),
        AnalysisProgress::Finished { .. } => bar.inc(1),
    });
    bar.finish_and_clear();
    for (path, e) in &analysis.failures {
        eprintln!("error: {}: {e}", path.display());
    }
    for r in &analysis.runs {
        if let Some(why) = &r.truncated {
            eprintln!(
                "warning: {}: unfinished run log ({why}); analysed every complete message. \
                 `brule log recover` rewrites it into a valid, indexed MCAP for other readers",
                r.log_path.display()
            );
        }
        for d in &r.damaged {
            eprintln!(
                "warning: {}: damaged run log: {d}; analysed every intact chunk around it",
                r.log_path.display()
            );
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spacing_outside_its_range_is_a_clear_error() {
        for spacing_m in [1e-300, 0.0, -1.0, f64::NAN, 1e300] {
            let e = run(Args {
                logs: vec![PathBuf::from("none.mcap")],
                out: PathBuf::from("unused"),
                spacing_m,
                smooth: false,
                rpe_delta: 1,
                quiet: true,
            })
            .unwrap_err()
            .to_string();
            assert!(e.contains("--spacing-m"), "{spacing_m}: {e}");
        }
    }
}
