//! BRULE-E, the "expected BRM" baseline (docs/REFERENCE.md, BRULE-E and the baselines): draw
//! N landmark configurations, plan a BRM in each, and return the candidate with the smallest
//! mean size over the same N configurations. Failed inner plans are dropped; identical candidates are
//! evaluated once (the reference evaluates duplicates again, with the same result). By
//! default one edge cache serves every inner search and the evaluation (its key includes the
//! present set), so configurations that agree near an edge share its transform; with
//! `share_cache = false` every inner search and every evaluation sample starts from an
//! empty cache, as the reference does (same plan, more edge simulations).

use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::brm::search_brm;
use super::problem::{BeliefSummary, Context, Plan, PlanningError};
use super::search::SearchStats;
use crate::belief::EdgeCache;
use crate::lepd::LandmarkSet;

/// A BRULE-E plan from `samples` configurations drawn with `seed`; `share_cache`: one edge
/// cache for everything (false: a fresh one per inner search and per evaluation sample).
pub(crate) fn plan_brule_e(
    ctx: &Context<'_, '_>,
    samples: usize,
    seed: u64,
    t0: Instant,
    share_cache: bool,
) -> Result<Plan, PlanningError> {
    let p = ctx.problem;
    if samples == 0 {
        return Err(PlanningError::InvalidProblem {
            field: "samples".into(),
            message: "BRULE-E needs at least one sample".into(),
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let configs: Vec<LandmarkSet> = (0..samples)
        .map(|_| ctx.full_present(&p.lepd.sample(&mut rng)))
        .collect();
    let mut cache = EdgeCache::new();
    let mut stats = SearchStats::default();
    let mut candidates: Vec<Vec<usize>> = Vec::new();
    let mut last_err = PlanningError::Unreachable;
    for c in &configs {
        if !share_cache {
            cache = EdgeCache::new();
        }
        match search_brm(ctx, &mut cache, c) {
            Ok(out) => {
                stats.expansions += out.stats.expansions;
                stats.successors += out.stats.successors;
                stats.queued += out.stats.queued;
                stats.timed_out |= out.stats.timed_out;
                if !candidates.contains(&out.path) {
                    candidates.push(out.path);
                }
            }
            Err(e) => last_err = e,
        }
    }
    if candidates.is_empty() {
        return Err(last_err);
    }
    // Evaluate every candidate on every sample (overall timeout checked between samples).
    let steps: Vec<Vec<(usize, usize)>> = candidates
        .iter()
        .map(|path| {
            ctx.indices(
                &path
                    .iter()
                    .map(|&i| ctx.graph.plan_node(i))
                    .collect::<Vec<_>>(),
            )
        })
        .collect::<Result<_, _>>()?;
    let mut totals = vec![0.0; candidates.len()];
    let mut evaluated = 0usize;
    for c in &configs {
        if evaluated > 0 && p.timeout.is_some_and(|limit| t0.elapsed() > limit) {
            stats.timed_out = true;
            break;
        }
        if !share_cache {
            cache = EdgeCache::new();
        }
        for (total, st) in totals.iter_mut().zip(&steps) {
            let beliefs = ctx.rollout(&mut cache, st, c);
            if let Some(last) = beliefs.last() {
                *total += p.metric.gaussian_size(&last.cov_in_robot);
            }
        }
        evaluated += 1;
    }
    let (best, best_total) =
        totals.iter().enumerate().fold(
            (0, f64::INFINITY),
            |acc, (i, &t)| if t < acc.1 { (i, t) } else { acc },
        );
    let (Some(path), Some(st)) = (candidates.get(best), steps.get(best)) else {
        return Err(PlanningError::Unreachable);
    };
    // Per-node summary: the N rollouts as an equally weighted mixture.
    let rollouts: Vec<_> = configs
        .iter()
        .map(|c| ctx.rollout(&mut cache, st, c))
        .collect();
    let n = configs.len() as f64;
    let beliefs = (0..path.len())
        .map(|k| {
            let covariances: Vec<_> = rollouts
                .iter()
                .filter_map(|r| r.get(k).map(|b| b.cov_in_robot))
                .collect();
            let weights = vec![1.0 / n; covariances.len()];
            let size = p
                .metric
                .mixture_size(weights.iter().copied().zip(covariances.iter()));
            BeliefSummary {
                world_from_robot: rollouts
                    .first()
                    .and_then(|r| r.get(k))
                    .map_or(p.start_world_from_robot, |b| b.world_from_robot),
                weights,
                covariances,
                size,
                log_mass_tracked: 0.0,
            }
        })
        .collect();
    Ok(Plan {
        nodes: path.iter().map(|&i| ctx.graph.plan_node(i)).collect(),
        waypoints: ctx.waypoints(path),
        beliefs,
        final_size: best_total / evaluated.max(1) as f64,
        planning_time_s: 0.0,
        stats,
    })
}
