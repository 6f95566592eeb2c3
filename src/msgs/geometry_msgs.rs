//! `geometry_msgs`: points, orientations, poses, twists and transforms (3-D, metres, radians,
//! REP-103), with and without covariance and headers.
//!
//! Covariances are 6x6 row-major over (x, y, z, roll, pitch, yaw); a planar 3x3 covariance over
//! (x, y, theta) occupies rows/columns 0, 1 and 5 (see [`super::convert`]).

use serde::{Deserialize, Serialize};
use serde_big_array::BigArray;

use super::std_msgs::{HEADER_DEF, Header};
use super::{MsgDef, ros_message};

/// `geometry_msgs/msg/Point`: a position, metres.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}
/// Definition of [`Point`].
pub static POINT_DEF: MsgDef = MsgDef {
    name: "geometry_msgs/msg/Point",
    text: "float64 x\nfloat64 y\nfloat64 z\n",
    deps: &[],
};
ros_message!(Point, POINT_DEF);

/// `geometry_msgs/msg/Quaternion`: an orientation (unit quaternion, `w` the scalar part).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}
impl Default for Quaternion {
    /// The identity rotation (ROS's default `w = 1`).
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}
/// Definition of [`Quaternion`].
pub static QUATERNION_DEF: MsgDef = MsgDef {
    name: "geometry_msgs/msg/Quaternion",
    text: "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    deps: &[],
};
ros_message!(Quaternion, QUATERNION_DEF);

/// `geometry_msgs/msg/Vector3`: a free vector (translation, linear or angular velocity).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}
/// Definition of [`Vector3`].
pub static VECTOR3_DEF: MsgDef = MsgDef {
    name: "geometry_msgs/msg/Vector3",
    text: "float64 x\nfloat64 y\nfloat64 z\n",
    deps: &[],
};
ros_message!(Vector3, VECTOR3_DEF);

/// `geometry_msgs/msg/Pose`: position and orientation of a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}
/// Definition of [`Pose`].
pub static POSE_DEF: MsgDef = MsgDef {
    name: "geometry_msgs/msg/Pose",
    text: "Point position\nQuaternion orientation\n",
    deps: &[&POINT_DEF, &QUATERNION_DEF],
};
ros_message!(Pose, POSE_DEF);

/// `geometry_msgs/msg/PoseStamped`: a pose in `header.frame_id` at `header.stamp`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}
/// Definition of [`PoseStamped`].
pub static POSE_STAMPED_DEF: MsgDef = MsgDef {
    name: "geometry_msgs/msg/PoseStamped",
    text: "std_msgs/Header header\nPose pose\n",
    deps: &[&HEADER_DEF, &POSE_DEF],
};
ros_message!(PoseStamped, POSE_STAMPED_DEF);

/// `geometry_msgs/msg/PoseWithCovariance`: a pose with its 6x6 row-major covariance over
/// (x, y, z, roll, pitch, yaw).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    #[serde(with = "BigArray")]
    pub covariance: [f64; 36],
}
impl Default for PoseWithCovariance {
    fn default() -> Self {
        Self {
            pose: Pose::default(),
            covariance: [0.0; 36],
        }
    }
}
/// Definition of [`PoseWithCovariance`].
pub static POSE_WITH_COVARIANCE_DEF: MsgDef = MsgDef {
    name: "geometry_msgs/msg/PoseWithCovariance",
    text: "Pose pose\nfloat64[36] covariance\n",
    deps: &[&POSE_DEF],
};
ros_message!(PoseWithCovariance, POSE_WITH_COVARIANCE_DEF);

/// `geometry_msgs/msg/PoseWithCovarianceStamped`: an estimate (ours: robot in the map frame).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    pub header: Header,
    pub pose: PoseWithCovariance,
}
/// Definition of [`PoseWithCovarianceStamped`].
pub static POSE_WITH_COVARIANCE_STAMPED_DEF: MsgDef = MsgDef {
    name: "geometry_msgs/msg/PoseWithCovarianceStamped",
    text: "std_msgs/Header header\nPoseWithCovariance pose\n",
    deps: &[&HEADER_DEF, &POSE_WITH_COVARIANCE_DEF],
};
ros_message!(PoseWithCovarianceStamped, POSE_WITH_COVARIANCE_STAMPED_DEF);

/// `geometry_msgs/msg/Twist`: linear (m/s) and angular (rad/s) velocity, body frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}
/// Definition of [`Twist`].
pub static TWIST_DEF: MsgDef = MsgDef {
    name: "geometry_msgs/msg/Twist",
    text: "Vector3  linear\nVector3  angular\n",
    deps: &[&VECTOR3_DEF],
};
ros_message!(Twist, TWIST_DEF);

/// `geometry_msgs/msg/TwistStamped`: a velocity command or measurement with its time.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistStamped {
    pub header: Header,
    pub twist: Twist,
}
/// Definition of [`TwistStamped`].
pub static TWIST_STAMPED_DEF: MsgDef = MsgDef {
    name: "geometry_msgs/msg/TwistStamped",
    text: "std_msgs/Header header\nTwist twist\n",
    deps: &[&HEADER_DEF, &TWIST_DEF],
};
ros_message!(TwistStamped, TWIST_STAMPED_DEF);

/// `geometry_msgs/msg/TwistWithCovariance`: a velocity with its 6x6 row-major covariance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    #[serde(with = "BigArray")]
    pub covariance: [f64; 36],
}
impl Default for TwistWithCovariance {
    fn default() -> Self {
        Self {
            twist: Twist::default(),
            covariance: [0.0; 36],
        }
    }
}
/// Definition of [`TwistWithCovariance`].
pub static TWIST_WITH_COVARIANCE_DEF: MsgDef = MsgDef {
    name: "geometry_msgs/msg/TwistWithCovariance",
    text: "Twist twist\nfloat64[36] covariance\n",
    deps: &[&TWIST_DEF],
};
ros_message!(TwistWithCovariance, TWIST_WITH_COVARIANCE_DEF);

/// `geometry_msgs/msg/Transform`: `parent_from_child` as translation and rotation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}
/// Definition of [`Transform`].
pub static TRANSFORM_DEF: MsgDef = MsgDef {
    name: "geometry_msgs/msg/Transform",
    text: "Vector3 translation\nQuaternion rotation\n",
    deps: &[&VECTOR3_DEF, &QUATERNION_DEF],
};
ros_message!(Transform, TRANSFORM_DEF);

/// `geometry_msgs/msg/TransformStamped`: `header.frame_id <- child_frame_id` at a time (a TF edge).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}
/// Definition of [`TransformStamped`].
pub static TRANSFORM_STAMPED_DEF: MsgDef = MsgDef {
    name: "geometry_msgs/msg/TransformStamped",
    text: "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
    deps: &[&HEADER_DEF, &TRANSFORM_DEF],
};
ros_message!(TransformStamped, TRANSFORM_STAMPED_DEF);
