//! Perception: from camera pixels to landmark range/bearing observations.
//!
//! In: mono8 images ([`ImageView`]) with the camera that took them ([`RigCamera`]: calibration
//! and mounting). Out: [`Detection`]s (AprilTag id, corners, homography), tag poses in the
//! camera frame ([`TagPose`], both IPPE solutions), and [`crate::types::RangeBearing`]
//! observations in the robot's flattened body frame with a measurement covariance. Also the
//! synthetic renderer ([`render()`]) that draws real tag patterns for the simulated camera.
//!
//! Pipeline: `ImageView -> Detector -> Detection -> estimate_tag_pose -> TagPose ->
//! range_bearing -> RangeBearing`; [`TagObserver`] runs all of it for one frame.
//!
//! `ffi` is the only module of the crate with `unsafe` code (the libapriltag binding).

pub mod calib;
pub mod camera;
pub mod detector;
pub mod family;
mod ffi;
pub mod frame_detector;
pub mod image;
pub mod noise;
pub mod observe;
pub mod pose;
pub mod render;
pub mod rig;
pub mod tags;

pub use calib::{
    CalibError, load_calibration, load_rig, load_rig_or_calibration, parse_calibration,
    write_ros_calibration,
};
pub use camera::{CameraError, CameraModel, Distortion, ModelError, Pinhole};
pub use detector::{Detection, Detector, DetectorConfig, DetectorError};
pub use family::{FamilyKind, FamilyLayout};
pub use ffi::{FfiError, library_tag_image};
pub use frame_detector::{AprilTagDetector, DetectError, DetectorCounts, FrameDetector};
pub use image::{GrayImage, ImageError, ImageView};
pub use observe::{FrameObservations, ObserveError, SkipReason, TagObservation, TagObserver};
pub use pose::{
    MeasurementNoise, PoseError, PoseSolution, TagPose, estimate_tag_pose, range_bearing,
};
pub use render::{RenderError, RenderOptions, WorldTag, project_tag_corners, render};
pub use rig::{CameraRig, RigCamera};
pub use tags::{TagSizeRule, TagSizes};

#[cfg(test)]
mod tests;
