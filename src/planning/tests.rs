//! Planner tests against ground truth: shortest paths (search), brute-force enumeration of
//! every landmark configuration (BRULE), and the paper's mutex stress scenario.

use std::collections::BinaryHeap;
use std::sync::Arc;

use nalgebra::{Matrix3, Point2};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::problem::Context;
use super::*;
use crate::belief::{
    EdgeCache, EdgeLandmarks, MixtureBelief, PlanningModels, SizeBelow, UncertaintyMetric,
};
use crate::geometry::pose;
use crate::lepd::{
    Assignment, Conditioned, Independent, LandmarkSet, Latent, Lepd, Mutex, Product, Table,
};
use crate::map::Roadmap;

// ---------------------------------------------------------------- search on a toy model

/// Size = accumulated edge length: the search must return the shortest path.
struct LengthModel<'g>(&'g SearchGraph);

impl BeliefModel for LengthModel<'_> {
    type Belief = f64;
    fn successor(
        &mut self,
        b: &f64,
        from: usize,
        to: usize,
        _edge: usize,
        _bound: f64,
    ) -> Result<Option<(f64, f64)>, PlanningError> {
        let d = b + (self.0.position(from) - self.0.position(to)).norm();
        Ok(Some((d, d)))
    }
}

fn dijkstra(g: &SearchGraph) -> f64 {
    #[derive(PartialEq)]
    struct S(f64, usize);
    impl Eq for S {}
    impl PartialOrd for S {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for S {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            o.0.total_cmp(&self.0)
        }
    }
    let mut dist = vec![f64::INFINITY; g.len()];
    dist[g.start()] = 0.0;
    let mut h = BinaryHeap::from([S(0.0, g.start())]);
    while let Some(S(d, u)) = h.pop() {
        if d > dist[u] || u == g.goal() {
            continue;
        }
        for &(v, _) in g.neighbours(u) {
            let nd = d + (g.position(u) - g.position(v)).norm();
            if nd < dist[v] {
                dist[v] = nd;
                h.push(S(nd, v));
            }
        }
    }
    dist[g.goal()]
}

#[test]
fn search_with_additive_size_finds_the_shortest_path() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..30 {
        let n = rng.random_range(4..15usize);
        let nodes: Vec<_> = (0..n)
            .map(|_| Point2::new(rng.random_range(0.0..10.0), rng.random_range(0.0..10.0)))
            .collect();
        let mut edges: Vec<(usize, usize)> = (1..n).map(|i| (rng.random_range(0..i), i)).collect();
        for _ in 0..n {
            let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
            if a != b {
                edges.push((a, b));
            }
        }
        let rm = Roadmap::new(nodes, &edges).unwrap();
        let g = SearchGraph::new(&rm, Point2::new(0.0, 0.0), Point2::new(10.0, 10.0), 6.0);
        let Ok(g) = g else { continue };
        let out = search(&g, &mut LengthModel(&g), 0.0, 0.0, None).unwrap();
        let best = dijkstra(&g);
        let size = *out.sizes.last().unwrap();
        assert!((size - best).abs() < 1e-9, "{size} vs {best}");
        // the path is simple, starts at start, ends at goal, and its length is its size
        assert_eq!(out.path.first(), Some(&g.start()));
        assert_eq!(out.path.last(), Some(&g.goal()));
        let mut seen = out.path.clone();
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(seen.len(), out.path.len());
        let len: f64 = out
            .path
            .windows(2)
            .map(|w| (g.position(w[0]) - g.position(w[1])).norm())
            .sum();
        assert!((len - size).abs() < 1e-9);
    }
}

#[test]
fn start_and_goal_connect_strictly_within_the_radius_and_never_directly() {
    let rm = Roadmap::new(
        vec![Point2::new(5.0, 0.0), Point2::new(10.0, 0.0)],
        &[(0, 1)],
    )
    .unwrap();
    // start (0,0) is exactly 5 m from node 0: not joined (strict) -> error
    let err = SearchGraph::new(&rm, Point2::new(0.0, 0.0), Point2::new(6.0, 0.0), 5.0);
    assert!(matches!(err, Err(PlanningError::NoNodeNearStart { .. })));
    let g = SearchGraph::new(&rm, Point2::new(0.0, 0.0), Point2::new(1.0, 0.0), 5.5).unwrap();
    assert!(g.edge_between(g.start(), g.goal()).is_none());
    let err = SearchGraph::new(&rm, Point2::new(5.0, 0.0), Point2::new(50.0, 0.0), 5.5);
    assert!(matches!(err, Err(PlanningError::NoNodeNearGoal { .. })));
}

// ---------------------------------------------------------------- scenarios

struct Scenario {
    landmarks: Vec<Point2<f64>>,
    roadmap: Roadmap,
    lepd: Arc<dyn Lepd>,
    start: Point2<f64>,
    goal: Point2<f64>,
    radius: f64,
    range: f64,
}

impl Scenario {
    fn problem(&self) -> PlanProblem<'_> {
        let models = PlanningModels {
            max_sensor_range_m: self.range,
            ..Default::default()
        };
        PlanProblem {
            landmarks: &self.landmarks,
            roadmap: &self.roadmap,
            lepd: self.lepd.clone(),
            start_world_from_robot: pose(self.start.x, self.start.y, 0.0),
            start_cov_in_robot: models.initial_covariance(),
            goal: self.goal,
            connection_radius_m: self.radius,
            models,
            metric: UncertaintyMetric::default(),
            timeout: None,
        }
    }
}

fn stress(lepd: Arc<dyn Lepd>) -> Scenario {
    Scenario {
        landmarks: vec![Point2::new(3.0, 4.0), Point2::new(3.0, -4.0)],
        roadmap: Roadmap::new(
            vec![
                Point2::new(3.0, 3.0),
                Point2::new(3.0, 0.0),
                Point2::new(3.0, -3.0),
            ],
            &[(0, 1), (1, 2)],
        )
        .unwrap(),
        lepd,
        start: Point2::new(0.0, 0.0),
        goal: Point2::new(6.0, 0.0),
        radius: 5.0,
        range: 3.0,
    }
}

fn visits(plan: &Plan, n: usize) -> bool {
    plan.nodes.contains(&PlanNode::Node(n))
}

#[test]
fn brule_visits_both_mutex_landmarks() {
    let sc = stress(mutex(&[0, 1]));
    let p = sc.problem();
    for kind in [
        PlannerConfig::Brule {
            max_components: None,
            seed: 0,
        },
        PlannerConfig::Brule {
            max_components: Some(10),
            seed: 3,
        },
    ] {
        let plan = plan(&p, &kind).unwrap();
        assert!(
            visits(&plan, 0) && visits(&plan, 2),
            "{kind:?}: {:?}",
            plan.nodes
        );
        assert_eq!(plan.nodes.len(), 5);
    }
}

#[test]
fn brule_e_visits_only_one_mutex_landmark_whatever_its_sample_count() {
    let sc = stress(mutex(&[0, 1]));
    let p = sc.problem();
    for samples in [1, 3, 10, 30] {
        for seed in 0..2 {
            let plan = plan(&p, &PlannerConfig::BruleE { samples, seed }).unwrap();
            assert!(
                visits(&plan, 0) != visits(&plan, 2),
                "N={samples} seed={seed}: {:?}",
                plan.nodes
            );
        }
    }
}

/// On the independent stress map every start-to-goal path can be listed, so each planner's
/// answer is checked against brute force: the exact BRULE plan's own size is its expected size
/// over the four configurations, and no path does better; the optimistic BRM's size is its
/// plan's size with both landmarks present; BRULE-E's objective lies within the sizes of its
/// plan over the configurations.
#[test]
fn independent_stress_variant_plans_agree_with_brute_force() {
    let sc = stress(independent(&[(0, 0.5), (1, 0.5)]));
    let p = sc.problem();
    let n = |v: &[usize]| -> Vec<PlanNode> {
        std::iter::once(PlanNode::Start)
            .chain(v.iter().map(|&i| PlanNode::Node(i)))
            .chain(std::iter::once(PlanNode::Goal))
            .collect()
    };
    // Every simple path of S - {0, 1, 2} - G over the edges 0-1 and 1-2.
    let paths: Vec<Vec<PlanNode>> = [
        &[0][..],
        &[1],
        &[2],
        &[0, 1],
        &[1, 0],
        &[1, 2],
        &[2, 1],
        &[0, 1, 2],
        &[2, 1, 0],
    ]
    .iter()
    .map(|v| n(v))
    .collect();
    let best = paths
        .iter()
        .map(|path| expected_size_brute_force(&p, path))
        .fold(f64::INFINITY, f64::min);
    assert!(best.is_finite() && best > 0.0 && best < 1.0, "{best}");

    let exact = plan(
        &p,
        &PlannerConfig::Brule {
            max_components: None,
            seed: 0,
        },
    )
    .unwrap();
    let exact_expected = expected_size_brute_force(&p, &exact.nodes);
    assert!(
        (exact.final_size - exact_expected).abs() < 1e-9,
        "BRULE's size {} is not its plan's expected size {exact_expected}",
        exact.final_size
    );
    assert!(
        exact_expected <= best + 1e-9,
        "BRULE {:?}: {exact_expected} > best path {best}",
        exact.nodes
    );

    let mut ev = PlanEvaluator::new(&p).unwrap();
    let configs: Vec<LandmarkSet> = [&[][..], &[0], &[1], &[0, 1]]
        .iter()
        .map(|v| v.iter().copied().collect())
        .collect();
    let opt = plan(&p, &PlannerConfig::OptimisticBrm).unwrap();
    let all = ev.size(&opt.nodes, &configs[3]).unwrap();
    assert!(
        (opt.final_size - all).abs() < 1e-12,
        "{} vs {all}",
        opt.final_size
    );
    // With both present, no path beats the optimistic plan.
    for path in &paths {
        assert!(
            ev.size(path, &configs[3]).unwrap() >= all - 1e-12,
            "{path:?}"
        );
    }

    let e = plan(
        &p,
        &PlannerConfig::BruleE {
            samples: 100,
            seed: 0,
        },
    )
    .unwrap();
    let sizes: Vec<f64> = configs
        .iter()
        .map(|c| ev.size(&e.nodes, c).unwrap())
        .collect();
    let (lo, hi) = sizes
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    assert!(
        e.final_size >= lo - 1e-12 && e.final_size <= hi + 1e-12,
        "BRULE-E objective {} outside its plan's sizes {sizes:?}",
        e.final_size
    );
    assert!(expected_size_brute_force(&p, &e.nodes) >= best - 1e-12);
}

/// Sum over every full configuration of the LEPD members of P(config) * rollout size.
fn expected_size_brute_force(p: &PlanProblem<'_>, nodes: &[PlanNode]) -> f64 {
    let members: Vec<usize> = p.lepd.members().iter().collect();
    let mut ev = PlanEvaluator::new(p).unwrap();
    let mut total = 0.0;
    for bits in 0..1u64 << members.len() {
        let present: LandmarkSet = members
            .iter()
            .enumerate()
            .filter(|(j, _)| bits >> j & 1 == 1)
            .map(|(_, &l)| l)
            .collect();
        let prob = p
            .lepd
            .log_prob(&Assignment::full(p.lepd.members(), &present))
            .exp();
        if prob > 0.0 {
            total += prob * ev.size(nodes, &present).unwrap();
        }
    }
    total
}

/// Variance over the configurations of the rollout size (around `mean`), by enumeration.
fn size_variance_brute_force(p: &PlanProblem<'_>, nodes: &[PlanNode], mean: f64) -> f64 {
    let members: Vec<usize> = p.lepd.members().iter().collect();
    let mut ev = PlanEvaluator::new(p).unwrap();
    let mut total = 0.0;
    for bits in 0..1u64 << members.len() {
        let present: LandmarkSet = members
            .iter()
            .enumerate()
            .filter(|(j, _)| bits >> j & 1 == 1)
            .map(|(_, &l)| l)
            .collect();
        let prob = p
            .lepd
            .log_prob(&Assignment::full(p.lepd.members(), &present))
            .exp();
        if prob > 0.0 {
            let d = ev.size(nodes, &present).unwrap() - mean;
            total += prob * d * d;
        }
    }
    total
}

fn mutex(members: &[usize]) -> Arc<dyn Lepd> {
    Arc::new(Mutex::new(members.iter().copied().collect()).unwrap())
}

fn independent(ps: &[(usize, f64)]) -> Arc<dyn Lepd> {
    Arc::new(Independent::new(ps.to_vec()).unwrap())
}

fn random_table(rng: &mut ChaCha8Rng, members: &[usize]) -> Arc<dyn Lepd> {
    let n = members.len();
    let w: Vec<f64> = (0..1u64 << n)
        .map(|_| rng.random::<f64>().powi(3))
        .collect();
    let z: f64 = w.iter().sum();
    let rows = (0..1u64 << n)
        .map(|bits| {
            let s: LandmarkSet = members
                .iter()
                .enumerate()
                .filter(|(j, _)| bits >> j & 1 == 1)
                .map(|(_, &l)| l)
                .collect();
            (s, w[bits as usize] / z)
        })
        .collect();
    Arc::new(Table::new(members.iter().copied().collect(), rows).unwrap())
}

/// One LEPD of every kind, by `kind % 6`: independent, latent, mutex, product of a latent and
/// a mutex group, conditioned, explicit table.
fn random_lepd(rng: &mut ChaCha8Rng, members: &[usize], kind: usize) -> Arc<dyn Lepd> {
    let set: LandmarkSet = members.iter().copied().collect();
    match kind % 6 {
        0 => independent(
            &members
                .iter()
                .map(|&m| (m, rng.random_range(0.05..0.95)))
                .collect::<Vec<_>>(),
        ),
        1 => Arc::new(
            Latent::new(set, rng.random_range(0.1..0.9), rng.random_range(0.1..0.9)).unwrap(),
        ),
        2 => mutex(members),
        3 => {
            let cut = members.len() / 2;
            let (a, b) = members.split_at(cut);
            let mut parts: Vec<Arc<dyn Lepd>> = Vec::new();
            if !a.is_empty() {
                parts.push(Arc::new(
                    Latent::new(a.iter().copied().collect(), 0.3, 0.6).unwrap(),
                ));
            }
            if !b.is_empty() {
                parts.push(mutex(b));
            }
            Arc::new(Product::new(parts).unwrap())
        }
        4 => {
            // a random table conditioned on its first member's presence
            let base = random_table(rng, members);
            let mut on = Assignment::new();
            if let Some(&m) = members.first() {
                on.set(m, rng.random_bool(0.5));
            }
            match Conditioned::new(base.clone(), on) {
                Ok(c) => Arc::new(c),
                Err(_) => base,
            }
        }
        _ => random_table(rng, members),
    }
}

fn random_scenario(rng: &mut ChaCha8Rng, kind: usize) -> Scenario {
    let n_lm = rng.random_range(1..=10usize);
    let landmarks: Vec<_> = (0..n_lm)
        .map(|_| Point2::new(rng.random_range(-1.0..7.0), rng.random_range(-1.0..7.0)))
        .collect();
    // most landmarks are members; some stay always present
    let members: Vec<usize> = (0..n_lm).filter(|_| rng.random_bool(0.8)).collect();
    let lepd: Arc<dyn Lepd> = if members.is_empty() {
        Arc::new(Product::new(vec![]).unwrap())
    } else {
        random_lepd(rng, &members, kind)
    };
    Scenario {
        landmarks,
        roadmap: Roadmap::grid(Point2::new(0.0, 0.0), 3.0, 3, 3, true).unwrap(),
        lepd,
        start: Point2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)),
        goal: Point2::new(rng.random_range(5.0..7.0), rng.random_range(5.0..7.0)),
        radius: 3.5,
        range: 2.5,
    }
}

#[test]
fn unbounded_brule_equals_brute_force_over_all_configurations() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut components = 0;
    for trial in 0..18 {
        let sc = random_scenario(&mut rng, trial);
        let p = sc.problem();
        let plan = plan(
            &p,
            &PlannerConfig::Brule {
                max_components: None,
                seed: 1,
            },
        )
        .unwrap();
        let expected = expected_size_brute_force(&p, &plan.nodes);
        assert!(
            (plan.final_size - expected).abs() < 1e-9,
            "trial {trial}: {} vs {expected}",
            plan.final_size
        );
        let w: f64 = plan.beliefs.last().unwrap().weights.iter().sum();
        assert!((w - 1.0).abs() < 1e-12);
        components += plan.beliefs.last().unwrap().component_count();
    }
    // the comparison is not vacuous: the mixtures really split
    assert!(components > 40, "{components}");
}

#[test]
fn mixture_size_along_a_random_path_equals_weighted_plain_ekf_sizes() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for trial in 0..18 {
        let sc = random_scenario(&mut rng, trial);
        let p = sc.problem();
        let ctx = Context::new(&p).unwrap();
        // random simple walk from start until the goal is adjacent
        let g = &ctx.graph;
        let mut path = vec![g.start()];
        let mut steps = Vec::new();
        while path.len() < 8 {
            let at = *path.last().unwrap();
            if let Some(e) = g.edge_between(at, g.goal()) {
                steps.push((g.goal(), e));
                path.push(g.goal());
                break;
            }
            let options: Vec<_> = g
                .neighbours(at)
                .iter()
                .filter(|(v, _)| !path.contains(v) && *v != g.goal())
                .copied()
                .collect();
            if options.is_empty() {
                break;
            }
            let (v, e) = options[rng.random_range(0..options.len())];
            steps.push((v, e));
            path.push(v);
        }
        let mut belief = MixtureBelief::new(p.start_world_from_robot, p.start_cov_in_robot);
        let mut cache = EdgeCache::new();
        let members: Vec<usize> = p.lepd.members().iter().collect();
        let configs: Vec<(LandmarkSet, f64)> = (0..1u64 << members.len())
            .map(|bits| {
                let s: LandmarkSet = members
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| bits >> j & 1 == 1)
                    .map(|(_, &l)| l)
                    .collect();
                let pr = p
                    .lepd
                    .log_prob(&Assignment::full(p.lepd.members(), &s))
                    .exp();
                (s, pr)
            })
            .filter(|c| c.1 > 0.0)
            .collect();
        let rollouts: Vec<_> = configs
            .iter()
            .map(|(s, _)| ctx.rollout(&mut cache, &steps, &ctx.full_present(s)))
            .collect();
        for (k, &(to, e)) in steps.iter().enumerate() {
            let near = &ctx.edges[e];
            let start = *belief.world_from_robot();
            let target = g.position(to);
            belief = belief
                .propagate(
                    p.lepd.as_ref(),
                    EdgeLandmarks {
                        near_members: &near.members,
                        near_always_present: &near.always,
                    },
                    None,
                    &mut rng,
                    &mut |present| {
                        crate::belief::simulate_edge(
                            &p.models,
                            p.landmarks,
                            &present.iter().collect::<Vec<_>>(),
                            &start,
                            &target,
                        )
                    },
                )
                .unwrap();
            let mixture = belief.size(&p.metric);
            let brute: f64 = configs
                .iter()
                .zip(&rollouts)
                .map(|((_, pr), r)| pr * p.metric.gaussian_size(&r[k + 1].cov_in_robot))
                .sum();
            assert!(
                (mixture - brute).abs() < 1e-9,
                "trial {trial} step {k}: {mixture} vs {brute}"
            );
            // same mean pose as every configuration's rollout
            let d = (belief.world_from_robot().translation.vector
                - rollouts[0][k + 1].world_from_robot.translation.vector)
                .norm();
            assert!(d < 1e-12);
        }
    }
}

#[test]
fn bounded_brule_with_one_component_tracks_the_chosen_configuration_mass() {
    let sc = stress(independent(&[(0, 0.75), (1, 0.75)]));
    let p = sc.problem();
    let plan = plan(
        &p,
        &PlannerConfig::Brule {
            max_components: Some(1),
            seed: 9,
        },
    )
    .unwrap();
    for b in &plan.beliefs {
        assert_eq!(b.component_count(), 1);
        assert!((b.weights[0] - 1.0).abs() < 1e-15);
    }
    // the tracked mass is the probability of some partial assignment: a product of 0.75/0.25
    let last = plan.beliefs.last().unwrap().log_mass_tracked.exp();
    let allowed = [1.0, 0.75, 0.25, 0.5625, 0.1875, 0.0625];
    assert!(allowed.iter().any(|a| (a - last).abs() < 1e-12), "{last}");
}

#[test]
fn plans_are_reproducible_for_a_seed() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let sc = random_scenario(&mut rng, 5);
    let p = sc.problem();
    for kind in [
        PlannerConfig::Brule {
            max_components: Some(2),
            seed: 4,
        },
        PlannerConfig::BruleE {
            samples: 5,
            seed: 4,
        },
    ] {
        let mut a = plan(&p, &kind).unwrap();
        let mut b = plan(&p, &kind).unwrap();
        a.planning_time_s = 0.0;
        b.planning_time_s = 0.0;
        assert_eq!(a, b);
    }
}

#[test]
fn brm_plan_size_equals_its_rollout_and_privileged_beats_optimistic_in_its_world() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for trial in 0..8 {
        let sc = random_scenario(&mut rng, trial);
        let p = sc.problem();
        let all = LandmarkSet::full(sc.landmarks.len());
        let opt = plan(&p, &PlannerConfig::OptimisticBrm).unwrap();
        let rolled = evaluate_plan(&p, &opt.nodes, &all).unwrap();
        assert!((opt.final_size - rolled).abs() < 1e-12);
        let world = p.lepd.sample(&mut rng);
        let priv_plan = plan(
            &p,
            &PlannerConfig::PrivilegedBrm {
                present: world.clone(),
            },
        )
        .unwrap();
        let priv_size = evaluate_plan(&p, &priv_plan.nodes, &world).unwrap();
        assert!((priv_plan.final_size - priv_size).abs() < 1e-12);
        // the rollout of each belief summary matches the plan's node count
        assert_eq!(priv_plan.beliefs.len(), priv_plan.nodes.len());
        assert_eq!(priv_plan.waypoints.len(), priv_plan.nodes.len());
    }
}

#[test]
fn bad_problems_and_plans_give_clear_errors() {
    let sc = stress(mutex(&[0, 1]));
    let mut p = sc.problem();
    p.connection_radius_m = f64::NAN;
    assert!(matches!(
        plan(&p, &PlannerConfig::OptimisticBrm),
        Err(PlanningError::InvalidProblem { ref field, .. }) if field == "connection_radius_m"
    ));
    let mut p = sc.problem();
    p.start_cov_in_robot = Matrix3::zeros();
    assert!(plan(&p, &PlannerConfig::OptimisticBrm).is_err());
    let mut p = sc.problem();
    p.models.range_noise_std_m = -1.0;
    let e = plan(&p, &PlannerConfig::OptimisticBrm).unwrap_err();
    assert!(e.to_string().contains("models.range_noise_std_m"), "{e}");
    let mut p = sc.problem();
    p.timeout = Some(std::time::Duration::ZERO);
    std::thread::sleep(std::time::Duration::from_millis(2));
    assert_eq!(
        plan(&p, &PlannerConfig::OptimisticBrm).unwrap_err(),
        PlanningError::Timeout
    );
    let p = sc.problem();
    let all = LandmarkSet::full(2);
    assert!(matches!(
        evaluate_plan(&p, &[PlanNode::Start, PlanNode::Goal], &all),
        Err(PlanningError::InvalidPlan(_))
    ));
    assert!(matches!(
        evaluate_plan(
            &p,
            &[
                PlanNode::Start,
                PlanNode::Node(0),
                PlanNode::Node(2),
                PlanNode::Goal
            ],
            &all
        ),
        Err(PlanningError::InvalidPlan(_))
    ));
    let e = plan(
        &p,
        &PlannerConfig::BruleE {
            samples: 0,
            seed: 0,
        },
    )
    .unwrap_err();
    assert!(matches!(e, PlanningError::InvalidProblem { .. }));
}

#[test]
fn brule_e_with_fresh_caches_gives_the_shared_cache_plan_exactly() {
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    for trial in 0..4 {
        let sc = random_scenario(&mut rng, trial);
        let p = sc.problem();
        for samples in [1, 7] {
            let shared = plan(&p, &PlannerConfig::BruleE { samples, seed: 9 });
            let fresh = plan(&p, &PlannerConfig::BruleEFreshCaches { samples, seed: 9 });
            match (shared, fresh) {
                (Ok(mut a), Ok(mut b)) => {
                    a.planning_time_s = 0.0;
                    b.planning_time_s = 0.0;
                    assert_eq!(a, b, "trial {trial} N={samples}");
                }
                (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                (a, b) => panic!("trial {trial}: {:?} vs {:?}", a.is_ok(), b.is_ok()),
            }
        }
    }
}

#[test]
fn propagate_below_equals_propagate_then_size_below_bit_for_bit() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let mut compared = 0;
    for trial in 0..12 {
        let sc = random_scenario(&mut rng, trial);
        let p = sc.problem();
        let ctx = Context::new(&p).unwrap();
        let g = &ctx.graph;
        for k in [Some(1), Some(3), None] {
            let mut belief = MixtureBelief::new(p.start_world_from_robot, p.start_cov_in_robot);
            let mut at = g.start();
            let mut visited = vec![at];
            let mut walk = ChaCha8Rng::seed_from_u64(trial as u64);
            for _ in 0..6 {
                let options: Vec<_> = g
                    .neighbours(at)
                    .iter()
                    .filter(|(v, _)| !visited.contains(v))
                    .copied()
                    .collect();
                if options.is_empty() {
                    break;
                }
                let (to, e) = options[walk.random_range(0..options.len())];
                let near = &ctx.edges[e];
                let edge = EdgeLandmarks {
                    near_members: &near.members,
                    near_always_present: &near.always,
                };
                let start = *belief.world_from_robot();
                let target = g.position(to);
                let mut sim = |present: &LandmarkSet| {
                    crate::belief::simulate_edge(
                        &p.models,
                        p.landmarks,
                        &present.iter().collect::<Vec<_>>(),
                        &start,
                        &target,
                    )
                };
                let mut r1 = ChaCha8Rng::seed_from_u64(trial as u64 * 7 + 1);
                let mut r2 = r1.clone();
                let full = belief
                    .propagate(p.lepd.as_ref(), edge, k, &mut r1, &mut sim)
                    .unwrap();
                let exact = full.size(&p.metric);
                for bound in [f64::INFINITY, exact + 1e-3, exact - 1e-3, exact * 0.5] {
                    let mut r3 = r2.clone();
                    let fast = belief
                        .propagate_below(
                            p.lepd.as_ref(),
                            edge,
                            k,
                            &mut r3,
                            SizeBelow {
                                metric: &p.metric,
                                bound,
                            },
                            &mut sim,
                        )
                        .unwrap();
                    let slow = full.size_below(&p.metric, bound);
                    match (fast, slow) {
                        (Some((b, s)), Some(s2)) => {
                            assert_eq!(b, full);
                            assert_eq!(s.to_bits(), s2.to_bits());
                        }
                        (None, None) => {}
                        (f, s) => panic!("trial {trial} K={k:?}: {:?} vs {s:?}", f.map(|x| x.1)),
                    }
                    compared += 1;
                }
                // the same random draws: both generators are in the same state afterwards
                let zero_bound = SizeBelow {
                    metric: &p.metric,
                    bound: 0.0,
                };
                let _ = belief
                    .propagate_below(p.lepd.as_ref(), edge, k, &mut r2, zero_bound, &mut sim)
                    .unwrap();
                assert_eq!(r1.random::<u64>(), r2.random::<u64>());
                belief = full;
                at = to;
                visited.push(to);
                if to == g.goal() {
                    break;
                }
            }
        }
    }
    assert!(compared > 100, "{compared}");
}

#[test]
fn unbiased_evaluation_equals_brute_force_exactly_and_monte_carlo_within_its_error() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut mc_checked = 0;
    let mut biased = 0;
    for trial in 0..18 {
        let sc = random_scenario(&mut rng, trial);
        let p = sc.problem();
        let chosen = plan(
            &p,
            &PlannerConfig::Brule {
                max_components: Some(1),
                seed: 3,
            },
        )
        .unwrap();
        let truth = expected_size_brute_force(&p, &chosen.nodes);
        let exact =
            evaluate_plan_unbiased(&p, &chosen.nodes, &EvaluationOptions::default()).unwrap();
        assert_eq!(exact.method, EvaluationMethod::Exact);
        assert!(
            (exact.expected_size - truth).abs() <= 1e-12 * truth.max(1e-300),
            "trial {trial}: {} vs brute force {truth}",
            exact.expected_size
        );
        assert_eq!(exact.standard_error, 0.0);
        if (chosen.final_size - truth).abs() > 1e-9 {
            biased += 1;
        }
        // Monte Carlo (exact enumeration disallowed): within 4.5 true standard errors (from
        // the enumerated variance: the sample's own standard error misses rare heavy
        // configurations, e.g. p = 1e-5 with size 0.8 in trial 4, which is why exact
        // enumeration is preferred when affordable).
        let true_se = (size_variance_brute_force(&p, &chosen.nodes, truth) / 4000.0).sqrt();
        let mc = evaluate_plan_unbiased(
            &p,
            &chosen.nodes,
            &EvaluationOptions {
                max_exact_patterns: 0,
                monte_carlo_samples: 4000,
                seed: trial as u64,
            },
        )
        .unwrap();
        assert_eq!(mc.method, EvaluationMethod::MonteCarlo);
        if true_se > 0.0 {
            assert!(
                (mc.expected_size - truth).abs() < 4.5 * true_se,
                "trial {trial}: MC {} +- {} vs {truth}",
                mc.expected_size,
                mc.standard_error
            );
            mc_checked += 1;
        } else {
            assert!((mc.expected_size - truth).abs() <= 1e-12 * truth.max(1e-300));
        }
    }
    // Not vacuous: some plans' sizes vary with the configuration, and K = 1's own figure is
    // off the truth for some.
    assert!(mc_checked >= 5, "{mc_checked}");
    assert!(biased >= 3, "{biased}");
}

/// One range rule: a landmark exactly at the sensor range from an edge's end is kept by the
/// edge filter and seen by the measurement model, so it shrinks the covariance (before, the
/// filter's strict `<` dropped what the model would have seen).
#[test]
fn a_landmark_exactly_at_range_is_seen_by_filter_and_model_alike() {
    let range = 3.0;
    let lm = [Point2::new(2.0, 3.0)];
    let (a, b) = (Point2::new(0.0, 0.0), Point2::new(2.0, 0.0));
    assert_eq!(
        crate::belief::landmarks_near_segment(&lm, &a, &b, range),
        [0]
    );
    let models = PlanningModels {
        max_sensor_range_m: range,
        ..Default::default()
    };
    let seen = models.visible_in_robot(&pose(2.0, 0.0, 0.0), &lm[0]);
    assert!(seen.is_some_and(|p| (p.coords.norm() - range).abs() < 1e-12));
    assert!(
        crate::belief::landmarks_near_segment(&lm, &a, &b, range - 1e-9).is_empty()
            && models
                .visible_in_robot(&pose(2.0, 0.0, 0.0), &Point2::new(2.0, 3.0 + 1e-9))
                .is_none()
    );
    // Through the planner: the plan along that edge ends more certain with the landmark.
    let roadmap = Roadmap::new(vec![Point2::new(1.0, 0.0)], &[]).unwrap();
    let lepd: Arc<dyn Lepd> = Arc::new(Independent::new(vec![]).unwrap());
    let final_size = |landmarks: &[Point2<f64>]| {
        let p = PlanProblem {
            landmarks,
            roadmap: &roadmap,
            lepd: lepd.clone(),
            start_world_from_robot: pose(0.0, 0.0, 0.0),
            start_cov_in_robot: models.initial_covariance(),
            goal: Point2::new(2.0, 0.0),
            connection_radius_m: 1.5,
            models: models.clone(),
            metric: UncertaintyMetric::default(),
            timeout: None,
        };
        plan(&p, &PlannerConfig::OptimisticBrm).unwrap().final_size
    };
    let (with, without) = (final_size(&lm), final_size(&[]));
    assert!(with < without - 1e-6, "{with} vs {without}");
}

/// An edge needing more steps than the walk allows is an error naming it, not a walk cut short.
#[test]
fn an_edge_longer_than_the_step_limit_is_an_error() {
    let roadmap = Roadmap::new(
        vec![Point2::new(0.0, 0.0), Point2::new(2.0e6, 0.0)],
        &[(0, 1)],
    )
    .unwrap();
    let models = PlanningModels::default();
    let p = PlanProblem {
        landmarks: &[],
        roadmap: &roadmap,
        lepd: Arc::new(Independent::new(vec![]).unwrap()),
        start_world_from_robot: pose(-1.0, 0.0, 0.0),
        start_cov_in_robot: models.initial_covariance(),
        goal: Point2::new(2.0e6 + 1.0, 0.0),
        connection_radius_m: 2.0,
        models,
        metric: UncertaintyMetric::default(),
        timeout: None,
    };
    let e = plan(&p, &PlannerConfig::OptimisticBrm).unwrap_err();
    assert!(
        matches!(&e, PlanningError::InvalidProblem { field, message }
            if field == "roadmap" && message.contains("1000000 steps")),
        "{e}"
    );
}

/// The planner's detection probability (docs/REFERENCE.md, Extensions): p = 1 gives the
/// default problem's plan bit for bit; on a fixed path, lowering p never lowers the size in any
/// configuration (and does raise it where landmarks are seen); p outside (0, 1] is refused.
#[test]
fn a_lower_detection_probability_never_shrinks_a_fixed_paths_size() {
    let sc = stress(independent(&[(0, 0.5), (1, 0.5)]));
    let exact = PlannerConfig::Brule {
        max_components: None,
        seed: 0,
    };
    let reference = plan(&sc.problem(), &exact).unwrap();
    let one = plan(&sc.problem().with_detection_probability(Some(1.0)), &exact).unwrap();
    assert_eq!(one.nodes, reference.nodes);
    assert_eq!(one.beliefs, reference.beliefs);
    assert_eq!(one.final_size.to_bits(), reference.final_size.to_bits());
    let configs: Vec<LandmarkSet> = (0..4u32)
        .map(|m| (0..2).filter(|&i| m >> i & 1 == 1).collect())
        .collect();
    let sizes = |p: f64| -> Vec<f64> {
        let prob = sc.problem().with_detection_probability(Some(p));
        let mut ev = PlanEvaluator::new(&prob).unwrap();
        configs
            .iter()
            .map(|c| ev.size(&reference.nodes, c).unwrap())
            .collect()
    };
    let mut previous = sizes(1.0);
    for p in [0.9, 0.5, 0.1, 0.01] {
        let now = sizes(p);
        for (c, (a, b)) in configs.iter().zip(previous.iter().zip(&now)) {
            assert!(b >= a, "p = {p}, present {c:?}: {b} < {a}");
        }
        // both landmarks present: fewer expected detections, strictly larger size
        assert!(
            now[3] > previous[3],
            "p = {p}: {} vs {}",
            now[3],
            previous[3]
        );
        // no landmark: nothing to detect, the same size
        assert_eq!(now[0].to_bits(), previous[0].to_bits());
        previous = now;
    }
    for bad in [0.0, -0.1, 1.5, f64::NAN] {
        let e = plan(&sc.problem().with_detection_probability(Some(bad)), &exact).unwrap_err();
        assert!(
            e.to_string().contains("models.detection_probability"),
            "{bad}: {e}"
        );
    }
}

// ------------------------------------------- BRULE-E: each distinct configuration once

/// Checks the deduplicated BRULE-E ([`plan`] with `BruleE`) against the per-sample oracle
/// (every sample searched and evaluated, one shared cache) on `samples` configurations drawn
/// with `seed`: the same plan, serialised byte for byte (every number bit for bit), and a
/// distinct-configuration count equal to a direct count of an independent draw. Returns it.
fn assert_dedup_brule_e_equals_per_sample(
    p: &PlanProblem<'_>,
    samples: usize,
    seed: u64,
    what: &str,
) -> usize {
    let ctx = Context::new(p).unwrap();
    // A direct draw of the samples, independent of the grouping.
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let raw: Vec<LandmarkSet> = (0..samples)
        .map(|_| ctx.full_present(&p.lepd.sample(&mut rng)))
        .collect();
    let direct = (0..raw.len())
        .filter(|&i| !raw[..i].contains(&raw[i]))
        .count();
    let grouped = super::brule_e::sample_configurations(&ctx, samples, seed);
    assert_eq!(grouped.distinct.len(), direct, "{what}");
    let replayed: Vec<LandmarkSet> = grouped
        .class_of_sample
        .iter()
        .map(|&k| grouped.distinct[k].clone())
        .collect();
    assert_eq!(
        replayed, raw,
        "{what}: the grouping must replay the samples"
    );
    let oracle =
        super::brule_e::plan_brule_e_per_sample(&ctx, &grouped, std::time::Instant::now(), true);
    let dedup = plan(p, &PlannerConfig::BruleE { samples, seed });
    match (dedup, oracle) {
        (Ok(mut a), Ok(b)) => {
            a.planning_time_s = 0.0;
            assert_eq!(a.stats.distinct_configurations, direct, "{what}");
            assert_eq!(a.final_size.to_bits(), b.final_size.to_bits(), "{what}");
            for (x, y) in a.beliefs.iter().zip(&b.beliefs) {
                assert_eq!(x.size.to_bits(), y.size.to_bits(), "{what}");
            }
            assert_eq!(
                serde_json::to_string(&a).unwrap(),
                serde_json::to_string(&b).unwrap(),
                "{what}"
            );
            assert_eq!(a, b, "{what}");
        }
        (Err(a), Err(b)) => assert_eq!(a, b, "{what}"),
        (a, b) => panic!("{what}: {:?} vs {:?}", a.is_ok(), b.is_ok()),
    }
    direct
}

#[test]
fn dedup_brule_e_equals_the_per_sample_planner_on_random_scenarios() {
    let mut rng = ChaCha8Rng::seed_from_u64(2323);
    let mut some_repeated = false;
    for trial in 0..12 {
        let sc = random_scenario(&mut rng, trial);
        let p = sc.problem();
        for (samples, seed) in [(1, 0), (7, 3), (40, 12345)] {
            let d = assert_dedup_brule_e_equals_per_sample(
                &p,
                samples,
                seed,
                &format!("trial {trial} N={samples} seed {seed}"),
            );
            some_repeated |= d < samples;
        }
    }
    assert!(some_repeated, "no case had repeated configurations");
}

#[test]
fn dedup_brule_e_with_all_samples_distinct_or_all_the_same() {
    let mut rng = ChaCha8Rng::seed_from_u64(4242);
    // All distinct: 20 independent p = 0.5 landmarks (10^6 configurations), 10 samples.
    let mut sc = random_scenario(&mut rng, 0);
    sc.landmarks = (0..20)
        .map(|_| Point2::new(rng.random_range(-1.0..7.0), rng.random_range(-1.0..7.0)))
        .collect();
    sc.lepd = independent(&(0..20).map(|l| (l, 0.5)).collect::<Vec<_>>());
    let p = sc.problem();
    for seed in [1, 2] {
        let d = assert_dedup_brule_e_equals_per_sample(&p, 10, seed, "all distinct");
        assert_eq!(
            d, 10,
            "seed {seed}: the case must have all samples distinct"
        );
    }
    // All the same: no LEPD member (every landmark always present), and a one-member mutex
    // (exactly one present: always that one).
    for lepd in [
        Arc::new(Product::new(vec![]).unwrap()) as Arc<dyn Lepd>,
        mutex(&[3]),
    ] {
        sc.lepd = lepd;
        let p = sc.problem();
        for (samples, seed) in [(1, 5), (25, 6)] {
            let d = assert_dedup_brule_e_equals_per_sample(&p, samples, seed, "all the same");
            assert_eq!(d, 1);
        }
    }
    // The stress scenario with a mutex pair: two configurations.
    let sc = stress(mutex(&[0, 1]));
    let d = assert_dedup_brule_e_equals_per_sample(&sc.problem(), 30, 7, "stress mutex");
    assert_eq!(d, 2);
}

#[test]
fn dedup_brule_e_equals_the_per_sample_planner_on_the_shipped_maps() {
    for (stem, samples) in [
        ("two-routes", 40),
        ("mutex-stress", 40),
        ("independent-stress", 40),
        ("killian", 40),
        ("paper-grid", 6),
    ] {
        let path = format!("{}/maps/{stem}.yaml", env!("CARGO_MANIFEST_DIR"));
        let map = crate::map::Map::load(std::path::Path::new(&path)).unwrap();
        let sc = map.scenario();
        let (Some(start), Some(goal)) = (sc.start, sc.goal) else {
            panic!("{stem}: no scenario start/goal");
        };
        let p = PlanProblem::on_map(
            &map,
            pose(start.x, start.y, sc.start_heading_rad),
            PlanningModels::default().initial_covariance(),
            goal,
        );
        for seed in [0, 12345] {
            assert_dedup_brule_e_equals_per_sample(
                &p,
                samples,
                seed,
                &format!("{stem} N={samples} seed {seed}"),
            );
        }
    }
}

#[test]
fn brule_e_reports_its_distinct_configurations_with_either_cache() {
    let sc = stress(independent(&[(0, 0.5), (1, 0.5)]));
    let p = sc.problem();
    let ctx = Context::new(&p).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let raw: Vec<LandmarkSet> = (0..50)
        .map(|_| ctx.full_present(&p.lepd.sample(&mut rng)))
        .collect();
    let mut sorted: Vec<Vec<usize>> = raw.iter().map(|s| s.iter().collect()).collect();
    sorted.sort();
    sorted.dedup();
    assert_eq!(
        sorted.len(),
        4,
        "50 samples of 2 fair coins hit all 4 patterns"
    );
    for kind in [
        PlannerConfig::BruleE {
            samples: 50,
            seed: 77,
        },
        PlannerConfig::BruleEFreshCaches {
            samples: 50,
            seed: 77,
        },
    ] {
        let pl = plan(&p, &kind).unwrap();
        assert_eq!(pl.stats.distinct_configurations, sorted.len(), "{kind:?}");
    }
    let opt = plan(&p, &PlannerConfig::OptimisticBrm).unwrap();
    assert_eq!(opt.stats.distinct_configurations, 0);
}

/// Measurement, not a check (`--ignored --nocapture`): how many distinct configurations
/// the N = 1000 BRULE-E samples (planner seed 12345) of each of the 66 paper environments
/// (`brule experiment generate --seed 0`) hold; min / median / max. Distinct member patterns
/// are distinct full present sets (non-members are always present).
#[test]
#[ignore]
fn measure_distinct_configurations_of_the_paper_environments() {
    use crate::experiments::generate::{GeneratorOptions, generate};
    let mut counts = Vec::new();
    for env in generate(&GeneratorOptions::paper(0)) {
        let map =
            crate::map::Map::from_spec(env.map.clone(), std::path::Path::new(&env.name)).unwrap();
        let lepd = map.lepd();
        let members = lepd.members().clone();
        let mut rng = ChaCha8Rng::seed_from_u64(crate::experiments::run::PLANNER_SEED);
        let mut seen: Vec<Vec<usize>> = (0..1000)
            .map(|_| {
                lepd.sample(&mut rng)
                    .intersection(&members)
                    .iter()
                    .collect()
            })
            .collect();
        seen.sort();
        seen.dedup();
        println!(
            "{} members {} distinct {}",
            env.name,
            members.len(),
            seen.len()
        );
        counts.push(seen.len());
    }
    counts.sort_unstable();
    let path = format!("{}/maps/paper-grid.yaml", env!("CARGO_MANIFEST_DIR"));
    let grid = crate::map::Map::load(std::path::Path::new(&path)).unwrap();
    let (lepd, mut rng) = (grid.lepd(), ChaCha8Rng::seed_from_u64(0));
    let mut seen: Vec<Vec<usize>> = (0..1000)
        .map(|_| {
            lepd.sample(&mut rng)
                .intersection(lepd.members())
                .iter()
                .collect()
        })
        .collect();
    seen.sort();
    seen.dedup();
    println!("maps/paper-grid.yaml (seed 0) distinct {}", seen.len());
    println!(
        "environments {} distinct min {} median {} max {}",
        counts.len(),
        counts[0],
        (counts[(counts.len() - 1) / 2] + counts[counts.len() / 2]) as f64 / 2.0,
        counts[counts.len() - 1]
    );
}
