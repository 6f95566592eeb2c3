//! The reference executor's follower (brule-reference.md section 10), as velocity commands:
//! turn in place towards the next node until the heading error is within a tolerance, then
//! drive towards it with the target clipped a fixed distance ahead, steering gently; the node
//! is reached within a radius. Spot got body-relative pose goals; a velocity base gets the
//! equivalent proportional commands.

use nalgebra::Point2;
use serde::{Deserialize, Serialize};

use crate::geometry::{Pose2, wrap_angle};

/// Parameters; defaults are the reference's Spot values where it has them.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TurnThenDriveParams {
    /// Stop turning in place when the heading error to the node is within this, rad
    /// (reference: 0.15).
    pub turn_tolerance_rad: f64,
    /// While driving, go back to turning in place if the heading error exceeds this, rad.
    pub re_turn_angle_rad: f64,
    /// Driving speed, m/s (reference: duration = distance / 0.25 m/s).
    pub drive_speed_mps: f64,
    /// The drive target is clipped this far ahead of the robot, m (reference: 1 m).
    pub target_clip_m: f64,
    /// Yaw rate per radian of heading error when turning in place, 1/s.
    pub turn_gain_per_s: f64,
    /// Fastest in-place turn, rad/s.
    pub max_turn_radps: f64,
    /// Yaw rate per radian of heading error while driving, 1/s.
    pub steer_gain_per_s: f64,
    /// Slow down linearly within this distance of the final node, m (0: no slow-down, as the
    /// reference).
    pub approach_distance_m: f64,
}

impl Default for TurnThenDriveParams {
    fn default() -> Self {
        Self {
            turn_tolerance_rad: 0.15,
            re_turn_angle_rad: 0.6,
            drive_speed_mps: 0.25,
            target_clip_m: 1.0,
            turn_gain_per_s: 1.5,
            max_turn_radps: 0.8,
            steer_gain_per_s: 1.0,
            approach_distance_m: 0.0,
        }
    }
}

/// Which phase the follower is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Turning in place towards the node.
    Turning,
    /// Driving towards the node.
    Driving,
}

/// The phase after seeing heading error `err_rad` in phase `phase` (the hysteresis between
/// `turn_tolerance_rad` and `re_turn_angle_rad`).
pub fn next_phase(p: &TurnThenDriveParams, phase: Phase, err_rad: f64) -> Phase {
    match phase {
        Phase::Turning if err_rad.abs() <= p.turn_tolerance_rad => Phase::Driving,
        Phase::Driving if err_rad.abs() > p.re_turn_angle_rad => Phase::Turning,
        other => other,
    }
}

/// The drive target: the node, or the point `target_clip_m` towards it if it is farther.
pub fn clipped_target(
    p: &TurnThenDriveParams,
    robot: &Point2<f64>,
    node: &Point2<f64>,
) -> Point2<f64> {
    let d = node - robot;
    let n = d.norm();
    if n <= p.target_clip_m || n == 0.0 {
        *node
    } else {
        robot + d * (p.target_clip_m / n)
    }
}

/// One decision: (linear m/s, angular rad/s) and the new phase. `remaining_m` is the
/// distance left to the final node (for the optional approach slow-down).
pub fn turn_then_drive_command(
    p: &TurnThenDriveParams,
    phase: Phase,
    map_from_robot: &Pose2,
    node: &Point2<f64>,
    remaining_m: f64,
) -> ((f64, f64), Phase) {
    let robot = Point2::from(map_from_robot.translation.vector);
    let target = clipped_target(p, &robot, node);
    let local = map_from_robot.inverse_transform_point(&target);
    let err = if local.coords.norm() > 1e-9 {
        wrap_angle(local.y.atan2(local.x))
    } else {
        0.0
    };
    let phase = next_phase(p, phase, err);
    match phase {
        Phase::Turning => {
            let w = (p.turn_gain_per_s * err).clamp(-p.max_turn_radps, p.max_turn_radps);
            ((0.0, w), phase)
        }
        Phase::Driving => {
            let mut v = p.drive_speed_mps;
            if p.approach_distance_m > 0.0 && remaining_m < p.approach_distance_m {
                v *= (remaining_m / p.approach_distance_m).clamp(0.2, 1.0);
            }
            // Slow down when the target is off the heading, to full stop at re_turn_angle.
            v *= err.cos().max(0.0);
            ((v, p.steer_gain_per_s * err), phase)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{exp, pose, position};
    use nalgebra::Vector3;

    #[test]
    fn target_is_clipped_one_metre_ahead() {
        let p = TurnThenDriveParams::default();
        let t = clipped_target(&p, &Point2::new(0.0, 0.0), &Point2::new(3.0, 4.0));
        assert!((t - Point2::new(0.6, 0.8)).norm() < 1e-12);
        let near = Point2::new(0.3, 0.4);
        assert_eq!(clipped_target(&p, &Point2::origin(), &near), near);
    }

    #[test]
    fn turns_in_place_first_then_drives() {
        let p = TurnThenDriveParams::default();
        // The node is straight left: turn in place, positive yaw.
        let ((v, w), ph) = turn_then_drive_command(
            &p,
            Phase::Turning,
            &pose(0.0, 0.0, 0.0),
            &Point2::new(0.0, 5.0),
            5.0,
        );
        assert_eq!(ph, Phase::Turning);
        assert_eq!(v, 0.0);
        assert!(w > 0.0);
        // Within 0.15 rad: drive at 0.25 m/s.
        let ((v, _), ph) = turn_then_drive_command(
            &p,
            Phase::Turning,
            &pose(0.0, 0.0, std::f64::consts::FRAC_PI_2 - 0.1),
            &Point2::new(0.0, 5.0),
            5.0,
        );
        assert_eq!(ph, Phase::Driving);
        assert!((v - 0.25 * 0.1_f64.cos()).abs() < 1e-12);
        // Driving with 0.3 rad error keeps driving (hysteresis); 0.7 rad goes back to turning.
        assert_eq!(next_phase(&p, Phase::Driving, 0.3), Phase::Driving);
        assert_eq!(next_phase(&p, Phase::Driving, 0.7), Phase::Turning);
        assert_eq!(next_phase(&p, Phase::Turning, 0.3), Phase::Turning);
    }

    #[test]
    fn closed_loop_reaches_the_node() {
        let p = TurnThenDriveParams::default();
        let node = Point2::new(-2.0, 3.0);
        let mut x = pose(0.0, 0.0, 0.0);
        let mut phase = Phase::Turning;
        let dt = 0.05;
        let mut reached = false;
        for _ in 0..2000 {
            let d = (node - position(&x)).norm();
            if d < 0.3 {
                reached = true;
                break;
            }
            let ((v, w), ph) = turn_then_drive_command(&p, phase, &x, &node, d);
            phase = ph;
            x *= exp(&Vector3::new(v * dt, 0.0, w * dt));
        }
        assert!(reached, "ended at {:?}", position(&x));
    }
}
