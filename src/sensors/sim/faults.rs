//! Fault injection for the simulated robot: what goes wrong, and when (seconds of simulated
//! time after the start).

use serde::{Deserialize, Serialize};

/// One injected fault.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FaultSpec {
    /// A camera (or every camera, when `camera` is null) delivers no frames.
    CameraBlackout {
        /// Camera index, or null for all.
        #[serde(default)]
        camera: Option<usize>,
        /// Start, s after the run starts.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// Odometry keeps repeating its last reading, old stamp included (a hung driver).
    OdometryFreeze {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// Odometry reports NaN poses.
    OdometryNan {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// The clock jumps by `jump_s` (positive: forward) at `at_s`; the world does not move
    /// during the jump.
    ClockJump {
        /// When, s.
        at_s: f64,
        /// By how much, s.
        jump_s: f64,
    },
}

impl FaultSpec {
    /// When the fault starts, s after the start.
    pub fn start_s(&self) -> f64 {
        match *self {
            FaultSpec::CameraBlackout { start_s, .. }
            | FaultSpec::OdometryFreeze { start_s, .. }
            | FaultSpec::OdometryNan { start_s, .. } => start_s,
            FaultSpec::ClockJump { at_s, .. } => at_s,
        }
    }
    /// True while the fault is active at `t_s` (s of simulated motion after the start, not
    /// counting clock jumps). A clock jump is an instant, never "active".
    pub fn active_at(&self, t_s: f64) -> bool {
        match *self {
            FaultSpec::CameraBlackout {
                start_s,
                duration_s,
                ..
            }
            | FaultSpec::OdometryFreeze {
                start_s,
                duration_s,
            }
            | FaultSpec::OdometryNan {
                start_s,
                duration_s,
            } => t_s >= start_s && t_s < start_s + duration_s,
            FaultSpec::ClockJump { .. } => false,
        }
    }
    /// True if this fault blacks out `camera` at `t_s`.
    pub fn blacks_out(&self, camera: usize, t_s: f64) -> bool {
        matches!(*self, FaultSpec::CameraBlackout { camera: c, .. } if c.is_none_or(|c| c == camera))
            && self.active_at(t_s)
    }
    /// A name for logs.
    pub fn name(&self) -> &'static str {
        match self {
            FaultSpec::CameraBlackout { .. } => "camera_blackout",
            FaultSpec::OdometryFreeze { .. } => "odometry_freeze",
            FaultSpec::OdometryNan { .. } => "odometry_nan",
            FaultSpec::ClockJump { .. } => "clock_jump",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize, Debug)]
    #[serde(deny_unknown_fields)]
    struct Wrap {
        faults: Vec<FaultSpec>,
    }

    #[test]
    fn faults_parse_from_yaml_and_reject_unknown_keys() {
        let w: Wrap = crate::config::parse_yaml(
            "faults:\n  - {kind: camera_blackout, camera: 1, start_s: 5, duration_s: 2}\n  - {kind: clock_jump, at_s: 3, jump_s: 4.5}\n  - {kind: odometry_nan, start_s: 1, duration_s: 1}\n",
            std::path::Path::new("f.yaml"),
        )
        .unwrap();
        assert_eq!(w.faults.len(), 3);
        assert!(w.faults[0].blacks_out(1, 6.0));
        assert!(!w.faults[0].blacks_out(0, 6.0));
        assert!(!w.faults[0].blacks_out(1, 7.0));
        assert_eq!(w.faults[1].start_s(), 3.0);
        let bad: Result<Wrap, _> = crate::config::parse_yaml(
            "faults:\n  - {kind: odometry_freeze, start_s: 1, duration_s: 1, typo: 3}\n",
            std::path::Path::new("f.yaml"),
        );
        assert!(bad.is_err());
    }
}
