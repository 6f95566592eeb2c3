//! Goal check with hysteresis and progress check: pure state machines fed with poses and times.

use nalgebra::Point2;
use serde::{Deserialize, Serialize};

use crate::geometry::{Pose2, heading, wrap_angle};
use crate::types::Stamp;

/// Goal tolerance with hysteresis (a robot near the edge of the tolerance does not flip
/// between "arrived" and "not arrived": navigation2#3081).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GoalCheckParams {
    /// Arrived when closer than this to the goal, m (reference: 0.3).
    pub goal_tolerance_m: f64,
    /// Once arrived, not arrived again until farther than this, m (>= goal_tolerance_m).
    pub goal_exit_tolerance_m: f64,
    /// Arrived must hold this long (robot stopped) before the goal counts as reached, s.
    pub settle_time_s: f64,
}

impl Default for GoalCheckParams {
    fn default() -> Self {
        Self {
            goal_tolerance_m: 0.3,
            goal_exit_tolerance_m: 0.45,
            settle_time_s: 0.5,
        }
    }
}

/// The goal check's state.
#[derive(Clone, Debug, PartialEq)]
pub struct GoalCheck {
    params: GoalCheckParams,
    arrived_since: Option<Stamp>,
}

/// What the goal check says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GoalStatus {
    /// Not within tolerance: keep driving.
    Approaching,
    /// Within tolerance, settling (hold still).
    Arrived,
    /// Within tolerance for the settle time: done.
    Reached,
}

impl GoalCheck {
    /// A goal check not yet arrived.
    pub fn new(params: GoalCheckParams) -> Self {
        Self {
            params,
            arrived_since: None,
        }
    }
    /// Updates with the distance to the goal at `now`.
    pub fn update(&mut self, distance_m: f64, now: Stamp) -> GoalStatus {
        match self.arrived_since {
            None if distance_m < self.params.goal_tolerance_m => {
                self.arrived_since = Some(now);
            }
            Some(_) if distance_m.is_nan() || distance_m > self.params.goal_exit_tolerance_m => {
                self.arrived_since = None;
            }
            _ => {}
        }
        match self.arrived_since {
            None => GoalStatus::Approaching,
            Some(t) if now.seconds_since(t) >= self.params.settle_time_s => GoalStatus::Reached,
            Some(_) => GoalStatus::Arrived,
        }
    }
}

/// "No progress" detection after Nav2's simple progress checker: the robot must move
/// `required_movement_radius_m` (or turn `required_rotation_rad`) within
/// `movement_time_allowance_s`, else the run aborts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProgressCheckParams {
    /// Movement that counts as progress, m (Nav2: 0.5).
    pub required_movement_radius_m: f64,
    /// Rotation in place that counts as progress, rad.
    pub required_rotation_rad: f64,
    /// Time allowed to make progress, s (Nav2: 10).
    pub movement_time_allowance_s: f64,
}

impl Default for ProgressCheckParams {
    fn default() -> Self {
        Self {
            required_movement_radius_m: 0.5,
            required_rotation_rad: 0.5,
            movement_time_allowance_s: 10.0,
        }
    }
}

/// The progress check's state: the pose and time it last saw progress.
#[derive(Clone, Debug, PartialEq)]
pub struct ProgressCheck {
    params: ProgressCheckParams,
    anchor: Option<(Point2<f64>, f64, Stamp)>,
    /// Since when the robot is held still by the watchdog (not its own choice): that time
    /// does not count against the allowance, but neither does it forgive the time before.
    held_since: Option<Stamp>,
}

impl ProgressCheck {
    /// A progress check with no anchor (the first update sets it).
    pub fn new(params: ProgressCheckParams) -> Self {
        Self {
            params,
            anchor: None,
            held_since: None,
        }
    }
    /// Forgets the anchor (call while the robot is held still on purpose: settling).
    pub fn reset(&mut self) {
        self.anchor = None;
        self.held_since = None;
    }
    /// The robot is held still by the watchdog at `now`: the held time is left out of the
    /// allowance when it resumes. A watchdog that holds for 50 ms every second must not keep
    /// a robot that makes no progress alive for ever (it did, when a hold reset the check).
    pub fn hold(&mut self, now: Stamp) {
        self.held_since.get_or_insert(now);
    }
    /// Updates with the pose at `now`; `Err(seconds without progress)` when the allowance has
    /// run out.
    pub fn update(&mut self, map_from_robot: &Pose2, now: Stamp) -> Result<(), f64> {
        let p = Point2::from(map_from_robot.translation.vector);
        let th = heading(map_from_robot);
        if let (Some(h), Some((_, _, t0))) = (self.held_since.take(), self.anchor.as_mut()) {
            *t0 = t0.plus_secs(now.seconds_since(h).max(0.0));
        }
        match self.anchor {
            None => {
                self.anchor = Some((p, th, now));
                Ok(())
            }
            Some((p0, th0, t0)) => {
                let moved = (p - p0).norm() >= self.params.required_movement_radius_m;
                let turned = wrap_angle(th - th0).abs() >= self.params.required_rotation_rad;
                if moved || turned {
                    self.anchor = Some((p, th, now));
                    Ok(())
                } else {
                    let idle = now.seconds_since(t0);
                    if idle > self.params.movement_time_allowance_s {
                        Err(idle)
                    } else {
                        Ok(())
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::pose;

    fn t(s: f64) -> Stamp {
        Stamp::from_secs_f64(s)
    }

    #[test]
    fn goal_check_has_hysteresis_and_settles() {
        let mut g = GoalCheck::new(GoalCheckParams::default());
        assert_eq!(g.update(0.5, t(0.0)), GoalStatus::Approaching);
        assert_eq!(g.update(0.29, t(1.0)), GoalStatus::Arrived);
        // Drifting to 0.4 m (between the tolerances) stays arrived.
        assert_eq!(g.update(0.4, t(1.2)), GoalStatus::Arrived);
        assert_eq!(g.update(0.4, t(1.6)), GoalStatus::Reached);
        // Past the exit tolerance: approaching again, and the settle timer restarts.
        assert_eq!(g.update(0.5, t(1.7)), GoalStatus::Approaching);
        assert_eq!(g.update(0.35, t(1.8)), GoalStatus::Approaching);
        assert_eq!(g.update(0.2, t(1.9)), GoalStatus::Arrived);
        assert_eq!(g.update(0.2, t(2.3)), GoalStatus::Arrived);
        // NaN distance never counts as arrived.
        assert_eq!(g.update(f64::NAN, t(2.5)), GoalStatus::Approaching);
    }

    #[test]
    fn progress_check_fires_only_after_the_allowance_without_movement() {
        let mut c = ProgressCheck::new(ProgressCheckParams::default());
        assert!(c.update(&pose(0.0, 0.0, 0.0), t(0.0)).is_ok());
        assert!(c.update(&pose(0.3, 0.0, 0.0), t(9.0)).is_ok());
        let err = c.update(&pose(0.4, 0.0, 0.0), t(10.5)).unwrap_err();
        assert!((err - 10.5).abs() < 1e-9);
        // Moving 0.5 m resets the timer; so does turning 0.5 rad.
        let mut c = ProgressCheck::new(ProgressCheckParams::default());
        assert!(c.update(&pose(0.0, 0.0, 0.0), t(0.0)).is_ok());
        assert!(c.update(&pose(0.6, 0.0, 0.0), t(8.0)).is_ok());
        assert!(c.update(&pose(0.6, 0.0, 0.6), t(16.0)).is_ok());
        assert!(c.update(&pose(0.6, 0.0, 0.6), t(25.0)).is_ok());
        assert!(c.update(&pose(0.6, 0.0, 0.6), t(26.5)).is_err());
        c.reset();
        assert!(c.update(&pose(0.6, 0.0, 0.6), t(100.0)).is_ok());
    }

    #[test]
    fn watchdog_holds_pause_the_allowance_without_resetting_it() {
        // A 0.2 s hold every second: 8 s of the allowance left after 10 s of wall time.
        let mut c = ProgressCheck::new(ProgressCheckParams::default());
        assert!(c.update(&pose(0.0, 0.0, 0.0), t(0.0)).is_ok());
        let mut now = 0.0;
        let mut fired = None;
        while now < 30.0 {
            c.hold(t(now + 0.8));
            now += 1.0;
            if let Err(idle) = c.update(&pose(0.1, 0.0, 0.0), t(now)) {
                fired = Some((now, idle));
                break;
            }
        }
        let (at, idle) = fired.expect("the progress check never fired");
        assert!((12.0..=13.0).contains(&at), "fired at {at} s");
        assert!(idle > 10.0 && idle < 10.9, "{idle} s idle");
    }
}
