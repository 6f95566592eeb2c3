//! A robot ready to run ([`ConnectedRobot`]): what connecting to it (the simulated robot in
//! `sim_robot.rs`, a ROS 2 robot in `ros_run.rs`) hands to the pipeline.

use tokio::sync::watch;

use super::stages::{FrameDetector, PlanFn, RobotIo};
use super::{Launch, RunObserver};

/// A robot ready to run: its sources and sinks and the parts built for it.
pub struct ConnectedRobot {
    /// The launch, with what was read from the robot (camera mounts from TF).
    pub launch: Launch,
    /// Clock, cameras, odometry, command sink, telemetry.
    pub io: RobotIo,
    /// One detector per camera of `io`.
    pub detectors: Vec<Box<dyn FrameDetector>>,
    /// The planner.
    pub plan: PlanFn,
    /// The run's observer, with what this robot adds to it (a simulator's truth).
    pub observer: Box<dyn RunObserver>,
    /// The e-stop the pipeline watches.
    pub cancel: watch::Receiver<bool>,
}
