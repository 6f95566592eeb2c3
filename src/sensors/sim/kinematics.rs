//! Unicycle kinematics with actuation noise (the true motion), and the odometry model that
//! measures it with drift.

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::geometry::{Pose2, adjoint, arclength, exp, log};

/// How the base fails to do exactly what it is told (multiplicative and additive Gaussian
/// noise on each commanded speed, drawn every physics step).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuationNoise {
    /// Relative std of the forward speed actually achieved (0.05 = 5 %).
    pub linear_scale_std: f64,
    /// Additive std of the forward speed, m/s.
    pub linear_std_mps: f64,
    /// Relative std of the yaw rate actually achieved.
    pub angular_scale_std: f64,
    /// Additive std of the yaw rate, rad/s.
    pub angular_std_radps: f64,
}

impl Default for ActuationNoise {
    fn default() -> Self {
        Self {
            linear_scale_std: 0.05,
            linear_std_mps: 0.01,
            angular_scale_std: 0.05,
            angular_std_radps: 0.01,
        }
    }
}

/// Odometry drift (the estimator's process-noise model, brule-reference.md section 1: along-
/// and cross-track noise per sqrt(metre), heading noise per sqrt(metre) and per sqrt(second)).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryNoise {
    /// Along-track std per sqrt(metre driven), m/sqrt(m).
    pub along_track_noise_m_per_sqrt_m: f64,
    /// Cross-track std per sqrt(metre driven), m/sqrt(m).
    pub cross_track_noise_m_per_sqrt_m: f64,
    /// Heading std per sqrt(metre driven), rad/sqrt(m).
    pub heading_noise_rad_per_sqrt_m: f64,
    /// Heading std per sqrt(second), rad/sqrt(s) (gyro drift; also while turning in place).
    pub heading_noise_rad_per_sqrt_s: f64,
    /// Position std per sqrt(second) on both body axes, m/sqrt(s) (drift while standing).
    /// Default 0.
    pub position_noise_m_per_sqrt_s: f64,
}

impl Default for OdometryNoise {
    fn default() -> Self {
        // The `simulated` robot model (crate::model::ModelPreset::Simulated): Spot's
        // along/cross-track values, and heading noise per metre and per second.
        Self {
            along_track_noise_m_per_sqrt_m: 0.02,
            cross_track_noise_m_per_sqrt_m: 0.02,
            heading_noise_rad_per_sqrt_m: 1e-3,
            heading_noise_rad_per_sqrt_s: 1e-3,
            position_noise_m_per_sqrt_s: 0.0,
        }
    }
}

impl OdometryNoise {
    /// Every noise multiplied by `k` (a world `k` times worse than the model: `brule trial
    /// --odometry-drift-scale`, the replanning experiment's x5 drift).
    pub fn scaled(self, k: f64) -> Self {
        Self {
            along_track_noise_m_per_sqrt_m: self.along_track_noise_m_per_sqrt_m * k,
            cross_track_noise_m_per_sqrt_m: self.cross_track_noise_m_per_sqrt_m * k,
            heading_noise_rad_per_sqrt_m: self.heading_noise_rad_per_sqrt_m * k,
            heading_noise_rad_per_sqrt_s: self.heading_noise_rad_per_sqrt_s * k,
            position_noise_m_per_sqrt_s: self.position_noise_m_per_sqrt_s * k,
        }
    }
}

fn gauss(rng: &mut dyn Rng, std: f64) -> f64 {
    if std > 0.0 && std.is_finite() {
        Normal::new(0.0, std).map(|n| n.sample(rng)).unwrap_or(0.0)
    } else {
        0.0
    }
}

/// The speeds actually achieved for commanded (linear m/s, angular rad/s).
pub fn actuate(noise: &ActuationNoise, cmd: (f64, f64), rng: &mut dyn Rng) -> (f64, f64) {
    let (v, w) = cmd;
    let v = v * (1.0 + gauss(rng, noise.linear_scale_std))
        + if v != 0.0 {
            gauss(rng, noise.linear_std_mps)
        } else {
            0.0
        };
    let w = w * (1.0 + gauss(rng, noise.angular_scale_std))
        + if w != 0.0 || v != 0.0 {
            gauss(rng, noise.angular_std_radps)
        } else {
            0.0
        };
    (v, w)
}

/// The body-frame increment (`old_from_new`) of a unicycle at (v, w) for `dt_s`.
pub fn unicycle_increment(v_mps: f64, w_radps: f64, dt_s: f64) -> Pose2 {
    exp(&Vector3::new(v_mps * dt_s, 0.0, w_radps * dt_s))
}

/// Diagonal process noise Q for an increment (added in the new body frame).
pub fn odometry_noise_cov(noise: &OdometryNoise, increment: &Pose2, dt_s: f64) -> Matrix3<f64> {
    let s = arclength(increment);
    let a = noise.along_track_noise_m_per_sqrt_m;
    let c = noise.cross_track_noise_m_per_sqrt_m;
    let h = noise.heading_noise_rad_per_sqrt_m;
    let hs = noise.heading_noise_rad_per_sqrt_s;
    let p = noise.position_noise_m_per_sqrt_s;
    let dt = dt_s.max(0.0);
    Matrix3::from_diagonal(&Vector3::new(
        a * a * s + p * p * dt,
        c * c * s + p * p * dt,
        h * h * s + hs * hs * dt,
    ))
}

/// Odometry integration: the pose in the `odom` frame and its body-frame covariance.
#[derive(Clone, Debug, PartialEq)]
pub struct OdometryIntegrator {
    /// `odom_from_robot`.
    pub odom_from_robot: Pose2,
    /// Body-frame covariance of `odom_from_robot`.
    pub covariance_body: Matrix3<f64>,
}

impl Default for OdometryIntegrator {
    fn default() -> Self {
        Self {
            odom_from_robot: Pose2::identity(),
            covariance_body: Matrix3::zeros(),
        }
    }
}

impl OdometryIntegrator {
    /// Adds a measured increment: the true increment perturbed on the right by noise drawn
    /// from [`odometry_noise_cov`], the covariance propagated with F = Adj(T^-1).
    pub fn step(
        &mut self,
        noise: &OdometryNoise,
        true_increment: &Pose2,
        dt_s: f64,
        rng: &mut dyn Rng,
    ) {
        let q = odometry_noise_cov(noise, true_increment, dt_s);
        let n = Vector3::new(
            gauss(rng, q[(0, 0)].sqrt()),
            gauss(rng, q[(1, 1)].sqrt()),
            gauss(rng, q[(2, 2)].sqrt()),
        );
        let measured = true_increment * exp(&n);
        let f = adjoint(&measured.inverse());
        self.covariance_body = f * self.covariance_body * f.transpose() + q;
        self.odom_from_robot *= measured;
    }
}

/// Log of the drift between two poses (for tests and summaries): `log(a^-1 b)`.
pub fn pose_error(a: &Pose2, b: &Pose2) -> Vector3<f64> {
    log(&(a.inverse() * b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn unicycle_increment_follows_the_arc() {
        // Quarter circle of radius 2: v = 1, w = 0.5, t = pi.
        let inc = unicycle_increment(1.0, 0.5, std::f64::consts::PI);
        assert!((inc.translation.vector.x - 2.0).abs() < 1e-9);
        assert!((inc.translation.vector.y - 2.0).abs() < 1e-9);
        assert!((inc.rotation.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    }

    #[test]
    fn actuation_noise_has_the_configured_spread_and_zero_stays_zero() {
        let noise = ActuationNoise::default();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert_eq!(actuate(&noise, (0.0, 0.0), &mut rng), (0.0, 0.0));
        let n = 20000;
        let vs: Vec<f64> = (0..n)
            .map(|_| actuate(&noise, (1.0, 0.0), &mut rng).0)
            .collect();
        let mean = vs.iter().sum::<f64>() / n as f64;
        let var = vs.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let expected = 0.05f64.powi(2) + 0.01f64.powi(2);
        assert!((mean - 1.0).abs() < 0.003, "mean {mean}");
        assert!(
            (var / expected - 1.0).abs() < 0.05,
            "var {var} vs {expected}"
        );
    }

    #[test]
    fn odometry_covariance_matches_monte_carlo_drift() {
        // Drive 10 m straight in 0.1 m steps, 400 times; compare the spread of the final
        // odometry pose error (body frame, first order) with the propagated covariance.
        let noise = OdometryNoise {
            along_track_noise_m_per_sqrt_m: 0.05,
            cross_track_noise_m_per_sqrt_m: 0.02,
            heading_noise_rad_per_sqrt_m: 0.01,
            heading_noise_rad_per_sqrt_s: 0.0,
            position_noise_m_per_sqrt_s: 0.0,
        };
        let inc = pose(0.1, 0.0, 0.0);
        let truth = pose(10.0, 0.0, 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let runs = 400;
        let mut sum = Matrix3::zeros();
        let mut cov = Matrix3::zeros();
        for _ in 0..runs {
            let mut o = OdometryIntegrator::default();
            for _ in 0..100 {
                o.step(&noise, &inc, 0.1, &mut rng);
            }
            let e = pose_error(&truth, &o.odom_from_robot);
            sum += e * e.transpose();
            cov = o.covariance_body;
        }
        let sample = sum / runs as f64;
        for i in 0..3 {
            let r = sample[(i, i)] / cov[(i, i)];
            assert!(
                (0.8..1.25).contains(&r),
                "axis {i}: sample {} vs model {}",
                sample[(i, i)],
                cov[(i, i)]
            );
        }
        // Heading noise turns into lateral drift: y variance is c^2 L + h^2 L^3 / 3 to first
        // order, far beyond c^2 L alone.
        let expected_y = 0.02f64.powi(2) * 10.0 + 0.01f64.powi(2) * 1000.0 / 3.0;
        assert!(
            (cov[(1, 1)] / expected_y - 1.0).abs() < 0.05,
            "{}",
            cov[(1, 1)]
        );
    }
}
