//! Presence inference: is a mapped tag on the wall? Decided online from what the cameras
//! report, so that the planner can condition its LEPD on it and replan (a step beyond the
//! paper, which plans once).
//!
//! In, once per processed camera frame: the camera's index, the detections its detector
//! reported (range and bearing from `base_link`), and the current pose estimate (map frame,
//! body-frame covariance). Out: a [`Declaration`] when a tag's posterior crosses a threshold.
//!
//! The model, per tag that the LEPD can make absent (landmarks in no LEPD group are always
//! present to the planner and are not tracked):
//! - **Evidence is counted once per look.** Consecutive frames from nearly the same viewpoint
//!   are one correlated look, not independent trials: a look of a tag opens at the first frame
//!   (of any camera) that may see it, takes in every frame of every camera until the robot has
//!   moved [`PresenceParams::look_distance_m`] or turned [`PresenceParams::look_angle_rad`]
//!   from where it opened, then closes; only then can the next look of that tag open. A look
//!   has one outcome: the tag detected in any of its frames, or not.
//! - **Visibility is a probability, not a gate.** `v` = the probability that the tag is in the
//!   camera's field of view, range and incidence, marginalised over the pose uncertainty
//!   (fixed sigma samples of the estimate's covariance, [`VISIBILITY_SAMPLES`]); a look's `v` is
//!   the largest over its frames. With `p_d`, `p_fa` the per-look detection and false-positive
//!   probabilities, a detected look weighs `(v p_d + (1 - v) p_fa) / p_fa` for presence, a
//!   missed one `(1 - v p_d - (1 - v) p_fa) / (1 - p_fa)`: a tag perhaps out of view is little
//!   evidence either way, and a pose too uncertain to say is none.
//! - **A detection counts only if it fits the map.** Its innovation against the range and
//!   bearing predicted from the estimate and the mapped tag must pass a chi-square (2 dof) gate
//!   ([`PresenceParams::detection_gate_chi2`], with the pose covariance and the detection's
//!   own); one that does not is counted and logged as unexplained, and is no evidence. A look
//!   in which the tag's id was reported only where the map does not put it is inconclusive (no
//!   miss either): the likelier explanation is a pose estimate that is off, not an absent tag.
//! - **The posterior is the joint one.** `P(a | z)` is proportional to `P_LEPD(a)` times every
//!   undeclared member's likelihood, enumerated over the LEPD's support on those members
//!   (exact up to [`MAX_JOINT_MEMBERS`] undeclared members; beyond that each member is judged on
//!   its own evidence and its marginal prior, and the tracker says so when it is built).
//!   Declarations come from the joint marginals, so a mutex or a latent cause is respected both
//!   ways: a member's evidence moves its siblings.
//! - Past `declare_present_at` a tag is declared present (it needs at least one detected look),
//!   below `declare_absent_at` absent (at least one missed look); the LEPD is conditioned on
//!   the declaration, and members it then decides are settled without a declaration of their
//!   own.
//!
//! While the estimator's noise-model check says the model does not fit the robot
//! ([`super::consistency`], with [`PresenceParams::pause_when_model_misfits`]), evidence still
//! accumulates but nothing is declared: what "should have been seen" is predicted from a pose
//! whose covariance is then known to be wrong, and every replan a declaration asks for would be
//! judged by the same wrong model. Declarations resume once it fits again.
//!
//! A declaration is final (sticky): later evidence does not undo it, and the planner is not
//! asked to replan back and forth. Tags the estimator masks (the ignore list: "absent" by
//! fiat) are treated as the estimator treats them: their detections do not count, so they
//! are never declared present (and can be declared absent).

use std::path::Path;
use std::sync::Arc;

use nalgebra::{Matrix2, Matrix3, Point2, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::{ConfigError, check_range, check_range_above};
use crate::geometry::{Pose2, exp, wrap_angle};
use crate::lepd::{Assignment, LandmarkIndex, LandmarkSet, Lepd};
use crate::sensors::sim::ViewCone;
use crate::types::RangeBearing;

/// Pose samples per visibility probability: `v` is known to about +-0.06 (binomial), plenty
/// for evidence that is weighed, not thresholded.
pub const VISIBILITY_SAMPLES: usize = 64;

/// A look opens only when the tag is at least this likely to be in view (or was detected).
pub const MIN_LOOK_VISIBILITY: f64 = 0.05;

/// Most undeclared LEPD members the joint posterior enumerates (2^16 patterns per frame);
/// beyond, members are judged one by one (see the module doc).
pub const MAX_JOINT_MEMBERS: usize = 16;

/// The detector model, the look geometry and the declaration thresholds (the launch config's
/// `presence:` section; checked at load).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PresenceParams {
    /// Probability that a present tag in view is detected during one look, in (0, 1).
    pub detection_probability: f64,
    /// Probability that an absent tag is reported anyway, consistently with its mapped
    /// position, during one look (a decoding error), in (0, detection_probability).
    pub false_positive_rate: f64,
    /// Declare present once the posterior is at least this, in [0.5, 1).
    pub declare_present_at: f64,
    /// Declare absent once the posterior is at most this, in (0, 0.5].
    pub declare_absent_at: f64,
    /// A new look of a tag needs the robot this far from where the last one opened, m.
    pub look_distance_m: f64,
    /// ... or turned this much, rad.
    pub look_angle_rad: f64,
    /// A detection is evidence only if its innovation's squared Mahalanobis distance against
    /// the mapped tag is at most this (chi-square, 2 dof; 13.82 = the 0.999 quantile).
    pub detection_gate_chi2: f64,
    /// Declare nothing while the noise-model check says the model does not fit (see the
    /// module doc).
    pub pause_when_model_misfits: bool,
}

impl PresenceParams {
    /// The `presence:` section: a detection probability in (0, 0.999999] (below 1, so that one
    /// missed frame is not proof of absence), a false-positive rate in (0, detection_probability),
    /// thresholds `declare_present_at` in [0.5, 0.999999] and `declare_absent_at` in
    /// [0.000001, 0.5].
    pub fn validate(&self, file: &Path) -> Result<(), ConfigError> {
        let p = self;
        const NEAR_ONE: f64 = 0.999_999;
        check_range_above(
            file,
            "presence.detection_probability",
            p.detection_probability,
            0.0..=NEAR_ONE,
        )?;
        check_range_above(
            file,
            "presence.false_positive_rate",
            p.false_positive_rate,
            0.0..=NEAR_ONE,
        )?;
        if p.false_positive_rate >= p.detection_probability {
            return Err(ConfigError::invalid(
                file,
                "presence.false_positive_rate",
                format!(
                    "must be below presence.detection_probability ({}): otherwise a detection is \
                     no evidence of presence",
                    p.detection_probability
                ),
            ));
        }
        check_range(
            file,
            "presence.declare_present_at",
            p.declare_present_at,
            0.5..=NEAR_ONE,
        )?;
        check_range(
            file,
            "presence.declare_absent_at",
            p.declare_absent_at,
            (1.0 - NEAR_ONE)..=0.5,
        )?;
        check_range(
            file,
            "presence.look_distance_m",
            p.look_distance_m,
            crate::config::DISTANCE_RANGE_M,
        )?;
        check_range(
            file,
            "presence.look_angle_rad",
            p.look_angle_rad,
            0.0..=std::f64::consts::PI,
        )?;
        check_range_above(
            file,
            "presence.detection_gate_chi2",
            p.detection_gate_chi2,
            0.0..=1e6,
        )?;
        Ok(())
    }
}

impl Default for PresenceParams {
    fn default() -> Self {
        Self {
            detection_probability: 0.9,
            false_positive_rate: 0.01,
            declare_present_at: 0.99,
            declare_absent_at: 0.01,
            look_distance_m: 0.5,
            look_angle_rad: 10f64.to_radians(),
            detection_gate_chi2: super::config::CHI2_2DOF_0999,
            pause_when_model_misfits: true,
        }
    }
}

impl PresenceParams {
    /// Evidence of a look with visibility `v`, nats (log present : absent): detected or not.
    pub fn look_llr(&self, v: f64, detected: bool) -> f64 {
        let v = v.clamp(0.0, 1.0);
        let (pd, pfa) = (self.detection_probability, self.false_positive_rate);
        let hit_present = v * pd + (1.0 - v) * pfa;
        if detected {
            (hit_present / pfa).ln()
        } else {
            (1.0 - hit_present).ln() - (1.0 - pfa).ln()
        }
    }
}

/// 1 / (1 + e^-x).
fn logistic(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// ln(sum exp(x)) without overflow; `-inf` for no terms.
fn log_sum_exp(xs: impl Iterator<Item = f64> + Clone) -> f64 {
    let m = xs.clone().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + xs.map(|x| (x - m).exp()).sum::<f64>().ln()
}

/// A mapped tag the tracker watches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PresenceTag {
    /// AprilTag id.
    pub id: u32,
    /// Landmark index in the map (what the LEPD speaks of).
    pub index: LandmarkIndex,
    /// Centre, map frame, m.
    pub position: Point2<f64>,
    /// Direction its face looks, map frame, rad.
    pub facing_rad: f64,
}

/// A tag's presence, declared.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Declaration {
    /// AprilTag id.
    pub tag_id: u32,
    /// Landmark index in the map.
    pub index: LandmarkIndex,
    /// Present (true) or absent.
    pub present: bool,
    /// Joint posterior probability of presence when declared.
    pub posterior: f64,
    /// Prior probability of presence (the LEPD given the earlier declarations).
    pub prior: f64,
    /// Looks in which it was detected.
    pub detections: u32,
    /// Looks in which it may have been in view and was not detected.
    pub misses: u32,
}

impl std::fmt::Display for Declaration {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "tag {} declared {} (posterior {:.4}, prior {:.3}; {} looks detected it, {} looks \
             in view without it)",
            self.tag_id,
            if self.present { "present" } else { "absent" },
            self.posterior,
            self.prior,
            self.detections,
            self.misses
        )
    }
}

/// One look of one tag (see the module doc).
#[derive(Clone, Copy, Debug)]
struct Look {
    /// Where it opened.
    anchor: Pose2,
    /// Largest visibility probability over its frames.
    visibility: f64,
    /// Detected (consistently with the map) in any of its frames.
    detected: bool,
    /// Its id reported in some frame only where the map does not put it.
    unexplained: bool,
}

impl Look {
    /// The look's evidence, nats: a detection, an inconclusive look, or a miss.
    fn llr(&self, params: &PresenceParams) -> f64 {
        if !self.detected && self.unexplained {
            0.0
        } else {
            params.look_llr(self.visibility, self.detected)
        }
    }

    /// Counts as a missed look (in view, nothing consistent, nothing unexplained).
    fn missed(&self) -> bool {
        !self.detected && !self.unexplained
    }
}

#[derive(Clone, Debug)]
struct Tracked {
    tag: PresenceTag,
    masked: bool,
    /// Summed evidence of the closed looks, nats.
    closed_llr: f64,
    /// The look in progress.
    open: Option<Look>,
    /// Closed looks with and without a detection.
    detections: u32,
    misses: u32,
    /// Detections of this id that did not fit its mapped position.
    unexplained: u32,
    /// Declared, or decided by the declarations through the LEPD.
    settled: bool,
}

impl Tracked {
    fn llr(&self, params: &PresenceParams) -> f64 {
        self.closed_llr + self.open.map_or(0.0, |l| l.llr(params))
    }

    /// Looks with a detection and without one, the open look included.
    fn counts(&self) -> (u32, u32) {
        match self.open {
            Some(l) if l.detected => (self.detections + 1, self.misses),
            Some(l) if l.missed() => (self.detections, self.misses + 1),
            _ => (self.detections, self.misses),
        }
    }
}

/// Presence inference over a map's LEPD members (see the module doc).
#[derive(Debug)]
pub struct PresenceTracker {
    params: PresenceParams,
    cameras: Vec<ViewCone>,
    lepd: Arc<dyn Lepd>,
    declared: Assignment,
    tags: Vec<Tracked>,
    declarations: Vec<Declaration>,
    /// Standard-normal pose perturbations for the visibility probability (fixed: a run
    /// repeats exactly).
    samples: Vec<Vector3<f64>>,
    /// Joint posterior of presence of each tag (index into `tags`), as of the last frame.
    posteriors: Vec<f64>,
    /// Detections of tracked tags that did not fit their mapped position.
    unexplained: u64,
    /// The noise model is known not to fit: declarations wait.
    paused: bool,
}

/// `n` standard-normal 3-vectors from a fixed seed, antithetic pairs so their mean is exactly 0.
fn standard_normal_samples(n: usize) -> Vec<Vector3<f64>> {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x7a95);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let z = Vector3::new(
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
        );
        out.push(z);
        if out.len() < n {
            out.push(-z);
        }
    }
    out
}

impl PresenceTracker {
    /// Tracks the `tags` that are members of `lepd` (others are ignored: always present),
    /// seen by `cameras` (index = camera id); `masked` tag ids are the estimator's ignore list.
    pub fn new(
        params: PresenceParams,
        tags: &[PresenceTag],
        lepd: Arc<dyn Lepd>,
        cameras: Vec<ViewCone>,
        masked: &[u32],
    ) -> Self {
        let members = lepd.members().clone();
        let tags: Vec<Tracked> = tags
            .iter()
            .filter(|t| members.contains(t.index))
            .map(|t| Tracked {
                tag: *t,
                masked: masked.contains(&t.id),
                closed_llr: 0.0,
                open: None,
                detections: 0,
                misses: 0,
                unexplained: 0,
                settled: false,
            })
            .collect();
        if tags.len() > MAX_JOINT_MEMBERS {
            tracing::warn!(
                "presence: {} LEPD members are tracked, more than the {MAX_JOINT_MEMBERS} the joint \
                 posterior enumerates; while more than that are undeclared, each is judged on its own \
                 evidence and its marginal prior",
                tags.len()
            );
        }
        let n = tags.len();
        let mut tracker = Self {
            params,
            cameras,
            lepd,
            declared: Assignment::new(),
            tags,
            declarations: Vec::new(),
            samples: standard_normal_samples(VISIBILITY_SAMPLES),
            posteriors: vec![0.5; n],
            unexplained: 0,
            paused: false,
        };
        tracker.settle_decided();
        tracker.update_posteriors();
        tracker
    }

    /// Every declaration so far, in order.
    pub fn declarations(&self) -> &[Declaration] {
        &self.declarations
    }

    /// The declarations as an assignment over landmark indices (what the LEPD is conditioned
    /// on).
    pub fn declared(&self) -> &Assignment {
        &self.declared
    }

    /// The LEPD conditioned on every declaration.
    pub fn lepd(&self) -> &Arc<dyn Lepd> {
        &self.lepd
    }

    /// Tells the tracker whether the estimator's noise model fits the robot (the windowed NIS
    /// check); while it does not, and `pause_when_model_misfits` is set, nothing is declared.
    pub fn set_model_fits(&mut self, fits: bool) {
        self.paused = !fits && self.params.pause_when_model_misfits;
    }

    /// Detections of tracked tags that did not fit their mapped position (no evidence).
    pub fn unexplained_detections(&self) -> u64 {
        self.unexplained
    }

    /// The current joint posterior probability that tag `id` is present (`None`: not
    /// tracked). A settled tag's is its declaration or what the LEPD decides.
    pub fn posterior(&self, id: u32) -> Option<f64> {
        let i = self.tags.iter().position(|t| t.tag.id == id)?;
        self.posteriors.get(i).copied()
    }

    /// Marks every unsettled tag that the conditioned LEPD decides (prior 0 or 1) as settled.
    fn settle_decided(&mut self) {
        for t in self.tags.iter_mut().filter(|t| !t.settled) {
            let mut a = self.declared.clone();
            a.set(t.tag.index, true);
            let lp_present = self.lepd.log_prob(&a);
            a.set(t.tag.index, false);
            let lp_absent = self.lepd.log_prob(&a);
            if !(lp_present - lp_absent).is_finite() {
                t.settled = true;
            }
        }
    }

    /// The joint posterior of every tag (see the module doc).
    fn update_posteriors(&mut self) {
        let open: Vec<usize> = (0..self.tags.len())
            .filter(|&i| !self.tags[i].settled)
            .collect();
        // Settled tags: what the declarations and the LEPD say.
        for (i, t) in self.tags.iter().enumerate() {
            if t.settled {
                let mut a = self.declared.clone();
                a.set(t.tag.index, true);
                self.posteriors[i] = self.lepd.log_prob(&a).exp();
            }
        }
        if open.is_empty() {
            return;
        }
        let llr: Vec<f64> = open
            .iter()
            .map(|&i| self.tags[i].llr(&self.params))
            .collect();
        if open.len() <= MAX_JOINT_MEMBERS {
            let subset: LandmarkSet = open.iter().map(|&i| self.tags[i].tag.index).collect();
            let patterns = self.lepd.log_marginals(&subset);
            let weights: Vec<f64> = patterns
                .iter()
                .map(|(a, lp)| {
                    lp + open
                        .iter()
                        .zip(&llr)
                        .filter(|(i, _)| a.get(self.tags[**i].tag.index) == Some(true))
                        .map(|(_, l)| l)
                        .sum::<f64>()
                })
                .collect();
            let total = log_sum_exp(weights.iter().copied());
            for &i in &open {
                let index = self.tags[i].tag.index;
                let present = log_sum_exp(
                    patterns
                        .iter()
                        .zip(&weights)
                        .filter(|((a, _), _)| a.get(index) == Some(true))
                        .map(|(_, w)| *w),
                );
                self.posteriors[i] = (present - total).exp();
            }
        } else {
            for (&i, l) in open.iter().zip(&llr) {
                let mut a = self.declared.clone();
                let index = self.tags[i].tag.index;
                a.set(index, true);
                let lp_present = self.lepd.log_prob(&a);
                a.set(index, false);
                let lp_absent = self.lepd.log_prob(&a);
                self.posteriors[i] = logistic(lp_present - lp_absent + l);
            }
        }
    }

    /// Probability that `tag` is in `cone`'s view from the estimate (`map_from_robot`,
    /// body-frame `cov_body`), over [`VISIBILITY_SAMPLES`] pose samples. The range is checked
    /// from the camera (what it can see) and from the body origin (the detectors drop
    /// detections whose body-frame range is beyond the range).
    fn visibility(
        &self,
        cone: &ViewCone,
        tag: &PresenceTag,
        map_from_robot: &Pose2,
        chol: &Matrix3<f64>,
    ) -> f64 {
        let seen = self
            .samples
            .iter()
            .filter(|z| {
                let pose = map_from_robot * exp(&(chol * **z));
                let body_range = (tag.position - pose.translation.vector).coords.norm();
                body_range <= cone.max_range_m
                    && cone
                        .view_of(&pose, &tag.position, tag.facing_rad)
                        .is_some_and(|v| cone.sees(&v))
            })
            .count();
        seen as f64 / self.samples.len().max(1) as f64
    }

    /// Whether `obs` fits `tag`'s mapped position seen from the estimate: its innovation's
    /// squared Mahalanobis distance, with the pose covariance propagated and the detection's
    /// own covariance, is within the gate.
    fn fits(
        &self,
        obs: &RangeBearing,
        tag: &PresenceTag,
        map_from_robot: &Pose2,
        cov: &Matrix3<f64>,
    ) -> bool {
        let l = tag.position.coords;
        let Some((z, h, _)) = super::ekf::measurement_model(map_from_robot, &l) else {
            return false;
        };
        let nu = Vector2::new(obs.range_m - z.x, wrap_angle(obs.bearing_rad - z.y));
        let s: Matrix2<f64> = h * cov * h.transpose() + obs.covariance;
        s.try_inverse()
            .is_some_and(|si| (nu.transpose() * si * nu)[(0, 0)] <= self.params.detection_gate_chi2)
    }

    /// One processed frame of `camera`: the detections its detector reported and the pose
    /// estimate (`map_from_robot`, `cov_body` in the body frame: x m, y m, theta rad). Returns
    /// the declarations this frame made (usually none).
    pub fn observe_frame(
        &mut self,
        camera: usize,
        detections: &[RangeBearing],
        map_from_robot: &Pose2,
        cov_body: &Matrix3<f64>,
    ) -> Vec<Declaration> {
        let Some(cone) = self.cameras.get(camera).copied() else {
            return Vec::new();
        };
        // A covariance that is not positive semi-definite (cannot happen for the EKF's) gives
        // no samples' spread rather than a panic.
        let chol = nalgebra::Cholesky::new(0.5 * (cov_body + cov_body.transpose()))
            .map_or_else(Matrix3::zeros, |c| c.l());
        let (d, a) = (self.params.look_distance_m, self.params.look_angle_rad);
        for i in 0..self.tags.len() {
            if self.tags[i].settled {
                continue;
            }
            let tag = self.tags[i].tag;
            let (mut detected, mut unexplained) = (false, false);
            for obs in detections.iter().filter(|o| o.tag_id == tag.id) {
                if self.tags[i].masked {
                    continue;
                }
                if self.fits(obs, &tag, map_from_robot, cov_body) {
                    detected = true;
                } else {
                    unexplained = true;
                    self.tags[i].unexplained += 1;
                    self.unexplained += 1;
                }
            }
            let v = self.visibility(&cone, &tag, map_from_robot, &chol);
            let params = self.params;
            let t = &mut self.tags[i];
            // The open look closes once the robot has left its viewpoint.
            if let Some(look) = t.open {
                let moved =
                    (map_from_robot.translation.vector - look.anchor.translation.vector).norm();
                let turned =
                    wrap_angle(map_from_robot.rotation.angle() - look.anchor.rotation.angle())
                        .abs();
                if moved >= d || turned >= a {
                    t.closed_llr += look.llr(&params);
                    if look.detected {
                        t.detections += 1;
                    } else if look.missed() {
                        t.misses += 1;
                    }
                    t.open = None;
                }
            }
            if detected || unexplained || v >= MIN_LOOK_VISIBILITY {
                let look = t.open.get_or_insert(Look {
                    anchor: *map_from_robot,
                    visibility: 0.0,
                    detected: false,
                    unexplained: false,
                });
                look.visibility = look.visibility.max(v);
                look.detected |= detected;
                look.unexplained |= unexplained;
            }
        }
        self.update_posteriors();
        if self.paused {
            return Vec::new();
        }
        self.declare()
    }

    /// Declares the first tag (in map order) past a threshold, conditions the LEPD on it,
    /// recomputes the joint posterior, and repeats.
    fn declare(&mut self) -> Vec<Declaration> {
        let present_at = self.params.declare_present_at;
        let absent_at = self.params.declare_absent_at;
        let mut out = Vec::new();
        loop {
            let next = (0..self.tags.len()).find(|&i| {
                let t = &self.tags[i];
                let (hits, misses) = t.counts();
                let post = self.posteriors[i];
                !t.settled
                    && ((post >= present_at && hits > 0 && !t.masked)
                        || (post <= absent_at && misses > 0))
            });
            let Some(i) = next else { break };
            let t = &self.tags[i];
            let post = self.posteriors[i];
            let present = post >= present_at && !t.masked;
            let mut prior_a = self.declared.clone();
            prior_a.set(t.tag.index, true);
            let prior = self.lepd.log_prob(&prior_a).exp();
            let mut declared = self.declared.clone();
            declared.set(t.tag.index, present);
            let (detections, misses) = t.counts();
            let d = Declaration {
                tag_id: t.tag.id,
                index: t.tag.index,
                present,
                posterior: post,
                prior,
                detections,
                misses,
            };
            self.tags[i].settled = true;
            match self.lepd.conditioned(&declared) {
                Ok(l) => {
                    self.lepd = l;
                    self.declared = declared;
                    out.push(d);
                    self.settle_decided();
                    self.update_posteriors();
                }
                // Cannot happen for an unsettled tag (its prior is strictly between 0 and 1);
                // if it did, the tag stays undeclared rather than making the LEPD impossible.
                Err(_) => {
                    tracing::warn!(
                        "presence: tag {} cannot be declared {}: the LEPD rules it out",
                        d.tag_id,
                        if present { "present" } else { "absent" }
                    );
                }
            }
        }
        self.declarations.extend(out.iter().cloned());
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose;
    use crate::lepd::{Independent, LandmarkSet, Mutex, Product};
    use crate::types::Stamp;
    use rand::{RngExt, SeedableRng};

    /// One forward camera on the robot's axis, 90 degrees wide, 3 m range.
    fn cone() -> ViewCone {
        ViewCone {
            robot_from_camera: pose(0.0, 0.0, 0.0),
            half_fov_rad: std::f64::consts::FRAC_PI_4,
            max_range_m: 3.0,
            max_incidence_rad: 1.3,
        }
    }

    /// Tags 10 and 11 at (2, 0) and (-2, 0), both facing the origin.
    fn tags() -> Vec<PresenceTag> {
        vec![
            PresenceTag {
                id: 10,
                index: 0,
                position: Point2::new(2.0, 0.0),
                facing_rad: std::f64::consts::PI,
            },
            PresenceTag {
                id: 11,
                index: 1,
                position: Point2::new(-2.0, 0.0),
                facing_rad: 0.0,
            },
        ]
    }

    fn mutex() -> Arc<dyn Lepd> {
        let set: LandmarkSet = [0, 1].into_iter().collect();
        Arc::new(Mutex::new(set).unwrap())
    }

    fn independent(p: f64) -> Arc<dyn Lepd> {
        let set: LandmarkSet = [0, 1].into_iter().collect();
        let group: Arc<dyn Lepd> = Arc::new(Independent::uniform(&set, p).unwrap());
        Arc::new(Product::new(vec![group]).unwrap())
    }

    fn small_cov() -> Matrix3<f64> {
        Matrix3::from_diagonal(&Vector3::new(1e-4, 1e-4, 1e-5))
    }

    /// Every frame a look of its own (for tests of the evidence arithmetic).
    fn every_frame() -> PresenceParams {
        PresenceParams {
            look_distance_m: 0.0,
            ..PresenceParams::default()
        }
    }

    /// A detection of `id` at `range` m, bearing `bearing` rad.
    fn seen(id: u32, range: f64, bearing: f64) -> RangeBearing {
        RangeBearing {
            stamp: Stamp::from_secs_f64(0.0),
            camera: 0,
            tag_id: id,
            range_m: range,
            bearing_rad: bearing,
            covariance: Matrix2::new(0.05f64.powi(2), 0.0, 0.0, 0.01f64.powi(2)),
        }
    }

    /// Tag 10 from the origin looking along +x: 2 m ahead.
    fn ten() -> RangeBearing {
        seen(10, 2.0, 0.0)
    }

    const FACING_10: f64 = 0.0;

    #[test]
    fn the_posterior_follows_bayes_by_hand_per_look() {
        let params = every_frame();
        let mut t = PresenceTracker::new(params, &tags(), independent(0.5), vec![cone()], &[]);
        let x = pose(0.0, 0.0, FACING_10);
        // Surely in view (v = 1): a missed look has ratio (1 - p_d) / (1 - p_fa).
        let r = 0.1_f64 / 0.99;
        t.observe_frame(0, &[], &x, &small_cov());
        assert!((t.posterior(10).unwrap() - r / (1.0 + r)).abs() < 1e-12);
        t.observe_frame(0, &[], &x, &small_cov());
        assert!((t.posterior(10).unwrap() - r * r / (1.0 + r * r)).abs() < 1e-12);
        // Tag 11 is behind the camera: no evidence either way.
        assert!((t.posterior(11).unwrap() - 0.5).abs() < 1e-12);
        // A detected look: odds * 90.
        t.observe_frame(0, &[ten()], &x, &small_cov());
        let odds = r * r * 90.0;
        assert!((t.posterior(10).unwrap() - odds / (1.0 + odds)).abs() < 1e-12);
        // Two more missed looks: odds 90 r^4 < 0.01 / 0.99: declared absent, with the counts.
        assert!(t.observe_frame(0, &[], &x, &small_cov()).is_empty());
        let decl = t.observe_frame(0, &[], &x, &small_cov());
        assert_eq!(decl.len(), 1);
        let d = &decl[0];
        assert_eq!(
            (d.tag_id, d.present, d.detections, d.misses),
            (10, false, 1, 4)
        );
        // Sticky: detections now do not undo it.
        for _ in 0..10 {
            assert!(t.observe_frame(0, &[ten()], &x, &small_cov()).is_empty());
        }
        assert_eq!(t.declarations().len(), 1);
        assert_eq!(t.declared().get(0), Some(false));
    }

    #[test]
    fn repeated_frames_from_one_viewpoint_are_one_look() {
        let mut t = PresenceTracker::new(
            PresenceParams::default(),
            &tags(),
            independent(0.5),
            vec![cone()],
            &[],
        );
        let x = pose(0.0, 0.0, FACING_10);
        // 50 frames (several cameras at 5 Hz for seconds) from the same spot, none detecting:
        // one missed look, posterior r / (1 + r), no declaration.
        for _ in 0..50 {
            assert!(t.observe_frame(0, &[], &x, &small_cov()).is_empty());
        }
        let r = 0.1_f64 / 0.99;
        assert!((t.posterior(10).unwrap() - r / (1.0 + r)).abs() < 1e-12);
        // Creeping 0.1 m at a time stays one look until 0.5 m from where it opened.
        for k in 1..5 {
            t.observe_frame(0, &[], &pose(-0.1 * k as f64, 0.0, FACING_10), &small_cov());
        }
        assert!((t.posterior(10).unwrap() - r / (1.0 + r)).abs() < 1e-12);
        // At 0.5 m back a second look opens: two misses now.
        t.observe_frame(0, &[], &pose(-0.5, 0.0, FACING_10), &small_cov());
        assert!((t.posterior(10).unwrap() - r * r / (1.0 + r * r)).abs() < 1e-12);
        // Turning 10 degrees on the spot is a new viewpoint too: the third missed look, which
        // takes the posterior to r^3 / (1 + r^3) < 0.01: declared absent.
        let d = t.observe_frame(0, &[], &pose(-0.5, 0.0, 0.18), &small_cov());
        assert_eq!(d.len(), 1, "{d:?}");
        assert_eq!((d[0].present, d[0].misses, d[0].detections), (false, 3, 0));
        let r3 = r.powi(3);
        assert!((d[0].posterior - r3 / (1.0 + r3)).abs() < 1e-9);
        // A detection within an open look turns that look into a detected one, not another.
        let mut t = PresenceTracker::new(
            PresenceParams::default(),
            &tags(),
            independent(0.5),
            vec![cone()],
            &[],
        );
        let x = pose(0.0, 0.0, FACING_10);
        t.observe_frame(0, &[], &x, &small_cov());
        t.observe_frame(0, &[ten()], &x, &small_cov());
        t.observe_frame(0, &[], &x, &small_cov());
        assert!((t.posterior(10).unwrap() - 90.0 / 91.0).abs() < 1e-9);
    }

    #[test]
    fn visibility_is_marginalised_over_the_pose_so_an_uncertain_pose_is_weak_evidence() {
        let mut t =
            PresenceTracker::new(every_frame(), &tags(), independent(0.5), vec![cone()], &[]);
        // The tag sits right at the edge of the view (45 degrees): a miss is half evidence.
        let edge = pose(0.0, 0.0, std::f64::consts::FRAC_PI_4);
        let cov = Matrix3::from_diagonal(&Vector3::new(1e-6, 1e-6, 0.01));
        t.observe_frame(0, &[], &edge, &cov);
        let p = t.posterior(10).unwrap();
        let r = 0.1_f64 / 0.99;
        assert!(p > r / (1.0 + r) + 0.1 && p < 0.5, "{p}");
        // Out of range, or a pose too uncertain to say: almost no evidence.
        let mut t =
            PresenceTracker::new(every_frame(), &tags(), independent(0.5), vec![cone()], &[]);
        let far = pose(-2.0, 0.0, FACING_10);
        for _ in 0..20 {
            t.observe_frame(0, &[], &far, &small_cov());
        }
        assert!((t.posterior(10).unwrap() - 0.5).abs() < 1e-12);
        assert!(t.declarations().is_empty());
    }

    #[test]
    fn a_false_positive_far_from_the_mapped_tag_declares_nothing() {
        let mut t =
            PresenceTracker::new(every_frame(), &tags(), independent(0.5), vec![cone()], &[]);
        // Tag 11's id reported 2 m ahead, where tag 10 is; tag 11 is mapped behind the robot.
        let x = pose(0.0, 0.0, FACING_10);
        for _ in 0..20 {
            assert!(
                t.observe_frame(0, &[seen(11, 2.0, 0.3)], &x, &small_cov())
                    .iter()
                    .all(|d| d.tag_id != 11)
            );
        }
        assert!((t.posterior(11).unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(t.unexplained_detections(), 20);
    }

    #[test]
    fn nothing_is_declared_while_the_noise_model_does_not_fit() {
        let mut t =
            PresenceTracker::new(every_frame(), &tags(), independent(0.5), vec![cone()], &[]);
        let x = pose(0.0, 0.0, FACING_10);
        t.set_model_fits(false);
        for _ in 0..10 {
            assert!(t.observe_frame(0, &[], &x, &small_cov()).is_empty());
        }
        assert!(
            t.posterior(10).unwrap() < 0.01,
            "evidence still accumulates"
        );
        t.set_model_fits(true);
        let d = t.observe_frame(0, &[], &x, &small_cov());
        assert_eq!(d.len(), 1);
        assert!(!d[0].present);
        // Tag 10 reported 1 m off its mapped range: unexplained too, and the look is
        // inconclusive (the pose may be off): neither presence nor a miss.
        let mut t =
            PresenceTracker::new(every_frame(), &tags(), independent(0.5), vec![cone()], &[]);
        for _ in 0..20 {
            assert!(
                t.observe_frame(0, &[seen(10, 3.0, 0.0)], &x, &small_cov())
                    .is_empty()
            );
        }
        assert!((t.posterior(10).unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(t.unexplained_detections(), 20);
    }

    /// The joint posterior of a mutex pair against brute-force enumeration over the four
    /// presence patterns, from each member's likelihoods.
    #[test]
    fn a_mutex_pairs_joint_posterior_is_right_against_enumeration() {
        let params = every_frame();
        let lepd = mutex();
        let mut t = PresenceTracker::new(params, &tags(), Arc::clone(&lepd), vec![cone()], &[]);
        // One missed look of 10, then one of 11 (turned round).
        t.observe_frame(0, &[], &pose(0.0, 0.0, FACING_10), &small_cov());
        t.observe_frame(0, &[], &pose(0.0, 0.0, std::f64::consts::PI), &small_cov());
        let (pd, pfa) = (params.detection_probability, params.false_positive_rate);
        // Likelihood of one missed look: present 1 - p_d, absent 1 - p_fa.
        let like = |present: bool| if present { 1.0 - pd } else { 1.0 - pfa };
        let mut num10 = 0.0;
        let mut total = 0.0;
        for (a10, a11) in [(false, false), (false, true), (true, false), (true, true)] {
            let mut a = Assignment::new();
            a.set(0, a10);
            a.set(1, a11);
            let w = lepd.log_prob(&a).exp() * like(a10) * like(a11);
            total += w;
            if a10 {
                num10 += w;
            }
        }
        // Symmetric evidence: the mutex keeps exactly one, each 1/2 (a per-member posterior
        // would have said r / (1 + r) = 0.09 for both: "neither", impossible under a mutex).
        assert!((t.posterior(10).unwrap() - num10 / total).abs() < 1e-12);
        assert!((t.posterior(10).unwrap() - 0.5).abs() < 1e-12);
        // Then a second missed look of 10: the evidence now points at 11, both ways.
        t.observe_frame(0, &[], &pose(0.0, 0.0, FACING_10), &small_cov());
        let r = (1.0 - pd) / (1.0 - pfa);
        let want = r * r / (r * r + r);
        assert!((t.posterior(10).unwrap() - want).abs() < 1e-12);
        assert!((t.posterior(11).unwrap() - (1.0 - want)).abs() < 1e-12);
    }

    #[test]
    fn a_mutex_declaration_settles_the_other_member_through_the_lepd() {
        let mut t = PresenceTracker::new(every_frame(), &tags(), mutex(), vec![cone()], &[]);
        let x = pose(0.0, 0.0, FACING_10);
        let mut decl = Vec::new();
        for _ in 0..2 {
            decl.extend(t.observe_frame(0, &[ten()], &x, &small_cov()));
        }
        // 0.5 prior, two detected looks: odds 8100, present.
        assert_eq!(decl.len(), 1);
        assert!(decl[0].present && decl[0].tag_id == 10);
        let mut a = Assignment::new();
        a.set(1, true);
        assert_eq!(t.lepd().log_prob(&a), f64::NEG_INFINITY);
        assert_eq!(t.posterior(11), Some(0.0));
        for _ in 0..10 {
            assert!(
                t.observe_frame(0, &[], &pose(0.0, 0.0, std::f64::consts::PI), &small_cov())
                    .is_empty()
            );
        }
        assert_eq!(t.declarations().len(), 1);
    }

    #[test]
    fn masked_tags_are_never_declared_present() {
        let mut t = PresenceTracker::new(
            every_frame(),
            &tags(),
            independent(0.995),
            vec![cone()],
            &[10],
        );
        let x = pose(0.0, 0.0, FACING_10);
        // A prior above the present threshold declares nothing without a detection, and the
        // masked tag's detections do not count: it is missed, then declared absent.
        let mut decl = Vec::new();
        for _ in 0..20 {
            decl.extend(t.observe_frame(0, &[ten()], &x, &small_cov()));
        }
        assert_eq!(decl.len(), 1, "{decl:?}");
        assert!(!decl[0].present && decl[0].tag_id == 10);
        assert!((t.posterior(11).unwrap() - 0.995).abs() < 1e-12);
    }

    /// The thresholds' promise: of the tags declared absent, at most `declare_absent_at` are
    /// present (and likewise for present), when presence is drawn from the prior and the
    /// detector behaves as modelled per look. Each trial draws the truth, then looks until a
    /// declaration.
    #[test]
    fn declarations_are_right_at_the_rate_the_thresholds_promise() {
        let params = PresenceParams {
            detection_probability: 0.7,
            false_positive_rate: 0.2,
            declare_present_at: 0.95,
            declare_absent_at: 0.05,
            look_distance_m: 0.0,
            ..PresenceParams::default()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let x = pose(0.0, 0.0, FACING_10);
        let (mut wrong, mut declared) = (0usize, 0usize);
        let (mut posterior_error_sum, trials) = (0.0, 4000);
        let run = |p_present: f64, p_absent: f64, rng: &mut rand_chacha::ChaCha8Rng| {
            let present = rng.random_bool(0.5);
            let mut t =
                PresenceTracker::new(params, &tags()[..1], independent(0.5), vec![cone()], &[]);
            for _ in 0..200 {
                let p = if present { p_present } else { p_absent };
                let obs: Vec<RangeBearing> = if rng.random_bool(p) {
                    vec![ten()]
                } else {
                    vec![]
                };
                if let Some(d) = t.observe_frame(0, &obs, &x, &small_cov()).pop() {
                    return Some((d.present != present, d.posterior, d.present));
                }
            }
            None
        };
        for _ in 0..trials {
            if let Some((w, post, present)) = run(0.7, 0.2, &mut rng) {
                declared += 1;
                wrong += usize::from(w);
                posterior_error_sum += if present { 1.0 - post } else { post };
            }
        }
        assert!(declared > trials * 99 / 100, "{declared} of {trials}");
        let rate = wrong as f64 / declared as f64;
        let promised = posterior_error_sum / declared as f64;
        let se = (0.05 * 0.95 / declared as f64).sqrt();
        assert!(promised <= 0.05);
        assert!(
            (rate - promised).abs() < 3.0 * se,
            "wrong {rate:.4}, posterior error {promised:.4}"
        );
        // And the test can fail: a detector 2x worse than modelled is wrong more often.
        let (mut worse, mut n) = (0usize, 0usize);
        for _ in 0..trials {
            if let Some((w, _, _)) = run(0.45, 0.4, &mut rng) {
                n += 1;
                worse += usize::from(w);
            }
        }
        assert!(worse as f64 / n as f64 > 0.05 + 3.0 * se, "{worse} of {n}");
    }
}
