//! The seams between the robot and the stack: sources (`Camera`, `Odometry`), sinks
//! (`CommandSink`, `Telemetry`) and time (`Clock`).
//!
//! Flow: a source yields timestamped messages (a [`Frame`], an [`OdometryReading`]); the
//! runtime turns them into commands ([`VelocityCommand`], [`BodyPoseGoal`]) for a
//! [`CommandSink`], and reports what it believes to a [`Telemetry`] sink. Every message says
//! when it was valid (a [`Stamp`] from the [`Clock`] in use). "No data" is a normal state: a
//! source returns `Ok(None)` and the watchdog in `execution` decides what staleness means.
//!
//! Implementations: [`sim`] (the simulated robot, the embedded default) and `crate::ros`
//! (ROS 2). Nothing above this module knows which one is running.
//!
//! Time: [`Clock`] has three implementations sharing one code path above it: [`WallClock`]
//! (real time), [`SimClock`] (advanced by the simulation loop; as fast as the pipeline keeps
//! up when not real time) and replay (a [`SimClock`] advanced to each logged stamp).

pub mod clock;
pub mod sim;

use futures::future::BoxFuture;
use nalgebra::Matrix3;

use crate::geometry::Pose2;
use crate::types::{OdometrySample, RangeBearing, Stamp};

pub use clock::{Activity, Clock, Hold, SimClock, Ticker, WallClock};

/// What can go wrong at a seam. Each variant names the source or sink.
#[derive(Debug, thiserror::Error)]
pub enum SensorError {
    /// The source or sink has shut down for good (end of a replay, node shut down).
    #[error("{name}: closed")]
    Closed {
        /// Which source or sink.
        name: String,
    },
    /// The transport failed (DDS error, robot connection lost).
    #[error("{name}: transport error: {message}")]
    Transport {
        /// Which source or sink.
        name: String,
        /// What the transport reported.
        message: String,
    },
    /// A message failed validation (wrong size, NaN, unsupported encoding).
    #[error("{name}: invalid message: {message}")]
    Invalid {
        /// Which source or sink.
        name: String,
        /// What was wrong.
        message: String,
    },
    /// The sink cannot carry this kind of command (e.g. pose goals on a velocity-only base).
    #[error("{name}: unsupported: {what}")]
    Unsupported {
        /// Which sink.
        name: String,
        /// The unsupported operation.
        what: String,
    },
}

/// Why a [`Frame`] could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Width or height is zero.
    #[error("frame is empty ({width}x{height})")]
    Empty {
        /// Pixels per row.
        width: u32,
        /// Rows.
        height: u32,
    },
    /// The row stride is shorter than a row.
    #[error("stride {stride} bytes is shorter than the width {width} pixels")]
    StrideTooSmall {
        /// Bytes per row.
        stride: u32,
        /// Pixels per row.
        width: u32,
    },
    /// The buffer is shorter than `stride * (height - 1) + width` bytes.
    #[error("buffer has {len} bytes, need at least {needed} for {width}x{height} stride {stride}")]
    BufferTooShort {
        /// Bytes in the buffer.
        len: usize,
        /// Bytes needed.
        needed: usize,
        /// Pixels per row.
        width: u32,
        /// Rows.
        height: u32,
        /// Bytes per row.
        stride: u32,
    },
    /// A width or height that does not fit a frame's `u32`.
    #[error("image {what} {size} pixels is too large for a frame")]
    TooLarge {
        /// `width` or `height`.
        what: &'static str,
        /// The size, pixels.
        size: usize,
    },
}

/// One monochrome (mono8) image from one camera, exposed at `stamp`.
///
/// The constructor checks the geometry against the buffer, so a `Frame` can be handed to the
/// detector without further checks of its layout (the detector still enforces its own minimum
/// size: libapriltag 3.3 crashes on tiny images).
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    stamp: Stamp,
    camera: usize,
    width: u32,
    height: u32,
    stride: u32,
    data: Vec<u8>,
}

impl Frame {
    /// A mono8 frame: `height` rows of `stride` bytes, each row's first `width` bytes are
    /// pixels. The last row may be cut to `width` bytes.
    pub fn mono8(
        stamp: Stamp,
        camera: usize,
        width: u32,
        height: u32,
        stride: u32,
        data: Vec<u8>,
    ) -> Result<Self, FrameError> {
        if width == 0 || height == 0 {
            return Err(FrameError::Empty { width, height });
        }
        if stride < width {
            return Err(FrameError::StrideTooSmall { stride, width });
        }
        let needed = (stride as usize)
            .saturating_mul(height as usize - 1)
            .saturating_add(width as usize);
        if data.len() < needed {
            return Err(FrameError::BufferTooShort {
                len: data.len(),
                needed,
                width,
                height,
                stride,
            });
        }
        Ok(Self {
            stamp,
            camera,
            width,
            height,
            stride,
            data,
        })
    }

    /// When the image was exposed.
    pub fn stamp(&self) -> Stamp {
        self.stamp
    }
    /// Which camera (index into the robot's camera list in the launch config).
    pub fn camera(&self) -> usize {
        self.camera
    }
    /// Pixels per row.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Rows.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Bytes per row (>= width).
    pub fn stride(&self) -> u32 {
        self.stride
    }
    /// The pixel buffer (at least `stride * (height - 1) + width` bytes).
    pub fn data(&self) -> &[u8] {
        &self.data
    }
    /// The pixel at column `u`, row `v`, or `None` outside the image.
    pub fn pixel(&self, u: u32, v: u32) -> Option<u8> {
        if u >= self.width || v >= self.height {
            return None;
        }
        self.data
            .get(v as usize * self.stride as usize + u as usize)
            .copied()
    }
    /// Gives the buffer back (e.g. to reuse it).
    pub fn into_data(self) -> Vec<u8> {
        self.data
    }
}

/// Body-frame velocity reported by odometry: forward speed (m/s) and yaw rate (rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyTwist {
    /// Forward speed along body x, m/s.
    pub linear_mps: f64,
    /// Yaw rate about body z, rad/s, counter-clockwise positive.
    pub angular_radps: f64,
}

/// One odometry message: the pose in the `odom` frame (REP-105), its covariance, and the
/// body velocity when the source reports one.
#[derive(Clone, Debug, PartialEq)]
pub struct OdometryReading {
    /// Time of validity and `odom_from_robot`.
    pub sample: OdometrySample,
    /// Covariance of the pose in the body frame, (x_m, y_m, theta_rad) ordering (a 3x3 block
    /// of `nav_msgs/Odometry`'s 6x6 (x, y, z, roll, pitch, yaw) covariance).
    pub covariance_body: Matrix3<f64>,
    /// Body velocity, when reported.
    pub twist: Option<BodyTwist>,
}

impl OdometryReading {
    /// True when pose, covariance and twist are all finite (NaN/Inf odometry must be rejected
    /// by the consumer, not integrated).
    pub fn is_finite(&self) -> bool {
        let p = &self.sample.odom_from_robot;
        p.translation.vector.iter().all(|v| v.is_finite())
            && p.rotation.re.is_finite()
            && p.rotation.im.is_finite()
            && self.covariance_body.iter().all(|v| v.is_finite())
            && self
                .twist
                .is_none_or(|t| t.linear_mps.is_finite() && t.angular_radps.is_finite())
    }
}

/// A velocity command in the body frame (ROS `Twist`: linear.x, angular.z). It carries its own
/// expiry: a sink (or the robot) must stop when `expires_at` passes without a newer command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityCommand {
    /// When the command was issued.
    pub stamp: Stamp,
    /// After this time the command is void and the robot must stop.
    pub expires_at: Stamp,
    /// Forward speed, m/s.
    pub linear_mps: f64,
    /// Yaw rate, rad/s, counter-clockwise positive.
    pub angular_radps: f64,
}

impl VelocityCommand {
    /// The zero (stop) command issued at `stamp`, valid until `expires_at`.
    pub fn zero(stamp: Stamp, expires_at: Stamp) -> Self {
        Self {
            stamp,
            expires_at,
            linear_mps: 0.0,
            angular_radps: 0.0,
        }
    }
    /// True when `now` is past the expiry.
    pub fn is_expired(&self, now: Stamp) -> bool {
        now > self.expires_at
    }
    /// True for the stop command.
    pub fn is_zero(&self) -> bool {
        self.linear_mps == 0.0 && self.angular_radps == 0.0
    }
}

/// A body-relative pose goal (how the reference drives Spot: `/spot/trajectory` with a target
/// in the body frame at the time of the command).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyPoseGoal {
    /// When the goal was issued; `robot_from_goal` is relative to the body at this time.
    pub stamp: Stamp,
    /// After this time the goal is void and the robot must stop.
    pub expires_at: Stamp,
    /// The target in the body frame at `stamp`.
    pub robot_from_goal: Pose2,
    /// Ask the base for its precise (slow, accurate) mode.
    pub precise: bool,
}

/// A source of camera images. Implementations: `sim::SimCamera`, the ROS 2 image subscriber.
pub trait Camera: Send {
    /// Index of this camera in the launch config's camera list (copied into every frame).
    fn index(&self) -> usize;
    /// A human-readable name (`frontleft`, topic name...), for logs and errors.
    fn name(&self) -> &str;
    /// Waits for the next frame. `Ok(None)`: the source is alive but had nothing usable this
    /// time (a rejected message, a blackout); `Err(Closed)`: it ended. Must be cancel-safe:
    /// the runtime drops this future on shutdown.
    fn next_frame(&mut self) -> BoxFuture<'_, Result<Option<Frame>, SensorError>>;
}

/// A source of odometry (`odom -> base_link`). Implementations: `sim::SimOdometry`, the ROS 2
/// `nav_msgs/Odometry` subscriber.
pub trait Odometry: Send {
    /// A human-readable name, for logs and errors.
    fn name(&self) -> &str;
    /// Waits for the next reading. Same contract as [`Camera::next_frame`]. Readings are passed
    /// on as they come (NaN included): validating them is the consumer's job, so that a bad
    /// reading is counted and reported rather than silently hidden.
    fn next_reading(&mut self) -> BoxFuture<'_, Result<Option<OdometryReading>, SensorError>>;
}

/// Where motion commands go. Implementations: the simulated base, ROS 2 `cmd_vel`.
/// Calls are non-blocking (publish and return).
pub trait CommandSink: Send {
    /// A human-readable name, for logs and errors.
    fn name(&self) -> &str;
    /// Sends a velocity command.
    fn send_velocity(&mut self, cmd: &VelocityCommand) -> Result<(), SensorError>;
    /// Sends a body-relative pose goal. Default: unsupported.
    fn send_pose_goal(&mut self, _goal: &BodyPoseGoal) -> Result<(), SensorError> {
        Err(SensorError::Unsupported {
            name: self.name().to_string(),
            what: "body-relative pose goals".to_string(),
        })
    }
    /// Stops the robot now (a zero velocity command, or the base's own stop).
    fn stop(&mut self, stamp: Stamp) -> Result<(), SensorError>;
}

/// The estimate the runtime reports: the robot in the `map` frame with its covariance.
#[derive(Clone, Debug, PartialEq)]
pub struct EstimateReport {
    /// Time of validity.
    pub stamp: Stamp,
    /// `map_from_robot`.
    pub map_from_robot: Pose2,
    /// Covariance in the body frame, (x_m, y_m, theta_rad) ordering.
    pub covariance_body: Matrix3<f64>,
    /// `map_from_odom` (for TF `map -> odom`, REP-105).
    pub map_from_odom: Pose2,
}

/// The plan the runtime follows, as poses in the `map` frame (for `nav_msgs/Path`).
#[derive(Clone, Debug, PartialEq)]
pub struct PlanReport {
    /// When the plan was made.
    pub stamp: Stamp,
    /// Roadmap node ids in order (start first).
    pub node_ids: Vec<usize>,
    /// One pose per node; heading = direction of the edge leaving it (the last keeps the
    /// previous edge's heading).
    pub map_from_waypoints: Vec<Pose2>,
    /// For a replan: how it compares with carrying on with the current plan (`None` for a
    /// first plan, or when the comparison could not be made).
    pub replan: Option<ReplanComparison>,
}

/// A replan against the continuation of the current plan, both evaluated from the same belief
/// (the current estimate) under the same conditioned LEPD with the planner's unbiased plan
/// evaluation: the expected size (the planner's objective) of each.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplanComparison {
    /// Expected size of the new plan.
    pub new_size: f64,
    /// Expected size of the rest of the current plan from the current pose.
    pub continuation_size: f64,
    /// Whether the new plan is better by the configured fraction and margin (adopted).
    pub adopt: bool,
}

impl std::fmt::Display for ReplanComparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "expected size {:.4e} for the new plan against {:.4e} for carrying on",
            self.new_size, self.continuation_size
        )
    }
}

/// A detection as the runtime used it.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectionReport {
    /// The observation (stamp, camera, tag id, range, bearing, covariance).
    pub observation: RangeBearing,
    /// True when the estimator ignored it (the landmark is on the ignore list).
    pub masked: bool,
}

/// Severity of a [`HealthReport`] (the `diagnostic_msgs/DiagnosticStatus` levels).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum HealthLevel {
    /// Everything fine.
    Ok,
    /// Degraded but working.
    Warn,
    /// Not working (the robot is being held still).
    Error,
    /// No data at all.
    Stale,
}

/// A health line for `/diagnostics` and the run log.
#[derive(Clone, Debug, PartialEq)]
pub struct HealthReport {
    /// When.
    pub stamp: Stamp,
    /// Which component (`watchdog`, `camera/frontleft`, `executor`).
    pub name: String,
    /// How bad.
    pub level: HealthLevel,
    /// What, in words.
    pub message: String,
}

/// Where the runtime reports what it believes (ROS 2 topics, or nothing). Every method has a
/// no-op default, so a sink implements what it can carry. Calls are non-blocking.
pub trait Telemetry: Send {
    /// The current estimate (ROS: `PoseWithCovarianceStamped` + TF `map -> odom`).
    fn publish_estimate(&mut self, _estimate: &EstimateReport) -> Result<(), SensorError> {
        Ok(())
    }
    /// The plan (ROS: `nav_msgs/Path`).
    fn publish_plan(&mut self, _plan: &PlanReport) -> Result<(), SensorError> {
        Ok(())
    }
    /// Tag detections from one frame.
    fn publish_detections(&mut self, _detections: &[DetectionReport]) -> Result<(), SensorError> {
        Ok(())
    }
    /// Health (ROS: `/diagnostics`).
    fn publish_health(&mut self, _health: &[HealthReport]) -> Result<(), SensorError> {
        Ok(())
    }
}

/// The robot's true pose, from a simulator that reports it (hardware-in-the-loop runs): for
/// the run log only, never for the estimate. Implementation: the ROS 2 ground-truth topic.
pub trait GroundTruthSource: Send {
    /// Waits for the next true pose (stamp, `map_from_robot` on the ground plane, m and rad);
    /// `None` once the source has ended. Must be cancel-safe (dropped on shutdown).
    fn next_truth(&mut self) -> BoxFuture<'_, Option<(Stamp, Pose2)>>;
}

/// The health of the robot's own inputs (a ROS robot: each topic's messages received,
/// refused and lost), reported once per period on the telemetry's health channel.
pub trait InputHealthSource: Send {
    /// Time between two reports, s (run clock).
    fn period_s(&self) -> f64;
    /// One report per input for the period that ends at `now`.
    fn reports(&mut self, now: Stamp) -> Vec<HealthReport>;
}

/// A [`Telemetry`] that drops everything (the simulated robot without ROS).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoTelemetry;

impl Telemetry for NoTelemetry {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_rejects_short_buffers_and_bad_strides() {
        let s = Stamp::default();
        assert!(matches!(
            Frame::mono8(s, 0, 0, 4, 4, vec![0; 16]),
            Err(FrameError::Empty { .. })
        ));
        assert!(matches!(
            Frame::mono8(s, 0, 8, 4, 4, vec![0; 64]),
            Err(FrameError::StrideTooSmall { .. })
        ));
        // 3 full rows of 10 plus a last row cut to 8 = 38 bytes is enough; 37 is not.
        assert!(Frame::mono8(s, 0, 8, 4, 10, vec![0; 38]).is_ok());
        assert!(matches!(
            Frame::mono8(s, 0, 8, 4, 10, vec![0; 37]),
            Err(FrameError::BufferTooShort { needed: 38, .. })
        ));
    }

    #[test]
    fn frame_pixel_reads_through_the_stride() {
        let data: Vec<u8> = (0..40).collect();
        let f = Frame::mono8(Stamp::default(), 2, 8, 4, 10, data).unwrap();
        assert_eq!(f.pixel(3, 2), Some(23));
        assert_eq!(f.pixel(8, 0), None);
        assert_eq!(f.pixel(0, 4), None);
        assert_eq!(f.camera(), 2);
    }

    #[test]
    fn odometry_reading_with_nan_is_not_finite() {
        let mut r = OdometryReading {
            sample: OdometrySample {
                stamp: Stamp::default(),
                odom_from_robot: crate::geometry::pose(1.0, 2.0, 0.3),
            },
            covariance_body: Matrix3::identity(),
            twist: None,
        };
        assert!(r.is_finite());
        r.sample.odom_from_robot.translation.vector.x = f64::NAN;
        assert!(!r.is_finite());
        r.sample.odom_from_robot.translation.vector.x = 0.0;
        r.twist = Some(BodyTwist {
            linear_mps: f64::INFINITY,
            angular_radps: 0.0,
        });
        assert!(!r.is_finite());
    }

    #[test]
    fn velocity_command_expires_after_its_deadline() {
        let c = VelocityCommand::zero(Stamp { nanos: 0 }, Stamp { nanos: 100 });
        assert!(c.is_zero());
        assert!(!c.is_expired(Stamp { nanos: 100 }));
        assert!(c.is_expired(Stamp { nanos: 101 }));
    }
}
