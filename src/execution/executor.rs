//! The executor: one decision per control period from the estimate, the input stamps and the
//! cancel input, to a velocity command that carries its own expiry. It walks the plan's nodes
//! with the chosen follower, checks the goal (with hysteresis), progress, and the watchdog, and
//! reports every transition as an [`ExecEvent`].

use nalgebra::Point2;

use super::checks::{GoalCheck, GoalStatus, ProgressCheck};
use super::path::FollowPath;
use super::rpp::{lookahead_distance, rpp_command};
use super::turn_then_drive::{Phase, turn_then_drive_command};
use super::watchdog::{Fault, InputStamps, Watchdog, WatchdogEvent, WatchdogVerdict};
use super::{ExecutorParams, FollowerKind};
use crate::geometry::Pose2;
use crate::sensors::VelocityCommand;
use crate::types::Stamp;

/// Where the executor is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExecState {
    /// Driving towards path node `target` (index into the plan).
    Following {
        /// Index of the node being driven to.
        target: usize,
    },
    /// Held still by the watchdog.
    Holding,
    /// Within the goal tolerance, holding still to settle.
    Settling,
    /// Goal reached (terminal).
    Succeeded,
    /// Gave up (terminal).
    Aborted,
    /// Cancelled by the operator (terminal).
    Cancelled,
}

impl ExecState {
    /// True once the run is over.
    pub fn is_terminal(&self) -> bool {
        matches!(
            self,
            ExecState::Succeeded | ExecState::Aborted | ExecState::Cancelled
        )
    }
}

/// Why the executor gave up.
#[derive(Clone, Debug, PartialEq)]
pub enum AbortReason {
    /// No movement for too long.
    NoProgress {
        /// Seconds without progress.
        idle_s: f64,
    },
    /// The watchdog held the robot for longer than allowed.
    Watchdog(Vec<Fault>),
}

impl std::fmt::Display for AbortReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AbortReason::NoProgress { idle_s } => write!(f, "no progress for {idle_s:.1} s"),
            AbortReason::Watchdog(faults) => {
                write!(f, "inputs stale for too long:")?;
                for x in faults {
                    write!(f, " [{x}]")?;
                }
                Ok(())
            }
        }
    }
}

/// A transition worth logging.
#[derive(Clone, Debug, PartialEq)]
pub enum ExecEvent {
    /// Plan node `path_index` (roadmap node `node_id`) reached at `map_from_robot`.
    NodeReached {
        /// Index into the plan.
        path_index: usize,
        /// Roadmap node id.
        node_id: usize,
        /// The estimated pose when it was reached.
        map_from_robot: Pose2,
    },
    /// The watchdog tripped or cleared.
    Watchdog(WatchdogEvent),
    /// The goal was reached, `error_m` from the goal node (estimated).
    GoalReached {
        /// Estimated distance to the goal, m.
        error_m: f64,
    },
    /// The run was aborted.
    Aborted(AbortReason),
    /// The operator cancelled (e-stop).
    Cancelled,
}

/// One control period's output.
#[derive(Clone, Debug, PartialEq)]
pub struct Tick {
    /// The command to send (zero when holding or done).
    pub command: VelocityCommand,
    /// Transitions this period.
    pub events: Vec<ExecEvent>,
    /// The state after this period.
    pub state: ExecState,
}

/// The executor's state.
#[derive(Clone, Debug)]
pub struct Executor {
    params: ExecutorParams,
    path: FollowPath,
    target: usize,
    s_progress: f64,
    phase: Phase,
    rotating: bool,
    goal: GoalCheck,
    progress: ProgressCheck,
    watchdog: Watchdog,
    prev: (f64, f64),
    last_tick: Option<Stamp>,
    state: ExecState,
}

impl Executor {
    /// An executor for `path` (the plan; node 0 is the start and is not driven to).
    pub fn new(params: ExecutorParams, path: FollowPath) -> Self {
        let target = if path.len() > 1 { 1 } else { 0 };
        Self {
            goal: GoalCheck::new(params.goal),
            progress: ProgressCheck::new(params.progress),
            watchdog: Watchdog::new(params.watchdog),
            params,
            path,
            target,
            s_progress: 0.0,
            phase: Phase::Turning,
            rotating: false,
            prev: (0.0, 0.0),
            last_tick: None,
            state: ExecState::Following { target },
        }
    }

    /// Follows `path` from now on (a replan; node 0 is the current position and is not driven
    /// to). `continues` says that its first leg goes to the node being driven to already: the
    /// follower keeps its phase and the velocity limits their last command, so the robot does
    /// not stop. Otherwise the follower starts by turning toward the new path's first node,
    /// at once. The goal, progress and watchdog checks carry on.
    pub fn replace_path(&mut self, path: FollowPath, continues: bool) {
        self.target = if path.len() > 1 { 1 } else { 0 };
        self.path = path;
        self.s_progress = 0.0;
        if !continues {
            self.phase = Phase::Turning;
        }
        if let ExecState::Following { .. } = self.state {
            self.state = ExecState::Following {
                target: self.target,
            };
        }
    }

    /// The current state.
    pub fn state(&self) -> ExecState {
        self.state
    }
    /// The path being followed.
    pub fn path(&self) -> &FollowPath {
        &self.path
    }
    /// Index of the node being driven to.
    pub fn target(&self) -> usize {
        self.target
    }

    fn zero(&self, now: Stamp) -> VelocityCommand {
        VelocityCommand::zero(now, now.plus_secs(self.params.command_timeout_s))
    }

    fn finish(&mut self, now: Stamp, state: ExecState, events: Vec<ExecEvent>) -> Tick {
        self.state = state;
        self.prev = (0.0, 0.0);
        self.last_tick = Some(now);
        Tick {
            command: self.zero(now),
            events,
            state,
        }
    }

    /// The follower's wish (v m/s, w rad/s) toward the current target, before the limits:
    /// turn-then-drive toward the target node, or regulated pure pursuit toward the carrot on the
    /// path. `goal_dist` is the distance to the last node, m.
    fn follower_command(&mut self, x: &Pose2, robot: Point2<f64>, goal_dist: f64) -> (f64, f64) {
        let last = self.path.len() - 1;
        match self.params.follower {
            FollowerKind::TurnThenDrive => {
                let node = self.path.point(self.target);
                let remaining = if self.target == last {
                    goal_dist
                } else {
                    f64::INFINITY
                };
                let (cmd, phase) = turn_then_drive_command(
                    &self.params.turn_then_drive,
                    self.phase,
                    x,
                    &node,
                    remaining,
                );
                self.phase = phase;
                cmd
            }
            FollowerKind::RegulatedPurePursuit => {
                let rpp = &self.params.rpp;
                let look = lookahead_distance(rpp, self.prev.0);
                // The carrot is never taken beyond the node after the target, so corners are
                // cut by at most the lookahead.
                let carrot_s = (self.s_progress + look).min(self.path.node_s(self.target + 1));
                let mut carrot = self.path.point_at(carrot_s);
                if self.target == last && (carrot - robot).norm() < 1e-3 {
                    carrot = self.path.point(last);
                }
                let remaining = if self.target == last {
                    goal_dist
                } else {
                    self.path.length() - self.s_progress
                };
                let (cmd, rotating) = rpp_command(rpp, x, &carrot, remaining, self.rotating);
                self.rotating = rotating;
                cmd
            }
        }
    }

    /// One control period at `now`. `map_from_robot` is the latest estimate (its stamp is in
    /// `stamps.estimate`); `cancel` is the operator's stop input (latched by the caller).
    pub fn tick(
        &mut self,
        now: Stamp,
        map_from_robot: Option<&Pose2>,
        stamps: &InputStamps,
        cancel: bool,
    ) -> Tick {
        let mut events = Vec::new();
        if self.state.is_terminal() {
            return self.finish(now, self.state, events);
        }
        if cancel {
            events.push(ExecEvent::Cancelled);
            return self.finish(now, ExecState::Cancelled, events);
        }
        let (verdict, wd_event) = self.watchdog.check(now, stamps);
        if let Some(e) = wd_event {
            events.push(ExecEvent::Watchdog(e));
        }
        match verdict {
            WatchdogVerdict::Ok => {}
            WatchdogVerdict::Hold(_) => {
                self.progress.hold(now);
                return self.finish(now, ExecState::Holding, events);
            }
            WatchdogVerdict::Abort(faults) => {
                events.push(ExecEvent::Aborted(AbortReason::Watchdog(faults)));
                return self.finish(now, ExecState::Aborted, events);
            }
        }
        let Some(x) = map_from_robot.copied() else {
            // The watchdog passes only with an estimate stamp; no pose is still no motion.
            return self.finish(now, ExecState::Holding, events);
        };
        let robot = Point2::from(x.translation.vector);
        let last = self.path.len() - 1;

        // Intermediate nodes: reached within the node tolerance (or, for pure pursuit, passed
        // along the path by the projection).
        self.s_progress = self
            .path
            .project(&robot, self.s_progress, self.s_progress + 2.0);
        while self.target < last {
            let close =
                (self.path.point(self.target) - robot).norm() < self.params.node_tolerance_m;
            let passed = self.params.follower == FollowerKind::RegulatedPurePursuit
                && self.s_progress >= self.path.node_s(self.target) - self.params.node_tolerance_m;
            if !(close || passed) {
                break;
            }
            events.push(ExecEvent::NodeReached {
                path_index: self.target,
                node_id: self.path.node_ids().get(self.target).copied().unwrap_or(0),
                map_from_robot: x,
            });
            self.target += 1;
            self.phase = Phase::Turning;
        }

        let goal_dist = (self.path.point(last) - robot).norm();
        if self.target == last {
            match self.goal.update(goal_dist, now) {
                GoalStatus::Approaching => {}
                GoalStatus::Arrived => {
                    self.progress.reset();
                    return self.finish(now, ExecState::Settling, events);
                }
                GoalStatus::Reached => {
                    events.push(ExecEvent::NodeReached {
                        path_index: last,
                        node_id: self.path.node_ids().get(last).copied().unwrap_or(0),
                        map_from_robot: x,
                    });
                    events.push(ExecEvent::GoalReached { error_m: goal_dist });
                    return self.finish(now, ExecState::Succeeded, events);
                }
            }
        }

        let desired = self.follower_command(&x, robot, goal_dist);
        let dt = match self.last_tick {
            Some(t) => now
                .seconds_since(t)
                .clamp(0.0, 2.0 / self.params.control_rate_hz),
            None => 1.0 / self.params.control_rate_hz,
        };
        let (v, w) = self.params.limits.apply(desired, self.prev, dt);
        if let Err(idle_s) = self.progress.update(&x, now) {
            events.push(ExecEvent::Aborted(AbortReason::NoProgress { idle_s }));
            return self.finish(now, ExecState::Aborted, events);
        }
        self.prev = (v, w);
        self.last_tick = Some(now);
        self.state = ExecState::Following {
            target: self.target,
        };
        Tick {
            command: VelocityCommand {
                stamp: now,
                expires_at: now.plus_secs(self.params.command_timeout_s),
                linear_mps: v,
                angular_radps: w,
            },
            events,
            state: self.state,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::execution::watchdog::Input;
    use crate::geometry::{exp, pose, position};
    use nalgebra::Vector3;

    fn path() -> FollowPath {
        FollowPath::new(
            vec![16, 0, 1, 17],
            vec![
                Point2::new(0.0, 0.0),
                Point2::new(3.0, 0.0),
                Point2::new(3.0, 3.0),
                Point2::new(0.0, 4.0),
            ],
        )
        .unwrap()
    }

    fn stamps(now: Stamp) -> InputStamps {
        InputStamps {
            odometry: Some(now),
            cameras: vec![Some(now)],
            estimate: Some(now),
        }
    }

    /// Drives a perfect unicycle with the executor in the loop; returns the events and the
    /// final state.
    fn drive(kind: FollowerKind, max_s: f64) -> (Vec<ExecEvent>, ExecState, Pose2) {
        let params = ExecutorParams {
            follower: kind,
            ..Default::default()
        };
        let dt = 1.0 / params.control_rate_hz;
        let mut ex = Executor::new(params, path());
        let mut x = pose(0.0, 0.0, -1.0);
        let mut events = Vec::new();
        let mut t = Stamp::default();
        while t.as_secs_f64() < max_s {
            let tick = ex.tick(t, Some(&x), &stamps(t), false);
            events.extend(tick.events);
            if tick.state.is_terminal() {
                return (events, tick.state, x);
            }
            let c = tick.command;
            x *= exp(&Vector3::new(c.linear_mps * dt, 0.0, c.angular_radps * dt));
            t = t.plus_secs(dt);
        }
        (events, ex.state(), x)
    }

    #[test]
    fn both_followers_visit_every_node_in_order_and_reach_the_goal() {
        for kind in [
            FollowerKind::TurnThenDrive,
            FollowerKind::RegulatedPurePursuit,
        ] {
            let (events, state, x) = drive(kind, 200.0);
            assert_eq!(state, ExecState::Succeeded, "{kind:?}: {events:?}");
            let visited: Vec<usize> = events
                .iter()
                .filter_map(|e| match e {
                    ExecEvent::NodeReached { node_id, .. } => Some(*node_id),
                    _ => None,
                })
                .collect();
            assert_eq!(visited, vec![0, 1, 17], "{kind:?}");
            assert!((position(&x) - Point2::new(0.0, 4.0)).norm() < 0.3);
        }
    }

    #[test]
    fn stale_odometry_gives_a_zero_command_at_once_then_resumes_on_fresh_data() {
        let params = ExecutorParams::default();
        let mut ex = Executor::new(params, path());
        let x = pose(0.5, 0.0, 0.0);
        let mut t = Stamp::from_secs_f64(100.0);
        for _ in 0..40 {
            let tick = ex.tick(t, Some(&x), &stamps(t), false);
            assert!(!tick.command.is_zero());
            t = t.plus_secs(0.05);
        }
        let frozen = t;
        let mut s = stamps(t);
        // Odometry stops; the first period past the 0.5 s limit commands zero and says why.
        let mut first_zero = None;
        for k in 0..20 {
            let now = frozen.plus_secs(0.05 * k as f64);
            s.odometry = Some(frozen);
            s.estimate = Some(now);
            s.cameras = vec![Some(now)];
            let tick = ex.tick(now, Some(&x), &s, false);
            if tick.command.is_zero() {
                first_zero = Some(now);
                assert_eq!(tick.state, ExecState::Holding);
                assert!(tick.events.iter().any(|e| matches!(e,
                    ExecEvent::Watchdog(WatchdogEvent::Tripped(f)) if f[0].input == Input::Odometry)));
                break;
            }
        }
        let first_zero = first_zero.expect("no zero command");
        let late = first_zero.seconds_since(frozen) - 0.5;
        assert!(
            (0.0..=0.05 + 1e-9).contains(&late),
            "zero came {late} s after the limit"
        );
        // Fresh data: resumes with a cleared event and a non-zero command.
        let now = first_zero.plus_secs(0.05);
        let tick = ex.tick(now, Some(&x), &stamps(now), false);
        assert!(
            tick.events
                .iter()
                .any(|e| matches!(e, ExecEvent::Watchdog(WatchdogEvent::Cleared { .. })))
        );
        assert!(!tick.command.is_zero());
    }

    /// A replan whose first leg goes to the node being driven to keeps the robot driving;
    /// one that goes elsewhere turns it in place toward the new node at once.
    #[test]
    fn a_replaced_path_continues_without_a_stop_or_turns_at_once() {
        let params = ExecutorParams::default();
        let dt = 1.0 / params.control_rate_hz;
        let run = |continues: bool, new_node: Point2<f64>| {
            let mut ex = Executor::new(params, path());
            let mut x = pose(0.0, 0.0, 0.0);
            let mut t = Stamp::default();
            let step = |ex: &mut Executor, x: &mut Pose2, t: &mut Stamp| {
                let c = ex.tick(*t, Some(x), &stamps(*t), false).command;
                *x *= exp(&Vector3::new(c.linear_mps * dt, 0.0, c.angular_radps * dt));
                *t = t.plus_secs(dt);
                c
            };
            // Drive half way to node 0 at (3, 0).
            while position(&x).x < 1.5 {
                step(&mut ex, &mut x, &mut t);
            }
            let before = step(&mut ex, &mut x, &mut t);
            assert!(before.linear_mps > 0.2, "{before:?}");
            let here = position(&x);
            let replaced = FollowPath::new(
                vec![16, 9, 17],
                vec![here, new_node, Point2::new(3.0, -3.0)],
            )
            .unwrap();
            ex.replace_path(replaced, continues);
            assert_eq!(ex.target(), 1);
            let after = step(&mut ex, &mut x, &mut t);
            (before, after)
        };
        // Same next node: no stop, no slow-down beyond the limits.
        let (before, after) = run(true, Point2::new(3.0, 0.0));
        assert!(after.linear_mps >= before.linear_mps - 1e-9, "{after:?}");
        // A node behind: linear speed falls (turn in place), the yaw rate grows toward it.
        let (before, after) = run(false, Point2::new(0.0, 0.0));
        assert!(after.linear_mps < before.linear_mps, "{after:?}");
        assert!(
            after.angular_radps.abs() > before.angular_radps.abs(),
            "{after:?}"
        );
    }

    #[test]
    fn cancel_stops_and_is_terminal() {
        let mut ex = Executor::new(ExecutorParams::default(), path());
        let t = Stamp::default();
        let x = pose(0.0, 0.0, 0.0);
        let tick = ex.tick(t, Some(&x), &stamps(t), true);
        assert!(tick.command.is_zero());
        assert_eq!(tick.state, ExecState::Cancelled);
        assert_eq!(tick.events, vec![ExecEvent::Cancelled]);
        let tick = ex.tick(t.plus_secs(1.0), Some(&x), &stamps(t.plus_secs(1.0)), false);
        assert_eq!(tick.state, ExecState::Cancelled);
        assert!(tick.command.is_zero());
    }

    #[test]
    fn a_robot_that_does_not_move_aborts_for_lack_of_progress() {
        let mut ex = Executor::new(ExecutorParams::default(), path());
        let x = pose(0.0, 0.0, 0.0);
        let mut t = Stamp::default();
        let mut aborted = None;
        for _ in 0..400 {
            let tick = ex.tick(t, Some(&x), &stamps(t), false);
            if tick.state == ExecState::Aborted {
                aborted = tick.events.into_iter().find_map(|e| match e {
                    ExecEvent::Aborted(r) => Some(r),
                    _ => None,
                });
                break;
            }
            t = t.plus_secs(0.05);
        }
        assert!(
            matches!(aborted, Some(AbortReason::NoProgress { idle_s }) if idle_s > 10.0 && idle_s < 10.2)
        );
    }

    #[test]
    fn commands_carry_their_expiry_and_respect_the_limits() {
        let params = ExecutorParams::default();
        let mut ex = Executor::new(params, path());
        let t = Stamp::from_secs_f64(5.0);
        let x = pose(0.0, 0.0, 0.0);
        let tick = ex.tick(t, Some(&x), &stamps(t), false);
        assert_eq!(
            tick.command.expires_at,
            t.plus_secs(params.command_timeout_s)
        );
        assert!(
            tick.command.linear_mps
                <= params.limits.max_linear_accel_mps2 / params.control_rate_hz + 1e-12
        );
    }
}
