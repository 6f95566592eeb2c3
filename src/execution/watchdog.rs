//! The watchdog: every input the executor depends on (odometry, each camera, the estimate) must
//! be fresh. A stale input (older than its configured age, never seen, or stamped in the future
//! after a clock jump) holds the robot still with a zero command and a stated reason; the robot
//! resumes only when every input is fresh again, and the run aborts if the fault lasts longer
//! than a configured time.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::types::Stamp;

/// Ages beyond which an input is stale, and what to do about a long fault.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WatchdogParams {
    /// Odometry older than this is stale, s (Autoware's topic monitor: 1 s; odometry is fast,
    /// so 0.5 s).
    pub max_odometry_age_s: f64,
    /// A camera with no frame for this long is stale, s (null: cameras are not watched).
    pub max_camera_age_s: Option<f64>,
    /// An estimate older than this is stale, s.
    pub max_estimate_age_s: f64,
    /// A stamp up to this far ahead of the clock is accepted (clock skew between hosts), s;
    /// farther is a clock jump.
    pub max_future_s: f64,
    /// Abort the run when a fault lasts longer than this, s (null: hold forever and wait).
    pub abort_after_s: Option<f64>,
}

impl Default for WatchdogParams {
    fn default() -> Self {
        Self {
            max_odometry_age_s: 0.5,
            max_camera_age_s: Some(1.0),
            max_estimate_age_s: 0.5,
            max_future_s: 0.05,
            abort_after_s: Some(10.0),
        }
    }
}

/// The input a fault is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Input {
    /// The odometry source.
    Odometry,
    /// Camera by index.
    Camera(usize),
    /// The estimator's output.
    Estimate,
}

impl fmt::Display for Input {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Input::Odometry => write!(f, "odometry"),
            Input::Camera(i) => write!(f, "camera {i}"),
            Input::Estimate => write!(f, "estimate"),
        }
    }
}

/// Why an input is not fresh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Staleness {
    /// Nothing received yet.
    NeverReceived,
    /// The last message is older than allowed.
    TooOld {
        /// Age of the last message, s.
        age_s: f64,
        /// Allowed age, s.
        max_s: f64,
    },
    /// The last message is stamped ahead of the clock (the clock jumped backwards).
    FromTheFuture {
        /// How far ahead, s.
        ahead_s: f64,
    },
}

/// One stale input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fault {
    /// Which input.
    pub input: Input,
    /// Why.
    pub staleness: Staleness,
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.staleness {
            Staleness::NeverReceived => write!(f, "{}: no data yet", self.input),
            Staleness::TooOld { age_s, max_s } => {
                write!(
                    f,
                    "{}: stale ({age_s:.3} s old, limit {max_s:.3} s)",
                    self.input
                )
            }
            Staleness::FromTheFuture { ahead_s } => write!(
                f,
                "{}: stamped {ahead_s:.3} s in the future (clock jumped back?)",
                self.input
            ),
        }
    }
}

/// The time of the latest valid message of each input.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InputStamps {
    /// Latest valid odometry.
    pub odometry: Option<Stamp>,
    /// Latest frame per camera (index = camera).
    pub cameras: Vec<Option<Stamp>>,
    /// Latest estimate.
    pub estimate: Option<Stamp>,
}

/// What the watchdog decided this period.
#[derive(Clone, Debug, PartialEq)]
pub enum WatchdogVerdict {
    /// Every input fresh.
    Ok,
    /// Hold still: these inputs are stale.
    Hold(Vec<Fault>),
    /// A fault has lasted beyond `abort_after_s`.
    Abort(Vec<Fault>),
}

/// A transition worth logging.
#[derive(Clone, Debug, PartialEq)]
pub enum WatchdogEvent {
    /// Inputs went stale (or the set of stale inputs changed).
    Tripped(Vec<Fault>),
    /// Every input fresh again after `held_s` seconds.
    Cleared {
        /// How long the robot was held.
        held_s: f64,
    },
}

/// The watchdog's state.
#[derive(Clone, Debug)]
pub struct Watchdog {
    params: WatchdogParams,
    tripped_since: Option<Stamp>,
    last_inputs: Vec<Input>,
}

fn staleness(now: Stamp, last: Option<Stamp>, max_s: f64, max_future_s: f64) -> Option<Staleness> {
    match last {
        None => Some(Staleness::NeverReceived),
        Some(t) => {
            let age = now.seconds_since(t);
            if age < -max_future_s {
                Some(Staleness::FromTheFuture { ahead_s: -age })
            } else if age > max_s {
                Some(Staleness::TooOld { age_s: age, max_s })
            } else {
                None
            }
        }
    }
}

impl Watchdog {
    /// A watchdog that has not tripped.
    pub fn new(params: WatchdogParams) -> Self {
        Self {
            params,
            tripped_since: None,
            last_inputs: Vec::new(),
        }
    }

    /// The stale inputs at `now`, in input order (a pure function of the stamps).
    pub fn faults(&self, now: Stamp, stamps: &InputStamps) -> Vec<Fault> {
        let p = &self.params;
        let mut out = Vec::new();
        let mut push = |input, s: Option<Staleness>| {
            if let Some(staleness) = s {
                out.push(Fault { input, staleness });
            }
        };
        push(
            Input::Odometry,
            staleness(now, stamps.odometry, p.max_odometry_age_s, p.max_future_s),
        );
        if let Some(max) = p.max_camera_age_s {
            for (i, s) in stamps.cameras.iter().enumerate() {
                push(Input::Camera(i), staleness(now, *s, max, p.max_future_s));
            }
        }
        push(
            Input::Estimate,
            staleness(now, stamps.estimate, p.max_estimate_age_s, p.max_future_s),
        );
        out
    }

    /// Checks the inputs at `now`; returns the verdict and the transition to log, if any.
    pub fn check(
        &mut self,
        now: Stamp,
        stamps: &InputStamps,
    ) -> (WatchdogVerdict, Option<WatchdogEvent>) {
        let faults = self.faults(now, stamps);
        if faults.is_empty() {
            let event = self.tripped_since.take().map(|t| WatchdogEvent::Cleared {
                held_s: now.seconds_since(t),
            });
            self.last_inputs.clear();
            return (WatchdogVerdict::Ok, event);
        }
        let inputs: Vec<Input> = faults.iter().map(|f| f.input).collect();
        let event = (self.tripped_since.is_none() || inputs != self.last_inputs)
            .then(|| WatchdogEvent::Tripped(faults.clone()));
        self.last_inputs = inputs;
        let since = *self.tripped_since.get_or_insert(now);
        // A backwards clock jump makes `since` lie in the future: count from now.
        if now < since {
            self.tripped_since = Some(now);
        }
        let held = now.seconds_since(self.tripped_since.unwrap_or(now));
        match self.params.abort_after_s {
            Some(limit) if held > limit => (WatchdogVerdict::Abort(faults), event),
            _ => (WatchdogVerdict::Hold(faults), event),
        }
    }

    /// True while tripped.
    pub fn is_tripped(&self) -> bool {
        self.tripped_since.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(s: f64) -> Stamp {
        Stamp::from_secs_f64(s)
    }

    fn fresh(now: f64) -> InputStamps {
        InputStamps {
            odometry: Some(t(now - 0.01)),
            cameras: vec![Some(t(now - 0.1)), Some(t(now - 0.2))],
            estimate: Some(t(now - 0.05)),
        }
    }

    #[test]
    fn fresh_inputs_pass_and_each_stale_input_is_named() {
        let mut w = Watchdog::new(WatchdogParams::default());
        assert_eq!(w.check(t(10.0), &fresh(10.0)), (WatchdogVerdict::Ok, None));
        let mut s = fresh(10.0);
        s.cameras[1] = Some(t(8.5));
        let (v, e) = w.check(t(10.0), &s);
        let WatchdogVerdict::Hold(f) = v else {
            panic!("{v:?}")
        };
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].input, Input::Camera(1));
        assert!(
            matches!(f[0].staleness, Staleness::TooOld { age_s, .. } if (age_s - 1.5).abs() < 1e-9)
        );
        assert!(matches!(e, Some(WatchdogEvent::Tripped(_))));
        assert!(f[0].to_string().contains("camera 1"));
        // Same fault next period: no new event.
        assert!(w.check(t(10.05), &s).1.is_none());
        // Fresh again: cleared, with the hold time.
        let (v, e) = w.check(t(10.3), &fresh(10.3));
        assert_eq!(v, WatchdogVerdict::Ok);
        assert!(
            matches!(e, Some(WatchdogEvent::Cleared { held_s }) if (held_s - 0.3).abs() < 1e-9)
        );
    }

    #[test]
    fn never_received_future_stamps_and_abort() {
        let mut w = Watchdog::new(WatchdogParams::default());
        let mut s = fresh(10.0);
        s.odometry = None;
        s.estimate = Some(t(12.0));
        let (v, _) = w.check(t(10.0), &s);
        let WatchdogVerdict::Hold(f) = v else {
            panic!()
        };
        assert_eq!(f[0].staleness, Staleness::NeverReceived);
        assert!(
            matches!(f[1].staleness, Staleness::FromTheFuture { ahead_s } if (ahead_s - 2.0).abs() < 1e-9)
        );
        // Beyond 10 s of continuous fault: abort.
        let (v, _) = w.check(t(20.5), &s);
        assert!(matches!(v, WatchdogVerdict::Abort(_)));
    }

    #[test]
    fn cameras_can_be_unwatched_and_abort_disabled() {
        let mut w = Watchdog::new(WatchdogParams {
            max_camera_age_s: None,
            abort_after_s: None,
            ..Default::default()
        });
        let mut s = fresh(10.0);
        s.cameras = vec![None, None];
        assert_eq!(w.check(t(10.0), &s).0, WatchdogVerdict::Ok);
        s.odometry = Some(t(1.0));
        assert!(matches!(w.check(t(10.0), &s).0, WatchdogVerdict::Hold(_)));
        assert!(matches!(w.check(t(1000.0), &s).0, WatchdogVerdict::Hold(_)));
    }
}
