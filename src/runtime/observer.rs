//! What the pipeline tells the outside world: [`RunObserver`] (the run log, progress lines),
//! the run's story as [`RunEvent`]s, and [`PrintObserver`] for `brule run`'s stdout.
//!
//! Observers are called by the recorder stage (`stages/recorder.rs`), which takes records
//! from a bounded channel: a slow observer delays nothing else and never the robot.

use crate::estimation::LandmarkEstimate;
use crate::execution::{ExecState, Fault};
use crate::geometry::Pose2;
use crate::sensors::{
    DetectionReport, EstimateReport, Frame, OdometryReading, PlanReport, VelocityCommand,
};
use crate::types::Stamp;

/// Receives everything worth recording (the run log, progress printing). Called from the
/// pipeline's recorder stage only, off the control path, one call at a time.
pub trait RunObserver: Send {
    /// A logged event.
    fn on_event(&mut self, _event: &RunEvent) {}
    /// An odometry reading as received (valid or not).
    fn on_odometry(&mut self, _reading: &OdometryReading, _accepted: bool) {}
    /// The detections of one frame, with masked flags.
    fn on_detections(&mut self, _detections: &[DetectionReport]) {}
    /// A new estimate.
    fn on_estimate(&mut self, _estimate: &EstimateReport) {}
    /// The plan.
    fn on_plan(&mut self, _plan: &PlanReport) {}
    /// A command sent to the robot, with the executor state it came from.
    fn on_command(&mut self, _command: &VelocityCommand, _state: ExecState) {}
    /// A camera frame as received, before detection (the run log keeps it if asked to).
    fn on_frame(&mut self, _frame: &Frame) {}
    /// The true robot pose, map frame (simulation only; see `logging::TruthTap`).
    fn on_ground_truth(&mut self, _stamp: Stamp, _map_from_robot: &Pose2) {}
    /// The estimator's landmark estimates, map frame (about once a second).
    fn on_landmarks(&mut self, _stamp: Stamp, _landmarks: &[LandmarkEstimate]) {}
}

/// An observer that records nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;
impl RunObserver for NoObserver {}

/// What kind of event.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum RunEventKind {
    /// Run started.
    Started,
    /// Plan made (or planning failed).
    Plan,
    /// A tag's presence declared (presence inference, with replanning on).
    Presence,
    /// A replan made after a declaration (or failed: the current plan stays), or adopted.
    Replan,
    /// A plan node reached.
    NodeReached,
    /// The watchdog held the robot.
    WatchdogTripped,
    /// The watchdog released the robot.
    WatchdogCleared,
    /// An input was rejected (first of a burst; the rest are counted).
    InputRejected,
    /// Goal reached.
    GoalReached,
    /// Aborted.
    Aborted,
    /// Cancelled by the operator.
    Cancelled,
    /// A periodic progress line.
    Progress,
    /// The estimator's noise-model check changed its verdict (the windowed NIS left or
    /// re-entered its 95 % interval: the model stopped or started fitting the robot).
    NoiseModel,
}

/// One line of the run's story.
#[derive(Clone, Debug, PartialEq)]
pub struct RunEvent {
    /// When (run clock).
    pub stamp: Stamp,
    /// What kind.
    pub kind: RunEventKind,
    /// In words.
    pub message: String,
    /// The estimate at the time, if any.
    pub estimate: Option<EstimateReport>,
    /// The stale inputs, for watchdog trips.
    pub faults: Vec<Fault>,
}

/// Prints progress lines (plan, nodes reached with pose and uncertainty, watchdog holds, goal)
/// to stdout, and passes every call on to an inner observer (the run log).
pub struct PrintObserver {
    inner: Box<dyn RunObserver>,
    started: Option<Stamp>,
    /// Set once stdout failed (a full disk): said once, then the lines are dropped; the run
    /// and its log go on, and `brule run`'s final summary reports the write error.
    stdout_failed: bool,
}

impl PrintObserver {
    /// Prints, then forwards to `inner`.
    pub fn new(inner: Box<dyn RunObserver>) -> Self {
        Self {
            inner,
            started: None,
            stdout_failed: false,
        }
    }
}

impl RunObserver for PrintObserver {
    fn on_event(&mut self, e: &RunEvent) {
        let t0 = *self.started.get_or_insert(e.stamp);
        if !self.stdout_failed {
            use std::io::Write as _;
            let line = format!("[{:8.2} s] {}\n", e.stamp.seconds_since(t0), e.message);
            let mut out = std::io::stdout().lock();
            if let Err(err) = out.write_all(line.as_bytes()).and_then(|()| out.flush()) {
                tracing::warn!("progress lines are not printed from now on: stdout: {err}");
                self.stdout_failed = true;
            }
        }
        self.inner.on_event(e);
    }
    fn on_odometry(&mut self, r: &OdometryReading, accepted: bool) {
        self.inner.on_odometry(r, accepted);
    }
    fn on_detections(&mut self, d: &[DetectionReport]) {
        self.inner.on_detections(d);
    }
    fn on_estimate(&mut self, e: &EstimateReport) {
        self.inner.on_estimate(e);
    }
    fn on_plan(&mut self, p: &PlanReport) {
        self.inner.on_plan(p);
    }
    fn on_command(&mut self, c: &VelocityCommand, s: ExecState) {
        self.inner.on_command(c, s);
    }
    fn on_frame(&mut self, frame: &Frame) {
        self.inner.on_frame(frame);
    }
    fn on_ground_truth(&mut self, stamp: Stamp, map_from_robot: &Pose2) {
        self.inner.on_ground_truth(stamp, map_from_robot);
    }
    fn on_landmarks(&mut self, stamp: Stamp, landmarks: &[LandmarkEstimate]) {
        self.inner.on_landmarks(stamp, landmarks);
    }
}
