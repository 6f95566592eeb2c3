//! Errors that stop a run before it starts (or leave it without a log).

use std::path::PathBuf;

use crate::config::ConfigError;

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
