//! The paper's real-world experiment on the simulated robot (`brule trial`): each planner's
//! plan executed several times under each presence configuration of the map's mutex pair,
//! every run logged, then all logs analysed in one go (offline re-estimate, cross-track and
//! goal error per run and per planner).
//!
//! In: a launch config (simulated robot), planners, a number of runs. Out: one MCAP log per
//! run under `OUT/logs/`, the analysis under `OUT/analysis/` (see [`crate::analysis`]).
//!
//! How absence is made, two ways ([`AbsenceMode`]):
//! - `ignore-list` (default, as the authors did on Spot; docs/REFERENCE.md, Robot side): every
//!   tag stays on the wall and the online estimator ignores the "absent" one. The offline re-estimate
//!   uses every detection, so it is a better reference than the online estimate.
//! - `physical`: the absent tag is removed from the simulated world; nobody sees it.
//!
//! Configurations: with a mutex group in the map, each member present in turn (the first
//! mutex group; the paper's tags 206/209), the runs split evenly and in order (runs 0-2 one
//! member, 3-5 the other, for 6 runs). Without one, configurations are drawn from the map's
//! LEPD, one per run. The plan is made per run from the same start belief and the planner's
//! fixed seed, so each planner follows the same plan in every run, as in the paper; the noise
//! seed is `seed + run index`, the same for every planner (paired runs).
//!
//! Hardware-in-the-loop ([`TrialSpec::hil`], `brule trial --hil ROBOT_CONFIG`): the same runs,
//! but each through two processes over DDS ([`crate::hil::trial`]): a `brule simulate` child
//! on the trial's config and `brule run`'s code on the robot-side config, logged and analysed
//! the same way. Only inside a private network namespace; real time, so not bit for bit.

use std::path::{Path, PathBuf};

use tokio::sync::watch;

use crate::analysis::AnalysisOptions;
use crate::analysis::pipeline::{Analysis, AnalysisProgress, analyze_logs};
use crate::hil::trial::{HilRun, HilRunError, HilSides, check_sides_match, domain_of_run, run_hil};
use crate::map::{GroupKind, Map};
use crate::runtime::{Launch, PlannerKind, RunOptions, RunSummary, RuntimeError, run_launch};

/// Most runs per planner a trial accepts (`--runs`): each run is a simulated mission of
/// seconds to minutes with its own log, so more is a mistake, not an experiment.
pub const MAX_TRIAL_RUNS: usize = 10_000;

/// How an "absent" landmark is made absent in a trial run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AbsenceMode {
    /// The tag stays; the online estimator ignores it (the paper's Spot runs).
    IgnoreList,
    /// The tag is removed from the simulated world.
    Physical,
}

/// A presence configuration of one run.
#[derive(Clone, Debug, PartialEq)]
pub struct Configuration {
    /// A short label for file names and tables, e.g. `present206`.
    pub label: String,
    /// Tags present in this configuration.
    pub present_ids: Vec<u32>,
    /// Tags absent in this configuration.
    pub absent_ids: Vec<u32>,
}

/// What to run.
#[derive(Clone, Debug)]
pub struct TrialSpec {
    /// Planners, in order.
    pub planners: Vec<PlannerKind>,
    /// Runs per planner.
    pub runs: usize,
    /// Noise seed of run 0 (run `r` uses `seed + r`).
    pub seed: u64,
    /// See [`AbsenceMode`].
    pub absence: AbsenceMode,
    /// Output directory.
    pub out: PathBuf,
    /// Analysis options.
    pub analysis: AnalysisOptions,
    /// Multiplies the simulated odometry drift (every `sim.physics.odometry` noise) while the
    /// estimator keeps its configured model: a robot whose odometry is worse than its
    /// estimator believes. 1 = the launch as written.
    pub odometry_drift_scale: f64,
    /// Hardware-in-the-loop: run each run through a `brule simulate` process (on the trial's
    /// launch) and this robot side over DDS instead of in one process. `None` = in process.
    pub hil: Option<HilSides>,
}

/// How far a trial has got, reported to the caller's callback (the CLI draws a progress bar
/// from it; the library prints nothing).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrialProgress<'a> {
    /// A run starts.
    RunStarted {
        /// Its id (also its log's file stem).
        run_id: &'a str,
        /// Runs finished so far.
        done: usize,
        /// Runs in the trial.
        total: usize,
    },
    /// A run finished.
    RunFinished {
        /// Whether it reached its goal.
        reached: bool,
        /// Runs finished so far (this one included).
        done: usize,
        /// Runs in the trial.
        total: usize,
    },
    /// Every run is done; the logs are being analysed.
    Analysing {
        /// Number of logs.
        logs: usize,
    },
    /// One more log analysed (or failed: the analysis reports which).
    LogAnalysed {
        /// Logs analysed so far.
        done: usize,
        /// Logs in the trial.
        total: usize,
    },
}

/// Errors that stop a trial.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The launch or map is unusable.
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    /// A file could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Asked for nothing, or for something this launch cannot do.
    #[error("{0}")]
    Invalid(String),
    /// A hardware-in-the-loop run could not be made.
    #[error(transparent)]
    Hil(#[from] HilRunError),
}

/// One executed run.
#[derive(Debug)]
pub struct TrialRun {
    /// The planner.
    pub planner: PlannerKind,
    /// Run index (0-based) within the planner.
    pub index: usize,
    /// The configuration.
    pub configuration: Configuration,
    /// Its log.
    pub log: PathBuf,
    /// What happened.
    pub summary: RunSummary,
}

/// What a trial produced.
#[derive(Debug)]
pub struct TrialOutcome {
    /// Every run, planner by planner.
    pub runs: Vec<TrialRun>,
    /// The analysis of every log.
    pub analysis: Analysis,
}

/// The configurations a trial cycles through (see the module doc); `count` only matters when
/// they are drawn from the LEPD.
pub fn configurations(map: &Map, count: usize, seed: u64) -> Vec<Configuration> {
    let all: Vec<u32> = map.landmarks().iter().map(|l| l.id).collect();
    let ids = |members: &[crate::lepd::LandmarkIndex]| -> Vec<u32> {
        members.iter().filter_map(|m| map.id_of_index(*m)).collect()
    };
    if let Some(group) = map
        .groups()
        .iter()
        .find(|g| matches!(g.kind, GroupKind::Mutex))
    {
        let members = ids(&group.members);
        return members
            .iter()
            .map(|&present| Configuration {
                label: format!("present{present}"),
                present_ids: all
                    .iter()
                    .copied()
                    .filter(|id| *id == present || !members.contains(id))
                    .collect(),
                absent_ids: members.iter().copied().filter(|m| *m != present).collect(),
            })
            .collect();
    }
    use rand::SeedableRng;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..count.max(1))
        .map(|k| {
            let (present_ids, absent_ids) = crate::runtime::draw_presence(map, &mut rng);
            Configuration {
                label: format!("draw{k}"),
                present_ids,
                absent_ids,
            }
        })
        .collect()
}

/// Which configuration run `index` of `runs` uses: contiguous blocks, as even as possible.
pub fn configuration_of_run(index: usize, runs: usize, configurations: usize) -> usize {
    if runs == 0 || configurations == 0 {
        return 0;
    }
    (index * configurations / runs).min(configurations - 1)
}

/// The command-line spelling of [`TrialSpec::odometry_drift_scale`].
pub const DRIFT_SCALE_FLAG: &str = "--odometry-drift-scale";

/// The simulated odometry drift of `physics` multiplied by `scale`, checked: the factor is a
/// finite number in [`crate::config::GAIN_RANGE`], and every scaled noise must still pass the
/// rule of the `sim.physics.odometry` key it stands for ([`crate::config::check_std_dev`]),
/// so a factor that makes the world's drift absurd is refused here, naming the flag and the
/// key, instead of every run aborting on NaN odometry.
pub fn scaled_odometry(
    file: &Path,
    physics: &crate::sensors::sim::SimParams,
    scale: f64,
) -> Result<crate::sensors::sim::OdometryNoise, crate::config::FlagError> {
    let range = crate::config::GAIN_RANGE;
    if !(scale.is_finite() && range.contains(&scale)) {
        return Err(crate::config::FlagError::new(
            DRIFT_SCALE_FLAG,
            format!("a finite factor in [{}, {}]", range.start(), range.end()),
            scale,
        ));
    }
    let o = physics.odometry_noise().scaled(scale);
    for (name, v) in [
        (
            "along_track_noise_m_per_sqrt_m",
            o.along_track_noise_m_per_sqrt_m,
        ),
        (
            "cross_track_noise_m_per_sqrt_m",
            o.cross_track_noise_m_per_sqrt_m,
        ),
        (
            "heading_noise_rad_per_sqrt_m",
            o.heading_noise_rad_per_sqrt_m,
        ),
        (
            "heading_noise_rad_per_sqrt_s",
            o.heading_noise_rad_per_sqrt_s,
        ),
        ("position_noise_m_per_sqrt_s", o.position_noise_m_per_sqrt_s),
    ] {
        crate::config::check_std_dev(
            file,
            &format!("sim.physics.odometry.{name}"),
            v,
            crate::config::ZeroStd::MeansNoiseless,
        )
        .map_err(|e| {
            crate::config::FlagError::new(
                DRIFT_SCALE_FLAG,
                format!("a factor that keeps every drift within its key's rule ({e})"),
                scale,
            )
        })?;
    }
    Ok(o)
}

/// Runs the trial, then analyses every log.
pub async fn run_trial(
    launch: &Launch,
    spec: &TrialSpec,
    cancel: watch::Receiver<bool>,
    progress: &mut (dyn FnMut(TrialProgress<'_>) + Send),
) -> Result<TrialOutcome, TrialError> {
    if spec.planners.is_empty() || spec.runs == 0 {
        return Err(TrialError::Invalid(
            "a trial needs at least one planner and one run".into(),
        ));
    }
    if spec.runs > MAX_TRIAL_RUNS {
        return Err(TrialError::Invalid(format!(
            "at most {MAX_TRIAL_RUNS} runs per planner, got {}",
            spec.runs
        )));
    }
    let mut launch = launch.clone();
    let profile = spec.hil.as_ref().and_then(|h| h.profile);
    match (&launch.config.sim, profile) {
        (Some(_), _) => {}
        // A robot's own launch, played by a driver profile: the world is its map.
        (None, Some(_)) => {
            launch.config.sim =
                Some(crate::hil::default_sim_section(&launch).map_err(RuntimeError::from)?);
        }
        (None, None) => {
            return Err(TrialError::Invalid(format!(
                "{}: `brule trial` runs the simulated robot; this launch has no `sim` section \
                 (or, with --hil, play a robot driver with --profile)",
                launch.file.display()
            )));
        }
    }
    if let Some(sim) = launch.config.sim.as_mut() {
        sim.physics.odometry = Some(
            scaled_odometry(&launch.file, &sim.physics, spec.odometry_drift_scale)
                .map_err(|e| TrialError::Invalid(e.to_string()))?,
        );
    }
    let launch = &launch;
    if let Some(sides) = &spec.hil {
        check_hil(launch, sides)?;
    }
    let map = Map::load(&launch.config.map).map_err(RuntimeError::from)?;
    let configs = configurations(&map, spec.runs, spec.seed);
    let logs_dir = spec.out.join("logs");
    std::fs::create_dir_all(&logs_dir).map_err(|source| TrialError::Io {
        path: logs_dir.clone(),
        source,
    })?;
    let all_ids: Vec<u32> = map.landmarks().iter().map(|l| l.id).collect();
    let hil_dir = spec.out.join("hil");
    if spec.hil.is_some() {
        std::fs::create_dir_all(&hil_dir).map_err(|source| TrialError::Io {
            path: hil_dir.clone(),
            source,
        })?;
    }
    let total = spec.planners.len() * spec.runs;
    let mut done = 0;
    let mut runs = Vec::new();
    for &planner in &spec.planners {
        for index in 0..spec.runs {
            if *cancel.borrow() {
                return Err(TrialError::Invalid("trial cancelled".into()));
            }
            let Some(configuration) = configs
                .get(configuration_of_run(index, spec.runs, configs.len()))
                .cloned()
            else {
                return Err(TrialError::Invalid("no presence configuration".into()));
            };
            let run_id = format!("{}-{}-r{index}", planner.name(), configuration.label);
            progress(TrialProgress::RunStarted {
                run_id: &run_id,
                done,
                total,
            });
            let log = logs_dir.join(format!("{run_id}.mcap"));
            let (present_ids, masked_ids) = match spec.absence {
                AbsenceMode::IgnoreList => (all_ids.clone(), configuration.absent_ids.clone()),
                AbsenceMode::Physical => (configuration.present_ids.clone(), Vec::new()),
            };
            let summary = match &spec.hil {
                Some(sides) => {
                    let run = HilRun {
                        sim: launch,
                        run_id: &run_id,
                        planner,
                        seed: spec.seed + index as u64,
                        present_ids,
                        masked_ids,
                        log: log.clone(),
                        work_dir: &hil_dir,
                        domain_id: domain_of_run(done),
                    };
                    run_hil(sides, &run, cancel.clone()).await?
                }
                None => {
                    let options = RunOptions {
                        planner: Some(planner),
                        seed: Some(spec.seed + index as u64),
                        log: Some(log.clone()),
                        realtime: Some(false),
                        present_ids: Some(present_ids),
                        masked_ids: Some(masked_ids),
                        run_id: Some(run_id),
                        patrol_until_s: None,
                        vitals_csv: None,
                    };
                    run_launch(launch.clone(), options, cancel.clone(), false).await?
                }
            };
            done += 1;
            progress(TrialProgress::RunFinished {
                reached: summary.reached,
                done,
                total,
            });
            // The log is a rosbag2 bag directory named after the path given.
            let log = summary
                .log
                .as_ref()
                .and_then(|l| l.bag_dir.clone())
                .unwrap_or(log);
            runs.push(TrialRun {
                planner,
                index,
                configuration,
                log,
                summary,
            });
        }
    }
    progress(TrialProgress::Analysing { logs: runs.len() });
    let paths: Vec<PathBuf> = runs.iter().map(|r| r.log.clone()).collect();
    let mut analysis_spec = spec.analysis.clone();
    analysis_spec.condition.get_or_insert_with(|| {
        let mode = match spec.absence {
            AbsenceMode::IgnoreList => "ignore list",
            AbsenceMode::Physical => "physical",
        };
        format!(
            "absence: {mode}, odometry drift x{}{}",
            spec.odometry_drift_scale,
            if spec.hil.is_some() {
                ", hardware in the loop"
            } else {
                ""
            }
        )
    });
    let analysis = analyze_logs(&paths, &analysis_spec, &mut |p| {
        if let AnalysisProgress::Finished { index, total, .. } = p {
            progress(TrialProgress::LogAnalysed {
                done: index + 1,
                total,
            });
        }
    });
    Ok(TrialOutcome { runs, analysis })
}

/// Whether a HIL trial may run here with these two sides: in a private network namespace (so
/// no DDS traffic leaves the machine), a ROS robot side, matching topics.
fn check_hil(sim: &Launch, sides: &HilSides) -> Result<(), TrialError> {
    crate::ros::netns::check_private_loopback_netns().map_err(|why| {
        TrialError::Invalid(format!(
            "--hil runs DDS only inside a private network namespace, and this is not one: {why}"
        ))
    })?;
    if sides.robot.config.robot.kind != crate::runtime::config::RobotKind::Ros {
        return Err(TrialError::Invalid(format!(
            "{}: the robot side of --hil needs `robot.kind: ros`",
            sides.robot.file.display()
        )));
    }
    check_sides_match(sim, &sides.robot)?;
    Ok(())
}

/// Writes the analysis under `out/analysis`; returns that directory.
pub fn write_analysis(outcome: &TrialOutcome, out: &Path) -> Result<PathBuf, TrialError> {
    let dir = out.join("analysis");
    outcome
        .analysis
        .write(&dir)
        .map_err(|e| TrialError::Invalid(format!("writing the analysis: {e}")))?;
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_drift_scale_is_refused_by_its_flag_before_it_makes_odometry_nan() {
        let file = Path::new("launch-configs/sim-killian.yaml");
        let physics = crate::sensors::sim::SimParams::default();
        let base = physics.odometry_noise();
        assert_eq!(scaled_odometry(file, &physics, 1.0), Ok(base));
        assert_eq!(scaled_odometry(file, &physics, 0.0), Ok(base.scaled(0.0)));
        for bad in [1e308, -1.0, f64::NAN, f64::INFINITY, 1000.5] {
            let e = scaled_odometry(file, &physics, bad)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(DRIFT_SCALE_FLAG) && e.contains("[0, 1000]"),
                "{e}"
            );
        }
        // A factor in range that pushes a written noise past its key's bound names both.
        let mut noisy = physics.clone();
        noisy.odometry = Some(crate::sensors::sim::OdometryNoise {
            along_track_noise_m_per_sqrt_m: 2.0,
            ..base
        });
        let e = scaled_odometry(file, &noisy, 600.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(DRIFT_SCALE_FLAG)
                && e.contains("sim-killian.yaml")
                && e.contains("`sim.physics.odometry.along_track_noise_m_per_sqrt_m`"),
            "{e}"
        );
    }

    #[test]
    fn runs_split_into_contiguous_even_blocks() {
        let of = |runs| {
            (0..runs)
                .map(|i| configuration_of_run(i, runs, 2))
                .collect::<Vec<_>>()
        };
        assert_eq!(of(6), vec![0, 0, 0, 1, 1, 1]);
        assert_eq!(of(5), vec![0, 0, 0, 1, 1]);
        assert_eq!(of(1), vec![0]);
        assert_eq!(configuration_of_run(3, 0, 2), 0);
    }

    #[test]
    fn the_killian_map_gives_one_configuration_per_mutex_member() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/killian.yaml");
        let map = Map::load(&path).unwrap();
        let c = configurations(&map, 6, 0);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].label, "present206");
        assert_eq!(c[0].absent_ids, vec![209]);
        assert!(c[0].present_ids.contains(&206) && !c[0].present_ids.contains(&209));
        assert_eq!(c[1].absent_ids, vec![206]);
        // Every landmark is in exactly one of the two lists.
        for conf in &c {
            assert_eq!(
                conf.present_ids.len() + conf.absent_ids.len(),
                map.landmarks().len()
            );
        }
    }

    #[test]
    fn without_a_mutex_group_configurations_are_drawn_from_the_lepd() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/independent-stress.yaml");
        let map = Map::load(&path).unwrap();
        let a = configurations(&map, 8, 3);
        let b = configurations(&map, 8, 3);
        assert_eq!(a, b, "seeded draws repeat");
        assert_eq!(a.len(), 8);
        assert!(a.iter().any(|c| c.present_ids != a[0].present_ids) || a.len() == 1);
    }

    fn killian_launch() -> Launch {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("launch-configs/sim-killian.yaml");
        Launch::load(&path).unwrap()
    }

    fn killian_map_path() -> PathBuf {
        killian_launch().config.map
    }

    /// The trial's outcome, and for each run the time it waited on timers (on tokio's paused
    /// clock: "faster than real time" checked whatever the machine's speed; see
    /// `paused_clock_runtime`).
    fn trial(absence: AbsenceMode, out: &Path) -> (TrialOutcome, Vec<f64>) {
        let spec = TrialSpec {
            planners: vec![PlannerKind::Brule, PlannerKind::BruleE],
            runs: 2,
            seed: 11,
            absence,
            out: out.to_path_buf(),
            analysis: AnalysisOptions::default(),
            odometry_drift_scale: 1.0,
            hil: None,
        };
        let rt = crate::sensors::clock::paused_clock_runtime();
        let (_tx, rx) = watch::channel(false);
        let mut finished = 0;
        let mut started = None;
        let mut timer_waits_s = Vec::new();
        let outcome = rt
            .block_on(run_trial(
                &killian_launch(),
                &spec,
                rx,
                &mut |p: TrialProgress<'_>| match p {
                    TrialProgress::RunStarted { .. } => started = Some(tokio::time::Instant::now()),
                    TrialProgress::RunFinished { done, .. } => {
                        finished = done;
                        let t0 = started.take().expect("RunStarted before RunFinished");
                        timer_waits_s.push(t0.elapsed().as_secs_f64());
                    }
                    _ => {}
                },
            ))
            .unwrap();
        assert_eq!(finished, 4, "the callback sees every run");
        (outcome, timer_waits_s)
    }

    /// The whole trial, faster than real time: BRULE's plan passes both mutex landmarks (near
    /// nodes 6 and 9), every run reaches the goal and is logged and analysed, the ignored tag
    /// is seen but masked online and used by the re-estimate.
    #[test]
    fn a_trial_on_the_killian_replica_runs_logs_and_analyses_every_run() {
        let dir = tempfile::tempdir().unwrap();
        let (out, timer_waits_s) = trial(AbsenceMode::IgnoreList, dir.path());
        assert_eq!(out.runs.len(), 4);
        assert!(
            out.analysis.failures.is_empty(),
            "{:?}",
            out.analysis.failures
        );
        assert_eq!(out.analysis.runs.len(), 4);
        assert_eq!(timer_waits_s.len(), out.runs.len());
        for (r, timer_wait_s) in out.runs.iter().zip(&timer_waits_s) {
            assert!(
                r.summary.reached,
                "{}: {:?}",
                r.log.display(),
                r.summary.failure
            );
            assert!(r.log.exists());
            assert!(
                r.summary.run_time_s > 5.0 * timer_wait_s,
                "not faster than real time: waited {timer_wait_s} s on timers"
            );
            assert_eq!(r.summary.masked_tags, r.configuration.absent_ids);
        }
        let brule = &out.runs[0].summary.plan_nodes;
        assert!(
            brule.contains(&6) && brule.contains(&9),
            "BRULE plan {brule:?}"
        );
        // Run 0 has 209 ignored, run 1 has 206 ignored.
        assert_eq!(out.runs[0].configuration.absent_ids, vec![209]);
        assert_eq!(out.runs[1].configuration.absent_ids, vec![206]);
        for a in out.analysis.runs.iter().filter(|a| a.planner == "brule") {
            assert!(
                a.detections_masked > 0,
                "{}: the ignored tag was never seen",
                a.run_id
            );
            // Every detection but the few a consistent filter's 0.999 innovation gate refuses.
            assert!(
                a.detections_used_offline * 100 >= a.detections * 99,
                "{}: {} of {} used offline",
                a.run_id,
                a.detections_used_offline,
                a.detections
            );
            assert!(a.goal_error_true_m.is_some());
        }
        let dir_out = write_analysis(&out, dir.path()).unwrap();
        assert!(dir_out.join("summary.md").exists());
        // The topics the README documents beyond the analysis's own, in a simulated log.
        let raw = crate::runlog::read_raw(&out.runs[0].log).unwrap();
        let count = |t: &str| raw.messages.iter().filter(|m| m.topic == t).count();
        let secs = out.runs[0].summary.run_time_s;
        use crate::runlog::topics;
        assert!(
            count(topics::DIAGNOSTICS) as f64 >= secs - 1.0,
            "{} /diagnostics in {secs} s",
            count(topics::DIAGNOSTICS)
        );
        assert!(count(topics::LANDMARKS) as f64 >= secs - 1.0);
        assert_eq!(count(topics::MAP_LANDMARKS), 1);
        assert!(count(topics::WATCHDOG) >= 1, "armed at the start");
        let last = raw
            .messages
            .iter()
            .rev()
            .find(|m| m.topic == topics::LANDMARKS)
            .unwrap();
        let l: crate::msgs::brule_msgs::LandmarkArray =
            crate::msgs::decode_cdr(&last.data).unwrap();
        let map = Map::load(&killian_map_path()).unwrap();
        assert_eq!(l.tag_ids.len(), map.landmarks().len(), "every mapped tag");
    }

    /// Outside a private network namespace a HIL trial refuses before any DDS participant
    /// exists, saying why. (Inside one, as in CI, it would run: tests/hil.rs does that.)
    #[test]
    fn a_hil_trial_outside_a_private_network_namespace_is_refused() {
        if crate::ros::netns::check_private_loopback_netns().is_ok() {
            return;
        }
        let shipped = |f: &str| {
            Launch::load(
                &Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("launch-configs")
                    .join(f),
            )
            .unwrap()
        };
        let dir = tempfile::tempdir().unwrap();
        let spec = TrialSpec {
            planners: vec![PlannerKind::Brule],
            runs: 1,
            seed: 0,
            absence: AbsenceMode::IgnoreList,
            out: dir.path().to_path_buf(),
            analysis: AnalysisOptions::default(),
            odometry_drift_scale: 1.0,
            hil: Some(HilSides {
                profile: None,
                robot: shipped("hil-robot.yaml"),
                exe: PathBuf::from("/nonexistent/brule"),
            }),
        };
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        let (_tx, rx) = watch::channel(false);
        let e = rt
            .block_on(run_trial(&shipped("hil-sim.yaml"), &spec, rx, &mut |_| {}))
            .unwrap_err();
        assert!(
            matches!(&e, TrialError::Invalid(m) if m.contains("private network namespace")),
            "{e}"
        );
        assert!(
            std::fs::read_dir(dir.path()).unwrap().next().is_none(),
            "nothing was started or written"
        );
    }

    #[test]
    fn physical_absence_removes_the_tag_from_the_world() {
        let dir = tempfile::tempdir().unwrap();
        let (out, _) = trial(AbsenceMode::Physical, dir.path());
        for (r, a) in out.runs.iter().zip(&out.analysis.runs) {
            assert!(r.summary.masked_tags.is_empty());
            assert_eq!(a.detections_masked, 0, "{}", a.run_id);
            for id in &r.configuration.absent_ids {
                assert!(!r.summary.present_tags.contains(id));
            }
        }
    }
}
