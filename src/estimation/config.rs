//! The estimator's configuration: the EKF's noise model ([`EkfConfig`]) and the timing rules of
//! the estimator around it ([`EstimatorConfig`]). Both are plain serde structs with units in
//! the field names, loaded from YAML with `deny_unknown_fields` and validated once by
//! `validate`, whose errors name the file and the field.
//!
//! Defaults are the reference simulation values (brule-reference.md section 1, the values in
//! the authors' `run_experiment.cc::load_ekf_slam`); [`EkfConfig::spot`] gives the values of the
//! Spot experiments (section 10, `estimation_node.py`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, check_std_dev, require_non_negative, require_positive};

/// What to do with a detection of a tag that is not in the state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnmappedLandmarks {
    /// Drop it and count it as [`RejectReason::UnknownLandmark`](super::RejectReason). The
    /// default: in every BRULE experiment the map is known in advance.
    #[default]
    Ignore,
    /// Add it to the state (up to `max_num_landmarks`), initialised from the observation with
    /// an isotropic covariance of `initial_landmark_uncertainty_m^2`, as the reference does.
    Add,
}

/// The EKF-SLAM noise model and update rules.
///
/// Process noise (docs/REFERENCE.md, "Models"): for an increment `T = old_from_new` with arc length
/// `s` (metres) over `dt` seconds, `Q = diag(a^2 s + p^2 dt, c^2 s + p^2 dt, h^2 s + hs^2 dt)`
/// in the new body frame, and each landmark gets `b^2 dt` per axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EkfConfig {
    /// `a`: along-track position noise, m per sqrt(m driven).
    pub along_track_noise_m_per_sqrt_m: f64,
    /// `c`: cross-track position noise, m per sqrt(m driven).
    pub cross_track_noise_m_per_sqrt_m: f64,
    /// `p`: position noise per sqrt(second), m per sqrt(s), on both axes.
    pub pos_noise_m_per_sqrt_s: f64,
    /// `h`: heading noise, rad per sqrt(m driven).
    pub heading_noise_rad_per_sqrt_m: f64,
    /// `hs`: heading noise, rad per sqrt(s).
    pub heading_noise_rad_per_sqrt_s: f64,
    /// `b`: landmark random-walk noise, m per sqrt(s), per axis.
    pub landmark_noise_m_per_sqrt_s: f64,
    /// Range measurement standard deviation, metres (used unless
    /// `use_observation_covariance`).
    pub range_noise_std_m: f64,
    /// Bearing measurement standard deviation, radians.
    pub bearing_noise_std_rad: f64,
    /// When true, each observation's own covariance (from perception) is used instead of
    /// `diag(range_noise_std_m^2, bearing_noise_std_rad^2)`. The reference uses the fixed values.
    pub use_observation_covariance: bool,
    /// Robot position standard deviation set when a prior map is loaded without a robot
    /// covariance, metres (reference `on_map_load_position_uncertainty_m`).
    pub on_map_load_position_uncertainty_m: f64,
    /// Robot heading standard deviation set when a prior map is loaded without a robot
    /// covariance, radians.
    pub on_map_load_heading_uncertainty_rad: f64,
    /// Standard deviation of a newly added landmark, metres (reference: 100).
    pub initial_landmark_uncertainty_m: f64,
    /// What to do with tags that are not in the state.
    pub unmapped_landmarks: UnmappedLandmarks,
    /// Largest number of landmarks the state may hold (mapped + added).
    pub max_num_landmarks: usize,
    /// Observations closer than this are skipped: the linearisation is poor there (reference:
    /// 0.1 m). Metres.
    pub min_range_m: f64,
    /// Mahalanobis gate: an observation whose squared Mahalanobis distance of the innovation
    /// exceeds this chi-square (2 dof) value is rejected and counted. `None` disables gating
    /// (the reference has none). Default 13.82 = the 0.999 quantile.
    pub gate_chi2_2dof: Option<f64>,
}

impl Default for EkfConfig {
    fn default() -> Self {
        Self {
            along_track_noise_m_per_sqrt_m: 5e-2,
            cross_track_noise_m_per_sqrt_m: 1e-9,
            pos_noise_m_per_sqrt_s: 1e-3,
            heading_noise_rad_per_sqrt_m: 1e-3,
            heading_noise_rad_per_sqrt_s: 1e-10,
            landmark_noise_m_per_sqrt_s: 1e-3,
            range_noise_std_m: 0.1,
            bearing_noise_std_rad: 0.01,
            use_observation_covariance: false,
            on_map_load_position_uncertainty_m: 1.0,
            on_map_load_heading_uncertainty_rad: 1.0,
            initial_landmark_uncertainty_m: 100.0,
            unmapped_landmarks: UnmappedLandmarks::Ignore,
            max_num_landmarks: 256,
            min_range_m: 0.1,
            gate_chi2_2dof: Some(CHI2_2DOF_0999),
        }
    }
}

/// The 0.999 quantile of the chi-square distribution with 2 degrees of freedom
/// (`-2 ln(0.001)`): the default Mahalanobis gate.
pub const CHI2_2DOF_0999: f64 = 13.815_510_557_964_274;

impl EkfConfig {
    /// The values of the authors' Spot experiments (docs/REFERENCE.md, "Robot side"): 40 landmarks,
    /// along/cross-track 0.02, time position 1e-4, heading 1e-4 per sqrt(m) and 1e-5 per
    /// sqrt(s), landmark 1e-3, range 0.1 m, bearing 0.02 rad, map load 10 m / 0.4 rad.
    pub fn spot() -> Self {
        Self {
            along_track_noise_m_per_sqrt_m: 0.02,
            cross_track_noise_m_per_sqrt_m: 0.02,
            pos_noise_m_per_sqrt_s: 1e-4,
            heading_noise_rad_per_sqrt_m: 1e-4,
            heading_noise_rad_per_sqrt_s: 1e-5,
            landmark_noise_m_per_sqrt_s: 1e-3,
            range_noise_std_m: 0.1,
            bearing_noise_std_rad: 0.02,
            on_map_load_position_uncertainty_m: 10.0,
            on_map_load_heading_uncertainty_rad: 0.4,
            max_num_landmarks: 40,
            ..Self::default()
        }
    }

    /// Checks every field; `file` is only used to name the source in the error, and field
    /// names are prefixed with `prefix` (e.g. `"ekf."`).
    pub fn validate(&self, file: &Path, prefix: &str) -> Result<(), ConfigError> {
        let f = |name: &str| format!("{prefix}{name}");
        use crate::config::ZeroStd::{MeansNoiseless, Refused};
        // Every deviation by the one rule: drift densities may be 0 (a direction that does
        // not drift); measurement noises and prior uncertainties may not.
        for (name, v, zero) in [
            (
                "along_track_noise_m_per_sqrt_m",
                self.along_track_noise_m_per_sqrt_m,
                MeansNoiseless,
            ),
            (
                "cross_track_noise_m_per_sqrt_m",
                self.cross_track_noise_m_per_sqrt_m,
                MeansNoiseless,
            ),
            (
                "pos_noise_m_per_sqrt_s",
                self.pos_noise_m_per_sqrt_s,
                MeansNoiseless,
            ),
            (
                "heading_noise_rad_per_sqrt_m",
                self.heading_noise_rad_per_sqrt_m,
                MeansNoiseless,
            ),
            (
                "heading_noise_rad_per_sqrt_s",
                self.heading_noise_rad_per_sqrt_s,
                MeansNoiseless,
            ),
            (
                "landmark_noise_m_per_sqrt_s",
                self.landmark_noise_m_per_sqrt_s,
                MeansNoiseless,
            ),
            ("range_noise_std_m", self.range_noise_std_m, Refused),
            ("bearing_noise_std_rad", self.bearing_noise_std_rad, Refused),
            (
                "on_map_load_position_uncertainty_m",
                self.on_map_load_position_uncertainty_m,
                Refused,
            ),
            (
                "on_map_load_heading_uncertainty_rad",
                self.on_map_load_heading_uncertainty_rad,
                Refused,
            ),
            (
                "initial_landmark_uncertainty_m",
                self.initial_landmark_uncertainty_m,
                Refused,
            ),
        ] {
            check_std_dev(file, &f(name), v, zero)?;
        }
        require_non_negative(file, &f("min_range_m"), self.min_range_m)?;
        if let Some(g) = self.gate_chi2_2dof {
            require_positive(file, &f("gate_chi2_2dof"), g)?;
        }
        Ok(())
    }
}

/// Timing rules of the [`Estimator`](super::Estimator) around the EKF.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// The filter's noise model.
    pub ekf: EkfConfig,
    /// Number of cameras feeding detections (camera indices are `0..num_cameras`). Spot has 5.
    pub num_cameras: usize,
    /// How long a detection may wait for the other cameras to report past its stamp before it
    /// is released anyway, seconds of data time (`now - stamp`).
    pub reorder_max_wait_s: f64,
    /// Detections older than this (`now - stamp`) are dropped and counted as stale, seconds.
    pub max_observation_age_s: f64,
    /// Keep (prior, posterior, F) of every step for [`smooth_rts`](super::smooth_rts). Costs
    /// two full covariances per step: meant for offline re-estimation.
    pub record_steps: bool,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            ekf: EkfConfig::default(),
            num_cameras: 1,
            reorder_max_wait_s: 0.5,
            max_observation_age_s: 2.0,
            record_steps: false,
        }
    }
}

impl EstimatorConfig {
    /// The Spot set-up: [`EkfConfig::spot`] and 5 cameras (frontleft, frontright, left, right,
    /// back).
    pub fn spot() -> Self {
        Self {
            ekf: EkfConfig::spot(),
            num_cameras: 5,
            ..Self::default()
        }
    }

    /// Checks every field, naming `file` and the field on error.
    pub fn validate(&self, file: &Path) -> Result<(), ConfigError> {
        self.ekf.validate(file, "ekf.")?;
        if self.num_cameras == 0 {
            return Err(ConfigError::invalid(
                file,
                "num_cameras",
                "must be at least 1",
            ));
        }
        require_non_negative(file, "reorder_max_wait_s", self.reorder_max_wait_s)?;
        require_positive(file, "max_observation_age_s", self.max_observation_age_s)?;
        if self.max_observation_age_s < self.reorder_max_wait_s {
            return Err(ConfigError::invalid(
                file,
                "max_observation_age_s",
                format!(
                    "must be at least reorder_max_wait_s ({}), got {}",
                    self.reorder_max_wait_s, self.max_observation_age_s
                ),
            ));
        }
        Ok(())
    }

    /// Loads and validates a YAML file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let cfg: Self = crate::config::load_yaml(path)?;
        cfg.validate(path)?;
        Ok(cfg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::parse_yaml;

    #[test]
    fn defaults_and_spot_preset_validate() {
        let p = Path::new("x.yaml");
        EstimatorConfig::default().validate(p).unwrap();
        EstimatorConfig::spot().validate(p).unwrap();
        assert_eq!(EkfConfig::spot().bearing_noise_std_rad, 0.02);
        assert_eq!(EkfConfig::default().along_track_noise_m_per_sqrt_m, 5e-2);
    }

    #[test]
    fn gate_default_is_the_chi_square_quantile() {
        use statrs::distribution::{ChiSquared, ContinuousCDF};
        let chi = ChiSquared::new(2.0).unwrap();
        assert!((chi.cdf(CHI2_2DOF_0999) - 0.999).abs() < 1e-9);
    }

    #[test]
    fn yaml_partial_file_overrides_and_bad_values_are_named() {
        let p = Path::new("est.yaml");
        let cfg: EstimatorConfig =
            parse_yaml("num_cameras: 3\nekf:\n  range_noise_std_m: 0.05\n", p).unwrap();
        assert_eq!(cfg.num_cameras, 3);
        assert_eq!(cfg.ekf.range_noise_std_m, 0.05);
        cfg.validate(p).unwrap();

        let bad: EstimatorConfig = parse_yaml("ekf:\n  bearing_noise_std_rad: -1\n", p).unwrap();
        let msg = bad.validate(p).unwrap_err().to_string();
        assert!(
            msg.contains("est.yaml") && msg.contains("ekf.bearing_noise_std_rad"),
            "{msg}"
        );

        let unknown = parse_yaml::<EstimatorConfig>("ekf:\n  range_noise_m: 1\n", p);
        assert!(unknown.is_err());
    }
}
