//! Planning on a belief roadmap: the roadmap itself, the BRM search, BRULE, BRULE-E and the
//! baselines. Knows nothing of ROS, images or wall-clock time beyond an optional timeout.
//!
//! In: a [`PlanProblem`] (landmarks, roadmap, LEPD, start belief, goal, models, metric;
//! built by [`PlanProblem::on_map`]) and a [`PlannerConfig`] (from a [`PlannerKind`]). Out: a
//! [`Plan`] (node sequence, waypoints, belief at every node). Entry points: [`plan`],
//! [`evaluate_plan`] / [`PlanEvaluator`], and [`evaluate_plan_unbiased`] (the chosen plan's
//! expected size, exact or Monte Carlo, independent of the planner).

mod brm;
mod brule;
mod brule_e;
pub mod evaluation;
pub mod problem;
pub mod roadmap;
pub mod search;
#[cfg(test)]
mod tests;

pub use evaluation::{
    EvaluationMethod, EvaluationOptions, PlanEvaluation, evaluate_plan_unbiased,
    exact_expected_size, mean_and_standard_error,
};
pub use problem::{
    BeliefSummary, DEFAULT_BRULE_E_SAMPLES, DEFAULT_CONNECTION_RADIUS_M, MAX_PLANNER_SIZE, Plan,
    PlanEvaluator, PlanProblem, PlannerConfig, PlannerKind, PlanningError, evaluate_plan, plan,
};
pub use roadmap::{Roadmap, RoadmapError};
pub use search::{BeliefModel, PlanNode, SearchGraph, SearchOutcome, SearchStats, search};
