//! `brule run CONFIG [--planner ...] [--seed ...] [--log PATH] [--realtime true|false]`: runs
//! the robot stack from a launch config, prints progress (plan, nodes reached with pose and
//! uncertainty, watchdog holds) and a final summary, and exits non-zero unless the goal was
//! reached. Ctrl-C commands the robot to stop, closes the log and exits non-zero. An existing
//! run log is not replaced unless `--overwrite` is given.
use std::path::PathBuf;
use std::process::ExitCode;

use crate::runtime::{Launch, PlannerKind, RunOptions};

/// Arguments of `brule run`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The launch config (launch-configs/*.yaml).
    pub config: PathBuf,
    /// Planner: brule, brule-e or brm-optimistic (default: the config's planner.kind).
    #[arg(long, value_enum)]
    pub planner: Option<PlannerKind>,
    /// Seed of the simulation noise and presence draw (default: the config's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Write an MCAP run log here (default: the config's run.log).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Pace to the wall clock (true) or run the simulated robot as fast as it goes (false).
    #[arg(long)]
    pub realtime: Option<bool>,
    /// Replace the run log if the file exists (default: refuse).
    #[arg(long)]
    pub overwrite: bool,
}

/// Runs `brule run`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let options = RunOptions {
        planner: args.planner,
        seed: args.seed,
        log: args.log,
        realtime: args.realtime,
        ..RunOptions::default()
    };
    let launch = Launch::load(&args.config)?.with_overrides(&options)?;
    if let Some(log) = &launch.config.run.log {
        super::check_overwrite(log, args.overwrite)?;
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let summary = rt.block_on(async move {
        let (cancel_tx, cancel_rx) = tokio::sync::watch::channel(false);
        tokio::spawn(async move {
            if tokio::signal::ctrl_c().await.is_ok() {
                eprintln!("Ctrl-C: stopping the robot");
                let _ = cancel_tx.send(true);
            }
        });
        crate::runtime::run_launch(launch, RunOptions::default(), cancel_rx, true).await
    })?;
    super::write_stdout(&format!("{summary}\n"))?;
    Ok(if summary.reached && summary.log_error.is_none() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
