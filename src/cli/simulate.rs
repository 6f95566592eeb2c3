//! `brule simulate CONFIG [--seed N] [--actuation-lag-s S] [--stop-on-stdin-eof]`: the
//! simulated robot of a launch config as a ROS 2 node, for hardware-in-the-loop runs of
//! `brule run` (see [`crate::hil`] and the README's "Hardware-in-the-loop"). Runs on the wall
//! clock until Ctrl-C, SIGTERM, the end of its standard input (with `--stop-on-stdin-eof`:
//! how `brule trial --hil` stops it, and why a simulator never outlives its trial) or the
//! config's `sim.physics.max_duration_s`; then prints the true final pose and the true goal
//! error.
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
    /// Delay between a cmd_vel's arrival and its effect on the simulated base, s (0..=2;
    /// default: the config's sim.physics.actuation_lag_s).
    #[arg(long)]
    pub actuation_lag_s: Option<f64>,
    /// Also stop when standard input closes (the parent process is done or gone).
    #[arg(long)]
    pub stop_on_stdin_eof: bool,
    /// Play a robot driver's ROS 2 interface: `spot-ros2` is the public Spot driver
    /// (spot_ros2) with `spot_name:=spot`: its frames, live rectified calibration, rolled
    /// cameras on /tf_static, bgr8 images, claim/power_on/stand services and 0.125 s command
    /// hold. The config may then be a real robot's (launch-configs/spot-ros2.yaml): without a
    /// `sim:` section the world is the map, presence drawn from its LEPD with the seed.
    #[arg(long, value_enum)]
    pub profile: Option<crate::hil::spot_driver::DriverProfile>,
    /// Use this map instead of the config's (the same robot at another site).
    #[arg(long)]
    pub map: Option<PathBuf>,
}

/// Runs `brule simulate`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let launch = Launch::load_with_map(&args.config, args.map.as_deref())?;
    let options = SimulateOptions {
        seed: args.seed,
        actuation_lag_s: args.actuation_lag_s,
        profile: args.profile,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let stop_on_eof = args.stop_on_stdin_eof;
    let summary = rt.block_on(async move {
        let (cancel_tx, cancel_rx) = tokio::sync::watch::channel(false);
        if stop_on_eof {
            let tx = cancel_tx.clone();
            // A plain thread: reading stdin blocks, and nothing else reads it.
            std::thread::spawn(move || {
                let _ = std::io::copy(&mut std::io::stdin().lock(), &mut std::io::sink());
                let _ = tx.send(true);
            });
        }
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
