//! The measurement noise model of a range/bearing observation of a tag, read from a rig
//! file (`noise:`) and used by the estimator and the planner alike.
//!
//! Range and bearing are treated as independent, with standard deviations
//!
//! ```text
//! sigma_range^2   = range_floor_std_m^2 + (range_scale_std * r)^2
//!                   + (d^2 * corner_noise_std_px / (f * s))^2
//! sigma_bearing^2 = bearing_floor_std_rad^2 + (corner_noise_std_px / f)^2
//! ```
//!
//! with `r` the flattened range (m), `d` the camera-to-tag distance (m), `f` the focal length
//! (px) and `s` the tag size (m). The last range term is the depth error of a tag whose apparent
//! size `f s / d` is off by the corner noise; it makes the range noise grow quadratically with
//! distance. The scale term covers calibration and tag-size errors (proportional to range),
//! and the floors keep the covariance positive definite even for a perfect image. It is never
//! zero: [`MeasurementNoise::validate`] requires both floors to be positive.

use std::path::Path;

use nalgebra::Matrix2;
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, check_std_dev};

/// The measurement noise model (see the module doc for the formulas).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MeasurementNoise {
    /// Standard deviation of a detected corner, pixels.
    pub corner_noise_std_px: f64,
    /// Range noise that remains for a perfect image (calibration, extrinsics), metres. > 0.
    pub range_floor_std_m: f64,
    /// Range noise proportional to range (focal length / tag size errors), fraction of range.
    pub range_scale_std: f64,
    /// Bearing noise that remains for a perfect image (extrinsic yaw error), radians. > 0.
    pub bearing_floor_std_rad: f64,
}

impl Default for MeasurementNoise {
    fn default() -> Self {
        MeasurementNoise {
            corner_noise_std_px: 0.5,
            range_floor_std_m: 0.02,
            range_scale_std: 0.01,
            bearing_floor_std_rad: 0.005,
        }
    }
}

impl MeasurementNoise {
    /// Checks every deviation by [`check_std_dev`]: the floors more than 0 (they keep the
    /// covariance invertible), the other terms at least 0.
    pub fn validate(&self, file: &Path, prefix: &str) -> Result<(), ConfigError> {
        use crate::config::ZeroStd::{MeansNoiseless, Refused};
        for (name, v, zero) in [
            (
                "corner_noise_std_px",
                self.corner_noise_std_px,
                MeansNoiseless,
            ),
            ("range_floor_std_m", self.range_floor_std_m, Refused),
            ("range_scale_std", self.range_scale_std, MeansNoiseless),
            ("bearing_floor_std_rad", self.bearing_floor_std_rad, Refused),
        ] {
            check_std_dev(file, &format!("{prefix}.{name}"), v, zero)?;
        }
        Ok(())
    }

    /// Covariance of (range, bearing) for a tag of `size_m` seen at flattened range `range_m`
    /// and camera distance `distance_m` by a camera of focal length `focal_px`.
    pub fn covariance(
        &self,
        range_m: f64,
        distance_m: f64,
        focal_px: f64,
        size_m: f64,
    ) -> Matrix2<f64> {
        let pixel_depth = distance_m * distance_m * self.corner_noise_std_px / (focal_px * size_m);
        let var_r = self.range_floor_std_m.powi(2)
            + (self.range_scale_std * range_m).powi(2)
            + pixel_depth.powi(2);
        let var_b =
            self.bearing_floor_std_rad.powi(2) + (self.corner_noise_std_px / focal_px).powi(2);
        Matrix2::new(var_r, 0.0, 0.0, var_b)
    }
}
