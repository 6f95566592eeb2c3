//! Calibration and rig files.
//!
//! - Camera calibrations in the ROS `camera_calibration_parsers` YAML (what ROS calibration
//!   tools write and `camera_info` carries: `image_width`, `image_height`, `camera_name`,
//!   `camera_matrix`, `distortion_model`, `distortion_coefficients`, `rectification_matrix`,
//!   `projection_matrix`), or in OpenCV `FileStorage` YAML (`%YAML:1.0`, `!!opencv-matrix`,
//!   keys `image_width`, `image_height`, `camera_matrix`, `distortion_coefficients`, optional
//!   `distortion_model`), read with OpenCV itself.
//! - Rig files (brule's own): the cameras with their calibration file and mounting, the tag
//!   sizes and the measurement noise model. See `calib/spot-rig.yaml` for a documented example.
//!
//! The intrinsics K and distortion D apply to the raw (distorted) image, which is what the
//! detector should see; `rectification_matrix` and `projection_matrix` are checked but not
//! used. For an already rectified image, give a calibration with zero distortion.
//!
//! Every error names the file and the key ([`ConfigError`]).
//!
//! One file per format: [`ros`] (the ROS YAML, read with serde), [`opencv`] (OpenCV YAML,
//! checked in Rust, then read by OpenCV) and [`rig`] (brule's rig files). This file holds what
//! the formats share: the size cap, the format detection and the one set of rules K and the
//! distortion must meet, wherever they were read from.

use std::path::Path;

use super::camera::{CameraModel, Distortion, ModelError, Pinhole};
use crate::config::{ConfigError, parse_yaml, require_finite};

pub mod opencv;
pub mod rig;
pub mod ros;

pub use opencv::{
    MAX_OPENCV_MATRIX_SIDE, MAX_OPENCV_YAML_DEPTH, check_opencv_calibration_grammar,
    check_opencv_yaml_structure, load_opencv_calibration, parse_opencv_calibration,
};
pub use rig::{MountConfig, RigCameraConfig, RigConfig, load_rig, load_rig_or_calibration};
pub use ros::{RosCalibration, RosMatrix, write_ros_calibration};

/// Calibration errors are configuration errors: they name the file and the key.
pub type CalibError = ConfigError;

/// Builds the distortion of `model` from `coeffs`, naming `model_key`/`coeffs_key` on error.
fn distortion_from(
    file: &Path,
    model_key: &str,
    model: &str,
    coeffs_key: &str,
    coeffs: &[f64],
) -> Result<Distortion, ConfigError> {
    let wrong = |expected: &str| {
        ConfigError::invalid(
            file,
            coeffs_key,
            format!(
                "distortion model `{model}` needs {expected} coefficients, got {}",
                coeffs.len()
            ),
        )
    };
    for (i, v) in coeffs.iter().enumerate() {
        require_finite(file, &format!("{coeffs_key}[{i}]"), *v)?;
    }
    match model {
        "plumb_bob" | "radtan" => match coeffs {
            [k1, k2, p1, p2] => Ok(Distortion::PlumbBob([*k1, *k2, *p1, *p2, 0.0])),
            [k1, k2, p1, p2, k3] => Ok(Distortion::PlumbBob([*k1, *k2, *p1, *p2, *k3])),
            [] => Ok(Distortion::None),
            _ => Err(wrong("5 (or 4)")),
        },
        "rational_polynomial" => match coeffs {
            [a, b, c, d, e, f, g, h] => Ok(Distortion::RationalPolynomial([
                *a, *b, *c, *d, *e, *f, *g, *h,
            ])),
            _ => Err(wrong("8")),
        },
        "equidistant" | "fisheye" => match coeffs {
            [a, b, c, d] => Ok(Distortion::Equidistant([*a, *b, *c, *d])),
            _ => Err(wrong("4")),
        },
        other => Err(ConfigError::invalid(
            file,
            model_key,
            format!(
                "unknown distortion model `{other}` (known: plumb_bob, rational_polynomial, equidistant)"
            ),
        )),
    }
}

/// Where a calibration's camera matrix and distortion were read: the file and their keys, so
/// that an error names the one that is wrong.
#[derive(Clone, Copy)]
struct CalibKeys<'a> {
    file: &'a Path,
    k_key: &'a str,
    d_key: &'a str,
}

/// Checks K and builds the model, naming the camera matrix's key (or the distortion's, for a
/// distortion that cannot be inverted or folds back) on error.
fn model_from(
    keys: CalibKeys<'_>,
    name: String,
    width: u32,
    height: u32,
    k: &[f64],
    distortion: Distortion,
) -> Result<CameraModel, ConfigError> {
    let CalibKeys { file, k_key, d_key } = keys;
    let [fx, skew, cx, z1, fy, cy, z2, z3, one] = k else {
        return Err(ConfigError::invalid(file, k_key, "expected 9 values"));
    };
    if *fx == 0.0 {
        return Err(ConfigError::invalid(
            file,
            format!("{k_key}.data[0]"),
            "fx = K[0] is 0: the camera is uncalibrated",
        ));
    }
    if *fy == 0.0 {
        return Err(ConfigError::invalid(
            file,
            format!("{k_key}.data[4]"),
            "fy = K[4] is 0: the camera is uncalibrated",
        ));
    }
    if *z1 != 0.0 || *z2 != 0.0 || *z3 != 0.0 || *one != 1.0 {
        return Err(ConfigError::invalid(
            file,
            k_key,
            "K must have the form [fx s cx; 0 fy cy; 0 0 1]",
        ));
    }
    if width == 0 || height == 0 {
        return Err(ConfigError::invalid(
            file,
            "image_width/image_height",
            "image size must be positive",
        ));
    }
    check_focal_and_centre(
        file,
        k_key,
        [*fx, *fy, *cx, *cy],
        [0, 4, 2, 5],
        width,
        height,
    )?;
    let mut model = CameraModel::try_new(
        name,
        width,
        height,
        Pinhole {
            fx: *fx,
            fy: *fy,
            cx: *cx,
            cy: *cy,
        },
        distortion,
    )
    .map_err(|e| {
        let key = match e {
            ModelError::NotInvertible { .. } | ModelError::FoldsBack { .. } => d_key,
            _ => k_key,
        };
        ConfigError::invalid(file, key, format!("camera model not usable: {e}"))
    })?;
    model.skew = *skew;
    Ok(model)
}

/// Largest image side accepted, pixels: well past any camera's (a 100-megapixel sensor is
/// about 12,000 px wide), and small enough that a side's square stays exact in f64.
pub const MAX_IMAGE_SIDE_PX: u32 = 100_000;

/// The one rule for the intrinsics in K or in the left 3x3 of P, wherever they come from:
/// focal lengths `[fx, fy, ..]` more than 0 (a negative one mirrors the image) and the
/// principal point `[.., cx, cy]` inside the image, [0, width] x [0, height] px (it is where
/// the optical axis meets the sensor; outside, it is a sign or a unit mistake). `at` gives
/// each value's index in `key.data` for the error.
fn check_focal_and_centre(
    file: &Path,
    key: &str,
    values: [f64; 4],
    at: [usize; 4],
    width: u32,
    height: u32,
) -> Result<(), ConfigError> {
    let names = ["fx", "fy", "cx", "cy"];
    for (i, v) in values.iter().enumerate() {
        let field = format!("{key}.data[{}]", at[i]);
        let ok = match i {
            0 | 1 => v.is_finite() && *v > 0.0,
            2 => (0.0..=f64::from(width)).contains(v),
            _ => (0.0..=f64::from(height)).contains(v),
        };
        if !ok {
            let want = match i {
                0 | 1 => "more than 0".to_string(),
                2 => format!("in [0, {width}] (the image width)"),
                _ => format!("in [0, {height}] (the image height)"),
            };
            return Err(ConfigError::invalid(
                file,
                field,
                format!("{} must be {want}, got {v}", names[i]),
            ));
        }
    }
    Ok(())
}

fn check_image_side(file: &Path, key: &str, v: u32) -> Result<(), ConfigError> {
    if (1..=MAX_IMAGE_SIDE_PX).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            file,
            key,
            format!("must be a number of pixels in 1..={MAX_IMAGE_SIDE_PX}, got {v}"),
        ))
    }
}

fn default_name(file: &Path) -> String {
    file.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "camera".to_string())
}

/// True if the text looks like OpenCV FileStorage YAML rather than ROS YAML.
fn is_opencv_yaml(text: &str) -> bool {
    text.trim_start().starts_with("%YAML:1.0") || text.contains("!!opencv-matrix")
}

/// Largest calibration or rig file read, bytes (a calibration is about 1 kB).
pub const MAX_CALIBRATION_FILE_BYTES: u64 = 1 << 20;

/// Reads a text file of at most [`MAX_CALIBRATION_FILE_BYTES`] (so `/dev/zero` or a huge file
/// is an error, not an allocation), naming `path` in errors.
pub(crate) fn read_capped_text(path: &Path) -> Result<String, ConfigError> {
    crate::config::read_text_capped(path, MAX_CALIBRATION_FILE_BYTES)
}

/// Loads a camera calibration (ROS or OpenCV YAML, detected from the content). Files over
/// [`MAX_CALIBRATION_FILE_BYTES`] are refused.
pub fn load_calibration(path: &Path) -> Result<CameraModel, ConfigError> {
    let text = read_capped_text(path)?;
    parse_calibration(&text, path)
}

/// [`load_calibration`] on text already read; `file` names it in errors (and gives the
/// camera its default name).
pub fn parse_calibration(text: &str, file: &Path) -> Result<CameraModel, ConfigError> {
    if is_opencv_yaml(text) {
        parse_opencv_calibration(text, file)
    } else {
        let cal: RosCalibration = parse_yaml(text, file)?;
        cal.to_model(file)
    }
}

#[cfg(test)]
mod tests;
