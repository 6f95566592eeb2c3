//! `brule trial CONFIG --planners brule,brule-e --runs 6 [--out DIR]`: the paper's real-world
//! experiment on the simulated robot (see [`crate::trial`]): every planner's plan executed
//! `--runs` times across the presence configurations of the map's mutex pair, each run
//! logged, then every log analysed. Prints the per-planner and per-run tables; exits non-zero
//! if a run did not reach its goal or a log could not be analysed (everything else is still
//! written). Ctrl-C, SIGTERM and SIGHUP stop the running robot, close its log and end the
//! trial with exit status 128 + the signal's number, as `brule run` does.
//!
//! `--hil ROBOT_CONFIG`: each run through two processes over DDS (see [`crate::hil::trial`]).
//! DDS then runs only in a private network namespace: when this process is not in one, it
//! re-executes itself under `unshare --net` (as root, or with `--map-root-user` where user
//! namespaces are allowed) with `lo` up, and refuses with the reason when neither works.
use std::path::PathBuf;
use std::process::ExitCode;

use crate::analysis::AnalysisOptions;
use crate::analysis::report::markdown;
use crate::runtime::{Launch, PlannerKind};
use indicatif::{ProgressBar, ProgressStyle};

use crate::hil::trial::HilSides;
use crate::trial::{AbsenceMode, TrialProgress, TrialSpec, run_trial, write_analysis};

/// Arguments of `brule trial`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Exit status: 0 if every run reached its goal and every log was analysed; \
1 otherwise; 128 + N when stopped by signal N (Ctrl-C/SIGINT 130, SIGTERM 143, SIGHUP 129): \
the running robot is commanded to stop and its log is closed first."
)]
pub struct Args {
    /// The launch config (a simulated robot: launch-configs/sim-killian.yaml).
    pub config: PathBuf,
    /// Planners, comma-separated: brule, brule-e, brm-optimistic.
    #[arg(long, value_delimiter = ',', default_value = "brule,brule-e")]
    pub planners: Vec<PlannerKind>,
    /// Runs per planner, split evenly over the presence configurations (1 to 10000).
    #[arg(long, default_value_t = 6,
          value_parser = clap::value_parser!(u64).range(1..=crate::trial::MAX_TRIAL_RUNS as u64))]
    pub runs: u64,
    /// Output directory: logs/ (one MCAP per run) and analysis/.
    #[arg(long, default_value = "out/trial")]
    pub out: PathBuf,
    /// Noise seed of run 0; run r uses seed + r, the same for every planner.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// How an absent landmark is absent: ignore-list (the tag stays, the online estimator
    /// ignores it, as on Spot) or physical (removed from the simulated world).
    #[arg(long, value_enum, default_value_t = AbsenceMode::IgnoreList)]
    pub absence: AbsenceMode,
    /// Use the Rauch-Tung-Striebel smoothed re-estimate as the reference.
    #[arg(long)]
    pub smooth: bool,
    /// Multiply the simulated odometry drift by this (the estimator's noise model is left as
    /// configured): how the result depends on odometry worse than the estimator assumes.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub odometry_drift_scale: f64,
    /// Replace the logs and analysis of an earlier trial in `--out` (default: refuse when
    /// `--out` already holds logs/ or analysis/).
    #[arg(long)]
    pub overwrite: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Hardware in the loop: the robot-side launch config (`robot.kind: ros`, e.g.
    /// launch-configs/hil-robot.yaml); each run is then a `brule simulate` process on CONFIG
    /// and this robot stack over DDS, in a private network namespace (real time).
    #[arg(long, value_name = "ROBOT_CONFIG")]
    pub hil: Option<PathBuf>,
    /// With --hil: the simulator plays this robot driver's ROS 2 interface (`brule simulate
    /// --profile`); CONFIG may then be the robot's own launch (e.g.
    /// launch-configs/spot-ros2.yaml for both sides), its world the map.
    #[arg(long, value_enum, requires = "hil")]
    pub profile: Option<crate::hil::spot_driver::DriverProfile>,
    /// Use this map instead of the configs' (both sides: the same robot at another site).
    #[arg(long)]
    pub map: Option<PathBuf>,
}

/// Refuses an `out` whose `logs/` or `analysis/` already holds files, unless `overwrite`.
fn refuse_an_earlier_trial(out: &std::path::Path, overwrite: bool) -> anyhow::Result<()> {
    for sub in ["logs", "analysis"] {
        let dir = out.join(sub);
        let used = std::fs::read_dir(&dir).is_ok_and(|mut d| d.next().is_some());
        if used && !overwrite {
            anyhow::bail!(
                "{} already holds an earlier trial's files; pass --overwrite to replace them, \
                 or choose another --out",
                dir.display()
            );
        }
    }
    Ok(())
}

/// The trial's progress bar over `runs` runs (hidden with `--quiet`).
fn progress_bar(quiet: bool, runs: usize) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(runs as u64)
    };
    if let Ok(style) = ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} runs, ETA {eta} {msg}",
    ) {
        bar.set_style(style);
    }
    bar
}

/// Runs `brule trial`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let launch = Launch::load_with_map(&args.config, args.map.as_deref())?;
    let hil = match &args.hil {
        Some(robot) => {
            let robot = Launch::load_with_map(robot, args.map.as_deref())?;
            super::netns::enter_private_netns("trial", "--hil")?;
            Some(HilSides {
                robot,
                exe: super::self_exe::brule_executable("simulate")?,
                profile: args.profile,
            })
        }
        None => None,
    };
    refuse_an_earlier_trial(&args.out, args.overwrite)?;
    let spec = TrialSpec {
        planners: args.planners,
        runs: args.runs as usize,
        seed: args.seed,
        absence: args.absence,
        out: args.out.clone(),
        analysis: AnalysisOptions {
            smooth: args.smooth,
            ..AnalysisOptions::default()
        },
        odometry_drift_scale: args.odometry_drift_scale,
        hil,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let bar = progress_bar(args.quiet, spec.planners.len() * spec.runs);
    let (outcome, signal) = rt.block_on(async {
        let (cancel_tx, cancel_rx) = tokio::sync::watch::channel(false);
        let signal =
            super::run::cancel_on_stop_signals(cancel_tx, "stopping the robot and the trial");
        let mut show = |p: TrialProgress<'_>| match p {
            TrialProgress::RunStarted { run_id, .. } => bar.set_message(run_id.to_string()),
            TrialProgress::RunFinished { done, .. } => bar.set_position(done as u64),
            TrialProgress::Analysing { logs } => {
                bar.set_position(0);
                bar.set_length(logs as u64);
                bar.set_message("analysing");
            }
            TrialProgress::LogAnalysed { done, .. } => bar.set_position(done as u64),
        };
        let outcome = run_trial(&launch, &spec, cancel_rx, &mut show).await;
        (outcome, signal)
    });
    bar.finish_and_clear();
    if let Some(code) = signal.exit_code() {
        if let Err(e) = &outcome {
            eprintln!("{e}");
        }
        return Ok(code);
    }
    let outcome = outcome?;
    use std::fmt::Write as _;
    // Written into a String (cannot fail), then to stdout once (which can).
    let mut text = String::new();
    let mut ok = true;
    for r in &outcome.runs {
        let s = &r.summary;
        let _ = writeln!(
            text,
            "{:<28} plan {:?}: {}{}",
            // The log's name: its bag directory (the run id), not the MCAP file inside.
            r.log
                .file_stem()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| format!("{}-r{}", r.planner.name(), r.index)),
            s.plan_nodes,
            if s.reached {
                "goal reached"
            } else {
                "goal NOT reached"
            },
            s.failure
                .as_ref()
                .map(|f| format!(" ({f})"))
                .unwrap_or_default()
        );
        ok &= s.reached && s.log_error.is_none();
    }
    for (path, e) in &outcome.analysis.failures {
        eprintln!("error: {}: {e}", path.display());
        ok = false;
    }
    let dir = write_analysis(&outcome, &args.out)?;
    let _ = writeln!(text);
    let _ = writeln!(
        text,
        "{}",
        markdown(&outcome.analysis.runs, &outcome.analysis.planners)
    );
    let _ = writeln!(
        text,
        "logs in {}, analysis in {}",
        args.out.join("logs").display(),
        dir.display()
    );
    super::write_stdout(&text)?;
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
