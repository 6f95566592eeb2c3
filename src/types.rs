//! The few value types that cross module boundaries: time stamps, landmark observations and
//! odometry samples. Producers (perception, sensors) create them; consumers (estimation,
//! execution, logging) read them. Each carries its time of validity.

use nalgebra::Matrix2;
use serde::{Deserialize, Serialize};

use crate::geometry::Pose2;

/// A time of validity: nanoseconds since an epoch chosen by the [`Clock`](crate::sensors) in
/// use (Unix epoch for wall time, trial start for simulation). Integer, so it is totally ordered
/// and survives round trips through ROS `builtin_interfaces/Time` exactly.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Stamp {
    pub nanos: i64,
}

impl Stamp {
    /// The stamp `secs` seconds after the epoch (rounded to the nearest nanosecond).
    /// Non-finite inputs saturate; validate upstream.
    pub fn from_secs_f64(secs: f64) -> Self {
        Self {
            nanos: (secs * 1e9).round() as i64,
        }
    }

    /// Seconds since the epoch.
    pub fn as_secs_f64(&self) -> f64 {
        self.nanos as f64 * 1e-9
    }

    /// `self - earlier` in seconds (negative if `earlier` is later).
    pub fn seconds_since(&self, earlier: Stamp) -> f64 {
        (self.nanos - earlier.nanos) as f64 * 1e-9
    }

    /// This stamp shifted by `secs` seconds.
    pub fn plus_secs(&self, secs: f64) -> Self {
        Self {
            nanos: self.nanos + (secs * 1e9).round() as i64,
        }
    }

    /// ROS `builtin_interfaces/Time` split: (sec, nanosec).
    pub fn to_ros(&self) -> (i32, u32) {
        let sec = self.nanos.div_euclid(1_000_000_000);
        let nsec = self.nanos.rem_euclid(1_000_000_000);
        (sec as i32, nsec as u32)
    }

    /// From ROS `builtin_interfaces/Time`.
    pub fn from_ros(sec: i32, nanosec: u32) -> Self {
        Self {
            nanos: sec as i64 * 1_000_000_000 + nanosec as i64,
        }
    }
}

/// One landmark (AprilTag) seen by one camera, reduced to range and bearing in the robot's
/// flattened body frame (`base_link` projected onto the ground plane: x forward, y left).
#[derive(Clone, Debug, PartialEq)]
pub struct RangeBearing {
    /// When the image was exposed.
    pub stamp: Stamp,
    /// Which camera saw it (index into the robot's camera list).
    pub camera: usize,
    /// The tag id.
    pub tag_id: u32,
    /// Horizontal distance from `base_link` to the tag centre, metres.
    pub range_m: f64,
    /// Angle of the tag centre from the body x axis, radians, counter-clockwise positive.
    pub bearing_rad: f64,
    /// Covariance of (range_m, bearing_rad), units m^2, m*rad, rad^2. Never zero.
    pub covariance: Matrix2<f64>,
}

/// An odometry reading: the robot pose in the odometry frame (`odom -> base_link`, REP-105) and
/// its covariance in the body frame, (x_m, y_m, theta_rad) ordering.
#[derive(Clone, Debug, PartialEq)]
pub struct OdometrySample {
    /// Time of validity.
    pub stamp: Stamp,
    /// `odom_from_base_link`.
    pub odom_from_robot: Pose2,
}
