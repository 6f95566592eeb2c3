//! The robot's cameras: each one's calibration and its mounting on the robot, plus the tag
//! sizes and the measurement noise model shared by all of them.
//!
//! Frames (REP-103): `base_link` x forward, y left, z up, at ground level for a planar robot;
//! each camera's `camera_link` (x forward, y left, z up) is given relative to `base_link`, and
//! its optical frame (z forward, x right, y down) is derived from `camera_link` by the fixed
//! rotation of REP-103.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::camera::CameraModel;
use super::noise::MeasurementNoise;
use super::tags::TagSizes;

/// Rotation from a camera's optical frame to its `camera_link` frame (REP-103): optical x
/// (right) is link -y, optical y (down) is link -z, optical z (forward) is link x.
pub fn link_from_optical() -> UnitQuaternion<f64> {
    let m = Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

/// `base_link_from_camera_link` from a translation (m) and roll/pitch/yaw (rad, applied as
/// yaw * pitch * roll about fixed z, y, x), as URDF's `origin xyz rpy`.
pub fn mount_from_xyz_rpy(xyz_m: [f64; 3], rpy_rad: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz_m[0], xyz_m[1], xyz_m[2]),
        UnitQuaternion::from_euler_angles(rpy_rad[0], rpy_rad[1], rpy_rad[2]),
    )
}

/// One camera on the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct RigCamera {
    /// Camera name (unique in the rig), e.g. `frontleft`.
    pub name: String,
    /// The optical frame id its images carry (`<name>_optical` by default).
    pub frame_id: String,
    /// Intrinsics and distortion.
    pub model: CameraModel,
    /// `base_link_from_optical`: maps points in the optical frame to `base_link`.
    pub base_from_optical: Isometry3<f64>,
}

impl RigCamera {
    /// A camera mounted with `base_link_from_camera_link` = `mount`.
    pub fn new(name: impl Into<String>, model: CameraModel, mount: Isometry3<f64>) -> Self {
        let name = name.into();
        RigCamera {
            frame_id: format!("{name}_optical"),
            name,
            model,
            base_from_optical: mount
                * Isometry3::from_parts(Translation3::identity(), link_from_optical()),
        }
    }

    /// A camera at the `base_link` origin looking along +x (the default when a calibration comes
    /// without extrinsics).
    pub fn forward_at_origin(name: impl Into<String>, model: CameraModel) -> Self {
        RigCamera::new(name, model, Isometry3::identity())
    }

    /// The camera seen from above: the optical centre's (x, y) in `base_link` (m), the yaw of
    /// the optical axis projected on the ground (rad, from base x), and the horizontal field
    /// of view (rad) that the image's border pixels span about that yaw, whatever the
    /// camera's roll (a camera rolled by 90 degrees spans its image height horizontally).
    /// `None` when the axis is within about 6 degrees of vertical (no ground-plane yaw).
    pub fn planar_footprint(&self) -> Option<(f64, f64, f64, f64)> {
        let rot = self.base_from_optical.rotation;
        let axis = rot * Vector3::z();
        if axis.xy().norm() < 0.1 {
            return None;
        }
        let yaw = axis.y.atan2(axis.x);
        let (w, h) = (f64::from(self.model.width), f64::from(self.model.height));
        let mut half = 0.0_f64;
        let steps = 32;
        for i in 0..=steps {
            let t = f64::from(i) / f64::from(steps);
            for (u, v) in [(t * w, 0.0), (t * w, h), (0.0, t * h), (w, t * h)] {
                let Some(ray) = self.model.unproject(nalgebra::Point2::new(u, v)) else {
                    continue;
                };
                let d = rot * ray;
                if d.xy().norm() < 1e-9 {
                    continue;
                }
                let off = crate::geometry::wrap_angle(d.y.atan2(d.x) - yaw).abs();
                half = half.max(off);
            }
        }
        let p = self.position_in_base();
        Some((p.x, p.y, yaw, 2.0 * half))
    }

    /// The optical centre in `base_link`, metres.
    pub fn position_in_base(&self) -> Vector3<f64> {
        self.base_from_optical.translation.vector
    }
}

/// All cameras of a robot, with the tag sizes and the noise model used to turn their
/// detections into range/bearing observations.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraRig {
    /// The cameras; `RangeBearing::camera` indexes this list.
    pub cameras: Vec<RigCamera>,
    /// Tag size by id.
    pub tag_sizes: TagSizes,
    /// Measurement covariance model.
    pub noise: MeasurementNoise,
}

impl CameraRig {
    /// Index of the camera called `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.cameras.iter().position(|c| c.name == name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn optical_axes_follow_rep103() {
        let r = link_from_optical();
        // optical z (forward) -> link x; optical x (right) -> link -y; optical y (down) -> -z.
        assert!((r * Vector3::z() - Vector3::x()).norm() < 1e-12);
        assert!((r * Vector3::x() + Vector3::y()).norm() < 1e-12);
        assert!((r * Vector3::y() + Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn the_footprint_of_a_rolled_camera_spans_its_image_height() {
        // 640x480, f = 320: 90 deg across the width, about 73.7 deg across the height.
        let model = CameraModel::pinhole("c", 640, 480, 320.0, 320.0, 320.0, 240.0).unwrap();
        let level = RigCamera::new(
            "c",
            model.clone(),
            mount_from_xyz_rpy([0.4, 0.1, 0.5], [0.0, 0.0, 0.3]),
        );
        let (x, y, yaw, fov) = level.planar_footprint().expect("level");
        assert!((x - 0.4).abs() < 1e-12 && (y - 0.1).abs() < 1e-12);
        assert!((yaw - 0.3).abs() < 1e-9, "{yaw}");
        assert!((fov - std::f64::consts::FRAC_PI_2).abs() < 1e-9, "{fov}");
        // Rolled 90 deg about its optical axis (camera_link x): the height spans the ground.
        let rolled = RigCamera::new(
            "c",
            model.clone(),
            mount_from_xyz_rpy([0.4, 0.1, 0.5], [std::f64::consts::FRAC_PI_2, 0.0, 0.3]),
        );
        let (_, _, yaw, fov) = rolled.planar_footprint().expect("rolled");
        assert!((yaw - 0.3).abs() < 1e-9, "{yaw}");
        assert!(
            (fov - 2.0 * (240.0_f64 / 320.0).atan()).abs() < 1e-9,
            "{fov}"
        );
        let down = RigCamera::new(
            "c",
            model,
            mount_from_xyz_rpy([0.0, 0.0, 0.5], [0.0, std::f64::consts::FRAC_PI_2, 0.0]),
        );
        assert!(down.planar_footprint().is_none());
    }

    #[test]
    fn a_left_facing_mount_looks_along_base_y() {
        let model = CameraModel::pinhole("c", 64, 48, 50.0, 50.0, 32.0, 24.0).unwrap();
        let cam = RigCamera::new(
            "left",
            model,
            mount_from_xyz_rpy([0.1, 0.2, 0.5], [0.0, 0.0, std::f64::consts::FRAC_PI_2]),
        );
        let forward = cam.base_from_optical.rotation * Vector3::z();
        assert!((forward - Vector3::y()).norm() < 1e-12);
        let p = cam.base_from_optical * nalgebra::Point3::new(0.0, 0.0, 2.0);
        assert!((p.coords - Vector3::new(0.1, 2.2, 0.5)).norm() < 1e-12);
    }
}
