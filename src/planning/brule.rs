//! BRULE: the BRM search over Gaussian-mixture beliefs whose components are keyed by partial
//! landmark-presence assignments (see [`crate::belief::mixture`]), optionally bounded to K
//! components by weighted sampling without replacement. One seeded ChaCha8 generator per plan
//! call, shared by every expansion (as the reference does), so a plan is reproducible.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::error::PlanningError;
use super::problem::{BeliefSummary, Context, Plan};
use super::search::{BeliefModel, search};
use crate::belief::{EdgeCache, EdgeLandmarks, EdgeQuery, MixtureBelief, SizeBelow};

struct BruleModel<'c, 'p, 'a> {
    ctx: &'c Context<'p, 'a>,
    cache: EdgeCache,
    max_components: Option<usize>,
    rng: ChaCha8Rng,
}

impl BeliefModel for BruleModel<'_, '_, '_> {
    type Belief = MixtureBelief;

    fn successor(
        &mut self,
        belief: &MixtureBelief,
        from: usize,
        to: usize,
        edge: usize,
        bound: f64,
    ) -> Result<Option<(MixtureBelief, f64)>, PlanningError> {
        let ctx = self.ctx;
        let Some(near) = ctx.edges.get(edge) else {
            return Err(PlanningError::InvalidPlan(format!("unknown edge {edge}")));
        };
        let problem = ctx.problem;
        let target = ctx.graph.position(to);
        let start = *belief.world_from_robot();
        let cache = &mut self.cache;
        Ok(belief.propagate_below(
            problem.lepd.as_ref(),
            EdgeLandmarks {
                near_members: &near.members,
                near_always_present: &near.always,
            },
            self.max_components,
            &mut self.rng,
            SizeBelow {
                metric: &problem.metric,
                bound,
            },
            &mut |present| {
                let edge = EdgeQuery {
                    from,
                    to,
                    start: &start,
                    target: &target,
                };
                cache.get(&problem.models, problem.landmarks, edge, present)
            },
        )?)
    }
}

/// A BRULE plan with at most `max_components` components (`None`: exact mixture).
pub(crate) fn plan_brule(
    ctx: &Context<'_, '_>,
    max_components: Option<usize>,
    seed: u64,
) -> Result<Plan, PlanningError> {
    let p = ctx.problem;
    let start = MixtureBelief::new(p.start_world_from_robot, p.start_cov_in_robot);
    let start_size = start.size(&p.metric);
    let mut model = BruleModel {
        ctx,
        cache: EdgeCache::new(),
        max_components,
        rng: ChaCha8Rng::seed_from_u64(seed),
    };
    let out = search(&ctx.graph, &mut model, start, start_size, p.timeout)?;
    let beliefs = out
        .beliefs
        .iter()
        .zip(&out.sizes)
        .map(|(b, &size)| BeliefSummary {
            world_from_robot: *b.world_from_robot(),
            weights: b.weights().collect(),
            covariances: b.components().iter().map(|c| c.cov_in_robot).collect(),
            size,
            log_mass_tracked: b.log_mass_tracked(),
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
