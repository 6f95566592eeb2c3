//! ROS 2 message types as plain serde structs whose field order and types match the ROS 2 IDL,
//! so that CDR (`cdr_encoding`) produces exactly the bytes a ROS 2 node would.
//!
//! What flows in: crate values (stamps, poses, observations) through [`convert`]. What flows out:
//! structs that `ros2-client` publishes and subscribes (each implements `ros2_client::Message`),
//! and CDR payloads plus `ros2msg` schema texts that the run log stores in MCAP, so a log opens in
//! `ros2 bag`, Foxglove, rerun or the Python `rosbags` reader without this project.
//!
//! Every message type implements [`RosMessage`]: its fully qualified type name
//! (`geometry_msgs/msg/PoseStamped`) and its `.msg` definition ([`MsgDef`]), from which
//! [`MsgDef::full_schema`] assembles the `ros2msg` schema text MCAP expects: the type's own
//! definition followed by one section per transitive dependency, each introduced by a line of 80
//! `=` and `MSG: pkg/Type`.
//!
//! Our own types (package `brule_msgs`, module [`brule_msgs`]) use the same scheme (CDR + ros2msg),
//! so every topic in a run log decodes with the schemas embedded in the file.
//!
//! Layout notes: fixed arrays (`float64[36]`) are Rust arrays serialized as tuples (no length
//! prefix; arrays longer than 32 go through `serde_big_array`); sequences are `Vec` (u32 length
//! prefix); `uint8[]` goes through [`bytes`] so images serialize as one block.

pub mod brule_msgs;
pub mod builtin_interfaces;
pub mod convert;
pub mod diagnostic_msgs;
pub mod geometry_msgs;
pub mod nav_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod std_srvs;
pub mod tf2_msgs;

use byteorder::{BigEndian, LittleEndian};
use serde::Serialize;
use serde::de::DeserializeOwned;

/// The CDR encapsulation header for little-endian plain CDR (`CDR_LE`), which ROS 2 writes in
/// front of every serialized message.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// The CDR encapsulation header for big-endian plain CDR (`CDR_BE`), accepted when decoding.
pub const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// The separator line between sections of a `ros2msg` schema (80 `=`).
pub const SCHEMA_SEPARATOR: &str =
    "================================================================================";

/// Errors converting or (de)serializing messages.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MsgError {
    /// The payload is shorter than the 4-byte encapsulation header.
    #[error("{type_name}: payload of {len} bytes is too short for a CDR encapsulation header")]
    TooShort { type_name: &'static str, len: usize },
    /// The encapsulation header is not plain CDR (little or big endian).
    #[error("{type_name}: unsupported CDR encapsulation {header:02x?} (expected CDR_LE or CDR_BE)")]
    Encapsulation {
        type_name: &'static str,
        header: [u8; 4],
    },
    /// The CDR body could not be decoded (truncated, wrong type, bad string).
    #[error("{type_name}: CDR decoding failed: {message}")]
    Decode {
        type_name: &'static str,
        message: String,
    },
    /// Serialization failed (should not happen for these types; reported, not panicked).
    #[error("{type_name}: CDR encoding failed: {message}")]
    Encode {
        type_name: &'static str,
        message: String,
    },
    /// A numeric field is NaN or infinite.
    #[error("field `{field}` is not finite ({value})")]
    NonFinite { field: &'static str, value: f64 },
    /// A value is outside what the target type can represent or accept.
    #[error("field `{field}`: {message}")]
    Invalid {
        field: &'static str,
        message: String,
    },
}

/// A `.msg` definition: its fully qualified name, its text, and the definitions of the complex
/// types its fields use (direct dependencies only; [`MsgDef::full_schema`] walks them).
#[derive(Debug)]
pub struct MsgDef {
    /// `package/msg/Type`, e.g. `geometry_msgs/msg/PoseStamped`.
    pub name: &'static str,
    /// The `.msg` text (fields and constants), as in the ROS package.
    pub text: &'static str,
    /// Definitions of the complex field types.
    pub deps: &'static [&'static MsgDef],
}

impl MsgDef {
    /// The ROS package, e.g. `geometry_msgs`.
    pub fn package(&self) -> &'static str {
        self.name.split('/').next().unwrap_or(self.name)
    }

    /// The bare type name, e.g. `PoseStamped`.
    pub fn type_name(&self) -> &'static str {
        self.name.rsplit('/').next().unwrap_or(self.name)
    }

    /// `package/Type` (no `msg`), the form used in `MSG:` lines of a schema.
    pub fn short_name(&self) -> String {
        format!("{}/{}", self.package(), self.type_name())
    }

    /// The full `ros2msg` schema: this definition, then every transitive dependency once
    /// (depth-first, first use order), each after a separator line and `MSG: pkg/Type`.
    pub fn full_schema(&self) -> String {
        let mut seen: Vec<&'static str> = vec![self.name];
        let mut out = String::from(self.text.trim_end());
        out.push('\n');
        fn walk(def: &MsgDef, seen: &mut Vec<&'static str>, out: &mut String) {
            for dep in def.deps {
                if seen.contains(&dep.name) {
                    continue;
                }
                seen.push(dep.name);
                out.push_str(SCHEMA_SEPARATOR);
                out.push('\n');
                out.push_str("MSG: ");
                out.push_str(&dep.short_name());
                out.push('\n');
                out.push_str(dep.text.trim_end());
                out.push('\n');
                walk(dep, seen, out);
            }
        }
        walk(self, &mut seen, &mut out);
        out
    }
}

/// A message type with a ROS 2 name and definition, serializable to the ROS 2 CDR layout.
pub trait RosMessage: Serialize + DeserializeOwned {
    /// The definition (name, text, dependencies).
    const DEF: &'static MsgDef;

    /// `package/msg/Type`.
    fn type_name() -> &'static str {
        Self::DEF.name
    }

    /// The full `ros2msg` schema text for MCAP.
    fn schema() -> String {
        Self::DEF.full_schema()
    }
}

/// Serializes `msg` as a ROS 2 payload: the `CDR_LE` header followed by the CDR body.
pub fn encode_cdr<T: RosMessage>(msg: &T) -> Result<Vec<u8>, MsgError> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(msg).map_err(|e| MsgError::Encode {
        type_name: T::DEF.name,
        message: e.to_string(),
    })?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&CDR_LE_HEADER);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decodes a ROS 2 payload (encapsulation header + CDR body, little or big endian).
pub fn decode_cdr<T: RosMessage>(payload: &[u8]) -> Result<T, MsgError> {
    let type_name = T::DEF.name;
    let (header, body) = match (payload.get(..4), payload.get(4..)) {
        (Some(h), Some(b)) => (h, b),
        _ => {
            return Err(MsgError::TooShort {
                type_name,
                len: payload.len(),
            });
        }
    };
    let header: [u8; 4] = [header[0], header[1], header[2], header[3]];
    let decoded = match header[..2] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        [0x00, 0x00] => cdr_encoding::from_bytes::<T, BigEndian>(body),
        _ => return Err(MsgError::Encapsulation { type_name, header }),
    };
    decoded
        .map(|(msg, _consumed)| msg)
        .map_err(|e| MsgError::Decode {
            type_name,
            message: e.to_string(),
        })
}

/// Implements [`RosMessage`] and `ros2_client::Message` for a struct with its definition.
macro_rules! ros_message {
    ($ty:ty, $def:expr) => {
        impl $crate::msgs::RosMessage for $ty {
            const DEF: &'static $crate::msgs::MsgDef = &$def;
        }
        impl ros2_client::Message for $ty {}
    };
}
pub(crate) use ros_message;

/// Serde adapter for `uint8[]` fields: serializes a `Vec<u8>` as one CDR byte sequence
/// (u32 length + raw bytes) instead of element by element; the wire layout is identical.
pub mod bytes {
    use serde::{Deserializer, Serializer};

    /// Serializes the bytes as a length-prefixed block.
    pub fn serialize<S: Serializer>(v: &[u8], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(v)
    }

    struct BytesVisitor;

    impl<'de> serde::de::Visitor<'de> for BytesVisitor {
        type Value = Vec<u8>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a byte sequence")
        }
        fn visit_bytes<E: serde::de::Error>(self, v: &[u8]) -> Result<Vec<u8>, E> {
            Ok(v.to_vec())
        }
        fn visit_byte_buf<E: serde::de::Error>(self, v: Vec<u8>) -> Result<Vec<u8>, E> {
            Ok(v)
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<u8>, A::Error> {
            let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 20));
            while let Some(b) = seq.next_element::<u8>()? {
                out.push(b);
            }
            Ok(out)
        }
    }

    /// Deserializes a length-prefixed block (or any sequence of u8).
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        d.deserialize_byte_buf(BytesVisitor)
    }
}

/// Every message definition of this module, for tools that list or check schemas.
pub fn all_definitions() -> Vec<&'static MsgDef> {
    vec![
        &builtin_interfaces::TIME_DEF,
        &builtin_interfaces::DURATION_DEF,
        &std_msgs::HEADER_DEF,
        &std_msgs::STRING_DEF,
        &geometry_msgs::POINT_DEF,
        &geometry_msgs::QUATERNION_DEF,
        &geometry_msgs::VECTOR3_DEF,
        &geometry_msgs::POSE_DEF,
        &geometry_msgs::POSE_STAMPED_DEF,
        &geometry_msgs::POSE_WITH_COVARIANCE_DEF,
        &geometry_msgs::POSE_WITH_COVARIANCE_STAMPED_DEF,
        &geometry_msgs::TWIST_DEF,
        &geometry_msgs::TWIST_STAMPED_DEF,
        &geometry_msgs::TWIST_WITH_COVARIANCE_DEF,
        &geometry_msgs::TRANSFORM_DEF,
        &geometry_msgs::TRANSFORM_STAMPED_DEF,
        &nav_msgs::ODOMETRY_DEF,
        &nav_msgs::PATH_DEF,
        &sensor_msgs::IMAGE_DEF,
        &sensor_msgs::CAMERA_INFO_DEF,
        &sensor_msgs::REGION_OF_INTEREST_DEF,
        &tf2_msgs::TF_MESSAGE_DEF,
        &diagnostic_msgs::KEY_VALUE_DEF,
        &diagnostic_msgs::DIAGNOSTIC_STATUS_DEF,
        &diagnostic_msgs::DIAGNOSTIC_ARRAY_DEF,
        &brule_msgs::TAG_DETECTION_DEF,
        &brule_msgs::EXECUTOR_STATE_DEF,
        &brule_msgs::WATCHDOG_EVENT_DEF,
        &brule_msgs::PLAN_INFO_DEF,
        &brule_msgs::LANDMARK_ARRAY_DEF,
    ]
}

#[cfg(test)]
mod tests;
