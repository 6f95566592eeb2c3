//! The estimator around the EKF: validates every input, orders detections from several
//! cameras by stamp, interpolates odometry to each detection's stamp, applies masking, and
//! reports what happened to every detection.
//!
//! Synchronous and non-blocking: the runtime's estimation stage calls it through the
//! [`StateEstimator`](super::StateEstimator) seam (push an input, then [`Estimator::advance`]
//! to the current time, after every input). An offline replay calls [`Estimator::push_odometry`],
//! [`Estimator::push_observation`] and [`Estimator::camera_heartbeat`] in log order and
//! [`Estimator::flush`] at the end.
//!
//! Time: the filter's state is valid at [`Estimator::filter_stamp`]. It only moves forward, to
//! the latest time at which every detection has been seen (the reorder horizon) and odometry
//! exists. The first odometry sample fixes the time of the prior pose.

use std::collections::{BTreeSet, VecDeque};
use std::path::Path;

use nalgebra::{Matrix3, Vector2};
use serde::{Deserialize, Serialize};

use super::config::EstimatorConfig;
use super::ekf::{EkfError, EkfSlam, LandmarkEstimate, PriorMap, StateSnapshot, UpdateInfo};
use super::reorder::ReorderBuffer;
use super::smoother::SmoothingNode;
use super::validate::{
    EstimatorCounts, InputKind, RejectReason, check_covariance2, check_odometry,
    check_odometry_sample,
};
use crate::config::ConfigError;
use crate::geometry::{Pose2, adjoint, exp, log};
use crate::sensors::OdometryReading;
use crate::types::{OdometrySample, RangeBearing, Stamp};

/// Errors constructing an estimator.
#[derive(Debug, thiserror::Error)]
pub enum EstimatorError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The prior map is invalid.
    #[error(transparent)]
    Prior(#[from] EkfError),
}

/// What became of one detection.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// It updated the filter.
    Used(UpdateInfo),
    /// Its landmark is masked: not used (the paper's "known absent").
    Masked,
    /// It was refused.
    Rejected(RejectReason),
}

/// Every detection, masked or not, used or not, for logging.
#[derive(Clone, Debug, PartialEq)]
pub struct ObservationEvent {
    /// The detection as it arrived.
    pub observation: RangeBearing,
    /// True if its tag was on the mask list when it was handled.
    pub masked: bool,
    /// What the estimator did with it.
    pub outcome: Outcome,
}

/// What the estimator reports from [`Estimator::advance`].
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A detection was handled (or refused on arrival).
    Observation(ObservationEvent),
    /// An odometry sample or camera heartbeat was refused.
    InputRejected {
        /// Its stamp.
        stamp: Stamp,
        /// Which kind of input.
        input: InputKind,
        /// Why.
        reason: RejectReason,
    },
}

/// The filter's belief at one time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// Time of validity.
    pub stamp: Stamp,
    /// Robot pose in the map frame.
    pub map_from_robot: Pose2,
    /// Robot covariance, body frame `(x_m, y_m, theta_rad)` (right perturbation).
    pub robot_covariance: Matrix3<f64>,
    /// Every landmark in the state.
    pub landmarks: Vec<LandmarkEstimate>,
}

impl Estimate {
    /// The 2x2 covariance of the robot position in the map frame (`R Sigma_xy R^T`), m^2.
    pub fn position_covariance_map(&self) -> nalgebra::Matrix2<f64> {
        let r = self
            .map_from_robot
            .rotation
            .to_rotation_matrix()
            .into_inner();
        let c = self.robot_covariance.fixed_view::<2, 2>(0, 0).into_owned();
        r * c * r.transpose()
    }
}

/// EKF-SLAM with input validation, cross-camera time ordering, odometry interpolation and
/// masking. See the module doc.
#[derive(Debug)]
pub struct Estimator {
    config: EstimatorConfig,
    ekf: EkfSlam,
    reorder: ReorderBuffer<RangeBearing>,
    /// Odometry samples from the one at or before `filter_stamp` onwards, in stamp order.
    odometry: VecDeque<OdometrySample>,
    first_odometry: Option<Stamp>,
    /// Time of the EKF state and the odometry pose there (`None` before the first sample).
    filter: Option<(Stamp, Pose2)>,
    masked: BTreeSet<u32>,
    counts: EstimatorCounts,
    now: Option<Stamp>,
    events: Vec<Event>,
    records: Vec<SmoothingNode>,
}

impl Estimator {
    /// An estimator starting from `prior`. The config is validated.
    pub fn new(config: EstimatorConfig, prior: &PriorMap) -> Result<Self, EstimatorError> {
        config.validate(Path::new("<estimator config>"))?;
        let ekf = EkfSlam::from_prior(config.ekf.clone(), prior)?;
        Ok(Self {
            reorder: ReorderBuffer::new(config.num_cameras, config.reorder_max_wait_s),
            config,
            ekf,
            odometry: VecDeque::new(),
            first_odometry: None,
            filter: None,
            masked: BTreeSet::new(),
            counts: EstimatorCounts::default(),
            now: None,
            events: Vec::new(),
            records: Vec::new(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// The filter itself (read only).
    pub fn ekf(&self) -> &EkfSlam {
        &self.ekf
    }

    /// Counters of refused, masked, used and added inputs since construction.
    pub fn counts(&self) -> &EstimatorCounts {
        &self.counts
    }

    /// Time of validity of the filter state, once odometry has started.
    pub fn filter_stamp(&self) -> Option<Stamp> {
        self.filter.map(|f| f.0)
    }

    /// Number of detections waiting in the reorder buffer.
    pub fn pending_observations(&self) -> usize {
        self.reorder.len()
    }

    /// Replaces the set of masked tag ids (treated as absent: their detections are reported
    /// but not used). Applies to detections handled from now on, including buffered ones.
    pub fn set_masked(&mut self, tag_ids: impl IntoIterator<Item = u32>) {
        self.masked = tag_ids.into_iter().collect();
    }

    /// The masked tag ids.
    pub fn masked(&self) -> &BTreeSet<u32> {
        &self.masked
    }

    /// True if detections of `tag_id` are ignored (the one masking rule).
    pub fn is_masked(&self, tag_id: u32) -> bool {
        self.masked.contains(&tag_id)
    }

    /// Adds an odometry sample. Refused (and counted) if non-finite or not strictly after
    /// the previous sample.
    pub fn push_odometry(&mut self, sample: OdometrySample) -> Result<(), RejectReason> {
        let result = check_odometry_sample(&sample, self.last_odometry_stamp());
        self.take_odometry(sample, result)
    }

    /// Adds an odometry reading as the runtime receives it: [`push_odometry`](Self::push_odometry)
    /// with the whole reading (covariance, twist) checked finite as well.
    pub fn push_odometry_reading(&mut self, reading: &OdometryReading) -> Result<(), RejectReason> {
        let result = check_odometry(reading, self.last_odometry_stamp());
        self.take_odometry(reading.sample.clone(), result)
    }

    fn last_odometry_stamp(&self) -> Option<Stamp> {
        self.odometry.back().map(|o| o.stamp)
    }

    /// Stores a sample that passed validation (`result`), or counts and reports its refusal.
    fn take_odometry(
        &mut self,
        sample: OdometrySample,
        result: Result<(), RejectReason>,
    ) -> Result<(), RejectReason> {
        match result {
            Ok(()) => {
                self.counts.odometry_used += 1;
                if self.filter.is_none() {
                    self.filter = Some((sample.stamp, sample.odom_from_robot));
                    self.first_odometry = Some(sample.stamp);
                    if self.config.record_steps {
                        let snap = self.ekf.snapshot();
                        self.records.push(SmoothingNode {
                            stamp: sample.stamp,
                            f_from_previous: Matrix3::identity(),
                            prior: snap.clone(),
                            posterior: snap,
                        });
                    }
                }
                self.odometry.push_back(sample);
            }
            Err(reason) => {
                self.counts.record(InputKind::Odometry, reason);
                self.events.push(Event::InputRejected {
                    stamp: sample.stamp,
                    input: InputKind::Odometry,
                    reason,
                });
            }
        }
        result
    }

    /// Adds a detection. It is validated now (finite values, symmetric positive-definite
    /// covariance, known camera, not stale, not older than the filter) and otherwise held
    /// until it can be processed in stamp order. A refusal is counted, reported in the next
    /// [`advance`](Self::advance)'s events, and returned.
    pub fn push_observation(&mut self, obs: RangeBearing) -> Result<(), RejectReason> {
        let result = self.check_observation(&obs);
        let result = match result {
            Ok(()) => self.reorder.push(obs.camera, obs.stamp, obs.clone()),
            Err(e) => Err(e),
        };
        if let Err(reason) = result {
            self.reject(obs, reason);
        }
        result
    }

    fn check_observation(&self, obs: &RangeBearing) -> Result<(), RejectReason> {
        if obs.camera >= self.config.num_cameras {
            return Err(RejectReason::UnknownCamera);
        }
        if !(obs.range_m.is_finite() && obs.bearing_rad.is_finite()) {
            return Err(RejectReason::NonFinite);
        }
        check_covariance2(&obs.covariance)?;
        if obs.range_m < self.config.ekf.min_range_m || obs.range_m <= 0.0 {
            return Err(RejectReason::BadRange);
        }
        if self.is_stale(obs.stamp) {
            return Err(RejectReason::Stale);
        }
        if let Some((t, _)) = self.filter
            && obs.stamp < t
        {
            return Err(self.too_old_reason(obs.stamp));
        }
        Ok(())
    }

    fn too_old_reason(&self, stamp: Stamp) -> RejectReason {
        if self.first_odometry.is_none_or(|f| stamp < f) {
            RejectReason::NoOdometry
        } else {
            RejectReason::TimeWentBackwards
        }
    }

    fn is_stale(&self, stamp: Stamp) -> bool {
        self.now
            .is_some_and(|now| now.seconds_since(stamp) > self.config.max_observation_age_s)
    }

    fn reject(&mut self, obs: RangeBearing, reason: RejectReason) {
        self.counts.record(InputKind::Detection, reason);
        let masked = self.is_masked(obs.tag_id);
        self.events.push(Event::Observation(ObservationEvent {
            observation: obs,
            masked,
            outcome: Outcome::Rejected(reason),
        }));
    }

    /// `camera` has delivered every frame stamped at or before `stamp` (call after each frame,
    /// with or without detections).
    pub fn camera_heartbeat(&mut self, camera: usize, stamp: Stamp) -> Result<(), RejectReason> {
        let r = self.reorder.heartbeat(camera, stamp);
        if let Err(reason) = r {
            self.counts.record(InputKind::Heartbeat, reason);
            self.events.push(Event::InputRejected {
                stamp,
                input: InputKind::Heartbeat,
                reason,
            });
        }
        r
    }

    /// Processes every detection that is ready at data time `now`, in stamp order: predicts
    /// the filter to its stamp through the odometry, then updates (or reports it masked or
    /// rejected). Then predicts the filter up to the reorder horizon (as far as odometry
    /// goes). Returns the events since the previous call. Never blocks.
    pub fn advance(&mut self, now: Stamp) -> Vec<Event> {
        let now = self.now.map_or(now, |n| n.max(now));
        self.now = Some(now);
        let horizon = self.reorder.horizon(now);
        self.process_until(horizon);
        std::mem::take(&mut self.events)
    }

    /// Processes everything still buffered as if every camera had reported (end of a log):
    /// detections that odometry covers are used, the rest are refused with `NoOdometry`.
    pub fn flush(&mut self) -> Vec<Event> {
        self.process_until(Stamp { nanos: i64::MAX });
        while let Some((_, obs)) = self.reorder.pop_oldest() {
            self.reject(obs, RejectReason::NoOdometry);
        }
        std::mem::take(&mut self.events)
    }

    fn process_until(&mut self, horizon: Stamp) {
        while let Some(s) = self.reorder.peek_stamp() {
            if s > horizon {
                break;
            }
            let latest_odom = self.odometry.back().map(|o| o.stamp);
            if self.is_stale(s) {
                if let Some((_, obs)) = self.reorder.pop_oldest() {
                    self.reject(obs, RejectReason::Stale);
                }
                continue;
            }
            match (self.filter, latest_odom) {
                (Some((t, _)), _) if s < t => {
                    let reason = self.too_old_reason(s);
                    if let Some((_, obs)) = self.reorder.pop_oldest() {
                        self.reject(obs, reason);
                    }
                    continue;
                }
                (Some(_), Some(l)) if s <= l => {}
                // Odometry has not reached this stamp yet: wait (until it goes stale).
                _ => break,
            }
            let Some((_, obs)) = self.reorder.pop_oldest() else {
                break;
            };
            if self.is_masked(obs.tag_id) {
                self.counts.masked += 1;
                self.events.push(Event::Observation(ObservationEvent {
                    observation: obs,
                    masked: true,
                    outcome: Outcome::Masked,
                }));
                continue;
            }
            self.predict_to(s);
            match self.ekf.update(&obs) {
                Ok(info) => {
                    self.counts.used += 1;
                    if info.added {
                        self.counts.added += 1;
                    }
                    self.events.push(Event::Observation(ObservationEvent {
                        observation: obs,
                        masked: false,
                        outcome: Outcome::Used(info),
                    }));
                }
                Err(reason) => self.reject(obs, reason),
            }
        }
        // Move the filter forward to what is final: the horizon, or the next held detection
        // if it is waiting for odometry, as far as odometry goes.
        let mut target = horizon;
        if let Some(s) = self.reorder.peek_stamp() {
            target = target.min(s);
        }
        if let Some(l) = self.odometry.back().map(|o| o.stamp) {
            target = target.min(l);
            self.predict_to(target);
        }
        self.prune_odometry();
    }

    /// Odometry pose at `stamp`, interpolated on SE(2) between the bracketing samples.
    fn odometry_at(&self, stamp: Stamp) -> Option<Pose2> {
        let after = self.odometry.iter().position(|o| o.stamp >= stamp)?;
        let b = self.odometry.get(after)?;
        if b.stamp == stamp || after == 0 {
            return (b.stamp == stamp).then_some(b.odom_from_robot);
        }
        let a = self.odometry.get(after - 1)?;
        let alpha = stamp.seconds_since(a.stamp) / b.stamp.seconds_since(a.stamp);
        let delta = log(&(a.odom_from_robot.inverse() * b.odom_from_robot));
        Some(a.odom_from_robot * exp(&(delta * alpha)))
    }

    /// Predicts the filter from its stamp to `stamp` through every odometry sample between.
    fn predict_to(&mut self, stamp: Stamp) {
        let Some((mut t, mut odom_t)) = self.filter else {
            return;
        };
        if stamp <= t {
            return;
        }
        let waypoints: Vec<(Stamp, Pose2)> = self
            .odometry
            .iter()
            .filter(|o| o.stamp > t && o.stamp < stamp)
            .map(|o| (o.stamp, o.odom_from_robot))
            .chain(self.odometry_at(stamp).map(|p| (stamp, p)))
            .collect();
        for (s, odom_s) in waypoints {
            let increment = odom_t.inverse() * odom_s;
            let dt = s.seconds_since(t);
            if self.config.record_steps
                && let Some(last) = self.records.last_mut()
            {
                last.posterior = self.ekf.snapshot();
            }
            match self.ekf.predict(&increment, dt) {
                Ok(f) => {
                    if self.config.record_steps {
                        let snap = self.ekf.snapshot();
                        self.records.push(SmoothingNode {
                            stamp: s,
                            f_from_previous: f,
                            prior: snap.clone(),
                            posterior: snap,
                        });
                    }
                }
                Err(reason) => {
                    // Unreachable for validated odometry; counted rather than lost silently.
                    self.counts.record(InputKind::Odometry, reason);
                    self.events.push(Event::InputRejected {
                        stamp: s,
                        input: InputKind::Odometry,
                        reason,
                    });
                }
            }
            t = s;
            odom_t = odom_s;
        }
        self.filter = Some((t, odom_t));
    }

    /// Drops odometry samples no longer needed (all but the last one at or before the filter).
    fn prune_odometry(&mut self) {
        let Some((t, _)) = self.filter else { return };
        while self.odometry.len() >= 2 && self.odometry.get(1).is_some_and(|o| o.stamp <= t) {
            self.odometry.pop_front();
        }
    }

    /// The belief at [`filter_stamp`](Self::filter_stamp); `None` before the first odometry.
    pub fn estimate(&self) -> Option<Estimate> {
        let (stamp, _) = self.filter?;
        Some(Estimate {
            stamp,
            map_from_robot: self.ekf.map_from_robot(),
            robot_covariance: self.ekf.robot_covariance(),
            landmarks: self.ekf.landmarks(),
        })
    }

    /// The belief extrapolated with odometry to the latest odometry sample (robot only; the
    /// filter is not changed): what a controller should use between filter steps.
    pub fn current_estimate(&self) -> Option<Estimate> {
        let mut e = self.estimate()?;
        let (_, odom_t) = self.filter?;
        let latest = self.odometry.back()?;
        if latest.stamp <= e.stamp {
            return Some(e);
        }
        let increment = odom_t.inverse() * latest.odom_from_robot;
        let f = adjoint(&increment.inverse());
        let q = super::ekf::process_noise(
            &self.config.ekf,
            &increment,
            latest.stamp.seconds_since(e.stamp),
        );
        e.robot_covariance = f * e.robot_covariance * f.transpose() + q;
        e.map_from_robot *= increment;
        e.stamp = latest.stamp;
        Some(e)
    }

    /// `map_from_odom` at the filter stamp (for publishing the `map -> odom` transform).
    pub fn map_from_odom(&self) -> Option<Pose2> {
        let (_, odom_t) = self.filter?;
        Some(self.ekf.map_from_robot() * odom_t.inverse())
    }

    /// The recorded steps (with `record_steps`), the last posterior brought up to date; the
    /// input of [`smooth_rts`](super::smooth_rts).
    pub fn recorded_steps(&self) -> Vec<SmoothingNode> {
        let mut out = self.records.clone();
        if let Some(last) = out.last_mut() {
            last.posterior = self.ekf.snapshot();
        }
        out
    }

    /// A landmark's estimate, if it is in the state.
    pub fn landmark(&self, tag_id: u32) -> Option<LandmarkEstimate> {
        self.ekf.landmark(tag_id)
    }

    /// Every landmark's estimate, in state order.
    pub fn landmarks(&self) -> Vec<LandmarkEstimate> {
        self.ekf.landmarks()
    }

    /// The robot position mean in the map frame (convenience).
    pub fn position_m(&self) -> Vector2<f64> {
        self.ekf.map_from_robot().translation.vector
    }

    /// A copy of the full state (mean and covariance).
    pub fn snapshot(&self) -> StateSnapshot {
        self.ekf.snapshot()
    }
}
