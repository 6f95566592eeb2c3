//! The planners' one error type.

use super::node::PlanNode;
use crate::belief::MixtureError;

/// Errors from planning.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanningError {
    /// No roadmap node is strictly within the connection radius of the start.
    #[error("no roadmap node is closer than the connection radius ({radius_m} m) to the start")]
    NoNodeNearStart {
        /// The connection radius, m.
        radius_m: f64,
    },
    /// No roadmap node is strictly within the connection radius of the goal.
    #[error("no roadmap node is closer than the connection radius ({radius_m} m) to the goal")]
    NoNodeNearGoal {
        /// The connection radius, m.
        radius_m: f64,
    },
    /// The search ended without reaching the goal.
    #[error("the goal is unreachable from the start on this roadmap")]
    Unreachable,
    /// The timeout passed before any goal arrival.
    #[error("planning timed out before reaching the goal")]
    Timeout,
    /// A belief size came out NaN (numerical failure).
    #[error("the belief size at {node:?} is not a number")]
    NonFiniteSize {
        /// Where.
        node: PlanNode,
    },
    /// A problem field is invalid.
    #[error("invalid planning problem: `{field}`: {message}")]
    InvalidProblem {
        /// The offending field of [`PlanProblem`](super::PlanProblem) (or of a nested struct).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A node sequence given to [`evaluate_plan`](super::evaluate_plan) is not a path of the search graph.
    #[error("not a valid plan: {0}")]
    InvalidPlan(String),
    /// The mixture could not be split.
    #[error(transparent)]
    Mixture(#[from] MixtureError),
}

pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> PlanningError {
    PlanningError::InvalidProblem {
        field: field.into(),
        message: message.into(),
    }
}
