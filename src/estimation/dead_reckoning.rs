//! Dead reckoning behind the [`StateEstimator`] seam: the start prior carried along by
//! odometry, for a robot with no map to localise against (and the tests of the runtime).

use nalgebra::Matrix3;

use super::seam::{StateEstimator, symmetric};
use super::validate::{EstimatorCounts, InputKind, RejectReason, check_odometry};
use crate::geometry::{Pose2, adjoint};
use crate::sensors::{DetectionReport, EstimateReport, OdometryReading};
use crate::types::{RangeBearing, Stamp};
use std::collections::BTreeSet;

/// Dead reckoning: the start prior carried along by odometry. The map frame is anchored at
/// the first reading (`map_from_odom = start * odom_from_robot(first)^-1`); the covariance is
/// the start covariance transported by the odometry increment plus the odometry's own
/// covariance (first order, exact for independent right perturbations). Detections are passed
/// on for logging but not used.
#[derive(Clone, Debug)]
pub struct DeadReckoning {
    map_from_robot_start: Pose2,
    start_covariance: Matrix3<f64>,
    first: Option<OdometryReading>,
    latest: Option<(Stamp, Pose2, Matrix3<f64>, Pose2)>,
    masked: BTreeSet<u32>,
    counts: EstimatorCounts,
}

impl DeadReckoning {
    /// Starts at `map_from_robot_start` with body-frame covariance `start_covariance`.
    pub fn new(map_from_robot_start: Pose2, start_covariance: Matrix3<f64>) -> Self {
        Self {
            map_from_robot_start,
            start_covariance,
            first: None,
            latest: None,
            masked: BTreeSet::new(),
            counts: EstimatorCounts::default(),
        }
    }
}

impl StateEstimator for DeadReckoning {
    fn name(&self) -> &str {
        "dead-reckoning"
    }
    fn push_odometry(&mut self, r: &OdometryReading) -> Result<(), RejectReason> {
        if let Err(reason) = check_odometry(r, self.latest.map(|(t, ..)| t)) {
            self.counts.record(InputKind::Odometry, reason);
            return Err(reason);
        }
        let first = self.first.get_or_insert_with(|| r.clone());
        let map_from_odom = self.map_from_robot_start * first.sample.odom_from_robot.inverse();
        let first_from_now = first.sample.odom_from_robot.inverse() * r.sample.odom_from_robot;
        let f = adjoint(&first_from_now.inverse());
        // The odometry covariance accumulated since the first reading, to first order.
        let g = adjoint(&first_from_now.inverse());
        let odo_cov = r.covariance_body - g * first.covariance_body * g.transpose();
        let cov = f * self.start_covariance * f.transpose() + odo_cov;
        let cov = symmetric(cov);
        self.latest = Some((
            r.sample.stamp,
            map_from_odom * r.sample.odom_from_robot,
            cov,
            map_from_odom,
        ));
        self.counts.odometry_used += 1;
        Ok(())
    }
    fn push_detections(
        &mut self,
        _camera: usize,
        _stamp: Stamp,
        detections: Vec<RangeBearing>,
    ) -> Vec<DetectionReport> {
        detections
            .into_iter()
            .map(|o| {
                let masked = self.masked.contains(&o.tag_id);
                if masked {
                    self.counts.masked += 1;
                }
                DetectionReport {
                    observation: o,
                    masked,
                }
            })
            .collect()
    }
    fn advance(&mut self, _now: Stamp) -> Vec<f64> {
        Vec::new()
    }
    fn estimate(&self) -> Option<EstimateReport> {
        self.latest
            .map(|(stamp, pose, cov, map_from_odom)| EstimateReport {
                stamp,
                map_from_robot: pose,
                covariance_body: cov,
                map_from_odom,
            })
    }
    fn set_masked(&mut self, ids: &[u32]) {
        self.masked = ids.iter().copied().collect();
    }
    fn counts(&self) -> EstimatorCounts {
        self.counts.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose;
    use crate::types::OdometrySample;

    fn reading(t: f64, p: Pose2, cov: Matrix3<f64>) -> OdometryReading {
        OdometryReading {
            sample: OdometrySample {
                stamp: Stamp::from_secs_f64(t),
                odom_from_robot: p,
            },
            covariance_body: cov,
            twist: None,
        }
    }

    #[test]
    fn dead_reckoning_anchors_the_map_at_the_start_and_transports_the_covariance() {
        let start = pose(-1.0, -1.0, std::f64::consts::FRAC_PI_2);
        let c0 = Matrix3::from_diagonal(&nalgebra::Vector3::new(0.01, 0.01, 0.0025));
        let mut d = DeadReckoning::new(start, c0);
        assert!(d.estimate().is_none());
        // Odometry starts somewhere arbitrary in its own frame.
        let o0 = pose(5.0, 2.0, 0.3);
        assert_eq!(d.push_odometry(&reading(0.0, o0, Matrix3::zeros())), Ok(()));
        let e = d.estimate().unwrap();
        assert!((e.map_from_robot.translation.vector - start.translation.vector).norm() < 1e-12);
        // Drive 2 m forward in the body frame: the map pose moves 2 m along +y.
        let inc = pose(2.0, 0.0, 0.0);
        let q = Matrix3::from_diagonal(&nalgebra::Vector3::new(0.004, 0.001, 0.0001));
        assert_eq!(d.push_odometry(&reading(1.0, o0 * inc, q)), Ok(()));
        let e = d.estimate().unwrap();
        assert!(
            (e.map_from_robot.translation.vector - nalgebra::Vector2::new(-1.0, 1.0)).norm()
                < 1e-12
        );
        // Heading uncertainty 0.05 rad over 2 m adds 2^2 * 0.0025 of lateral variance.
        let expected_yy = 0.01 + 4.0 * 0.0025 + 0.001;
        assert!(
            (e.covariance_body[(1, 1)] - expected_yy).abs() < 1e-12,
            "{}",
            e.covariance_body
        );
        // Repeated stamps and NaN are refused, by the one odometry rule.
        assert_eq!(
            d.push_odometry(&reading(1.0, o0, q)),
            Err(RejectReason::TimeWentBackwards)
        );
        let mut nan = reading(2.0, o0, q);
        nan.sample.odom_from_robot.translation.vector.x = f64::NAN;
        assert_eq!(d.push_odometry(&nan), Err(RejectReason::NonFinite));
        assert_eq!(d.counts().odometry_rejected, 2);
    }
}
