//! `builtin_interfaces`: time and duration as (seconds, nanoseconds).

use serde::{Deserialize, Serialize};

use super::{MsgDef, ros_message};

/// `builtin_interfaces/msg/Time`: a point in time, `sec + nanosec * 1e-9` seconds after the
/// clock's epoch; `nanosec` is always below 1e9.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Time {
    /// Whole seconds (may be negative before the epoch).
    pub sec: i32,
    /// Nanoseconds within the second, `0..1_000_000_000`.
    pub nanosec: u32,
}
/// Definition of [`Time`].
pub static TIME_DEF: MsgDef = MsgDef {
    name: "builtin_interfaces/msg/Time",
    text: "int32 sec\nuint32 nanosec\n",
    deps: &[],
};
ros_message!(Time, TIME_DEF);

/// `builtin_interfaces/msg/Duration`: a signed time span, `sec + nanosec * 1e-9` seconds.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Duration {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, `0..1_000_000_000`.
    pub nanosec: u32,
}
/// Definition of [`Duration`].
pub static DURATION_DEF: MsgDef = MsgDef {
    name: "builtin_interfaces/msg/Duration",
    text: "int32 sec\nuint32 nanosec\n",
    deps: &[],
};
ros_message!(Duration, DURATION_DEF);
