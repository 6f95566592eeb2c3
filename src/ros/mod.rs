//! ROS 2 interface of the robot binary, over ros2-client (RustDDS).
//!
//! What flows in: `nav_msgs/Odometry` and, per camera, `sensor_msgs/Image` +
//! `sensor_msgs/CameraInfo`, each validated (finite, bounded size, consistent layout) and
//! turned into the crate's sensor types. What flows out: velocity commands (`Twist` or
//! `TwistStamped` on `cmd_vel`), the estimate (`PoseWithCovarianceStamped`), the plan
//! (`nav_msgs/Path`), TF `map -> odom` (and `odom -> base_link` from the odometry when
//! `publish_odom_tf` is set), tag detections and `/diagnostics`. Pose covariances are published
//! in their header's frame, as the message definitions say.
//!
//! Network safety: every participant is built with only the configured interface addresses
//! (127.0.0.1 by default) and same-host loopback discovery, one participant per node
//! ([`context`]). Tests that open DDS run only inside a private network namespace
//! ([`netns`]); `.ci/test` runs the suite under `unshare -n`.
//!
//! ROS 2 distributions: the GID wire format changed in Iron. The default build speaks Iron and
//! newer (`jazzy` feature); build with `--no-default-features --features humble` for Humble
//! peers. The config's `distro` key states which one the deployment expects and is checked
//! against the build at load.

pub mod camera_info;
pub mod config;
pub mod context;
pub mod discovery;
pub mod image;
pub mod inputs;
pub mod netns;
pub mod outputs;
pub mod peers;
pub mod robot;
pub mod services;
pub mod tf;

pub use config::{CmdVelKind, RosCameraTopics, RosConfig, RosDistroFamily, SensorReliability};
pub use context::RosNode;
pub use image::ImageError;
pub use inputs::{InputCounters, InputCounts, RosCamera, RosOdometry};
pub use outputs::{RosCommandSink, RosTelemetry};
pub use robot::{DriverServices, RosRobot, connect};

/// Errors of the ROS 2 interface (set-up, names, publishing).
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    /// `ROS_DOMAIN_ID` is set to something that is not a domain id.
    #[error("ROS_DOMAIN_ID=`{value}` is not a domain id (an integer in 0..=232)")]
    DomainIdEnv {
        /// The raw value of the variable.
        value: String,
    },
    /// A node, topic or type name is not valid.
    #[error("invalid ROS name `{name}`: {message}")]
    Name {
        /// The offending name.
        name: String,
        /// Why it is invalid.
        message: String,
    },
    /// A DDS or ROS entity could not be created.
    #[error("cannot create {what}: {message}")]
    Create {
        /// What was being created.
        what: String,
        /// The middleware's message.
        message: String,
    },
    /// The node was created outside a tokio runtime (its spinner needs one).
    #[error("a ROS 2 node must be created inside a tokio runtime")]
    NoRuntime,
    /// A message could not be published.
    #[error("cannot publish on {topic}: {message}")]
    Publish {
        /// The topic.
        topic: String,
        /// The middleware's message.
        message: String,
    },
}
