//! Regulated pure pursuit, after Nav2's `nav2_regulated_pure_pursuit_controller`: a carrot at a
//! lookahead distance along the path, curvature = 2 y / d^2 towards it, the forward speed
//! regulated down on tight curvature and on approach to the goal, and a rotate-in-place mode
//! when the carrot is far off the heading. Each rule is a pure function, tested on its own.
//! Costmap-based regulation is left out (this stack has no costmap).

use nalgebra::Point2;
use serde::{Deserialize, Serialize};

use crate::geometry::{Pose2, wrap_angle};

/// Parameters (names and defaults after Nav2's RPP where they exist there).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RppParams {
    /// Cruise speed, m/s (Nav2 `desired_linear_vel`, 0.5).
    pub desired_linear_mps: f64,
    /// Fixed lookahead distance, m (Nav2 `lookahead_dist`, 0.6).
    pub lookahead_m: f64,
    /// Scale the lookahead with speed: `speed * lookahead_time_s`, clamped (Nav2
    /// `use_velocity_scaled_lookahead_dist`, false).
    pub velocity_scaled_lookahead: bool,
    /// Lookahead time when scaling, s (Nav2 `lookahead_time`, 1.5).
    pub lookahead_time_s: f64,
    /// Smallest lookahead, m (Nav2 `min_lookahead_dist`, 0.3).
    pub min_lookahead_m: f64,
    /// Largest lookahead, m (Nav2 `max_lookahead_dist`, 0.9).
    pub max_lookahead_m: f64,
    /// Slow down on curves tighter than this radius, m (Nav2
    /// `regulated_linear_scaling_min_radius`, 0.9; 0 disables).
    pub min_turning_radius_m: f64,
    /// Curvature regulation never slows below this, m/s (Nav2
    /// `regulated_linear_scaling_min_speed`, 0.25).
    pub regulated_min_speed_mps: f64,
    /// Start slowing this far (arc length) before the goal, m (Nav2
    /// `approach_velocity_scaling_dist`, 0.6).
    pub approach_distance_m: f64,
    /// Slowest approach speed, m/s (Nav2 `min_approach_linear_velocity`, 0.05).
    pub min_approach_speed_mps: f64,
    /// Rotate in place when the carrot is more than this off the heading, rad (Nav2
    /// `rotate_to_heading_min_angle`, 0.785).
    pub rotate_to_heading_min_angle_rad: f64,
    /// ... and keep rotating until it is within this, rad (hysteresis; not in Nav2, whose
    /// single threshold is the cause of its rotate/drive loops, navigation2#4937).
    pub rotate_to_heading_exit_angle_rad: f64,
    /// Yaw rate when rotating in place, rad/s (Nav2 `rotate_to_heading_angular_vel`, 1.8).
    pub rotate_to_heading_angular_radps: f64,
    /// Proportional gain of the in-place rotation near alignment, 1/s (the yaw rate is
    /// `min(rotate_to_heading_angular_radps, gain * |angle|)` so it does not overshoot).
    pub rotate_gain_per_s: f64,
}

impl Default for RppParams {
    fn default() -> Self {
        Self {
            desired_linear_mps: 0.5,
            lookahead_m: 0.6,
            velocity_scaled_lookahead: false,
            lookahead_time_s: 1.5,
            min_lookahead_m: 0.3,
            max_lookahead_m: 0.9,
            min_turning_radius_m: 0.9,
            regulated_min_speed_mps: 0.25,
            approach_distance_m: 0.6,
            min_approach_speed_mps: 0.05,
            rotate_to_heading_min_angle_rad: 0.785,
            rotate_to_heading_exit_angle_rad: 0.2,
            rotate_to_heading_angular_radps: 1.8,
            rotate_gain_per_s: 2.0,
        }
    }
}

/// Lookahead distance for the current forward speed, m.
pub fn lookahead_distance(p: &RppParams, speed_mps: f64) -> f64 {
    if p.velocity_scaled_lookahead {
        (speed_mps.abs() * p.lookahead_time_s).clamp(p.min_lookahead_m, p.max_lookahead_m)
    } else {
        p.lookahead_m
    }
}

/// Curvature (1/m, positive = turn left) of the circular arc through the robot, tangent to its
/// heading, that passes through `carrot_in_robot` (the carrot in the body frame): 2 y / d^2.
/// Zero for a carrot at the robot.
pub fn curvature_to(carrot_in_robot: &Point2<f64>) -> f64 {
    let d2 = carrot_in_robot.coords.norm_squared();
    if d2 < 1e-12 {
        0.0
    } else {
        2.0 * carrot_in_robot.y / d2
    }
}

/// Forward speed after curvature regulation: on arcs of radius below `min_turning_radius_m`
/// the speed scales with radius / min radius, never below `regulated_min_speed_mps` (nor above
/// the input speed).
pub fn curvature_regulated_speed(p: &RppParams, speed_mps: f64, curvature: f64) -> f64 {
    if p.min_turning_radius_m <= 0.0 || curvature.abs() < 1e-9 {
        return speed_mps;
    }
    let radius = 1.0 / curvature.abs();
    if radius >= p.min_turning_radius_m {
        return speed_mps;
    }
    let scaled = speed_mps * radius / p.min_turning_radius_m;
    scaled.max(p.regulated_min_speed_mps.min(speed_mps))
}

/// Forward speed after approach regulation: within `approach_distance_m` of the goal (arc
/// length remaining), proportional to the remaining distance, never below
/// `min_approach_speed_mps` (nor above the input speed).
pub fn approach_regulated_speed(p: &RppParams, speed_mps: f64, remaining_m: f64) -> f64 {
    if p.approach_distance_m <= 0.0 || remaining_m >= p.approach_distance_m {
        return speed_mps;
    }
    let scaled = speed_mps * remaining_m.max(0.0) / p.approach_distance_m;
    scaled.max(p.min_approach_speed_mps).min(speed_mps)
}

/// Whether to rotate in place towards the carrot (angle = bearing of the carrot in the body
/// frame), with hysteresis: start above `rotate_to_heading_min_angle_rad`, stop below
/// `rotate_to_heading_exit_angle_rad`.
pub fn should_rotate_to_heading(p: &RppParams, angle_rad: f64, rotating_now: bool) -> bool {
    let a = angle_rad.abs();
    if rotating_now {
        a > p.rotate_to_heading_exit_angle_rad
    } else {
        a > p.rotate_to_heading_min_angle_rad
    }
}

/// Yaw rate when rotating in place towards `angle_rad`: signed, at most
/// `rotate_to_heading_angular_radps`, proportional near alignment.
pub fn rotate_to_heading_rate(p: &RppParams, angle_rad: f64) -> f64 {
    let mag = (p.rotate_gain_per_s * angle_rad.abs()).min(p.rotate_to_heading_angular_radps);
    mag * angle_rad.signum()
}

/// One RPP decision: given the robot pose, the carrot (map frame) and the arc length left to
/// the goal, the (linear m/s, angular rad/s) command and whether it is rotating in place.
pub fn rpp_command(
    p: &RppParams,
    map_from_robot: &Pose2,
    carrot_in_map: &Point2<f64>,
    remaining_m: f64,
    rotating_now: bool,
) -> ((f64, f64), bool) {
    let carrot = map_from_robot.inverse_transform_point(carrot_in_map);
    let angle = wrap_angle(carrot.y.atan2(carrot.x));
    if carrot.coords.norm() > 1e-6 && should_rotate_to_heading(p, angle, rotating_now) {
        return ((0.0, rotate_to_heading_rate(p, angle)), true);
    }
    let k = curvature_to(&carrot);
    let v = curvature_regulated_speed(p, p.desired_linear_mps, k);
    let v = approach_regulated_speed(p, v, remaining_m);
    ((v, v * k), false)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose;

    #[test]
    fn curvature_is_that_of_the_circle_through_the_carrot() {
        // A circle of radius r tangent to the x axis at the origin, centred (0, r): the point
        // at angle phi on it is (r sin phi, r (1 - cos phi)).
        for r in [0.5, 1.0, 3.0] {
            for phi in [0.3_f64, 1.0, 2.0] {
                let c = Point2::new(r * phi.sin(), r * (1.0 - phi.cos()));
                assert!((curvature_to(&c) - 1.0 / r).abs() < 1e-12);
                let mirrored = Point2::new(c.x, -c.y);
                assert!((curvature_to(&mirrored) + 1.0 / r).abs() < 1e-12);
            }
        }
        assert_eq!(curvature_to(&Point2::new(2.0, 0.0)), 0.0);
        assert_eq!(curvature_to(&Point2::origin()), 0.0);
    }

    #[test]
    fn curvature_regulation_scales_with_radius_and_floors() {
        let p = RppParams::default();
        assert_eq!(curvature_regulated_speed(&p, 0.5, 1.0 / 2.0), 0.5);
        // Radius 0.6 < 0.9: 0.5 * 0.6 / 0.9 = 0.333.
        assert!((curvature_regulated_speed(&p, 0.5, 1.0 / 0.6) - 0.5 * 0.6 / 0.9).abs() < 1e-12);
        // Radius 0.1: would be 0.055, floored at 0.25.
        assert_eq!(curvature_regulated_speed(&p, 0.5, 10.0), 0.25);
        // The floor never raises a slow input.
        assert_eq!(curvature_regulated_speed(&p, 0.1, 10.0), 0.1);
    }

    #[test]
    fn approach_regulation_slows_linearly_then_floors() {
        let p = RppParams::default();
        assert_eq!(approach_regulated_speed(&p, 0.5, 2.0), 0.5);
        assert!((approach_regulated_speed(&p, 0.5, 0.3) - 0.25).abs() < 1e-12);
        assert_eq!(approach_regulated_speed(&p, 0.5, 0.01), 0.05);
        assert_eq!(approach_regulated_speed(&p, 0.5, -1.0), 0.05);
    }

    #[test]
    fn rotate_to_heading_has_hysteresis() {
        let p = RppParams::default();
        assert!(!should_rotate_to_heading(&p, 0.5, false));
        assert!(should_rotate_to_heading(&p, 0.9, false));
        assert!(should_rotate_to_heading(&p, -0.5, true));
        assert!(!should_rotate_to_heading(&p, 0.1, true));
        assert_eq!(rotate_to_heading_rate(&p, 3.0), 1.8);
        assert!((rotate_to_heading_rate(&p, -0.1) + 0.2).abs() < 1e-12);
    }

    #[test]
    fn lookahead_scales_with_speed_when_asked() {
        let mut p = RppParams::default();
        assert_eq!(lookahead_distance(&p, 0.5), 0.6);
        p.velocity_scaled_lookahead = true;
        assert!((lookahead_distance(&p, 0.5) - 0.75).abs() < 1e-12);
        assert_eq!(lookahead_distance(&p, 0.0), 0.3);
        assert_eq!(lookahead_distance(&p, 5.0), 0.9);
    }

    #[test]
    fn command_turns_towards_a_carrot_behind_and_arcs_towards_one_ahead() {
        let p = RppParams::default();
        let robot = pose(1.0, 1.0, 0.0);
        let ((v, w), rot) = rpp_command(&p, &robot, &Point2::new(0.0, 1.2), 5.0, false);
        assert!(rot && v == 0.0 && w > 0.0);
        let ((v, w), rot) = rpp_command(&p, &robot, &Point2::new(1.6, 0.9), 5.0, false);
        assert!(!rot && v == 0.5 && w < 0.0);
        // Following the commanded arc for a short time moves the robot towards the carrot.
        let carrot = Point2::new(1.6, 0.9);
        let d0 = (carrot - Point2::new(1.0, 1.0)).norm();
        let dt = 0.1;
        let after = robot * crate::geometry::exp(&nalgebra::Vector3::new(v * dt, 0.0, w * dt));
        let d1 = (carrot - crate::geometry::position(&after)).norm();
        assert!(d1 < d0);
    }
}
