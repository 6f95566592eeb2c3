//! The simulated robot's sources and sink, behind the same traits as the ROS 2 ones: frames
//! and odometry arrive through bounded queues fed by the simulation loop; commands land in a
//! shared slot the loop reads every physics step. With an actuation lag, a command waits in
//! the slot's queue until its lag has passed (simulated time), then acts for as long as it
//! would have without the lag.

use std::collections::VecDeque;
use std::sync::Arc;

use parking_lot::Mutex;

use futures::future::BoxFuture;
use tokio::sync::mpsc;

use crate::sensors::{
    Camera, CommandSink, Frame, Hold, Odometry, OdometryReading, SensorError, VelocityCommand,
};
use crate::types::Stamp;

/// A queue end that keeps the hold of the last item it handed out until asked for the next
/// one: the consumer asking again means it has finished with (or passed on) the last item, so
/// the simulated clock never runs ahead of an item in the consumer's hands.
#[derive(Debug)]
pub struct HeldQueue<T> {
    rx: mpsc::Receiver<(T, Hold)>,
    current: Hold,
}

impl<T: Send> HeldQueue<T> {
    /// Wraps the receiving end of a bounded channel of (item, hold).
    pub fn new(rx: mpsc::Receiver<(T, Hold)>) -> Self {
        Self {
            rx,
            current: Hold::none(),
        }
    }
    /// Releases the previous item's hold and waits for the next item (`None`: closed).
    pub async fn next(&mut self) -> Option<T> {
        self.current = Hold::none();
        let (item, hold) = self.rx.recv().await?;
        self.current = hold;
        Some(item)
    }
}

/// A simulated camera (frames rendered by the simulation loop).
#[derive(Debug)]
pub struct SimCamera {
    index: usize,
    name: String,
    queue: HeldQueue<Frame>,
}

impl SimCamera {
    /// A camera reading frames from `rx`.
    pub fn new(index: usize, name: String, rx: mpsc::Receiver<(Frame, Hold)>) -> Self {
        Self {
            index,
            name,
            queue: HeldQueue::new(rx),
        }
    }
}

impl Camera for SimCamera {
    fn index(&self) -> usize {
        self.index
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn next_frame(&mut self) -> BoxFuture<'_, Result<Option<Frame>, SensorError>> {
        Box::pin(async move {
            match self.queue.next().await {
                Some(f) => Ok(Some(f)),
                None => Err(SensorError::Closed {
                    name: self.name.clone(),
                }),
            }
        })
    }
}

/// Simulated odometry.
#[derive(Debug)]
pub struct SimOdometry {
    queue: HeldQueue<OdometryReading>,
}

impl SimOdometry {
    /// Odometry reading from `rx`.
    pub fn new(rx: mpsc::Receiver<(OdometryReading, Hold)>) -> Self {
        Self {
            queue: HeldQueue::new(rx),
        }
    }
}

impl Odometry for SimOdometry {
    fn name(&self) -> &str {
        "sim/odometry"
    }
    fn next_reading(&mut self) -> BoxFuture<'_, Result<Option<OdometryReading>, SensorError>> {
        Box::pin(async move {
            match self.queue.next().await {
                Some(r) => Ok(Some(r)),
                None => Err(SensorError::Closed {
                    name: "sim/odometry".into(),
                }),
            }
        })
    }
}

/// What the simulated base has been told.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BaseState {
    /// The command acting now (applied until it expires), shifted by the actuation lag.
    pub latest: Option<VelocityCommand>,
    /// Every command received, in order (for tests and summaries; capped at
    /// [`BaseState::MAX_HISTORY`]).
    pub history: Vec<VelocityCommand>,
    /// Number of stop() calls.
    pub stops: usize,
    /// Commands received but not acting yet, oldest first (empty without a lag).
    pub pending: VecDeque<VelocityCommand>,
    /// Delay between a command's stamp and its effect, ns (0 = none).
    pub lag_ns: i64,
}

impl BaseState {
    /// Cap on the stored command history.
    pub const MAX_HISTORY: usize = 1_000_000;

    /// Starts every pending command whose lag has passed at `now`: it acts from
    /// `stamp + lag` until `expires_at + lag`.
    pub fn advance(&mut self, now: Stamp) {
        while let Some(c) = self.pending.front().copied() {
            let starts = c.stamp.nanos.saturating_add(self.lag_ns);
            if starts > now.nanos {
                break;
            }
            self.pending.pop_front();
            self.latest = Some(VelocityCommand {
                stamp: Stamp { nanos: starts },
                expires_at: Stamp {
                    nanos: c.expires_at.nanos.saturating_add(self.lag_ns),
                },
                ..c
            });
        }
    }

    /// The (linear, angular) speeds the base executes at `now`: the acting command unless it
    /// has expired (then zero: commands carry their own expiry). Call [`BaseState::advance`]
    /// first when there is a lag.
    pub fn speeds_at(&self, now: Stamp) -> (f64, f64) {
        match self.latest {
            Some(c)
                if !c.is_expired(now)
                    && c.linear_mps.is_finite()
                    && c.angular_radps.is_finite() =>
            {
                (c.linear_mps, c.angular_radps)
            }
            _ => (0.0, 0.0),
        }
    }
}

/// The simulated base's command input.
#[derive(Clone, Debug, Default)]
pub struct SimBase {
    state: Arc<Mutex<BaseState>>,
}

impl SimBase {
    /// A base that has received nothing and acts on each command at once.
    pub fn new() -> Self {
        Self::default()
    }
    /// A base that acts on each command `lag_s` seconds of simulated time after its stamp
    /// (the robot's actuation lag; 0 = at once, exactly as [`SimBase::new`]).
    pub fn with_lag(lag_s: f64) -> Self {
        let base = Self::default();
        base.state.lock().lag_ns = (lag_s.max(0.0) * 1e9).round() as i64;
        base
    }
    /// A snapshot of what it has received.
    pub fn snapshot(&self) -> BaseState {
        self.state.lock().clone()
    }
    /// The speeds at `now` (starting the commands whose lag has passed).
    pub fn speeds_at(&self, now: Stamp) -> (f64, f64) {
        let mut s = self.state.lock();
        s.advance(now);
        s.speeds_at(now)
    }
    /// True once the stack has called [`CommandSink::stop`]: its run is over.
    pub fn stopped(&self) -> bool {
        self.state.lock().stops > 0
    }
}

impl CommandSink for SimBase {
    fn name(&self) -> &str {
        "sim/base"
    }
    fn send_velocity(&mut self, cmd: &VelocityCommand) -> Result<(), SensorError> {
        let mut s = self.state.lock();
        if s.lag_ns > 0 {
            s.pending.push_back(*cmd);
        } else {
            s.latest = Some(*cmd);
        }
        if s.history.len() < BaseState::MAX_HISTORY {
            s.history.push(*cmd);
        }
        Ok(())
    }
    fn stop(&mut self, stamp: Stamp) -> Result<(), SensorError> {
        let mut s = self.state.lock();
        let zero = VelocityCommand::zero(stamp, stamp);
        // The run is over: the base stops now, whatever was still on its way.
        s.pending.clear();
        s.latest = Some(zero);
        s.stops += 1;
        if s.history.len() < BaseState::MAX_HISTORY {
            s.history.push(zero);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::Clock;
    use crate::sensors::SimClock;

    #[tokio::test]
    async fn held_queue_keeps_the_clock_until_the_next_request() {
        let clock = SimClock::new(Stamp::default());
        let (tx, rx) = mpsc::channel(4);
        let mut q = HeldQueue::new(rx);
        tx.send((1, clock.hold())).await.unwrap();
        tx.send((2, clock.hold())).await.unwrap();
        assert_eq!(clock.busy(), 2);
        assert_eq!(q.next().await, Some(1));
        assert_eq!(clock.busy(), 2);
        assert_eq!(q.next().await, Some(2));
        assert_eq!(clock.busy(), 1);
        drop(tx);
        assert_eq!(q.next().await, None);
        assert_eq!(clock.busy(), 0);
    }

    #[test]
    fn base_stops_when_the_command_expires() {
        let mut b = SimBase::new();
        let c = VelocityCommand {
            stamp: Stamp { nanos: 0 },
            expires_at: Stamp { nanos: 600 },
            linear_mps: 0.4,
            angular_radps: 0.1,
        };
        b.send_velocity(&c).unwrap();
        assert_eq!(b.speeds_at(Stamp { nanos: 500 }), (0.4, 0.1));
        assert_eq!(b.speeds_at(Stamp { nanos: 601 }), (0.0, 0.0));
        b.stop(Stamp { nanos: 10 }).unwrap();
        assert_eq!(b.speeds_at(Stamp { nanos: 10 }), (0.0, 0.0));
        assert_eq!(b.snapshot().history.len(), 2);
    }

    #[test]
    fn a_lagged_base_acts_on_each_command_after_the_lag_for_as_long() {
        let mut b = SimBase::with_lag(0.1);
        let ms = |m: i64| Stamp {
            nanos: m * 1_000_000,
        };
        let c = |at: i64, v: f64| VelocityCommand {
            stamp: ms(at),
            expires_at: ms(at + 600),
            linear_mps: v,
            angular_radps: 0.0,
        };
        b.send_velocity(&c(0, 0.4)).unwrap();
        b.send_velocity(&c(50, 0.5)).unwrap();
        assert_eq!(b.speeds_at(ms(99)), (0.0, 0.0), "not before the lag");
        assert_eq!(b.speeds_at(ms(100)), (0.4, 0.0));
        assert_eq!(b.speeds_at(ms(149)), (0.4, 0.0));
        assert_eq!(b.speeds_at(ms(150)), (0.5, 0.0));
        // Expires 600 ms after it started acting, not after its stamp.
        assert_eq!(b.speeds_at(ms(749)), (0.5, 0.0));
        assert_eq!(b.speeds_at(ms(751)), (0.0, 0.0));
        // A stop acts at once and drops what was on its way.
        b.send_velocity(&c(800, 0.3)).unwrap();
        b.stop(ms(810)).unwrap();
        assert_eq!(b.speeds_at(ms(950)), (0.0, 0.0));
    }
}
