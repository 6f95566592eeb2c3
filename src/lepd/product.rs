//! Independent groups: the joint distribution of several LEPDs over disjoint landmark sets.

use std::sync::Arc;

use super::{Assignment, LandmarkSet, Lepd, LepdError};

/// The product of independent groups with pairwise disjoint members. The map's LEPD is one of
/// these (one part per group); `Product::new(vec![])` is the empty LEPD: every landmark present.
#[derive(Debug, Clone)]
pub struct Product {
    parts: Vec<Arc<dyn Lepd>>,
    members: LandmarkSet,
}

impl Product {
    /// Builds the product. Error: two parts share a landmark (`OverlappingGroups` naming the
    /// smallest shared index).
    pub fn new(parts: Vec<Arc<dyn Lepd>>) -> Result<Self, LepdError> {
        let mut members = LandmarkSet::new();
        for part in &parts {
            if let Some(shared) = members.iter_intersection(part.members()).next() {
                return Err(LepdError::OverlappingGroups(shared));
            }
            members = members.union(part.members());
        }
        Ok(Self { parts, members })
    }

    /// The independent parts, in construction order.
    pub fn parts(&self) -> &[Arc<dyn Lepd>] {
        &self.parts
    }
}

impl Lepd for Product {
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
        for part in &self.parts {
            lp += part.log_prob_of_members(assignment);
            if lp == f64::NEG_INFINITY {
                break;
            }
        }
        lp
    }

    fn log_marginals(&self, subset: &LandmarkSet) -> Vec<(Assignment, f64)> {
        let mut acc = vec![(Assignment::new(), 0.0)];
        for part in &self.parts {
            if part.members().is_disjoint(subset) {
                continue;
            }
            let marg = part.log_marginals(subset);
            let mut next = Vec::with_capacity(acc.len() * marg.len());
            for (a, lp) in &acc {
                for (b, lq) in &marg {
                    let l = lp + lq;
                    if l > f64::NEG_INFINITY
                        && let Some(m) = a.merged(b)
                    {
                        next.push((m, l));
                    }
                }
            }
            acc = next;
        }
        acc
    }

    fn sample(&self, rng: &mut dyn rand::Rng) -> LandmarkSet {
        let mut present = LandmarkSet::new();
        for part in &self.parts {
            present = present.union(&part.sample(rng));
        }
        present
    }

    fn conditioned(&self, assignment: &Assignment) -> Result<Arc<dyn Lepd>, LepdError> {
        if assignment.has_absent_outside(&self.members) {
            return Err(LepdError::ImpossibleCondition);
        }
        let mut parts = Vec::with_capacity(self.parts.len());
        for part in &self.parts {
            let own = assignment.restricted(part.members());
            parts.push(if own.is_empty() {
                Arc::clone(part)
            } else {
                part.conditioned(&own)?
            });
        }
        Ok(Arc::new(Product::new(parts)?))
    }
}
