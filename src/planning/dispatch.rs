//! [`plan`]: the one entry point above the planners. It checks the planner's size, builds the
//! problem's [`Context`] once and hands it to the planner the [`PlannerConfig`] names.

use std::time::Instant;

use super::error::{PlanningError, invalid};
use super::problem::{Context, MAX_PLANNER_SIZE, Plan, PlanProblem, PlannerConfig};
use crate::belief::EdgeCache;
use crate::lepd::LandmarkSet;

/// Plans with the chosen planner. Seeded planners are reproducible bit for bit.
pub fn plan(problem: &PlanProblem<'_>, kind: &PlannerConfig) -> Result<Plan, PlanningError> {
    let t0 = Instant::now();
    let size = match kind {
        PlannerConfig::Brule {
            max_components: Some(n),
            ..
        } => Some(("max_components", *n)),
        PlannerConfig::BruleE { samples, .. }
        | PlannerConfig::BruleEFreshCaches { samples, .. } => Some(("samples", *samples)),
        _ => None,
    };
    if let Some((field, n)) = size
        && !(1..=MAX_PLANNER_SIZE).contains(&n)
    {
        return Err(invalid(
            field,
            format!("must be in 1..={MAX_PLANNER_SIZE}, got {n}"),
        ));
    }
    let ctx = Context::new(problem)?;
    let mut plan = match kind {
        PlannerConfig::OptimisticBrm => {
            let all = LandmarkSet::full(problem.landmarks.len());
            super::brm::plan_brm(&ctx, &mut EdgeCache::new(), &all)?
        }
        PlannerConfig::PrivilegedBrm { present } => {
            let full = ctx.full_present(present);
            super::brm::plan_brm(&ctx, &mut EdgeCache::new(), &full)?
        }
        PlannerConfig::Brule {
            max_components,
            seed,
        } => super::brule::plan_brule(&ctx, *max_components, *seed)?,
        PlannerConfig::BruleE { samples, seed } => {
            super::brule_e::plan_brule_e(&ctx, *samples, *seed, t0, true)?
        }
        PlannerConfig::BruleEFreshCaches { samples, seed } => {
            super::brule_e::plan_brule_e(&ctx, *samples, *seed, t0, false)?
        }
    };
    plan.planning_time_s = t0.elapsed().as_secs_f64();
    Ok(plan)
}
