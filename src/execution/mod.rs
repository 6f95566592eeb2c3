//! Execution: from the estimate and the plan to motion commands, safely.
//!
//! In: the plan's nodes ([`FollowPath`], `map` frame), the estimate (`map_from_robot`), the
//! stamps of the latest odometry, camera frames and estimate ([`InputStamps`]) and a cancel
//! input, once per control period. Out: a [`VelocityCommand`](crate::sensors::VelocityCommand)
//! with its own expiry and the [`ExecEvent`]s to log (node reached, watchdog, goal, abort).
//!
//! Pieces, each a pure function or a small state machine with its own tests: two followers
//! ([`turn_then_drive`], the reference's; [`rpp`], Nav2's regulated pure pursuit), the goal
//! check with hysteresis and the progress check ([`checks`]), speed/acceleration limits
//! ([`limits`]) and the [`watchdog`]. [`Executor`] combines them.

pub mod checks;
pub mod executor;
pub mod limits;
pub mod path;
pub mod rpp;
pub mod turn_then_drive;
pub mod watchdog;

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::{
    ConfigError, DURATION_RANGE_S, RATE_RANGE_HZ, check_range_above, require_non_negative,
    require_positive,
};

pub use checks::{GoalCheck, GoalCheckParams, GoalStatus, ProgressCheck, ProgressCheckParams};
pub use executor::{AbortReason, ExecEvent, ExecState, Executor, Tick};
pub use limits::VelocityLimits;
pub use path::FollowPath;
pub use rpp::RppParams;
pub use turn_then_drive::TurnThenDriveParams;
pub use watchdog::{
    Fault, Input, InputStamps, Staleness, Watchdog, WatchdogEvent, WatchdogParams, WatchdogVerdict,
};

/// Errors of this module.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExecutionError {
    /// The plan cannot be followed.
    #[error("cannot follow the plan: {0}")]
    BadPath(String),
}

/// Which path follower drives the robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FollowerKind {
    /// The reference's: turn in place, then drive to each node.
    TurnThenDrive,
    /// Nav2-style regulated pure pursuit along the node polyline.
    RegulatedPurePursuit,
}

/// Everything the executor needs to know (the `execution:` section of a launch config).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExecutorParams {
    /// Which follower.
    pub follower: FollowerKind,
    /// Control rate, Hz (Nav2's controller: 20).
    pub control_rate_hz: f64,
    /// Each command expires this long after it is issued, s (Spot examples: 0.6).
    pub command_timeout_s: f64,
    /// An intermediate node counts as reached within this distance, m (reference: 0.3).
    pub node_tolerance_m: f64,
    /// Turn-then-drive parameters.
    pub turn_then_drive: TurnThenDriveParams,
    /// Regulated pure pursuit parameters.
    pub rpp: RppParams,
    /// Goal check.
    pub goal: GoalCheckParams,
    /// Progress check.
    pub progress: ProgressCheckParams,
    /// Speed and acceleration limits.
    pub limits: VelocityLimits,
    /// Watchdog ages.
    pub watchdog: WatchdogParams,
}

impl Default for ExecutorParams {
    fn default() -> Self {
        Self {
            follower: FollowerKind::TurnThenDrive,
            control_rate_hz: 20.0,
            command_timeout_s: 0.6,
            node_tolerance_m: 0.3,
            turn_then_drive: TurnThenDriveParams::default(),
            rpp: RppParams::default(),
            goal: GoalCheckParams::default(),
            progress: ProgressCheckParams::default(),
            limits: VelocityLimits::default(),
            watchdog: WatchdogParams::default(),
        }
    }
}

impl ExecutorParams {
    /// Checks every number; errors name `file` and the key under `prefix` (e.g.
    /// `execution.limits.max_linear_mps`).
    pub fn validate(&self, file: &Path, prefix: &str) -> Result<(), ConfigError> {
        let k = |name: &str| format!("{prefix}.{name}");
        check_range_above(
            file,
            &k("control_rate_hz"),
            self.control_rate_hz,
            RATE_RANGE_HZ,
        )?;
        check_range_above(
            file,
            &k("command_timeout_s"),
            self.command_timeout_s,
            DURATION_RANGE_S,
        )?;
        require_positive(file, &k("node_tolerance_m"), self.node_tolerance_m)?;
        let l = &self.limits;
        require_non_negative(file, &k("limits.max_linear_mps"), l.max_linear_mps)?;
        require_non_negative(file, &k("limits.max_reverse_mps"), l.max_reverse_mps)?;
        require_non_negative(file, &k("limits.max_angular_radps"), l.max_angular_radps)?;
        require_positive(
            file,
            &k("limits.max_linear_accel_mps2"),
            l.max_linear_accel_mps2,
        )?;
        require_positive(
            file,
            &k("limits.max_angular_accel_radps2"),
            l.max_angular_accel_radps2,
        )?;
        let t = &self.turn_then_drive;
        require_positive(
            file,
            &k("turn_then_drive.turn_tolerance_rad"),
            t.turn_tolerance_rad,
        )?;
        require_positive(
            file,
            &k("turn_then_drive.re_turn_angle_rad"),
            t.re_turn_angle_rad,
        )?;
        if t.re_turn_angle_rad < t.turn_tolerance_rad {
            return Err(ConfigError::invalid(
                file,
                k("turn_then_drive.re_turn_angle_rad"),
                "must be at least turn_tolerance_rad",
            ));
        }
        require_positive(
            file,
            &k("turn_then_drive.drive_speed_mps"),
            t.drive_speed_mps,
        )?;
        require_positive(file, &k("turn_then_drive.target_clip_m"), t.target_clip_m)?;
        require_positive(
            file,
            &k("turn_then_drive.turn_gain_per_s"),
            t.turn_gain_per_s,
        )?;
        require_positive(file, &k("turn_then_drive.max_turn_radps"), t.max_turn_radps)?;
        require_non_negative(
            file,
            &k("turn_then_drive.steer_gain_per_s"),
            t.steer_gain_per_s,
        )?;
        require_non_negative(
            file,
            &k("turn_then_drive.approach_distance_m"),
            t.approach_distance_m,
        )?;
        let r = &self.rpp;
        require_positive(file, &k("rpp.desired_linear_mps"), r.desired_linear_mps)?;
        require_positive(file, &k("rpp.lookahead_m"), r.lookahead_m)?;
        require_positive(file, &k("rpp.lookahead_time_s"), r.lookahead_time_s)?;
        require_positive(file, &k("rpp.min_lookahead_m"), r.min_lookahead_m)?;
        require_positive(file, &k("rpp.max_lookahead_m"), r.max_lookahead_m)?;
        if r.max_lookahead_m < r.min_lookahead_m {
            return Err(ConfigError::invalid(
                file,
                k("rpp.max_lookahead_m"),
                "must be at least min_lookahead_m",
            ));
        }
        require_non_negative(file, &k("rpp.min_turning_radius_m"), r.min_turning_radius_m)?;
        require_non_negative(
            file,
            &k("rpp.regulated_min_speed_mps"),
            r.regulated_min_speed_mps,
        )?;
        require_non_negative(file, &k("rpp.approach_distance_m"), r.approach_distance_m)?;
        require_non_negative(
            file,
            &k("rpp.min_approach_speed_mps"),
            r.min_approach_speed_mps,
        )?;
        require_positive(
            file,
            &k("rpp.rotate_to_heading_min_angle_rad"),
            r.rotate_to_heading_min_angle_rad,
        )?;
        require_non_negative(
            file,
            &k("rpp.rotate_to_heading_exit_angle_rad"),
            r.rotate_to_heading_exit_angle_rad,
        )?;
        if r.rotate_to_heading_exit_angle_rad > r.rotate_to_heading_min_angle_rad {
            return Err(ConfigError::invalid(
                file,
                k("rpp.rotate_to_heading_exit_angle_rad"),
                "must not exceed rotate_to_heading_min_angle_rad",
            ));
        }
        require_positive(
            file,
            &k("rpp.rotate_to_heading_angular_radps"),
            r.rotate_to_heading_angular_radps,
        )?;
        require_positive(file, &k("rpp.rotate_gain_per_s"), r.rotate_gain_per_s)?;
        let g = &self.goal;
        require_positive(file, &k("goal.goal_tolerance_m"), g.goal_tolerance_m)?;
        require_positive(
            file,
            &k("goal.goal_exit_tolerance_m"),
            g.goal_exit_tolerance_m,
        )?;
        if g.goal_exit_tolerance_m < g.goal_tolerance_m {
            return Err(ConfigError::invalid(
                file,
                k("goal.goal_exit_tolerance_m"),
                "must be at least goal_tolerance_m",
            ));
        }
        require_non_negative(file, &k("goal.settle_time_s"), g.settle_time_s)?;
        let p = &self.progress;
        require_positive(
            file,
            &k("progress.required_movement_radius_m"),
            p.required_movement_radius_m,
        )?;
        require_positive(
            file,
            &k("progress.required_rotation_rad"),
            p.required_rotation_rad,
        )?;
        require_positive(
            file,
            &k("progress.movement_time_allowance_s"),
            p.movement_time_allowance_s,
        )?;
        let w = &self.watchdog;
        require_positive(
            file,
            &k("watchdog.max_odometry_age_s"),
            w.max_odometry_age_s,
        )?;
        if let Some(c) = w.max_camera_age_s {
            require_positive(file, &k("watchdog.max_camera_age_s"), c)?;
        }
        require_positive(
            file,
            &k("watchdog.max_estimate_age_s"),
            w.max_estimate_age_s,
        )?;
        require_non_negative(file, &k("watchdog.max_future_s"), w.max_future_s)?;
        if let Some(a) = w.abort_after_s {
            require_non_negative(file, &k("watchdog.abort_after_s"), a)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_a_negative_speed_limit_is_named() {
        let f = Path::new("x.yaml");
        assert!(ExecutorParams::default().validate(f, "execution").is_ok());
        let mut p = ExecutorParams::default();
        p.limits.max_linear_mps = -0.1;
        let e = p.validate(f, "execution").unwrap_err().to_string();
        assert!(
            e.contains("x.yaml") && e.contains("execution.limits.max_linear_mps"),
            "{e}"
        );
        let p = ExecutorParams {
            control_rate_hz: f64::NAN,
            ..Default::default()
        };
        assert!(p.validate(f, "execution").is_err());
    }
}
