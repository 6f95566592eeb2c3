//! `tf2_msgs`: the message on `/tf` and `/tf_static`.

use serde::{Deserialize, Serialize};

use super::geometry_msgs::{TRANSFORM_STAMPED_DEF, TransformStamped};
use super::{MsgDef, ros_message};

/// `tf2_msgs/msg/TFMessage`: a batch of transforms (e.g. `map -> odom`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    pub transforms: Vec<TransformStamped>,
}
/// Definition of [`TfMessage`].
pub static TF_MESSAGE_DEF: MsgDef = MsgDef {
    name: "tf2_msgs/msg/TFMessage",
    text: "geometry_msgs/TransformStamped[] transforms\n",
    deps: &[&TRANSFORM_STAMPED_DEF],
};
ros_message!(TfMessage, TF_MESSAGE_DEF);
