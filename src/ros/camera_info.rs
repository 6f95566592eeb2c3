//! A camera's `sensor_msgs/CameraInfo` as a camera model, and the comparison of a live
//! `CameraInfo` with the model a detector uses: the whole calibration (size, K with skew, the
//! distortion model and every coefficient), so that a robot whose driver publishes another
//! calibration (spot_ros2: the rectified pinhole K with plumb_bob and D = 0) is never
//! measured through the wrong model.
//!
//! What flows in: a validated `CameraInfo` ([`super::image::check_camera_info`]). What flows
//! out: a [`CameraModel`], or the list of differences, each naming the entry and both values.

use crate::msgs::sensor_msgs::CameraInfo;
use crate::perception::camera::{CameraModel, Distortion, Pinhole};

/// Largest relative disagreement of focal lengths (relative to themselves) and of the
/// principal point and skew (relative to the image size, resp. the focal length) between a
/// live `CameraInfo` and the model in use.
pub const MAX_INTRINSICS_MISMATCH: f64 = 0.01;

/// Largest disagreement of a distortion coefficient: 0.001 plus 1 % of its value. A k1 off
/// by 0.001 moves a corner pixel of a 640x480 image with f = 330 px by about 0.2 px.
pub const MAX_DISTORTION_MISMATCH: f64 = 1e-3;

/// Why a camera info cannot be turned into a camera model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraInfoError {
    /// A distortion model, or a coefficient count, this crate has no model for.
    #[error("distortion_model `{model}` with {count} coefficients is not supported")]
    UnsupportedDistortion {
        /// The `distortion_model` field.
        model: String,
        /// The length of `d`.
        count: usize,
    },
    /// The intrinsics do not make a usable model (non-finite, non-positive focal length, a
    /// distortion that folds back inside the image).
    #[error(transparent)]
    Model(#[from] crate::perception::camera::ModelError),
}

/// The camera model of a camera info (its K, size and distortion; R and P are the rectified
/// camera's and are not used: the detector works on the images as they come).
pub fn camera_model_from_info(
    name: &str,
    info: &CameraInfo,
) -> Result<CameraModel, CameraInfoError> {
    let d = &info.d;
    let distortion = match (info.distortion_model.as_str(), d.len()) {
        (_, 0) => Distortion::None,
        ("plumb_bob", 5) => Distortion::PlumbBob([d[0], d[1], d[2], d[3], d[4]]),
        ("rational_polynomial", 8) => {
            Distortion::RationalPolynomial([d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]])
        }
        ("rational_polynomial", 14) if d[8..].iter().all(|v| *v == 0.0) => {
            Distortion::RationalPolynomial([d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]])
        }
        ("equidistant", 4) => Distortion::Equidistant([d[0], d[1], d[2], d[3]]),
        (m, n) => {
            return Err(CameraInfoError::UnsupportedDistortion {
                model: m.to_string(),
                count: n,
            });
        }
    };
    let [fx, skew, cx, _, fy, cy, ..] = info.k;
    let mut model = CameraModel::try_new(
        name,
        info.width,
        info.height,
        Pinhole { fx, fy, cx, cy },
        distortion,
    )?;
    model.skew = skew;
    Ok(model)
}

/// The distortion coefficients of a model in the ROS order, with `None` as plumb_bob zeros
/// (ROS drivers of rectified cameras say `plumb_bob` with D = 0).
fn coefficients(d: &Distortion) -> (&'static str, Vec<f64>) {
    match d {
        Distortion::None => ("plumb_bob", vec![0.0; 5]),
        other => (other.model_name(), other.coefficients()),
    }
}

/// How a live camera info differs from `model` beyond the tolerances, one phrase per
/// difference (`fx: camera_info 330.0, in use 552.0`); empty when it fits. NaN never fits.
pub fn calibration_differences(model: &CameraModel, info: &CameraInfo) -> Vec<String> {
    let mut out = Vec::new();
    if (info.width, info.height) != (model.width, model.height) {
        out.push(format!(
            "size: camera_info {}x{}, in use {}x{}",
            info.width, info.height, model.width, model.height
        ));
        return out;
    }
    let [fx, skew, cx, _, fy, cy, ..] = info.k;
    let tol = MAX_INTRINSICS_MISMATCH;
    let (w, h) = (f64::from(model.width), f64::from(model.height));
    let entries = [
        ("fx", fx, model.fx, model.fx),
        ("fy", fy, model.fy, model.fy),
        ("cx", cx, model.cx, w),
        ("cy", cy, model.cy, h),
        ("skew", skew, model.skew, model.fx),
    ];
    for (name, live, used, scale) in entries {
        let d = (live - used).abs();
        if d.is_nan() || d > tol * scale.abs() {
            out.push(format!("{name}: camera_info {live:.3}, in use {used:.3}"));
        }
    }
    let live_model = if info.d.is_empty() {
        "plumb_bob"
    } else {
        info.distortion_model.as_str()
    };
    let (used_model, used_d) = coefficients(&model.distortion);
    let live_d: Vec<f64> = if info.d.is_empty() {
        vec![0.0; used_d.len()]
    } else {
        info.d.clone()
    };
    if live_model != used_model {
        out.push(format!(
            "distortion_model: camera_info `{live_model}`, in use `{used_model}`"
        ));
        return out;
    }
    // rational_polynomial may carry 14 entries, the last six (thin prism, tilt) zero.
    let n = used_d.len().max(live_d.len());
    for i in 0..n {
        let (live, used) = (
            live_d.get(i).copied().unwrap_or(0.0),
            used_d.get(i).copied().unwrap_or(0.0),
        );
        let d = (live - used).abs();
        if d.is_nan() || d > MAX_DISTORTION_MISMATCH + tol * used.abs() {
            out.push(format!("d[{i}]: camera_info {live:.5}, in use {used:.5}"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(k: [f64; 9], model: &str, d: Vec<f64>) -> CameraInfo {
        CameraInfo {
            width: 640,
            height: 480,
            distortion_model: model.into(),
            d,
            k,
            ..CameraInfo::default()
        }
    }

    const K: [f64; 9] = [330.0, 0.0, 320.0, 0.0, 331.0, 240.0, 0.0, 0.0, 1.0];

    #[test]
    fn a_rectified_driver_info_becomes_a_pinhole_model_that_fits_itself() {
        let live = info(K, "plumb_bob", vec![0.0; 5]);
        crate::ros::image::check_camera_info(&live).expect("valid");
        let m = camera_model_from_info("frontleft", &live).expect("model");
        assert_eq!((m.width, m.height, m.fx, m.fy), (640, 480, 330.0, 331.0));
        assert!(calibration_differences(&m, &live).is_empty());
        // Empty D and distortion `none` are the same rectified camera.
        let bare = info(K, "", vec![]);
        assert!(calibration_differences(&m, &bare).is_empty());
    }

    #[test]
    fn every_entry_of_k_and_d_and_the_model_name_is_compared() {
        let m = camera_model_from_info("c", &info(K, "plumb_bob", vec![0.0; 5])).unwrap();
        let mut k = K;
        k[1] = 10.0; // skew
        let diff = calibration_differences(&m, &info(k, "plumb_bob", vec![0.0; 5]));
        assert!(diff.len() == 1 && diff[0].starts_with("skew"), "{diff:?}");
        let diff =
            calibration_differences(&m, &info(K, "plumb_bob", vec![0.0, 0.0, 0.002, 0.0, 0.0]));
        assert!(diff.len() == 1 && diff[0].starts_with("d[2]"), "{diff:?}");
        let diff = calibration_differences(&m, &info(K, "equidistant", vec![0.0; 4]));
        assert!(
            diff[0].contains("`equidistant`") && diff[0].contains("`plumb_bob`"),
            "{diff:?}"
        );
        // A placeholder file's focal length: named with both values.
        let placeholder = camera_model_from_info(
            "c",
            &info(
                [552.0, 0.0, 320.0, 0.0, 552.0, 240.0, 0.0, 0.0, 1.0],
                "equidistant",
                vec![-0.02, 0.003, 0.0, 0.0],
            ),
        )
        .unwrap();
        let diff = calibration_differences(&placeholder, &info(K, "plumb_bob", vec![0.0; 5]));
        assert!(
            diff.iter()
                .any(|d| d == "fx: camera_info 330.000, in use 552.000"),
            "{diff:?}"
        );
        assert!(
            diff.iter().any(|d| d.starts_with("distortion_model")),
            "{diff:?}"
        );
        let mut nan = K;
        nan[2] = f64::NAN;
        assert!(!calibration_differences(&m, &info(nan, "plumb_bob", vec![0.0; 5])).is_empty());
        let small = CameraInfo {
            width: 320,
            ..info(K, "plumb_bob", vec![0.0; 5])
        };
        assert!(calibration_differences(&m, &small)[0].starts_with("size"));
    }

    #[test]
    fn unsupported_distortions_are_refused_by_name() {
        let e = camera_model_from_info("c", &info(K, "plumb_bob", vec![0.0; 4]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("plumb_bob") && e.contains('4'), "{e}");
    }
}
