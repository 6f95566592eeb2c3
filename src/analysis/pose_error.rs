//! Absolute and relative pose error (APE, RPE) of one trajectory against another, as evo
//! (`evo_ape`, `evo_rpe`) computes them with its defaults, and NEES over time with chi-square
//! bounds.
//!
//! What flows in: two trajectories in the map frame ([`TrajectoryPoint`], stamp order). What
//! flows out: per-pair errors and their statistics ([`PoseErrorStats`]: rmse, mean, median,
//! std, min, max, as evo prints them), and a NEES series with its 95 % bounds.
//!
//! Definitions (evo's, SE(2) here since every pose is planar):
//! - association: each estimate pose is paired with the reference pose nearest in time, kept
//!   when within `max_dt_s` (evo's `--t_max_diff`, default 0.01 s); no alignment (evo's
//!   default without `--align`): both trajectories are already in `map`.
//! - APE: `E_i = Q_i^-1 P_i` (Q reference, P estimate); translation part `|t(E_i)|` metres,
//!   rotation part `|angle(E_i)|` radians.
//! - RPE: over pairs `(i, i + delta)` of associated poses (`delta` in frames, evo's default 1):
//!   `E_i = (Q_i^-1 Q_j)^-1 (P_i^-1 P_j)`; same parts.
//! - statistics: numpy's: `std` is the population standard deviation (ddof 0), `median` the
//!   middle value (mean of the two middle ones for an even count).
//! - NEES: `d^T P^-1 d`, `d = log(P_i^-1 Q_i)` in the estimate's body frame, 3 degrees of
//!   freedom; a consistent estimator's single-sample NEES lies in the chi-square(3) 2.5 %-97.5 %
//!   interval 95 % of the time ([`chi_square_bounds`], from `statrs`).

use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use super::{TrajectoryPoint, at_stamp};
use crate::geometry::{Pose2, log};

/// evo's default maximum stamp difference for associating two trajectories, s.
pub const EVO_DEFAULT_MAX_DT_S: f64 = 0.01;

/// Statistics of a sample of non-negative errors, named and computed as evo reports them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseErrorStats {
    /// Number of errors.
    pub n: usize,
    /// Root mean square.
    pub rmse: f64,
    /// Mean.
    pub mean: f64,
    /// Median (mean of the two middle values for an even count).
    pub median: f64,
    /// Population standard deviation (numpy's `std`, ddof 0).
    pub std: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
}

impl PoseErrorStats {
    /// Statistics of `values`; `None` when empty or when any value is not finite.
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let n = values.len();
        let nf = n as f64;
        let mean = values.iter().sum::<f64>() / nf;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / nf;
        let rmse = (values.iter().map(|v| v * v).sum::<f64>() / nf).sqrt();
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let mid = n / 2;
        let median = if n % 2 == 1 {
            sorted.get(mid).copied()?
        } else {
            0.5 * (sorted.get(mid - 1).copied()? + sorted.get(mid).copied()?)
        };
        Some(Self {
            n,
            rmse,
            mean,
            median,
            std: var.sqrt(),
            min: sorted.first().copied()?,
            max: sorted.last().copied()?,
        })
    }
}

/// Translation (m) and rotation (rad) parts of one pose error type.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseError {
    /// Stamp of each error (the estimate's; for RPE the first pose of the pair), s.
    pub stamp_s: Vec<f64>,
    /// `|t(E)|` per pair, metres.
    pub translation_m: Vec<f64>,
    /// `|angle(E)|` per pair, radians.
    pub rotation_rad: Vec<f64>,
    /// Statistics of `translation_m`.
    pub translation: Option<PoseErrorStats>,
    /// Statistics of `rotation_rad`.
    pub rotation: Option<PoseErrorStats>,
}

impl PoseError {
    fn from_errors(items: Vec<(f64, Pose2)>) -> Self {
        let stamp_s = items.iter().map(|(t, _)| *t).collect();
        let translation_m: Vec<f64> = items
            .iter()
            .map(|(_, e)| e.translation.vector.norm())
            .collect();
        let rotation_rad: Vec<f64> = items
            .iter()
            .map(|(_, e)| e.rotation.angle().abs())
            .collect();
        Self {
            translation: PoseErrorStats::of(&translation_m),
            rotation: PoseErrorStats::of(&rotation_rad),
            stamp_s,
            translation_m,
            rotation_rad,
        }
    }
}

/// Pairs each estimate pose with the reference pose nearest in time, within `max_dt_s`.
pub fn associate<'a>(
    estimate: &'a [TrajectoryPoint],
    reference: &'a [TrajectoryPoint],
    max_dt_s: f64,
) -> Vec<(&'a TrajectoryPoint, &'a TrajectoryPoint)> {
    estimate
        .iter()
        .filter_map(|e| {
            let r = at_stamp(reference, e.stamp)?;
            (r.stamp.seconds_since(e.stamp).abs() <= max_dt_s).then_some((e, r))
        })
        .collect()
}

/// APE of `estimate` against `reference` (see the module doc).
pub fn ape(
    estimate: &[TrajectoryPoint],
    reference: &[TrajectoryPoint],
    max_dt_s: f64,
) -> PoseError {
    let pairs = associate(estimate, reference, max_dt_s);
    PoseError::from_errors(
        pairs
            .iter()
            .map(|(e, r)| {
                (
                    e.stamp.as_secs_f64(),
                    r.map_from_robot.inverse() * e.map_from_robot,
                )
            })
            .collect(),
    )
}

/// RPE of `estimate` against `reference` over associated pairs `delta_frames` apart (see the
/// module doc); `delta_frames` 0 is taken as 1.
pub fn rpe(
    estimate: &[TrajectoryPoint],
    reference: &[TrajectoryPoint],
    max_dt_s: f64,
    delta_frames: usize,
) -> PoseError {
    let pairs = associate(estimate, reference, max_dt_s);
    let delta = delta_frames.max(1);
    PoseError::from_errors(
        pairs
            .iter()
            .zip(pairs.iter().skip(delta))
            .map(|((ei, ri), (ej, rj))| {
                let q = ri.map_from_robot.inverse() * rj.map_from_robot;
                let p = ei.map_from_robot.inverse() * ej.map_from_robot;
                (ei.stamp.as_secs_f64(), q.inverse() * p)
            })
            .collect(),
    )
}

/// The two-sided `1 - alpha` interval of chi-square with `dof` degrees of freedom: a consistent
/// estimator's NEES lies in it with probability `1 - alpha`. `None` for `dof` 0 or `alpha` not
/// in (0, 1).
pub fn chi_square_bounds(dof: f64, alpha: f64) -> Option<(f64, f64)> {
    if !(alpha > 0.0 && alpha < 1.0) {
        return None;
    }
    let chi = ChiSquared::new(dof).ok()?;
    Some((
        chi.inverse_cdf(alpha / 2.0),
        chi.inverse_cdf(1.0 - alpha / 2.0),
    ))
}

/// NEES of the estimate over time, with the 95 % chi-square(3) bounds of a single sample.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NeesSeries {
    /// Stamps of the estimate poses that had a covariance and a truth pose within `max_dt_s`, s.
    pub stamp_s: Vec<f64>,
    /// NEES at each stamp (3 dof).
    pub nees: Vec<f64>,
    /// Lower 2.5 % quantile of chi-square(3).
    pub lower: f64,
    /// Upper 97.5 % quantile of chi-square(3).
    pub upper: f64,
    /// Fraction of samples inside `[lower, upper]` (0.95 for a consistent estimator).
    pub fraction_inside: Option<f64>,
    /// Least-squares slope of NEES over time, per minute (about 0 for a consistent
    /// estimator; a filter growing overconfident climbs).
    #[serde(default)]
    pub slope_per_min: Option<f64>,
}

/// Least-squares slope of `y` over `x` (`None` with fewer than 2 distinct `x`).
pub fn least_squares_slope(x: &[f64], y: &[f64]) -> Option<f64> {
    let n = x.len().min(y.len());
    if n < 2 {
        return None;
    }
    let mx = x.iter().take(n).sum::<f64>() / n as f64;
    let my = y.iter().take(n).sum::<f64>() / n as f64;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (a, b) in x.iter().zip(y).take(n) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
    }
    (sxx > 0.0).then(|| sxy / sxx)
}

/// NIS (normalised innovation squared, 2 dof) of a run's range/bearing updates against the
/// chi-square(2) 95 % bounds of a single sample.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NisSeries {
    /// Stamps of the updates, s.
    pub stamp_s: Vec<f64>,
    /// NIS of each update.
    pub nis: Vec<f64>,
    /// Mean NIS (2 for a model that fits).
    pub mean: Option<f64>,
    /// Lower 2.5 % quantile of chi-square(2).
    pub lower: f64,
    /// Upper 97.5 % quantile of chi-square(2).
    pub upper: f64,
    /// Fraction of updates inside `[lower, upper]` (0.95 when the model fits).
    pub fraction_inside: Option<f64>,
}

/// The [`NisSeries`] of `(stamp, nis)` pairs.
pub fn nis_series(values: &[(crate::types::Stamp, f64)]) -> NisSeries {
    let (lower, upper) = chi_square_bounds(2.0, 0.05).unwrap_or((f64::NAN, f64::NAN));
    let finite: Vec<(f64, f64)> = values
        .iter()
        .filter(|(_, v)| v.is_finite())
        .map(|(t, v)| (t.as_secs_f64(), *v))
        .collect();
    let n = finite.len();
    NisSeries {
        stamp_s: finite.iter().map(|p| p.0).collect(),
        nis: finite.iter().map(|p| p.1).collect(),
        mean: (n > 0).then(|| finite.iter().map(|p| p.1).sum::<f64>() / n as f64),
        lower,
        upper,
        fraction_inside: (n > 0).then(|| {
            finite
                .iter()
                .filter(|p| (lower..=upper).contains(&p.1))
                .count() as f64
                / n as f64
        }),
    }
}

/// NEES of each estimate pose against the nearest `truth` pose within `max_dt_s`.
pub fn nees_series(
    estimate: &[TrajectoryPoint],
    truth: &[TrajectoryPoint],
    max_dt_s: f64,
) -> NeesSeries {
    let (lower, upper) = chi_square_bounds(3.0, 0.05).unwrap_or((f64::NAN, f64::NAN));
    let mut out = NeesSeries {
        lower,
        upper,
        ..NeesSeries::default()
    };
    for (e, t) in associate(estimate, truth, max_dt_s) {
        let Some(inv) = e.covariance_body.and_then(|c| c.try_inverse()) else {
            continue;
        };
        let d = log(&(e.map_from_robot.inverse() * t.map_from_robot));
        let v = (d.transpose() * inv * d)[(0, 0)];
        if v.is_finite() {
            out.stamp_s.push(e.stamp.as_secs_f64());
            out.nees.push(v);
        }
    }
    if !out.nees.is_empty() {
        let inside = out
            .nees
            .iter()
            .filter(|v| (lower..=upper).contains(*v))
            .count();
        out.fraction_inside = Some(inside as f64 / out.nees.len() as f64);
        let minutes: Vec<f64> = out.stamp_s.iter().map(|t| t / 60.0).collect();
        out.slope_per_min = least_squares_slope(&minutes, &out.nees);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose;
    use crate::types::Stamp;
    use nalgebra::Matrix3;

    fn tp(t_s: f64, x: f64, y: f64, th: f64) -> TrajectoryPoint {
        TrajectoryPoint {
            stamp: Stamp {
                nanos: (t_s * 1e9).round() as i64,
            },
            map_from_robot: pose(x, y, th),
            covariance_body: None,
        }
    }

    #[test]
    fn evo_statistics_use_the_population_std_and_the_middle_median() {
        let s = PoseErrorStats::of(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!((s.n, s.min, s.max), (4, 1.0, 4.0));
        assert!((s.mean - 2.5).abs() < 1e-15);
        assert!((s.median - 2.5).abs() < 1e-15);
        // numpy.std([1, 2, 3, 4]) = sqrt(1.25); rmse = sqrt(30 / 4)
        assert!((s.std - 1.25f64.sqrt()).abs() < 1e-15);
        assert!((s.rmse - 7.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(PoseErrorStats::of(&[3.0, 1.0, 2.0]).unwrap().median, 2.0);
        assert!(PoseErrorStats::of(&[]).is_none());
        assert!(PoseErrorStats::of(&[f64::NAN]).is_none());
    }

    /// Hand-computed APE: reference at the origin facing +x; the estimate offset in the map by
    /// (3, 4) with heading 0.1 rad gives E = Q^-1 P = P: |t| = 5, angle 0.1. A reference turned
    /// by pi/2 sees the map offset (1, 0) as body (0, -1): |t| = 1.
    #[test]
    fn ape_matches_hand_computed_values() {
        let reference = [
            tp(0.0, 0.0, 0.0, 0.0),
            tp(1.0, 2.0, 0.0, std::f64::consts::FRAC_PI_2),
        ];
        let estimate = [
            tp(0.0, 3.0, 4.0, 0.1),
            tp(1.0, 3.0, 0.0, std::f64::consts::FRAC_PI_2 - 0.2),
        ];
        let a = ape(&estimate, &reference, EVO_DEFAULT_MAX_DT_S);
        assert_eq!(a.translation_m.len(), 2);
        assert!((a.translation_m[0] - 5.0).abs() < 1e-12);
        assert!((a.translation_m[1] - 1.0).abs() < 1e-12);
        assert!((a.rotation_rad[0] - 0.1).abs() < 1e-12);
        assert!((a.rotation_rad[1] - 0.2).abs() < 1e-12);
        let t = a.translation.unwrap();
        assert!((t.rmse - 13.0f64.sqrt()).abs() < 1e-12); // sqrt((25 + 1) / 2)
        assert!((t.mean - 3.0).abs() < 1e-12 && (t.std - 2.0).abs() < 1e-12);
        // A pose with no reference within 10 ms is not associated.
        let late = [tp(0.5, 0.0, 0.0, 0.0)];
        assert!(
            ape(&late, &reference, EVO_DEFAULT_MAX_DT_S)
                .translation
                .is_none()
        );
    }

    /// Hand-computed RPE with delta 1: the reference drives 1 m along +x per step; the estimate
    /// drives 1.1 m per step, so every relative error is 0.1 m of translation and no rotation,
    /// however far the estimate has drifted in absolute terms. A constant offset gives 0.
    #[test]
    fn rpe_matches_hand_computed_values_and_ignores_constant_offsets() {
        let reference: Vec<_> = (0..5)
            .map(|i| tp(f64::from(i), f64::from(i), 0.0, 0.0))
            .collect();
        let estimate: Vec<_> = (0..5)
            .map(|i| tp(f64::from(i), 1.1 * f64::from(i), 0.0, 0.0))
            .collect();
        let r = rpe(&estimate, &reference, EVO_DEFAULT_MAX_DT_S, 1);
        assert_eq!(r.translation_m.len(), 4);
        for e in &r.translation_m {
            assert!((e - 0.1).abs() < 1e-12, "{e}");
        }
        assert!(r.rotation.unwrap().max < 1e-12);
        let r2 = rpe(&estimate, &reference, EVO_DEFAULT_MAX_DT_S, 2);
        assert_eq!(r2.translation_m.len(), 3);
        assert!((r2.translation.unwrap().mean - 0.2).abs() < 1e-12);
        let shifted: Vec<_> = reference
            .iter()
            .map(|p| {
                tp(
                    p.stamp.as_secs_f64(),
                    p.map_from_robot.translation.x + 5.0,
                    1.0,
                    0.0,
                )
            })
            .collect();
        assert!(
            rpe(&shifted, &reference, EVO_DEFAULT_MAX_DT_S, 1)
                .translation
                .unwrap()
                .max
                < 1e-12
        );
        // A heading change of 0.3 rad per step in the estimate only: rotation part 0.3.
        let turning: Vec<_> = reference
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let mut q = *p;
                q.map_from_robot = pose(i as f64, 0.0, 0.3 * i as f64);
                q
            })
            .collect();
        let rt = rpe(&turning, &reference, EVO_DEFAULT_MAX_DT_S, 1);
        assert!((rt.rotation.unwrap().mean - 0.3).abs() < 1e-12);
    }

    #[test]
    fn chi_square_bounds_are_the_tabulated_quantiles() {
        // chi2(3): 2.5 % = 0.2158, 97.5 % = 9.3484 (standard tables).
        let (lo, hi) = chi_square_bounds(3.0, 0.05).unwrap();
        assert!((lo - 0.215_795).abs() < 1e-5, "{lo}");
        assert!((hi - 9.348_404).abs() < 1e-5, "{hi}");
        assert!(chi_square_bounds(3.0, 0.0).is_none());
    }

    /// Samples drawn from the estimate's own covariance give NEES inside the 95 % bounds about
    /// 95 % of the time (Monte Carlo, fixed seed).
    #[test]
    fn nees_of_a_consistent_estimate_stays_inside_the_bounds_95_percent_of_the_time() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let cov = Matrix3::new(0.04, 0.01, 0.0, 0.01, 0.09, 0.002, 0.0, 0.002, 0.01);
        let l = cov.cholesky().unwrap().l();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut est = Vec::new();
        let mut truth = Vec::new();
        for i in 0..4000 {
            let t = f64::from(i) * 0.1;
            let z = nalgebra::Vector3::from_fn(|_, _| StandardNormal.sample(&mut rng));
            let d = l * z;
            let e = tp(t, f64::from(i) * 0.01, 1.0, 0.3);
            let truth_pose = e.map_from_robot * crate::geometry::exp(&d);
            est.push(TrajectoryPoint {
                covariance_body: Some(cov),
                ..e
            });
            truth.push(TrajectoryPoint {
                map_from_robot: truth_pose,
                ..tp(t, 0.0, 0.0, 0.0)
            });
        }
        let s = nees_series(&est, &truth, EVO_DEFAULT_MAX_DT_S);
        assert_eq!(s.nees.len(), 4000);
        let f = s.fraction_inside.unwrap();
        assert!((f - 0.95).abs() < 0.015, "{f}");
        let mean = s.nees.iter().sum::<f64>() / s.nees.len() as f64;
        assert!((mean - 3.0).abs() < 0.15, "{mean}");
    }
}
