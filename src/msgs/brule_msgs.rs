//! `brule_msgs`: this project's own message types, stored like the standard ones (CDR body,
//! `ros2msg` schema embedded in the log), so any ROS-aware reader decodes them from the file.
//!
//! Conventions: `header.stamp` is the time of validity; planar quantities are in the frames named
//! by their fields (`base_link` flattened onto the ground plane for observations, `map` for
//! plans and landmarks); SI units, radians.

use serde::{Deserialize, Serialize};

use super::geometry_msgs::{POINT_DEF, Point};
use super::std_msgs::{HEADER_DEF, Header};
use super::{MsgDef, ros_message};

/// `brule_msgs/msg/TagDetection`: one AprilTag seen by one camera, reduced to range and bearing
/// in the flattened `base_link` frame, with the flag saying whether the estimator masked it
/// (its tag is on the ignore list of landmarks treated as absent).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TagDetection {
    /// `stamp` = image exposure time; `frame_id` = `base_link`.
    pub header: Header,
    /// Index of the camera in the robot's camera list.
    pub camera_index: u32,
    /// The tag id.
    pub tag_id: u32,
    /// Horizontal distance from `base_link` to the tag centre, metres.
    pub range_m: f64,
    /// Angle of the tag centre from the body x axis, radians, counter-clockwise positive.
    pub bearing_rad: f64,
    /// Row-major 2x2 covariance of (range_m, bearing_rad): m^2, m*rad, m*rad, rad^2.
    pub covariance: [f64; 4],
    /// True when the detection was withheld from the online estimator (masked landmark).
    pub masked: bool,
}
/// Definition of [`TagDetection`].
pub static TAG_DETECTION_DEF: MsgDef = MsgDef {
    name: "brule_msgs/msg/TagDetection",
    text: "# One AprilTag detection as range/bearing in the flattened base_link frame.\n\
std_msgs/Header header\n\
uint32 camera_index\n\
uint32 tag_id\n\
float64 range_m\n\
float64 bearing_rad\n\
# row-major covariance of (range_m, bearing_rad)\n\
float64[4] covariance\n\
# true when the online estimator ignored it (landmark treated as absent)\n\
bool masked\n",
    deps: &[&HEADER_DEF],
};
ros_message!(TagDetection, TAG_DETECTION_DEF);

/// `brule_msgs/msg/ExecutorState`: what the plan executor is doing.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ExecutorState {
    pub header: Header,
    /// A short state name: `idle`, `turning`, `driving`, `reached`, `aborted`, `stopped`, ...
    pub state: String,
    /// Index into the plan's node list of the node being approached; -1 when none.
    pub target_index: i32,
    /// Number of nodes in the plan.
    pub plan_node_count: u32,
    /// Distance from the estimated robot position to the target node, metres (NaN if none).
    pub distance_to_target_m: f64,
    /// Heading error toward the target node, radians (NaN if none).
    pub heading_error_rad: f64,
    /// Free text (reason for a transition).
    pub detail: String,
}
/// Definition of [`ExecutorState`].
pub static EXECUTOR_STATE_DEF: MsgDef = MsgDef {
    name: "brule_msgs/msg/ExecutorState",
    text: "std_msgs/Header header\n\
string state\n\
# index into the plan's nodes of the current target, -1 when none\n\
int32 target_index\n\
uint32 plan_node_count\n\
float64 distance_to_target_m\n\
float64 heading_error_rad\n\
string detail\n",
    deps: &[&HEADER_DEF],
};
ros_message!(ExecutorState, EXECUTOR_STATE_DEF);

/// `brule_msgs/msg/WatchdogEvent`: an input went stale or invalid (or recovered), and what the
/// watchdog did about it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WatchdogEvent {
    pub header: Header,
    /// The input: `odometry`, `camera`, `estimate`, `clock`, ...
    pub source: String,
    /// What happened: `stale`, `invalid`, `resumed`, `abort`, ...
    pub kind: String,
    /// Age of the newest sample of `source` when the event fired, seconds (NaN if unknown).
    pub age_s: f64,
    /// Free text: the reason, the action taken.
    pub detail: String,
}
/// Definition of [`WatchdogEvent`].
pub static WATCHDOG_EVENT_DEF: MsgDef = MsgDef {
    name: "brule_msgs/msg/WatchdogEvent",
    text: "std_msgs/Header header\n\
string source\n\
string kind\n\
float64 age_s\n\
string detail\n",
    deps: &[&HEADER_DEF],
};
ros_message!(WatchdogEvent, WATCHDOG_EVENT_DEF);

/// `brule_msgs/msg/PlanInfo`: the plan as roadmap node ids with their map-frame positions, the
/// planner that produced it and its predicted final uncertainty (planner's metric, lower is better).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanInfo {
    /// `frame_id` = `map`.
    pub header: Header,
    /// `brule`, `brule-e`, `brm`, ...
    pub planner: String,
    /// Roadmap node ids in visiting order, start first, goal last.
    pub node_ids: Vec<i64>,
    /// Positions of those nodes in the map frame, metres (z = 0).
    pub waypoints: Vec<Point>,
    /// The planner's uncertainty metric at the goal (NaN if not computed).
    pub expected_uncertainty: f64,
}
/// Definition of [`PlanInfo`].
pub static PLAN_INFO_DEF: MsgDef = MsgDef {
    name: "brule_msgs/msg/PlanInfo",
    text: "std_msgs/Header header\n\
string planner\n\
int64[] node_ids\n\
# node positions in the map frame\n\
geometry_msgs/Point[] waypoints\n\
float64 expected_uncertainty\n",
    deps: &[&HEADER_DEF, &POINT_DEF],
};
ros_message!(PlanInfo, PLAN_INFO_DEF);

/// `brule_msgs/msg/LandmarkArray`: estimated landmark positions in the map frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LandmarkArray {
    /// `frame_id` = `map`.
    pub header: Header,
    /// Tag ids, one per landmark.
    pub tag_ids: Vec<u32>,
    /// x of each landmark, metres.
    pub x_m: Vec<f64>,
    /// y of each landmark, metres.
    pub y_m: Vec<f64>,
    /// Per landmark, (xx, xy, yy) of its marginal position covariance, m^2 (3 entries each).
    pub covariance: Vec<f64>,
}
/// Definition of [`LandmarkArray`].
pub static LANDMARK_ARRAY_DEF: MsgDef = MsgDef {
    name: "brule_msgs/msg/LandmarkArray",
    text: "std_msgs/Header header\n\
uint32[] tag_ids\n\
float64[] x_m\n\
float64[] y_m\n\
# per landmark: xx, xy, yy of its position covariance (3 entries each)\n\
float64[] covariance\n",
    deps: &[&HEADER_DEF],
};
ros_message!(LandmarkArray, LANDMARK_ARRAY_DEF);

/// Every message of the package, for tools and for the test that checks these definitions
/// against the ROS 2 interface package in `ros2/brule_msgs/msg/`.
pub static ALL: [&MsgDef; 5] = [
    &EXECUTOR_STATE_DEF,
    &LANDMARK_ARRAY_DEF,
    &PLAN_INFO_DEF,
    &TAG_DETECTION_DEF,
    &WATCHDOG_EVENT_DEF,
];
