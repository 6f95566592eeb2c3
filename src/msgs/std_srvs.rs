//! `std_srvs/srv/Trigger`: the service type of a robot driver's one-shot actions (spot_ros2's
//! `claim`, `power_on`, `stand`, `sit`, `release`).

use serde::{Deserialize, Serialize};

use super::{MsgDef, ros_message};

/// `std_srvs/srv/Trigger` request. The definition is empty; ROS 2's IDL gives every empty
/// structure one `uint8 structure_needs_at_least_one_member` (always 0), which is what goes on
/// the wire.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TriggerRequest {
    /// The IDL placeholder member (0).
    pub structure_needs_at_least_one_member: u8,
}
/// Definition of [`TriggerRequest`] (as ROS 2 generates it for the empty request).
pub static TRIGGER_REQUEST_DEF: MsgDef = MsgDef {
    name: "std_srvs/srv/Trigger_Request",
    text: "uint8 structure_needs_at_least_one_member\n",
    deps: &[],
};
ros_message!(TriggerRequest, TRIGGER_REQUEST_DEF);

/// `std_srvs/srv/Trigger` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TriggerResponse {
    /// Whether the action was carried out.
    pub success: bool,
    /// The driver's explanation (an error text when `success` is false).
    pub message: String,
}
/// Definition of [`TriggerResponse`].
pub static TRIGGER_RESPONSE_DEF: MsgDef = MsgDef {
    name: "std_srvs/srv/Trigger_Response",
    text: "bool success\nstring message\n",
    deps: &[],
};
ros_message!(TriggerResponse, TRIGGER_RESPONSE_DEF);

/// The service's package and name, for ros2-client (`std_srvs`, `Trigger`).
pub const TRIGGER_TYPE: (&str, &str) = ("std_srvs", "Trigger");

#[cfg(test)]
mod tests {
    use super::*;

    /// The bytes rmw_fastrtps writes for an empty request (CDR_LE header, then one 0 byte) and
    /// for `{success: true, message: "ok"}` (bool, padding to 4, u32 length 3, "ok\0").
    #[test]
    fn trigger_has_the_ros2_wire_layout() {
        let req = crate::msgs::encode_cdr(&TriggerRequest::default()).expect("encode");
        assert_eq!(req, vec![0, 1, 0, 0, 0]);
        let resp = crate::msgs::encode_cdr(&TriggerResponse {
            success: true,
            message: "ok".into(),
        })
        .expect("encode");
        assert_eq!(
            resp,
            vec![0, 1, 0, 0, 1, 0, 0, 0, 3, 0, 0, 0, b'o', b'k', 0]
        );
    }
}
