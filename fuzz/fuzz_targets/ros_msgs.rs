//! CDR payloads of the ROS messages brule receives (Odometry, Image, CameraInfo, Twist,
//! TwistStamped), decoded and then put through the same checks the ROS inputs apply. The
//! first byte picks the type; the rest is the payload (CDR header included).
#![no_main]
use brule::msgs::decode_cdr;
use brule::msgs::geometry_msgs::{Twist, TwistStamped};
use brule::msgs::nav_msgs::Odometry;
use brule::msgs::sensor_msgs::{CameraInfo, Image};
use libfuzzer_sys::fuzz_target;

/// The largest image the fuzz target converts (the runtime's bound is configured; this keeps
/// the fuzzer fast).
const MAX_IMAGE_BYTES: usize = 1 << 20;

fuzz_target!(|data: &[u8]| {
    let Some((&which, payload)) = data.split_first() else {
        return;
    };
    match which % 5 {
        0 => {
            if let Ok(msg) = decode_cdr::<Odometry>(payload) {
                let _ = brule::ros::inputs::reading_from_odometry(&msg, "odom", "base_link");
            }
        }
        1 => {
            if let Ok(msg) = decode_cdr::<Image>(payload) {
                let _ = brule::ros::image::frame_from_image(&msg, 0, MAX_IMAGE_BYTES);
            }
        }
        2 => {
            if let Ok(msg) = decode_cdr::<CameraInfo>(payload) {
                let _ = brule::ros::image::check_camera_info(&msg);
            }
        }
        3 => {
            let _ = decode_cdr::<Twist>(payload);
        }
        _ => {
            let _ = decode_cdr::<TwistStamped>(payload);
        }
    }
});
