//! Release timing of the planner's per-state probability routines: the box-probability metric
//! (once per search state), the bivariate and trivariate normal CDFs, and LEPD `log_prob`
//! (BRULE's inner loop). Prints nanoseconds per call; no pass/fail.
//!
//! Run: `cargo bench --bench stats_box`

// Benchmark harness: a failed unwrap/expect aborts the measurement, it is not library code
// handling input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;

use brule::lepd::{Assignment, Independent, LandmarkSet, Latent, Lepd, Mutex, Product};
use brule::stats::{bivariate_normal_cdf, box_probability, trivariate_normal_cdf};
use nalgebra::{Matrix3, Vector3};

/// CPU time this thread has run, in ns (Linux `/proc/thread-self/schedstat`, first field),
/// so that timings on a shared, overloaded machine count only our own cycles. Falls back to
/// wall time elsewhere.
fn cpu_ns(start: Instant) -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .unwrap_or_else(|| start.elapsed().as_nanos() as f64)
}

/// Median over 7 repetitions of the mean CPU time per call of `f` over `iters` calls (ns).
fn time_ns(iters: usize, mut f: impl FnMut(usize) -> f64) -> f64 {
    let origin = Instant::now();
    let mut reps: Vec<f64> = (0..7)
        .map(|_| {
            let t = cpu_ns(origin);
            let mut acc = 0.0;
            for i in 0..iters {
                acc += f(i);
            }
            black_box(acc);
            (cpu_ns(origin) - t) / iters as f64
        })
        .collect();
    reps.sort_by(f64::total_cmp);
    reps[3]
}

fn main() {
    let half = Vector3::new(0.5, 0.5, 6.0);
    let cases: Vec<(&str, Matrix3<f64>, Vector3<f64>)> = vec![
        (
            "EKF-like, heading sd 0.3 rad (6 rad drops heading: 2-D)",
            Matrix3::new(0.3, 0.12, 0.05, 0.12, 0.2, 0.08, 0.05, 0.08, 0.09),
            half,
        ),
        (
            "EKF-like, heading sd 1 rad (full 3-D)",
            Matrix3::new(1.0, 0.1, 0.2, 0.1, 0.8, 0.6, 0.2, 0.6, 1.0),
            half,
        ),
        (
            "correlated 3-D, small box",
            Matrix3::new(1.0, 0.3, -0.2, 0.3, 2.0, 0.5, -0.2, 0.5, 0.7),
            Vector3::new(0.5, 0.5, 0.3),
        ),
        (
            "strongly correlated (r ~ 0.95) 3-D",
            Matrix3::new(1.0, 0.95, 0.9, 0.95, 1.0, 0.97, 0.9, 0.97, 1.0),
            Vector3::new(0.5, 0.5, 0.5),
        ),
        (
            "near-singular (rank 2 + 1e-12 I)",
            {
                let v = Vector3::new(1.0, 0.5, -0.3);
                let w = Vector3::new(0.2, -1.0, 0.4);
                v * v.transpose() + w * w.transpose() + Matrix3::identity() * 1e-12
            },
            Vector3::new(0.5, 0.5, 0.3),
        ),
    ];
    let exp_ns = time_ns(1_000_000, |i| (-(1e-7 * i as f64)).exp());
    let erfc_ns = time_ns(1_000_000, |i| libm::erfc(1e-6 * i as f64));
    println!("calibration: exp {exp_ns:.1} ns, erfc {erfc_ns:.1} ns (CPU time per call)");
    println!("box_probability (release, CPU ns per call):");
    for (name, cov, h) in &cases {
        // Perturb the covariance slightly per call so nothing is hoisted.
        let ns = time_ns(20_000, |i| {
            let s = 1.0 + 1e-9 * (i % 7) as f64;
            box_probability(&(cov * s), h)
        });
        println!(
            "  {ns:9.0} ns  {name}  (value {:.12})",
            box_probability(cov, h)
        );
    }
    let ns = time_ns(200_000, |i| {
        bivariate_normal_cdf(0.3 + 1e-9 * (i % 5) as f64, -0.7, 0.6)
    });
    println!("bivariate_normal_cdf r=0.6: {ns:.0} ns");
    let ns = time_ns(200_000, |i| {
        bivariate_normal_cdf(0.3 + 1e-9 * (i % 5) as f64, -0.7, 0.97)
    });
    println!("bivariate_normal_cdf r=0.97: {ns:.0} ns");
    let cov = Matrix3::new(1.0, 0.3, -0.2, 0.3, 2.0, 0.5, -0.2, 0.5, 0.7);
    let u = Vector3::new(0.4, -0.2, 0.9);
    let ns = time_ns(20_000, |i| {
        trivariate_normal_cdf(&(u * (1.0 + 1e-9 * (i % 5) as f64)), &cov)
    });
    println!("trivariate_normal_cdf: {ns:.0} ns");

    // LEPD log_prob on a paper-sized map: 100 landmarks in 10 groups of mixed kinds, and a
    // partial assignment deciding 12 of them (a BRULE component key).
    let mut parts: Vec<Arc<dyn Lepd>> = Vec::new();
    for g in 0..10usize {
        let members: LandmarkSet = (g * 10..g * 10 + 10).collect();
        parts.push(match g % 3 {
            0 => Arc::new(Latent::new(members, 0.3, 0.8).expect("valid")),
            1 => Arc::new(Mutex::new(members).expect("valid")),
            _ => Arc::new(Independent::uniform(&members, 0.6).expect("valid")),
        });
    }
    let product = Product::new(parts).expect("disjoint");
    let mut a = Assignment::new();
    for (k, i) in [3usize, 7, 12, 19, 25, 31, 44, 58, 63, 77, 85, 99]
        .iter()
        .enumerate()
    {
        a.set(*i, k % 4 != 1);
    }
    let ns = time_ns(200_000, |_| black_box(&product).log_prob(black_box(&a)));
    println!("Product(10 groups, 100 landmarks).log_prob, 12 decided: {ns:.0} ns");
    let latent = Latent::new((0..100).collect(), 0.3, 0.8).expect("valid");
    let ns = time_ns(200_000, |_| black_box(&latent).log_prob(black_box(&a)));
    println!("Latent(100).log_prob, 12 decided: {ns:.1} ns");
    let indep = Independent::uniform(&(0..100).collect(), 0.6).expect("valid");
    let ns = time_ns(200_000, |_| black_box(&indep).log_prob(black_box(&a)));
    println!("Independent(100).log_prob, 12 decided: {ns:.0} ns");
}
