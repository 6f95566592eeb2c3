//! SE(2) helpers over nalgebra: the pose type every module shares, angle wrapping, and the
//! adjoint used to move a body-frame covariance through a motion.
//!
//! Conventions (REP-103): x forward, y left, angles in radians, counter-clockwise positive.
//! A pose named `a_from_b` maps points expressed in frame `b` into frame `a`
//! (`world_from_robot * p_robot = p_world`). Covariances of a pose are in the **robot body
//! frame** as a right perturbation: `X_true = X_mean * exp(delta)`, with the tangent ordered
//! `(x_m, y_m, theta_rad)` (translation first, then heading).

use nalgebra::{Isometry2, Matrix3, Point2, Vector2, Vector3};

/// A planar rigid transform (rotation + translation), metres and radians.
pub type Pose2 = Isometry2<f64>;

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(angle_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = angle_rad % two_pi;
    if a <= -std::f64::consts::PI {
        a += two_pi;
    } else if a > std::f64::consts::PI {
        a -= two_pi;
    }
    a
}

/// Builds a pose from x (m), y (m) and heading (rad).
pub fn pose(x_m: f64, y_m: f64, heading_rad: f64) -> Pose2 {
    Isometry2::new(Vector2::new(x_m, y_m), heading_rad)
}

/// Heading of a pose in radians, in (-pi, pi].
pub fn heading(p: &Pose2) -> f64 {
    p.rotation.angle()
}

/// Translation of a pose as a point.
pub fn position(p: &Pose2) -> Point2<f64> {
    Point2::from(p.translation.vector)
}

/// The SE(2) adjoint of `X = (R, t)` in the (x, y, theta) tangent ordering:
/// `[[R, (t_y, -t_x)^T], [0, 0, 1]]`. With a right perturbation, a body-frame covariance at the
/// start of an increment `T` becomes `Adj(T^-1) Sigma Adj(T^-1)^T` in the frame at its end.
pub fn adjoint(x: &Pose2) -> Matrix3<f64> {
    let r = x.rotation.to_rotation_matrix();
    let t = x.translation.vector;
    let m = r.matrix();
    Matrix3::new(
        m[(0, 0)],
        m[(0, 1)],
        t.y,
        m[(1, 0)],
        m[(1, 1)],
        -t.x,
        0.0,
        0.0,
        1.0,
    )
}

/// The SE(2) exponential map of a tangent vector (x, y, theta).
pub fn exp(tangent: &Vector3<f64>) -> Pose2 {
    let theta = tangent.z;
    let (s, c) = theta.sin_cos();
    let (a, b) = if theta.abs() < 1e-9 {
        (1.0 - theta * theta / 6.0, theta / 2.0)
    } else {
        (s / theta, (1.0 - c) / theta)
    };
    let v = Vector2::new(a * tangent.x - b * tangent.y, b * tangent.x + a * tangent.y);
    Isometry2::new(v, theta)
}

/// The SE(2) logarithm, inverse of [`exp`].
pub fn log(x: &Pose2) -> Vector3<f64> {
    let theta = x.rotation.angle();
    let t = x.translation.vector;
    let (s, c) = theta.sin_cos();
    let (a, b) = if theta.abs() < 1e-9 {
        (1.0 - theta * theta / 6.0, theta / 2.0)
    } else {
        (s / theta, (1.0 - c) / theta)
    };
    // V = [[a, -b], [b, a]]; V^-1 = 1/(a^2+b^2) [[a, b], [-b, a]]
    let det = a * a + b * b;
    Vector3::new((a * t.x + b * t.y) / det, (-b * t.x + a * t.y) / det, theta)
}

/// Arc length of an increment: the norm of the translational part of its logarithm
/// (0 for a pure rotation), as the process-noise model expects.
pub fn arclength(increment: &Pose2) -> f64 {
    let l = log(increment);
    (l.x * l.x + l.y * l.y).sqrt()
}

/// Distance from point `p` to the segment `a`-`b` (metres).
pub fn point_segment_distance(p: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    if len2 <= f64::EPSILON {
        return (p - a).norm();
    }
    let t = ((p - a).dot(&ab) / len2).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn wrap_angle_maps_into_half_open_interval() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-15);
        assert!((wrap_angle(-6.0) - (-6.0 + std::f64::consts::TAU)).abs() < 1e-12);
    }

    #[test]
    fn adjoint_matches_finite_difference_of_conjugation() {
        // Adj(X) v = log(X exp(v) X^-1) for small v.
        let x = pose(1.3, -0.7, 0.9);
        let adj = adjoint(&x);
        let eps = 1e-6;
        for i in 0..3 {
            let mut v = Vector3::zeros();
            v[i] = eps;
            let conj = log(&(x * exp(&v) * x.inverse())) / eps;
            let col = adj.column(i);
            assert!((conj - col).norm() < 1e-5, "column {i}: {conj} vs {col}");
        }
    }

    proptest! {
        #[test]
        fn exp_log_round_trip(x in -5.0..5.0f64, y in -5.0..5.0f64, th in -3.0..3.0f64) {
            let t = Vector3::new(x, y, th);
            let back = log(&exp(&t));
            prop_assert!((back - t).norm() < 1e-9);
        }
    }
}
