//! Camera calibrations in the ROS `camera_calibration_parsers` YAML: what ROS calibration
//! tools write and `sensor_msgs/CameraInfo` carries, read with serde, every matrix checked for
//! its shape and its values before it becomes a [`CameraModel`].

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{
    CalibKeys, check_focal_and_centre, check_image_side, default_name, distortion_from, model_from,
};
use crate::config::{ConfigError, require_finite};
use crate::perception::camera::{CameraModel, Distortion};

/// A matrix as ROS writes it: `{rows, cols, data}` in row-major order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosMatrix {
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// Row-major values.
    pub data: Vec<f64>,
}

/// The ROS camera calibration YAML.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RosCalibration {
    /// Image width, pixels.
    pub image_width: u32,
    /// Image height, pixels.
    pub image_height: u32,
    /// Camera name.
    #[serde(default)]
    pub camera_name: Option<String>,
    /// K, 3x3.
    pub camera_matrix: RosMatrix,
    /// `plumb_bob`, `rational_polynomial` or `equidistant`.
    pub distortion_model: String,
    /// D, 1xN (5, 8 or 4 values for the three models).
    pub distortion_coefficients: RosMatrix,
    /// R, 3x3 (stereo rectification; checked, not used).
    #[serde(default)]
    pub rectification_matrix: Option<RosMatrix>,
    /// P, 3x4 (checked, not used).
    #[serde(default)]
    pub projection_matrix: Option<RosMatrix>,
}

fn check_matrix(
    file: &Path,
    key: &str,
    m: &RosMatrix,
    rows: usize,
    cols: usize,
) -> Result<(), ConfigError> {
    if m.rows != rows || m.cols != cols || m.rows.checked_mul(m.cols) != Some(m.data.len()) {
        return Err(ConfigError::invalid(
            file,
            key,
            format!(
                "expected a {rows}x{cols} matrix with {} values, got rows: {}, cols: {} and {} values",
                rows * cols,
                m.rows,
                m.cols,
                m.data.len()
            ),
        ));
    }
    for (i, v) in m.data.iter().enumerate() {
        require_finite(file, &format!("{key}.data[{i}]"), *v)?;
    }
    Ok(())
}

/// R, the stereo rectification, must be a rotation: orthonormal to within 1e-3 (what six
/// printed decimals keep) with determinant +1. A matrix of -1s is not one.
fn check_rotation(file: &Path, key: &str, r: &[f64]) -> Result<(), ConfigError> {
    let m = nalgebra::Matrix3::from_row_slice(r);
    let off = (m * m.transpose() - nalgebra::Matrix3::identity())
        .abs()
        .max();
    let det = m.determinant();
    if off.is_finite() && off <= 1e-3 && (det - 1.0).abs() <= 1e-3 {
        Ok(())
    } else {
        Err(ConfigError::invalid(
            file,
            format!("{key}.data"),
            format!(
                "must be a rotation (R R^T = I, det R = 1), got |R R^T - I| = {off:.3e}, \
                 det R = {det:.6}"
            ),
        ))
    }
}

/// P, the projection of the rectified image, `[fx' s cx' Tx; 0 fy' cy' Ty; 0 0 1 0]`: its
/// intrinsics by [`check_focal_and_centre`] and the fixed entries as written there.
fn check_projection(
    file: &Path,
    key: &str,
    p: &[f64],
    width: u32,
    height: u32,
) -> Result<(), ConfigError> {
    check_focal_and_centre(
        file,
        key,
        [p[0], p[5], p[2], p[6]],
        [0, 5, 2, 6],
        width,
        height,
    )?;
    for (i, want) in [(4, 0.0), (8, 0.0), (9, 0.0), (10, 1.0), (11, 0.0)] {
        if p[i] != want {
            return Err(ConfigError::invalid(
                file,
                format!("{key}.data[{i}]"),
                format!(
                    "must be {want} (P has the form [fx' s cx' Tx; 0 fy' cy' Ty; 0 0 1 0]), got {}",
                    p[i]
                ),
            ));
        }
    }
    Ok(())
}

impl RosCalibration {
    /// Validates and converts to a camera model; `file` is named in errors.
    pub fn to_model(&self, file: &Path) -> Result<CameraModel, ConfigError> {
        check_matrix(file, "camera_matrix", &self.camera_matrix, 3, 3)?;
        let d = &self.distortion_coefficients;
        // Computed without overflow: 2^63 x 2 with no data is a mismatch, not a wrap to 0.
        if d.rows.checked_mul(d.cols) != Some(d.data.len()) {
            return Err(ConfigError::invalid(
                file,
                "distortion_coefficients",
                format!(
                    "rows x cols = {}x{} but {} values",
                    d.rows,
                    d.cols,
                    d.data.len()
                ),
            ));
        }
        if d.rows > 1 && d.cols > 1 {
            return Err(ConfigError::invalid(
                file,
                "distortion_coefficients",
                format!("expected a 1xN or Nx1 matrix, got {}x{}", d.rows, d.cols),
            ));
        }
        check_image_side(file, "image_width", self.image_width)?;
        check_image_side(file, "image_height", self.image_height)?;
        if let Some(r) = &self.rectification_matrix {
            check_matrix(file, "rectification_matrix", r, 3, 3)?;
            check_rotation(file, "rectification_matrix", &r.data)?;
        }
        if let Some(p) = &self.projection_matrix {
            check_matrix(file, "projection_matrix", p, 3, 4)?;
            check_projection(
                file,
                "projection_matrix",
                &p.data,
                self.image_width,
                self.image_height,
            )?;
        }
        let distortion = distortion_from(
            file,
            "distortion_model",
            &self.distortion_model,
            "distortion_coefficients.data",
            &d.data,
        )?;
        let name = self
            .camera_name
            .clone()
            .unwrap_or_else(|| default_name(file));
        let keys = CalibKeys {
            file,
            k_key: "camera_matrix",
            d_key: "distortion_coefficients.data",
        };
        model_from(
            keys,
            name,
            self.image_width,
            self.image_height,
            &self.camera_matrix.data,
            distortion,
        )
    }

    /// The ROS calibration of a model (R = I, P = [K | 0] for a monocular camera).
    pub fn from_model(model: &CameraModel) -> Self {
        let k = model.k();
        let kd: Vec<f64> = (0..3)
            .flat_map(|r| (0..3).map(move |c| k[(r, c)]))
            .collect();
        let coeffs = match model.distortion {
            Distortion::None => vec![0.0; 5],
            _ => model.distortion.coefficients(),
        };
        let mut p = Vec::new();
        for r in 0..3 {
            for c in 0..3 {
                p.push(k[(r, c)]);
            }
            p.push(0.0);
        }
        RosCalibration {
            image_width: model.width,
            image_height: model.height,
            camera_name: Some(model.name.clone()),
            camera_matrix: RosMatrix {
                rows: 3,
                cols: 3,
                data: kd,
            },
            distortion_model: model.distortion.model_name().to_string(),
            distortion_coefficients: RosMatrix {
                rows: 1,
                cols: coeffs.len(),
                data: coeffs,
            },
            rectification_matrix: Some(RosMatrix {
                rows: 3,
                cols: 3,
                data: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            }),
            projection_matrix: Some(RosMatrix {
                rows: 3,
                cols: 4,
                data: p,
            }),
        }
    }
}

/// Writes `model` as a ROS calibration YAML file.
pub fn write_ros_calibration(model: &CameraModel, path: &Path) -> Result<(), ConfigError> {
    let cal = RosCalibration::from_model(model);
    let text = serde_saphyr::to_string(&cal).map_err(|e| ConfigError::Parse {
        file: path.to_path_buf(),
        message: e.to_string(),
    })?;
    std::fs::write(path, text).map_err(|source| ConfigError::Io {
        file: path.to_path_buf(),
        source,
    })
}
