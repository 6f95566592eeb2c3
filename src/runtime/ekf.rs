//! EKF-SLAM behind the runtime's [`StateEstimator`] seam: [`crate::estimation::Estimator`]
//! (validation, cross-camera reordering, masking, Joseph-form updates) adapted to the calls
//! the pipeline makes.
//!
//! In: odometry readings and each frame's detections (one camera heartbeat per frame, with or
//! without detections, so the reorder buffer never waits for a camera that saw nothing).
//! Out: the estimate extrapolated to the latest odometry (what the controller must use), and
//! counts of every used, masked and refused input, taken from the estimator's events so that
//! each input is counted exactly once.
//!
//! The odometry reading's own covariance is not used: the filter's process noise comes from
//! its configured noise model (reference section 1), as in the authors' estimator.

use std::path::Path;

use nalgebra::{Matrix3, Point2};

use crate::config::ConfigError;
use crate::estimation::{Estimator, EstimatorConfig, Event, Outcome, PriorMap};
use crate::geometry::Pose2;
use crate::map::Map;
use crate::runtime::estimator::{EstimatorCounts, StateEstimator};
use crate::runtime::{Launch, RuntimeError, start_covariance};
use crate::sensors::{DetectionReport, EstimateReport, OdometryReading};
use crate::types::{RangeBearing, Stamp};

/// Mapped landmark position std used when the map gives none, metres. The simulation maps are
/// surveyed exactly; a millimetre keeps the landmark block positive definite.
pub const DEFAULT_LANDMARK_STD_M: f64 = 1e-3;

/// The estimator configuration of a launch: the Spot noise preset (reference section 10) when
/// `estimation.spot_noise`, else the simulation defaults, with one reorder lane per camera and
/// the launch's innovation gate.
pub fn estimator_config(launch: &Launch) -> EstimatorConfig {
    let base = if launch.config.estimation.spot_noise {
        EstimatorConfig::spot()
    } else {
        EstimatorConfig::default()
    };
    let mut config = EstimatorConfig {
        num_cameras: launch.config.cameras.len(),
        ..base
    };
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

/// [`Estimator`] as a [`StateEstimator`].
#[derive(Debug)]
pub struct EkfEstimator {
    inner: Estimator,
    counts: EstimatorCounts,
}

impl EkfEstimator {
    /// A filter from `config` and `prior`; `file` names the launch config in errors.
    pub fn new(
        config: EstimatorConfig,
        prior: &PriorMap,
        file: &Path,
    ) -> Result<Self, RuntimeError> {
        let inner = Estimator::new(config, prior)
            .map_err(|e| ConfigError::invalid(file, "estimation", e.to_string()))?;
        Ok(Self {
            inner,
            counts: EstimatorCounts::default(),
        })
    }

    /// The wrapped estimator (landmark estimates, recorded steps).
    pub fn inner(&self) -> &Estimator {
        &self.inner
    }

    fn count(&mut self, events: Vec<Event>) {
        for e in events {
            match e {
                Event::Observation(o) => match o.outcome {
                    Outcome::Used(_) => self.counts.detections_used += 1,
                    Outcome::Masked => self.counts.detections_masked += 1,
                    Outcome::Rejected(_) => self.counts.detections_rejected += 1,
                },
                // Odometry refusals and heartbeats out of order (a camera's clock went back).
                Event::InputRejected { .. } => self.counts.odometry_rejected += 1,
            }
        }
    }
}

impl StateEstimator for EkfEstimator {
    fn name(&self) -> &str {
        "ekf-slam"
    }

    fn push_odometry(&mut self, reading: &OdometryReading) {
        if self.inner.push_odometry(reading.sample.clone()).is_ok() {
            self.counts.odometry_used += 1;
        }
        // A refusal is reported (and counted) through the next `advance`'s events.
    }

    fn push_detections(
        &mut self,
        camera: usize,
        stamp: Stamp,
        detections: Vec<RangeBearing>,
    ) -> Vec<DetectionReport> {
        let mut reports = Vec::with_capacity(detections.len());
        for mut d in detections {
            d.camera = camera;
            let masked = self.inner.masked().contains(&d.tag_id);
            // Refusals are reported through the events of the next `advance`.
            let _ = self.inner.push_observation(d.clone());
            reports.push(DetectionReport {
                observation: d,
                masked,
            });
        }
        let _ = self.inner.camera_heartbeat(camera, stamp);
        reports
    }

    fn advance(&mut self, now: Stamp) {
        let events = self.inner.advance(now);
        self.count(events);
    }

    fn estimate(&self) -> Option<EstimateReport> {
        let e = self.inner.current_estimate()?;
        let map_from_odom = self.inner.map_from_odom()?;
        Some(EstimateReport {
            stamp: e.stamp,
            map_from_robot: e.map_from_robot,
            covariance_body: symmetric(e.robot_covariance),
            map_from_odom,
        })
    }

    fn set_masked(&mut self, ids: &[u32]) {
        self.inner.set_masked(ids.iter().copied());
    }

    fn counts(&self) -> EstimatorCounts {
        self.counts.clone()
    }
}

fn symmetric(m: Matrix3<f64>) -> Matrix3<f64> {
    0.5 * (m + m.transpose())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose;
    use crate::types::OdometrySample;
    use nalgebra::Matrix2;

    fn config(cameras: usize) -> EstimatorConfig {
        EstimatorConfig {
            num_cameras: cameras,
            ..EstimatorConfig::default()
        }
    }

    fn reading(t: f64, p: Pose2) -> OdometryReading {
        OdometryReading {
            sample: OdometrySample {
                stamp: Stamp::from_secs_f64(t),
                odom_from_robot: p,
            },
            covariance_body: Matrix3::identity() * 1e-4,
            twist: None,
        }
    }

    fn observation(t: f64, tag_id: u32, range_m: f64, bearing_rad: f64) -> RangeBearing {
        RangeBearing {
            stamp: Stamp::from_secs_f64(t),
            camera: 0,
            tag_id,
            range_m,
            bearing_rad,
            covariance: Matrix2::from_diagonal(&nalgebra::Vector2::new(0.01, 1e-4)),
        }
    }

    /// A landmark seen from a start pose off by 0.3 m pulls the estimate to the truth; the
    /// same detection of a masked tag leaves dead reckoning alone; each is counted once.
    #[test]
    fn detections_correct_the_pose_unless_masked_and_are_counted_once() {
        let truth = pose(0.0, 0.0, 0.0);
        let believed = pose(0.3, 0.0, 0.0);
        let tag = Point2::new(2.0, 0.0);
        let run = |masked: &[u32]| {
            let mut prior = PriorMap::independent(&[(7, tag)], 1e-3, believed);
            prior.robot_covariance = Some(Matrix3::from_diagonal(&nalgebra::Vector3::new(
                0.25, 0.25, 1e-4,
            )));
            let mut e = EkfEstimator::new(config(1), &prior, Path::new("test.yaml")).unwrap();
            e.set_masked(masked);
            for k in 0..10 {
                let t = 0.1 * k as f64;
                e.push_odometry(&reading(t, Pose2::identity()));
                let range = (tag - Point2::from(truth.translation.vector)).norm();
                let reports = e.push_detections(0, Stamp::from_secs_f64(t), {
                    vec![observation(t, 7, range, 0.0)]
                });
                assert_eq!(reports.len(), 1);
                assert_eq!(reports[0].masked, !masked.is_empty());
                e.advance(Stamp::from_secs_f64(t));
            }
            (e.estimate().unwrap(), e.counts())
        };
        let (used, c) = run(&[]);
        assert!(
            used.map_from_robot.translation.vector.x.abs() < 0.05,
            "{}",
            used.map_from_robot.translation.vector
        );
        assert!(c.detections_used >= 9, "{c:?}");
        assert_eq!(c.detections_masked, 0);
        assert_eq!(c.odometry_used, 10);
        let (masked, c) = run(&[7]);
        assert!((masked.map_from_robot.translation.vector.x - 0.3).abs() < 1e-9);
        assert_eq!(c.detections_used, 0);
        assert!(c.detections_masked >= 9, "{c:?}");
    }

    #[test]
    fn refused_odometry_and_detections_are_counted_not_panicked_on() {
        let prior = PriorMap::independent(&[(1, Point2::new(1.0, 0.0))], 1e-3, Pose2::identity());
        let mut e = EkfEstimator::new(config(1), &prior, Path::new("test.yaml")).unwrap();
        e.push_odometry(&reading(1.0, Pose2::identity()));
        e.push_odometry(&reading(0.5, Pose2::identity()));
        let mut bad = observation(1.0, 1, f64::NAN, 0.0);
        bad.camera = 3; // overwritten with the frame's camera
        e.push_detections(0, Stamp::from_secs_f64(1.0), vec![bad]);
        e.advance(Stamp::from_secs_f64(1.0));
        let c = e.counts();
        assert_eq!(c.odometry_used, 1);
        assert_eq!(c.odometry_rejected, 1);
        assert_eq!(c.detections_rejected, 1);
        assert!(e.estimate().is_some());
    }
}
