//! Planning on a belief roadmap ([`crate::map::Roadmap`]): the BRM search, BRULE, BRULE-E and the
//! baselines. Knows nothing of ROS, images or wall-clock time beyond an optional timeout.
//!
//! In: a [`PlanProblem`] (landmarks, roadmap, LEPD, start belief, goal, models, metric;
//! built by [`PlanProblem::on_map`]) and a [`PlannerConfig`] (from a [`PlannerKind`]). Out: a
//! [`Plan`] (node sequence, waypoints, belief at every node). Entry points: [`plan`],
//! [`evaluate_plan`] / [`PlanEvaluator`], and [`evaluate_plan_unbiased`] (the chosen plan's
//! expected size, exact or Monte Carlo, independent of the planner).
//!
//! The files form one-way layers: `node` ([`PlanNode`]) and `error`, then `search` (the generic best-first search over
//! the roadmap's graph), then `problem` (the types every planner shares), then the planners
//! `brm`, `brule` and `brule_e`, then `dispatch` ([`plan`]) and `evaluation` above them. The
//! roadmap itself is in [`crate::map`].

mod brm;
mod brule;
mod brule_e;
mod dispatch;
mod error;
pub mod evaluation;
mod node;
pub mod problem;
pub mod search;
#[cfg(test)]
mod tests;

pub use dispatch::plan;
pub use error::PlanningError;
pub use evaluation::{
    EvaluationMethod, EvaluationOptions, PlanEvaluation, PlanEvaluator, evaluate_plan,
    evaluate_plan_unbiased, exact_expected_size, mean_and_standard_error,
};
pub use problem::{
    BeliefSummary, DEFAULT_BRULE_E_SAMPLES, DEFAULT_CONNECTION_RADIUS_M, MAX_PLANNER_SIZE, Plan,
    PlanProblem, PlannerConfig, PlannerKind,
};
pub use search::{BeliefModel, PlanNode, SearchGraph, SearchOutcome, SearchStats, search};
