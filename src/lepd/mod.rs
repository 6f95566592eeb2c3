//! Landmark evanescence probability distributions (LEPDs): which of the mapped landmarks are
//! still present.
//!
//! Landmarks are addressed by their dense **index** in the map (`0..n`), not by tag id, so that
//! sets of them are bitsets ([`LandmarkSet`]) with no size limit. A partial presence assignment
//! ([`Assignment`]) says, for the landmarks it decides, whether each is present.
//!
//! Landmarks that belong to no group of an LEPD are **always present**: an assignment that
//! marks such a landmark absent has probability 0; marking it present costs nothing.
//!
//! What flows in: group definitions from the map file. What flows out: exact probabilities of
//! partial assignments (BRULE's component weights), marginals over the landmarks near an edge,
//! samples (BRULE-E, evaluation), and conditioned distributions (replanning, privileged BRM).

mod conditioned;
mod independent;
mod latent;
mod mutex;
mod product;
mod set;
mod table;
#[cfg(test)]
mod tests;

pub use conditioned::Conditioned;
pub use independent::Independent;
pub use latent::Latent;
pub use mutex::Mutex;
pub use product::Product;
pub use set::{Assignment, LandmarkSet};
pub use table::Table;

use std::fmt::Debug;
use std::sync::Arc;

/// Dense index of a landmark in its map (`0..map.landmarks.len()`).
pub type LandmarkIndex = usize;

/// Errors building or conditioning an LEPD.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LepdError {
    /// Two groups claim the same landmark.
    #[error("landmark index {0} belongs to more than one group")]
    OverlappingGroups(LandmarkIndex),
    /// A landmark is listed twice in one group.
    #[error("landmark index {0} is listed more than once in one group")]
    DuplicateMember(LandmarkIndex),
    /// A parameter is outside its valid range.
    #[error("parameter `{name}` = {value} is out of range: {why}")]
    BadParameter {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
    /// Conditioning on an assignment that has probability zero.
    #[error("cannot condition on an assignment of probability zero")]
    ImpossibleCondition,
    /// An explicit table is malformed.
    #[error("probability table: {0}")]
    BadTable(String),
}

/// A distribution over which landmarks are present.
///
/// All probabilities are natural logs; `f64::NEG_INFINITY` means impossible.
pub trait Lepd: Send + Sync + Debug {
    /// The landmarks this distribution can make absent. Every other landmark is always present.
    fn members(&self) -> &LandmarkSet;

    /// Exact log-probability of a (possibly partial) assignment: the probability that every
    /// decided landmark has the stated presence, the undecided ones marginalised out.
    /// Decided non-members count as always present (absent: `-inf`).
    fn log_prob(&self, assignment: &Assignment) -> f64;

    /// All presence patterns of `subset ∩ members` with their marginal log-probabilities
    /// (2^k entries for k such members; impossible patterns may be omitted). An empty
    /// intersection yields the single empty assignment with log-probability 0.
    fn log_marginals(&self, subset: &LandmarkSet) -> Vec<(Assignment, f64)>;

    /// [`Lepd::log_prob`] of the assignment's decisions about **members only**: decisions
    /// about non-members are ignored (neither `-inf` nor a factor). [`Product`] calls this on
    /// each part so that it need not build a restricted assignment per call; implementations
    /// override it without allocating.
    fn log_prob_of_members(&self, assignment: &Assignment) -> f64 {
        self.log_prob(&assignment.restricted(self.members()))
    }

    /// Draws the set of present **members** (non-members are implicitly present).
    fn sample(&self, rng: &mut dyn rand::Rng) -> LandmarkSet;

    /// The distribution conditioned on `assignment` (exact Bayesian conditioning).
    fn conditioned(&self, assignment: &Assignment) -> Result<Arc<dyn Lepd>, LepdError>;
}

/// Calls `f` on every presence pattern of `landmarks` (2^k calls for k landmarks), each given
/// as an assignment deciding exactly those landmarks. Depth-first, one assignment reused.
pub(crate) fn for_each_pattern(landmarks: &[LandmarkIndex], f: &mut impl FnMut(&Assignment)) {
    fn rec(rest: &[LandmarkIndex], current: &mut Assignment, f: &mut impl FnMut(&Assignment)) {
        match rest.split_first() {
            None => f(current),
            Some((&i, tail)) => {
                current.set(i, false);
                rec(tail, current, f);
                current.set(i, true);
                rec(tail, current, f);
                current.unset(i);
            }
        }
    }
    rec(landmarks, &mut Assignment::new(), f);
}

/// Marginals by enumeration: every pattern of `landmarks` with `log_prob` of it, skipping
/// impossible ones. Shared by the LEPDs without a cheaper structure.
pub(crate) fn enumerate_marginals(
    landmarks: &[LandmarkIndex],
    log_prob: impl Fn(&Assignment) -> f64,
) -> Vec<(Assignment, f64)> {
    let mut out = Vec::new();
    for_each_pattern(landmarks, &mut |a| {
        let lp = log_prob(a);
        if lp > f64::NEG_INFINITY {
            out.push((a.clone(), lp));
        }
    });
    out
}

/// Checks a probability parameter: finite and in [0, 1].
pub(crate) fn check_probability(name: &'static str, value: f64) -> Result<f64, LepdError> {
    if !value.is_finite() {
        return Err(LepdError::BadParameter {
            name,
            value,
            why: "must be finite",
        });
    }
    if !(0.0..=1.0).contains(&value) {
        return Err(LepdError::BadParameter {
            name,
            value,
            why: "must be in [0, 1]",
        });
    }
    Ok(value)
}

/// `n * ln_x` with the convention 0 * ln 0 = 0 (a power x^0 = 1 even for x = 0).
#[inline]
pub(crate) fn times_log(n: usize, ln_x: f64) -> f64 {
    if n == 0 { 0.0 } else { n as f64 * ln_x }
}

/// ln(e^a + e^b), exact for infinities.
#[inline]
pub(crate) fn log_add_exp(a: f64, b: f64) -> f64 {
    let (hi, lo) = if a >= b { (a, b) } else { (b, a) };
    if hi == f64::NEG_INFINITY {
        return f64::NEG_INFINITY;
    }
    hi + (lo - hi).exp().ln_1p()
}

/// Uniform draw on [0, 1) from any generator.
#[inline]
pub(crate) fn uniform01(rng: &mut dyn rand::Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}
