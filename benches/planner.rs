//! Planner benchmark on a paper-sized environment (release: `cargo bench --bench planner`).
//!
//! 11 x 11 grid, 10 m spacing, 8-connected; 100 landmarks uniform in [0, 100]^2 (seeded),
//! each independently present with p = 0.5; sensor range 5 m; connection radius 20 m;
//! metric: probability mass in the 0.5 m x 0.5 m x 6 rad box. Prints a table of plan times
//! (median over start/goal pairs) for the optimistic BRM, BRULE K = 1..1000 and BRULE-E
//! N = 1..1000, the ratio BRULE-E(1000) / BRULE(1000), the one-step edge transform against
//! the iterative EKF, and the peak resident memory (VmHWM). Ratios and numbers, no pass/fail.
//!
//! Options (after `--`): `--pairs N` start/goal pairs (default 5), `--quick` (skip the
//! 1000-sized planners), `--only NAME` (planners whose name contains NAME), `--no-edge` (skip
//! the one-edge comparison), `--fingerprint` (print every plan's nodes and final size bits,
//! to check that an optimisation leaves results unchanged bit for bit). The fixed workload
//! for instruction counts: `valgrind --tool=callgrind <bench binary> --only "BRULE K=1000"
//! --pairs 1 --no-edge`.

// Benchmark harness: a failed unwrap/expect aborts the measurement, it is not library code
// handling input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;

use brule::belief::{PlanningModels, UncertaintyMetric, iterative_ekf_edge, simulate_edge};
use brule::geometry::pose;
use brule::lepd::{Independent, Lepd};
use brule::map::Roadmap;
use brule::planning::{PlanProblem, PlannerConfig, plan};
use nalgebra::Point2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let pairs: usize = args
        .iter()
        .position(|a| a == "--pairs")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let quick = args.iter().any(|a| a == "--quick");
    let no_edge = args.iter().any(|a| a == "--no-edge");
    let fingerprint = args.iter().any(|a| a == "--fingerprint");
    let only: Option<String> = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1))
        .cloned();

    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let landmarks: Vec<Point2<f64>> = (0..100)
        .map(|_| Point2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0)))
        .collect();
    let roadmap = Roadmap::grid(Point2::origin(), 10.0, 11, 11, true).expect("grid");
    let lepd: Arc<dyn Lepd> =
        Arc::new(Independent::new((0..100).map(|i| (i, 0.5)).collect()).expect("lepd"));
    let models = PlanningModels::default();
    let starts_goals: Vec<(Point2<f64>, Point2<f64>)> = (0..pairs)
        .map(|_| {
            (
                Point2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0)),
                Point2::new(rng.random_range(0.0..100.0), rng.random_range(0.0..100.0)),
            )
        })
        .collect();
    let problem = |s: Point2<f64>, g: Point2<f64>| PlanProblem {
        landmarks: &landmarks,
        roadmap: &roadmap,
        lepd: lepd.clone(),
        start_world_from_robot: pose(s.x, s.y, 0.0),
        start_cov_in_robot: models.initial_covariance(),
        goal: g,
        connection_radius_m: 20.0,
        models: models.clone(),
        metric: UncertaintyMetric::default(),
        timeout: None,
    };

    let mut planners: Vec<(String, PlannerConfig, usize)> =
        vec![("optimistic BRM".into(), PlannerConfig::OptimisticBrm, pairs)];
    for k in [1usize, 10, 100, 1000] {
        if quick && k == 1000 {
            continue;
        }
        planners.push((
            format!("BRULE K={k}"),
            PlannerConfig::Brule {
                max_components: Some(k),
                seed: 12345,
            },
            pairs,
        ));
    }
    for n in [1usize, 10, 100, 1000] {
        if quick && n == 1000 {
            continue;
        }
        // fewer pairs for the slow ones
        let reps = if n >= 1000 { pairs.min(3) } else { pairs };
        planners.push((
            format!("BRULE-E N={n}"),
            PlannerConfig::BruleE {
                samples: n,
                seed: 12345,
            },
            reps,
        ));
    }

    // BRULE-E as the reference runs it (a fresh edge cache per inner search and per
    // evaluation sample), for the like-for-like time ratio.
    for n in [100usize, 1000] {
        if quick && n == 1000 {
            continue;
        }
        let reps = if n >= 1000 { pairs.min(3) } else { pairs };
        planners.push((
            format!("BRULE-E fresh N={n}"),
            PlannerConfig::BruleEFreshCaches {
                samples: n,
                seed: 12345,
            },
            reps,
        ));
    }

    println!(
        "paper-sized environment: 121 nodes (8-connected), 100 independent landmarks p=0.5, range 5 m, radius 20 m"
    );
    println!(
        "{:<22} {:>6} {:>12} {:>12} {:>12} {:>12} {:>10}",
        "planner", "pairs", "median [s]", "max [s]", "expansions", "successors", "final size"
    );
    let mut medians = std::collections::HashMap::new();
    for (name, kind, reps) in &planners {
        if only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        let mut times = Vec::new();
        let mut exp = 0usize;
        let mut succ = 0usize;
        let mut sizes = Vec::new();
        for &(s, g) in starts_goals.iter().take(*reps) {
            let p = problem(s, g);
            let t = Instant::now();
            match plan(&p, kind) {
                Ok(pl) => {
                    times.push(t.elapsed().as_secs_f64());
                    if fingerprint {
                        println!(
                            "  fingerprint {name} ({:.1},{:.1})->({:.1},{:.1}): size {:e} bits {:016x} nodes {:?}",
                            s.x,
                            s.y,
                            g.x,
                            g.y,
                            pl.final_size,
                            pl.final_size.to_bits(),
                            pl.nodes
                        );
                    }
                    exp += pl.stats.expansions;
                    succ += pl.stats.successors;
                    sizes.push(pl.final_size);
                }
                Err(e) => println!("  {name}: {e}"),
            }
        }
        let n = times.len().max(1);
        let max = times.iter().copied().fold(0.0, f64::max);
        let med = median(&mut times);
        medians.insert(name.clone(), med);
        println!(
            "{:<22} {:>6} {:>12.4} {:>12.4} {:>12} {:>12} {:>10.3e}",
            name,
            reps,
            med,
            max,
            exp / n,
            succ / n,
            median(&mut sizes)
        );
    }
    if let (Some(e), Some(b)) = (medians.get("BRULE-E N=1000"), medians.get("BRULE K=1000")) {
        println!(
            "ratio BRULE-E(1000) / BRULE(1000) median plan time: {:.1}x",
            e / b
        );
    }
    if let (Some(e), Some(b)) = (
        medians.get("BRULE-E fresh N=1000"),
        medians.get("BRULE K=1000"),
    ) {
        println!(
            "ratio BRULE-E fresh caches (1000) / BRULE(1000) median plan time: {:.1}x",
            e / b
        );
    }
    if let (Some(e), Some(b)) = (medians.get("BRULE-E N=100"), medians.get("BRULE K=100")) {
        println!(
            "ratio BRULE-E(100) / BRULE(100) median plan time: {:.1}x",
            e / b
        );
    }

    if no_edge {
        println!("peak memory (VmHWM): {:.1} MB", peak_rss_mb());
        return;
    }
    // One edge: composed transform (build once, apply many) vs the iterative EKF.
    // the grid edge with the most landmarks near it
    let (a, b, near) = roadmap
        .edges()
        .map(|(i, j)| {
            let (a, b) = (roadmap.nodes()[i], roadmap.nodes()[j]);
            (
                a,
                b,
                brule::belief::landmarks_near_segment(&landmarks, &a, &b, 5.0),
            )
        })
        .max_by_key(|x| x.2.len())
        .expect("edges");
    let start = pose(a.x, a.y, 0.0);
    let cov = models.initial_covariance();
    let reps = 2000;
    let t = Instant::now();
    for _ in 0..reps {
        black_box(iterative_ekf_edge(
            &models, &landmarks, &near, &start, &b, &cov,
        ));
    }
    let ekf = t.elapsed().as_secs_f64() / reps as f64;
    let t = Instant::now();
    let mut sim = simulate_edge(&models, &landmarks, &near, &start, &b);
    for _ in 0..reps {
        sim = black_box(simulate_edge(&models, &landmarks, &near, &start, &b));
    }
    let build = t.elapsed().as_secs_f64() / reps as f64;
    let reps_apply = 200_000;
    let t = Instant::now();
    let mut acc = 0.0;
    for i in 0..reps_apply {
        let c = cov * (1.0 + i as f64 * 1e-9);
        acc += black_box(sim.transform.apply(&c))[(0, 0)];
    }
    black_box(acc);
    let apply = t.elapsed().as_secs_f64() / reps_apply as f64;
    println!(
        "one edge ({:.1} m, {} landmarks near): iterative EKF {:.2} us, build transform {:.2} us, apply cached transform {:.3} us; EKF / apply = {:.0}x",
        (b - a).norm(),
        near.len(),
        ekf * 1e6,
        build * 1e6,
        apply * 1e6,
        ekf / apply
    );
    println!("peak memory (VmHWM): {:.1} MB", peak_rss_mb());
}
