//! Beliefs over the robot pose and how they move along roadmap edges: planning models,
//! scattering-matrix transfer functions (Redheffer star product), edge simulation and its
//! cache, uncertainty metrics, and BRULE's Gaussian mixture over landmark configurations.
//!
//! In: models, landmark positions, an LEPD and roadmap edge geometry. Out: beliefs and their
//! sizes, for the search in [`crate::planning`]. Pure math: no I/O, no time.

pub mod edge;
pub mod metric;
pub mod mixture;
pub mod models;
pub mod scattering;

pub use edge::{
    EdgeCache, EdgeQuery, EdgeSimulation, iterative_ekf_edge, landmarks_near_segment, simulate_edge,
};
pub use metric::{MetricError, SizeLowerBound, UncertaintyMetric};
pub use mixture::{Component, EdgeLandmarks, MixtureBelief, MixtureError, SizeBelow};
pub use models::{FieldOfView, ModelError, PlanningModels};
pub use scattering::Scattering;

use nalgebra::Matrix3;

use crate::geometry::Pose2;

/// A single Gaussian belief: mean pose and its covariance in the robot body frame (right
/// perturbation, (x_m, y_m, theta_rad)). The plain BRM's belief.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GaussianBelief {
    /// Mean pose, world frame.
    pub world_from_robot: Pose2,
    /// Covariance in the robot body frame.
    pub cov_in_robot: Matrix3<f64>,
}
