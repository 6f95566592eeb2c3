//! An unbiased evaluation of a chosen plan: its expected size (the metric's expectation over
//! the LEPD's landmark configurations) computed independently of the planner's own figure.
//!
//! Why: bounded BRULE (K below the number of components) estimates the expected size from K
//! sampled components and then selects the plan whose estimate is smallest, so its reported
//! figure is biased low in size (high in mass). This module rolls the plan out
//! deterministically in configurations: exactly, over every presence pattern of the LEPD
//! members near the plan's edges (the only ones the rollout can see) weighted by their exact
//! marginal probabilities, when there are few enough patterns; otherwise by Monte Carlo over
//! configurations drawn from the LEPD, with its standard error.
//!
//! In: a [`PlanProblem`] and a plan's node sequence. Out: a [`PlanEvaluation`]. Also the
//! rollout under one configuration ([`evaluate_plan`], [`PlanEvaluator`]) that it and the
//! experiments' regret use.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::error::PlanningError;
use super::problem::{Context, PlanProblem};
use super::search::PlanNode;
use crate::belief::{EdgeCache, landmarks_near_segment};
use crate::lepd::LandmarkSet;

/// Margin added to the sensor range when collecting the landmarks near the plan, m: a
/// superset of the landmarks the rollout can see only adds patterns of equal size, so the
/// exact answer does not depend on how the edge pre-filter treats a landmark exactly at range.
const NEAR_MARGIN_M: f64 = 1e-6;

/// How to evaluate.
#[derive(Clone, Debug, PartialEq)]
pub struct EvaluationOptions {
    /// Enumerate exactly when the members near the plan have at most this many presence
    /// patterns (2^m for m members).
    pub max_exact_patterns: usize,
    /// Otherwise draw this many configurations (>= 2).
    pub monte_carlo_samples: usize,
    /// Seed of the configurations' ChaCha8 generator.
    pub seed: u64,
}

impl Default for EvaluationOptions {
    fn default() -> Self {
        Self {
            max_exact_patterns: 4096,
            monte_carlo_samples: 1000,
            seed: 1,
        }
    }
}

/// How an evaluation was computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EvaluationMethod {
    /// Every presence pattern of the members near the plan, with its exact probability.
    Exact,
    /// Configurations drawn from the LEPD.
    MonteCarlo,
}

/// The unbiased evaluation of one plan.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanEvaluation {
    /// Expected size at the goal over the LEPD (for the box metric: the expected probability
    /// outside the box, 1 - expected mass).
    pub expected_size: f64,
    /// Standard error of `expected_size` (0 when exact).
    pub standard_error: f64,
    /// How it was computed.
    pub method: EvaluationMethod,
    /// Patterns enumerated (exact) or configurations drawn (Monte Carlo).
    pub configurations: usize,
    /// LEPD members near the plan's edges (those whose presence can change the rollout).
    pub members_near_plan: usize,
}

/// The LEPD members within sensor range (plus [`NEAR_MARGIN_M`]) of the plan's segments.
fn members_near_plan(problem: &PlanProblem<'_>, nodes: &[PlanNode]) -> LandmarkSet {
    let position = |n: &PlanNode| match n {
        PlanNode::Start => Some(crate::geometry::position(&problem.start_world_from_robot)),
        PlanNode::Goal => Some(problem.goal),
        PlanNode::Node(i) => problem.roadmap.nodes().get(*i).copied(),
    };
    let points: Vec<_> = nodes.iter().filter_map(position).collect();
    let range = problem.models.max_sensor_range_m + NEAR_MARGIN_M;
    let members = problem.lepd.members();
    points
        .windows(2)
        .flat_map(|w| landmarks_near_segment(problem.landmarks, &w[0], &w[1], range))
        .filter(|&l| members.contains(l))
        .collect()
}

/// The exact expected size of the plan `nodes` if the members near it have at most
/// `max_patterns` presence patterns (`None` otherwise): every pattern's rollout weighted by
/// its exact marginal probability. `evaluator` must be one of `problem` (its edge cache is
/// reused; cached transforms do not depend on evaluation order, so neither does the result).
pub fn exact_expected_size(
    problem: &PlanProblem<'_>,
    evaluator: &mut PlanEvaluator<'_, '_>,
    nodes: &[PlanNode],
    max_patterns: usize,
) -> Result<Option<PlanEvaluation>, PlanningError> {
    let near = members_near_plan(problem, nodes);
    let m = near.len();
    let patterns = u32::try_from(m)
        .ok()
        .and_then(|m| 1usize.checked_shl(m))
        .unwrap_or(usize::MAX);
    if patterns > max_patterns {
        return Ok(None);
    }
    let mut total = 0.0;
    let mut count = 0usize;
    for (assignment, log_p) in problem.lepd.log_marginals(&near) {
        let p = log_p.exp();
        if p == 0.0 {
            continue;
        }
        total += p * evaluator.size(nodes, assignment.present())?;
        count += 1;
    }
    Ok(Some(PlanEvaluation {
        expected_size: total,
        standard_error: 0.0,
        method: EvaluationMethod::Exact,
        configurations: count,
        members_near_plan: m,
    }))
}

/// Evaluates the plan `nodes` (Start first, Goal last) without bias: exactly when
/// affordable ([`exact_expected_size`]), else by Monte Carlo over configurations drawn from
/// the LEPD, with its standard error.
pub fn evaluate_plan_unbiased(
    problem: &PlanProblem<'_>,
    nodes: &[PlanNode],
    options: &EvaluationOptions,
) -> Result<PlanEvaluation, PlanningError> {
    let mut evaluator = PlanEvaluator::new(problem)?;
    if let Some(exact) =
        exact_expected_size(problem, &mut evaluator, nodes, options.max_exact_patterns)?
    {
        return Ok(exact);
    }
    let n = options.monte_carlo_samples.max(2);
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut sizes = Vec::with_capacity(n);
    for _ in 0..n {
        let present = problem.lepd.sample(&mut rng);
        sizes.push(evaluator.size(nodes, &present)?);
    }
    let (mean, se) = mean_and_standard_error(&sizes);
    Ok(PlanEvaluation {
        expected_size: mean,
        standard_error: se,
        method: EvaluationMethod::MonteCarlo,
        configurations: n,
        members_near_plan: members_near_plan(problem, nodes).len(),
    })
}

/// Sample mean and its standard error (sample standard deviation / sqrt(n); NaN for n < 2).
pub fn mean_and_standard_error(values: &[f64]) -> (f64, f64) {
    let n = values.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, f64::NAN);
    }
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64;
    (mean, (var / n as f64).sqrt())
}

/// The size (problem's metric) of the deterministic covariance rollout of `nodes` from the
/// problem's start belief, with the LEPD members in `present` present (non-members are
/// always present). For many evaluations of one problem use [`PlanEvaluator`].
pub fn evaluate_plan(
    problem: &PlanProblem<'_>,
    nodes: &[PlanNode],
    present: &LandmarkSet,
) -> Result<f64, PlanningError> {
    PlanEvaluator::new(problem)?.size(nodes, present)
}

/// Evaluates many plans and configurations of one problem, reusing edge transforms.
pub struct PlanEvaluator<'p, 'a> {
    ctx: Context<'p, 'a>,
    cache: EdgeCache,
}

impl<'p, 'a> PlanEvaluator<'p, 'a> {
    /// Validates the problem and builds its search graph.
    pub fn new(problem: &'p PlanProblem<'a>) -> Result<Self, PlanningError> {
        Ok(Self {
            ctx: Context::new(problem)?,
            cache: EdgeCache::new(),
        })
    }

    /// See [`evaluate_plan`].
    pub fn size(
        &mut self,
        nodes: &[PlanNode],
        present: &LandmarkSet,
    ) -> Result<f64, PlanningError> {
        let steps = self.ctx.indices(nodes)?;
        let full = self.ctx.full_present(present);
        let beliefs = self.ctx.rollout(&mut self.cache, &steps, &full);
        let last = beliefs
            .last()
            .map_or(self.ctx.problem.start_cov_in_robot, |b| b.cov_in_robot);
        Ok(self.ctx.problem.metric.gaussian_size(&last))
    }
}
