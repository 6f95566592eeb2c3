//! From a detection to a tag pose (OpenCV `solvePnP` with `SOLVEPNP_IPPE_SQUARE`, both
//! solutions kept with their reprojection errors) and from the pose to a range/bearing
//! observation in the robot's flattened body frame, with a measurement covariance.
//!
//! Tag frame: origin at the tag centre, x to the right and y down as seen from the front
//! (the pattern's column and row directions), z into the tag (away from a viewer in front).
//!
//! The measurement covariance is [`MeasurementNoise`]'s model (`noise.rs`).

use nalgebra::{
    Isometry3, Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3,
};
use opencv::core::{Mat, Point2d, Point3d, Vector};
use opencv::prelude::*;

use super::camera::{CameraError, CameraModel};
use super::detector::Detection;
pub use super::noise::MeasurementNoise;
use super::rig::RigCamera;
use crate::types::{RangeBearing, Stamp};

/// The largest angle from the optical axis (degrees) at which a corner is used for pose
/// estimation: beyond it the normalized coordinates x/z that PnP needs blow up (fisheye).
pub const MAX_CORNER_ANGLE_DEG: f64 = 80.0;

/// Why no pose could be estimated.
#[derive(Debug, thiserror::Error)]
pub enum PoseError {
    /// The tag size is not a positive finite number.
    #[error("tag size {0} m is not a positive finite number")]
    BadTagSize(f64),
    /// A corner is too far from the optical axis for PnP.
    #[error(
        "a corner is {angle_deg:.1} deg from the optical axis (at most {MAX_CORNER_ANGLE_DEG} allowed)"
    )]
    CornerTooOblique { angle_deg: f64 },
    /// OpenCV found no solution in front of the camera.
    #[error("solvePnP found no solution with the tag in front of the camera")]
    NoSolution,
    /// Camera model / OpenCV failure.
    #[error(transparent)]
    Camera(#[from] CameraError),
}

impl From<opencv::Error> for PoseError {
    fn from(e: opencv::Error) -> Self {
        PoseError::Camera(CameraError::OpenCv(e))
    }
}

/// One PnP solution.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseSolution {
    /// `optical_from_tag`: maps points in the tag frame to the camera optical frame (metres).
    pub optical_from_tag: Isometry3<f64>,
    /// RMS distance between the detected corners and the corners reprojected through this
    /// pose and the full camera model (with distortion), in pixels.
    pub reprojection_rms_px: f64,
}

/// Both IPPE solutions of a square tag, best (lowest reprojection error) first. A planar tag
/// seen from far away has two poses that explain the corners almost equally well (the
/// well-known pose flip); their translations nearly agree, so range and bearing are robust even
/// when the orientation is ambiguous.
#[derive(Clone, Debug, PartialEq)]
pub struct TagPose {
    /// The solution with the lower reprojection error.
    pub best: PoseSolution,
    /// The other solution, if OpenCV returned two.
    pub alternative: Option<PoseSolution>,
}

impl TagPose {
    /// best error / alternative error, in [0, 1]: near 1 means the orientation is ambiguous.
    pub fn ambiguity(&self) -> f64 {
        match &self.alternative {
            Some(alt) if alt.reprojection_rms_px > 0.0 => {
                (self.best.reprojection_rms_px / alt.reprojection_rms_px).min(1.0)
            }
            Some(_) => 1.0,
            None => 0.0,
        }
    }
}

/// The tag corners in the tag frame, in the order of [`Detection::corners_px`] (and of
/// OpenCV's `SOLVEPNP_IPPE_SQUARE`).
pub fn tag_object_points(size_m: f64) -> [Point3<f64>; 4] {
    let h = 0.5 * size_m;
    [
        Point3::new(-h, h, 0.0),
        Point3::new(h, h, 0.0),
        Point3::new(h, -h, 0.0),
        Point3::new(-h, -h, 0.0),
    ]
}

/// Estimates the pose of a detected tag of edge `size_m` (black border, metres): the corners
/// are undistorted with OpenCV, then solved with `solvePnPGeneric(SOLVEPNP_IPPE_SQUARE)`.
pub fn estimate_tag_pose(
    model: &CameraModel,
    det: &Detection,
    size_m: f64,
) -> Result<TagPose, PoseError> {
    if !(size_m.is_finite() && size_m > 0.0) {
        return Err(PoseError::BadTagSize(size_m));
    }
    let normalized = model.undistort_to_normalized(&det.corners_px)?;
    let max_tan = MAX_CORNER_ANGLE_DEG.to_radians().tan();
    for n in &normalized {
        let r = n.coords.norm();
        if r > max_tan {
            return Err(PoseError::CornerTooOblique {
                angle_deg: r.atan().to_degrees(),
            });
        }
    }
    let object = tag_object_points(size_m);
    let obj: Vector<Point3d> = object.iter().map(|p| Point3d::new(p.x, p.y, p.z)).collect();
    let img: Vector<Point2d> = normalized.iter().map(|p| Point2d::new(p.x, p.y)).collect();
    let identity = Mat::from_slice_2d(&[[1.0f64, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])?;
    let no_dist = Mat::default();
    let mut rvecs: Vector<Mat> = Vector::new();
    let mut tvecs: Vector<Mat> = Vector::new();
    let none = opencv::core::no_array();
    let mut errors = Mat::default();
    opencv::calib3d::solve_pnp_generic(
        &obj,
        &img,
        &identity,
        &no_dist,
        &mut rvecs,
        &mut tvecs,
        false,
        opencv::calib3d::SolvePnPMethod::SOLVEPNP_IPPE_SQUARE,
        &none,
        &none,
        &mut errors,
    )?;
    let mut solutions = Vec::new();
    for (rvec, tvec) in rvecs.iter().zip(tvecs.iter()) {
        let r = mat3_values(&rvec)?;
        let t = mat3_values(&tvec)?;
        let mut rot = Mat::default();
        opencv::calib3d::rodrigues_def(&rvec, &mut rot)?;
        let mut m = Matrix3::zeros();
        for i in 0..3 {
            for j in 0..3 {
                m[(i, j)] = *rot.at_2d::<f64>(i as i32, j as i32)?;
            }
        }
        if !(r.iter().chain(t.iter()).all(|v| v.is_finite()) && m.iter().all(|v| v.is_finite())) {
            continue;
        }
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&m));
        let pose = Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), rotation);
        if pose.translation.vector.z <= 0.0 {
            continue;
        }
        let err = reprojection_rms_px(model, &pose, &object, &det.corners_px);
        solutions.push(PoseSolution {
            optical_from_tag: pose,
            reprojection_rms_px: err,
        });
    }
    solutions.sort_by(|a, b| a.reprojection_rms_px.total_cmp(&b.reprojection_rms_px));
    let mut it = solutions.into_iter();
    let best = it.next().ok_or(PoseError::NoSolution)?;
    Ok(TagPose {
        best,
        alternative: it.next(),
    })
}

fn mat3_values(m: &Mat) -> Result<[f64; 3], PoseError> {
    let v = m.data_typed::<f64>()?;
    match v {
        [a, b, c] => Ok([*a, *b, *c]),
        _ => Err(PoseError::NoSolution),
    }
}

/// RMS pixel distance between `observed` and the reprojection of `object` through `pose`
/// and the camera model; infinite if a point does not project.
pub fn reprojection_rms_px(
    model: &CameraModel,
    optical_from_tag: &Isometry3<f64>,
    object: &[Point3<f64>; 4],
    observed: &[Point2<f64>; 4],
) -> f64 {
    let mut sum = 0.0;
    for (p, o) in object.iter().zip(observed) {
        match model.project(&(optical_from_tag * p).coords) {
            Some(q) => sum += (q - o).norm_squared(),
            None => return f64::INFINITY,
        }
    }
    (sum / 4.0).sqrt()
}

/// The tag centre in `base_link` (metres) for a pose seen by `camera`.
pub fn tag_centre_in_base(camera: &RigCamera, pose: &TagPose) -> Vector3<f64> {
    (camera.base_from_optical * pose.best.optical_from_tag)
        .translation
        .vector
}

/// Range and bearing of the tag centre in the flattened body frame (`base_link` projected on
/// the ground: the z component is dropped), with the covariance of `noise`. `None` if the tag
/// centre is (numerically) straight above or below `base_link`.
pub fn range_bearing(
    camera: &RigCamera,
    camera_index: usize,
    stamp: Stamp,
    tag_id: u32,
    size_m: f64,
    pose: &TagPose,
    noise: &MeasurementNoise,
) -> Option<RangeBearing> {
    let p = tag_centre_in_base(camera, pose);
    let range_m = p.x.hypot(p.y);
    if !(range_m.is_finite() && range_m > 1e-6) {
        return None;
    }
    let distance_m = pose.best.optical_from_tag.translation.vector.norm();
    Some(RangeBearing {
        stamp,
        camera: camera_index,
        tag_id,
        range_m,
        bearing_rad: p.y.atan2(p.x),
        covariance: noise.covariance(range_m, distance_m, camera.model.focal_px(), size_m),
    })
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::perception::FamilyKind;
    use crate::perception::camera::Pinhole;

    fn det_from_pose(model: &CameraModel, pose: &Isometry3<f64>, size: f64) -> Detection {
        let obj = tag_object_points(size);
        let c: Vec<Point2<f64>> = obj
            .iter()
            .map(|p| model.project(&(pose * p).coords).unwrap())
            .collect();
        Detection {
            family: FamilyKind::Tag36h11,
            id: 1,
            hamming: 0,
            decision_margin: 100.0,
            centre_px: model.project(&pose.translation.vector).unwrap(),
            corners_px: [c[0], c[1], c[2], c[3]],
            homography: Matrix3::identity(),
        }
    }

    #[test]
    fn exact_corners_give_the_true_pose_for_pinhole_and_fisheye() {
        let pin = CameraModel::new(
            "p",
            640,
            480,
            Pinhole {
                fx: 500.0,
                fy: 500.0,
                cx: 320.0,
                cy: 240.0,
            },
            super::super::Distortion::PlumbBob([-0.25, 0.08, 0.001, 0.0005, 0.0]),
        )
        .unwrap();
        let fish = CameraModel::new(
            "f",
            640,
            480,
            Pinhole {
                fx: 230.0,
                fy: 230.0,
                cx: 320.0,
                cy: 240.0,
            },
            super::super::Distortion::Equidistant([-0.02, 0.004, -0.001, 0.0002]),
        )
        .unwrap();
        let truth = Isometry3::from_parts(
            Translation3::new(0.3, -0.1, 2.0),
            UnitQuaternion::from_euler_angles(0.2, -0.4, 0.1),
        );
        for model in [pin, fish] {
            let det = det_from_pose(&model, &truth, 0.2);
            let pose = estimate_tag_pose(&model, &det, 0.2).unwrap();
            let dt =
                (pose.best.optical_from_tag.translation.vector - truth.translation.vector).norm();
            let dr = pose
                .best
                .optical_from_tag
                .rotation
                .angle_to(&truth.rotation);
            assert!(dt < 1e-6 && dr < 1e-6, "{}: dt {dt} dr {dr}", model.name);
            assert!(pose.best.reprojection_rms_px < 1e-6);
            let alt = pose.alternative.as_ref().unwrap();
            assert!(alt.reprojection_rms_px >= pose.best.reprojection_rms_px);
        }
    }

    #[test]
    fn covariance_grows_with_range_and_is_never_zero() {
        let n = MeasurementNoise {
            corner_noise_std_px: 0.0,
            range_scale_std: 0.0,
            ..Default::default()
        };
        let c = n.covariance(0.0, 0.0, 500.0, 0.16);
        assert!(c[(0, 0)] > 0.0 && c[(1, 1)] > 0.0);
        let d = MeasurementNoise::default();
        let mut last = 0.0;
        for r in [0.5, 1.0, 2.0, 4.0, 8.0] {
            let v = d.covariance(r, r, 500.0, 0.16)[(0, 0)];
            assert!(v > last);
            last = v;
        }
        let bad = MeasurementNoise {
            range_floor_std_m: 0.0,
            ..Default::default()
        };
        let e = bad
            .validate(Path::new("rig.yaml"), "noise")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("rig.yaml") && e.contains("noise.range_floor_std_m"),
            "{e}"
        );
    }

    #[test]
    fn range_bearing_uses_the_flattened_body_frame() {
        let model = CameraModel::pinhole("c", 640, 480, 500.0, 500.0, 320.0, 240.0).unwrap();
        // Camera 0.5 m up, looking left (+y of base_link).
        let cam = RigCamera::new(
            "left",
            model,
            super::super::rig::mount_from_xyz_rpy(
                [0.2, 0.0, 0.5],
                [0.0, 0.0, std::f64::consts::FRAC_PI_2],
            ),
        );
        // Tag 3 m in front of the camera, 0.3 m below its axis (optical y down).
        let pose = TagPose {
            best: PoseSolution {
                optical_from_tag: Isometry3::translation(0.0, 0.3, 3.0),
                reprojection_rms_px: 0.0,
            },
            alternative: None,
        };
        let rb = range_bearing(
            &cam,
            2,
            Stamp { nanos: 5 },
            7,
            0.16,
            &pose,
            &MeasurementNoise::default(),
        )
        .unwrap();
        let expected = (0.2f64).hypot(3.0);
        assert!((rb.range_m - expected).abs() < 1e-12);
        assert!((rb.bearing_rad - (3.0f64).atan2(0.2)).abs() < 1e-12);
        assert_eq!((rb.camera, rb.tag_id, rb.stamp.nanos), (2, 7, 5));
    }
}
