//! What flows between the stages: every queue carries a [`Held`] value (the value and the clock
//! hold that keeps a simulated instant open until the receiver is done with it), and the
//! recorder's queue carries [`Record`]s, one per thing worth logging.

use crate::estimation::LandmarkEstimate;
use crate::execution::ExecState;
use crate::runtime::RunEvent;
use crate::sensors::{
    Clock, DetectionReport, EstimateReport, Frame, Hold, OdometryReading, PlanReport,
    VelocityCommand,
};
use crate::types::Stamp;

/// A message between stages: the value and the [`Hold`] that keeps a simulated clock still
/// until the receiving stage has dealt with it.
#[derive(Debug)]
pub struct Held<T> {
    /// What is sent.
    pub value: T,
    /// Dropped by the receiver when done with `value`.
    pub hold: Hold,
}

impl<T> Held<T> {
    /// `value` with a fresh hold of `clock`.
    pub fn new(value: T, clock: &dyn Clock) -> Self {
        Self {
            value,
            hold: clock.hold(),
        }
    }
}

/// One thing worth recording.
#[derive(Debug)]
pub enum Record {
    /// An event of the run.
    Event(RunEvent),
    /// An odometry reading as received, and whether the estimator took it.
    Odometry(OdometryReading, bool),
    /// The detections of one frame, with masked flags.
    Detections(Vec<DetectionReport>),
    /// A new estimate.
    Estimate(EstimateReport),
    /// The plan.
    Plan(PlanReport),
    /// A command sent, with the executor state it came from.
    Command(VelocityCommand, ExecState),
    /// A raw frame (only sent when the run log keeps images).
    Frame(Frame),
    /// The estimator's landmark estimates (map frame) at a stamp.
    Landmarks(Stamp, Vec<LandmarkEstimate>),
}
