//! `brule soak [SIM_CONFIG] --robot ROBOT_CONFIG --duration-s 3600 [--out DIR]`: the robot stack
//! over DDS against `brule simulate` for a long time (see [`crate::soak`]): the robot patrols
//! between the start and the goal until the duration has passed while its vitals go into
//! `DIR/vitals.csv` every `--sample-s`; then `DIR/soak.md` (the targets, met or not) and
//! `DIR/soak.png`. The run log is `DIR/soak.mcap`. Exits non-zero when a target is missed.
//! DDS runs only in a private network namespace, as for `brule trial --hil`.
use std::path::PathBuf;
use std::process::ExitCode;

use crate::hil::spot_driver::DriverProfile;
use crate::hil::trial::{HilRun, HilSides, check_sides_match, domain_of_run, run_hil};
use crate::map::Map;
use crate::runtime::{Launch, PlannerKind, presence};

/// Arguments of `brule soak`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Exit status: 0 if the robot patrolled for the whole duration and every \
target was met; 1 otherwise; 128 + N when stopped by signal N (the robot is commanded to stop \
and the log closed first; what was sampled is judged all the same)."
)]
pub struct Args {
    /// The simulator's launch config.
    #[arg(default_value = "launch-configs/hil-sim.yaml")]
    pub config: PathBuf,
    /// The robot side's launch config (`robot.kind: ros`).
    #[arg(long, default_value = "launch-configs/hil-robot.yaml")]
    pub robot: PathBuf,
    /// How long the robot patrols, s of wall time (10 to 86400; the leg under way then is
    /// finished).
    #[arg(long, default_value_t = 3600.0)]
    pub duration_s: f64,
    /// Wall time between two samples of the vitals, s (0.5 to 600).
    #[arg(long, default_value_t = crate::runtime::config::DEFAULT_VITALS_INTERVAL_S)]
    pub sample_s: f64,
    /// Output directory: vitals.csv, soak.md, soak.png, soak.mcap, the simulator's files.
    #[arg(long, default_value = "out/soak")]
    pub out: PathBuf,
    /// Planner of the robot side.
    #[arg(long, value_enum, default_value_t = PlannerKind::Brule)]
    pub planner: PlannerKind,
    /// Noise seed of the simulator (and its presence draw).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The simulator plays this robot driver's ROS 2 interface (as `brule trial --hil
    /// --profile`).
    #[arg(long, value_enum)]
    pub profile: Option<DriverProfile>,
    /// Replace an earlier soak's files in `--out`.
    #[arg(long)]
    pub overwrite: bool,
}

/// Extra simulated time beyond the soak's duration for the last leg, s.
const LAST_LEG_ALLOWANCE_S: f64 = 900.0;

/// Runs `brule soak`.
pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let check = |name: &str, v: f64, lo: f64, hi: f64| {
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(anyhow::anyhow!("--{name} must be in [{lo}, {hi}], got {v}"))
        }
    };
    let duration_s = check("duration-s", args.duration_s, 10.0, 86_400.0)?;
    let sample_s = check("sample-s", args.sample_s, 0.5, 600.0)?;
    let mut sim = Launch::load(&args.config)?;
    let mut robot = Launch::load(&args.robot)?;
    super::netns::enter_private_netns("soak", "brule soak")?;
    let csv = args.out.join("vitals.csv");
    super::check_overwrite(&csv, args.overwrite)?;
    super::check_overwrite(&args.out.join("soak.mcap"), args.overwrite)?;
    std::fs::create_dir_all(&args.out)?;
    if sim.config.sim.is_none() && args.profile.is_some() {
        sim.config.sim = Some(crate::hil::default_sim_section(&sim)?);
    }
    let Some(physics) = sim.config.sim.as_mut().map(|s| &mut s.physics) else {
        anyhow::bail!(
            "{}: the simulator's config has no `sim` section (or play a robot driver with \
             --profile)",
            sim.file.display()
        );
    };
    // The simulator outlives the patrol by the last leg (within the key's range of a day).
    physics.max_duration_s = physics
        .max_duration_s
        .max((duration_s + LAST_LEG_ALLOWANCE_S).min(*crate::config::DURATION_RANGE_S.end()));
    check_sides_match(&sim, &robot)?;
    robot.config.run.patrol_until_s = Some(duration_s);
    robot.config.run.vitals_csv = Some(csv.clone());
    robot.config.run.vitals_interval_s = sample_s;
    let period_s = 1.0 / robot.config.execution.control_rate_hz;
    let map = Map::load(&sim.config.map)?;
    let present_ids = presence(&sim, &map, Some(args.seed))?;
    let sides = HilSides {
        robot,
        exe: super::self_exe::brule_executable("simulate")?,
        profile: args.profile,
    };
    let run_id = format!("soak-{}-seed{}", args.planner.name(), args.seed);
    let run = HilRun {
        sim: &sim,
        run_id: &run_id,
        planner: args.planner,
        seed: args.seed,
        present_ids,
        masked_ids: Vec::new(),
        log: args.out.join("soak.mcap"),
        work_dir: &args.out,
        domain_id: domain_of_run(0),
    };
    eprintln!(
        "soak: patrolling for {duration_s:.0} s, vitals every {sample_s} s into {}",
        csv.display()
    );
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let (summary, signal) = rt.block_on(async {
        let (cancel_tx, cancel_rx) = tokio::sync::watch::channel(false);
        let signal = super::run::cancel_on_stop_signals(cancel_tx, "stopping the soak");
        (run_hil(&sides, &run, cancel_rx).await, signal)
    });
    // What was sampled is judged whatever ended the run.
    let (legs, run_text, run_ok) = match &summary {
        Ok(s) => (
            s.patrol_legs.unwrap_or(0),
            s.to_string(),
            s.reached && s.log_error.is_none(),
        ),
        Err(e) => (0, format!("the robot side failed: {e}"), false),
    };
    let table = crate::soak::VitalsTable::read(&csv)?;
    let verdict = crate::soak::judge(&table, period_s, legs, &csv)?;
    let report = crate::soak::markdown(&verdict, &table, duration_s);
    let md = args.out.join("soak.md");
    std::fs::write(
        &md,
        format!("# Soak: {run_id}\n\n{report}\n## The run\n\n```text\n{run_text}\n```\n"),
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", md.display()))?;
    let png = args.out.join("soak.png");
    crate::soak::plot(&table, period_s, &png)?;
    super::write_stdout(&format!(
        "{run_text}\n\n{report}\nwritten: {}, {}, {}\n",
        csv.display(),
        md.display(),
        png.display()
    ))?;
    if let Some(code) = signal.exit_code() {
        return Ok(code);
    }
    Ok(if run_ok && verdict.passed() {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
