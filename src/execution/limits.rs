//! Speed and acceleration limits applied to every command the followers produce.

use serde::{Deserialize, Serialize};

/// Speed and acceleration limits of the base (body frame). Defaults are Spot-like walking
/// limits, well inside Spot's own (1.6 m/s, 1.5 rad/s).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VelocityLimits {
    /// Largest forward speed, m/s.
    pub max_linear_mps: f64,
    /// Largest backward speed, m/s (0 = never reverse).
    pub max_reverse_mps: f64,
    /// Largest yaw rate, rad/s.
    pub max_angular_radps: f64,
    /// Largest change of forward speed per second, m/s^2.
    pub max_linear_accel_mps2: f64,
    /// Largest change of yaw rate per second, rad/s^2.
    pub max_angular_accel_radps2: f64,
}

impl Default for VelocityLimits {
    fn default() -> Self {
        Self {
            max_linear_mps: 0.5,
            max_reverse_mps: 0.0,
            max_angular_radps: 1.0,
            max_linear_accel_mps2: 0.5,
            max_angular_accel_radps2: 2.0,
        }
    }
}

impl VelocityLimits {
    /// Clamps `desired` (linear m/s, angular rad/s) to the speed limits, then limits the change
    /// from `previous` over `dt_s` seconds to the acceleration limits. Non-finite requests give
    /// zero (and are the follower's bug, not the robot's problem).
    pub fn apply(&self, desired: (f64, f64), previous: (f64, f64), dt_s: f64) -> (f64, f64) {
        let (v, w) = if desired.0.is_finite() && desired.1.is_finite() {
            desired
        } else {
            (0.0, 0.0)
        };
        let v = v.clamp(-self.max_reverse_mps, self.max_linear_mps);
        let w = w.clamp(-self.max_angular_radps, self.max_angular_radps);
        let dt = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        let dv = self.max_linear_accel_mps2 * dt;
        let dw = self.max_angular_accel_radps2 * dt;
        let (pv, pw) = previous;
        let v = v.clamp(pv - dv, pv + dv);
        let w = w.clamp(pw - dw, pw + dw);
        (v, w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_are_clamped_and_acceleration_limited() {
        let l = VelocityLimits::default();
        // From rest, 0.1 s: at most 0.05 m/s and 0.2 rad/s.
        let (v, w) = l.apply((3.0, -5.0), (0.0, 0.0), 0.1);
        assert!((v - 0.05).abs() < 1e-12 && (w + 0.2).abs() < 1e-12);
        // Long enough: the speed limits bind.
        let (v, w) = l.apply((3.0, -5.0), (0.0, 0.0), 10.0);
        assert_eq!((v, w), (0.5, -1.0));
        // No reverse by default.
        let (v, _) = l.apply((-1.0, 0.0), (0.0, 0.0), 10.0);
        assert_eq!(v, 0.0);
        // NaN requests stop (within the deceleration limit).
        let (v, w) = l.apply((f64::NAN, 0.0), (0.5, 0.0), 10.0);
        assert_eq!((v, w), (0.0, 0.0));
    }

    #[test]
    fn iterating_reaches_the_target_at_the_acceleration_limit() {
        let l = VelocityLimits::default();
        let mut cmd = (0.0, 0.0);
        let mut steps = 0;
        while cmd.0 < 0.5 {
            cmd = l.apply((0.5, 0.0), cmd, 0.05);
            steps += 1;
        }
        // 0.5 m/s at 0.5 m/s^2 takes 1 s = 20 steps of 0.05 s.
        assert_eq!(steps, 20);
    }
}
