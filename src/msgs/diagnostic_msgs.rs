//! `diagnostic_msgs`: health reports on `/diagnostics`.

use serde::{Deserialize, Serialize};

use super::std_msgs::{HEADER_DEF, Header};
use super::{MsgDef, ros_message};

/// `diagnostic_msgs/msg/KeyValue`: one named value of a status.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}
/// Definition of [`KeyValue`].
pub static KEY_VALUE_DEF: MsgDef = MsgDef {
    name: "diagnostic_msgs/msg/KeyValue",
    text: "string key\nstring value\n",
    deps: &[],
};
ros_message!(KeyValue, KEY_VALUE_DEF);

/// `diagnostic_msgs/msg/DiagnosticStatus`: the state of one component.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// One of [`DiagnosticStatus::OK`], `WARN`, `ERROR`, `STALE`.
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}
impl DiagnosticStatus {
    /// Level: working.
    pub const OK: u8 = 0;
    /// Level: degraded.
    pub const WARN: u8 = 1;
    /// Level: failed.
    pub const ERROR: u8 = 2;
    /// Level: no recent data.
    pub const STALE: u8 = 3;
}
/// Definition of [`DiagnosticStatus`].
pub static DIAGNOSTIC_STATUS_DEF: MsgDef = MsgDef {
    name: "diagnostic_msgs/msg/DiagnosticStatus",
    text: "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\nbyte level\nstring name\nstring message\nstring hardware_id\nKeyValue[] values\n",
    deps: &[&KEY_VALUE_DEF],
};
ros_message!(DiagnosticStatus, DIAGNOSTIC_STATUS_DEF);

/// `diagnostic_msgs/msg/DiagnosticArray`: every component's status at one time.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}
/// Definition of [`DiagnosticArray`].
pub static DIAGNOSTIC_ARRAY_DEF: MsgDef = MsgDef {
    name: "diagnostic_msgs/msg/DiagnosticArray",
    text: "std_msgs/Header header\nDiagnosticStatus[] status\n",
    deps: &[&HEADER_DEF, &DIAGNOSTIC_STATUS_DEF],
};
ros_message!(DiagnosticArray, DIAGNOSTIC_ARRAY_DEF);
