//! Conversions between crate values and ROS messages.
//!
//! Planar poses become 3-D poses with z = 0 and a pure yaw quaternion; the reverse direction
//! flattens (drops z, roll and pitch) and rejects non-finite or zero quaternions. A planar
//! covariance over (x, y, theta) maps to rows/columns 0, 1, 5 of the 6x6 ROS covariance.
//!
//! Covariance frames: the crate keeps pose covariances in the robot's body frame; a ROS
//! `PoseWithCovariance` expresses its covariance in the frame of the message's header (the
//! parent: `map` for the estimate, `odom` for `Odometry.pose`), while `Odometry.twist` is in
//! the child frame. [`covariance_to_parent_frame`] and [`covariance_to_body_frame`] convert
//! between the two (`C_parent = J C_body J^T`, `J = diag(R(yaw), 1)`), and every message builder
//! here that takes a body-frame covariance rotates it.
//! Everything arriving from outside is validated: NaN/Inf give [`MsgError::NonFinite`].

use nalgebra::{Matrix2, Matrix3};

use super::MsgError;
use super::brule_msgs::TagDetection;
use super::builtin_interfaces::Time;
use super::geometry_msgs::{Point, Pose, PoseWithCovariance, Quaternion, Transform, Vector3};
use super::nav_msgs::Odometry;
use super::std_msgs::Header;
use crate::geometry::{Pose2, heading, pose};
use crate::types::{OdometrySample, RangeBearing, Stamp};

/// Indices of (x, y, yaw) in the (x, y, z, roll, pitch, yaw) ordering of ROS covariances.
pub const PLANAR_COVARIANCE_INDICES: [usize; 3] = [0, 1, 5];

impl From<Stamp> for Time {
    /// Splits nanoseconds into (sec, nanosec). Seconds beyond the i32 range (year 2038 for Unix
    /// time) saturate.
    fn from(stamp: Stamp) -> Self {
        let sec = stamp.nanos.div_euclid(1_000_000_000);
        let nanosec = stamp.nanos.rem_euclid(1_000_000_000) as u32;
        match i32::try_from(sec) {
            Ok(sec) => Time { sec, nanosec },
            Err(_) if sec > 0 => Time {
                sec: i32::MAX,
                nanosec: 999_999_999,
            },
            Err(_) => Time {
                sec: i32::MIN,
                nanosec: 0,
            },
        }
    }
}

impl From<Time> for Stamp {
    /// Exact: every `Time` fits in i64 nanoseconds.
    fn from(t: Time) -> Self {
        Stamp {
            nanos: t.sec as i64 * 1_000_000_000 + t.nanosec as i64,
        }
    }
}

impl Header {
    /// A header at `stamp` in `frame_id`.
    pub fn new(stamp: Stamp, frame_id: impl Into<String>) -> Self {
        Header {
            stamp: stamp.into(),
            frame_id: frame_id.into(),
        }
    }
}

fn finite(field: &'static str, value: f64) -> Result<f64, MsgError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(MsgError::NonFinite { field, value })
    }
}

/// The quaternion of a rotation by `yaw_rad` about z.
pub fn quaternion_from_yaw(yaw_rad: f64) -> Quaternion {
    let (s, c) = (yaw_rad * 0.5).sin_cos();
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: s,
        w: c,
    }
}

/// The yaw (rotation about z after flattening) of a quaternion, radians in (-pi, pi].
/// Rejects non-finite components and quaternions of (near) zero norm.
pub fn yaw_from_quaternion(q: &Quaternion) -> Result<f64, MsgError> {
    let x = finite("orientation.x", q.x)?;
    let y = finite("orientation.y", q.y)?;
    let z = finite("orientation.z", q.z)?;
    let w = finite("orientation.w", q.w)?;
    let n2 = x * x + y * y + z * z + w * w;
    if n2 < 1e-12 {
        return Err(MsgError::Invalid {
            field: "orientation",
            message: "quaternion has zero norm".into(),
        });
    }
    // Normalisation cancels in atan2 except for the 1 - 2(..) term.
    Ok((2.0 * (w * z + x * y)).atan2(n2 - 2.0 * (y * y + z * z)))
}

/// A planar pose as a ROS pose (z = 0, yaw-only orientation).
pub fn pose_from_pose2(p: &Pose2) -> Pose {
    Pose {
        position: Point {
            x: p.translation.vector.x,
            y: p.translation.vector.y,
            z: 0.0,
        },
        orientation: quaternion_from_yaw(heading(p)),
    }
}

/// A ROS pose flattened onto the ground plane (z, roll and pitch dropped).
pub fn pose2_from_pose(p: &Pose) -> Result<Pose2, MsgError> {
    let x = finite("position.x", p.position.x)?;
    let y = finite("position.y", p.position.y)?;
    finite("position.z", p.position.z)?;
    let yaw = yaw_from_quaternion(&p.orientation)?;
    Ok(pose(x, y, yaw))
}

/// A planar pose as a ROS transform (`parent_from_child`).
pub fn transform_from_pose2(p: &Pose2) -> Transform {
    Transform {
        translation: Vector3 {
            x: p.translation.vector.x,
            y: p.translation.vector.y,
            z: 0.0,
        },
        rotation: quaternion_from_yaw(heading(p)),
    }
}

/// A ROS transform flattened onto the ground plane.
pub fn pose2_from_transform(t: &Transform) -> Result<Pose2, MsgError> {
    pose2_from_pose(&Pose {
        position: Point {
            x: t.translation.x,
            y: t.translation.y,
            z: t.translation.z,
        },
        orientation: t.rotation,
    })
}

/// Embeds a planar (x, y, theta) covariance into a 6x6 row-major ROS covariance; the other
/// entries are 0.
pub fn covariance36_from_planar(cov: &Matrix3<f64>) -> [f64; 36] {
    let mut out = [0.0; 36];
    for (r, &ri) in PLANAR_COVARIANCE_INDICES.iter().enumerate() {
        for (c, &ci) in PLANAR_COVARIANCE_INDICES.iter().enumerate() {
            if let Some(slot) = out.get_mut(ri * 6 + ci) {
                *slot = cov[(r, c)];
            }
        }
    }
    out
}

/// Extracts the planar (x, y, theta) block of a 6x6 row-major ROS covariance; rejects NaN/Inf.
pub fn planar_from_covariance36(cov: &[f64; 36]) -> Result<Matrix3<f64>, MsgError> {
    let mut out = Matrix3::zeros();
    for (r, &ri) in PLANAR_COVARIANCE_INDICES.iter().enumerate() {
        for (c, &ci) in PLANAR_COVARIANCE_INDICES.iter().enumerate() {
            let v = cov.get(ri * 6 + ci).copied().unwrap_or(f64::NAN);
            out[(r, c)] = finite("covariance", v)?;
        }
    }
    Ok(out)
}

/// The Jacobian `diag(R(yaw), 1)` that takes body-frame (x, y, theta) errors into a parent
/// frame in which the body has heading `yaw_rad`.
fn body_to_parent_jacobian(yaw_rad: f64) -> Matrix3<f64> {
    let (s, c) = yaw_rad.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// A body-frame planar (x, y, theta) covariance expressed in the parent frame in which the body
/// has heading `yaw_rad` (radians): `J C_body J^T`, `J = diag(R(yaw), 1)`. The theta variance and
/// the position block's eigenvalues are unchanged.
pub fn covariance_to_parent_frame(yaw_rad: f64, cov_body: &Matrix3<f64>) -> Matrix3<f64> {
    let j = body_to_parent_jacobian(yaw_rad);
    j * cov_body * j.transpose()
}

/// The inverse of [`covariance_to_parent_frame`]: a parent-frame planar covariance seen in the
/// body frame (`J^T C_parent J`).
pub fn covariance_to_body_frame(yaw_rad: f64, cov_parent: &Matrix3<f64>) -> Matrix3<f64> {
    let j = body_to_parent_jacobian(yaw_rad);
    j.transpose() * cov_parent * j
}

/// A planar pose with a (x, y, theta) covariance already in the pose's parent frame, as a ROS
/// `PoseWithCovariance` (no rotation).
pub fn pose_with_covariance(p: &Pose2, cov_parent: &Matrix3<f64>) -> PoseWithCovariance {
    PoseWithCovariance {
        pose: pose_from_pose2(p),
        covariance: covariance36_from_planar(cov_parent),
    }
}

/// A planar pose with its body-frame (x, y, theta) covariance as a ROS `PoseWithCovariance`,
/// the covariance rotated into the parent (header) frame as the message definition says.
pub fn pose_with_body_covariance(p: &Pose2, cov_body: &Matrix3<f64>) -> PoseWithCovariance {
    pose_with_covariance(p, &covariance_to_parent_frame(heading(p), cov_body))
}

/// The planar pose and body-frame covariance of a ROS `PoseWithCovariance` whose covariance is
/// in the parent (header) frame; rejects NaN/Inf.
pub fn pose2_and_body_covariance(
    p: &PoseWithCovariance,
) -> Result<(Pose2, Matrix3<f64>), MsgError> {
    let pose = pose2_from_pose(&p.pose)?;
    let cov = planar_from_covariance36(&p.covariance)?;
    Ok((pose, covariance_to_body_frame(heading(&pose), &cov)))
}

/// A detection (and whether it was masked) as a `TagDetection` message in `base_link`.
pub fn tag_detection_from_range_bearing(obs: &RangeBearing, masked: bool) -> TagDetection {
    let c = &obs.covariance;
    TagDetection {
        header: Header::new(obs.stamp, "base_link"),
        camera_index: u32::try_from(obs.camera).unwrap_or(u32::MAX),
        tag_id: obs.tag_id,
        range_m: obs.range_m,
        bearing_rad: obs.bearing_rad,
        covariance: [c[(0, 0)], c[(0, 1)], c[(1, 0)], c[(1, 1)]],
        masked,
    }
}

/// A `TagDetection` back into a crate observation and its masked flag. Rejects non-finite
/// values, negative range and a covariance that is not symmetric positive definite.
pub fn range_bearing_from_tag_detection(
    msg: &TagDetection,
) -> Result<(RangeBearing, bool), MsgError> {
    let range_m = finite("range_m", msg.range_m)?;
    let bearing_rad = finite("bearing_rad", msg.bearing_rad)?;
    if range_m < 0.0 {
        return Err(MsgError::Invalid {
            field: "range_m",
            message: format!("negative range {range_m}"),
        });
    }
    let [a, b, c, d] = msg.covariance;
    for v in msg.covariance {
        finite("covariance", v)?;
    }
    let sym_tol = 1e-9 * (a.abs() + d.abs()).max(1e-300);
    if (b - c).abs() > sym_tol || a <= 0.0 || d <= 0.0 || a * d - b * c <= 0.0 {
        return Err(MsgError::Invalid {
            field: "covariance",
            message: format!("not symmetric positive definite: [{a}, {b}; {c}, {d}]"),
        });
    }
    Ok((
        RangeBearing {
            stamp: msg.header.stamp.into(),
            camera: msg.camera_index as usize,
            tag_id: msg.tag_id,
            range_m,
            bearing_rad,
            covariance: Matrix2::new(a, b, c, d),
        },
        msg.masked,
    ))
}

/// An odometry sample (`odom_from_robot`) as `nav_msgs/Odometry` with frames `odom` and
/// `base_link`, its body-frame planar covariance (zeros if unknown) rotated into `odom` (the
/// header frame, where the message definition puts the pose covariance), and planar body
/// velocity (child frame, twist covariance unknown: zeros).
pub fn odometry_from_sample(
    sample: &OdometrySample,
    covariance_body: &Matrix3<f64>,
    linear_mps: f64,
    angular_radps: f64,
) -> Odometry {
    let mut out = Odometry {
        header: Header::new(sample.stamp, "odom"),
        child_frame_id: "base_link".into(),
        pose: pose_with_body_covariance(&sample.odom_from_robot, covariance_body),
        ..Odometry::default()
    };
    out.twist.twist.linear.x = linear_mps;
    out.twist.twist.angular.z = angular_radps;
    out
}

/// `nav_msgs/Odometry` back into a crate sample (flattened), validated.
pub fn sample_from_odometry(msg: &Odometry) -> Result<OdometrySample, MsgError> {
    Ok(OdometrySample {
        stamp: msg.header.stamp.into(),
        odom_from_robot: pose2_from_pose(&msg.pose.pose)?,
    })
}
