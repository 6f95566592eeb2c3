//! Estimation: EKF-SLAM over the robot pose and the landmark map, fed by odometry and by
//! range/bearing detections from several cameras, with masking of landmarks known absent.
//!
//! What flows in: [`OdometrySample`](crate::types::OdometrySample)s (`odom_from_robot`),
//! [`RangeBearing`](crate::types::RangeBearing) detections from perception, camera heartbeats,
//! a [`PriorMap`] and the mask (tag ids to treat as absent). What flows out: an [`Estimate`]
//! (robot pose in the map frame with its body-frame covariance, landmark estimates, stamp) and
//! one [`Event`] per detection, masked or not, saying what was done with it, plus
//! [`EstimatorCounts`].
//!
//! Pieces, in data order:
//! - [`validate`]: [`RejectReason`], [`EstimatorCounts`], the odometry rule, covariance checks.
//! - [`reorder`]: [`ReorderBuffer`], time ordering across cameras with a bounded wait.
//! - [`ekf`]: [`EkfSlam`], the filter (predict from SE(2) increments, Joseph-form
//!   range/bearing update, gating, landmark addition).
//! - [`estimator`]: [`Estimator`], the synchronous wrapper a runtime task or a log replay drives.
//! - [`seam`]: [`StateEstimator`], the trait the runtime drives, implemented by [`Estimator`]
//!   (EKF-SLAM) and [`dead_reckoning`]'s [`DeadReckoning`] (no map).
//! - [`smoother`]: [`smooth_rts`] over steps the estimator recorded.
//! - [`presence`]: [`PresenceTracker`], whether each mapped tag is there, from detections and
//!   frames that should have seen it (for replanning on observed presence).
//! - [`consistency`]: [`NisMonitor`], whether the noise model fits the robot, from each
//!   update's normalised innovation squared (no truth needed).
//! - [`config`]: [`EkfConfig`], [`EstimatorConfig`] (reference simulation defaults, Spot preset).

pub mod config;
pub mod consistency;
pub mod dead_reckoning;
pub mod ekf;
pub mod estimator;
pub mod presence;
pub mod reorder;
pub mod seam;
pub mod smoother;
pub mod validate;

#[cfg(test)]
mod tests;

pub use config::{EkfConfig, EstimatorConfig, UnmappedLandmarks};
pub use consistency::{NisMonitor, NisStatus, NisVerdict};
pub use dead_reckoning::DeadReckoning;
pub use ekf::{
    EkfError, EkfSlam, LandmarkEstimate, PriorMap, StateSnapshot, UpdateInfo, measurement_model,
    process_noise,
};
pub use estimator::{Estimate, Estimator, EstimatorError, Event, ObservationEvent, Outcome};
pub use presence::{Declaration, PresenceParams, PresenceTag, PresenceTracker};
pub use reorder::ReorderBuffer;
pub use seam::StateEstimator;
pub use smoother::{SmoothError, SmoothingNode, smooth_rts};
pub use validate::{EstimatorCounts, InputKind, RejectReason};
