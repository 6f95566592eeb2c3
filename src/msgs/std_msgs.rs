//! `std_msgs`: the header every stamped message carries, and a plain string.

use serde::{Deserialize, Serialize};

use super::builtin_interfaces::{TIME_DEF, Time};
use super::{MsgDef, ros_message};

/// `std_msgs/msg/Header`: time of validity and the frame the data is expressed in.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was valid (acquisition time for sensor data).
    pub stamp: Time,
    /// The coordinate frame (`map`, `odom`, `base_link`, a camera optical frame).
    pub frame_id: String,
}
/// Definition of [`Header`].
pub static HEADER_DEF: MsgDef = MsgDef {
    name: "std_msgs/msg/Header",
    text: "builtin_interfaces/Time stamp\nstring frame_id\n",
    deps: &[&TIME_DEF],
};
ros_message!(Header, HEADER_DEF);

/// `std_msgs/msg/String`: one UTF-8 string (we use it for JSON run metadata on a topic).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}
/// Definition of [`StringMsg`].
pub static STRING_DEF: MsgDef = MsgDef {
    name: "std_msgs/msg/String",
    text: "string data\n",
    deps: &[],
};
ros_message!(StringMsg, STRING_DEF);
