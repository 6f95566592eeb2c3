//! Input validation: why an input was refused ([`RejectReason`]), the estimator's one counts
//! type ([`EstimatorCounts`]: per reason, and per kind of input), and the checks themselves
//! (odometry, finite values, symmetric positive-definite covariances). Every estimator (EKF-SLAM,
//! dead reckoning) validates its inputs here, once. Nothing here panics or blocks: a bad input
//! becomes a counted value.

use nalgebra::{DMatrix, Matrix2};
use serde::{Deserialize, Serialize};

use crate::geometry::Pose2;
use crate::sensors::OdometryReading;
use crate::types::{OdometrySample, Stamp};

/// Which kind of input an [`EstimatorCounts`] entry or a refusal is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InputKind {
    /// An odometry sample.
    Odometry,
    /// A camera heartbeat ("every frame up to this stamp delivered").
    Heartbeat,
    /// A range/bearing detection.
    Detection,
}

/// Why an odometry sample or a detection was not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    /// A NaN or infinite value (pose, range, bearing, covariance).
    NonFinite,
    /// A covariance that is not symmetric or not positive definite.
    BadCovariance,
    /// A negative range or one closer than `min_range_m` (linearisation is poor there).
    BadRange,
    /// A stamp not after the previous one from the same source (odometry), or a detection
    /// older than what the filter has already processed (it arrived after the reorder buffer
    /// released later detections).
    TimeWentBackwards,
    /// Older than `max_observation_age_s` when it arrived or when it would be processed.
    Stale,
    /// A camera index outside `0..num_cameras`.
    UnknownCamera,
    /// No odometry covers the detection's stamp (before the first sample, or odometry stopped
    /// for longer than the maximum age).
    NoOdometry,
    /// A tag that is not in the state, with `unmapped_landmarks: ignore` (or the state full).
    UnknownLandmark,
    /// Its innovation failed the Mahalanobis gate.
    Gated,
}

impl RejectReason {
    /// Every reason, in declaration order.
    pub const ALL: [RejectReason; 9] = [
        RejectReason::NonFinite,
        RejectReason::BadCovariance,
        RejectReason::BadRange,
        RejectReason::TimeWentBackwards,
        RejectReason::Stale,
        RejectReason::UnknownCamera,
        RejectReason::NoOdometry,
        RejectReason::UnknownLandmark,
        RejectReason::Gated,
    ];
}

impl std::fmt::Display for RejectReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = match self {
            RejectReason::NonFinite => "non-finite value",
            RejectReason::BadCovariance => "covariance not symmetric positive definite",
            RejectReason::BadRange => "range negative or below the minimum",
            RejectReason::TimeWentBackwards => "timestamp went backwards",
            RejectReason::Stale => "older than the maximum age",
            RejectReason::UnknownCamera => "unknown camera index",
            RejectReason::NoOdometry => "no odometry at its stamp",
            RejectReason::UnknownLandmark => "landmark not in the state",
            RejectReason::Gated => "failed the Mahalanobis gate",
        };
        f.write_str(s)
    }
}

/// What an estimator did with its inputs: refusals per reason (all kinds of input), and per
/// kind of input how many were used, masked or refused. The one counts type of every
/// estimator, reported in the run summary.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct EstimatorCounts {
    /// Odometry samples used.
    pub odometry_used: u64,
    /// Odometry samples refused (non-finite, stamp not increasing).
    pub odometry_rejected: u64,
    /// Camera heartbeats refused (a camera's stamps went back).
    pub heartbeats_rejected: u64,
    /// Detections refused (any reason below).
    pub detections_rejected: u64,
    pub non_finite: u64,
    pub bad_covariance: u64,
    pub bad_range: u64,
    pub time_went_backwards: u64,
    pub stale: u64,
    pub unknown_camera: u64,
    pub no_odometry: u64,
    pub unknown_landmark: u64,
    pub gated: u64,
    /// Detections of masked (ignored) landmarks: not rejected, just not used.
    pub masked: u64,
    /// Detections that updated the filter.
    pub used: u64,
    /// Detections that added a new landmark to the state.
    pub added: u64,
}

impl EstimatorCounts {
    /// Counts one refused input of kind `input` for `reason`.
    pub fn record(&mut self, input: InputKind, reason: RejectReason) {
        *self.slot(reason) += 1;
        match input {
            InputKind::Odometry => self.odometry_rejected += 1,
            InputKind::Heartbeat => self.heartbeats_rejected += 1,
            InputKind::Detection => self.detections_rejected += 1,
        }
    }

    /// The counter of `reason`.
    pub fn get(&self, reason: RejectReason) -> u64 {
        match reason {
            RejectReason::NonFinite => self.non_finite,
            RejectReason::BadCovariance => self.bad_covariance,
            RejectReason::BadRange => self.bad_range,
            RejectReason::TimeWentBackwards => self.time_went_backwards,
            RejectReason::Stale => self.stale,
            RejectReason::UnknownCamera => self.unknown_camera,
            RejectReason::NoOdometry => self.no_odometry,
            RejectReason::UnknownLandmark => self.unknown_landmark,
            RejectReason::Gated => self.gated,
        }
    }

    /// Sum over every rejection reason (masked, used and added not included).
    pub fn total_rejected(&self) -> u64 {
        RejectReason::ALL.iter().map(|r| self.get(*r)).sum()
    }

    fn slot(&mut self, reason: RejectReason) -> &mut u64 {
        match reason {
            RejectReason::NonFinite => &mut self.non_finite,
            RejectReason::BadCovariance => &mut self.bad_covariance,
            RejectReason::BadRange => &mut self.bad_range,
            RejectReason::TimeWentBackwards => &mut self.time_went_backwards,
            RejectReason::Stale => &mut self.stale,
            RejectReason::UnknownCamera => &mut self.unknown_camera,
            RejectReason::NoOdometry => &mut self.no_odometry,
            RejectReason::UnknownLandmark => &mut self.unknown_landmark,
            RejectReason::Gated => &mut self.gated,
        }
    }
}

/// The odometry rule of every estimator: a finite pose, stamped strictly after `last` (the
/// previous accepted sample). Refusals are [`RejectReason::NonFinite`] or
/// [`RejectReason::TimeWentBackwards`] (also for a repeated stamp: frozen odometry).
pub fn check_odometry_sample(
    sample: &OdometrySample,
    last: Option<Stamp>,
) -> Result<(), RejectReason> {
    if !pose_is_finite(&sample.odom_from_robot) {
        return Err(RejectReason::NonFinite);
    }
    if last.is_some_and(|t| sample.stamp <= t) {
        return Err(RejectReason::TimeWentBackwards);
    }
    Ok(())
}

/// [`check_odometry_sample`] plus the rest of a reading (covariance, twist) finite.
pub fn check_odometry(reading: &OdometryReading, last: Option<Stamp>) -> Result<(), RejectReason> {
    if !reading.is_finite() {
        return Err(RejectReason::NonFinite);
    }
    check_odometry_sample(&reading.sample, last)
}

/// Relative tolerance for the symmetry check: `|A - A^T| <= SYMMETRY_TOL * max|A|` entrywise.
pub const SYMMETRY_TOL: f64 = 1e-9;

/// Checks a 2x2 covariance: finite, symmetric (relative tolerance), positive definite.
pub fn check_covariance2(c: &Matrix2<f64>) -> Result<(), RejectReason> {
    if c.iter().any(|v| !v.is_finite()) {
        return Err(RejectReason::NonFinite);
    }
    let scale = c.amax();
    if (c[(0, 1)] - c[(1, 0)]).abs() > SYMMETRY_TOL * scale {
        return Err(RejectReason::BadCovariance);
    }
    let det = c[(0, 0)] * c[(1, 1)] - c[(0, 1)] * c[(1, 0)];
    if c[(0, 0)] > 0.0 && c[(1, 1)] > 0.0 && det > 0.0 {
        Ok(())
    } else {
        Err(RejectReason::BadCovariance)
    }
}

/// Checks a square covariance of any size: finite, symmetric (relative tolerance) and
/// positive semi-definite (`psd_tol` is the most negative eigenvalue allowed, relative to the
/// largest). Positive definiteness is not required: a prior map may pin landmarks exactly.
pub fn check_covariance(c: &DMatrix<f64>, psd_tol: f64) -> Result<(), RejectReason> {
    if !c.is_square() {
        return Err(RejectReason::BadCovariance);
    }
    if c.iter().any(|v| !v.is_finite()) {
        return Err(RejectReason::NonFinite);
    }
    let n = c.nrows();
    if n == 0 {
        return Ok(());
    }
    let scale = c.amax();
    for i in 0..n {
        for j in (i + 1)..n {
            if (c[(i, j)] - c[(j, i)]).abs() > SYMMETRY_TOL * scale.max(f64::MIN_POSITIVE) {
                return Err(RejectReason::BadCovariance);
            }
        }
    }
    let eig = c.clone().symmetric_eigen();
    let max = eig.eigenvalues.max();
    let min = eig.eigenvalues.min();
    if min < -psd_tol * max.max(f64::MIN_POSITIVE) {
        return Err(RejectReason::BadCovariance);
    }
    Ok(())
}

/// True if the pose's translation and rotation are finite.
pub(crate) fn pose_is_finite(p: &Pose2) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.re.is_finite()
        && p.rotation.im.is_finite()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn covariance2_checks_each_failure() {
        assert_eq!(
            check_covariance2(&Matrix2::new(0.01, 0.0, 0.0, 1e-4)),
            Ok(())
        );
        assert_eq!(
            check_covariance2(&Matrix2::new(f64::NAN, 0.0, 0.0, 1.0)),
            Err(RejectReason::NonFinite)
        );
        assert_eq!(
            check_covariance2(&Matrix2::new(1.0, 0.5, 0.4, 1.0)),
            Err(RejectReason::BadCovariance)
        );
        // Symmetric but indefinite.
        assert_eq!(
            check_covariance2(&Matrix2::new(1.0, 2.0, 2.0, 1.0)),
            Err(RejectReason::BadCovariance)
        );
        assert_eq!(
            check_covariance2(&Matrix2::zeros()),
            Err(RejectReason::BadCovariance)
        );
    }

    #[test]
    fn covariance_checks_symmetry_and_psd() {
        let good = DMatrix::from_row_slice(3, 3, &[2.0, 1.0, 0.0, 1.0, 2.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(check_covariance(&good, 1e-12), Ok(()));
        let indefinite =
            DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        assert_eq!(
            check_covariance(&indefinite, 1e-12),
            Err(RejectReason::BadCovariance)
        );
        let asym = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 1.0]);
        assert_eq!(
            check_covariance(&asym, 1e-12),
            Err(RejectReason::BadCovariance)
        );
        let rect = DMatrix::<f64>::zeros(2, 3);
        assert_eq!(
            check_covariance(&rect, 1e-12),
            Err(RejectReason::BadCovariance)
        );
    }

    #[test]
    fn counts_are_per_reason_and_per_kind_of_input() {
        let mut c = EstimatorCounts::default();
        c.record(InputKind::Detection, RejectReason::Gated);
        c.record(InputKind::Detection, RejectReason::Gated);
        c.record(InputKind::Detection, RejectReason::Stale);
        c.record(InputKind::Heartbeat, RejectReason::TimeWentBackwards);
        assert_eq!(c.get(RejectReason::Gated), 2);
        assert_eq!(c.get(RejectReason::Stale), 1);
        assert_eq!(c.get(RejectReason::NonFinite), 0);
        assert_eq!(c.total_rejected(), 4);
        assert_eq!(c.detections_rejected, 3);
        // A heartbeat refusal is not an odometry refusal.
        assert_eq!((c.heartbeats_rejected, c.odometry_rejected), (1, 0));
    }

    #[test]
    fn odometry_must_be_finite_and_strictly_increasing() {
        use crate::geometry::pose;
        let reading = |t: f64, x: f64| OdometryReading {
            sample: OdometrySample {
                stamp: Stamp::from_secs_f64(t),
                odom_from_robot: pose(x, 0.0, 0.0),
            },
            covariance_body: nalgebra::Matrix3::identity(),
            twist: None,
        };
        let last = Some(Stamp::from_secs_f64(1.0));
        assert_eq!(check_odometry(&reading(1.1, 0.0), last), Ok(()));
        assert_eq!(check_odometry(&reading(1.1, 0.0), None), Ok(()));
        assert_eq!(
            check_odometry(&reading(1.0, 0.0), last),
            Err(RejectReason::TimeWentBackwards)
        );
        assert_eq!(
            check_odometry(&reading(2.0, f64::NAN), last),
            Err(RejectReason::NonFinite)
        );
        let mut bad_cov = reading(2.0, 0.0);
        bad_cov.covariance_body[(0, 0)] = f64::INFINITY;
        assert_eq!(check_odometry(&bad_cov, last), Err(RejectReason::NonFinite));
        // The sample rule ignores the covariance (the EKF's process noise is its own).
        assert_eq!(check_odometry_sample(&bad_cov.sample, last), Ok(()));
    }
}
