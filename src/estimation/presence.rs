//! Presence inference: is a mapped tag on the wall? Decided online from what the cameras
//! report, so that the planner can condition its LEPD on it and replan (issue 13, a step beyond
//! the paper, which plans once).
//!
//! In, once per processed camera frame: the camera's index, the mapped tag ids its detector
//! reported, and the current pose estimate (map frame, body-frame covariance). Out: a
//! [`Declaration`] when a tag's posterior crosses a threshold.
//!
//! The model, per tag that the LEPD can make absent (landmarks in no LEPD group are always
//! present to the planner and are not tracked):
//! - evidence is a log-likelihood ratio (present : absent), summed over frames. A frame in
//!   which the tag was detected adds `ln(p_d / p_fa)`; a frame in which the tag was predicted
//!   visible (in the camera's field of view, within detection range and in front of the tag's
//!   face, from the current estimate, with a margin of [`VIEW_MARGIN_SIGMAS`] standard
//!   deviations of the pose plus [`VIEW_MARGIN_FIXED`]) but not detected adds `ln((1 - p_d) / (1 - p_fa))`. Frames in
//!   which the tag is neither detected nor surely in view add nothing;
//! - the prior is the tag's marginal under the map's LEPD conditioned on every declaration
//!   so far (so once one tag of a mutex pair is declared absent, the other's prior is 1 and
//!   there is nothing left to infer about it);
//! - posterior log-odds = prior log-odds + evidence. Past `declare_present_at` the tag is
//!   declared present, below `declare_absent_at` absent. A present declaration needs at least
//!   one detection and an absent one at least one miss, so a prior alone never declares.
//!
//! A declaration is final (sticky): later evidence does not undo it, and the planner is not
//! asked to replan back and forth. Tags the estimator masks (the ignore list: "absent" by
//! fiat) are treated as the estimator treats them: their detections do not count, so they
//! are never declared present (and can be declared absent).
//!
//! The posterior uses the tag's own evidence and the declarations, not the other tags'
//! undeclared evidence: exact Bayes for that information, hence calibrated. A tag declared at
//! posterior 0.99 is wrong at most 1 % of the time when the detector behaves as `p_d`, `p_fa`
//! say (`tests::declarations_are_right_at_the_rate_the_thresholds_promise`).

use std::sync::Arc;

use nalgebra::{Matrix3, Point2};
use serde::{Deserialize, Serialize};

use crate::geometry::Pose2;
use crate::lepd::{Assignment, LandmarkIndex, Lepd};
use crate::sensors::sim::{TagView, ViewCone};

/// Pose standard deviations kept between a tag and the edges of a camera's view before a
/// missed detection counts against it: a tag that may be just outside the field of view or
/// range is not evidence of absence.
pub const VIEW_MARGIN_SIGMAS: f64 = 2.0;

/// A fixed margin added to the range edge, m, and to the angular edges, rad: the detector's
/// own noise (a tag measured just beyond range is dropped) and the frames near the image edge
/// where a real detector starts to fail.
pub const VIEW_MARGIN_FIXED: (f64, f64) = (0.1, 0.05);

/// The detector model and the declaration thresholds (the launch config's `presence:`
/// section; checked at load).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PresenceParams {
    /// Probability that a present tag predicted in view is detected in one frame, in (0, 1).
    pub detection_probability: f64,
    /// Probability that an absent tag is reported anyway in one frame (a decoding error), in
    /// (0, detection_probability).
    pub false_positive_rate: f64,
    /// Declare present once the posterior is at least this, in [0.5, 1).
    pub declare_present_at: f64,
    /// Declare absent once the posterior is at most this, in (0, 0.5].
    pub declare_absent_at: f64,
}

impl Default for PresenceParams {
    fn default() -> Self {
        Self {
            detection_probability: 0.9,
            false_positive_rate: 0.01,
            declare_present_at: 0.99,
            declare_absent_at: 0.01,
        }
    }
}

impl PresenceParams {
    /// Evidence of one detection, nats: ln(p_d / p_fa).
    pub fn detected_llr(&self) -> f64 {
        (self.detection_probability / self.false_positive_rate).ln()
    }

    /// Evidence of one frame that should have seen the tag and did not, nats:
    /// ln((1 - p_d) / (1 - p_fa)) (negative).
    pub fn missed_llr(&self) -> f64 {
        (1.0 - self.detection_probability).ln() - (1.0 - self.false_positive_rate).ln()
    }
}

/// ln(p / (1 - p)).
fn logit(p: f64) -> f64 {
    p.ln() - (1.0 - p).ln()
}

/// 1 / (1 + e^-x).
fn logistic(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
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
    /// Posterior probability of presence when declared.
    pub posterior: f64,
    /// Prior probability of presence (the LEPD given the earlier declarations).
    pub prior: f64,
    /// Frames in which it was detected.
    pub detections: u32,
    /// Frames in which it was predicted in view and not detected.
    pub misses: u32,
}

impl std::fmt::Display for Declaration {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "tag {} declared {} (posterior {:.4}, prior {:.3}; {} detections, {} frames in view \
             without one)",
            self.tag_id,
            if self.present { "present" } else { "absent" },
            self.posterior,
            self.prior,
            self.detections,
            self.misses
        )
    }
}

#[derive(Clone, Debug)]
struct Tracked {
    tag: PresenceTag,
    masked: bool,
    /// Summed log-likelihood ratio of the evidence, nats.
    llr: f64,
    detections: u32,
    misses: u32,
    /// Prior log-odds given the declarations; infinite when the declarations decide it.
    prior_logit: f64,
    /// Declared, or decided by the declarations through the LEPD.
    settled: bool,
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
        let tags = tags
            .iter()
            .filter(|t| members.contains(t.index))
            .map(|t| Tracked {
                tag: *t,
                masked: masked.contains(&t.id),
                llr: 0.0,
                detections: 0,
                misses: 0,
                prior_logit: 0.0,
                settled: false,
            })
            .collect();
        let mut tracker = Self {
            params,
            cameras,
            lepd,
            declared: Assignment::new(),
            tags,
            declarations: Vec::new(),
        };
        tracker.update_priors();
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

    /// The current posterior probability that tag `id` is present (`None`: not tracked).
    pub fn posterior(&self, id: u32) -> Option<f64> {
        self.tags
            .iter()
            .find(|t| t.tag.id == id)
            .map(|t| logistic(t.prior_logit + t.llr))
    }

    /// Recomputes every unsettled tag's prior from the conditioned LEPD; a tag the
    /// declarations decide is settled without a declaration of its own.
    fn update_priors(&mut self) {
        for t in self.tags.iter_mut().filter(|t| !t.settled) {
            let mut a = self.declared.clone();
            a.set(t.tag.index, true);
            let lp_present = self.lepd.log_prob(&a);
            a.set(t.tag.index, false);
            let lp_absent = self.lepd.log_prob(&a);
            t.prior_logit = lp_present - lp_absent;
            if !t.prior_logit.is_finite() {
                t.settled = true;
            }
        }
    }

    /// Whether `view` is inside `cone` with the pose uncertainty's margin on every edge. The
    /// range is checked from the camera (what it can see) and from the body origin (the
    /// detectors drop detections whose body-frame range is beyond `max_range_m`).
    fn surely_seen(
        cone: &ViewCone,
        view: &TagView,
        body_range_m: f64,
        sigma_xy: f64,
        sigma_theta: f64,
    ) -> bool {
        let k = VIEW_MARGIN_SIGMAS;
        let (fixed_m, fixed_rad) = VIEW_MARGIN_FIXED;
        let angular = sigma_xy / view.range_m.max(1e-6);
        view.range_m.max(body_range_m) + k * sigma_xy + fixed_m <= cone.max_range_m
            && view.bearing_rad.abs() + k * (sigma_theta + angular) + fixed_rad <= cone.half_fov_rad
            && view.incidence_rad.abs() + k * angular + fixed_rad <= cone.max_incidence_rad
    }

    /// One processed frame of `camera`: the mapped tag ids its detector reported and the pose
    /// estimate (`map_from_robot`, `cov_body` in the body frame: x m, y m, theta rad). Returns
    /// the declarations this frame made (usually none).
    pub fn observe_frame(
        &mut self,
        camera: usize,
        detected: &[u32],
        map_from_robot: &Pose2,
        cov_body: &Matrix3<f64>,
    ) -> Vec<Declaration> {
        let Some(cone) = self.cameras.get(camera).copied() else {
            return Vec::new();
        };
        let sigma_xy = cov_body
            .fixed_view::<2, 2>(0, 0)
            .symmetric_eigenvalues()
            .max()
            .max(0.0)
            .sqrt();
        let sigma_theta = cov_body[(2, 2)].max(0.0).sqrt();
        let (hit, miss) = (self.params.detected_llr(), self.params.missed_llr());
        for t in self.tags.iter_mut().filter(|t| !t.settled) {
            if detected.contains(&t.tag.id) && !t.masked {
                t.llr += hit;
                t.detections += 1;
            } else if let Some(view) =
                cone.view_of(map_from_robot, &t.tag.position, t.tag.facing_rad)
                && Self::surely_seen(
                    &cone,
                    &view,
                    (t.tag.position - map_from_robot.translation.vector)
                        .coords
                        .norm(),
                    sigma_xy,
                    sigma_theta,
                )
            {
                t.llr += miss;
                t.misses += 1;
            }
        }
        self.declare()
    }

    /// Declares every tag past a threshold, then conditions the LEPD on them. One tag at a
    /// time, in map order, so that each later prior sees the earlier declarations.
    fn declare(&mut self) -> Vec<Declaration> {
        let present_at = logit(self.params.declare_present_at);
        let absent_at = logit(self.params.declare_absent_at);
        let mut out = Vec::new();
        loop {
            let next = self.tags.iter().position(|t| {
                let post = t.prior_logit + t.llr;
                !t.settled
                    && ((post >= present_at && t.detections > 0 && !t.masked)
                        || (post <= absent_at && t.misses > 0))
            });
            let Some(i) = next else { break };
            let t = &self.tags[i];
            let present = t.prior_logit + t.llr >= present_at && !t.masked;
            let mut declared = self.declared.clone();
            declared.set(t.tag.index, present);
            let d = Declaration {
                tag_id: t.tag.id,
                index: t.tag.index,
                present,
                posterior: logistic(t.prior_logit + t.llr),
                prior: logistic(t.prior_logit),
                detections: t.detections,
                misses: t.misses,
            };
            self.tags[i].settled = true;
            match self.lepd.conditioned(&declared) {
                Ok(l) => {
                    self.lepd = l;
                    self.declared = declared;
                    out.push(d);
                    self.update_priors();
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
        Matrix3::from_diagonal(&nalgebra::Vector3::new(0.01, 0.01, 0.001))
    }

    /// Facing tag 10 (looking along +x) from the origin: it is in view, tag 11 behind.
    const FACING_10: f64 = 0.0;

    #[test]
    fn the_posterior_follows_bayes_by_hand_and_a_miss_is_not_proof() {
        let params = PresenceParams::default();
        let mut t = PresenceTracker::new(params, &tags(), independent(0.5), vec![cone()], &[]);
        let x = pose(0.0, 0.0, FACING_10);
        // Two misses: odds 1 * (0.1/0.99)^2, posterior 0.0101..., above the 0.01 threshold.
        for _ in 0..2 {
            assert!(t.observe_frame(0, &[], &x, &small_cov()).is_empty());
        }
        let r = 0.1_f64 / 0.99;
        let want = r * r / (1.0 + r * r);
        assert!((t.posterior(10).unwrap() - want).abs() < 1e-12);
        assert!(want > 0.01);
        // Tag 11 is behind the camera: no evidence either way.
        assert!((t.posterior(11).unwrap() - 0.5).abs() < 1e-12);
        // A detection in between: odds * 90.
        assert!(t.observe_frame(0, &[10], &x, &small_cov()).is_empty());
        let odds = r * r * 90.0;
        assert!((t.posterior(10).unwrap() - odds / (1.0 + odds)).abs() < 1e-12);
        // One more miss: odds 90 r^3, posterior 0.085, nothing yet; the next takes it below
        // 0.01: declared absent, with the counts.
        assert!(t.observe_frame(0, &[], &x, &small_cov()).is_empty());
        let decl = t.observe_frame(0, &[], &x, &small_cov());
        assert_eq!(decl.len(), 1);
        let d = &decl[0];
        assert_eq!(
            (d.tag_id, d.present, d.detections, d.misses),
            (10, false, 1, 4)
        );
        let odds = r.powi(4) * 90.0;
        assert!((d.posterior - odds / (1.0 + odds)).abs() < 1e-12);
        assert!(d.posterior <= 0.01);
        // Sticky: detections now do not undo it, and no second declaration comes.
        for _ in 0..10 {
            assert!(t.observe_frame(0, &[10], &x, &small_cov()).is_empty());
        }
        assert_eq!(t.declarations().len(), 1);
        assert_eq!(t.declared().get(0), Some(false));
    }

    #[test]
    fn a_mutex_declaration_settles_the_other_member_through_the_lepd() {
        let mut t = PresenceTracker::new(
            PresenceParams::default(),
            &tags(),
            mutex(),
            vec![cone()],
            &[],
        );
        let x = pose(0.0, 0.0, FACING_10);
        let mut decl = Vec::new();
        for _ in 0..2 {
            decl.extend(t.observe_frame(0, &[10], &x, &small_cov()));
        }
        // 0.5 prior, two detections: odds 8100, present.
        assert_eq!(decl.len(), 1);
        assert!(decl[0].present && decl[0].tag_id == 10);
        // The other is absent with certainty under the conditioned LEPD: not declared on its
        // own, and the conditioned LEPD says so.
        let mut a = Assignment::new();
        a.set(1, true);
        assert_eq!(t.lepd().log_prob(&a), f64::NEG_INFINITY);
        let x_back = pose(0.0, 0.0, std::f64::consts::PI);
        for _ in 0..10 {
            assert!(t.observe_frame(0, &[], &x_back, &small_cov()).is_empty());
        }
        assert_eq!(t.declarations().len(), 1);
    }

    #[test]
    fn masked_tags_are_never_declared_present_and_unseen_tags_not_absent() {
        let mut t = PresenceTracker::new(
            PresenceParams::default(),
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
            decl.extend(t.observe_frame(0, &[10], &x, &small_cov()));
        }
        assert_eq!(decl.len(), 1, "{decl:?}");
        assert!(!decl[0].present && decl[0].tag_id == 10);
        // Tag 11, behind: never evidence, never declared.
        assert!((t.posterior(11).unwrap() - 0.995).abs() < 1e-12);
        // Out of range or too uncertain a pose: no miss counted.
        let mut t = PresenceTracker::new(
            PresenceParams::default(),
            &tags(),
            independent(0.5),
            vec![cone()],
            &[],
        );
        let far = pose(-2.0, 0.0, FACING_10);
        let vague = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, 0.5));
        for _ in 0..20 {
            t.observe_frame(0, &[], &far, &small_cov());
            t.observe_frame(0, &[], &x, &vague);
        }
        assert!((t.posterior(10).unwrap() - 0.5).abs() < 1e-12);
        assert!(t.declarations().is_empty());
    }

    /// The thresholds' promise: of the tags declared absent, at most `declare_absent_at` are
    /// present (and likewise for present), when presence is drawn from the prior and the
    /// detector behaves as modelled. Tags independent with prior 0.5; each trial draws the
    /// truth, then frames until a declaration.
    #[test]
    fn declarations_are_right_at_the_rate_the_thresholds_promise() {
        let params = PresenceParams {
            detection_probability: 0.7,
            false_positive_rate: 0.2,
            declare_present_at: 0.95,
            declare_absent_at: 0.05,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let x = pose(0.0, 0.0, FACING_10);
        let (mut wrong, mut declared) = (0usize, 0usize);
        let (mut posterior_error_sum, trials) = (0.0, 4000);
        for _ in 0..trials {
            let present = rng.random_bool(0.5);
            let mut t =
                PresenceTracker::new(params, &tags()[..1], independent(0.5), vec![cone()], &[]);
            for _ in 0..200 {
                let p = if present {
                    params.detection_probability
                } else {
                    params.false_positive_rate
                };
                let seen: &[u32] = if rng.random_bool(p) { &[10] } else { &[] };
                if let Some(d) = t.observe_frame(0, seen, &x, &small_cov()).pop() {
                    declared += 1;
                    wrong += usize::from(d.present != present);
                    posterior_error_sum += if d.present {
                        1.0 - d.posterior
                    } else {
                        d.posterior
                    };
                    break;
                }
            }
        }
        assert!(declared > trials * 99 / 100, "{declared} of {trials}");
        let rate = wrong as f64 / declared as f64;
        // The promise is at most the posterior's own error (each below 0.05); the expected
        // rate is its mean. 3 standard errors of a binomial at 5 %.
        let promised = posterior_error_sum / declared as f64;
        let se = (0.05 * 0.95 / declared as f64).sqrt();
        assert!(promised <= 0.05);
        assert!(
            (rate - promised).abs() < 3.0 * se,
            "wrong {rate:.4}, posterior error {promised:.4}"
        );
        // And the test can fail: a detector 2x worse than modelled is wrong more often.
        let mut worse = 0usize;
        let mut n = 0usize;
        for _ in 0..trials {
            let present = rng.random_bool(0.5);
            let mut t =
                PresenceTracker::new(params, &tags()[..1], independent(0.5), vec![cone()], &[]);
            for _ in 0..200 {
                let p = if present { 0.45 } else { 0.4 };
                let seen: &[u32] = if rng.random_bool(p) { &[10] } else { &[] };
                if let Some(d) = t.observe_frame(0, seen, &x, &small_cov()).pop() {
                    n += 1;
                    worse += usize::from(d.present != present);
                    break;
                }
            }
        }
        assert!(worse as f64 / n as f64 > 0.05 + 3.0 * se, "{worse} of {n}");
    }
}
