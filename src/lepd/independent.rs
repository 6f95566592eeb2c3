//! Independent landmarks: each member is present with its own probability.

use std::sync::Arc;

use super::{
    Assignment, LandmarkIndex, LandmarkSet, Lepd, LepdError, check_probability, for_each_pattern,
    uniform01,
};

/// Each member `i` is present with probability `p_i`, independently of every other landmark.
/// `p_i = 1` makes a member always present, `p_i = 0` always absent (the form conditioning
/// produces for decided landmarks).
#[derive(Debug, Clone)]
pub struct Independent {
    members: LandmarkSet,
    /// Indexed by landmark index (dense up to the largest member); 1 for non-members.
    p_present: Vec<f64>,
    ln_p: Vec<f64>,
    ln_q: Vec<f64>,
}

impl Independent {
    /// Builds the distribution from `(landmark index, probability present)` pairs.
    ///
    /// Errors: a probability that is NaN, infinite or outside [0, 1] (`BadParameter` naming
    /// `p_present`), or a landmark listed twice (`DuplicateMember`).
    pub fn new(members: Vec<(LandmarkIndex, f64)>) -> Result<Self, LepdError> {
        let mut set = LandmarkSet::new();
        let len = members.iter().map(|(i, _)| i + 1).max().unwrap_or(0);
        let mut p_present = vec![1.0; len];
        for &(i, p) in &members {
            check_probability("p_present", p)?;
            if !set.insert(i) {
                return Err(LepdError::DuplicateMember(i));
            }
            if let Some(slot) = p_present.get_mut(i) {
                *slot = p;
            }
        }
        Ok(Self::from_dense(set, p_present))
    }

    /// Every member of `members` with the same probability `p_present`.
    pub fn uniform(members: &LandmarkSet, p_present: f64) -> Result<Self, LepdError> {
        Self::new(members.iter().map(|i| (i, p_present)).collect())
    }

    fn from_dense(members: LandmarkSet, p_present: Vec<f64>) -> Self {
        let ln_p = p_present.iter().map(|p| p.ln()).collect();
        let ln_q = p_present.iter().map(|p| (-p).ln_1p()).collect();
        Self {
            members,
            p_present,
            ln_p,
            ln_q,
        }
    }

    /// Probability that landmark `i` is present (1 for non-members).
    pub fn p_present(&self, i: LandmarkIndex) -> f64 {
        self.p_present.get(i).copied().unwrap_or(1.0)
    }
}

impl Lepd for Independent {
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
        let mut lp = 0.0;
        for i in assignment.present().iter_intersection(&self.members) {
            lp += self.ln_p.get(i).copied().unwrap_or(0.0);
        }
        for i in assignment.iter_absent_within(&self.members) {
            lp += self.ln_q.get(i).copied().unwrap_or(f64::NEG_INFINITY);
        }
        lp
    }

    fn log_marginals(&self, subset: &LandmarkSet) -> Vec<(Assignment, f64)> {
        // Deterministic members (p = 0 or 1) have one pattern; enumerate only the others.
        let mut fixed = Assignment::new();
        let mut free = Vec::new();
        for i in subset.iter_intersection(&self.members) {
            let p = self.p_present(i);
            if p >= 1.0 {
                fixed.set(i, true);
            } else if p <= 0.0 {
                fixed.set(i, false);
            } else {
                free.push(i);
            }
        }
        let mut out = Vec::with_capacity(1 << free.len().min(20));
        for_each_pattern(&free, &mut |pattern| {
            if let Some(a) = pattern.merged(&fixed) {
                let lp = self.log_prob_of_members(&a);
                out.push((a, lp));
            }
        });
        out
    }

    fn sample(&self, rng: &mut dyn rand::Rng) -> LandmarkSet {
        self.members
            .iter()
            .filter(|&i| uniform01(rng) < self.p_present(i))
            .collect()
    }

    fn conditioned(&self, assignment: &Assignment) -> Result<Arc<dyn Lepd>, LepdError> {
        if self.log_prob(assignment) == f64::NEG_INFINITY {
            return Err(LepdError::ImpossibleCondition);
        }
        let mut p = self.p_present.clone();
        for i in assignment.decided().iter_intersection(&self.members) {
            if let Some(slot) = p.get_mut(i) {
                *slot = if assignment.get(i) == Some(true) {
                    1.0
                } else {
                    0.0
                };
            }
        }
        Ok(Arc::new(Self::from_dense(self.members.clone(), p)))
    }
}
