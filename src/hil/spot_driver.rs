//! The public Spot ROS 2 driver (spot_ros2) as the hardware-in-the-loop simulator plays it
//! (`brule simulate --profile spot-ros2`), so that `brule run` is tried against the interface
//! a real Spot offers, not against one shaped after brule:
//! - frames `<prefix>odom -> <prefix>body` (the launch's `ros.odom_frame`, `ros.base_frame`,
//!   prefix included) and each camera's optical frame `<prefix><cam>_fisheye` on
//!   `/tf_static`, relative to the body, with Spot's rolled mounts ([`SPOT_BODY_CAMERAS`]);
//! - the robot's rectified pinhole intrinsics ([`SPOT_RECTIFIED`], plumb_bob, D = 0), which
//!   differ from every calibration file shipped in `calib/`;
//! - `bgr8` images (the driver's default, `rgb_cameras: true`);
//! - reliable + transient-local writers;
//! - `std_srvs/Trigger` services `claim`, `power_on`, `stand`, `sit`, `release`: `cmd_vel` is
//!   ignored (and counted) until `claim`, `power_on` and `stand` succeeded in that order;
//! - each `Twist` held [`SPOT_COMMAND_HOLD_S`] and then the robot stops.
//!
//! The numbers are plausible for a Spot, not measured on one; what matters is that they are
//! not the ones `brule run` would assume.

use std::sync::Arc;

use nalgebra::Isometry3;
use parking_lot::Mutex;

use crate::msgs::std_srvs::TriggerResponse;
use crate::perception::camera::{CameraModel, Distortion, Pinhole};
use crate::perception::rig::mount_from_xyz_rpy;

/// How long spot_ros2 holds each `cmd_vel` (`cmd_duration`), s.
pub const SPOT_COMMAND_HOLD_S: f64 = 0.125;

/// The suffix spot_ros2 gives a camera's frame: `<prefix><cam>_fisheye`.
pub const CAMERA_FRAME_SUFFIX: &str = "_fisheye";

/// A driver whose interface the simulator reproduces.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DriverProfile {
    /// bdaiinstitute/spot_ros2 (Humble, Fast DDS), launched with `spot_name:=spot`.
    SpotRos2,
}

impl DriverProfile {
    /// The name on the command line (`--profile spot-ros2`).
    pub fn name(self) -> &'static str {
        match self {
            Self::SpotRos2 => "spot-ros2",
        }
    }
}

/// One body camera of the simulated Spot: its name, the `camera_link` pose on the body
/// (x, y, z in m; roll, pitch, yaw in rad, as URDF's `origin`; roll turns the image about
/// the optical axis).
pub struct SpotCamera {
    /// spot_ros2's camera name.
    pub name: &'static str,
    /// Position on the body, m.
    pub xyz_m: [f64; 3],
    /// Roll (about the optical axis), pitch (down is positive), yaw, rad.
    pub rpy_rad: [f64; 3],
}

/// The five body cameras: the front pair cross-eyed and rolled by about 78 and 102 degrees
/// (the Spot SDK rotates their images by that much to show them upright), the right camera
/// upside down (180 degrees), all looking slightly down.
pub const SPOT_BODY_CAMERAS: [SpotCamera; 5] = [
    SpotCamera {
        name: "frontleft",
        xyz_m: [0.42, 0.04, 0.55],
        rpy_rad: [1.3614, 0.15, -0.45],
    },
    SpotCamera {
        name: "frontright",
        xyz_m: [0.42, -0.04, 0.55],
        rpy_rad: [1.7802, 0.15, 0.45],
    },
    SpotCamera {
        name: "left",
        xyz_m: [-0.12, 0.11, 0.5],
        rpy_rad: [0.0, 0.1, std::f64::consts::FRAC_PI_2],
    },
    SpotCamera {
        name: "right",
        xyz_m: [-0.12, -0.11, 0.5],
        rpy_rad: [std::f64::consts::PI, 0.1, -std::f64::consts::FRAC_PI_2],
    },
    SpotCamera {
        name: "back",
        xyz_m: [-0.42, 0.0, 0.5],
        rpy_rad: [0.0, 0.1, std::f64::consts::PI],
    },
];

/// The rectified intrinsics the simulated driver publishes: 640x480, fx, fy, cx, cy (px),
/// distinct from `calib/spot/*.yaml` (fx about 331, equidistant).
pub const SPOT_RECTIFIED: (u32, u32, f64, f64, f64, f64) = (640, 480, 257.3, 257.9, 318.2, 241.6);

/// Why the spot-ros2 profile has no camera of a name.
#[derive(Debug, thiserror::Error)]
pub enum SpotCameraError {
    /// The name is none of spot_ros2's body cameras.
    #[error("camera `{name}` is not a Spot body camera (the spot-ros2 profile has {known})")]
    NotASpotCamera {
        /// The name asked for.
        name: String,
        /// The body cameras, comma-separated.
        known: String,
    },
    /// The rectified model is not a valid camera model under this name.
    #[error("camera `{name}`: the driver's rectified model: {source}")]
    Model {
        /// The camera's name.
        name: String,
        /// Why.
        source: crate::perception::camera::ModelError,
    },
}

/// The camera of this name, or an error listing the known ones.
pub fn spot_camera(name: &str) -> Result<&'static SpotCamera, SpotCameraError> {
    SPOT_BODY_CAMERAS
        .iter()
        .find(|c| c.name == name)
        .ok_or_else(|| SpotCameraError::NotASpotCamera {
            name: name.to_string(),
            known: SPOT_BODY_CAMERAS
                .iter()
                .map(|c| c.name)
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// The rectified model the driver publishes for a camera.
pub fn spot_model(name: &str) -> Result<CameraModel, SpotCameraError> {
    let (w, h, fx, fy, cx, cy) = SPOT_RECTIFIED;
    CameraModel::try_new(name, w, h, Pinhole { fx, fy, cx, cy }, Distortion::None).map_err(
        |source| SpotCameraError::Model {
            name: name.to_string(),
            source,
        },
    )
}

/// `body_from_camera_link` of a camera ([`crate::perception::RigCamera::new`] adds the
/// optical rotation).
pub fn spot_mount(camera: &SpotCamera) -> Isometry3<f64> {
    mount_from_xyz_rpy(camera.xyz_m, camera.rpy_rad)
}

/// The driver's motion state, behind its services.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MotionState {
    /// `claim` succeeded (and no `release` since).
    pub claimed: bool,
    /// `power_on` succeeded while claimed.
    pub powered: bool,
    /// `stand` succeeded while powered (and no `sit` since).
    pub standing: bool,
}

impl MotionState {
    /// Whether `cmd_vel` is obeyed.
    pub fn obeys_commands(&self) -> bool {
        self.claimed && self.powered && self.standing
    }

    /// Carries out service `name` as the driver would; the answer says why not.
    pub fn call(&mut self, name: &str) -> TriggerResponse {
        let (success, message) = match name {
            "claim" => {
                self.claimed = true;
                (true, "claimed the lease")
            }
            "power_on" if self.claimed => {
                self.powered = true;
                (true, "motors powered on")
            }
            "power_on" => (false, "claim the robot first"),
            "stand" if self.powered => {
                self.standing = true;
                (true, "standing")
            }
            "stand" => (false, "power the robot on first"),
            "sit" => {
                self.standing = false;
                (true, "sitting")
            }
            "release" => {
                *self = MotionState::default();
                (true, "lease released, motors off")
            }
            _ => (false, "unknown service"),
        };
        TriggerResponse {
            success,
            message: message.to_string(),
        }
    }
}

/// The services the simulated driver answered, in order, and its state (shared with the
/// `cmd_vel` subscriber).
#[derive(Debug, Default)]
pub struct DriverState {
    /// The motion state.
    pub motion: MotionState,
    /// Each call: the service name and whether it succeeded.
    pub calls: Vec<(String, bool)>,
}

/// A handle on the shared driver state.
pub type SharedDriverState = Arc<Mutex<DriverState>>;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::rig::RigCamera;

    #[test]
    fn commands_are_obeyed_only_after_claim_power_on_and_stand_in_order() {
        let mut m = MotionState::default();
        assert!(!m.call("stand").success);
        assert!(!m.call("power_on").success);
        assert!(m.call("claim").success);
        assert!(!m.obeys_commands());
        assert!(m.call("power_on").success);
        assert!(m.call("stand").success);
        assert!(m.obeys_commands());
        assert!(m.call("sit").success);
        assert!(!m.obeys_commands());
        assert!(m.call("release").success);
        assert_eq!(m, MotionState::default());
    }

    #[test]
    fn the_front_cameras_are_rolled_and_look_across() {
        let model = spot_model("frontleft").unwrap();
        let fl = RigCamera::new(
            "frontleft",
            model.clone(),
            spot_mount(spot_camera("frontleft").unwrap()),
        );
        let (_, _, yaw, _) = fl.planar_footprint().unwrap();
        assert!((yaw + 0.45).abs() < 1e-6, "frontleft looks right: {yaw}");
        // Rolled: the image's x axis (optical x) is mostly vertical in the body frame.
        let x_axis = fl.base_from_optical.rotation * nalgebra::Vector3::x();
        assert!(x_axis.z.abs() > 0.9, "{x_axis}");
        let right = RigCamera::new("right", model, spot_mount(spot_camera("right").unwrap()));
        let x_axis = right.base_from_optical.rotation * nalgebra::Vector3::x();
        // Upside down: image right is body +x (forward) for a camera looking right.
        assert!(x_axis.x > 0.99, "{x_axis}");
        assert!(spot_camera("hand").is_err());
        // The command-line name is the one clap parses.
        let parsed =
            <DriverProfile as clap::ValueEnum>::from_str(DriverProfile::SpotRos2.name(), false);
        assert_eq!(parsed, Ok(DriverProfile::SpotRos2));
        let (w, h, fx, ..) = SPOT_RECTIFIED;
        assert!((w, h) == (640, 480) && (fx - 331.2).abs() > 10.0);
    }
}
