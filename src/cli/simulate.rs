//! `brule simulate CONFIG [--seed N] [--actuation-lag-s S]`: the simulated robot of a launch
//! config as a ROS 2 node, for hardware-in-the-loop runs of `brule run` (see
//! [`crate::hil`] and the README's "Hardware-in-the-loop"). Runs on the wall clock until
//! Ctrl-C, SIGTERM or the config's `sim.physics.max_duration_s`; then prints the true final
//! pose and the true goal error.
use std::path::PathBuf;
use std::process::ExitCode;

use crate::hil::{SimulateOptions, simulate};
use crate::runtime::Launch;

/// Arguments of `brule simulate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The simulator's launch config (launch-configs/hil-sim.yaml).
    pub config: PathBuf,
    /// Seed of the simulation noise and presence draw (default: the config's run.seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Delay between a cmd_vel's arrival and its effect on the simulated base, s (0..=2).
    #[arg(long, default_value_t = 0.05)]
    pub actuation_lag_s: f64,
}

/// Runs `brule simulate`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let launch = Launch::load(&args.config)?;
    let options = SimulateOptions {
        seed: args.seed,
        actuation_lag_s: args.actuation_lag_s,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let summary = rt.block_on(async move {
        let (cancel_tx, cancel_rx) = tokio::sync::watch::channel(false);
        let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
        tokio::spawn(async move {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => eprintln!("Ctrl-C: stopping the simulator"),
                _ = term.recv() => eprintln!("SIGTERM: stopping the simulator"),
            }
            let _ = cancel_tx.send(true);
        });
        anyhow::Ok(simulate(launch, options, cancel_rx).await?)
    })?;
    super::write_stdout(&format!("{summary}\n"))?;
    Ok(if summary.publish_errors == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
