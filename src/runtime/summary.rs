//! What a run reports when it ends ([`RunSummary`], printed by `brule run`): reached or not,
//! why, the plan and replans, every count of dropped, masked or rejected input, the estimate
//! and, on the simulated robot, the truth.

use nalgebra::Point2;

use super::config::{Launch, PlannerKind};
use super::stages::{PipelineCounts, PipelineOutcome};
use super::vitals;
use super::{RunEvent, start_pose};
use crate::config::ConfigError;
use crate::estimation::EstimatorCounts;
use crate::execution::ExecState;
use crate::map::Map;
use crate::sensors::sim::Truth;
use crate::sensors::{EstimateReport, VelocityCommand};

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

/// The run's summary from the pipeline's outcome; `goal` is where the run was to end (map
/// frame, metres: [`run_end_point`]).
pub(super) fn summarise(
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

/// What the robot side adds to the run's summary.
pub struct RobotFinish {
    /// Only a simulated robot knows the truth.
    pub truth: Option<SimulatedTruth>,
    /// Every command the base received (the simulated base keeps them).
    pub commands: Vec<VelocityCommand>,
    /// Events after the pipeline (the ROS inputs' counts, release failures).
    pub events: Vec<RunEvent>,
}

/// What only a simulated run knows: the robot's true pose at the end, and the tags present in
/// its world.
pub struct SimulatedTruth {
    /// The true pose at the end.
    pub final_pose: Truth,
    /// Present tag ids.
    pub present_tags: Vec<u32>,
}
