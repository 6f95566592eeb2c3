//! The planning models: SE(2) process noise and range/bearing measurement information, with
//! the reference implementation's default values (docs/REFERENCE.md, Models).
//!
//! In: a motion increment (`old_robot_from_new_robot`) or a mean pose plus the present
//! landmarks near it. Out: the process Jacobian `F = Adj(T^-1)` and noise `Q` (robot body
//! frame at the end of the increment), or the measurement information
//! `M = H_r^T R^-1 H_r` (robot columns only: landmarks are treated as known at their map
//! positions, as in the paper).

use std::path::Path;

use nalgebra::{Matrix3, Point2, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::ConfigError;
use crate::geometry::{Pose2, adjoint, arclength, wrap_angle};
use crate::lepd::LandmarkIndex;

/// A model parameter that is not acceptable (NaN, negative, ...), naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("planning model field `{field}`: {message}")]
pub struct ModelError {
    /// Name of the offending field (as in the YAML file).
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

impl ModelError {
    /// The same error as a [`ConfigError`] naming `file` (for map/config loaders); `prefix` is
    /// the path of the models section inside the file, e.g. `"planning_models"`.
    pub fn in_file(&self, file: &Path, prefix: &str) -> ConfigError {
        let field = if prefix.is_empty() {
            self.field.clone()
        } else {
            format!("{prefix}.{}", self.field)
        };
        ConfigError::invalid(file, field, self.message.clone())
    }
}

/// Whether a landmark `distance_m` away (from the robot, or from an edge's segment) is within
/// the sensor range `max_range_m`: inclusive, so a tag exactly at range is seen. The one rule
/// of the measurement model and the edge pre-filter alike.
pub fn in_sensor_range(distance_m: f64, max_range_m: f64) -> bool {
    distance_m <= max_range_m
}

/// A camera's horizontal field of view, for robots without 360-degree landmark coverage.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldOfView {
    /// Direction of the optical axis in the robot body frame, radians, CCW from x forward.
    pub mount_yaw_rad: f64,
    /// Half of the horizontal field of view, radians, in (0, pi].
    pub half_fov_rad: f64,
}

/// Every parameter of the planner's motion and sensing models, SI units in the names.
///
/// `Default` gives the values of the paper's simulations (docs/REFERENCE.md, Models). The process
/// noise added over one step of arclength `s` (m) and duration `dt` (s), in the robot frame at
/// the end of the step, is `diag(a^2 s + p^2 dt, c^2 s + p^2 dt, h^2 s + hs^2 dt)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanningModels {
    /// Along-track (body x) position noise `a`, m per sqrt(m) travelled.
    pub along_track_noise_m_per_sqrt_m: f64,
    /// Cross-track (body y) position noise `c`, m per sqrt(m) travelled.
    pub cross_track_noise_m_per_sqrt_m: f64,
    /// Position noise accumulating with time `p`, m per sqrt(s), on both axes.
    pub time_position_noise_m_per_sqrt_s: f64,
    /// Heading noise per distance `h`, rad per sqrt(m) travelled.
    pub heading_noise_rad_per_sqrt_m: f64,
    /// Heading noise per time `hs`, rad per sqrt(s).
    pub heading_noise_rad_per_sqrt_s: f64,
    /// Standard deviation of one range measurement, m.
    pub range_noise_std_m: f64,
    /// Standard deviation of one bearing measurement, rad.
    pub bearing_noise_std_rad: f64,
    /// Landmarks farther than this from the mean pose are not seen, m (inclusive).
    pub max_sensor_range_m: f64,
    /// Probability that a present, visible landmark is detected in one step, in (0, 1] (the
    /// paper assumes 1). Below 1 the planner uses the expected information: each landmark's
    /// information `H^T R^-1 H` is scaled by this probability, i.e. its measurement noise
    /// covariance is divided by it (docs/REFERENCE.md, Extensions beyond the paper). 1 leaves every result
    /// unchanged bit for bit.
    pub detection_probability: f64,
    /// Duration of one simulated step (turning or driving), s.
    pub step_dt_s: f64,
    /// Longest straight step, m (the reference drives 2 m/s for 0.5 s).
    pub max_step_m: f64,
    /// Largest in-place turning step, rad (the reference turns 2 rad/s for 0.5 s).
    pub max_turn_step_rad: f64,
    /// Landmarks closer than this to the mean pose are skipped (bad linearisation), m.
    pub min_landmark_range_m: f64,
    /// Standard deviation of each start position coordinate when no estimate is given, m.
    pub initial_position_std_m: f64,
    /// Standard deviation of the start heading when no estimate is given, rad.
    pub initial_heading_std_rad: f64,
    /// Cameras' horizontal fields of view. `None` (the default, as in the paper): landmarks
    /// are visible in every direction. `Some(list)`: a landmark is visible only if its bearing
    /// lies inside at least one sector.
    pub camera_fields_of_view: Option<Vec<FieldOfView>>,
}

impl Default for PlanningModels {
    fn default() -> Self {
        Self {
            along_track_noise_m_per_sqrt_m: 5e-2,
            cross_track_noise_m_per_sqrt_m: 1e-9,
            time_position_noise_m_per_sqrt_s: 1e-3,
            heading_noise_rad_per_sqrt_m: 1e-3,
            heading_noise_rad_per_sqrt_s: 1e-10,
            range_noise_std_m: 0.1,
            bearing_noise_std_rad: 0.01,
            max_sensor_range_m: 5.0,
            detection_probability: 1.0,
            step_dt_s: 0.5,
            max_step_m: 1.0,
            max_turn_step_rad: 1.0,
            min_landmark_range_m: 0.1,
            initial_position_std_m: 1.0,
            initial_heading_std_rad: 1.0,
            camera_fields_of_view: None,
        }
    }
}

fn check(field: &str, value: f64, positive: bool) -> Result<(), ModelError> {
    let ok = value.is_finite() && if positive { value > 0.0 } else { value >= 0.0 };
    if ok {
        Ok(())
    } else {
        Err(ModelError {
            field: field.to_string(),
            message: format!(
                "must be a {} finite number, got {value}",
                if positive { "positive" } else { "non-negative" }
            ),
        })
    }
}

impl PlanningModels {
    /// Checks every field: noises non-negative and finite, sensor noises, range, step sizes
    /// and dt strictly positive, fields of view non-empty with half widths in (0, pi].
    pub fn validate(&self) -> Result<(), ModelError> {
        check(
            "along_track_noise_m_per_sqrt_m",
            self.along_track_noise_m_per_sqrt_m,
            false,
        )?;
        check(
            "cross_track_noise_m_per_sqrt_m",
            self.cross_track_noise_m_per_sqrt_m,
            false,
        )?;
        check(
            "time_position_noise_m_per_sqrt_s",
            self.time_position_noise_m_per_sqrt_s,
            false,
        )?;
        check(
            "heading_noise_rad_per_sqrt_m",
            self.heading_noise_rad_per_sqrt_m,
            false,
        )?;
        check(
            "heading_noise_rad_per_sqrt_s",
            self.heading_noise_rad_per_sqrt_s,
            false,
        )?;
        check("range_noise_std_m", self.range_noise_std_m, true)?;
        check("bearing_noise_std_rad", self.bearing_noise_std_rad, true)?;
        check("max_sensor_range_m", self.max_sensor_range_m, true)?;
        let p = self.detection_probability;
        if !(p > 0.0 && p <= 1.0) {
            return Err(ModelError {
                field: "detection_probability".into(),
                message: format!("must be in (0, 1], got {p}"),
            });
        }
        check("step_dt_s", self.step_dt_s, true)?;
        check("max_step_m", self.max_step_m, true)?;
        check("max_turn_step_rad", self.max_turn_step_rad, true)?;
        check("min_landmark_range_m", self.min_landmark_range_m, false)?;
        check("initial_position_std_m", self.initial_position_std_m, true)?;
        check(
            "initial_heading_std_rad",
            self.initial_heading_std_rad,
            true,
        )?;
        if let Some(fovs) = &self.camera_fields_of_view {
            if fovs.is_empty() {
                return Err(ModelError {
                    field: "camera_fields_of_view".into(),
                    message: "an empty list would see nothing; omit the field for 360-degree \
                              visibility"
                        .into(),
                });
            }
            for (i, f) in fovs.iter().enumerate() {
                check(
                    &format!("camera_fields_of_view[{i}].mount_yaw_rad"),
                    f.mount_yaw_rad.abs(),
                    false,
                )?;
                let h = f.half_fov_rad;
                if !(h.is_finite() && h > 0.0 && h <= std::f64::consts::PI) {
                    return Err(ModelError {
                        field: format!("camera_fields_of_view[{i}].half_fov_rad"),
                        message: format!("must be in (0, pi], got {h}"),
                    });
                }
            }
        }
        Ok(())
    }

    /// The default start covariance `diag(sp^2, sp^2, sh^2)` in the robot body frame
    /// (reference: diag(1, 1, 1), i.e. 1 m and 1 rad).
    pub fn initial_covariance(&self) -> Matrix3<f64> {
        let p = self.initial_position_std_m.powi(2);
        Matrix3::from_diagonal(&Vector3::new(p, p, self.initial_heading_std_rad.powi(2)))
    }

    /// The process Jacobian and noise of one increment `old_robot_from_new_robot` lasting
    /// `step_dt_s`: `F = Adj(T^-1)` and the diagonal `Q` in the new robot frame, so that
    /// `Sigma_new = F Sigma_old F^T + Q`.
    pub fn process(&self, old_robot_from_new_robot: &Pose2) -> (Matrix3<f64>, Matrix3<f64>) {
        let f = adjoint(&old_robot_from_new_robot.inverse());
        let s = arclength(old_robot_from_new_robot);
        let dt = self.step_dt_s;
        let pt = self.time_position_noise_m_per_sqrt_s.powi(2) * dt;
        let q = Matrix3::from_diagonal(&Vector3::new(
            self.along_track_noise_m_per_sqrt_m.powi(2) * s + pt,
            self.cross_track_noise_m_per_sqrt_m.powi(2) * s + pt,
            self.heading_noise_rad_per_sqrt_m.powi(2) * s
                + self.heading_noise_rad_per_sqrt_s.powi(2) * dt,
        ));
        (f, q)
    }

    /// The landmark position in the robot frame if the landmark is seen from the mean pose
    /// `world_from_robot`: within `[min_landmark_range_m, max_sensor_range_m]` and inside a
    /// field of view (if any are configured). Maximum-likelihood observation: visibility is
    /// decided at the mean only.
    pub fn visible_in_robot(
        &self,
        world_from_robot: &Pose2,
        landmark_in_world: &Point2<f64>,
    ) -> Option<Point2<f64>> {
        let p = world_from_robot.inverse_transform_point(landmark_in_world);
        let r = p.coords.norm();
        if !in_sensor_range(r, self.max_sensor_range_m) || r < self.min_landmark_range_m {
            return None;
        }
        if let Some(fovs) = &self.camera_fields_of_view {
            let bearing = p.y.atan2(p.x);
            if !fovs
                .iter()
                .any(|f| wrap_angle(bearing - f.mount_yaw_rad).abs() <= f.half_fov_rad)
            {
                return None;
            }
        }
        Some(p)
    }

    /// The robot-part measurement Jacobian rows (range, bearing) of a landmark at `p` in the
    /// robot frame, for a right perturbation of the robot pose.
    pub fn measurement_rows(p: &Point2<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let r2 = p.coords.norm_squared();
        let r = r2.sqrt();
        (
            Vector3::new(-p.x / r, -p.y / r, 0.0),
            Vector3::new(p.y / r2, -p.x / r2, -1.0),
        )
    }

    /// The measurement noise variances (range m^2, bearing rad^2) the planner assumes for one
    /// landmark: the sensor's, divided by [`detection_probability`](Self::detection_probability)
    /// (the expected-information model; unchanged at 1).
    pub fn effective_measurement_variances(&self) -> (f64, f64) {
        let p = self.detection_probability;
        (
            self.range_noise_std_m.powi(2) / p,
            self.bearing_noise_std_rad.powi(2) / p,
        )
    }

    /// The measurement information `M = sum_l p H_l^T R^-1 H_l` (3x3, robot body frame) at
    /// the mean pose, over the landmarks `present` (indices into `landmarks_in_world`) that
    /// are visible from it, with `p` the [`detection_probability`](Self::detection_probability)
    /// (the expected information of a landmark detected with probability `p`). Unknown
    /// indices are ignored. Zero when none is visible.
    pub fn measurement_information(
        &self,
        world_from_robot: &Pose2,
        landmarks_in_world: &[Point2<f64>],
        present: &[LandmarkIndex],
    ) -> Matrix3<f64> {
        // p / sigma^2 is bit for bit 1 / sigma^2 when p = 1.
        let p = self.detection_probability;
        let wr = p / self.range_noise_std_m.powi(2);
        let wb = p / self.bearing_noise_std_rad.powi(2);
        let mut m = Matrix3::zeros();
        for l in present.iter().filter_map(|&i| landmarks_in_world.get(i)) {
            if let Some(p) = self.visible_in_robot(world_from_robot, l) {
                let (hr, hb) = Self::measurement_rows(&p);
                m += hr * hr.transpose() * wr + hb * hb.transpose() * wb;
            }
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{exp, log, pose};

    #[test]
    fn defaults_are_the_reference_values_and_valid() {
        let m = PlanningModels::default();
        m.validate().unwrap();
        assert_eq!(m.initial_covariance(), Matrix3::identity());
        assert_eq!(m.max_sensor_range_m, 5.0);
        assert_eq!(m.along_track_noise_m_per_sqrt_m, 5e-2);
    }

    #[test]
    fn validation_names_the_field() {
        let m = PlanningModels {
            range_noise_std_m: 0.0,
            ..Default::default()
        };
        assert_eq!(m.validate().unwrap_err().field, "range_noise_std_m");
        let m = PlanningModels {
            heading_noise_rad_per_sqrt_m: f64::NAN,
            ..Default::default()
        };
        assert_eq!(
            m.validate().unwrap_err().field,
            "heading_noise_rad_per_sqrt_m"
        );
        for p in [0.0, -0.5, 1.0 + 1e-12, f64::NAN, f64::INFINITY] {
            let m = PlanningModels {
                detection_probability: p,
                ..Default::default()
            };
            assert_eq!(m.validate().unwrap_err().field, "detection_probability");
        }
        for p in [1e-9, 0.5, 1.0] {
            PlanningModels {
                detection_probability: p,
                ..Default::default()
            }
            .validate()
            .unwrap();
        }
        let m = PlanningModels {
            camera_fields_of_view: Some(vec![FieldOfView {
                mount_yaw_rad: 0.0,
                half_fov_rad: 4.0,
            }]),
            ..Default::default()
        };
        let e = m.validate().unwrap_err();
        assert_eq!(e.field, "camera_fields_of_view[0].half_fov_rad");
        let ce = e
            .in_file(Path::new("m.yaml"), "planning_models")
            .to_string();
        assert!(ce.contains("m.yaml") && ce.contains("planning_models.camera_fields_of_view[0]"));
    }

    #[test]
    fn unknown_yaml_field_is_rejected_and_missing_fields_default() {
        let m: PlanningModels =
            crate::config::parse_yaml("max_sensor_range_m: 2.5\n", Path::new("x.yaml")).unwrap();
        assert_eq!(m.max_sensor_range_m, 2.5);
        assert_eq!(m.range_noise_std_m, 0.1);
        assert!(
            crate::config::parse_yaml::<PlanningModels>("max_range: 2\n", Path::new("x.yaml"))
                .is_err()
        );
    }

    #[test]
    fn process_noise_follows_arclength_and_time() {
        let m = PlanningModels::default();
        let (f, q) = m.process(&pose(1.0, 0.0, 0.0));
        assert!((q[(0, 0)] - (0.05f64.powi(2) + 1e-6 * 0.5)).abs() < 1e-15);
        assert!((q[(2, 2)] - (1e-6 + 1e-20 * 0.5)).abs() < 1e-18);
        // pure rotation: only the dt terms
        let (_, q) = m.process(&pose(0.0, 0.0, 1.0));
        assert!((q[(0, 0)] - 1e-6 * 0.5).abs() < 1e-18);
        // F maps a body perturbation at the start into the frame at the end
        let t = pose(1.0, 0.0, 0.3);
        let (f2, _) = m.process(&t);
        let d = Vector3::new(1e-6, -2e-6, 3e-6);
        let lhs = log(&(t.inverse() * exp(&d) * t));
        assert!((lhs - f2 * d).norm() < 1e-11);
        assert!((f - adjoint(&pose(-1.0, 0.0, 0.0))).norm() < 1e-15);
    }

    #[test]
    fn measurement_rows_match_finite_differences() {
        let x = pose(1.0, 2.0, 0.7);
        let l = Point2::new(3.0, 4.5);
        let meas = |p: &Pose2| {
            let q = p.inverse_transform_point(&l);
            (q.coords.norm(), q.y.atan2(q.x))
        };
        let p = x.inverse_transform_point(&l);
        let (hr, hb) = PlanningModels::measurement_rows(&p);
        let (r0, b0) = meas(&x);
        for i in 0..3 {
            let mut d = Vector3::zeros();
            d[i] = 1e-7;
            let (r1, b1) = meas(&(x * exp(&d)));
            assert!(((r1 - r0) / 1e-7 - hr[i]).abs() < 1e-5);
            assert!((wrap_angle(b1 - b0) / 1e-7 - hb[i]).abs() < 1e-5);
        }
    }

    #[test]
    fn visibility_respects_range_and_field_of_view() {
        let mut m = PlanningModels::default();
        let x = pose(0.0, 0.0, 0.0);
        assert!(m.visible_in_robot(&x, &Point2::new(5.0, 0.0)).is_some());
        assert!(m.visible_in_robot(&x, &Point2::new(5.01, 0.0)).is_none());
        assert!(m.visible_in_robot(&x, &Point2::new(0.05, 0.0)).is_none());
        assert!(m.visible_in_robot(&x, &Point2::new(-2.0, 0.0)).is_some());
        m.camera_fields_of_view = Some(vec![FieldOfView {
            mount_yaw_rad: 0.0,
            half_fov_rad: 0.5,
        }]);
        assert!(m.visible_in_robot(&x, &Point2::new(2.0, 0.5)).is_some());
        assert!(m.visible_in_robot(&x, &Point2::new(-2.0, 0.0)).is_none());
        let info = m.measurement_information(&x, &[Point2::new(-2.0, 0.0)], &[0, 7]);
        assert_eq!(info, Matrix3::zeros());
    }
}
