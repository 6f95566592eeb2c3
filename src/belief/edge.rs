//! Simulating one roadmap edge: turn in place toward the target in steps of at most
//! `max_turn_step_rad`, then drive straight in steps of at most `max_step_m`; every step lasts
//! `step_dt_s` and is a process update followed by a measurement update at the new mean
//! (docs/REFERENCE.md, Edges).
//!
//! In: models, landmark positions, the present landmarks near the edge, the start mean pose
//! and the target point. Out: the end mean pose (the simulated absolute heading, the exact
//! target position) and the whole edge as one [`Scattering`] transform. [`EdgeCache`] keeps
//! transforms per (from node, to node, quantised start heading, present set).

use std::collections::HashMap;

use nalgebra::{DMatrix, Matrix3, Point2};

use super::models::{PlanningModels, in_sensor_range};
use super::scattering::Scattering;
use crate::geometry::{Pose2, heading, point_segment_distance, pose};
use crate::lepd::{LandmarkIndex, LandmarkSet};

/// Turning stops when the remaining angle is at most this, rad (as in the reference).
const TURN_DONE_RAD: f64 = 1e-6;
/// Driving stops when the remaining distance is at most this, m (as in the reference).
const DRIVE_DONE_M: f64 = 1e-6;
/// Heading resolution of the cache key, rad: node headings are edge directions, equal to
/// rounding error, so any finer quantum only costs cache misses. The cache simulates from the
/// key's heading (not from whichever start pose it saw first), so a transform does not depend
/// on the order in which edges were asked for.
const HEADING_QUANTUM_RAD: f64 = 1e-9;
/// Most steps one edge may take. The planner refuses a problem with a longer edge
/// ([`edge_step_count`]); the walk stops here only on NaN or absurd inputs.
pub const MAX_EDGE_STEPS: usize = 1_000_000;

/// The steps an edge of `length_m` takes at most: a half-turn in place, then the drive
/// (an upper bound; compare it with [`MAX_EDGE_STEPS`]).
pub fn edge_step_count(models: &PlanningModels, length_m: f64) -> f64 {
    (std::f64::consts::PI / models.max_turn_step_rad).ceil() + (length_m / models.max_step_m).ceil()
}

/// The result of simulating an edge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgeSimulation {
    /// Mean pose at the end: the heading the simulated robot ended with (absolute, world
    /// frame) and exactly the target position.
    pub end_world_from_robot: Pose2,
    /// The whole edge as one transform; `transform.apply(cov)` is the end covariance.
    pub transform: Scattering,
}

/// Landmarks within `range_m` of the segment `a`-`b` (by [`in_sensor_range`], the rule the
/// measurement model uses too), ascending index: the only ones an edge can observe (reference
/// `find_beacons_along_path`, which keeps strictly closer ones; see docs/REFERENCE.md).
pub fn landmarks_near_segment(
    landmarks_in_world: &[Point2<f64>],
    a: &Point2<f64>,
    b: &Point2<f64>,
    range_m: f64,
) -> Vec<LandmarkIndex> {
    landmarks_in_world
        .iter()
        .enumerate()
        .filter(|(_, l)| in_sensor_range(point_segment_distance(l, a, b), range_m))
        .map(|(i, _)| i)
        .collect()
}

/// Walks the steps of an edge from `start` to `target`, calling `step(increment, new_mean)`
/// for each (`increment` = old_robot_from_new_robot). Returns the end mean pose.
pub fn for_each_step(
    models: &PlanningModels,
    start: &Pose2,
    target: &Point2<f64>,
    mut step: impl FnMut(&Pose2, &Pose2),
) -> Pose2 {
    let mut mean = *start;
    let mut steps = 0;
    let dist = (target - crate::geometry::position(start)).norm();
    if dist > DRIVE_DONE_M {
        loop {
            let p = mean.inverse_transform_point(target);
            let angle = p.y.atan2(p.x);
            if angle.is_nan() || angle.abs() <= TURN_DONE_RAD || steps >= MAX_EDGE_STEPS {
                break;
            }
            let turn = angle.clamp(-models.max_turn_step_rad, models.max_turn_step_rad);
            let inc = pose(0.0, 0.0, turn);
            mean *= inc;
            step(&inc, &mean);
            steps += 1;
        }
    }
    loop {
        let remaining = mean.inverse_transform_point(target).x;
        if remaining.is_nan() || remaining <= DRIVE_DONE_M || steps >= MAX_EDGE_STEPS {
            break;
        }
        let inc = pose(remaining.min(models.max_step_m), 0.0, 0.0);
        mean *= inc;
        step(&inc, &mean);
        steps += 1;
    }
    pose(target.x, target.y, heading(&mean))
}

/// Simulates an edge with the landmarks `present` (indices into `landmarks_in_world`; pass
/// only those near the edge, see [`landmarks_near_segment`]) and composes every step into one
/// transform with the star product.
pub fn simulate_edge(
    models: &PlanningModels,
    landmarks_in_world: &[Point2<f64>],
    present: &[LandmarkIndex],
    start: &Pose2,
    target: &Point2<f64>,
) -> EdgeSimulation {
    let mut acc = Scattering::identity();
    let end = for_each_step(models, start, target, |inc, mean| {
        let (f, q) = models.process(inc);
        acc = acc.then_process(&f, &q);
        if present.is_empty() {
            return;
        }
        let m = models.measurement_information(mean, landmarks_in_world, present);
        if m != Matrix3::zeros() {
            acc = acc.then_measurement(&m);
        }
    });
    EdgeSimulation {
        end_world_from_robot: end,
        transform: acc,
    }
}

/// The same edge by the textbook iterative EKF (predict `F S F^T + Q`, then the stacked
/// Kalman update with all visible landmarks, Joseph form `(I-KH) S (I-KH)^T + K R K^T`): the ground truth that the one-step
/// transform must reproduce. Slow (heap matrices); for tests and benchmarks.
pub fn iterative_ekf_edge(
    models: &PlanningModels,
    landmarks_in_world: &[Point2<f64>],
    present: &[LandmarkIndex],
    start: &Pose2,
    target: &Point2<f64>,
    start_cov: &Matrix3<f64>,
) -> (Pose2, Matrix3<f64>) {
    let mut cov = *start_cov;
    let end = for_each_step(models, start, target, |inc, mean| {
        let (f, q) = models.process(inc);
        cov = f * cov * f.transpose() + q;
        let visible: Vec<Point2<f64>> = present
            .iter()
            .filter_map(|&i| landmarks_in_world.get(i))
            .filter_map(|l| models.visible_in_robot(mean, l))
            .collect();
        if visible.is_empty() {
            return;
        }
        let n = visible.len();
        // The planner's noise model: R divided by the detection probability.
        let (var_r, var_b) = models.effective_measurement_variances();
        let mut h = DMatrix::<f64>::zeros(2 * n, 3);
        let mut r = DMatrix::<f64>::zeros(2 * n, 2 * n);
        for (k, p) in visible.iter().enumerate() {
            let (hr, hb) = PlanningModels::measurement_rows(p);
            for j in 0..3 {
                h[(2 * k, j)] = hr[j];
                h[(2 * k + 1, j)] = hb[j];
            }
            r[(2 * k, 2 * k)] = var_r;
            r[(2 * k + 1, 2 * k + 1)] = var_b;
        }
        let c = DMatrix::from_iterator(3, 3, cov.iter().copied());
        let r_mat = r.clone();
        let s = &h * &c * h.transpose() + r;
        if let Some(s_inv) = s.try_inverse() {
            let k = &c * h.transpose() * s_inv;
            // Joseph form: the same posterior as (I - K H) S, numerically symmetric.
            let ikh = DMatrix::identity(3, 3) - &k * &h;
            let updated = &ikh * &c * ikh.transpose() + &k * r_mat * k.transpose();
            cov = Matrix3::from_iterator(updated.iter().copied());
        }
    });
    (end, cov)
}

/// Quantised heading for cache keys.
fn heading_key(p: &Pose2) -> i64 {
    (heading(p) / HEADING_QUANTUM_RAD).round() as i64
}

/// The start pose an edge is simulated from: the position of `p` and the heading of its key,
/// so that every start pose with the same key gets the same transform, bit for bit.
fn canonical_start(p: &Pose2, key: i64) -> Pose2 {
    let t = p.translation.vector;
    pose(t.x, t.y, key as f64 * HEADING_QUANTUM_RAD)
}

/// One edge as [`EdgeCache::get`] keys it: the search graph's node ids `from -> to`, the mean
/// pose the robot starts from and the position it drives to (map frame, metres, radians).
#[derive(Clone, Copy, Debug)]
pub struct EdgeQuery<'a> {
    /// The search graph's node the edge leaves.
    pub from: usize,
    /// The search graph's node the edge reaches.
    pub to: usize,
    /// The belief's mean pose at `from` (its heading is quantised for the key).
    pub start: &'a Pose2,
    /// The position of `to`.
    pub target: &'a Point2<f64>,
}

/// Edge transforms cached per (from node, to node, quantised start heading) and then per set
/// of present landmarks near the edge. Node ids are whatever the caller uses (the search
/// graph's indices). One cache serves every belief and every configuration of a plan call.
/// The edge is simulated from the canonical start (position, quantised heading), so what the
/// cache returns is a function of the key alone: evaluations do not depend on their order,
/// and a resumed experiment reproduces an uninterrupted one bit for bit.
#[derive(Debug, Default)]
pub struct EdgeCache {
    map: HashMap<(usize, usize, i64), HashMap<LandmarkSet, EdgeSimulation>>,
    hits: u64,
    misses: u64,
}

impl EdgeCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// The edge with exactly the landmarks `present_near` present (only landmarks near the
    /// edge should be included, so that equal keys mean equal transforms).
    pub fn get(
        &mut self,
        models: &PlanningModels,
        landmarks_in_world: &[Point2<f64>],
        edge: EdgeQuery<'_>,
        present_near: &LandmarkSet,
    ) -> EdgeSimulation {
        let EdgeQuery {
            from,
            to,
            start,
            target,
        } = edge;
        let key = heading_key(start);
        let inner = self.map.entry((from, to, key)).or_default();
        if let Some(sim) = inner.get(present_near) {
            self.hits += 1;
            return *sim;
        }
        self.misses += 1;
        let present: Vec<LandmarkIndex> = present_near.iter().collect();
        let start = canonical_start(start, key);
        let sim = simulate_edge(models, landmarks_in_world, &present, &start, target);
        inner.insert(present_near.clone(), sim);
        sim
    }

    /// (hits, misses) so far.
    pub fn stats(&self) -> (u64, u64) {
        (self.hits, self.misses)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn steps_follow_the_reference_discretisation() {
        let m = PlanningModels::default();
        let mut incs = Vec::new();
        let end = for_each_step(
            &m,
            &pose(0.0, 0.0, 0.0),
            &Point2::new(-2.5, 0.0),
            |inc, _| incs.push(*inc),
        );
        // turn by pi in steps of 1, 1, 1, pi-3; then drive 1, 1, 0.5
        assert_eq!(incs.len(), 7);
        for inc in &incs[..3] {
            assert!((heading(inc) - 1.0).abs() < 1e-12);
        }
        assert!((heading(&incs[3]) - (std::f64::consts::PI - 3.0)).abs() < 1e-9);
        assert!((incs[6].translation.x - 0.5).abs() < 1e-9);
        assert!((end.translation.vector - nalgebra::Vector2::new(-2.5, 0.0)).norm() == 0.0);
        assert!((heading(&end).abs() - std::f64::consts::PI).abs() < 1e-9);
    }

    #[test]
    fn no_landmarks_means_pure_process_growth() {
        let m = PlanningModels::default();
        let sim = simulate_edge(&m, &[], &[], &pose(0.0, 0.0, 0.0), &Point2::new(3.0, 0.0));
        let cov = sim.transform.apply(&Matrix3::identity());
        // driving 3 m straight with heading variance 1: lateral variance grows by ~ 3^2
        assert!(cov[(1, 1)] > 9.0 && cov[(0, 0)] > 1.0);
    }

    fn arb_case() -> impl Strategy<Value = (Pose2, Point2<f64>, Vec<Point2<f64>>, Vec<bool>)> {
        (
            (-5.0..5.0f64, -5.0..5.0f64, -3.1..3.1f64),
            (-8.0..8.0f64, -8.0..8.0f64),
            prop::collection::vec((-10.0..10.0f64, -10.0..10.0f64, any::<bool>()), 0..8),
        )
            .prop_map(|((x, y, th), (tx, ty), ls)| {
                let (lm, present): (Vec<_>, Vec<_>) = ls
                    .into_iter()
                    .map(|(a, b, p)| (Point2::new(a, b), p))
                    .unzip();
                (pose(x, y, th), Point2::new(tx, ty), lm, present)
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn one_step_transfer_matches_iterative_ekf((start, target, lms, present) in arb_case()) {
            let m = PlanningModels::default();
            let near = landmarks_near_segment(&lms, &crate::geometry::position(&start), &target,
                m.max_sensor_range_m);
            let present: Vec<usize> = near.into_iter().filter(|&i| present[i]).collect();
            let cov0 = m.initial_covariance();
            let sim = simulate_edge(&m, &lms, &present, &start, &target);
            let (end, cov) = iterative_ekf_edge(&m, &lms, &present, &start, &target, &cov0);
            let fast = sim.transform.apply(&cov0);
            prop_assert!((end.translation.vector - sim.end_world_from_robot.translation.vector).norm() == 0.0);
            let err = (fast - cov).amax() / cov.amax();
            prop_assert!(err < 1e-8, "relative error {err}: {fast} vs {cov}");
        }

        /// A detection probability p < 1 (expected information) is, on every edge, the
        /// iterative EKF whose measurement noise standard deviations are divided by sqrt(p)
        /// with p = 1; and lowering p never shrinks the end covariance (Loewner order).
        #[test]
        fn detection_probability_is_the_iterative_ekf_with_the_noise_divided_by_it(
            (start, target, lms, present) in arb_case(),
            p in 0.02..1.0f64,
            q in 0.02..1.0f64,
        ) {
            let base = PlanningModels::default();
            let with_p = PlanningModels { detection_probability: p, ..base.clone() };
            let scaled = PlanningModels {
                range_noise_std_m: base.range_noise_std_m / p.sqrt(),
                bearing_noise_std_rad: base.bearing_noise_std_rad / p.sqrt(),
                ..base.clone()
            };
            let near = landmarks_near_segment(&lms, &crate::geometry::position(&start), &target,
                base.max_sensor_range_m);
            let present: Vec<usize> = near.into_iter().filter(|&i| present[i]).collect();
            let cov0 = base.initial_covariance();
            let fast = simulate_edge(&with_p, &lms, &present, &start, &target).transform.apply(&cov0);
            let (_, truth) = iterative_ekf_edge(&scaled, &lms, &present, &start, &target, &cov0);
            let err = (fast - truth).amax() / truth.amax();
            prop_assert!(err < 1e-8, "relative error {err}: {fast} vs {truth}");
            // The EKF's own noise model follows p as well.
            let (_, ekf_p) = iterative_ekf_edge(&with_p, &lms, &present, &start, &target, &cov0);
            prop_assert!((ekf_p - truth).amax() / truth.amax() < 1e-8);
            // Lower p, larger covariance: the difference is positive semidefinite.
            let (lo, hi) = (p.min(q), p.max(q));
            let cov_of = |p: f64| {
                let m = PlanningModels { detection_probability: p, ..base.clone() };
                simulate_edge(&m, &lms, &present, &start, &target).transform.apply(&cov0)
            };
            let (c_lo, c_hi) = (cov_of(lo), cov_of(hi));
            let min_eig = (c_lo - c_hi).symmetric_eigenvalues().min();
            prop_assert!(min_eig >= -1e-9 * c_hi.amax(), "p {lo} vs {hi}: eigenvalue {min_eig}");
        }
    }

    #[test]
    fn detection_probability_one_is_the_paper_model_bit_for_bit() {
        // The default (p = 1) information is exactly sum H^T R^-1 H with 1/sigma^2 weights.
        let m = PlanningModels::default();
        assert_eq!(m.detection_probability, 1.0);
        let lms = [
            Point2::new(1.0, 1.0),
            Point2::new(2.0, -1.5),
            Point2::new(-3.0, 0.2),
        ];
        let x = pose(0.3, -0.2, 0.4);
        let (wr, wb) = (
            1.0 / m.range_noise_std_m.powi(2),
            1.0 / m.bearing_noise_std_rad.powi(2),
        );
        let mut expect = Matrix3::zeros();
        for l in &lms {
            let p = m.visible_in_robot(&x, l).unwrap();
            let (hr, hb) = PlanningModels::measurement_rows(&p);
            expect += hr * hr.transpose() * wr + hb * hb.transpose() * wb;
        }
        assert_eq!(m.measurement_information(&x, &lms, &[0, 1, 2]), expect);
        // and p < 1 scales it
        let half = PlanningModels {
            detection_probability: 0.5,
            ..m.clone()
        };
        let scaled = half.measurement_information(&x, &lms, &[0, 1, 2]);
        assert!((scaled - expect * 0.5).amax() < 1e-12 * expect.amax());
        assert_ne!(scaled, expect);
    }

    #[test]
    fn cache_reuses_transforms_per_heading_and_present_set() {
        let m = PlanningModels::default();
        let lms = [Point2::new(1.0, 1.0), Point2::new(2.0, -1.0)];
        let mut c = EdgeCache::new();
        let s = pose(0.0, 0.0, 0.0);
        let t = Point2::new(3.0, 0.0);
        let all: LandmarkSet = [0, 1].into_iter().collect();
        let one: LandmarkSet = [1].into_iter().collect();
        let edge = |start| EdgeQuery {
            from: 0,
            to: 1,
            start,
            target: &t,
        };
        let turned = pose(0.0, 0.0, 1.0);
        let a = c.get(&m, &lms, edge(&s), &all);
        let b = c.get(&m, &lms, edge(&s), &all);
        assert_eq!(a, b);
        let d = c.get(&m, &lms, edge(&s), &one);
        assert_ne!(a.transform, d.transform);
        let e = c.get(&m, &lms, edge(&turned), &all);
        assert_ne!(a.transform, e.transform);
        assert_eq!(c.stats(), (1, 3));
        let direct = simulate_edge(&m, &lms, &[0, 1], &s, &t);
        assert_eq!(direct, a);
    }

    #[test]
    fn cached_transforms_do_not_depend_on_which_start_pose_came_first() {
        // Two start headings one rounding error apart share a key; whichever is asked for
        // first, both get the transform of the canonical heading.
        let m = PlanningModels::default();
        let lms = [Point2::new(1.0, 1.0), Point2::new(2.0, -1.0)];
        let t = Point2::new(3.0, 0.5);
        let all: LandmarkSet = [0, 1].into_iter().collect();
        let h = 0.3;
        let a = pose(0.0, 0.0, h);
        let b = pose(0.0, 0.0, h + 3e-16);
        let edge = |start| EdgeQuery {
            from: 0,
            to: 1,
            start,
            target: &t,
        };
        let mut first_a = EdgeCache::new();
        let x1 = first_a.get(&m, &lms, edge(&a), &all);
        let x2 = first_a.get(&m, &lms, edge(&b), &all);
        let mut first_b = EdgeCache::new();
        let y2 = first_b.get(&m, &lms, edge(&b), &all);
        let y1 = first_b.get(&m, &lms, edge(&a), &all);
        assert_eq!((x1, x2), (y1, y2));
        assert_eq!(x1, x2);
        let mut fresh = EdgeCache::new();
        assert_eq!(fresh.get(&m, &lms, edge(&b), &all), x1);
        // Not vacuous: simulated from the two poses themselves, the transforms differ in
        // their last bits, so a cache keeping the first pose it saw would depend on order.
        let present: Vec<usize> = vec![0, 1];
        assert_ne!(
            simulate_edge(&m, &lms, &present, &a, &t).transform,
            simulate_edge(&m, &lms, &present, &b, &t).transform
        );
    }
}
