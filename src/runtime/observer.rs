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

/// One thing worth recording: what the stages send the recorder, plus the true pose that a
/// simulation taps in (`logging::TruthTap`, or a HIL simulator's `/brule/ground_truth`).
#[derive(Debug)]
pub enum Record {
    /// An event of the run.
    Event(RunEvent),
    /// An odometry reading as received (valid or not), and whether the estimator took it.
    Odometry(OdometryReading, bool),
    /// The detections of one frame, with masked flags.
    Detections(Vec<DetectionReport>),
    /// A new estimate.
    Estimate(EstimateReport),
    /// The plan.
    Plan(PlanReport),
    /// A command sent to the robot, with the executor state it came from.
    Command(VelocityCommand, ExecState),
    /// A camera frame as received, before detection (sent only when the run log keeps images).
    Frame(Frame),
    /// The estimator's landmark estimates (map frame) at a stamp, about once a second.
    Landmarks(Stamp, Vec<LandmarkEstimate>),
    /// The true robot pose, map frame (simulation only).
    GroundTruth(Stamp, Pose2),
}

/// Receives everything worth recording (the run log, progress printing). Called from the
/// pipeline's recorder stage only, off the control path, one record at a time.
pub trait RunObserver: Send {
    /// One record; an observer matches the kinds it keeps and ignores the rest.
    fn record(&mut self, record: &Record);
}

/// An observer that records nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;
impl RunObserver for NoObserver {
    fn record(&mut self, _record: &Record) {}
}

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
/// to stdout, and passes every record on to an inner observer (the run log).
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
    fn record(&mut self, record: &Record) {
        if let Record::Event(e) = record {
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
        }
        self.inner.record(record);
    }
}
