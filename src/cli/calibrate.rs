//! `brule calibrate LOG... [--against truth|reference] [--out model.yaml]`: fits the robot
//! model's odometry and range/bearing noise to logged runs by maximum likelihood
//! ([`crate::analysis::calibrate`]), prints every parameter with its 95 % interval, and writes
//! the keys of a `model:` section a launch config takes with `model: {file: ...}`.
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use crate::analysis::calibrate::{CalibrationReference, calibrate};
use crate::runlog::read_run_log;

/// Arguments of `brule calibrate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Run logs (as `brule analyze` takes them).
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// What the fit compares with: the simulator's truth (simulated logs), the innovations'
    /// likelihood (a real robot's logs: no reference needed), or the smoothed re-estimate
    /// (biased for odometry; see --help of each value).
    #[arg(long, value_enum, default_value_t = CalibrationReference::Truth)]
    pub against: CalibrationReference,
    /// Write the fitted `model:` keys here (YAML).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace `--out` if it exists.
    #[arg(long)]
    pub overwrite: bool,
}

/// Runs `brule calibrate`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if let Some(out) = &args.out {
        super::check_overwrite(out, args.overwrite)?;
    }
    let logs = args
        .logs
        .iter()
        .map(|p| read_run_log(p).with_context(|| format!("reading {}", p.display())))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let fit = calibrate(&logs, args.against)?;
    if fit.increments == 0 {
        anyhow::bail!(
            "no odometry increment could be compared with the {} in these logs",
            match args.against {
                CalibrationReference::Truth => "truth",
                CalibrationReference::Reference | CalibrationReference::Innovations => {
                    "re-estimate"
                }
            }
        );
    }
    super::write_stdout(&fit.report())?;
    if let Some(out) = &args.out {
        std::fs::write(out, fit.model_yaml())
            .with_context(|| format!("writing {}", out.display()))?;
        eprintln!("model written to {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}
