//! The runtime of `brule run`: builds the robot (simulated or ROS 2) from a launch config,
//! runs the pipeline of stages ([`stages`], one file per stage) and reports a [`RunSummary`].
//!
//! In: a [`Launch`] (validated config) and [`RunOptions`] (command-line overrides), an e-stop
//! `watch` (Ctrl-C). Out: commands to the robot while it runs; a summary when it ends (reached
//! or not, errors, counts of every dropped, masked or rejected input).

pub mod config;
pub mod detectors;
pub mod estimator_setup;
pub mod logging;
pub mod observer;
pub mod robot_calibration;
pub mod ros_run;
pub mod stages;
pub mod vitals;

use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::{Matrix3, Point2, Vector3};
use tokio::sync::watch;

use crate::config::ConfigError;
use crate::execution::ExecState;
use crate::geometry::{Pose2, pose};
use crate::map::Map;
use crate::sensors::sim::{
    OracleStore, SimCameraSpec, SimParts, SimRobot, SimTag, SimWorld, Truth, ViewCone,
    default_facing,
};
use crate::sensors::{Camera, Clock, EstimateReport, Frame, NoTelemetry, PlanReport};
use crate::types::{RangeBearing, Stamp};

pub use crate::estimation::{DeadReckoning, EstimatorCounts, StateEstimator};
use crate::estimation::{PresenceTag, PresenceTracker};
pub use config::{Launch, LaunchConfig, PlannerKind, RobotKind};
pub use observer::{NoObserver, PrintObserver, Record, RunEvent, RunEventKind, RunObserver};
pub use ros_run::{RosRun, run_ros};
pub use stages::{
    DetectError, DetectorCounts, FrameDetector, Pipeline, PipelineCounts, PipelineOutcome,
    PipelineParams, PlanError, PlanFn, PlanRequest, RobotIo, run_pipeline,
};

/// Wall time the planner may take beyond `planner.timeout_s` before the run fails, s.
pub const PLAN_BUDGET_GRACE_S: f64 = 5.0;

/// Wall time the planner may take when `planner.timeout_s` is not set, s.
pub const DEFAULT_PLAN_BUDGET_S: f64 = 300.0;

/// Errors that stop a run before it starts (or leave it without a log).
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// A config, map or calibration file is wrong.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The ROS 2 middleware (DDS participant, topics) could not be set up.
    #[error("ROS 2: {0}")]
    Ros(#[source] crate::ros::RosError),
    /// The async runtime of a batch of runs could not be started.
    #[error("cannot start the tokio runtime: {0}")]
    AsyncRuntime(#[source] std::io::Error),
    /// A run of a batch panicked (a bug: its task is gone, the others go on).
    #[error("a run panicked: {0}")]
    RunPanicked(#[source] tokio::task::JoinError),
    /// The run log could not be created.
    #[error("cannot start the run log {}: {source}", path.display())]
    RunLog {
        /// The log file.
        path: PathBuf,
        /// Why (boxed: a run log error is large, and rare).
        source: Box<crate::runlog::RunLogError>,
    },
    /// A tag id given for this run is not a landmark of the map.
    #[error("{what}: tag {id} is not a landmark of {}", map.display())]
    UnknownTag {
        /// Which option named it.
        what: &'static str,
        /// The tag id.
        id: u32,
        /// The map file.
        map: PathBuf,
    },
    /// A ROS 2 robot runs in real time only.
    #[error("--realtime false: a ROS 2 robot runs in real time only")]
    RealtimeOnly,
    /// The robot did not give the calibration or camera mounts the launch reads from it
    /// (`calibration: camera_info`, `extrinsics: tf`) within `ros.startup_timeout_s`.
    #[error(
        "the robot did not give what {} reads from it within {waited_s} s: {}",
        file.display(),
        missing.join("; ")
    )]
    RobotCalibration {
        /// The launch file.
        file: PathBuf,
        /// How long we waited, s.
        waited_s: f64,
        /// One phrase per camera and missing piece.
        missing: Vec<String>,
    },
    /// A robot driver service of `ros.spot_setup` failed: the robot was not prepared, so the
    /// run did not start.
    #[error("robot setup (ros.spot_setup): {0}")]
    RobotSetup(#[from] crate::ros::services::ServiceError),
    /// The number of detectors does not match the cameras.
    #[error("{detectors} detector(s) for {cameras} camera(s) in {}", file.display())]
    DetectorCount {
        /// Detectors given.
        detectors: usize,
        /// Cameras in the launch.
        cameras: usize,
        /// The launch file.
        file: PathBuf,
    },
}

/// Command-line overrides of the launch config, written into it once by
/// [`Launch::with_overrides`] (at the start of [`run_launch`], [`run_sim`] and [`run_ros`]).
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

/// What happened, for the final summary and for tests.
#[derive(Clone, Debug)]
pub struct RunSummary {
    /// The launch's name.
    pub name: String,
    /// The planner used.
    pub planner: PlannerKind,
    /// Goal reached?
    pub reached: bool,
    /// The executor's final state.
    pub state: ExecState,
    /// Why it failed.
    pub failure: Option<String>,
    /// The plan (roadmap node ids; start and goal are `n` and `n + 1`, as in the reference).
    pub plan_nodes: Vec<usize>,
    /// Whether the run replanned on observed presence (`planner.replan_on_observation`).
    pub replanning: bool,
    /// The node ids of every replan switched to, in order (start `n` is where it was made).
    pub replan_nodes: Vec<Vec<usize>>,
    /// Plan nodes reached in order.
    pub nodes_reached: Vec<usize>,
    /// On patrol (`run.patrol_until_s`): the legs driven to their end (the last leg, ended or
    /// not, went to the start or the goal: [`last_leg_returns_to_start`]). `None`: one leg,
    /// start to goal.
    pub patrol_legs: Option<u64>,
    /// The control loop's wall-clock timing (meaningful on the wall clock only).
    pub control_timing: vitals::TimingTotals,
    /// Where the run was to end, map frame: the goal, or the start when a patrol's last leg went
    /// back there.
    pub goal: Point2<f64>,
    /// Estimated distance to the goal at the end, m.
    pub final_error_estimated_m: Option<f64>,
    /// True distance to the goal at the end (simulation only), m.
    pub final_error_true_m: Option<f64>,
    /// True localisation error at the end, |true - estimated position| in the map frame
    /// (simulation only), m: how well the robot knows where it stopped, which the goal
    /// tolerance does not hide.
    pub final_localisation_error_m: Option<f64>,
    /// The robot model the estimator and the planner used (one line, every value and unit).
    pub model: String,
    /// How the simulated world differed from that model (empty: matched).
    pub model_mismatch: Vec<String>,
    /// Run time on the run clock, s.
    pub run_time_s: f64,
    /// Wall time, s.
    pub wall_time_s: f64,
    /// Pipeline counters.
    pub counts: PipelineCounts,
    /// Estimator counters.
    pub estimator_counts: EstimatorCounts,
    /// The noise-model check at the end (windowed NIS of the range/bearing updates).
    pub consistency: Option<crate::estimation::NisStatus>,
    /// Every presence declaration, in order.
    pub declarations: Vec<crate::estimation::Declaration>,
    /// Every event.
    pub events: Vec<RunEvent>,
    /// The final estimate.
    pub final_estimate: Option<EstimateReport>,
    /// The simulation's truth at the end (simulation only).
    pub truth: Option<Truth>,
    /// The tags present in the simulated world.
    pub present_tags: Vec<u32>,
    /// Every command the simulated base received (simulation only).
    pub commands: Vec<crate::sensors::VelocityCommand>,
    /// The tags the online estimator ignored.
    pub masked_tags: Vec<u32>,
    /// The run log written, if any.
    pub log: Option<crate::runlog::LogSummary>,
    /// Why the run log is incomplete, if it is (the run itself is not affected).
    pub log_error: Option<String>,
}

impl std::fmt::Display for RunSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let c = &self.counts;
        let e = &self.estimator_counts;
        writeln!(f, "== {} ({:?}) ==", self.name, self.planner)?;
        writeln!(
            f,
            "result: {} ({:?}){}",
            if self.reached {
                "goal reached"
            } else {
                "goal NOT reached"
            },
            self.state,
            self.failure
                .as_ref()
                .map(|r| format!(": {r}"))
                .unwrap_or_default()
        )?;
        // A patrol reaches hundreds of nodes: the last ones say where it ended.
        const SHOWN: usize = 24;
        let n = self.nodes_reached.len();
        let reached = if n > SHOWN {
            format!(
                "{n} nodes, the last {SHOWN} {:?}",
                &self.nodes_reached[n - SHOWN..]
            )
        } else {
            format!("{:?}", self.nodes_reached)
        };
        writeln!(f, "plan: {:?}; reached: {reached}", self.plan_nodes)?;
        let fmt_err = |x: Option<f64>| {
            x.map(|v| format!("{v:.3} m"))
                .unwrap_or_else(|| "n/a".into())
        };
        if let Some(legs) = self.patrol_legs {
            writeln!(
                f,
                "patrol: {legs} legs driven to their end; the last leg went to the {}",
                if last_leg_returns_to_start(legs, self.reached) {
                    "start"
                } else {
                    "goal"
                }
            )?;
        }
        if self.replanning {
            writeln!(
                f,
                "presence: {} declared; replans: {} asked, {} failed or over budget, {} declined \
                 (no better than carrying on), {} switched to {:?}",
                c.presence_declarations,
                c.replans_requested,
                c.replans_failed,
                c.replans_declined,
                c.replans_adopted,
                self.replan_nodes
            )?;
        }
        writeln!(
            f,
            "final error to goal: estimated {}, true {}; true localisation error {}",
            fmt_err(self.final_error_estimated_m),
            fmt_err(self.final_error_true_m),
            fmt_err(self.final_localisation_error_m)
        )?;
        writeln!(f, "model: {}", self.model)?;
        if let Some(c) = &self.consistency {
            writeln!(f, "noise-model check: {c}")?;
        }
        if self.truth.is_some() {
            if self.model_mismatch.is_empty() {
                writeln!(f, "simulated world: matched to the model")?;
            } else {
                writeln!(
                    f,
                    "simulated world: MISMATCHED on purpose: {}",
                    self.model_mismatch.join("; ")
                )?;
            }
        }
        let speed = if self.wall_time_s > 0.0 {
            self.run_time_s / self.wall_time_s
        } else {
            0.0
        };
        writeln!(
            f,
            "time: {:.1} s run clock, {:.2} s wall ({speed:.1}x real time)",
            self.run_time_s, self.wall_time_s
        )?;
        let t = &self.control_timing;
        if (0.5..=2.0).contains(&speed) && t.ticks > 0 {
            writeln!(
                f,
                "control loop: {} ticks, {} more than one period late, longest gap {:.3} s",
                t.ticks, t.late, t.worst_gap_s
            )?;
        }
        let sum = |v: &[u64]| v.iter().sum::<u64>();
        writeln!(
            f,
            "odometry: {} received, {} used, {} rejected by the estimator",
            c.odometry_received, e.odometry_used, e.odometry_rejected
        )?;
        writeln!(
            f,
            "frames: {} received, {} dropped (queue full), {} dropped (late), {} detector errors, \
             {} camera heartbeats refused",
            sum(&c.frames_received),
            sum(&c.frames_dropped_queue_full),
            sum(&c.frames_dropped_late),
            c.detector_errors,
            e.heartbeats_rejected
        )?;
        // Why detections were refused, reason by reason (odometry and heartbeats share the
        // reasons, so only the detection total is exact; the breakdown says what dominated).
        let reasons: Vec<String> = crate::estimation::validate::RejectReason::ALL
            .iter()
            .filter(|r| e.get(**r) > 0)
            .map(|r| format!("{}: {}", r, e.get(*r)))
            .collect();
        writeln!(
            f,
            "detections: {} produced ({} beyond range, {} tags without an observation), {} used, \
             {} masked, {} rejected{}",
            c.detections,
            c.detector.beyond_range,
            c.detector.skipped,
            e.used,
            e.masked,
            e.detections_rejected,
            if reasons.is_empty() {
                String::new()
            } else {
                format!(" (inputs refused by reason: {})", reasons.join(", "))
            }
        )?;
        writeln!(
            f,
            "commands: {} sent ({} held by the watchdog, {} watchdog trips), {} sink errors",
            c.commands_sent, c.held_commands, c.watchdog_trips, c.sink_errors
        )?;
        write!(
            f,
            "errors: {} from the sources, {} telemetry publications failed, {} run-log records \
             dropped (recorder queue full)",
            c.source_errors, c.telemetry_errors, c.records_dropped
        )?;
        if let Some(l) = &self.log {
            write!(
                f,
                "\nrun log: {} ({} messages, {} bytes)",
                l.path.display(),
                l.messages,
                l.bytes
            )?;
        }
        if let Some(e) = &self.log_error {
            write!(f, "\nrun log INCOMPLETE: {e}")?;
        }
        Ok(())
    }
}

/// The oracle detector: the simulation's geometric detections of each frame, cut at a range.
#[derive(Clone, Debug)]
pub struct OracleDetector {
    store: OracleStore,
    max_range_m: f64,
}

impl OracleDetector {
    /// Reads from `store`, dropping detections beyond `max_range_m`.
    pub fn new(store: OracleStore, max_range_m: f64) -> Self {
        Self { store, max_range_m }
    }
}

impl FrameDetector for OracleDetector {
    fn detect(&mut self, frame: &Frame) -> Result<Vec<RangeBearing>, DetectError> {
        let obs =
            self.store
                .take(frame.camera(), frame.stamp())
                .ok_or(DetectError::NoOracleData {
                    camera: frame.camera(),
                    stamp: frame.stamp(),
                })?;
        Ok(obs
            .into_iter()
            .filter(|o| o.range_m <= self.max_range_m)
            .collect())
    }
}

/// The start pose (launch `robot.start`, else the map's scenario start).
pub fn start_pose(launch: &Launch, map: &Map) -> Result<Pose2, ConfigError> {
    if let Some(s) = &launch.config.robot.start {
        return Ok(pose(s.x_m, s.y_m, s.heading_rad));
    }
    let sc = map.scenario();
    match sc.start {
        Some(p) => Ok(pose(p.x, p.y, sc.start_heading_rad)),
        None => Err(ConfigError::invalid(
            &launch.file,
            "robot.start",
            format!(
                "no start given, and the map {} has no scenario start",
                map.file().display()
            ),
        )),
    }
}

/// The goal (launch `planner.goal`, else the map's scenario goal).
pub fn goal_point(launch: &Launch, map: &Map) -> Result<Point2<f64>, ConfigError> {
    if let Some(g) = &launch.config.planner.goal {
        return Ok(Point2::new(g.x_m, g.y_m));
    }
    map.scenario().goal.ok_or_else(|| {
        ConfigError::invalid(
            &launch.file,
            "planner.goal",
            format!(
                "no goal given, and the map {} has no scenario goal",
                map.file().display()
            ),
        )
    })
}

/// The simulated world of a launch: the map's landmarks as tags, with the presence
/// configuration and facings of the `sim:` section.
pub fn build_world(launch: &Launch, map: &Map, present: &dyn Fn(u32) -> bool) -> SimWorld {
    let sim = launch.config.sim.as_ref();
    let nodes = map.roadmap().nodes();
    SimWorld {
        tags: map
            .landmarks()
            .iter()
            .map(|l| {
                let facing = sim
                    .and_then(|s| s.tag_facings.iter().find(|f| f.id == l.id))
                    .map(|f| f.facing_rad)
                    .unwrap_or_else(|| default_facing(&l.position, nodes));
                SimTag {
                    id: l.id,
                    position: l.position,
                    facing_rad: facing,
                    size_m: launch.config.detection.tag_size_m,
                    height_m: sim.map_or(config::DEFAULT_TAG_HEIGHT_M, |s| s.tag_height_m),
                    present: present(l.id),
                }
            })
            .collect(),
    }
}

/// Each camera's view (index = camera id): its planar mount, half its `hfov_rad`, the
/// detection range and [`config::MAX_TAG_INCIDENCE_RAD`]. What the simulated cameras see by,
/// and what presence inference predicts visibility with.
pub fn camera_cones(launch: &Launch) -> Vec<ViewCone> {
    let c = &launch.config;
    c.cameras
        .iter()
        .map(|cam| ViewCone {
            robot_from_camera: {
                let m = cam.mount();
                pose(m.x_m, m.y_m, m.yaw_rad)
            },
            half_fov_rad: 0.5 * cam.hfov_rad,
            max_range_m: c.detection.max_range_m,
            max_incidence_rad: config::MAX_TAG_INCIDENCE_RAD,
        })
        .collect()
}

/// The presence tracker of a launch that replans on observed presence (`None` otherwise):
/// the map's LEPD members at their mapped positions, each facing as in the simulated world
/// (`sim.tag_facings`, else toward its nearest roadmap node), seen through
/// [`camera_cones`], with the estimator's masked tags and the `presence:` section's model.
pub fn presence_tracker(launch: &Launch, map: &Map) -> Option<PresenceTracker> {
    let c = &launch.config;
    if !c.planner.replan_on_observation {
        return None;
    }
    let world = build_world(launch, map, &|_| true);
    let tags: Vec<PresenceTag> = world
        .tags
        .iter()
        .enumerate()
        .map(|(index, t)| PresenceTag {
            id: t.id,
            index,
            position: t.position,
            facing_rad: t.facing_rad,
        })
        .collect();
    Some(PresenceTracker::new(
        c.presence,
        &tags,
        map.lepd(),
        camera_cones(launch),
        &c.estimation.masked_ids,
    ))
}

/// The start covariance of the launch (body frame).
pub fn start_covariance(launch: &Launch) -> Matrix3<f64> {
    let r = &launch.config.robot;
    Matrix3::from_diagonal(&Vector3::new(
        r.start_position_std_m.powi(2),
        r.start_position_std_m.powi(2),
        r.start_heading_std_rad.powi(2),
    ))
}

/// The pipeline parameters of a launch (overrides already applied).
pub fn pipeline_params(launch: &Launch) -> PipelineParams {
    let c = &launch.config;
    PipelineParams {
        executor: c.execution,
        max_frame_age_s: c.detection.max_frame_age_s,
        queue_depth: c.detection.queue_depth,
        startup_timeout_s: c
            .ros
            .as_ref()
            .map_or(config::STARTUP_TIMEOUT_S, |r| r.startup_timeout_s),
        progress_interval_s: c.run.progress_interval_s,
        masked_ids: c.estimation.masked_ids.clone(),
        plan_budget_s: Some(
            c.planner
                .timeout_s
                .map_or(DEFAULT_PLAN_BUDGET_S, |t| t + PLAN_BUDGET_GRACE_S),
        ),
        record_frames: c.run.log_images,
        patrol_until_s: c.run.patrol_until_s,
        vitals: c.run.vitals_csv.as_ref().map(|csv| stages::VitalsParams {
            csv: csv.clone(),
            interval_s: c.run.vitals_interval_s,
        }),
    }
}

/// Everything needed to run a launch on the simulated robot, with the parts that differ by
/// build (planner, estimator, detectors) injected.
pub struct SimRun {
    /// The validated launch.
    pub launch: Launch,
    /// Its map.
    pub map: Map,
    /// Present tag ids of this run's world.
    pub present: Vec<u32>,
    /// Makes the plan from the first estimate.
    pub plan: PlanFn,
    /// The estimator.
    pub estimator: Box<dyn StateEstimator>,
    /// Overrides.
    pub options: RunOptions,
    /// Records the run.
    pub observer: Box<dyn RunObserver>,
}

/// Runs a launch on the simulated robot until the executor finishes (or `cancel`).
pub async fn run_sim(
    run: SimRun,
    cancel: watch::Receiver<bool>,
) -> Result<RunSummary, RuntimeError> {
    let SimRun {
        launch,
        map,
        present,
        plan,
        estimator,
        options,
        observer,
    } = run;
    let launch = launch.with_overrides(&options)?;
    let c = &launch.config;
    let Some(sim) = &c.sim else {
        return Err(ConfigError::invalid(&launch.file, "sim", "missing").into());
    };
    if let Some(t) = c.run.patrol_until_s
        && t >= sim.physics.max_duration_s
    {
        return Err(ConfigError::invalid(
            &launch.file,
            "run.patrol_until_s",
            format!(
                "{t} s is not shorter than sim.physics.max_duration_s ({} s), which ends the \
                 simulation: raise that, or patrol for less",
                sim.physics.max_duration_s
            ),
        )
        .into());
    }
    let start = start_pose(&launch, &map)?;
    let goal = goal_point(&launch, &map)?;
    let world = build_world(&launch, &map, &|id| present.contains(&id));
    let cams: Vec<SimCameraSpec> = c
        .cameras
        .iter()
        .zip(camera_cones(&launch))
        .map(|(cam, cone)| SimCameraSpec {
            name: cam.name.clone(),
            rate_hz: cam.rate_hz,
            cone,
        })
        .collect();
    let presence_tracker = presence_tracker(&launch, &map);
    let (renderer, sim_detectors) = detectors::sim_perception(&launch, &world)?;
    let (seed, realtime) = (c.run.seed, c.run.realtime);
    let SimParts {
        robot,
        cameras,
        odometry,
        base,
        oracle,
        truth,
        clock,
    } = SimRobot::build(
        sim.params(map.landmarks().iter().map(|l| l.id).collect()),
        world,
        cams,
        renderer,
        start,
        Stamp::default(),
        seed,
    );
    let detectors = sim_detectors.build(&launch, &oracle, cameras.len());
    let clock_dyn: Arc<dyn Clock> = Arc::new(clock.clone());
    let base_view = base.clone();
    let io = RobotIo {
        clock: clock_dyn,
        cameras: cameras
            .into_iter()
            .map(|c| Box::new(c) as Box<dyn Camera>)
            .collect(),
        odometry: Box::new(odometry),
        sink: Box::new(base),
        telemetry: Box::new(NoTelemetry),
        gauges: Vec::new(),
    };
    let params = pipeline_params(&launch);
    let masked_tags = params.masked_ids.clone();
    let observer: Box<dyn RunObserver> = Box::new(logging::TruthTap::new(observer, truth.clone()));
    let (stop_tx, stop_rx) = watch::channel(false);
    let wall = std::time::Instant::now();
    // The pipeline stops on the operator's cancel, or when the simulation ends on its own
    // (`max_duration_s`): a simulated clock that no longer advances would otherwise leave
    // the executor waiting for its next tick forever.
    let (run_cancel_tx, run_cancel_rx) = watch::channel(*cancel.borrow());
    let forward = {
        let tx = run_cancel_tx.clone();
        let mut cancel = cancel;
        tokio::spawn(async move {
            while cancel.changed().await.is_ok() {
                if *cancel.borrow() {
                    let _ = tx.send(true);
                    break;
                }
            }
        })
    };
    let sim_task = tokio::spawn(async move {
        let t = robot.run(realtime, stop_rx).await;
        let _ = run_cancel_tx.send(true);
        t
    });
    let mut outcome = run_pipeline(Pipeline {
        io,
        detectors,
        estimator,
        presence: presence_tracker,
        plan,
        params,
        cancel: run_cancel_rx,
        observer,
    })
    .await;
    let _ = stop_tx.send(true);
    forward.abort();
    let final_truth = sim_task.await.unwrap_or_else(|_| truth.get());
    if final_truth.timed_out && outcome.state != ExecState::Succeeded {
        outcome.state = ExecState::Aborted;
        outcome.failure = Some(format!(
            "the simulation reached its time limit (sim.physics.max_duration_s = {} s){}",
            sim.physics.max_duration_s,
            outcome
                .failure
                .as_ref()
                .map(|f| format!("; {f}"))
                .unwrap_or_default()
        ));
    }
    let wall_time_s = wall.elapsed().as_secs_f64();
    let goal = run_end_point(&launch, &map, goal, &outcome)?;
    let sim = SimulatedTruth {
        final_pose: final_truth,
        present_tags: present,
    };
    let mut summary = summarise(
        &launch,
        c.planner.kind,
        outcome,
        goal,
        wall_time_s,
        Some(sim),
    );
    summary.commands = base_view.snapshot().history;
    summary.masked_tags = masked_tags;
    Ok(summary)
}

/// What only a simulated run knows: the robot's true pose at the end, and the tags present in
/// its world.
struct SimulatedTruth {
    final_pose: Truth,
    present_tags: Vec<u32>,
}

/// The run's summary from the pipeline's outcome; `goal` is where the run was to end (map
/// frame, metres: [`run_end_point`]).
fn summarise(
    launch: &Launch,
    planner: PlannerKind,
    o: PipelineOutcome,
    goal: Point2<f64>,
    wall_time_s: f64,
    sim: Option<SimulatedTruth>,
) -> RunSummary {
    let (truth, present_tags) = match sim {
        Some(s) => (Some(s.final_pose), s.present_tags),
        None => (None, Vec::new()),
    };
    let final_error_true_m = truth
        .as_ref()
        .map(|t| (Point2::from(t.world_from_robot.translation.vector) - goal).norm());
    let patrol_legs = launch.config.run.patrol_until_s.map(|_| o.legs_completed);
    let est_err = o
        .final_estimate
        .as_ref()
        .map(|e| (Point2::from(e.map_from_robot.translation.vector) - goal).norm());
    let localisation_err = match (&o.final_estimate, &truth) {
        (Some(e), Some(t)) => Some(
            (e.map_from_robot.translation.vector - t.world_from_robot.translation.vector).norm(),
        ),
        _ => None,
    };
    RunSummary {
        name: launch.config.name.clone(),
        planner,
        reached: o.state == ExecState::Succeeded,
        state: o.state,
        failure: o.failure,
        plan_nodes: o
            .plan
            .as_ref()
            .map(|p| p.node_ids.clone())
            .unwrap_or_default(),
        replanning: launch.config.planner.replan_on_observation,
        replan_nodes: o.replans.iter().map(|p| p.node_ids.clone()).collect(),
        nodes_reached: o.nodes_reached,
        patrol_legs,
        control_timing: o.control_timing,
        goal,
        final_error_estimated_m: est_err,
        final_error_true_m,
        final_localisation_error_m: localisation_err,
        model: launch.robot_model().to_string(),
        model_mismatch: launch.sim_mismatch(),
        run_time_s: o.ended.seconds_since(o.started),
        wall_time_s,
        counts: o.counts,
        estimator_counts: o.estimator_counts,
        consistency: o.consistency,
        declarations: o.declarations,
        events: o.events,
        final_estimate: o.final_estimate,
        truth,
        present_tags,
        commands: Vec::new(),
        masked_tags: Vec::new(),
        log: None,
        log_error: None,
    }
}

/// Whether the last leg of a patrol went back to the start: legs alternate goal, start, goal...;
/// the last is the one after the `legs` completed, unless the run ended by completing it.
pub fn last_leg_returns_to_start(legs_completed: u64, reached: bool) -> bool {
    let last = if reached {
        legs_completed.saturating_sub(1)
    } else {
        legs_completed
    };
    last % 2 == 1
}

/// Where a run was to end, map frame: the goal, or for a patrol whose last leg went back to the
/// start ([`last_leg_returns_to_start`]), the start position.
pub fn run_end_point(
    launch: &Launch,
    map: &Map,
    goal: Point2<f64>,
    outcome: &PipelineOutcome,
) -> Result<Point2<f64>, ConfigError> {
    let back_to_start = launch.config.run.patrol_until_s.is_some()
        && last_leg_returns_to_start(
            outcome.legs_completed,
            outcome.state == ExecState::Succeeded,
        );
    Ok(if back_to_start {
        Point2::from(start_pose(launch, map)?.translation.vector)
    } else {
        goal
    })
}

/// A plan through fixed roadmap nodes (start -> nodes -> goal): for tests and for replaying a
/// published plan (`--plan` style). Waypoint headings follow the edges.
pub fn fixed_plan(
    map: &Map,
    nodes: &[usize],
    start: Point2<f64>,
    goal: Point2<f64>,
) -> Result<PlanReport, PlanError> {
    let n = map.roadmap().len();
    let mut pts = vec![start];
    let mut ids = vec![n];
    for &i in nodes {
        let p = map
            .roadmap()
            .nodes()
            .get(i)
            .ok_or(PlanError::UnknownNode { node: i, len: n })?;
        pts.push(*p);
        ids.push(i);
    }
    pts.push(goal);
    ids.push(n + 1);
    Ok(PlanReport {
        replan: None,
        stamp: Stamp::default(),
        node_ids: ids,
        map_from_waypoints: waypoint_poses(&pts),
    })
}

/// Poses through `points`, each heading along the edge leaving it (the last keeps the previous).
pub fn waypoint_poses(points: &[Point2<f64>]) -> Vec<Pose2> {
    let mut out = Vec::with_capacity(points.len());
    let mut heading = 0.0;
    for (i, p) in points.iter().enumerate() {
        if let Some(next) = points.get(i + 1) {
            let d = next - p;
            if d.norm() > 1e-9 {
                heading = d.y.atan2(d.x);
            }
        }
        out.push(pose(p.x, p.y, heading));
    }
    out
}

#[cfg(test)]
mod tests;

/// The present tag ids of a simulated world (`sim.presence`).
pub fn presence(launch: &Launch, map: &Map, seed: Option<u64>) -> Result<Vec<u32>, RuntimeError> {
    use config::PresenceSpec;
    let Some(sim) = &launch.config.sim else {
        return Ok(map.landmarks().iter().map(|l| l.id).collect());
    };
    match &sim.presence {
        PresenceSpec::AllPresent => Ok(map.landmarks().iter().map(|l| l.id).collect()),
        PresenceSpec::Given { present_ids } => {
            for (i, id) in present_ids.iter().enumerate() {
                if map.index_of_id(*id).is_none() {
                    return Err(ConfigError::invalid(
                        &launch.file,
                        format!("sim.presence.present_ids[{i}]"),
                        format!("tag {id} is not a landmark of {}", map.file().display()),
                    )
                    .into());
                }
            }
            Ok(present_ids.clone())
        }
        PresenceSpec::Sample { seed: s } => {
            use rand::SeedableRng;
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed.unwrap_or(*s));
            Ok(draw_presence(map, &mut rng).0)
        }
    }
}

/// One draw from the map's LEPD, as (present, absent) tag ids in map order; landmarks in no
/// LEPD group are always present.
pub fn draw_presence(map: &Map, rng: &mut dyn rand::Rng) -> (Vec<u32>, Vec<u32>) {
    let lepd = map.lepd();
    let drawn = lepd.sample(rng);
    let members = lepd.members();
    let (present, absent): (Vec<_>, Vec<_>) = map
        .landmarks()
        .iter()
        .enumerate()
        .partition(|(i, _)| !members.contains(*i) || drawn.contains(*i));
    let ids = |v: Vec<(usize, &crate::map::Landmark)>| v.into_iter().map(|(_, l)| l.id).collect();
    (ids(present), ids(absent))
}

/// The planner of a launch as a [`PlanFn`]: `crate::planning::plan` on the map, from the
/// request's estimate (its pose and covariance are the start belief) to the goal, with
/// `planner.max_components` as BRULE's K or BRULE-E's N. The sensor range is the map's
/// scenario's, else `detection.max_range_m`. Plan node ids follow the reference: roadmap
/// nodes `0..n`, start `n`, goal `n + 1`.
///
/// A replan (a request with presence declarations) plans on the request's conditioned LEPD.
/// Its start, the robot's current position, joins the roadmap like the map's start (every
/// node strictly closer than the connection radius); when the robot is between nodes farther
/// apart than that, the radius is widened for this plan just enough to reach the nearest node
/// (the goal's connections are then those of the widened radius too). A patrol's later legs
/// ([`PlanRequest::leg`]) start from the robot's position the same way and end at the start
/// position (odd legs) or the goal (even legs).
pub fn planner_fn(
    launch: &Launch,
    map: &Map,
    planner: PlannerKind,
) -> Result<PlanFn, RuntimeError> {
    use crate::planning::{PlanNode, PlanProblem};
    let goal = goal_point(launch, map)?;
    let start = Point2::from(start_pose(launch, map)?.translation.vector);
    let map = map.clone();
    let p = launch.config.planner.clone();
    let kind = planner.config(Some(p.max_components), p.seed);
    // The robot's own model (the estimator's noise, its sensor range and cameras), not the
    // map's or the paper's defaults: the planner predicts the robot that drives.
    let models = launch.planning_models();
    models
        .validate()
        .map_err(|e| ConfigError::invalid(&launch.file, "model", e.to_string()))?;
    Ok(Box::new(
        move |request: &PlanRequest| -> Result<PlanReport, PlanError> {
            let est = &request.estimate;
            let target = if request.returns_to_start() {
                start
            } else {
                goal
            };
            let mut problem =
                PlanProblem::on_map(&map, est.map_from_robot, est.covariance_body, target)
                    .with_models(models.clone())
                    .with_timeout(p.timeout());
            if let Some(lepd) = &request.lepd {
                problem.lepd = Arc::clone(lepd);
            }
            if request.is_replan() || request.leg > 0 {
                let here = Point2::from(est.map_from_robot.translation.vector);
                let nearest = map
                    .roadmap()
                    .nodes()
                    .iter()
                    .map(|n| (n - here).norm())
                    .fold(f64::INFINITY, f64::min);
                if nearest.is_finite() && nearest >= problem.connection_radius_m {
                    problem.connection_radius_m = nearest * (1.0 + 1e-9) + 1e-9;
                }
            }
            let plan = crate::planning::plan(&problem, &kind)?;
            let n = map.roadmap().len();
            let replan = (request.is_replan() && !request.continuation.is_empty())
                .then(|| compare_with_continuation(&problem, &plan, &request.continuation, n, &p))
                .flatten();
            let node_ids = plan
                .nodes
                .iter()
                .map(|x| match x {
                    PlanNode::Start => n,
                    PlanNode::Node(i) => *i,
                    PlanNode::Goal => n + 1,
                })
                .collect();
            Ok(PlanReport {
                replan,
                stamp: est.stamp,
                node_ids,
                map_from_waypoints: waypoint_poses(&plan.waypoints),
            })
        },
    ))
}

/// The new plan against carrying on with the current one (`continuation`: roadmap node ids
/// still to visit, `n + 1` the goal), both from the problem's start belief under its
/// conditioned LEPD, by the unbiased evaluation; adopted when the new size is below
/// `planner.replan_adopt_fraction` of the continuation's and lower by at least
/// `planner.replan_adopt_margin`. `None` (adopt as before, with a warning) when either cannot
/// be evaluated.
fn compare_with_continuation(
    problem: &crate::planning::PlanProblem<'_>,
    plan: &crate::planning::Plan,
    continuation: &[usize],
    n: usize,
    p: &config::PlannerSection,
) -> Option<crate::sensors::ReplanComparison> {
    use crate::planning::{EvaluationOptions, PlanNode, evaluate_plan_unbiased};
    let mut carry_on = vec![PlanNode::Start];
    carry_on.extend(
        continuation
            .iter()
            .filter(|&&id| id < n)
            .map(|&id| PlanNode::Node(id)),
    );
    carry_on.push(PlanNode::Goal);
    // Both from the same belief: the start must reach the node being driven to, however far
    // it is (the robot is on its way there), so the connection radius is widened to it.
    let mut problem = problem.clone();
    let here = Point2::from(problem.start_world_from_robot.translation.vector);
    if let Some(first) = continuation
        .first()
        .and_then(|&id| problem.roadmap.nodes().get(id))
    {
        let d = (first - here).norm();
        if d >= problem.connection_radius_m {
            problem.connection_radius_m = d * (1.0 + 1e-9) + 1e-9;
        }
    }
    let options = EvaluationOptions::default();
    let evaluate = |nodes: &[PlanNode]| evaluate_plan_unbiased(&problem, nodes, &options);
    match (evaluate(&plan.nodes), evaluate(&carry_on)) {
        (Ok(new), Ok(old)) => {
            let (a, b) = (new.expected_size, old.expected_size);
            Some(crate::sensors::ReplanComparison {
                new_size: a,
                continuation_size: b,
                adopt: a < p.replan_adopt_fraction * b && b - a >= p.replan_adopt_margin,
            })
        }
        (Err(e), _) | (_, Err(e)) => {
            tracing::warn!("replan: cannot compare with carrying on ({e}); taking the new plan");
            None
        }
    }
}

/// Checks that every id names a landmark of the map; `what` names the option in the error.
fn check_ids(ids: &[u32], map: &Map, what: &'static str) -> Result<(), RuntimeError> {
    for id in ids {
        if map.index_of_id(*id).is_none() {
            return Err(RuntimeError::UnknownTag {
                what,
                id: *id,
                map: map.file().to_path_buf(),
            });
        }
    }
    Ok(())
}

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
    let result = if launch.config.robot.kind == RobotKind::Sim {
        run_sim(
            SimRun {
                launch,
                map,
                present,
                plan,
                estimator,
                options,
                observer,
            },
            cancel,
        )
        .await
    } else {
        // The ROS robot's detectors and planner are built once the robot gave the
        // calibrations and camera mounts the launch reads from it.
        drop(plan);
        run_ros(
            RosRun {
                launch,
                map,
                detectors: None,
                plan: None,
                estimator,
                options,
                observer,
            },
            cancel,
        )
        .await
    };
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
