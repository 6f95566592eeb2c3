//! A latent "all gone" event over a group: correlated disappearance.

use std::sync::Arc;

use super::{
    Assignment, Independent, LandmarkSet, Lepd, LepdError, Product, check_probability,
    enumerate_marginals, log_add_exp, times_log, uniform01,
};

/// With probability `p_no_landmarks` **no** member is present; otherwise each member is
/// independently present with probability `p_present_given_any`.
///
/// # Naming: read this before porting parameters
/// The paper writes the latent variable as `z ~ Bern(p_z)` and says "independent means
/// p_z = 0", so the paper's `p_z` behaves like P(no landmarks). The reference code's
/// `p_present` is P(z = 1) = P(landmarks may be present), the **opposite** sense
/// (independent = `p_present = 1`), and its configs store `p_no_beacon = 1 - p_present`.
/// This type's `p_no_landmarks` is unambiguous: the probability that the whole group is gone.
/// Independent landmarks with probability p are `p_no_landmarks = 0,
/// p_present_given_any = p`.
///
/// For a partial assignment with `n_p` members present and `n_a` absent (the rest
/// marginalised out exactly):
/// - `n_p = 0`: `p_no + (1 - p_no) (1 - p)^n_a`
/// - otherwise: `(1 - p_no) p^n_p (1 - p)^n_a`
///
/// # Conditioning
/// Exact Bayesian: conditioning on absences only raises the posterior probability of the
/// "all gone" event to `p_no / (p_no + (1 - p_no)(1 - p)^n_a)`; any present member makes it 0.
/// The reference code instead keeps P(z) unchanged when sampling under absent-only
/// conditioning (its test `generate_samples_conditioned_absent` asserts this); we do not
/// copy that.
#[derive(Debug, Clone)]
pub struct Latent {
    members: LandmarkSet,
    p_no_landmarks: f64,
    p_present_given_any: f64,
    ln_p_no: f64,
    ln_p_any: f64,
    ln_p: f64,
    ln_q: f64,
}

impl Latent {
    /// Builds the group. Errors: either probability NaN, infinite or outside [0, 1]
    /// (`BadParameter` naming it). An empty group is allowed (it decides nothing).
    pub fn new(
        members: LandmarkSet,
        p_no_landmarks: f64,
        p_present_given_any: f64,
    ) -> Result<Self, LepdError> {
        check_probability("p_no_landmarks", p_no_landmarks)?;
        check_probability("p_present_given_any", p_present_given_any)?;
        Ok(Self {
            members,
            p_no_landmarks,
            p_present_given_any,
            ln_p_no: p_no_landmarks.ln(),
            ln_p_any: (-p_no_landmarks).ln_1p(),
            ln_p: p_present_given_any.ln(),
            ln_q: (-p_present_given_any).ln_1p(),
        })
    }

    /// Probability that no member is present (the latent "all gone" event).
    pub fn p_no_landmarks(&self) -> f64 {
        self.p_no_landmarks
    }

    /// Probability that a member is present given that the group is not all gone.
    pub fn p_present_given_any(&self) -> f64 {
        self.p_present_given_any
    }
}

impl Lepd for Latent {
    fn members(&self) -> &LandmarkSet {
        &self.members
    }

    fn log_prob(&self, assignment: &Assignment) -> f64 {
        if assignment.has_absent_outside(&self.members) {
            return f64::NEG_INFINITY;
        }
        self.log_prob_of_members(assignment)
    }

    fn log_prob_of_members(&self, assignment: &Assignment) -> f64 {
        let (n_p, n_a) = assignment.counts_within(&self.members);
        if n_p == 0 {
            log_add_exp(self.ln_p_no, self.ln_p_any + times_log(n_a, self.ln_q))
        } else {
            self.ln_p_any + times_log(n_p, self.ln_p) + times_log(n_a, self.ln_q)
        }
    }

    fn log_marginals(&self, subset: &LandmarkSet) -> Vec<(Assignment, f64)> {
        let landmarks: Vec<_> = subset.iter_intersection(&self.members).collect();
        enumerate_marginals(&landmarks, |a| self.log_prob_of_members(a))
    }

    fn sample(&self, rng: &mut dyn rand::Rng) -> LandmarkSet {
        if uniform01(rng) < self.p_no_landmarks {
            return LandmarkSet::new();
        }
        self.members
            .iter()
            .filter(|_| uniform01(rng) < self.p_present_given_any)
            .collect()
    }

    fn conditioned(&self, assignment: &Assignment) -> Result<Arc<dyn Lepd>, LepdError> {
        let lp = self.log_prob(assignment);
        if lp == f64::NEG_INFINITY || lp.is_nan() {
            return Err(LepdError::ImpossibleCondition);
        }
        let (n_p, n_a) = assignment.counts_within(&self.members);
        if n_p > 0 {
            // The group is known not to be all gone: members are independent.
            let p = self.p_present_given_any;
            let members = self
                .members
                .iter()
                .map(|i| match assignment.get(i) {
                    Some(true) => (i, 1.0),
                    Some(false) => (i, 0.0),
                    None => (i, p),
                })
                .collect();
            return Ok(Arc::new(Independent::new(members)?));
        }
        if n_a == 0 {
            return Ok(Arc::new(self.clone()));
        }
        // Absences only: Bayes on the latent event, decided members fixed absent.
        let p_no_post = (self.ln_p_no - lp).exp().clamp(0.0, 1.0);
        let absent: LandmarkSet = assignment.iter_absent_within(&self.members).collect();
        let remaining = self.members.difference(&absent);
        let gone = Arc::new(Independent::uniform(&absent, 0.0)?);
        if remaining.is_empty() {
            return Ok(gone);
        }
        let rest = Arc::new(Latent::new(remaining, p_no_post, self.p_present_given_any)?);
        Ok(Arc::new(Product::new(vec![rest, gone])?))
    }
}
