//! One run of one robot, whichever it is: [`run_robot`] connects the robot ([`RobotSource`]:
//! the built-in simulated robot, or a ROS 2 robot), runs the pipeline on its sources and sinks,
//! lets the robot side finish (the simulation stopped; a ROS robot's last stop, release and
//! input counts) and summarises the run.
//!
//! ```text
//!  RobotSource --connect--> (ConnectedRobot { io, detectors, plan, observer, cancel }, ending)
//!       (sim_robot.rs, ros_run.rs)    |
//!                                     v
//!                     run_pipeline (stages/) --(outcome, sink and observer handed back)-->
//!                     ending.finish --> summarise --> RunSummary
//! ```

use nalgebra::Point2;
use tokio::sync::watch;

use super::connected::ConnectedRobot;
use super::ros_run::{self, RosEnding};
use super::sim_robot::{self, SimEnding};
use super::stages::HandedBack;
use super::summary::{RobotFinish, summarise};
use super::{
    FrameDetector, Launch, Pipeline, PipelineOutcome, PlanFn, RunObserver, RunOptions, RunSummary,
    RuntimeError, StateEstimator, goal_point, pipeline_params, presence_tracker, run_end_point,
    run_pipeline,
};
use crate::map::Map;

/// Which robot a run drives, with the parts that differ by build injected.
pub enum RobotSource {
    /// The built-in simulated robot; its world holds the `present` tags.
    Simulated {
        /// Present tag ids of this run's world.
        present: Vec<u32>,
        /// Makes the plan from the first estimate.
        plan: PlanFn,
    },
    /// A ROS 2 robot (`robot.kind: ros`).
    Ros {
        /// One detector per camera, in camera-id order; `None`: the launch's apriltag
        /// detectors, built once the robot gave the calibrations the launch reads from it.
        detectors: Option<Vec<Box<dyn FrameDetector>>>,
        /// Makes the plan from the first estimate; `None`: the launch's planner, built once
        /// the robot gave its camera mounts (the planner's fields of view).
        plan: Option<PlanFn>,
    },
}

/// Everything one run needs.
pub struct RobotRun {
    /// The validated launch.
    pub launch: Launch,
    /// Its map.
    pub map: Map,
    /// The robot.
    pub robot: RobotSource,
    /// The estimator (its prior is the launch's start).
    pub estimator: Box<dyn StateEstimator>,
    /// Overrides (a ROS robot refuses `--realtime false`: it runs in real time).
    pub options: RunOptions,
    /// Records the run.
    pub observer: Box<dyn RunObserver>,
}

/// The robot side's end of a run.
pub enum RobotEnding {
    /// Stop the simulation; read its truth.
    Simulated(SimEnding),
    /// The last stop, the driver's release, the ROS inputs' counts (boxed: it holds the
    /// driver's service clients).
    Ros(Box<RosEnding>),
}

impl RobotEnding {
    async fn finish(self, outcome: &mut PipelineOutcome, handed_back: HandedBack) -> RobotFinish {
        match self {
            RobotEnding::Simulated(sim) => sim.finish(outcome).await,
            RobotEnding::Ros(ros) => ros.finish(outcome, handed_back).await,
        }
    }
}

/// Runs a launch on its robot until the executor finishes (or `cancel`). A ROS robot must be
/// run inside a multi-threaded tokio runtime (the node's spinner and the detectors need it).
pub async fn run_robot(
    run: RobotRun,
    cancel: watch::Receiver<bool>,
) -> Result<RunSummary, RuntimeError> {
    let RobotRun {
        launch,
        map,
        robot,
        estimator,
        options,
        observer,
    } = run;
    let launch = launch.with_overrides(&options)?;
    let goal: Point2<f64> = goal_point(&launch, &map)?;
    let (robot, ending) = match robot {
        RobotSource::Simulated { present, plan } => {
            let (robot, ending) =
                sim_robot::connect(launch, &map, present, plan, observer, cancel)?;
            (robot, RobotEnding::Simulated(ending))
        }
        RobotSource::Ros { detectors, plan } => {
            let (robot, ending) =
                ros_run::connect(launch, &map, detectors, plan, observer, cancel).await?;
            (robot, RobotEnding::Ros(Box::new(ending)))
        }
    };
    let ConnectedRobot {
        launch,
        io,
        detectors,
        plan,
        observer,
        cancel,
    } = robot;
    let params = pipeline_params(&launch);
    let masked_tags = params.masked_ids.clone();
    // With a tracker the run replans on observed presence; a ROS run infers presence from
    // the detections alone.
    let presence = presence_tracker(&launch, &map);
    let wall = std::time::Instant::now();
    let (mut outcome, handed_back) = run_pipeline(Pipeline {
        io,
        detectors,
        estimator,
        presence,
        plan,
        params,
        cancel,
        observer,
    })
    .await;
    let finish = ending.finish(&mut outcome, handed_back).await;
    let wall_time_s = wall.elapsed().as_secs_f64();
    let goal = run_end_point(&launch, &map, goal, &outcome)?;
    let mut summary = summarise(
        &launch,
        launch.config.planner.kind,
        outcome,
        goal,
        wall_time_s,
        finish.truth,
    );
    summary.commands = finish.commands;
    summary.events.extend(finish.events);
    summary.masked_tags = masked_tags;
    Ok(summary)
}
