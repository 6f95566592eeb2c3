//! Whole-estimator tests against a small simulator: a true trajectory driven by the filter's
//! own noise model, odometry from the noiseless commands, range/bearing from three cameras
//! with different latencies (so arrivals are out of stamp order), run through [`Estimator`].

use std::collections::HashMap;

use nalgebra::{Matrix2, Matrix3, Point2, Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::*;
use crate::geometry::{Pose2, exp, log, pose, wrap_angle};
use crate::types::{OdometrySample, RangeBearing, Stamp};

const DT_S: f64 = 0.1;
const STEPS: usize = 160;
const MAX_RANGE_M: f64 = 5.0;
/// Per camera: exposure offset after each odometry tick and delivery latency, seconds.
const CAMERAS: [(f64, f64); 3] = [(0.0, 0.01), (0.033, 0.12), (0.066, 0.05)];

fn landmarks() -> Vec<(u32, Point2<f64>)> {
    (0..6)
        .map(|i| {
            let x = 7.0 + 2.5 * i as f64;
            let y = if i % 2 == 0 { 2.5 } else { -2.0 };
            (10 + i as u32, Point2::new(x, y))
        })
        .collect()
}

/// The command (constant twist per tick): 1 m/s with a gentle weave.
fn command(k: usize) -> Vector3<f64> {
    let w = 0.1 * (k as f64 * DT_S * 0.5).cos();
    Vector3::new(1.0 * DT_S, 0.0, w * DT_S)
}

enum Message {
    Odometry(OdometrySample),
    Frame {
        camera: usize,
        stamp: Stamp,
        detections: Vec<RangeBearing>,
    },
}

struct Run {
    /// (arrival time, message), sorted by arrival.
    messages: Vec<(Stamp, Message)>,
    truth: HashMap<i64, Pose2>,
    prior_mean: Pose2,
    prior_cov: Matrix3<f64>,
    /// Detections generated per tag.
    detections_per_tag: HashMap<u32, usize>,
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

fn simulate(cfg: &EkfConfig, seed: u64) -> Run {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let prior_mean = pose(0.0, 0.0, 0.0);
    let prior_std = Vector3::new(0.1, 0.1, 0.05);
    let prior_cov = Matrix3::from_diagonal(&prior_std.component_mul(&prior_std));
    let w0 = Vector3::new(
        prior_std.x * normal(&mut rng),
        prior_std.y * normal(&mut rng),
        prior_std.z * normal(&mut rng),
    );
    let mut truth_pose = prior_mean * exp(&w0);
    let mut odom = Pose2::identity();
    let mut truth = HashMap::new();
    let mut messages = Vec::new();
    let mut detections_per_tag = HashMap::new();
    let lms = landmarks();
    let stamp = |t: f64| Stamp::from_secs_f64(t);
    truth.insert(stamp(0.0).nanos, truth_pose);
    messages.push((
        stamp(0.0),
        Message::Odometry(OdometrySample {
            stamp: stamp(0.0),
            odom_from_robot: odom,
        }),
    ));
    for k in 0..STEPS {
        let t0 = k as f64 * DT_S;
        let xi = command(k);
        // Sub-intervals of this tick at each camera exposure; the truth gets the filter's own
        // noise model on each piece, so the model is exactly right.
        let mut cuts: Vec<f64> = CAMERAS.iter().map(|c| c.0).filter(|o| *o > 0.0).collect();
        cuts.push(DT_S);
        let mut prev = 0.0;
        for cut in cuts {
            let piece = exp(&(xi * ((cut - prev) / DT_S)));
            let q = process_noise(cfg, &piece, cut - prev);
            let w = Vector3::new(
                q[(0, 0)].sqrt() * normal(&mut rng),
                q[(1, 1)].sqrt() * normal(&mut rng),
                q[(2, 2)].sqrt() * normal(&mut rng),
            );
            truth_pose = truth_pose * piece * exp(&w);
            truth.insert(stamp(t0 + cut).nanos, truth_pose);
            prev = cut;
        }
        odom *= exp(&xi);
        let t1 = t0 + DT_S;
        messages.push((
            stamp(t1),
            Message::Odometry(OdometrySample {
                stamp: stamp(t1),
                odom_from_robot: odom,
            }),
        ));
        // Camera frames at t0 + offset.
        for (camera, (offset, latency)) in CAMERAS.iter().enumerate() {
            let t = t0 + offset;
            let Some(x) = truth.get(&stamp(t).nanos).copied() else {
                continue;
            };
            let mut detections = Vec::new();
            for (id, l) in &lms {
                let Some((z, _, _)) = measurement_model(&x, &l.coords) else {
                    continue;
                };
                let sector = if z.y.abs() <= std::f64::consts::FRAC_PI_3 {
                    0
                } else if z.y > 0.0 {
                    1
                } else {
                    2
                };
                if z.x > MAX_RANGE_M || sector != camera {
                    continue;
                }
                let r = z.x + cfg.range_noise_std_m * normal(&mut rng);
                let b = wrap_angle(z.y + cfg.bearing_noise_std_rad * normal(&mut rng));
                *detections_per_tag.entry(*id).or_insert(0) += 1;
                detections.push(RangeBearing {
                    stamp: stamp(t),
                    camera,
                    tag_id: *id,
                    range_m: r,
                    bearing_rad: b,
                    covariance: Matrix2::new(
                        cfg.range_noise_std_m.powi(2),
                        0.0,
                        0.0,
                        cfg.bearing_noise_std_rad.powi(2),
                    ),
                });
            }
            messages.push((
                stamp(t + latency),
                Message::Frame {
                    camera,
                    stamp: stamp(t),
                    detections,
                },
            ));
        }
    }
    messages.sort_by_key(|m| m.0);
    Run {
        messages,
        truth,
        prior_mean,
        prior_cov,
        detections_per_tag,
    }
}

fn estimator_for(run: &Run, cfg: &EkfConfig) -> Estimator {
    let mut prior = PriorMap::independent(&landmarks(), 3e-5, run.prior_mean);
    prior.robot_covariance = Some(run.prior_cov);
    let config = EstimatorConfig {
        ekf: cfg.clone(),
        num_cameras: CAMERAS.len(),
        ..EstimatorConfig::default()
    };
    Estimator::new(config, &prior).unwrap()
}

/// Drives the estimator with the run's messages, calling `advance` at 20 Hz of arrival time;
/// `each` sees the estimator after every advance.
fn drive(run: &Run, est: &mut Estimator, mut each: impl FnMut(&Estimator, &[Event])) {
    let mut next_tick = Stamp::from_secs_f64(0.05);
    for (arrival, msg) in &run.messages {
        while *arrival > next_tick {
            let ev = est.advance(next_tick);
            each(est, &ev);
            next_tick = next_tick.plus_secs(0.05);
        }
        match msg {
            Message::Odometry(o) => est.push_odometry(o.clone()).unwrap(),
            Message::Frame {
                camera,
                stamp,
                detections,
            } => {
                for d in detections {
                    if let Err(e) = est.push_observation(d.clone()) {
                        panic!("{d:?}: {e:?} (filter at {:?})", est.filter_stamp());
                    }
                }
                est.camera_heartbeat(*camera, *stamp).unwrap();
            }
        }
    }
    let ev = est.flush();
    each(est, &ev);
}

fn robot_nees(est: &Estimator, truth: &HashMap<i64, Pose2>) -> Option<(i64, f64)> {
    let e = est.estimate()?;
    let x = truth.get(&e.stamp.nanos)?;
    let err = log(&(e.map_from_robot.inverse() * x));
    let inv = e.robot_covariance.try_inverse()?;
    Some((e.stamp.nanos, (err.transpose() * inv * err).x))
}

#[test]
fn monte_carlo_nees_is_within_chi_square_bounds() {
    use statrs::distribution::{ChiSquared, ContinuousCDF};
    let cfg = EkfConfig {
        gate_chi2_2dof: None,
        ..EkfConfig::default()
    };
    const RUNS: usize = 100;
    // Per filter stamp: (sum of NEES, count).
    let mut per_stamp: HashMap<i64, (f64, usize)> = HashMap::new();
    let mut used_total = 0;
    for seed in 0..RUNS as u64 {
        let run = simulate(&cfg, seed);
        let mut est = estimator_for(&run, &cfg);
        let mut last = None;
        let mut seen = std::collections::HashSet::new();
        drive(&run, &mut est, |e, events| {
            // Detections come out in stamp order across the three cameras.
            for ev in events {
                if let Event::Observation(ObservationEvent {
                    observation,
                    outcome: Outcome::Used(_),
                    ..
                }) = ev
                {
                    assert!(last.is_none_or(|l| l <= observation.stamp));
                    last = Some(observation.stamp);
                }
            }
            if let Some((s, n)) = robot_nees(e, &run.truth)
                && seen.insert(s)
            {
                let slot = per_stamp.entry(s).or_insert((0.0, 0));
                slot.0 += n;
                slot.1 += 1;
            }
        });
        used_total += est.counts().used;
        assert_eq!(est.counts().total_rejected(), 0, "{:?}", est.counts());
    }
    assert!(
        used_total > 100 * RUNS as u64,
        "too few detections used: {used_total}"
    );
    let chi = ChiSquared::new(3.0 * RUNS as f64).unwrap();
    let lo = chi.inverse_cdf(0.025) / RUNS as f64;
    let hi = chi.inverse_cdf(0.975) / RUNS as f64;
    let averages: Vec<f64> = per_stamp
        .values()
        .filter(|(_, c)| *c == RUNS)
        .map(|(s, c)| s / *c as f64)
        .collect();
    assert!(
        averages.len() > 100,
        "only {} common stamps",
        averages.len()
    );
    let inside = averages.iter().filter(|a| (lo..=hi).contains(*a)).count();
    let frac = inside as f64 / averages.len() as f64;
    let mean = averages.iter().sum::<f64>() / averages.len() as f64;
    eprintln!(
        "NEES: {} stamps, mean {mean:.3}, {:.1}% inside [{lo:.3}, {hi:.3}]",
        averages.len(),
        100.0 * frac
    );
    // The per-stamp averages are strongly correlated in time (one run's early error persists),
    // so the fraction of stamps inside the bounds is no test. Two valid ones instead:
    // the time-mean of the per-stamp averages has no more variance than one of them, so it
    // must lie within the per-stamp 95% bounds; and every stamp must lie within bounds
    // Bonferroni-corrected for the number of stamps (family-wise 95%).
    assert!(
        (lo..=hi).contains(&mean),
        "mean NEES {mean} outside [{lo}, {hi}]"
    );
    let k = averages.len() as f64;
    let (blo, bhi) = (
        chi.inverse_cdf(0.025 / k) / RUNS as f64,
        chi.inverse_cdf(1.0 - 0.025 / k) / RUNS as f64,
    );
    for a in &averages {
        assert!(
            (blo..=bhi).contains(a),
            "a stamp's NEES {a} is outside [{blo}, {bhi}]"
        );
    }
}

fn det(est: &Estimator) -> f64 {
    est.ekf().robot_covariance().determinant()
}

#[test]
fn masked_landmarks_only_let_the_covariance_grow_and_are_still_reported() {
    let cfg = EkfConfig::default();
    let run = simulate(&cfg, 7);
    let mut est = estimator_for(&run, &cfg);
    est.set_masked(landmarks().iter().map(|l| l.0));
    let mut dets = vec![det(&est)];
    let mut reported: HashMap<u32, usize> = HashMap::new();
    drive(&run, &mut est, |e, events| {
        dets.push(det(e));
        for ev in events {
            if let Event::Observation(o) = ev {
                assert!(o.masked);
                assert_eq!(o.outcome, Outcome::Masked);
                *reported.entry(o.observation.tag_id).or_insert(0) += 1;
            }
        }
    });
    assert!(
        dets.windows(2).all(|w| w[1] >= w[0]),
        "determinant decreased"
    );
    assert!(dets.last() > dets.first());
    assert_eq!(reported, run.detections_per_tag);
    assert_eq!(
        est.counts().masked as usize,
        run.detections_per_tag.values().sum::<usize>()
    );
    assert_eq!(est.counts().used, 0);
}

#[test]
fn seen_landmarks_shrink_the_covariance_and_masking_some_keeps_the_rest() {
    let cfg = EkfConfig::default();
    let run = simulate(&cfg, 11);
    let mut open = estimator_for(&run, &cfg);
    let mut before_first_sighting = None;
    let mut decreased = false;
    let mut prev = det(&open);
    drive(&run, &mut open, |e, events| {
        let d = det(e);
        let used = events.iter().any(|ev| {
            matches!(
                ev,
                Event::Observation(ObservationEvent {
                    outcome: Outcome::Used(_),
                    ..
                })
            )
        });
        if used && before_first_sighting.is_none() {
            before_first_sighting = Some(prev);
        }
        decreased |= d < prev;
        prev = d;
    });
    let first = before_first_sighting.unwrap();
    assert!(decreased);
    assert!(det(&open) < first * 1e-2, "{} vs {first}", det(&open));

    // Masking every other landmark: fewer used, an uncertainty between the two extremes.
    let mut half = estimator_for(&run, &cfg);
    half.set_masked(landmarks().iter().step_by(2).map(|l| l.0));
    drive(&run, &mut half, |_, _| {});
    assert!(half.counts().masked > 0 && half.counts().used > 0);
    assert!(half.counts().used < open.counts().used);
    let mut none = estimator_for(&run, &cfg);
    none.set_masked(landmarks().iter().map(|l| l.0));
    drive(&run, &mut none, |_, _| {});
    assert!(det(&open) < det(&none));
    assert!(det(&half) < det(&none));
}

fn obs(stamp_s: f64, camera: usize, tag_id: u32, range_m: f64, bearing_rad: f64) -> RangeBearing {
    RangeBearing {
        stamp: Stamp::from_secs_f64(stamp_s),
        camera,
        tag_id,
        range_m,
        bearing_rad,
        covariance: Matrix2::new(0.01, 0.0, 0.0, 1e-4),
    }
}

fn odo(stamp_s: f64, x: f64) -> OdometrySample {
    OdometrySample {
        stamp: Stamp::from_secs_f64(stamp_s),
        odom_from_robot: pose(x, 0.0, 0.0),
    }
}

fn small_estimator(num_cameras: usize) -> Estimator {
    let prior = PriorMap::independent(&[(1, Point2::new(3.0, 0.0))], 1e-3, Pose2::identity());
    let cfg = EstimatorConfig {
        num_cameras,
        ..EstimatorConfig::default()
    };
    Estimator::new(cfg, &prior).unwrap()
}

#[test]
fn odometry_is_interpolated_to_the_observation_stamp() {
    let mut est = small_estimator(1);
    est.push_odometry(odo(0.0, 0.0)).unwrap();
    est.push_odometry(odo(1.0, 1.0)).unwrap();
    let p0 = est.ekf().robot_covariance();
    // Tag 99 is not mapped: predicted to its stamp, then refused.
    est.push_observation(obs(0.25, 0, 99, 2.0, 0.0)).unwrap();
    est.camera_heartbeat(0, Stamp::from_secs_f64(0.25)).unwrap();
    let events = est.advance(Stamp::from_secs_f64(0.25));
    assert!(matches!(
        events.as_slice(),
        [Event::Observation(ObservationEvent {
            outcome: Outcome::Rejected(RejectReason::UnknownLandmark),
            ..
        })]
    ));
    assert_eq!(est.filter_stamp(), Some(Stamp::from_secs_f64(0.25)));
    assert!((est.position_m() - Vector2::new(0.25, 0.0)).norm() < 1e-12);
    let t = pose(0.25, 0.0, 0.0);
    let f = crate::geometry::adjoint(&t.inverse());
    let expected = f * p0 * f.transpose() + process_noise(&est.config().ekf, &t, 0.25);
    assert!((est.ekf().robot_covariance() - expected).norm() < 1e-15);
    // current_estimate extrapolates to the latest odometry without moving the filter.
    let cur = est.current_estimate().unwrap();
    assert_eq!(cur.stamp, Stamp::from_secs_f64(1.0));
    assert!((cur.map_from_robot.translation.vector - Vector2::new(1.0, 0.0)).norm() < 1e-12);
    assert_eq!(est.filter_stamp(), Some(Stamp::from_secs_f64(0.25)));
    assert_eq!(est.counts().unknown_landmark, 1);
}

#[test]
fn bad_inputs_are_rejected_and_counted() {
    let mut est = small_estimator(2);
    // Before any odometry, a detection waits; once it is stale it is dropped.
    est.push_observation(obs(0.0, 0, 1, 3.0, 0.0)).unwrap();
    est.push_odometry(odo(0.5, 0.0)).unwrap();
    assert_eq!(
        est.push_odometry(odo(0.5, 0.1)),
        Err(RejectReason::TimeWentBackwards)
    );
    assert_eq!(
        est.push_odometry(odo(0.4, 0.1)),
        Err(RejectReason::TimeWentBackwards)
    );
    let mut nan_odo = odo(0.6, 0.0);
    nan_odo.odom_from_robot.translation.vector.x = f64::NAN;
    assert_eq!(est.push_odometry(nan_odo), Err(RejectReason::NonFinite));
    est.push_odometry(odo(1.0, 0.5)).unwrap();
    est.push_odometry(odo(4.0, 0.5)).unwrap();

    assert_eq!(
        est.push_observation(obs(0.7, 0, 1, f64::NAN, 0.0)),
        Err(RejectReason::NonFinite)
    );
    assert_eq!(
        est.push_observation(obs(0.7, 5, 1, 3.0, 0.0)),
        Err(RejectReason::UnknownCamera)
    );
    let mut asym = obs(0.7, 0, 1, 3.0, 0.0);
    asym.covariance[(0, 1)] = 0.004;
    assert_eq!(est.push_observation(asym), Err(RejectReason::BadCovariance));
    let mut indefinite = obs(0.7, 0, 1, 3.0, 0.0);
    indefinite.covariance = Matrix2::new(0.01, 0.02, 0.02, 0.01);
    assert_eq!(
        est.push_observation(indefinite),
        Err(RejectReason::BadCovariance)
    );
    est.push_observation(obs(0.8, 1, 1, 2.5, 0.0)).unwrap();

    // At 1.0 s camera 0 is silent; the 0.0 s detection is before the first odometry.
    let events = est.advance(Stamp::from_secs_f64(1.5));
    assert_eq!(est.counts().no_odometry, 1);
    // The 0.8 s detection has waited its 0.5 s and is used.
    assert_eq!(est.counts().used, 1, "{events:?}");
    // A detection older than the filter now is out of order.
    assert_eq!(
        est.push_observation(obs(0.9, 0, 1, 2.5, 0.0)),
        Err(RejectReason::TimeWentBackwards)
    );
    // One older than max_observation_age_s (2 s) at the last `now` is stale.
    let middle = est.advance(Stamp::from_secs_f64(3.5));
    assert_eq!(
        est.push_observation(obs(1.4, 0, 1, 2.5, 0.0)),
        Err(RejectReason::Stale)
    );
    assert_eq!(
        est.camera_heartbeat(3, Stamp::from_secs_f64(3.0)),
        Err(RejectReason::UnknownCamera)
    );
    let c = est.counts();
    assert_eq!(c.time_went_backwards, 3);
    assert_eq!(c.non_finite, 2);
    assert_eq!(c.unknown_camera, 2);
    assert_eq!(c.bad_covariance, 2);
    assert_eq!(c.stale, 1);
    assert_eq!(c.no_odometry, 1);
    // Every refused detection is also reported as an event (plus the refused odometry).
    let later = est.advance(Stamp::from_secs_f64(3.6));
    let refused = events
        .iter()
        .chain(middle.iter())
        .chain(later.iter())
        .filter(|e| {
            matches!(
                e,
                Event::Observation(ObservationEvent {
                    outcome: Outcome::Rejected(_),
                    ..
                })
            )
        })
        .count();
    assert_eq!(refused, 4 + 1 + 2);
}

#[test]
fn gated_outlier_is_counted_through_the_estimator() {
    let mut est = small_estimator(1);
    est.push_odometry(odo(0.0, 0.0)).unwrap();
    est.push_odometry(odo(0.2, 0.0)).unwrap();
    // Landmark 1 is 3 m ahead; an observation at 8 m cannot be it.
    est.push_observation(obs(0.1, 0, 1, 8.0, 0.0)).unwrap();
    est.push_observation(obs(0.1, 0, 1, 3.05, 0.0)).unwrap();
    est.camera_heartbeat(0, Stamp::from_secs_f64(0.1)).unwrap();
    est.advance(Stamp::from_secs_f64(0.2));
    assert_eq!(est.counts().gated, 1);
    assert_eq!(est.counts().used, 1);
}

#[test]
fn rts_smoother_lowers_error_and_covariance_and_ends_at_the_filter() {
    let cfg = EkfConfig {
        gate_chi2_2dof: None,
        ..EkfConfig::default()
    };
    let (mut filt_sq, mut smooth_sq) = (0.0, 0.0);
    for seed in 0..5 {
        let run = simulate(&cfg, 100 + seed);
        let mut est = estimator_for(&run, &cfg);
        let config = EstimatorConfig {
            record_steps: true,
            ..est.config().clone()
        };
        let mut prior = PriorMap::independent(&landmarks(), 3e-5, run.prior_mean);
        prior.robot_covariance = Some(run.prior_cov);
        est = Estimator::new(config, &prior).unwrap();
        drive(&run, &mut est, |_, _| {});
        let nodes = est.recorded_steps();
        let smoothed = smooth_rts(&nodes).unwrap();
        assert_eq!(smoothed.len(), nodes.len());
        let last_s = smoothed.last().unwrap();
        assert_eq!(last_s, &nodes.last().unwrap().posterior);
        for (node, s) in nodes.iter().zip(&smoothed) {
            assert!(
                s.covariance.fixed_view::<3, 3>(0, 0).trace()
                    <= node.posterior.covariance.fixed_view::<3, 3>(0, 0).trace() + 1e-12
            );
            let Some(x) = run.truth.get(&node.stamp.nanos) else {
                continue;
            };
            filt_sq += log(&(node.posterior.map_from_robot.inverse() * x))
                .xy()
                .norm_squared();
            smooth_sq += log(&(s.map_from_robot.inverse() * x)).xy().norm_squared();
        }
    }
    assert!(
        smooth_sq < 0.8 * filt_sq,
        "smoothed {smooth_sq} vs filtered {filt_sq}"
    );
}
