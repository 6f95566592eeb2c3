//! EKF-SLAM step times at 10, 40 and 100 landmarks.
//!
//! Run: `cargo bench --bench ekf`. Prints one table: the time of one range/bearing update
//! (Joseph form, sparse H) and of one odometry prediction, median of 7 batches, and the ratio
//! to the 10-landmark time (the update is O(N^2), the prediction O(N)).

use std::hint::black_box;
use std::time::Instant;

use brule::estimation::{EkfConfig, EkfSlam, PriorMap, measurement_model};
use brule::geometry::{Pose2, pose};
use brule::types::{RangeBearing, Stamp};
use nalgebra::{Matrix2, Point2};

fn filter(n: usize) -> (EkfSlam, Vec<RangeBearing>) {
    let landmarks: Vec<(u32, Point2<f64>)> = (0..n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            (i as u32, Point2::new(3.0 * a.cos(), 3.0 * a.sin()))
        })
        .collect();
    let mut prior = PriorMap::independent(&landmarks, 0.05, Pose2::identity());
    prior.robot_covariance = Some(nalgebra::Matrix3::identity() * 0.01);
    let cfg = EkfConfig {
        gate_chi2_2dof: None,
        max_num_landmarks: n,
        ..EkfConfig::default()
    };
    let ekf = EkfSlam::from_prior(cfg, &prior).unwrap_or_else(|e| panic!("prior: {e}"));
    let obs = landmarks
        .iter()
        .filter_map(|(id, l)| {
            let (z, _, _) = measurement_model(&Pose2::identity(), &l.coords)?;
            Some(RangeBearing {
                stamp: Stamp::default(),
                camera: 0,
                tag_id: *id,
                range_m: z.x,
                bearing_rad: z.y,
                covariance: Matrix2::new(0.01, 0.0, 0.0, 1e-4),
            })
        })
        .collect();
    (ekf, obs)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_update(n: usize, smoke: bool) -> f64 {
    let (mut ekf, obs) = filter(n);
    let iters = if smoke {
        10
    } else {
        (2_000_000 / (n * n)).clamp(200, 20_000)
    };
    let batches = (0..if smoke { 1 } else { 7 })
        .map(|_| {
            let start = Instant::now();
            for i in 0..iters {
                let r = ekf.update(black_box(&obs[i % obs.len()]));
                black_box(&r);
            }
            start.elapsed().as_secs_f64() / iters as f64
        })
        .collect();
    median(batches)
}

fn time_predict(n: usize, smoke: bool) -> f64 {
    let (mut ekf, _) = filter(n);
    let step = pose(0.01, 0.0, 0.001);
    let iters = if smoke { 10 } else { 20_000 };
    let batches = (0..if smoke { 1 } else { 7 })
        .map(|_| {
            let start = Instant::now();
            for _ in 0..iters {
                let r = ekf.predict(black_box(&step), 0.01);
                black_box(&r);
            }
            start.elapsed().as_secs_f64() / iters as f64
        })
        .collect();
    median(batches)
}

fn main() {
    // `cargo bench` passes --bench; under `cargo test --all-targets` this is a smoke run.
    let smoke = !std::env::args().any(|a| a == "--bench");
    let sizes = [10usize, 40, 100];
    let rows: Vec<(usize, f64, f64)> = sizes
        .iter()
        .map(|&n| (n, time_update(n, smoke), time_predict(n, smoke)))
        .collect();
    let (u10, p10) = (rows[0].1, rows[0].2);
    if smoke {
        println!("EKF bench smoke run (use `cargo bench --bench ekf` for numbers)");
    } else {
        println!("EKF-SLAM step time (release, median of 7 batches)");
    }
    println!("landmarks | state dim | update (us) | x vs 10 | predict (us) | x vs 10");
    println!("----------|-----------|-------------|---------|--------------|--------");
    for (n, u, p) in rows {
        println!(
            "{n:>9} | {:>9} | {:>11.2} | {:>7.1} | {:>12.3} | {:>6.1}",
            3 + 2 * n,
            u * 1e6,
            u / u10,
            p * 1e6,
            p / p10
        );
    }
}
