//! The belief roadmap (BRM) with a known set of present landmarks: single-Gaussian beliefs
//! moved by cached one-step edge transforms. Serves the optimistic BRM (everything present),
//! the privileged BRM (the true configuration) and BRULE-E's inner searches.

use super::error::PlanningError;
use super::problem::{BeliefSummary, Context, Plan};
use super::search::{BeliefModel, SearchOutcome, search};
use crate::belief::{EdgeCache, GaussianBelief};
use crate::lepd::LandmarkSet;

struct BrmModel<'c, 'p, 'a> {
    ctx: &'c Context<'p, 'a>,
    cache: &'c mut EdgeCache,
    present: &'c LandmarkSet,
}

impl BeliefModel for BrmModel<'_, '_, '_> {
    type Belief = GaussianBelief;

    fn successor(
        &mut self,
        belief: &GaussianBelief,
        from: usize,
        to: usize,
        edge: usize,
        bound: f64,
    ) -> Result<Option<(GaussianBelief, f64)>, PlanningError> {
        let b = self
            .ctx
            .gaussian_step(self.cache, belief, from, to, edge, self.present);
        let s = self
            .ctx
            .problem
            .metric
            .mixture_size_below(&[(1.0, &b.cov_in_robot)], bound);
        Ok(s.map(|s| (b, s)))
    }
}

/// The BRM search with the full present set `present` (non-members included).
pub(crate) fn search_brm(
    ctx: &Context<'_, '_>,
    cache: &mut EdgeCache,
    present: &LandmarkSet,
) -> Result<SearchOutcome<GaussianBelief>, PlanningError> {
    let start = ctx.start_belief();
    let start_size = ctx.problem.metric.gaussian_size(&start.cov_in_robot);
    let mut model = BrmModel {
        ctx,
        cache,
        present,
    };
    search(
        &ctx.graph,
        &mut model,
        start,
        start_size,
        ctx.problem.timeout,
    )
}

/// A BRM plan with the full present set `present`.
pub(crate) fn plan_brm(
    ctx: &Context<'_, '_>,
    cache: &mut EdgeCache,
    present: &LandmarkSet,
) -> Result<Plan, PlanningError> {
    let out = search_brm(ctx, cache, present)?;
    let beliefs = out
        .beliefs
        .iter()
        .zip(&out.sizes)
        .map(|(b, &size)| BeliefSummary {
            world_from_robot: b.world_from_robot,
            weights: vec![1.0],
            covariances: vec![b.cov_in_robot],
            size,
            log_mass_tracked: 0.0,
        })
        .collect();
    Ok(Plan {
        nodes: out.path.iter().map(|&i| ctx.graph.plan_node(i)).collect(),
        waypoints: ctx.waypoints(&out.path),
        beliefs,
        final_size: out.sizes.last().copied().unwrap_or(f64::NAN),
        planning_time_s: 0.0,
        stats: out.stats,
    })
}
