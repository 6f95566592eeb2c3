//! BRULE-E, the "expected BRM" baseline (docs/REFERENCE.md, BRULE-E and the baselines): draw
//! N landmark configurations, plan a BRM in each, and return the candidate with the smallest
//! mean size over the same N configurations. Failed inner plans are dropped; identical candidates are
//! evaluated once (the reference evaluates duplicates again, with the same result). By
//! default one edge cache serves every inner search and the evaluation (its key includes the
//! present set), so configurations that agree near an edge share its transform; with
//! `share_cache = false` every inner search and every evaluation sample starts from an
//! empty cache, as the reference does (same plan, more edge simulations).
//!
//! Each distinct configuration once (issue 23): with few uncertain landmarks many of the N
//! samples are the same configuration, and everything BRULE-E computes for a sample (its
//! inner BRM search, the candidates' rollouts in it, the chosen plan's rollout in it) is a
//! function of the configuration alone: the search graph, the per-edge landmark lists and
//! the edge cache are shared by all samples, and the cache returns a function of its key
//! (see [`EdgeCache`]). So [`plan_brule_e`] computes each of those once per distinct
//! configuration and then replays the samples in their original order, reading the cached
//! per-configuration result: every sum (the candidates' totals, the search counters) adds
//! the same values in the same order as the per-sample loop, so the plan, its objective and
//! every reported number are the same bit for bit ([`plan_brule_e_per_sample`], kept as the
//! reference run and the tests' oracle). Not weighting by count (`count * size`) on purpose:
//! that changes the floating-point sum and hence possibly the chosen plan.

use std::collections::BTreeMap;
use std::time::Instant;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::brm::search_brm;
use super::error::PlanningError;
use super::problem::{BeliefSummary, Context, Plan};
use super::search::SearchStats;
use crate::belief::{EdgeCache, GaussianBelief};
use crate::lepd::{LandmarkIndex, LandmarkSet};

/// The N sampled configurations grouped by equality: the distinct ones in order of first
/// occurrence, and for every sample (in sample order) the index of its configuration.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SampledConfigurations {
    /// The distinct full present sets, in order of first occurrence among the samples.
    pub distinct: Vec<LandmarkSet>,
    /// For every sample, in sample order, its index into `distinct`.
    pub class_of_sample: Vec<usize>,
}

impl SampledConfigurations {
    /// Groups `samples` (full present sets). The lookup is a `BTreeMap` keyed by the sorted
    /// member list: the numbering is by first occurrence, never by a map's iteration order.
    pub fn group(samples: Vec<LandmarkSet>) -> Self {
        let mut index: BTreeMap<Vec<LandmarkIndex>, usize> = BTreeMap::new();
        let mut distinct = Vec::new();
        let mut class_of_sample = Vec::with_capacity(samples.len());
        for s in samples {
            let next = distinct.len();
            let k = *index.entry(s.iter().collect()).or_insert(next);
            if k == next {
                distinct.push(s);
            }
            class_of_sample.push(k);
        }
        Self {
            distinct,
            class_of_sample,
        }
    }

    /// The configuration of every sample, in sample order.
    fn per_sample(&self) -> impl Iterator<Item = &LandmarkSet> + '_ {
        self.class_of_sample
            .iter()
            .filter_map(|&k| self.distinct.get(k))
    }
}

/// The N configurations BRULE-E draws with `seed` (full present sets: non-members included),
/// grouped: the same ChaCha8 stream as the planner.
pub(crate) fn sample_configurations(
    ctx: &Context<'_, '_>,
    samples: usize,
    seed: u64,
) -> SampledConfigurations {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    SampledConfigurations::group(
        (0..samples)
            .map(|_| ctx.full_present(&ctx.problem.lepd.sample(&mut rng)))
            .collect(),
    )
}

fn check_samples(samples: usize) -> Result<(), PlanningError> {
    if samples == 0 {
        return Err(PlanningError::InvalidProblem {
            field: "samples".into(),
            message: "BRULE-E needs at least one sample".into(),
        });
    }
    Ok(())
}

/// Adds one inner search's counters to the running total.
fn add_stats(total: &mut SearchStats, s: &SearchStats) {
    total.expansions += s.expansions;
    total.successors += s.successors;
    total.queued += s.queued;
    total.timed_out |= s.timed_out;
}

/// Graph-index steps of every candidate path (for [`Context::rollout`]).
fn candidate_steps(
    ctx: &Context<'_, '_>,
    candidates: &[Vec<usize>],
) -> Result<Vec<Vec<(usize, usize)>>, PlanningError> {
    candidates
        .iter()
        .map(|path| {
            ctx.indices(
                &path
                    .iter()
                    .map(|&i| ctx.graph.plan_node(i))
                    .collect::<Vec<_>>(),
            )
        })
        .collect()
}

/// The index and total of the smallest total (the first on ties; NaN never wins).
fn best_candidate(totals: &[f64]) -> (usize, f64) {
    totals.iter().enumerate().fold(
        (0, f64::INFINITY),
        |acc, (i, &t)| if t < acc.1 { (i, t) } else { acc },
    )
}

/// The plan of `path` with its per-node summary: the N per-sample rollouts `rollouts` (sample
/// order) as an equally weighted mixture.
fn summarise(
    ctx: &Context<'_, '_>,
    path: &[usize],
    rollouts: &[&[GaussianBelief]],
    final_size: f64,
    stats: SearchStats,
) -> Plan {
    let p = ctx.problem;
    let n = rollouts.len() as f64;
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
    Plan {
        nodes: path.iter().map(|&i| ctx.graph.plan_node(i)).collect(),
        waypoints: ctx.waypoints(path),
        beliefs,
        final_size,
        planning_time_s: 0.0,
        stats,
    }
}

/// A BRULE-E plan from `samples` configurations drawn with `seed`; `share_cache`: one edge
/// cache for everything, and each distinct configuration searched and evaluated once (false:
/// the reference's cost, [`plan_brule_e_per_sample`] with a fresh cache per inner search and
/// per evaluation sample). Both give the same plan bit for bit.
pub(crate) fn plan_brule_e(
    ctx: &Context<'_, '_>,
    samples: usize,
    seed: u64,
    t0: Instant,
    share_cache: bool,
) -> Result<Plan, PlanningError> {
    check_samples(samples)?;
    let configs = sample_configurations(ctx, samples, seed);
    if share_cache {
        plan_deduplicated(ctx, &configs, t0)
    } else {
        plan_brule_e_per_sample(ctx, &configs, t0, false)
    }
}

/// BRULE-E computing each distinct configuration of `configs` once (see the module docs):
/// one inner search per distinct configuration, each candidate rolled out once per distinct
/// configuration, and the samples replayed in order over those cached results.
fn plan_deduplicated(
    ctx: &Context<'_, '_>,
    configs: &SampledConfigurations,
    t0: Instant,
) -> Result<Plan, PlanningError> {
    let p = ctx.problem;
    let mut cache = EdgeCache::new();
    // One inner search per distinct configuration (its result depends on nothing else).
    let searches: Vec<Result<(SearchStats, Vec<usize>), PlanningError>> = configs
        .distinct
        .iter()
        .map(|c| search_brm(ctx, &mut cache, c).map(|out| (out.stats, out.path)))
        .collect();
    // Replay the samples in order: the counters add up as if every sample had searched, and
    // the last failure is the last failing sample's.
    let mut stats = SearchStats {
        distinct_configurations: configs.distinct.len(),
        ..SearchStats::default()
    };
    let mut last_err = PlanningError::Unreachable;
    for &k in &configs.class_of_sample {
        match searches.get(k) {
            Some(Ok((s, _))) => add_stats(&mut stats, s),
            Some(Err(e)) => last_err = e.clone(),
            None => {}
        }
    }
    // Candidates in order of first appearance among the samples: a path first appears at the
    // first sample of some configuration, and configurations are numbered by first sample, so
    // this is the per-sample order.
    let mut candidates: Vec<Vec<usize>> = Vec::new();
    for (_, path) in searches.iter().flatten() {
        if !candidates.contains(path) {
            candidates.push(path.clone());
        }
    }
    if candidates.is_empty() {
        return Err(last_err);
    }
    let steps = candidate_steps(ctx, &candidates)?;
    // Every candidate's size in a configuration, computed the first time a sample of that
    // configuration comes up; each sample then adds its configuration's sizes, in sample order.
    let mut sizes: Vec<Option<Vec<Option<f64>>>> = vec![None; configs.distinct.len()];
    let mut totals = vec![0.0; candidates.len()];
    let mut evaluated = 0usize;
    for &k in &configs.class_of_sample {
        if evaluated > 0 && p.timeout.is_some_and(|limit| t0.elapsed() > limit) {
            stats.timed_out = true;
            break;
        }
        let (Some(slot), Some(c)) = (sizes.get_mut(k), configs.distinct.get(k)) else {
            continue;
        };
        let row = slot.get_or_insert_with(|| {
            steps
                .iter()
                .map(|st| {
                    ctx.rollout(&mut cache, st, c)
                        .last()
                        .map(|last| p.metric.gaussian_size(&last.cov_in_robot))
                })
                .collect()
        });
        for (total, size) in totals.iter_mut().zip(row.iter()) {
            if let Some(size) = size {
                *total += size;
            }
        }
        evaluated += 1;
    }
    let (best, best_total) = best_candidate(&totals);
    let (Some(path), Some(st)) = (candidates.get(best), steps.get(best)) else {
        return Err(PlanningError::Unreachable);
    };
    // The chosen plan's rollout once per distinct configuration, listed per sample.
    let class_rollouts: Vec<Vec<GaussianBelief>> = configs
        .distinct
        .iter()
        .map(|c| ctx.rollout(&mut cache, st, c))
        .collect();
    let rollouts: Vec<&[GaussianBelief]> = configs
        .class_of_sample
        .iter()
        .filter_map(|&k| class_rollouts.get(k).map(Vec::as_slice))
        .collect();
    Ok(summarise(
        ctx,
        path,
        &rollouts,
        best_total / evaluated.max(1) as f64,
        stats,
    ))
}

/// BRULE-E one sample at a time, every sample searched and evaluated even when its
/// configuration came up before (the reference's algorithm); `share_cache = false` also
/// gives every inner search and every evaluation sample an empty edge cache (the reference's
/// cost). [`plan_brule_e`] uses it for `share_cache = false`; the tests use it as the oracle
/// of the deduplicated planner.
pub(crate) fn plan_brule_e_per_sample(
    ctx: &Context<'_, '_>,
    configs: &SampledConfigurations,
    t0: Instant,
    share_cache: bool,
) -> Result<Plan, PlanningError> {
    let p = ctx.problem;
    let mut cache = EdgeCache::new();
    let mut stats = SearchStats {
        distinct_configurations: configs.distinct.len(),
        ..SearchStats::default()
    };
    let mut candidates: Vec<Vec<usize>> = Vec::new();
    let mut last_err = PlanningError::Unreachable;
    for c in configs.per_sample() {
        if !share_cache {
            cache = EdgeCache::new();
        }
        match search_brm(ctx, &mut cache, c) {
            Ok(out) => {
                add_stats(&mut stats, &out.stats);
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
    let steps = candidate_steps(ctx, &candidates)?;
    let mut totals = vec![0.0; candidates.len()];
    let mut evaluated = 0usize;
    for c in configs.per_sample() {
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
    let (best, best_total) = best_candidate(&totals);
    let (Some(path), Some(st)) = (candidates.get(best), steps.get(best)) else {
        return Err(PlanningError::Unreachable);
    };
    let rollouts: Vec<_> = configs
        .per_sample()
        .map(|c| ctx.rollout(&mut cache, st, c))
        .collect();
    let rollouts: Vec<&[GaussianBelief]> = rollouts.iter().map(Vec::as_slice).collect();
    Ok(summarise(
        ctx,
        path,
        &rollouts,
        best_total / evaluated.max(1) as f64,
        stats,
    ))
}
