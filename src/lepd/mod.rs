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

mod set;

pub use set::{Assignment, LandmarkSet};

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

    /// Draws the set of present **members** (non-members are implicitly present).
    fn sample(&self, rng: &mut dyn rand::Rng) -> LandmarkSet;

    /// The distribution conditioned on `assignment` (exact Bayesian conditioning).
    fn conditioned(&self, assignment: &Assignment) -> Result<Arc<dyn Lepd>, LepdError>;
}
