//! `nav_msgs`: odometry and paths.

use serde::{Deserialize, Serialize};

use super::geometry_msgs::{
    POSE_STAMPED_DEF, POSE_WITH_COVARIANCE_DEF, PoseStamped, PoseWithCovariance,
    TWIST_WITH_COVARIANCE_DEF, TwistWithCovariance,
};
use super::std_msgs::{HEADER_DEF, Header};
use super::{MsgDef, ros_message};

/// `nav_msgs/msg/Odometry`: pose of `child_frame_id` (base_link) in `header.frame_id` (odom),
/// and its velocity in `child_frame_id`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}
/// Definition of [`Odometry`].
pub static ODOMETRY_DEF: MsgDef = MsgDef {
    name: "nav_msgs/msg/Odometry",
    text: "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n",
    deps: &[
        &HEADER_DEF,
        &POSE_WITH_COVARIANCE_DEF,
        &TWIST_WITH_COVARIANCE_DEF,
    ],
};
ros_message!(Odometry, ODOMETRY_DEF);

/// `nav_msgs/msg/Path`: a sequence of poses (ours: the plan's nodes in the map frame).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Path {
    pub header: Header,
    pub poses: Vec<PoseStamped>,
}
/// Definition of [`Path`].
pub static PATH_DEF: MsgDef = MsgDef {
    name: "nav_msgs/msg/Path",
    text: "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
    deps: &[&HEADER_DEF, &POSE_STAMPED_DEF],
};
ros_message!(Path, PATH_DEF);
