//! Builds the estimator of a launch: EKF-SLAM ([`crate::estimation::Estimator`]) against the
//! map's landmarks, with the launch's noise preset, cameras and gate. The runtime only builds
//! it; the estimation stage drives it through [`crate::estimation::StateEstimator`].
//!
//! The odometry reading's own covariance is not used by EKF-SLAM: the filter's process noise
//! comes from its configured noise model (docs/ARCHITECTURE.md), as in the authors' estimator.

use nalgebra::Point2;

use crate::config::ConfigError;
use crate::estimation::{Estimator, EstimatorConfig, PriorMap};
use crate::geometry::Pose2;
use crate::map::Map;
use crate::model::ModelPreset;
use crate::runtime::{Launch, RuntimeError, start_covariance};

/// Mapped landmark position std used when the map gives none, metres. The simulation maps are
/// surveyed exactly; a millimetre keeps the landmark block positive definite.
pub const DEFAULT_LANDMARK_STD_M: f64 = 1e-3;

/// The estimator configuration of a launch: the launch's robot model (`model:`) as the EKF's
/// noise, over the update rules of the model's preset (the authors' Spot estimator for
/// `spot_reference`, else the simulation's), with one reorder lane per camera and the launch's
/// innovation gate.
pub fn estimator_config(launch: &Launch) -> EstimatorConfig {
    let resolved = launch.robot_model();
    let base = match resolved.preset {
        ModelPreset::SpotReference => EstimatorConfig::spot(),
        ModelPreset::Simulated | ModelPreset::PaperSimulation => EstimatorConfig::default(),
    };
    let mut config = EstimatorConfig {
        num_cameras: launch.config.cameras.len(),
        ..base
    };
    config.ekf = resolved.model.ekf_config(config.ekf);
    config.ekf.gate_chi2_2dof = launch.config.estimation.gate_chi2_2dof;
    config
}

/// The estimator's prior: the map's landmarks (with their mapped std, or
/// [`DEFAULT_LANDMARK_STD_M`]) and the launch's start pose and covariance.
pub fn prior_map(launch: &Launch, map: &Map, start: Pose2) -> PriorMap {
    let landmarks: Vec<(u32, Point2<f64>)> =
        map.landmarks().iter().map(|l| (l.id, l.position)).collect();
    let mut prior = PriorMap::independent(&landmarks, DEFAULT_LANDMARK_STD_M, start);
    for (i, l) in map.landmarks().iter().enumerate() {
        if let Some(std) = l.position_std_m {
            let var = std * std;
            prior.covariance_m2[(2 * i, 2 * i)] = var;
            prior.covariance_m2[(2 * i + 1, 2 * i + 1)] = var;
        }
    }
    prior.robot_covariance = Some(start_covariance(launch));
    prior
}

/// EKF-SLAM from `config` and `prior`; an invalid configuration or prior is an error naming
/// the launch file and its `estimation` section.
pub fn build_estimator(
    launch: &Launch,
    config: EstimatorConfig,
    prior: &PriorMap,
) -> Result<Estimator, RuntimeError> {
    Estimator::new(config, prior)
        .map_err(|e| ConfigError::invalid(&launch.file, "estimation", e.to_string()).into())
}
