//! Mutually exclusive landmarks: exactly one of a group is present.

use std::sync::Arc;

use super::{Assignment, Independent, LandmarkSet, Lepd, LepdError, Product, uniform01};

/// Exactly one member is present, each with probability 1/n. (The reference calls it the
/// "anticorrelated" potential.)
#[derive(Debug, Clone)]
pub struct Mutex {
    members: LandmarkSet,
    n: usize,
    ln_n: f64,
}

impl Mutex {
    /// Builds the group. Error: an empty group (`BadParameter` naming `members`), since
    /// "exactly one present" is then impossible.
    pub fn new(members: LandmarkSet) -> Result<Self, LepdError> {
        let n = members.len();
        if n == 0 {
            return Err(LepdError::BadParameter {
                name: "members",
                value: 0.0,
                why: "a mutex group needs at least one member",
            });
        }
        Ok(Self {
            members,
            n,
            ln_n: (n as f64).ln(),
        })
    }
}

impl Lepd for Mutex {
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
        match n_p {
            0 if n_a >= self.n => f64::NEG_INFINITY,
            0 => ((self.n - n_a) as f64).ln() - self.ln_n,
            1 => -self.ln_n,
            _ => f64::NEG_INFINITY,
        }
    }

    fn log_marginals(&self, subset: &LandmarkSet) -> Vec<(Assignment, f64)> {
        let decided: LandmarkSet = subset.intersection(&self.members);
        let k = decided.len();
        let mut out = Vec::with_capacity(k + 1);
        if k < self.n {
            out.push((
                Assignment::from_sets(decided.clone(), &LandmarkSet::new()),
                ((self.n - k) as f64).ln() - self.ln_n,
            ));
        }
        for i in decided.iter() {
            let present: LandmarkSet = std::iter::once(i).collect();
            out.push((Assignment::from_sets(decided.clone(), &present), -self.ln_n));
        }
        out
    }

    fn sample(&self, rng: &mut dyn rand::Rng) -> LandmarkSet {
        let pick = ((uniform01(rng) * self.n as f64) as usize).min(self.n - 1);
        self.members.iter().skip(pick).take(1).collect()
    }

    fn conditioned(&self, assignment: &Assignment) -> Result<Arc<dyn Lepd>, LepdError> {
        if self.log_prob(assignment) == f64::NEG_INFINITY {
            return Err(LepdError::ImpossibleCondition);
        }
        let (n_p, n_a) = assignment.counts_within(&self.members);
        if n_p == 1 {
            // The present one is known: every other member is absent.
            let members = self
                .members
                .iter()
                .map(|i| {
                    (
                        i,
                        if assignment.get(i) == Some(true) {
                            1.0
                        } else {
                            0.0
                        },
                    )
                })
                .collect();
            return Ok(Arc::new(Independent::new(members)?));
        }
        if n_a == 0 {
            return Ok(Arc::new(self.clone()));
        }
        let absent: LandmarkSet = assignment.iter_absent_within(&self.members).collect();
        let remaining = Arc::new(Mutex::new(self.members.difference(&absent))?);
        let gone = Arc::new(Independent::uniform(&absent, 0.0)?);
        Ok(Arc::new(Product::new(vec![remaining, gone])?))
    }
}
