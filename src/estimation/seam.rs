//! The estimator seam: [`StateEstimator`], what the runtime's estimation stage calls whatever
//! estimator runs behind it, and its EKF-SLAM implementation on [`Estimator`].
//!
//! In: odometry readings and each frame's detections (one camera heartbeat per frame, with or
//! without detections, so the reorder buffer never waits for a camera that saw nothing).
//! Out: the estimate extrapolated to the latest odometry (what the controller must use), each
//! detection with its masked flag (for the run log), and the [`EstimatorCounts`].
//!
//! Every input is validated once, by the estimator ([`super::validate`]); the runtime only
//! builds the estimator and calls it.

use nalgebra::Matrix3;

use super::LandmarkEstimate;
use super::estimator::Estimator;
use super::validate::{EstimatorCounts, RejectReason};
use crate::sensors::{DetectionReport, EstimateReport, OdometryReading};
use crate::types::{RangeBearing, Stamp};

/// What the runtime needs from an estimator. Calls are synchronous and cheap (microseconds to
/// a millisecond); the runtime makes them from its estimation stage, one input at a time.
pub trait StateEstimator: Send {
    /// A name for logs (`ekf-slam`, `dead-reckoning`).
    fn name(&self) -> &str;
    /// Adds an odometry reading; a refusal (non-finite, stamp not increasing) is counted and
    /// returned, and the watchdog then sees no fresh odometry.
    fn push_odometry(&mut self, reading: &OdometryReading) -> Result<(), RejectReason>;
    /// Adds the detections of one frame of `camera` stamped `stamp` (also the camera's
    /// heartbeat); returns each one with its masked flag, for logging.
    fn push_detections(
        &mut self,
        camera: usize,
        stamp: Stamp,
        detections: Vec<RangeBearing>,
    ) -> Vec<DetectionReport>;
    /// Brings the estimate up to data time `now` (releases buffered detections whose time has
    /// come). Returns the normalised innovation squared (`nu^T S^-1 nu`, chi-square 2 dof for
    /// a model that fits) of every range/bearing update it made, for the consistency monitor
    /// ([`super::consistency::NisMonitor`]); none for an estimator without updates.
    fn advance(&mut self, now: Stamp) -> Vec<f64>;
    /// The current estimate, once there is one.
    fn estimate(&self) -> Option<EstimateReport>;
    /// Sets the tag ids to ignore (the reference's ignore list).
    fn set_masked(&mut self, ids: &[u32]);
    /// Counts so far.
    fn counts(&self) -> EstimatorCounts;
    /// The landmark estimates (map frame), for the run log; none for an estimator without
    /// landmarks in its state.
    fn landmarks(&self) -> Vec<LandmarkEstimate> {
        Vec::new()
    }
}

impl StateEstimator for Estimator {
    fn name(&self) -> &str {
        "ekf-slam"
    }

    fn push_odometry(&mut self, reading: &OdometryReading) -> Result<(), RejectReason> {
        self.push_odometry_reading(reading)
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
            let masked = self.is_masked(d.tag_id);
            // A refusal is counted and reported through the events of the next `advance`.
            let _ = self.push_observation(d.clone());
            reports.push(DetectionReport {
                observation: d,
                masked,
            });
        }
        // Likewise a refused heartbeat (counted as a heartbeat, not as odometry).
        let _ = self.camera_heartbeat(camera, stamp);
        reports
    }

    fn advance(&mut self, now: Stamp) -> Vec<f64> {
        // Every event is already counted in `counts()` and the runtime logs the detections it
        // pushed; what it still needs is each update's NIS.
        Estimator::advance(self, now)
            .into_iter()
            .filter_map(|e| match e {
                super::Event::Observation(super::ObservationEvent {
                    outcome: super::Outcome::Used(info),
                    ..
                }) => Some(info.mahalanobis_sq),
                _ => None,
            })
            .collect()
    }

    fn estimate(&self) -> Option<EstimateReport> {
        let e = self.current_estimate()?;
        let map_from_odom = self.map_from_odom()?;
        Some(EstimateReport {
            stamp: e.stamp,
            map_from_robot: e.map_from_robot,
            covariance_body: symmetric(e.robot_covariance),
            map_from_odom,
        })
    }

    fn set_masked(&mut self, ids: &[u32]) {
        Estimator::set_masked(self, ids.iter().copied());
    }

    fn counts(&self) -> EstimatorCounts {
        Estimator::counts(self).clone()
    }

    fn landmarks(&self) -> Vec<LandmarkEstimate> {
        Estimator::landmarks(self)
    }
}

/// `(m + m^T) / 2`: the covariance published is exactly symmetric.
pub(crate) fn symmetric(m: Matrix3<f64>) -> Matrix3<f64> {
    0.5 * (m + m.transpose())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::{EstimatorConfig, PriorMap};
    use crate::geometry::{Pose2, pose};
    use crate::types::OdometrySample;
    use nalgebra::{Matrix2, Point2};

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

    fn seam(e: Estimator) -> Box<dyn StateEstimator> {
        Box::new(e)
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
            let mut e = seam(Estimator::new(config(1), &prior).unwrap());
            e.set_masked(masked);
            for k in 0..10 {
                let t = 0.1 * k as f64;
                assert_eq!(e.push_odometry(&reading(t, Pose2::identity())), Ok(()));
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
        assert!(c.used >= 9, "{c:?}");
        assert_eq!(c.masked, 0);
        assert_eq!(c.odometry_used, 10);
        let (masked, c) = run(&[7]);
        assert!((masked.map_from_robot.translation.vector.x - 0.3).abs() < 1e-9);
        assert_eq!(c.used, 0);
        assert!(c.masked >= 9, "{c:?}");
    }

    #[test]
    fn refused_inputs_are_counted_by_kind_not_panicked_on() {
        let prior = PriorMap::independent(&[(1, Point2::new(1.0, 0.0))], 1e-3, Pose2::identity());
        let mut e = seam(Estimator::new(config(1), &prior).unwrap());
        assert_eq!(e.push_odometry(&reading(1.0, Pose2::identity())), Ok(()));
        assert_eq!(
            e.push_odometry(&reading(0.5, Pose2::identity())),
            Err(RejectReason::TimeWentBackwards)
        );
        let mut nan_cov = reading(2.0, Pose2::identity());
        nan_cov.covariance_body[(2, 2)] = f64::NAN;
        assert_eq!(e.push_odometry(&nan_cov), Err(RejectReason::NonFinite));
        let mut bad = observation(1.0, 1, f64::NAN, 0.0);
        bad.camera = 3; // overwritten with the frame's camera
        e.push_detections(0, Stamp::from_secs_f64(1.0), vec![bad]);
        e.advance(Stamp::from_secs_f64(1.0));
        // The camera's clock goes back: its heartbeat is refused, and counted as a heartbeat.
        e.push_detections(0, Stamp::from_secs_f64(0.9), Vec::new());
        let c = e.counts();
        assert_eq!(c.odometry_used, 1);
        assert_eq!(c.odometry_rejected, 2);
        assert_eq!(c.detections_rejected, 1);
        assert_eq!(c.heartbeats_rejected, 1);
        assert!(e.estimate().is_some());
    }
}
