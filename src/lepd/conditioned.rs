//! Generic exact conditioning of any LEPD on a partial assignment.

use std::sync::Arc;

use super::{Assignment, LandmarkSet, Lepd, LepdError, enumerate_marginals, uniform01};

/// `base` conditioned on `on`: P(q | on) = P(q and on) / P(on), computed from the base's exact
/// partial-assignment probabilities. Members are the base's members (conditioned-absent ones
/// stay members, absent with probability 1). Sampling is exact by the chain rule (one
/// `log_prob` pair per undecided member), not by rejection.
#[derive(Debug, Clone)]
pub struct Conditioned {
    base: Arc<dyn Lepd>,
    on: Assignment,
    log_p_on: f64,
}

impl Conditioned {
    /// Conditions `base` on `on`. Decisions about non-members are dropped (present) or make
    /// the condition impossible (absent). Error: P(on) = 0 (`ImpossibleCondition`).
    pub fn new(base: Arc<dyn Lepd>, on: Assignment) -> Result<Self, LepdError> {
        if on.has_absent_outside(base.members()) {
            return Err(LepdError::ImpossibleCondition);
        }
        let on = on.restricted(base.members());
        let log_p_on = base.log_prob_of_members(&on);
        if log_p_on == f64::NEG_INFINITY || log_p_on.is_nan() {
            return Err(LepdError::ImpossibleCondition);
        }
        Ok(Self { base, on, log_p_on })
    }

    /// The conditioning assignment (restricted to the base's members).
    pub fn condition(&self) -> &Assignment {
        &self.on
    }
}

impl Lepd for Conditioned {
    fn members(&self) -> &LandmarkSet {
        self.base.members()
    }

    fn log_prob(&self, assignment: &Assignment) -> f64 {
        if assignment.has_absent_outside(self.base.members()) {
            return f64::NEG_INFINITY;
        }
        self.log_prob_of_members(assignment)
    }

    fn log_prob_of_members(&self, assignment: &Assignment) -> f64 {
        match assignment.merged(&self.on) {
            Some(joint) => self.base.log_prob_of_members(&joint) - self.log_p_on,
            None => f64::NEG_INFINITY,
        }
    }

    fn log_marginals(&self, subset: &LandmarkSet) -> Vec<(Assignment, f64)> {
        let within = subset.intersection(self.base.members());
        let fixed = self.on.restricted(&within);
        let free: Vec<_> = within.difference(self.on.decided()).iter().collect();
        enumerate_marginals(&free, |pattern| self.log_prob_of_members(pattern))
            .into_iter()
            .filter_map(|(pattern, lp)| pattern.merged(&fixed).map(|a| (a, lp)))
            .collect()
    }

    fn sample(&self, rng: &mut dyn rand::Rng) -> LandmarkSet {
        let mut current = self.on.clone();
        let mut lp_current = self.log_p_on;
        let free = self.base.members().difference(self.on.decided());
        for i in free.iter() {
            current.set(i, true);
            let lp_present = self.base.log_prob_of_members(&current);
            let p = (lp_present - lp_current).exp();
            if uniform01(rng) < p {
                lp_current = lp_present;
            } else {
                current.set(i, false);
                lp_current = self.base.log_prob_of_members(&current);
            }
        }
        current.present().intersection(self.base.members())
    }

    fn conditioned(&self, assignment: &Assignment) -> Result<Arc<dyn Lepd>, LepdError> {
        if assignment.has_absent_outside(self.base.members()) {
            return Err(LepdError::ImpossibleCondition);
        }
        let joint = assignment
            .merged(&self.on)
            .ok_or(LepdError::ImpossibleCondition)?;
        Ok(Arc::new(Conditioned::new(Arc::clone(&self.base), joint)?))
    }
}
