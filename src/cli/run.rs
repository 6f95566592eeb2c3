//! `brule run CONFIG [--planner ...] [--seed ...] [--log PATH] [--realtime true|false]`: runs
//! the robot stack from a launch config, prints progress (plan, nodes reached with pose and
//! uncertainty, watchdog holds) and a final summary, and exits non-zero unless the goal was
//! reached. `--patrol-until-s S` drives back and forth between the start and the goal until S
//! seconds have passed; `--vitals CSV` samples the process's vitals (a soak, `brule soak`).
//! Ctrl-C, SIGTERM and SIGHUP command the robot to stop, close the log and exit with
//! 128 + the signal's number (130, 143, 129). An existing run log is not replaced unless
//! `--overwrite` is given.
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicI32, Ordering};

use tokio::sync::watch;

use crate::runtime::{Launch, PlannerKind, RunOptions};

/// Exit status of a run stopped by a signal: 128 + the signal number, as shells report it.
pub const SIGNAL_EXIT_BASE: i32 = 128;

/// Arguments of `brule run`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Exit status: 0 if the goal was reached and the log (if any) written; \
1 otherwise; 128 + N when stopped by signal N (Ctrl-C/SIGINT 130, SIGTERM 143, SIGHUP 129): \
the robot is commanded to stop and the log is closed first."
)]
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
    /// Use this map instead of the config's (the same robot at another site).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Patrol: once at the goal, drive back to the start, then to the goal again, and so on,
    /// until this many seconds of run time have passed (the leg under way is finished; 0 < S
    /// <= 86400; default: the config's run.patrol_until_s, else one leg).
    #[arg(long, value_name = "S")]
    pub patrol_until_s: Option<f64>,
    /// Sample this process's memory, descriptors, threads, control-period jitter and queue
    /// depths into this CSV every run.vitals_interval_s (10 s) of wall time.
    #[arg(long, value_name = "CSV")]
    pub vitals: Option<PathBuf>,
}

/// The number of the stop signal received, once one is (0 before).
#[derive(Clone, Debug, Default)]
pub struct StopSignal(Arc<AtomicI32>);

impl StopSignal {
    /// The exit code for the signal received, if one was.
    pub fn exit_code(&self) -> Option<ExitCode> {
        let n = self.0.load(Ordering::SeqCst);
        let code = u8::try_from(SIGNAL_EXIT_BASE + n).unwrap_or(u8::MAX);
        (n > 0).then_some(ExitCode::from(code))
    }
}

/// Listens for SIGINT (Ctrl-C), SIGTERM and SIGHUP; the first one turns `cancel` true (the
/// pipeline then stops the robot and the log is closed) and is remembered in the returned
/// [`StopSignal`]. Must be called inside a tokio runtime.
pub fn cancel_on_stop_signals(cancel: watch::Sender<bool>, what: &'static str) -> StopSignal {
    let received = StopSignal::default();
    let flag = received.0.clone();
    tokio::spawn(async move {
        match wait_for_stop_signal().await {
            Ok((n, name)) => {
                eprintln!("{name}: {what}");
                flag.store(n, Ordering::SeqCst);
                let _ = cancel.send(true);
            }
            Err(e) => eprintln!("warning: cannot listen for stop signals: {e}"),
        }
    });
    received
}

#[cfg(unix)]
async fn wait_for_stop_signal() -> std::io::Result<(i32, &'static str)> {
    use tokio::signal::unix::{SignalKind, signal};
    let mut int = signal(SignalKind::interrupt())?;
    let mut term = signal(SignalKind::terminate())?;
    let mut hup = signal(SignalKind::hangup())?;
    // Signal numbers are the same on every Linux and macOS target.
    Ok(tokio::select! {
        _ = int.recv() => (2, "Ctrl-C (SIGINT)"),
        _ = term.recv() => (15, "SIGTERM"),
        _ = hup.recv() => (1, "SIGHUP"),
    })
}

#[cfg(not(unix))]
async fn wait_for_stop_signal() -> std::io::Result<(i32, &'static str)> {
    tokio::signal::ctrl_c().await?;
    Ok((2, "Ctrl-C"))
}

/// Runs `brule run`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let options = RunOptions {
        planner: args.planner,
        seed: args.seed,
        log: args.log,
        realtime: args.realtime,
        patrol_until_s: args.patrol_until_s,
        vitals_csv: args.vitals,
        ..RunOptions::default()
    };
    let launch =
        Launch::load_with_map(&args.config, args.map.as_deref())?.with_overrides(&options)?;
    if let Some(log) = &launch.config.run.log {
        super::check_overwrite(log, args.overwrite)?;
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let (summary, signal) = rt.block_on(async move {
        let (cancel_tx, cancel_rx) = watch::channel(false);
        let signal = cancel_on_stop_signals(cancel_tx, "stopping the robot");
        let summary =
            crate::runtime::run_launch(launch, RunOptions::default(), cancel_rx, true).await;
        (summary, signal)
    });
    let summary = summary?;
    super::write_stdout(&format!("{summary}\n"))?;
    if let Some(code) = signal.exit_code() {
        return Ok(code);
    }
    Ok(if summary.reached && summary.log_error.is_none() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
