//! `sensor_msgs`: camera images and intrinsics.

use serde::{Deserialize, Serialize};

use super::std_msgs::{HEADER_DEF, Header};
use super::{MsgDef, ros_message};

/// `sensor_msgs/msg/Image`: an uncompressed image, rows of `step` bytes, `encoding` such as
/// `mono8`, `rgb8`, `bgr8`. `header.stamp` is the exposure time, `frame_id` the optical frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Image {
    pub header: Header,
    /// Rows, pixels.
    pub height: u32,
    /// Columns, pixels.
    pub width: u32,
    pub encoding: String,
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// `step * height` bytes.
    #[serde(with = "super::bytes")]
    pub data: Vec<u8>,
}
/// Definition of [`Image`].
pub static IMAGE_DEF: MsgDef = MsgDef {
    name: "sensor_msgs/msg/Image",
    text: "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
    deps: &[&HEADER_DEF],
};
ros_message!(Image, IMAGE_DEF);

/// `sensor_msgs/msg/RegionOfInterest`: a sub-window of an image, pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RegionOfInterest {
    pub x_offset: u32,
    pub y_offset: u32,
    pub height: u32,
    pub width: u32,
    pub do_rectify: bool,
}
/// Definition of [`RegionOfInterest`].
pub static REGION_OF_INTEREST_DEF: MsgDef = MsgDef {
    name: "sensor_msgs/msg/RegionOfInterest",
    text: "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
    deps: &[],
};
ros_message!(RegionOfInterest, REGION_OF_INTEREST_DEF);

/// `sensor_msgs/msg/CameraInfo`: intrinsics (`k`, row-major 3x3), distortion `d` under
/// `distortion_model`, rectification `r` and projection `p` (row-major 3x4). `k[0] == 0` means
/// uncalibrated.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CameraInfo {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub distortion_model: String,
    pub d: Vec<f64>,
    pub k: [f64; 9],
    pub r: [f64; 9],
    pub p: [f64; 12],
    pub binning_x: u32,
    pub binning_y: u32,
    pub roi: RegionOfInterest,
}
/// Definition of [`CameraInfo`].
pub static CAMERA_INFO_DEF: MsgDef = MsgDef {
    name: "sensor_msgs/msg/CameraInfo",
    text: "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9]  k\nfloat64[9]  r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n",
    deps: &[&HEADER_DEF, &REGION_OF_INTEREST_DEF],
};
ros_message!(CameraInfo, CAMERA_INFO_DEF);
