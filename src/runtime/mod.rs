//! The runtime of `brule run`: builds the robot (simulated or ROS 2) from a launch config,
//! runs the pipeline of stages ([`stages`], one file per stage) and reports a [`RunSummary`].
//!
//! In: a [`Launch`] (validated config) and [`RunOptions`] (command-line overrides), an e-stop
//! `watch` (Ctrl-C). Out: commands to the robot while it runs; a summary when it ends (reached
//! or not, errors, counts of every dropped, masked or rejected input).

pub mod config;
pub mod connected;
pub mod detectors;
pub mod error;
pub mod estimator_setup;
pub mod launch_parts;
pub mod logging;
pub mod observer;
pub mod plan_adapter;
pub mod robot;
pub mod robot_calibration;
pub mod ros_run;
pub mod sim_robot;
pub mod stages;
pub mod summary;
pub mod vitals;

use std::path::PathBuf;

use tokio::sync::watch;

use crate::map::Map;

pub use crate::estimation::{DeadReckoning, EstimatorCounts, StateEstimator};
pub use config::{Launch, LaunchConfig, PlannerKind, RobotKind};
pub use detectors::OracleDetector;
pub use error::RuntimeError;
use launch_parts::check_ids;
pub use launch_parts::{
    DEFAULT_PLAN_BUDGET_S, PLAN_BUDGET_GRACE_S, build_world, camera_cones, draw_presence,
    goal_point, pipeline_params, presence, presence_tracker, start_covariance, start_pose,
};
pub use observer::{NoObserver, PrintObserver, Record, RunEvent, RunEventKind, RunObserver};
pub use plan_adapter::{fixed_plan, planner_fn, waypoint_poses};
pub use robot::{RobotRun, RobotSource, run_robot};
pub use stages::{
    DetectError, DetectorCounts, FrameDetector, Pipeline, PipelineCounts, PipelineOutcome,
    PipelineParams, PlanError, PlanFn, PlanRequest, RobotIo, run_pipeline,
};
pub use summary::{RunSummary, last_leg_returns_to_start, run_end_point};

/// Command-line overrides of the launch config, written into it once by
/// [`Launch::with_overrides`] (at the start of [`run_launch`] and [`run_robot`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunOptions {
    /// `--planner`.
    pub planner: Option<PlannerKind>,
    /// `--seed` (simulation noise and presence draw).
    pub seed: Option<u64>,
    /// `--log`.
    pub log: Option<PathBuf>,
    /// `--realtime`.
    pub realtime: Option<bool>,
    /// Tags physically present in the simulated world (overrides `sim.presence`; `brule trial`).
    pub present_ids: Option<Vec<u32>>,
    /// Tags the online estimator ignores (overrides `estimation.masked_ids`; `brule trial`).
    pub masked_ids: Option<Vec<u32>>,
    /// A name for the run in its log (default: the launch name, planner and seed).
    pub run_id: Option<String>,
    /// `--patrol-until-s` (overrides `run.patrol_until_s`).
    pub patrol_until_s: Option<f64>,
    /// `--vitals` (overrides `run.vitals_csv`).
    pub vitals_csv: Option<PathBuf>,
}

#[cfg(test)]
mod tests;

/// Runs a launch with this build's planner and estimator: what `brule run` does. The
/// estimator is EKF-SLAM against the map's landmarks; with `options.log` (or `run.log`) every
/// input, estimate, plan and command goes into an MCAP run log that `brule analyze` reads.
pub async fn run_launch(
    launch: Launch,
    options: RunOptions,
    cancel: watch::Receiver<bool>,
    print: bool,
) -> Result<RunSummary, RuntimeError> {
    let map = Map::load(&launch.config.map)?;
    if let Some(ids) = &options.present_ids {
        check_ids(ids, &map, "present tags")?;
    }
    if let Some(ids) = &options.masked_ids {
        check_ids(ids, &map, "masked tags")?;
    }
    let launch = launch.with_overrides(&options)?;
    let present = match &options.present_ids {
        Some(ids) => ids.clone(),
        // On a real robot the world's presence is what it is: unknown here.
        None if launch.config.robot.kind != RobotKind::Sim => Vec::new(),
        None => presence(&launch, &map, None)?,
    };
    // `estimation.masked_ids` of the file was checked against the map at load, by key.
    let masked = launch.config.estimation.masked_ids.clone();
    let start = start_pose(&launch, &map)?;
    let goal = goal_point(&launch, &map)?;
    let planner = launch.config.planner.kind;
    let plan = planner_fn(&launch, &map, planner)?;
    let config = estimator_setup::estimator_config(&launch);
    let prior = estimator_setup::prior_map(&launch, &map, start);
    let estimator = Box::new(estimator_setup::build_estimator(
        &launch,
        config.clone(),
        &prior,
    )?);
    let seed = launch.config.run.seed;
    let log_path = launch.config.run.log.clone();
    let log = match &log_path {
        Some(path) => {
            let run_id = options
                .run_id
                .clone()
                .unwrap_or_else(|| format!("{}-{}-seed{seed}", launch.config.name, planner.name()));
            let meta = logging::run_metadata(&logging::MetadataInputs {
                run_id: &run_id,
                planner: planner.name(),
                config_path: &launch.file,
                map: &map,
                present_ids: &present,
                masked_ids: &masked,
                seeds: &[
                    ("simulation", seed),
                    ("planner", launch.config.planner.seed),
                ],
                goal_xy_m: [goal.x, goal.y],
                estimator: &config,
                prior: &prior,
            });
            // A real robot's world: which tags exist is unknown, not "all absent", unless the
            // caller says (a hardware-in-the-loop trial, which told its simulator).
            let meta =
                if launch.config.robot.kind == RobotKind::Sim || options.present_ids.is_some() {
                    meta
                } else {
                    meta.with_presence_unknown()
                };
            Some(
                logging::SharedLog::create(path, &meta, launch.config.run.log_images).map_err(
                    |source| RuntimeError::RunLog {
                        path: path.clone(),
                        source: Box::new(source),
                    },
                )?,
            )
        }
        None => None,
    };
    let inner: Box<dyn RunObserver> = match &log {
        Some(l) => Box::new(l.observer()),
        None => Box::new(NoObserver),
    };
    let observer: Box<dyn RunObserver> = if print {
        Box::new(PrintObserver::new(inner))
    } else {
        inner
    };
    // The overrides are in the launch now; only the run's name is left to pass on.
    let options = RunOptions {
        run_id: options.run_id,
        ..RunOptions::default()
    };
    let robot = if launch.config.robot.kind == RobotKind::Sim {
        RobotSource::Simulated { present, plan }
    } else {
        // The ROS robot's detectors and planner are built once the robot gave the
        // calibrations and camera mounts the launch reads from it.
        drop(plan);
        RobotSource::Ros {
            detectors: None,
            plan: None,
        }
    };
    let result = run_robot(
        RobotRun {
            launch,
            map,
            robot,
            estimator,
            options,
            observer,
        },
        cancel,
    )
    .await;
    // The log is finished whatever happened to the run.
    let closed = log.map(|l| l.close());
    let mut summary = result?;
    match closed {
        Some(Ok(s)) => summary.log = Some(s),
        Some(Err(e)) => summary.log_error = Some(e.to_string()),
        None => {}
    }
    Ok(summary)
}
